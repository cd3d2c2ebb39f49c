#!/usr/bin/env python3
"""The scale curve of a fleet: ticks per second and peak memory for N vehicles on one lockstep, per
layout, with ratios to N = 1. Prints numbers, asserts nothing (docs/fleets.md).

    .venv/bin/python scripts/bench_fleet.py [--vehicles 1 2 4 8] [--duration 10] [--layouts composed processes]

Each run is ``scripts/launch.py --fleet`` on N copies of config/paper_T10.yaml (the article's MRAC,
calm air) with its bag, its own process tree sampled every 0.2 s: the peak of the summed resident
memory of the run's processes (the launcher excluded: it reads the bag afterwards). The lockstep's
speed is the fleet's ticks per wall second from tick 0: every vehicle's ticks over its ``wall_s``
(metrics.json), the vehicles all on one tick, summed over them for the vehicle-ticks per second.
The CPU seconds of the run's processes by what they hold (the whole graph; the simulators and
recorders; the control nodes) show where the time goes.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
import yaml

from quad_launcher.fork import process_name

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "paper_T10.yaml"


def measure(layout: str, n: int, duration: float, tmp: Path) -> dict:
    out = tmp / f"{layout}_{n}"
    fleet = tmp / f"fleet_{n}.yaml"
    fleet.write_text(yaml.safe_dump({"fleet": {"vehicles": [{"namespace": f"/uav{i + 1}", "config": [str(CONFIG)]}
                                                            for i in range(n)]}}))
    cmd = [sys.executable, str(ROOT / "scripts" / "launch.py"), "--fleet", str(fleet), "--duration", repr(duration),
           "--progress-step", "1", "--out", str(out), *(["--composed"] if layout == "composed" else [])]
    start = time.monotonic()
    log = tmp / f"{layout}_{n}.log"
    with log.open("w") as stderr:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=stderr)
    root, peak, processes, cpu = psutil.Process(proc.pid), 0.0, 0, {}
    while proc.poll() is None:
        try:
            children = root.children(recursive=True)
            processes = max(processes, len(children))
            peak = max(peak, sum(p.memory_info().rss for p in children) / 2**20)
            for p in children:
                times = p.cpu_times()
                cpu[p.pid] = (role(p), times.user + times.system)
        except psutil.Error:
            pass
        time.sleep(0.2)
    if not (out / "metrics.json").is_file():
        raise SystemExit(f"bench_fleet.py: {layout} N={n} wrote no metrics (exit {proc.returncode}): "
                         + " | ".join(log.read_text().splitlines()[-5:]))
    metrics = json.loads((out / "metrics.json").read_text())
    vehicles = metrics["vehicles"].values()
    shutil.rmtree(out, ignore_errors=True)
    wall = max(v["wall_s"] for v in vehicles)
    ticks = min(v["ticks"] for v in vehicles)
    by_role: dict[str, float] = {}
    for name, seconds in cpu.values():
        by_role[name] = by_role.get(name, 0.0) + seconds
    return {"status": metrics["status"], "ticks_per_s": ticks / wall, "vehicle_ticks_per_s": n * ticks / wall,
            "peak_mb": peak, "processes": processes, "run_wall_s": time.monotonic() - start,
            "cpu_s": {name: round(seconds, 1) for name, seconds in sorted(by_role.items())}}


def role(process: psutil.Process) -> str:
    """What a process of a fleet's run holds: every node (composed), the simulators and recorders, or
    one control node."""
    name = process.name()  # as the launcher names its children (quad_launcher.fork)
    if name not in (process_name("graph"), process_name("simulators")):
        return "control nodes"
    return "simulators+recorders" if name == process_name("simulators") else "graph"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time of each run [s]")
    ap.add_argument("--layouts", nargs="+", default=["composed", "processes"], choices=["composed", "processes"])
    ap.add_argument("--json", help="write the numbers here as JSON")
    args = ap.parse_args()
    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for layout in args.layouts:
            for n in args.vehicles:
                print(f"[bench_fleet] {layout} N={n}", file=sys.stderr, flush=True)
                results[f"{layout}/{n}"] = measure(layout, n, args.duration, Path(tmp))
    print(f"{'run':14s} {'status':8s} {'procs':>5s} {'ticks/s':>8s} {'vehicle-ticks/s':>16s} {'peak MB':>8s}"
          f" {'ticks/s / N=1':>14s} {'peak / N=1':>11s}")
    for layout in args.layouts:
        first = results[f"{layout}/{args.vehicles[0]}"]
        for n in args.vehicles:
            r = results[f"{layout}/{n}"]
            print(f"{layout + '/' + str(n):14s} {r['status']:8s} {r['processes']:5d} {r['ticks_per_s']:8.0f} "
                  f"{r['vehicle_ticks_per_s']:16.0f} {r['peak_mb']:8.0f} {r['ticks_per_s'] / first['ticks_per_s']:14.3f}"
                  f" {r['peak_mb'] / first['peak_mb']:11.3f}  cpu s: "
                  + ", ".join(f"{k} {v:g}" for k, v in r["cpu_s"].items()))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
