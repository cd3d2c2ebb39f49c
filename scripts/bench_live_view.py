#!/usr/bin/env python3
"""What a connected Foxglove viewer costs the graph (a benchmark, not a test).

For each layout (composed: one process; processes: one per node), in one sitting, the graph on the
scenario (scripts/launch.py, recorder on), ``--rounds`` times in turn: without a live view, with
the server but no viewer (--foxglove), with a viewer connected (--foxglove and
tests/foxglove_client.py in a process of its own, subscribed to every topic and reading everything,
as a Foxglove app does); then once more without. Prints the real-time factors, the ratio of the
mean rtf with a viewer over the mean rtf without, and how many messages the viewer got of those
published (the rest came before it subscribed, or it dropped them: docs/live_view.md). The viewer
connects as soon as the server listens, a few milliseconds before tick 0 in the composed layout.

    .venv/bin/python scripts/bench_live_view.py [--duration 65] [--rounds 1] [--layouts ...] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quad_run.paths import ROOT  # the tree whose packages run: scripts/dev/bench_against.py

VIEWER = ROOT / "tests" / "foxglove_client.py"  # the test suite's protocol client: no project code
KINDS = ("without", "served", "viewer")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def flight(layout: str, config: str, duration: float, kind: str, work: Path) -> dict:
    """One launch.py run: its status.json, and with a viewer what the viewer got."""
    out = work / f"{layout}_{kind.replace(' ', '_')}_{time.monotonic_ns()}"
    port = free_port()
    live = ["--foxglove", str(port)] if kind in ("served", "viewer") else []
    cmd = [sys.executable, str(ROOT / "scripts" / "launch.py"), "--config", config, "--duration", str(duration),
           "--out", str(out), *(["--composed"] if layout == "composed" else []), *live]
    viewer = None
    launch = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if kind == "viewer":  # it retries until the recorder's server listens
        viewer = subprocess.Popen([sys.executable, str(VIEWER), "--port", str(port)], stdout=subprocess.PIPE, text=True)
    _, err = launch.communicate()
    got = json.loads(viewer.communicate()[0]) if viewer is not None else None
    if not (out / "status.json").is_file():
        raise RuntimeError(f"launch.py failed ({launch.returncode}): {err[-2000:]}")
    status = json.loads((out / "status.json").read_text())
    return {"status": status, "viewer": got, "recorded": sum(json.loads((out / "metrics.json").read_text())
                                                             .get("published", {}).values())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=str(ROOT / "config" / "paper_T10.yaml"), help="the scenario")
    ap.add_argument("--duration", type=float, default=65.0, help="simulated time of each run [s]")
    ap.add_argument("--rounds", type=int, default=1, help="runs of each kind, in turn (the machine's noise)")
    ap.add_argument("--layouts", nargs="+", default=["composed", "processes"], choices=["composed", "processes"])
    ap.add_argument("--json", help="write the results here as JSON")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_live_view_") as tmp:
        for layout in args.layouts:
            runs: dict[str, list[dict]] = {kind: [] for kind in KINDS}
            for _ in range(args.rounds):
                for kind in KINDS:
                    runs[kind].append(flight(layout, args.config, args.duration, kind, Path(tmp)))
            runs["without"].append(flight(layout, args.config, args.duration, "without", Path(tmp)))
            rtf = {kind: [run["status"]["rtf"] for run in kind_runs] for kind, kind_runs in runs.items()}
            mean = {kind: sum(values) / len(values) for kind, values in rtf.items()}
            got = [(run["viewer"]["messages"], run["recorded"]) for run in runs["viewer"]]
            row = {"layout": layout, "rtf": rtf, "viewer_over_without": mean["viewer"] / mean["without"],
                   "served_over_without": mean["served"] / mean["without"], "viewer_got_of_published": got,
                   "statuses": sorted({r["status"]["status"] for kind_runs in runs.values() for r in kind_runs})}
            rows.append(row)
            print(f"{layout:9s} rtf without " + " ".join(f"{v:.2f}x" for v in rtf["without"])
                  + ", server only " + " ".join(f"{v:.2f}x" for v in rtf["served"])
                  + ", viewer connected " + " ".join(f"{v:.2f}x" for v in rtf["viewer"])
                  + f": viewer / without {row['viewer_over_without']:.3f} (server only "
                  f"{row['served_over_without']:.3f}); the viewer got "
                  + ", ".join(f"{n} of {m}" for n, m in got) + f" messages published; statuses {row['statuses']}",
                  flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
