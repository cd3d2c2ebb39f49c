"""The article's experiment set (section 3.3), the comparators, and one offline run written to disk.

Each experiment is a list of ``--set`` overrides on top of a scenario config (paper.yaml or
paper_T10.yaml), so the offline runner and the graph's experiment command run the same six.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from quad_offline.analysis.metrics import TimeSeries, run_accumulator, run_record
from quad_offline.analysis.series_file import SeriesWriter
from quad_run.run_config import OFFLINE_PARAMS, RunConfig, params_tree

if TYPE_CHECKING:
    from quad_offline.closed_loop import ProgressCallback

EXPERIMENTS: dict[str, list[str]] = {
    "case1": ["position_controller.mode=case1"],
    "case2_zero": ["position_controller.mode=case2", "position_controller.case2.initial_gains=zero"],
    "case2_baseline": ["position_controller.mode=case2",
                       "position_controller.case2.initial_gains=baseline"],
    "baseline": ["position_controller.mode=baseline"],
    # "the PID-controllers of altitude, attitude and position from the ParrotMinidroneHover project"
    "pid": ["position_controller.mode=pid", "attitude_controller.mode=pid"],
    "pid_nn": ["position_controller.mode=pid_nn", "attitude_controller.mode=pid"],
}

LEARNING: dict[str, list[str]] = {  # case1 with a learning option of docs/learning.md
    # concurrent learning at the rate that flies every plant preset but rotor_failure; it reads the accelerometer
    "case1_cl": ["position_controller.mode=case1", "simulator.imu.publish=true", "position_controller.nn.init=random",
                 "position_controller.nn.concurrent=100", "position_controller.nn.gamma_c=0.01"],
}

COMPARATORS: dict[str, list[str]] = {  # the field's laws beside the article's (docs/controllers.md)
    "se3": ["position_controller.mode=se3", "attitude_controller.mode=se3"],
    # engaged at 5 s, the take-off time of config/paper_T10.yaml and of every preset, in the air, as
    # L1Quad's flight mode is entered (quad_mrac.l1_augmentation); a config with another take-off sets its own
    "l1_se3": ["position_controller.mode=l1_se3", "attitude_controller.mode=l1_se3",
               "position_controller.l1_se3.l1.engage_time=5.0", "attitude_controller.l1_se3.l1.engage_time=5.0"],
    # both loops incremental; the simulator publishes the accelerometer and rotor speeds they read
    "indi": ["position_controller.mode=indi", "attitude_controller.mode=indi", "simulator.imu.publish=true"],
    # indi until a rotor is found lost, then the relaxed hover on the remaining pair, the position
    # loop softer as the spin grows (docs/rotor_loss.md)
    "relaxed_hover": ["position_controller.mode=indi", "attitude_controller.mode=relaxed_hover",
                      "position_controller.indi.spin_knee=20.0", "simulator.imu.publish=true"],
}
LAWS = {**EXPERIMENTS, **LEARNING, **COMPARATORS}
"""Every law a study flies by name: the article's experiments, a learning option, then the comparators."""


SERIES_CHUNK = 10_000  # ticks of the series held at a time
_SAID: set[str] = set()


def _say_once(line: str) -> None:
    """``line`` on stderr, once per process (a sweep runs many flights)."""
    if line not in _SAID:
        _SAID.add(line)
        print(f"[offline] {line}", file=sys.stderr)


def run_offline(cfg: RunConfig, out: Path | None, progress: ProgressCallback | None = None) -> dict:
    """Run ``cfg`` through the closed loop; write out/series.npz and out/metrics.json (if ``out``).
    The series streams into the metrics and the file as it is flown: memory does not grow with the
    run's length."""
    from quad_offline.closed_loop import ClosedLoop  # its kernels compile on import: after the checks
    loop = ClosedLoop(cfg)
    for role in loop.python_steps:
        _say_once(f"the {role}'s step is not compiled (numba): the offline runner flies it as Python, "
                  "slower, with the same numbers")
    measured = run_accumulator(cfg)
    writer = SeriesWriter(out / "series.npz") if out is not None else None

    def into(piece: TimeSeries) -> None:
        measured.add(piece)
        if writer is not None:
            writer.add(piece)

    try:
        result = loop.run(progress, chunk=SERIES_CHUNK, into=into)
    finally:
        if writer is not None:
            writer.close()
    metrics = run_record(measured.result(), cfg, result.status, result.reason, result.wall_s)
    metrics["startup_s"] = result.startup_s
    if out is not None:
        (out / OFFLINE_PARAMS).write_text("# written by scripts/simulate.py: every parameter of this run\n"
                                          + yaml.safe_dump(params_tree(cfg), sort_keys=False))
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics
