"""One task of a sweep: one flight, offline or through the launcher, to one results row (ours).

Runs in a Ray worker. The offline flight is quad_offline.experiments.run_offline on the
RunConfig the driver validated; the numba kernels load from the on-disk cache of quad_msgs_py.jit
once per worker process (Ray reuses a worker for the next task, so the imports and the loaded
machine code stay). A graph flight is a launcher run (``LAUNCH_COMMAND``) with its own leased ROS
domain and a bag, whose metrics.json becomes the row. A flight that diverges is a row with its
status; one that raises is a row with status ``failed`` and the reason: never a crashed sweep.
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quad_offline.analysis.sweep_store import FAILED
from quad_run.run_config import RunConfig

OFFLINE, GRAPH, COMPOSED = "offline", "graph", "composed"  # engines


@dataclass(frozen=True)
class FlightTask:
    """What a worker needs for one flight (picklable; no file of the driver is read offline)."""
    key: str
    identity: dict[str, Any]  # the row's leading columns: key, controller, config, axes, repeat
    cfg: RunConfig
    engine: str  # offline | graph | composed
    config: str  # base parameter file (graph engines only: the launcher reads it)
    overrides: tuple[str, ...]  # --set list (graph engines only)
    out: str  # this flight's output directory (graph engines only)


def _offline(task: FlightTask) -> dict[str, Any]:
    from quad_offline.experiments import run_offline
    return run_offline(task.cfg, None)


def _graph(task: FlightTask) -> dict[str, Any]:
    from quad_launcher.graph import LAUNCH_COMMAND
    out = Path(task.out)
    shutil.rmtree(out, ignore_errors=True)  # a flight cut short by an earlier interrupted sweep
    cmd = [*LAUNCH_COMMAND, "--config", task.config, "--out", str(out),
           "--duration", repr(task.cfg.simulator.duration)]
    cmd += [arg for text in task.overrides for arg in ("--set", text)]
    cmd += ["--composed"] if task.engine == COMPOSED else []
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    metrics_file = out / "metrics.json"
    if not metrics_file.is_file():
        tail = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
        raise RuntimeError(f"the launcher wrote no metrics.json: {tail}")
    return json.loads(metrics_file.read_text())


def _attempt() -> int:
    """Ray's attempt number of the running task: 0, or n after n retries (its worker died); 0 for a
    flight run outside Ray. Ray 2.61 has it on the core worker only (no public API; ray is pinned)."""
    import ray
    if not ray.is_initialized():
        return 0
    return ray._private.worker.global_worker.core_worker.get_current_task_attempt_number()


def run_flight(task: FlightTask) -> dict[str, Any]:
    """The results row of one flight: identity, every metric, task wall time, host, worker pid and
    Ray's attempt (1 or more: a worker died running this flight before)."""
    start = time.perf_counter()
    try:
        metrics = _graph(task) if task.engine in (GRAPH, COMPOSED) else _offline(task)
    except Exception as exc:  # a failed flight is a row, not a crashed sweep
        metrics = {"status": FAILED, "reason": f"{type(exc).__name__}: {exc}".splitlines()[0]}
    metrics = {k: v for k, v in metrics.items()  # a row holds scalars (no counts per topic, no window pair)
               if k != "config" and not isinstance(v, (dict, list, tuple))}  # the identity names the config
    return {**task.identity, **metrics, "task_s": time.perf_counter() - start,
            "host": socket.gethostname(), "pid": os.getpid(), "attempt": _attempt()}


def failed_row(task: FlightTask, reason: str) -> dict[str, Any]:
    """The row of a flight whose worker died (after Ray's retries) or that Ray could not run."""
    return {**task.identity, "status": FAILED, "reason": reason.splitlines()[0] if reason else FAILED}
