#!/usr/bin/env python3
"""Cost against run length: peak memory and speed of a short and a long run, offline and composed.
Prints numbers and ratios, asserts nothing.

    .venv/bin/python scripts/bench_length.py [--short 60] [--long 3600] [--layouts offline composed]

Each run is its own process tree (scripts/simulate.py, or scripts/launch.py --composed with its
bag), sampled every 0.2 s: the peak resident memory of the process that flies (the offline runner;
the composed graph with its recorder) and of the launcher, which reads the bag afterwards. Speed is
the run's own real-time factor (metrics.json: simulated time over the wall time from tick 0). The
ratios are long over short: at most 1.2 for memory, about 1 for speed, when cost is flat in length.
A long composed run writes a bag of about 190 MB per simulated minute (removed afterwards).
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

from quad_launcher.fork import process_name

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "paper_T10.yaml"


def command(layout: str, duration: float, out: Path) -> list[str]:
    if layout == "offline":
        return [sys.executable, str(ROOT / "scripts" / "simulate.py"), "--config", str(CONFIG), "--duration",
                repr(duration), "--quiet", "--out", str(out)]
    return [sys.executable, str(ROOT / "scripts" / "launch.py"), "--composed", "--config", str(CONFIG),
            "--duration", repr(duration), "--progress-step", "1", "--out", str(out)]


def role(process: psutil.Process, root: psutil.Process, layout: str) -> str | None:
    """What a process of the run's tree is: the offline runner, the launcher, the composed graph."""
    if process.pid == root.pid:
        return "runner" if layout == "offline" else "launcher"
    return "graph" if process.name() == process_name("graph") else None


def measure(layout: str, duration: float, tmp: Path) -> dict:
    out = tmp / f"{layout}_{duration:g}"
    start = time.monotonic()
    proc = subprocess.Popen(command(layout, duration, out), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    peak: dict[str, float] = {}
    root = psutil.Process(proc.pid)
    while proc.poll() is None:
        try:
            for p in (root, *root.children(recursive=True)):
                name = role(p, root, layout)
                if name is not None:
                    peak[name] = max(peak.get(name, 0.0), p.memory_info().rss / 2**20)
        except psutil.Error:
            pass
        time.sleep(0.2)
    metrics = json.loads((out / "metrics.json").read_text())
    bag = sum(f.stat().st_size for f in out.glob("bag/*")) / 2**20 if (out / "bag").is_dir() else 0.0
    shutil.rmtree(out, ignore_errors=True)
    return {"peak_mb": peak, "wall_s": time.monotonic() - start, "rtf": metrics["rtf"], "status": metrics["status"],
            "bag_mb": bag}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--short", type=float, default=60.0, help="the short run [s of sim time]")
    ap.add_argument("--long", type=float, default=3600.0, help="the long run [s of sim time]")
    ap.add_argument("--layouts", nargs="+", default=["offline", "composed"], choices=["offline", "composed"])
    ap.add_argument("--json", help="write the numbers here as JSON")
    args = ap.parse_args()
    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(dir=ROOT / "runs" if (ROOT / "runs").is_dir() else None) as tmp:
        for layout in args.layouts:
            for duration in (args.short, args.long):
                print(f"[bench_length] {layout} {duration:g} s", file=sys.stderr, flush=True)
                results[f"{layout}/{duration:g}"] = measure(layout, duration, Path(tmp))
    print(f"{'run':22s} {'status':8s} {'peak MB by process':34s} {'rtf':>7s} {'wall s':>7s} {'bag MB':>8s}")
    for name, r in results.items():
        peaks = ", ".join(f"{k} {v:.0f}" for k, v in sorted(r["peak_mb"].items()))
        print(f"{name:22s} {r['status']:8s} {peaks:34s} {r['rtf']:7.1f} {r['wall_s']:7.1f} {r['bag_mb']:8.0f}")
    print(f"\nlong ({args.long:g} s) over short ({args.short:g} s):")
    ratios = {}
    for layout in args.layouts:
        short, long = results[f"{layout}/{args.short:g}"], results[f"{layout}/{args.long:g}"]
        for process, mb in sorted(long["peak_mb"].items()):
            ratios[f"{layout}/{process}_peak_memory"] = mb / short["peak_mb"][process]
        ratios[f"{layout}/speed_per_sim_second"] = long["rtf"] / short["rtf"]
    for key, value in ratios.items():
        print(f"  {key:40s} {value:6.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"runs": results, "ratios": ratios}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
