"""Small statistics of the generated docs (reproduction, robustness)."""
from __future__ import annotations

import numpy as np


def ise(err: np.ndarray, dt: float) -> float:
    """Integral of the squared norm of the rows of ``err`` [unit^2 s]."""
    return float(np.sum(err * err) * dt)


def r_squared(estimate: np.ndarray, target: np.ndarray) -> float:
    """1 - SS_res / SS_tot (about the target's mean): the share of the target's variation covered."""
    return float(1.0 - np.sum((estimate - target) ** 2) / np.sum((target - target.mean()) ** 2))


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def tilt_deg(roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Angle of the thrust axis from the vertical, cos(tilt) = cos(roll) cos(pitch) [deg]."""
    return np.degrees(np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0)))
