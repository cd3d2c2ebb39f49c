#!/usr/bin/env python3
"""Wall time of scripts/analyze.py on one 65 s bag (target: at most 5 s), and where it goes.

    .venv/bin/python scripts/bench_analyze.py                    # records a 65 s bag first (composed)
    .venv/bin/python scripts/bench_analyze.py --bag runs/r1/bag  # an existing bag
    .venv/bin/python scripts/bench_analyze.py --repeat 5

Runs analyze.py as a user does (a fresh process: interpreter, imports, bag, metrics, figures,
report), once to warm the caches (numba, matplotlib fonts, page cache), then --repeat times, and
prints each run's wall and CPU time (its forked figure process included) and the stages analyze.py
reports, then the stages one by one, wall and CPU (start-up in a fresh process; open, the
TimeSeries, metrics, figures in this one). The load average is printed too: on a shared
machine the wall times grow with it, the CPU times much less.
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 5.0


def record(out: Path, config: str) -> Path:
    print(f"recording a 65 s bag into {out} (composed launcher) ...", file=sys.stderr, flush=True)
    start = time.perf_counter()
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "launch.py"), "--config", config, "--composed",
                          "--duration", "65", "--out", str(out)], stdout=subprocess.DEVNULL, cwd=ROOT)
    if res.returncode != 0:
        sys.exit(f"bench_analyze.py: launch.py exited {res.returncode}")
    print(f"recorded in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return out / "bag"


def analyze_once(bag: Path, out: Path) -> tuple[float, float, str]:
    """(wall s, CPU s of the child, its stderr)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze.py"), str(bag), "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        sys.exit(f"bench_analyze.py: analyze.py exited {res.returncode}: {res.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, res.stderr


def startup() -> tuple[float, float]:
    """(wall, CPU) of a process that starts Python and imports analyze.py's modules."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import quad_offline.cli.analyze"],
                   check=True, cwd=ROOT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter() - start, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


class Stopwatch:
    """Wall and CPU time of successive stages in this process."""

    def __init__(self) -> None:
        self.times: dict[str, tuple[float, float]] = {}
        self._mark()

    def _mark(self) -> None:
        self._wall, self._cpu = time.perf_counter(), time.process_time()

    def lap(self, name: str) -> None:
        self.times[name] = (time.perf_counter() - self._wall, time.process_time() - self._cpu)
        self._mark()


def stages(bag: Path, out: Path) -> dict[str, tuple[float, float]]:
    """The analysis' stages (wall, CPU): start-up in a fresh process, the rest in this one."""
    first = startup()
    from quad_offline.cli import analyze
    from quad_offline.analysis import bag_series as B
    from quad_offline.analysis import figures
    from quad_bag.reader import BagReader
    cfg, _ = analyze.bag_config(bag, None, [])
    watch = Stopwatch()
    reader = BagReader(bag)
    watch.lap("open (read file, summary)")
    series = B.series_from_bag(reader, cfg)
    watch.lap("index, stack, decode: TimeSeries")
    rec = B.RecordedRun(bag, series, B.last_run_status(reader), reader.counts(), reader.truncated, reader.problem)
    B.recorded_metrics(rec, cfg)
    watch.lap("status and metrics")
    figures.run_figures(series, out / "figures", "bench")
    watch.lap(f"{len(figures.RUN_FIGURES)} figures, one process")
    return {"interpreter and imports": first, **watch.times}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", help="an existing bag of a 65 s run (default: record one)")
    ap.add_argument("--config", default=str(ROOT / "config" / "paper_T10.yaml"), help="config of the recorded run")
    ap.add_argument("--out", help="where to record the bag (default: a temporary directory)")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs after the warm-up")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_analyze_") as tmp:
        work = Path(tmp)
        bag = Path(args.bag) if args.bag else record(Path(args.out) if args.out else work / "run", args.config)
        size = sum(f.stat().st_size for f in bag.glob("*.mcap")) if bag.is_dir() else bag.stat().st_size
        print(f"bag {bag}: {size / 1e6:.0f} MB")
        wall, cpu, _ = analyze_once(bag, work / "warm")
        print(f"warm-up run: wall {wall:.2f} s, CPU {cpu:.2f} s")
        walls = []
        for i in range(args.repeat):
            wall, cpu, err = analyze_once(bag, work / f"r{i}")
            walls.append(wall)
            said = "; ".join(m.group(1) for m in re.finditer(r"\[analyze\] [^:]+: (.*(?:read|figures) in [\d.]+ s)",
                                                             err))
            print(f"run {i + 1}: wall {wall:.2f} s, CPU {cpu:.2f} s ({said})")
        best, median = min(walls), sorted(walls)[len(walls) // 2]
        verdict = "within" if median <= TARGET_S else "OVER"
        print(f"analyze.py on one 65 s bag: median {median:.2f} s, best {best:.2f} s ({verdict} the {TARGET_S:g} s "
              f"target); load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        print("stages (wall / CPU):")
        for name, (wall, cpu) in stages(bag, work / "stages").items():
            print(f"  {name:32s} {wall:6.2f} s / {cpu:5.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
