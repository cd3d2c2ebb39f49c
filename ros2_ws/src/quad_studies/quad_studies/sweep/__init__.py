"""Sweeps and Monte Carlo over the closed loop on Ray, and gain tuning with Optuna (docs/sweeps.md)."""
