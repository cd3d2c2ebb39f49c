"""The flights of docs/reproduction.md and the measures its sections take of them.

Every flight goes through the closed loop of scripts/simulate.py (quad_offline.closed_loop.ClosedLoop)
and its metrics (quad_offline.analysis.metrics.run_metrics); :class:`Reproduction` flies the experiment set
(quad_offline.experiments.EXPERIMENTS) on both configs once, for every section.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from quad_msgs_py import state as S
from quad_msgs_py.kinematics import inertial_velocity
from quad_offline.analysis.metrics import XY_WINDOW, TimeSeries, run_metrics
from quad_offline.analysis.stats import ise, r_squared, rms, tilt_deg  # noqa: F401 (the sections import them from here)
from quad_offline.closed_loop import ClosedLoop
from quad_offline.experiments import EXPERIMENTS
from quad_run.paths import CONFIG_DIR
from quad_run.run_config import RunConfig, load_run_config

CONFIGS = {"paper.yaml": CONFIG_DIR / "paper.yaml", "paper_T10.yaml": CONFIG_DIR / "paper_T10.yaml"}
T1, T10 = CONFIGS["paper.yaml"], CONFIGS["paper_T10.yaml"]
MASS_STEP = load_run_config(T10).simulator.scenario.event_time[0]  # the article's mass / inertia step [s]
ARTICLE_XY_REDUCTION = 16.62  # Fig. 5: "reduced via the NN-compensator by 16.62 %" [%]
# Lifting the rotor limits takes two switches: the plant's clamp and the motor mixer's (controller side).
NO_ROTOR_LIMITS = ("simulator.rotor_limits=false", "attitude_controller.rotor.speed_min=0.0",
                   "attitude_controller.rotor.speed_max=1.0e6")


@dataclass
class Flight:
    cfg: RunConfig
    loop: ClosedLoop  # after the run: the controllers hold their final adaptive weights
    series: TimeSeries
    metrics: dict

    @property
    def dt(self) -> float:
        return 1.0 / self.cfg.rates.attitude_rate

    def mask(self, lo: float, hi: float) -> np.ndarray:
        """Ticks with t in [lo, hi)."""
        t = self.series.t
        return (t >= lo - 1e-9) & (t < hi - 1e-9)


def fly(config: Path, overrides: Iterable[str] = (), duration: float | None = None) -> Flight:
    """One closed-loop run, as scripts/simulate.py runs it (the loop object is kept)."""
    cfg = load_run_config(config, list(overrides), duration)
    loop = ClosedLoop(cfg)
    result = loop.run()
    return Flight(cfg, loop, result.series, run_metrics(result.series, cfg, result.status, result.reason,
                                                       result.wall_s))


def experiment(config: Path, name: str, extra: Iterable[str] = ()) -> Flight:
    """An experiment of the article's set (quad_offline.experiments) with extra overrides."""
    return fly(config, [*EXPERIMENTS[name], *extra])


class Reproduction:
    """The experiment set flown on both configs (``main[config][experiment]``), and what the
    sections add: the yaw runs' metrics (the claims read them) and the figures to draw
    (file name -> plot(path))."""

    def __init__(self) -> None:
        self.main = {label: {name: experiment(path, name) for name in EXPERIMENTS}
                     for label, path in CONFIGS.items()}
        self.yaw: dict[tuple[str, str], dict] = {}  # (yaw_d label, initial yaw label) -> metrics
        self.figures: dict[str, Callable[[Path], None]] = {}

    def m(self, config: str, name: str) -> dict:
        return self.main[config][name].metrics


def world_velocity(state: np.ndarray) -> np.ndarray:
    """(n, 3) R V^b per row (quad_msgs_py.kinematics.inertial_velocity)."""
    out, row = np.empty((len(state), 3)), np.empty(3)
    for k in range(len(state)):
        inertial_velocity(state[k], row)
        out[k] = row
    return out


def controller_error(series: TimeSeries) -> np.ndarray:
    """(n, 6) e_ref = x_p - x_ref as the position controller formed it at tick k (row k of
    series.x_ref is the x_ref tick k used; quad_mrac.mrac_law.mrac_step)."""
    v = world_velocity(series.state)
    x_p = np.column_stack([series.state[:, S.X], v[:, 0], series.state[:, S.Y], v[:, 1],
                           series.state[:, S.Z], v[:, 2]])
    return x_p - series.x_ref


def model_lag_ise(f: Flight) -> float:
    """ISE over the eight of the reference model's X, Y (x_ref of each tick) against r [m^2 s]: what
    (12) alone costs, whatever the controller does."""
    eight = f.mask(*XY_WINDOW)
    return ise(f.series.x_ref[eight][:, [0, 2]] - f.series.reference[eight, 0:2], f.dt)


def pct(new: float, old: float) -> float:
    """Reduction of ``new`` against ``old`` [%]."""
    return 100.0 * (1.0 - new / old)
