"""How much of Delta_ideal = a_true - u (eq 9) the position NN (13) takes up, over the eight's window
(5-65 s, or up to a failure).

- X, Y: R^2 of Delta_hat against Delta_ideal (pooled over both axes: the share of its variation).
- Z: mean Delta_hat_Z / mean Delta_ideal_Z (Delta_ideal_Z is nearly constant, so its mean is the
  yardstick, as in docs/reproduction.md).
- Against the calm flight of the same experiment, tick by tick: the preset adds D = Delta_ideal -
  Delta_ideal_calm to the uncertainty, and the NN takes up 1 - sum|E - D|^2 / sum|D|^2 of it, E =
  Delta_hat - Delta_hat_calm (1: all of it; 0: no more than an unchanged output). D holds the
  disturbance and the closed loop's different response to it (the mass term of (9) moves with u).
Ours: the article reports no such number.
"""
from __future__ import annotations

import numpy as np

from quad_mrac.position_controller_template import POSITION_CONTROLLERS
from quad_offline.analysis.metrics import XY_WINDOW
from quad_offline.analysis.stats import r_squared, rms
from quad_studies.robustness.flights import Flight

MIN_WINDOW = 1.0  # shortest window a share is computed over [s]


def window(f: Flight, other: Flight | None = None) -> np.ndarray | None:
    """Ticks of the eight's window both flights flew, or None if under MIN_WINDOW."""
    n = len(f.series.t) if other is None else min(len(f.series.t), len(other.series.t))
    mask = f.mask(*XY_WINDOW)[:n]
    return mask if mask.sum() * f.dt >= MIN_WINDOW else None


def uses_nn(f: Flight) -> bool:
    return POSITION_CONTROLLERS[f.cfg.position_controller.mode].uses_nn


def xy_r_squared(f: Flight) -> float | None:
    w = window(f) if uses_nn(f) else None
    if w is None:
        return None
    return r_squared(f.series.delta_hat[w, 0:2].ravel(), f.series.delta_ideal[w, 0:2].ravel())


def z_share(f: Flight) -> float | None:
    w = window(f) if uses_nn(f) else None
    if w is None:
        return None
    return float(f.series.delta_hat[w, 2].mean() / f.series.delta_ideal[w, 2].mean())


def added(f: Flight, calm: Flight) -> tuple[float, float] | None:
    """(RMS |D| [m/s^2], share of D the NN takes up) against the calm flight; None without an NN or
    a common window."""
    w = window(f, calm) if uses_nn(f) else None
    if w is None:
        return None
    n = len(w)
    d = f.series.delta_ideal[:n][w] - calm.series.delta_ideal[:n][w]
    e = f.series.delta_hat[:n][w] - calm.series.delta_hat[:n][w]
    return rms(np.linalg.norm(d, axis=1)), taken_up(e, d)


def taken_up(estimate: np.ndarray, target: np.ndarray) -> float:
    """1 - sum|estimate - target|^2 / sum|target|^2 (about zero, not the mean)."""
    return float(1.0 - np.sum((estimate - target) ** 2) / np.sum(target ** 2))
