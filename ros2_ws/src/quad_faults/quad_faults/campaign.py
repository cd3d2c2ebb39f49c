#!/usr/bin/env python3
"""Fault campaign of the node graph: kills, signals, a frozen node; and the soak run.

    .venv/bin/python scripts/faults.py [--out DIR] [--seed N] [--only CASE ...] [--layout L]
    .venv/bin/python scripts/faults.py --soak [--soak-duration 600] [--out DIR]
    .venv/bin/python scripts/faults.py --intruders [--only-intruder CASE ...] [--out DIR]

Cases (docs/reliability.md): ``kill:<node>`` SIGKILLs one node (process layout) at a random tick
(seeded); ``sigint`` / ``sigterm`` signal the launcher; ``sigstop:<node>`` freezes one node. For
each: the launcher's exit status and the seconds from the fault to its exit, the processes left
(children of the launcher, or any process with the run's ROS_DOMAIN_ID in its environment: must be
none), the bag as the independent readers see it (rosbags AnyReader, mcap_ros2) and whether its
odometry holds every tick from 0 on without a gap up to the fault, and the run's final status and
reason. Results: DIR/faults.json and a markdown table on stdout.

``--intruders``: a stranger on the run's domain (quad_faults.intruders: forged handshake and status
messages, a conflicting input, a burst of future-stamped /clock, a foreign topic): DIR/intruders.json
and a table.

``--soak``: one long run (composed layout unless ``--layout processes``), its resident memory,
real-time factor and published vs recorded counts over time: DIR/soak.json and a table.

The functions here (start a run, find leftovers, read a bag independently, compare two bags) are
also what tests/test_faults.py, tests/test_bad_messages.py and tests/test_config_errors.py use.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import psutil

from quad_msgs_py.run_status import DONE, EXIT_FAILED, EXIT_OK
from quad_msgs_py.topics import NODE_NAMES, RECORDER
from quad_launcher.fork import process_name
from quad_launcher.supervisor import ESCALATED
from quad_faults.run import Run, contiguous_ticks, independent_read, wait_gone
from quad_run.paths import RUNS_DIR

NODES = (*NODE_NAMES, RECORDER)
CASES = (*(f"kill:{n}" for n in NODES), "sigint", "sigterm", "sigstop:attitude_controller")



# ---------------------------------------------------------------- the campaign
@dataclass
class FaultResult:
    case: str
    layout: str
    fault_tick: int | None  # the ticks the progress line reported when the fault was applied
    exit_code: int | None
    exit_s: float | None  # from the fault to the launcher's exit [s] (a measurement, load-dependent)
    left: list[str]  # processes left behind
    status: str
    reason: str
    odom_ticks: dict[str, int | None] = field(default_factory=dict)  # reader -> contiguous ticks from 0
    reader_errors: dict[str, str] = field(default_factory=dict)
    bag_note: str = ""
    shm_seen: int = 0  # FastDDS /dev/shm files seen in the run's processes
    shm_left: list[str] = field(default_factory=list)  # of those, left behind after the run
    ticks: int | None = None  # sim ticks the run made (metrics.json)
    escalated: list[str] = field(default_factory=list)  # the launcher's lines naming a child that outlived a stop signal

    @property
    def ok(self) -> bool:
        """No process and no FastDDS /dev/shm file left, none needed more than the launcher's first
        stop signal, both readers read the bag, its odometry contiguous from tick 0 past the fault (a
        killed recorder: up to its last complete chunk, the bag recovered)."""
        ticks = list(self.odom_ticks.values())
        least = 1 if self.case == "kill:recorder" and "recovered" in self.bag_note else (self.fault_tick or 0)
        return (not self.left and not self.shm_left and not self.reader_errors and bool(ticks) and not self.escalated
                and all(t is not None and t >= least for t in ticks))


def run_fault(case: str, out: Path, seed: int = 5, duration: float = 60.0, layout: str = "processes",
              ticks: tuple[int, int] = (300, 1500), stop_input_timeout: float = 3.0) -> FaultResult:
    """Start a run, apply the fault ``case`` at a random tick in ``ticks`` (seeded by ``seed`` and
    the case name), and measure what the launcher and the bag do."""
    rng = np.random.default_rng([seed, sum(map(ord, case))])
    target = int(rng.integers(*ticks))
    extra = ["--set", "simulator.progress_period=0.05", "--duration", str(duration)]
    if case.startswith("sigstop:"):
        extra += ["--set", f"simulator.input_timeout={stop_input_timeout}"]
    if layout == "composed":
        extra.append("--composed")
    run = Run(out, *extra)
    fault_tick, fault_at = None, None
    frozen = None
    try:
        fault_tick = run.wait_for_tick(target)
        fault_at = time.monotonic()
        if case == "sigint":
            run.proc.send_signal(signal.SIGINT)
        elif case == "sigterm":
            run.proc.send_signal(signal.SIGTERM)
        elif case.startswith("kill:"):
            run.child(case.split(":", 1)[1]).send_signal(signal.SIGKILL)
        elif case.startswith("sigstop:"):
            frozen = run.child(case.split(":", 1)[1])
            frozen.send_signal(signal.SIGSTOP)
        else:
            raise ValueError(f"unknown case {case!r}; cases: {', '.join(CASES)}")
        code = run.wait()
        exit_s = time.monotonic() - fault_at
    except Exception:
        run.proc.kill()
        raise
    finally:
        if frozen is not None:  # a frozen process the launcher failed to end must not stay frozen
            try:
                frozen.send_signal(signal.SIGCONT)
            except psutil.Error:
                pass
    left = wait_gone(run)
    m = run.metrics()
    result = FaultResult(case, layout, fault_tick, code, round(exit_s, 2), left, m.get("status", "?"),
                         m.get("reason", "(no metrics.json)"), bag_note=m.get("bag_note", ""),
                         shm_seen=len(run.shm.seen), shm_left=run.shm_left(),
                         ticks=m.get("ticks"), escalated=[line for line in run.lines if ESCALATED in line])
    bag = out / "bag"
    if bag.is_dir():
        for reader, found in independent_read(bag).items():
            if "error" in found:
                result.reader_errors[reader] = found["error"]
            else:
                result.odom_ticks[reader] = contiguous_ticks(found["odom_stamps"])
    else:
        result.reader_errors["bag"] = "no bag directory"
    return result


def fault_table(results: list[FaultResult]) -> str:
    rows = ["| case | layout | fault at tick | launcher exit | exit after [s] | processes left | /dev/shm files "
            "seen / left | odometry ticks from 0 (rosbags / mcap_ros2) | final status: reason |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        ticks = " / ".join(str(r.odom_ticks.get(k, r.reader_errors.get(k, "-"))) for k in ("rosbags", "mcap_ros2"))
        reason = r.reason.replace("|", "\\|") + (f" ({r.bag_note})" if r.bag_note else "")
        rows.append(f"| {r.case} | {r.layout} | {r.fault_tick} | {r.exit_code} | {r.exit_s} | "
                    f"{len(r.left) or 'none'} | {r.shm_seen} / {len(r.shm_left)} | {ticks} | {r.status}: {reason} |")
    return "\n".join(rows)


# ---------------------------------------------------------------- the soak
def soak(out: Path, duration: float, layout: str, sample_period: float = 10.0) -> dict[str, Any]:
    """One long run: resident memory of every process, real-time factor over time, counts."""
    args = ["--duration", str(duration), "--set", "recorder.compression=zstd"]
    if layout == "composed":
        args.append("--composed")
    run = Run(out, *args)
    samples: list[dict[str, Any]] = []
    while run.proc.poll() is None:
        row: dict[str, Any] = {"wall_s": round(time.monotonic() - run.started, 1), "ticks": run.ticks}
        names = {process_name(name): name for name in ("graph", *NODES)}  # the launcher's children
        for p in run.note_children():
            try:
                if name := names.get(p.name()):
                    row[name] = p.memory_info().rss
            except psutil.Error:
                continue
        samples.append(row)
        time.sleep(sample_period)
    code = run.wait()
    m = run.metrics()
    from quad_bag.reader import BagReader
    recorded = BagReader(out / "bag").counts() if (out / "bag").is_dir() else {}
    published = m.get("published", {})
    lost = {t: n - recorded.get(t, 0) for t, n in published.items() if n != recorded.get(t, 0)}
    return {"layout": layout, "duration": duration, "exit_code": code, "status": m.get("status"),
            "reason": m.get("reason"), "wall_s": m.get("wall_s"), "rtf": m.get("rtf"), "published": published,
            "recorded": recorded, "lost": lost, "memory": samples, "progress": run.rtf, "left": wait_gone(run)}


def soak_table(result: dict[str, Any]) -> str:
    samples = [s for s in result["memory"] if len(s) > 2]
    first, last = samples[1] if len(samples) > 1 else samples[0], samples[-1]
    names = [k for k in last if k not in ("wall_s", "ticks")]
    rows = ["| process | RSS at tick %d [MiB] | RSS at tick %d [MiB] | change [MiB] |" % (first["ticks"], last["ticks"]),
            "|---|---|---|---|"]
    for n in names:
        a, b = first.get(n, 0) / 2**20, last[n] / 2**20
        rows.append(f"| {n} | {a:.1f} | {b:.1f} | {b - a:+.1f} |")
    progress = result["progress"]
    rows += ["", "| wall time [s] | sim ticks | real-time factor since the previous row | since tick 0 |",
             "|---|---|---|---|"]
    step = max(1, len(progress) // 10)
    previous = None
    tick_s = 1.0 / 1000.0  # config/paper_T10.yaml's attitude_rate
    for wall, ticks, rtf in progress[::step] + progress[-1:]:
        interval = "" if previous is None else f"{(ticks - previous[1]) * tick_s / (wall - previous[0]):.2f}"
        rows.append(f"| {wall:.0f} | {ticks} | {interval} | {rtf:.2f} |")
        previous = (wall, ticks)
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(RUNS_DIR / time.strftime("faults-%Y%m%d-%H%M%S")))
    ap.add_argument("--seed", type=int, default=5, help="seed of the fault ticks")
    ap.add_argument("--only", action="append", choices=CASES, help="run only these cases (repeatable)")
    ap.add_argument("--layout", choices=("processes", "composed"), default=None,
                    help="faults: processes (kills need it); soak: composed unless given")
    ap.add_argument("--soak", action="store_true", help="the soak run instead of the fault campaign")
    ap.add_argument("--intruders", action="store_true", help="the intruder campaign instead of the fault campaign")
    ap.add_argument("--only-intruder", action="append", metavar="CASE", help="intruder cases to run (repeatable)")
    ap.add_argument("--table", metavar="SOAK_JSON", help="print the table of a soak.json written before")
    ap.add_argument("--soak-duration", type=float, default=600.0, help="simulated seconds of the soak run")
    args = ap.parse_args(argv)
    if args.table:
        print(soak_table(json.loads(Path(args.table).read_text())))
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.intruders:
        from quad_faults.intruders import INTRUDER_CASES, intruder_case, intruder_table
        found = [intruder_case(case, out / case) for case in args.only_intruder or INTRUDER_CASES]
        (out / "intruders.json").write_text(json.dumps(found, indent=2) + "\n")
        print(intruder_table(found))
        return 0
    if args.soak:
        result = soak(out / "soak", args.soak_duration, args.layout or "composed")
        (out / "soak.json").write_text(json.dumps(result, indent=2) + "\n")
        print(soak_table(result))
        return EXIT_OK if result["status"] == DONE and not result["lost"] and not result["left"] else EXIT_FAILED
    results = []
    for case in args.only or CASES:
        result = run_fault(case, out / case.replace(":", "-"), args.seed, layout=args.layout or "processes")
        print(f"[faults] {case}: exit {result.exit_code} after {result.exit_s} s, {result.status}: {result.reason}",
              file=sys.stderr)
        results.append(result)
    (out / "faults.json").write_text(json.dumps([asdict(r) for r in results], indent=2) + "\n")
    print(fault_table(results))
    return 0 if all(r.ok for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
