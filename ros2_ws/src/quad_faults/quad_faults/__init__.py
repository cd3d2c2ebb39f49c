"""The graph's reliability harness: fault injection, strangers on a run's domain, and what checks
their outcome (``scripts/faults.py``, the tests). The product never imports it."""
