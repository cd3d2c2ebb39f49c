#!/usr/bin/env python3
"""The article's experiment set through the node graph, one bag each, and the comparison report.

    .venv/bin/python scripts/compare.py                       # six 65 s runs, config/paper_T10.yaml
    .venv/bin/python scripts/compare.py --duration 20 --out runs/compare20 --only case1,pid
    .venv/bin/python scripts/compare.py --per-node --jobs 2   # one process per node, two runs at once

Each experiment of quad_offline.experiments.EXPERIMENTS (case1, case2_zero, case2_baseline, baseline,
pid, pid_nn: ``--set`` overrides of --config) runs through scripts/launch.py (composed layout unless
--per-node) into OUT/<experiment>/ (bag, params.yaml, metrics.json, logs); then scripts/analyze.py
reads the bags into OUT/report/ (report.md, <experiment>/metrics.json and figures). Every
configuration is validated before anything starts. Exit status: 0 when every run reached `done`
and the report is written; 1 when a run did not (the report still covers every bag there is);
2 for an invalid configuration or an existing OUT/<experiment>/bag; 128 + N after signal N (Ctrl-C,
SIGTERM: the running launchers get SIGINT, stop their graphs and close their bags; no report).
"""
from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Sequence


from quad_offline.cli import analyze
from quad_run.paths import DEFAULT_CONFIG, ROOT, RUNS_DIR
from quad_launcher.graph import LAUNCH_COMMAND, prepare
from quad_msgs_py.parameters import ConfigError, ParameterError
from quad_offline.experiments import EXPERIMENTS
from quad_msgs_py.run_status import EXIT_CONFIG, EXIT_FAILED, EXIT_OK

def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=str(DEFAULT_CONFIG), help="ROS 2 parameter YAML")
    ap.add_argument("--duration", type=float, help="simulated time of every run [s] (default: the config's)")
    ap.add_argument("--out", default=str(RUNS_DIR / "compare"), help="output directory")
    ap.add_argument("--per-node", action="store_true", help="one process per node (default: the composed layout)")
    ap.add_argument("--only", help="comma-separated experiments to run (default: all six)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                    help="override one parameter in every experiment (repeatable; as launch.py's --set, "
                         "'/**.PARAM=VALUE' for a value all nodes share)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at the same time (each has its own ROS domain)")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error("--jobs must be at least 1")
    if args.duration is not None and not args.duration > 0:
        ap.error(f"--duration must be > 0, got {args.duration}")
    return args


def selected(only: str | None) -> dict[str, list[str]]:
    if not only:
        return dict(EXPERIMENTS)
    names = [n.strip() for n in only.split(",") if n.strip()]
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        raise ConfigError(f"--only: unknown experiment '{unknown[0]}'; experiments are: {', '.join(EXPERIMENTS)}")
    return {n: EXPERIMENTS[n] for n in names}


def launch_command(args: argparse.Namespace, overrides: Sequence[str], out: Path) -> list[str]:
    cmd = [*LAUNCH_COMMAND, "--config", args.config, "--out", str(out)]
    cmd += [] if args.per_node else ["--composed"]
    cmd += ["--duration", repr(args.duration)] if args.duration is not None else []
    for text in [*overrides, *args.set]:
        cmd += ["--set", text]
    return cmd


class Runs:
    """The launcher processes, at most ``jobs`` at a time."""

    def __init__(self, jobs: int, live: bool) -> None:
        self.jobs, self.live = jobs, live  # live: the launcher's progress straight to our stderr
        self.running: dict[str, tuple[subprocess.Popen, float, list]] = {}  # name: process, start, its files
        self.codes: dict[str, int] = {}
        self.stopped = 0  # the signal that asked us to stop

    def on_signal(self, number: int, frame: object) -> None:
        self.stopped = self.stopped or number

    def start(self, name: str, cmd: list[str], out: Path) -> None:
        while len(self.running) >= self.jobs and not self.stopped:
            self.poll()
        if self.stopped:
            return
        out.mkdir(parents=True, exist_ok=True)
        files = [(out / "launch.json").open("w")] + ([] if self.live else [(out / "launch.log").open("w")])
        print(f"[compare] {name}: {' '.join(cmd[1:])}", file=sys.stderr, flush=True)
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=files[0],
                                stderr=None if self.live else files[1], cwd=ROOT)
        self.running[name] = (proc, time.monotonic(), files)

    def poll(self) -> None:
        time.sleep(0.2)
        for name, (proc, started, files) in list(self.running.items()):
            code = proc.poll()
            if code is not None:
                del self.running[name]
                for f in files:
                    f.close()
                self.codes[name] = code
                print(f"[compare] {name}: launch.py exited {code} after {time.monotonic() - started:.1f} s",
                      file=sys.stderr, flush=True)

    def wait(self) -> None:
        while self.running and not self.stopped:
            self.poll()

    def interrupt(self) -> None:
        """SIGINT to every running launcher (each stops its graph and closes its bag), then wait."""
        for proc, _, _ in self.running.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        while self.running:
            self.poll()


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    try:
        experiments = selected(args.only)
        for name, overrides in experiments.items():
            prepare(args.config, [*overrides, *args.set], {}, with_recorder=True)  # as launch.py validates
            if (out / name / "bag").exists():
                raise ConfigError(f"{out / name / 'bag'} exists already (choose a new --out)")
    except (ConfigError, ParameterError) as exc:
        print(f"compare.py: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    runs = Runs(args.jobs, live=args.jobs == 1)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, runs.on_signal)
    for name, overrides in experiments.items():
        runs.start(name, launch_command(args, overrides, out / name), out / name)
    runs.wait()
    if runs.stopped:
        runs.interrupt()
        print(f"[compare] stopped by {signal.Signals(runs.stopped).name}: no report", file=sys.stderr)
        return 128 + runs.stopped
    bags = [out / name / "bag" for name in experiments if (out / name / "bag").exists()]
    missing = [name for name in experiments if not (out / name / "bag").exists()]
    if missing:
        print(f"[compare] no bag for {', '.join(missing)} (see {out}/<experiment>/logs)", file=sys.stderr)
    if bags:
        analysis = analyze.parse_args([str(b) for b in bags] + ["--out", str(out / "report")])
        try:
            report = analyze.analyse(bags, out / "report", analysis)
        except analyze.AnalysisError as exc:
            print(f"compare.py: {exc}", file=sys.stderr)
            return EXIT_FAILED
        print(report)
    failed = {name: code for name, code in runs.codes.items() if code != 0}
    if failed:
        print(f"[compare] runs that did not reach 'done': {failed}", file=sys.stderr)
    return EXIT_FAILED if failed or not bags else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
