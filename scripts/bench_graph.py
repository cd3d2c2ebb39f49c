#!/usr/bin/env python3
"""Speed of the node graph against the floor of its message path (a benchmark, not a test).

For each layout (composed: one process; processes: one per node) and each loop-rate pair, in one
sitting: the bare ring (quad_launcher.nodes.bare_ring: the same hops and messages, no work; composed:
with in-process delivery, as the composed graph), the graph on the article's scenario
(scripts/launch.py, config/paper_T10.yaml, 65 s), the ring again, and for the composed layout the
ring with every hop on DDS (its floor before in-process delivery);
prints the graph's real-time factor, its tick rate against the ring's (the mean of the two ring
runs), each node's mean compute time per tick (decode, core maths, encode; without publishing), and
the messages the recorder wrote against those the graph published (the loss per topic).
The recorder is on unless --no-recorder. --dds adds ring runs under FastDDS variants (transports,
publication mode) to show what they change.

    .venv/bin/python scripts/bench_graph.py [--duration 65] [--ring-ticks 20000] [--no-recorder] [--dds]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quad_msgs_py.topics import CONTROL_NODES, NODE_NAMES, SIMULATOR
from quad_launcher.domain import DomainLease
from quad_launcher.graph import RECORDER_MODULE, child_environment
from quad_launcher.supervisor import Child, stop_all
from quad_run.paths import ROOT  # the tree whose packages run: scripts/dev/bench_against.py

RING = ["-m", "quad_launcher.nodes.bare_ring"]
RATES = ((1000.0, 1000.0), (1000.0, 200.0))  # (attitude, position) [Hz]
DDS_VARIANTS = {  # name: environment of the ring's processes
    "default (SHM + UDPv4, synchronous publication)": {},
    "UDPv4 only": {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"},
    "SHM only": {"FASTDDS_BUILTIN_TRANSPORTS": "SHM"},
    "asynchronous publication": {"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"},
}


def ring(layout: str, ticks: int, position_rate: float, recorder: bool, work: Path,
         extra_env: dict[str, str] | None = None, in_process: bool = True) -> float:
    """Ticks per second of the bare ring (composed: in-process delivery, as the composed graph, unless
    ``in_process`` is False: every hop on DDS, the composed layout's floor before in-process delivery)."""
    with DomainLease() as lease:
        env = child_environment(lease.id, work / "ros_logs", extra_env)
        base = [sys.executable, *RING, "--ticks", str(ticks), "--position-rate", str(position_rate),
                *(["--recorder"] if recorder else [])]
        bag = work / f"ring_bag_{time.monotonic_ns()}"
        ros = ["--ros-args", "-p", "use_sim_time:=true"]
        children, lines = [], []
        keep = lambda name, line: lines.append(line)  # noqa: E731
        if layout == "composed":
            cmd = base + ["--composed", *(["--in-process"] if in_process else [])] + ros \
                + (["-p", f"recorder:bag:={bag}"] if recorder else [])
            children.append(Child("ring", cmd, env, work / "ring.log", keep))
        else:
            if recorder:
                children.append(Child("recorder", [sys.executable, "-m", RECORDER_MODULE, *ros, "-p", f"bag:={bag}"],
                                      env, work / "ring_recorder.log", keep))
            for name in (*CONTROL_NODES, SIMULATOR):
                children.append(Child(name, base + ["--node", name] + ros, env, work / f"ring_{name}.log", keep))
        try:
            children[-1].proc.wait(timeout=max(60.0, ticks / 100.0))
        except subprocess.TimeoutExpired:
            pass
        finally:
            stop_all(children, 5.0)
    result = next((json.loads(line) for line in lines if line.startswith('{"ticks"')), None)
    if result is None:
        print(f"bare ring ({layout}) failed: {[line for line in lines if 'error' in line.lower()][-3:]}", flush=True)
        return float("nan")
    return result["rate"]


def graph(layout: str, config: str, duration: float, position_rate: float, recorder: bool, work: Path) -> dict:
    """The graph's status.json and metrics.json of one launch.py run."""
    out = work / f"graph_{layout}_{int(position_rate)}_{time.monotonic_ns()}"
    cmd = [sys.executable, str(ROOT / "scripts" / "launch.py"), "--config", config, "--duration", str(duration),
           "--out", str(out),
           "--set", f"/**.position_rate={position_rate}", *(["--composed"] if layout == "composed" else []),
           *([] if recorder else ["--no-bag"])]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if not (out / "status.json").is_file():  # a diverged run still measures the graph
        raise RuntimeError(f"launch.py failed ({res.returncode}): {res.stderr[-2000:]}")
    return {"status": json.loads((out / "status.json").read_text()), "metrics": json.loads((out / "metrics.json").read_text())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    # config/paper.yaml's 1 s figure eight diverges at 6.1 s (the printed period is infeasible for the
    # Mambo); its 10 s-period twin flies all 65 s with the same loops and the same messages.
    ap.add_argument("--config", default=str(ROOT / "config" / "paper_T10.yaml"), help="the scenario")
    ap.add_argument("--duration", type=float, default=65.0, help="simulated time of each graph run [s]")
    ap.add_argument("--ring-ticks", type=int, default=20000, help="ticks of each bare-ring run")
    ap.add_argument("--layouts", nargs="+", default=["composed", "processes"], choices=["composed", "processes"])
    ap.add_argument("--no-recorder", action="store_true", help="graph and ring without the recorder")
    ap.add_argument("--dds", action="store_true", help="also the ring under FastDDS variants")
    ap.add_argument("--json", help="write the results here as JSON")
    args = ap.parse_args(argv)
    recorder = not args.no_recorder
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_graph_") as tmp:
        work = Path(tmp)
        for layout in args.layouts:
            for attitude_rate, position_rate in RATES:
                before = ring(layout, args.ring_ticks, position_rate, recorder, work)
                run = graph(layout, args.config, args.duration, position_rate, recorder, work)
                after = ring(layout, args.ring_ticks, position_rate, recorder, work)
                dds_ring = ring(layout, args.ring_ticks, position_rate, recorder, work, in_process=False) \
                    if layout == "composed" else None
                status = run["status"]
                rate = status["ticks"] / status["wall_s"]
                ring_rate = (before + after) / 2
                compute = {n: float(v["compute_mean_us"]) for n, v in status["nodes"].items()}
                published = run["metrics"].get("published", {})
                lost = run["metrics"].get("bag_missing", {})
                row = {"layout": layout, "attitude_rate": attitude_rate, "position_rate": position_rate,
                       "recorder": recorder, "graph_rtf": status["rtf"], "graph_ticks_per_s": rate,
                       "ring_ticks_per_s": [before, after], "graph_over_ring": rate / ring_rate,
                       "dds_ring_ticks_per_s": dds_ring,
                       "compute_mean_us": compute, "status": status["status"],
                       "published": sum(published.values()), "lost": lost}
                rows.append(row)
                print(f"{layout:9s} attitude {attitude_rate:.0f} Hz position {position_rate:.0f} Hz"
                      f"{' recorder' if recorder else ''}: graph {rate:7.0f} ticks/s (rtf {status['rtf']:.2f}x), "
                      f"bare ring {before:.0f} / {after:.0f} ticks/s, graph/ring {row['graph_over_ring']:.2f}"
                      + (f" (ring on DDS: {dds_ring:.0f} ticks/s)" if dds_ring is not None else "") + "; "
                      "compute us/tick " + ", ".join(f"{n} {compute[n]:.1f}" for n in NODE_NAMES if n in compute)
                      + (f"; recorded {row['published'] - sum(lost.values())} of {row['published']} messages"
                         f" (lost: {lost or 'none'})" if recorder else ""), flush=True)
        dds = {}
        if args.dds:
            for layout in args.layouts:
                for name, env in DDS_VARIANTS.items():
                    rate = ring(layout, args.ring_ticks, 1000.0, recorder, work, env)
                    dds[f"{layout}: {name}"] = rate
                    print(f"bare ring {layout:9s} {name:48s} {rate:7.0f} ticks/s", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"runs": rows, "dds": dds}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
