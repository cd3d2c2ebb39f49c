"""Metrics, bag series and figures: a run (offline or recorded) -> numbers and pictures."""
