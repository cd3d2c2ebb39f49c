#!/usr/bin/env python3
"""Benchmark of the numpy/numba core (no ROS): prints numbers, asserts nothing.

1. Wall time of the 65 s scenario at 1 kHz through the offline lockstep, per position mode
   (config/paper_T10.yaml: with the printed 1 s period the MRAC modes diverge after 6 s, see
   docs/reproduction.md, which would make their timing meaningless).
2. The cost of the scenario effects: case1 / mrac_nn per tick in calm air against Dryden turbulence
   plus noisy, delayed odometry (config/scenarios/dryden_moderate.yaml and noisy_sensors.yaml
   layered on --config), and the ratio (the issue's budget: at most 1.25).
3. Microseconds per call of each core step as the nodes call it from Python (one call per message).

    .venv/bin/python scripts/bench_core.py [--config FILE] [--repeat N] [--json FILE]

``--json``: the numbers also as JSON (``us_per_tick`` per experiment and scenario, ``per_call_us``
per step), as scripts/bench_against.py compares them between two trees.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from quad_offline.closed_loop import ClosedLoop
from quad_offline.experiments import EXPERIMENTS
from quad_run.run_config import load_run_config
from quad_msgs_py import state as S
from quad_msgs_py.run_status import RUNNING
from quad_run.paths import ROOT  # the tree whose packages run: scripts/dev/bench_against.py



def per_call_us(fn, n: int = 20000) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n * 1e6


def best_us_per_tick(configs: dict, repeat: int) -> dict[str, tuple[float, str]]:
    """Per config: the best wall time per tick of ``repeat`` offline runs, and the run's status.
    The configs take turns, so a change of the machine's load hits them alike."""
    best: dict = {}
    for _ in range(repeat):
        for name, cfg in configs.items():
            result = ClosedLoop(cfg).run()
            us = result.wall_s / len(result.series.t) * 1e6
            best[name] = min(best.get(name, (us, result.status)), (us, result.status))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=str(ROOT / "config" / "paper_T10.yaml"))
    ap.add_argument("--repeat", type=int, default=3, help="runs per mode; the best is shown")
    ap.add_argument("--json", help="write the numbers here as JSON")
    args = ap.parse_args()
    numbers: dict[str, dict[str, float]] = {"us_per_tick": {}, "per_call_us": {}}

    print(f"offline lockstep, {args.config}, best of {args.repeat}")
    print(f"{'experiment':16s} {'status':9s} {'ticks':>6s} {'wall [s]':>9s} {'us/tick':>8s} {'x real time':>12s}")
    for name, overrides in EXPERIMENTS.items():
        cfg = load_run_config(args.config, overrides)
        best = None
        for _ in range(args.repeat):
            result = ClosedLoop(cfg).run()
            best = result if best is None or result.wall_s < best.wall_s else best
        ticks = len(best.series.t)
        sim_s = ticks / cfg.rates.attitude_rate
        numbers["us_per_tick"][name] = best.wall_s / ticks * 1e6
        print(f"{name:16s} {best.status:9s} {ticks:6d} {best.wall_s:9.3f} "
              f"{best.wall_s / ticks * 1e6:8.2f} {sim_s / best.wall_s:12.1f}")

    scenarios = ROOT / "config" / "scenarios"
    disturbed = [args.config, scenarios / "dryden_moderate.yaml", scenarios / "noisy_sensors.yaml"]
    cost = best_us_per_tick({"calm": load_run_config(args.config), "noisy": load_run_config(disturbed)},
                            2 * args.repeat)
    (calm_us, calm_status), (noisy_us, noisy_status) = cost["calm"], cost["noisy"]
    numbers["us_per_tick"].update(calm=calm_us, disturbed=noisy_us)
    print(f"\nscenario cost, case1 / mrac_nn, best of {2 * args.repeat} taking turns:")
    print(f"  {'calm (' + Path(args.config).name + ')':44s} {calm_us:7.2f} us/tick  {calm_status}")
    print(f"  {'+ dryden_moderate + noisy_sensors':44s} {noisy_us:7.2f} us/tick  {noisy_status}")
    print(f"  {'ratio':44s} {noisy_us / calm_us:7.3f}")

    print("\nper call from Python (what a node pays per message), case1 / mrac_nn:")
    loop = ClosedLoop(load_run_config(args.config))
    loop.run()  # warm every kernel, leave the controllers in a flown state
    state = loop.simulator.measured.copy()
    ref, command = np.zeros(S.REF_SIZE), np.array([0.05, -0.05, 0.7, 0.8])
    loop.trajectory.sample(7.0, ref)
    u = loop.position.update(state, ref).copy()
    rotor_speeds = np.full(4, 1900.0)

    def plant() -> None:
        sim = loop.simulator
        sim.status, sim.k = RUNNING, 1000  # a tick after the first: the node pays its bookkeeping
        sim.step(rotor_speeds)

    steps = {
        "trajectory.sample": lambda: loop.trajectory.sample(7.0, ref),
        "position.update (case1)": lambda: loop.position.update(state, ref),
        "converter.convert": lambda: loop.converter.convert(u, state[S.YAW], ref[S.REF_YAW]),
        "attitude.update (mrac_nn)": lambda: loop.attitude.update(state, command),
        "mixer.mix": lambda: loop.mixer.mix(0.8, np.zeros(3)),
        "simulator.step": plant,
    }
    for name, fn in steps.items():
        numbers["per_call_us"][name] = us = per_call_us(fn)
        print(f"  {name:28s} {us:7.2f} us")
    if args.json:
        Path(args.json).write_text(json.dumps(numbers, indent=2) + "\n")


if __name__ == "__main__":
    main()
