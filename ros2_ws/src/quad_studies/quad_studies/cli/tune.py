#!/usr/bin/env python3
"""Tune a controller's gains with Optuna over a SPEC's scenario set, trials flown on Ray (docs/sweeps.md).

    .venv/bin/python scripts/tune.py config/sweeps/tune_case1.yaml --trials 24 --out runs/tune [--workers N]
                                     [--address ADDR] [--parallel K]

The SPEC is a sweep SPEC with a ``tune`` section (quad_studies.sweep.tune). Writes OUT/best.yaml (the
base config with the controller's overrides and the best gains: a ROS 2 parameter file
scripts/launch.py and scripts/simulate.py accept), OUT/trials.csv (every trial: gains, objective,
state) and OUT/history.png. The study is kept in OUT/study.journal: the same command again continues
it (finished trials kept, interrupted ones flown again, new ones asked up to --trials in all). A bad
SPEC is one line and exit status 2 before any flight; Ctrl-C exits 130 with a line saying how to go on.
"""
from __future__ import annotations

import argparse
import csv
import os
import sys
from pathlib import Path

import optuna
import yaml
from optuna.trial import TrialState

from quad_msgs_py.parameters import ConfigError, ParameterError
from quad_msgs_py.run_status import disk_full
from quad_launcher.graph import prepare
from quad_studies.sweep.engine import Engine, EngineError
from quad_studies.sweep.flight import OFFLINE
from quad_studies.sweep.plan import plan
from quad_studies.sweep.spec import SpecError, load_spec
from quad_studies.sweep.tune import (JOURNAL, fingerprint, history_figure, load_tune, objective, open_study,
                                 scenario_keys, scenario_spec, trial_overrides)

EXIT_OK, EXIT_FAILED, EXIT_CONFIG, EXIT_INTERRUPTED = 0, 1, 2, 130
optuna.logging.set_verbosity(optuna.logging.WARNING)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("spec", help="sweep SPEC with a tune section")
    ap.add_argument("--trials", type=int, required=True, help="Optuna trials")
    ap.add_argument("--out", default="runs/tune", help="output directory")
    ap.add_argument("--workers", type=int, help="flights at once (default: every CPU)")
    ap.add_argument("--address", help="join a Ray cluster (as scripts/sweep.py)")
    ap.add_argument("--parallel", type=int, help="trials per batch (default: the engine's CPUs)")
    ap.add_argument("--ray-temp-dir", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    for name in ("trials", "workers", "parallel"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            ap.error(f"--{name} {getattr(args, name)}: allowed 1 or more")
    out = Path(args.out)
    try:
        return tune_study(args, out)
    except SpecError as exc:
        print(f"tune.py: {args.spec}: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except OSError as exc:
        if not disk_full(exc):
            raise
        print(f"tune.py: disk full under {out} ({os.strerror(exc.errno)}); the trials told before stay in "
              f"{out / JOURNAL}; make room and run the same command again to continue the study", file=sys.stderr)
        return EXIT_FAILED


def tune_study(args: argparse.Namespace, out: Path) -> int:
    """The study of ``args``: its trials, then trials.csv, history.png and best.yaml; the exit status."""
    spec = load_spec(args.spec)
    tune = load_tune(spec)
    scenarios = scenario_spec(spec, tune)
    keys = scenario_keys(scenarios, tune, out)
    study = open_study(out, tune, fingerprint(tune, keys))
    left = [t for t in study.trials if t.state == TrialState.RUNNING]  # an interrupted run's trials
    for t in [t for t in left if set(t.params) != set(tune.params)]:  # stopped before its gains were drawn
        study.tell(t.number, state=TrialState.FAIL)
    left = [(t.number, t.params) for t in left if set(t.params) == set(tune.params)]
    if study.trials:
        print(f"[tune] continuing the study in {out / JOURNAL}: {len(study.trials) - len(left)} trials finished, "
              f"{len(left)} interrupted ones fly again, {max(0, args.trials - len(study.trials))} new", file=sys.stderr)

    def finished() -> int:
        return sum(t.state.is_finished() for t in study.trials)

    try:
        if left or len(study.trials) < args.trials:  # a finished study starts no cluster
            with Engine(args.workers, args.address, args.ray_temp_dir) as engine:
                batch = args.parallel or engine.limit(OFFLINE)
                while left or len(study.trials) < args.trials:
                    todo, left = left[:batch], left[batch:]
                    while len(todo) < batch and len(study.trials) < args.trials:
                        trial = study.ask()
                        todo.append((trial.number, {n: trial.suggest_float(n, p.low, p.high, log=p.log)
                                                    for n, p in tune.params.items()}))
                    tasks, owner = [], {}
                    for number, values in todo:
                        for task in plan(scenarios, OFFLINE, out, trial_overrides(values)):
                            if task.key not in owner:
                                tasks.append(task)
                            owner.setdefault(task.key, []).append(number)
                    rows: dict[int, list[dict]] = {number: [] for number, _ in todo}
                    engine.run(tasks, lambda row: [rows[n].append(row) for n in owner[row["key"]]])
                    for number, _ in todo:
                        value = objective(rows[number], tune)
                        if value is None:  # a scenario diverged (or failed): a failed trial
                            study.tell(number, state=TrialState.FAIL)
                        else:
                            study.tell(number, value)
                    print(f"[tune] {finished()}/{args.trials} trials ({len(keys)} flights each), best "
                          f"{study.best_value if any(t.state == TrialState.COMPLETE for t in study.trials) else '-'}",
                          file=sys.stderr)
    except EngineError as exc:
        print(f"tune.py: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except KeyboardInterrupt:
        print(f"\n[tune] interrupted: {finished()} of {args.trials} trials finished in {out / JOURNAL}; run the "
              f"same command again to continue the study", file=sys.stderr)
        return EXIT_INTERRUPTED
    with (out / "trials.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["trial", *tune.params, "objective", "state"])
        for t in study.trials:
            writer.writerow([t.number, *(repr(t.params.get(n)) for n in tune.params), t.value, t.state.name])
    history_figure(study, tune, out / "history.png")
    complete = [t for t in study.trials if t.state == TrialState.COMPLETE]
    if not complete:
        print("[tune] every trial failed (diverged): no best parameters", file=sys.stderr)
        return EXIT_FAILED
    best = study.best_trial
    overrides = [*spec.common, *spec.controllers[tune.controller], *trial_overrides(best.params)]
    try:
        setup = prepare(spec.configs[0], overrides, {}, with_recorder=False)
    except (ConfigError, ParameterError) as exc:
        print(f"tune.py: best parameters: {exc}", file=sys.stderr)
        return EXIT_FAILED
    label = "median" if tune.quantile == 0.5 else f"q{tune.quantile:g}"
    (out / "best.yaml").write_text(
        f"# written by scripts/tune.py: {spec.configs[0].name} + controller '{tune.controller}' + the best of "
        f"{len(study.trials)} trials\n# (trial {best.number}: {label} |{tune.metric}| = {best.value!r} over "
        f"{len(keys)} scenarios of {spec.path.name})\n" + yaml.safe_dump(setup.tree, sort_keys=False))
    print(f"[tune] best trial {best.number}: {best.params} -> {best.value!r}; parameters {out / 'best.yaml'}",
          file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
