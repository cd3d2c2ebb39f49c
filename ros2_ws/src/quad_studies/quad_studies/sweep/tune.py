"""Gain tuning with Optuna over a SPEC's scenario set, trials flown on Ray (ours; docs/sweeps.md).

The SPEC's ``tune`` section names the controller, the gains and their ranges, and the objective:

    tune:
      controller: case1                      # one of the SPEC's controllers
      metric: xy_ise                         # a metric of metrics.json
      aggregate: median                      # median, or q0.9 (a quantile) over the scenarios
      direction: minimize                    # or maximize
      seed: 0                                # Optuna's sampler (TPE)
      params:
        position_controller.nn.gamma_w: {low: 1.0, high: 100.0, log: true}

A trial flies every scenario of the SPEC's run table (its axes) for the controller with the trial's
gains; the objective is the aggregate of |metric| over them (the Z errors are signed). A scenario that
diverges, fails or lacks the metric makes the trial a failure (Optuna's FAIL state), never a value.
Trials go in batches of ``parallel`` (default: the engine's CPUs): every flight of a batch is in
flight at once, then the batch is told to the study.

The study lives in OUT/study.journal (Optuna's JournalStorage on a file), so running the same
command again continues it: finished trials are kept, trials an interrupted run left running are
flown again with the gains they had drawn, and new trials are asked until there are ``--trials``.
The journal records a fingerprint of the scenario set and the tune section; another SPEC on the same
OUT is refused rather than mixed in.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from quad_studies.sweep.flight import OFFLINE
from quad_studies.sweep.plan import plan
from quad_studies.sweep.spec import SweepSpec, check_axis, need, override

METRICS = ("xy_ise", "xy_ise_ref", "z_err_30_35", "z_err_60_65", "delta_rms_err", "max_tilt_deg",
           "max_thrust_to_weight")
DIRECTIONS = ("minimize", "maximize")
JOURNAL, STUDY, FINGERPRINT = "study.journal", "tune", "fingerprint"  # OUT's study: file, name, user attr


@dataclass(frozen=True)
class Param:
    low: float
    high: float
    log: bool


@dataclass(frozen=True)
class TuneSpec:
    controller: str
    metric: str
    quantile: float  # 0.5 for the median
    direction: str
    seed: int
    params: dict[str, Param]


def load_tune(spec: SweepSpec) -> TuneSpec:
    """The SPEC's ``tune`` section, checked (SpecError naming the field)."""
    raw = spec.raw.get("tune")
    need(isinstance(raw, dict), "tune", "expected a mapping with controller, metric, aggregate, params")
    controller = raw.get("controller", next(iter(spec.controllers)))
    need(controller in spec.controllers, "tune.controller",
          f"{controller!r} is not one of the SPEC's controllers: {', '.join(spec.controllers)}")
    metric = raw.get("metric", "xy_ise")
    need(metric in METRICS, "tune.metric", f"{metric!r}: allowed {', '.join(METRICS)}")
    aggregate = str(raw.get("aggregate", "median"))
    try:
        quantile = 0.5 if aggregate == "median" else float(aggregate.removeprefix("q"))
    except ValueError:
        quantile = math.nan
    need(aggregate == "median" or (aggregate.startswith("q") and 0.0 <= quantile <= 1.0), "tune.aggregate",
          f"{aggregate!r}: allowed median or qP with 0 <= P <= 1 (q0.9: the 90 % quantile)")
    direction = raw.get("direction", "minimize")
    need(direction in DIRECTIONS, "tune.direction", f"{direction!r}: allowed {', '.join(DIRECTIONS)}")
    seed = raw.get("seed", 0)
    need(isinstance(seed, int) and seed >= 0, "tune.seed", f"expected a whole number >= 0, got {seed!r}")
    params_raw = raw.get("params")
    need(isinstance(params_raw, dict) and bool(params_raw), "tune.params",
          "expected a non-empty mapping {NODE.PARAM: {low, high, log}}")
    params = {}
    for name, body in params_raw.items():
        where = f"tune.params.{name}"
        need(isinstance(body, dict) and {"low", "high"} <= set(body) <= {"low", "high", "log"}, where,
              "expected {low: L, high: H} (and log: true for a log scale)")
        low, high, log = body["low"], body["high"], bool(body.get("log", False))
        need(all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (low, high))
              and low < high and (low > 0 or not log), where,
              f"bad range [{low}, {high}]: finite, low < high (and low > 0 on a log scale)")
        need(name not in spec.axes, where, "is also an axis of the scenario set")
        for value in (float(low), float(high)):
            check_axis(name, value, where, spec.configs)
        params[name] = Param(float(low), float(high), log)
    return TuneSpec(controller, metric, quantile, direction, seed, params)


