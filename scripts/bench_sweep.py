#!/usr/bin/env python3
"""Throughput of a 200-flight offline sweep on Ray, with --workers 1 and --workers 2 in one run.

    .venv/bin/python scripts/bench_sweep.py [--flights 200] [--duration 20] [--workers 1 2]

First one flight's wall time without Ray (the mean over --reference flights of the same table, run
in this process after a warm-up), then the whole sweep per worker count: Ray's start, the flights
(first submission to last row written), Ray's shutdown. Prints flights per second, the speed-up of
each worker count over the first, the sweep's wall against (flights x one flight's wall / workers),
and Ray's overhead per flight: (workers x flights phase - sum of the flights' own wall) / flights.
Numbers for docs/sweeps.md; timing is never asserted in tests.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from quad_offline.experiments import run_offline
from quad_run.paths import CONFIG_DIR
from quad_studies.sweep.engine import Engine
from quad_studies.sweep.flight import OFFLINE
from quad_studies.sweep.plan import plan
from quad_studies.sweep.spec import load_spec
from quad_offline.analysis.sweep_store import ResultStore

SPEC = """configs: [{config}]
duration: {duration}
controllers: [case1, baseline]
grid:
  simulator.scenario.initial_mass_scale: [0.9, 1.0, 1.1, 1.2]
sample:
  method: lhs
  count: {count}
  seed: 7
  axes:
    trajectory_generator.period: [7.0, 20.0]
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--flights", type=int, default=200, help="flights per sweep (a multiple of 8)")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time of each flight [s]")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--reference", type=int, default=10, help="flights timed without Ray")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    spec_file = tmp / "spec.yaml"
    spec_file.write_text(SPEC.format(config=CONFIG_DIR / "paper_T10.yaml", duration=args.duration,
                                     count=args.flights // 8))
    tasks = plan(load_spec(spec_file), OFFLINE, tmp)
    print(f"{len(tasks)} flights of {args.duration:g} s simulated time each (paper_T10, case1 and baseline)")
    run_offline(tasks[0].cfg, None)  # warm-up: imports, numba cache
    step = max(1, len(tasks) // args.reference)
    sample = tasks[::step][:args.reference]
    t0 = time.perf_counter()
    for task in sample:
        run_offline(task.cfg, None)
    one = (time.perf_counter() - t0) / len(sample)
    print(f"one flight without Ray: {one * 1000:.1f} ms (mean of {len(sample)})")
    base = None
    for workers in args.workers:
        store = ResultStore(tmp / f"w{workers}", [t.key for t in tasks])
        start = time.perf_counter()
        with Engine(workers, None) as engine:
            up = time.perf_counter()
            engine.run(tasks, store.add)
            flown = time.perf_counter()
        end = time.perf_counter()
        whole = end - start
        rate = len(tasks) / whole
        base = base or rate
        own = sum(r["task_s"] for r in store.rows.values())
        overhead = (workers * (flown - up) - own) / len(tasks)
        ideal = len(tasks) * one / workers
        print(f"--workers {workers}: whole sweep {whole:.1f} s (Ray start {up - start:.1f} s, flights "
              f"{flown - up:.1f} s, shutdown {end - flown:.1f} s); {rate:.2f} flights/s, {rate / base:.2f}x "
              f"--workers {args.workers[0]}; whole / (flights x one flight / workers) = {whole / ideal:.2f} "
              f"(flights phase alone {(flown - up) / ideal:.2f}); Ray's overhead {overhead * 1000:.1f} ms "
              f"per flight; mean flight in a worker {own / len(tasks) * 1000:.1f} ms")


if __name__ == "__main__":
    main()
