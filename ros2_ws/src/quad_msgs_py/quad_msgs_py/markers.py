"""The vehicle's path and its reference for 3D views (ours; output only, no node computes from it).

:class:`PathTrail` keeps the flown and the reference positions every ``markers_path_step`` of sim
time over the latest ``markers_path_window`` and says when the next /quad/viz/path message is due (every 1 / ``markers_rate`` s of sim time);
quad_msgs_py.codecs.encode_path_markers turns it into a visualization_msgs/MarkerArray. Decided on
sim time only, so the same run gives the same messages in both launcher layouts.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from quad_msgs_py.codecs import NS_PER_S
from quad_msgs_py.parameters import spec


@dataclass
class PathMarkerParams:
    """The position controller's /quad/viz/path output."""

    markers_rate: float = spec(2.0, minimum=0.0, unit="Hz")  # /quad/viz/path messages per second of sim time; 0: none
    markers_path_step: float = spec(0.05, exclusive_minimum=0.0, unit="s")  # sim time between the path's points
    # Sim time of path each message shows, the latest (ours): a whole hour's path in every message
    # would make the bag grow with the square of the run's length.
    markers_path_window: float = spec(120.0, exclusive_minimum=0.0, unit="s")


class PathTrail:
    """Flown and reference positions (world frame) sampled on sim time: the latest
    ``markers_path_window`` of them."""

    def __init__(self, params: PathMarkerParams) -> None:
        self.step_ns = round(params.markers_path_step * NS_PER_S)
        self.period_ns = round(NS_PER_S / params.markers_rate) if params.markers_rate > 0 else 0
        kept = max(1, math.floor(params.markers_path_window / params.markers_path_step + 1e-9) + 1)
        self._points: deque[np.ndarray] = deque(maxlen=kept)  # rows (X, Y, Z, X_d, Y_d, Z_d)
        self._next_point = self._next_message = 0

    def add(self, stamp: int, position: np.ndarray, reference: np.ndarray) -> bool:
        """Offer tick ``stamp``'s position and reference [m]; True when a message is due now."""
        if not self.period_ns:
            return False
        if stamp >= self._next_point:
            self._points.append(np.concatenate((position[:3], reference[:3])))
            self._next_point = stamp + self.step_ns
        if stamp < self._next_message:
            return False
        self._next_message = stamp + self.period_ns
        return True

    def lines(self) -> tuple[np.ndarray, np.ndarray]:
        """(flown (m, 3), reference (m, 3)): the window's points."""
        rows = np.array(self._points).reshape(-1, 6)
        return rows[:, :3], rows[:, 3:]