def scenario_spec(spec: SweepSpec, tune: TuneSpec) -> SweepSpec:
    """The SPEC reduced to the tuned controller: its run table is the scenario set."""
    return replace(spec, controllers={tune.controller: spec.controllers[tune.controller]})


def scenario_keys(scenarios: SweepSpec, tune: TuneSpec, out: Path) -> list[str]:
    """The keys of the scenario set's flights with every gain at the middle of its range (building
    them checks every flight: SpecError naming it)."""
    mid = {n: (p.low * p.high) ** 0.5 if p.log else (p.low + p.high) / 2 for n, p in tune.params.items()}
    return [t.key for t in plan(scenarios, OFFLINE, out, trial_overrides(mid))]


def fingerprint(tune: TuneSpec, keys: list[str]) -> str:
    """16 hex digits of SHA-256 over the tune section and the keys of the scenario set's flights."""
    text = json.dumps({"tune": dataclasses.asdict(tune), "scenarios": keys}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def drop_torn_tail(journal: Path) -> None:
    """A journal whose last write was cut short (a full disk) ends inside a line: drop that part, an
    operation that never completed (its trial stays RUNNING and flies again). Left there, the next
    run's first write joins it into one line that Optuna cannot read (JSONDecodeError, measured)."""
    data = journal.read_bytes() if journal.is_file() else b""
    if data and not data.endswith(b"\n"):
        os.truncate(journal, data.rfind(b"\n") + 1)


def open_study(out: Path, tune: TuneSpec, stamp: str):
    """OUT's study (created on the first run, loaded on later ones); SpecError if it was made for
    another SPEC. The sampler's seed is tune.seed plus the trials already there, so a continued study
    does not draw its first trials' gains again."""
    import optuna
    from optuna.storages.journal import JournalFileBackend
    out.mkdir(parents=True, exist_ok=True)
    drop_torn_tail(out / JOURNAL)
    storage = optuna.storages.JournalStorage(JournalFileBackend(str(out / JOURNAL)))
    study = optuna.create_study(study_name=STUDY, storage=storage, load_if_exists=True, direction=tune.direction)
    known = study.user_attrs.get(FINGERPRINT)
    need(known in (None, stamp), "tune",
         f"{out / JOURNAL} holds a study of another SPEC or tune section (fingerprint {known}, this one "
         f"{stamp}): give another --out")
    if known is None:
        study.set_user_attr(FINGERPRINT, stamp)
    study.sampler = optuna.samplers.TPESampler(seed=tune.seed + len(study.trials))
    return study


def trial_overrides(values: dict[str, float]) -> tuple[str, ...]:
    return tuple(override(name, value) for name, value in values.items())


def objective(rows: list[dict[str, Any]], tune: TuneSpec) -> float | None:
    """The aggregate of |metric| over a trial's scenarios; None (a failed trial) if any scenario did
    not reach ``done`` or lacks the metric."""
    values = [r.get(tune.metric) for r in rows]
    if any(r["status"] != "done" for r in rows) or any(v is None or not math.isfinite(v) for v in values):
        return None
    return float(np.quantile(np.abs(values), tune.quantile))


def history_figure(study, tune: TuneSpec, path: Path) -> None:
    """Objective of every trial (failures marked at the bottom) and the best so far."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.trial import TrialState
    trials = sorted(study.trials, key=lambda t: t.number)
    done = [(t.number, t.value) for t in trials if t.state == TrialState.COMPLETE]
    failed = [t.number for t in trials if t.state == TrialState.FAIL]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    if done:
        n, v = np.array(done).T
        best = np.minimum.accumulate(v) if tune.direction == "minimize" else np.maximum.accumulate(v)
        ax.scatter(n, v, s=14, label="trial")
        ax.step(n, best, where="post", color="C1", label="best so far")
        if failed:
            ax.scatter(failed, [min(v)] * len(failed), marker="x", color="C3", label="failed (diverged)")
    ax.set_xlabel("trial")
    label = "median" if tune.quantile == 0.5 else f"{tune.quantile:g} quantile"
    ax.set_ylabel(f"{label} of |{tune.metric}|")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)

