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

``--intruders``: a stranger on the run's domain (quad_run.intruders: forged handshake and status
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
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import psutil

from quad_msgs_py.run_status import DONE, EXIT_FAILED, EXIT_OK
from quad_msgs_py.topics import NODE_NAMES, RECORDER
from quad_run.launcher.graph import LAUNCH_COMMAND
from quad_run.launcher.shm import ShmLedger, is_port
from quad_run.launcher.supervisor import ESCALATED
from quad_run.paths import ROOT, RUNS_DIR

LAUNCH = LAUNCH_COMMAND
NODES = (*NODE_NAMES, RECORDER)
CASES = (*(f"kill:{n}" for n in NODES), "sigint", "sigterm", "sigstop:attitude_controller")
_DOMAIN = re.compile(r"ROS_DOMAIN_ID=(\d+)")
_TICKS = re.compile(r"\[launch\] sim t = .* ticks (\d+)/(\d+)\s+real-time factor\s+(\S+)x")
# /diagnostics holds wall-clock values by design (progress, wall_s, compute times): it differs run to run
SEQUENTIAL_TOPICS_SKIPPED = ("/diagnostics",)


class Run:
    """One ``scripts/launch.py`` process: its stderr collected line by line (domain id, progress)."""

    def __init__(self, out: Path, *args: str, config: str = "config/paper_T10.yaml",
                 env: dict[str, str] | None = None) -> None:
        self.out = Path(out)
        # every progress message as a line (not one each 10 %): the ticks a fault waits for
        cmd = [*LAUNCH, "--config", str(ROOT / config), "--out", str(self.out), "--progress-step", "0", *args]
        self.started = time.monotonic()
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                                     env=env)
        self.lines: list[str] = []
        self.domain: int | None = None
        self.ticks = 0
        self.rtf: list[tuple[float, int, float]] = []  # (wall s since start, ticks, rtf)
        self.children: dict[int, str] = {}  # pid -> command line, as seen while it ran
        self.ended: float | None = None  # when the launcher was seen to exit, on psutil's create_time clock
        self.shm = ShmLedger()  # the FastDDS /dev/shm files its processes were seen with
        self._err = threading.Thread(target=self._read_err, daemon=True)
        self._err.start()
        self.stdout = ""
        self._out = threading.Thread(target=self._read_out, daemon=True)
        self._out.start()

    def _read_out(self) -> None:
        self.stdout = self.proc.stdout.read()

    def _read_err(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))
            if self.domain is None and (m := _DOMAIN.search(line)):
                self.domain = int(m[1])
            if m := _TICKS.search(line):
                self.ticks = int(m[1])
                self.rtf.append((time.monotonic() - self.started, self.ticks, float(m[3])))

    @property
    def stderr(self) -> str:
        return "\n".join(self.lines)

    def note_children(self) -> list[psutil.Process]:
        """The launcher's descendants now (remembered for :meth:`leftovers`)."""
        try:
            found = psutil.Process(self.proc.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            return []
        for p in found:
            try:
                self.children.setdefault(p.pid, " ".join(p.cmdline()))
            except psutil.Error:
                pass
        self.shm.note(p.pid for p in found)
        return found

    def shm_left(self) -> list[str]:
        """FastDDS segments seen in this run's processes that no live process uses once they are gone
        (ports are shared with the other runs on the machine: quad_run.launcher.shm)."""
        return [p for p in self.shm.left() if not is_port(p)]

    def child(self, node: str) -> psutil.Process:
        """The process of ``node`` (process layout; the composed graph for ``graph``)."""
        needle = "quad_run.launcher.composed" if node == "graph" else f"__node:={node}"
        for p in self.note_children():
            try:
                if needle in " ".join(p.cmdline()):
                    return p
            except psutil.Error:
                continue
        raise LookupError(f"no process of {node} among the launcher's children")

    def wait_for_tick(self, tick: int, timeout: float = 900.0) -> int:
        """Until the progress line reports at least ``tick`` ticks; returns the ticks reported. The
        timeout only guards against a hang: on a loaded machine with a cold numba cache the launcher's
        warm-up alone took over 180 s (measured)."""
        end = time.monotonic() + timeout
        while self.ticks < tick:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the run ended before tick {tick}:\n{self.stderr[-3000:]}")
            if time.monotonic() > end:
                raise TimeoutError(f"tick {tick} not reached within {timeout} s:\n{self.stderr[-3000:]}")
            time.sleep(0.01)
        self.note_children()
        return self.ticks

    def wait(self, timeout: float = 900.0) -> int:  # a hang guard only (minutes: a loaded machine)
        code = self.proc.wait(timeout=timeout)
        self.ended = _process_clock()
        self._err.join(timeout=5.0)
        self._out.join(timeout=5.0)
        return code

    def metrics(self) -> dict[str, Any]:
        path = self.out / "metrics.json"
        return json.loads(path.read_text()) if path.is_file() else {}

    def leftovers(self) -> list[str]:
        """Processes of this run still alive: remembered children, or any process whose environment
        has this run's ROS_DOMAIN_ID (ours excluded) and that was started before the launcher exited.
        A later process with that id belongs to a new run: the launcher frees its domain on exit and a
        run started after it may draw the same id."""
        left = []
        for pid, cmd in self.children.items():
            if _alive(pid):
                left.append(f"{pid} {cmd[:120]}")
        if self.domain is not None:
            for p in psutil.process_iter(["pid"]):
                if p.pid in (os.getpid(), self.proc.pid) or p.pid in self.children:
                    continue
                try:
                    if self.ended is not None and p.create_time() > self.ended:
                        continue
                    if p.environ().get("ROS_DOMAIN_ID") == str(self.domain) and _alive(p.pid):
                        left.append(f"{p.pid} {' '.join(p.cmdline())[:120]}")
                except psutil.Error:
                    continue
        return left


def _process_clock() -> float:
    """Now on the clock of ``psutil.Process.create_time`` (boot time in whole seconds + uptime), so
    that a start time compares with it exactly (``time.time()`` can be up to 1 s ahead of it)."""
    return psutil.boot_time() + float(Path("/proc/uptime").read_text().split()[0])


def _alive(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def wait_gone(run: Run, timeout: float = 120.0) -> list[str]:
    """The run's leftovers once they had ``timeout`` s to go (the launcher has exited; its children
    are reaped, so this only bounds how long a left-behind process is waited for: a generous bound,
    as a SIGKILLed process on a loaded machine takes seconds to go)."""
    end = time.monotonic() + timeout
    while (left := run.leftovers()) and time.monotonic() < end:
        time.sleep(0.2)
    return left


# ---------------------------------------------------------------- bags
def independent_read(bag: Path) -> dict[str, Any]:
    """The bag through the two independent readers: per-topic counts of rosbags' AnyReader and of
    mcap_ros2, and the odometry stamps [ns] both decoded (deserialised messages); an exception is
    reported as the reader's error (one line)."""
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, Any] = {}
    try:
        counts: dict[str, int] = {}
        stamps = []
        with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            for connection, _, raw in reader.messages():
                counts[connection.topic] = counts.get(connection.topic, 0) + 1
                if connection.topic == "/quad/odom":
                    stamp = reader.deserialize(raw, connection.msgtype).header.stamp
                    stamps.append(stamp.sec * 1_000_000_000 + stamp.nanosec)
        out["rosbags"] = {"counts": counts, "odom_stamps": stamps}
    except Exception as exc:  # noqa: BLE001 (any failure of that reader is the finding)
        out["rosbags"] = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
    try:
        counts, stamps = {}, []
        mcap = next(Path(bag).glob("*.mcap"))
        for m in read_ros2_messages(str(mcap)):
            counts[m.channel.topic] = counts.get(m.channel.topic, 0) + 1
            if m.channel.topic == "/quad/odom":
                stamps.append(m.ros_msg.header.stamp.sec * 1_000_000_000 + m.ros_msg.header.stamp.nanosec)
        out["mcap_ros2"] = {"counts": counts, "odom_stamps": stamps}
    except Exception as exc:  # noqa: BLE001
        out["mcap_ros2"] = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
    return out


def contiguous_ticks(stamps: list[int], attitude_rate: float = 1000.0) -> int | None:
    """How many ticks 0, 1, ..., n-1 the odometry stamps hold in order without a gap (None: they
    do not start at tick 0 or have a gap)."""
    from quad_msgs_py.lockstep.ticks import TickSchedule
    schedule = TickSchedule(attitude_rate)
    expected = [schedule.stamp(k) for k in range(len(stamps))]
    return len(stamps) if list(stamps) == expected else None


def bag_messages(bag: Path, skip: tuple[str, ...] = SEQUENTIAL_TOPICS_SKIPPED) -> dict[str, list[bytes]]:
    """Every topic's messages (CDR bytes) in receive order, but the topics in ``skip``."""
    from quad_bag.reader import BagReader
    out: dict[str, list[bytes]] = {}
    for m in BagReader(bag).messages():
        if m.topic not in skip:
            out.setdefault(m.topic, []).append(bytes(m.data))
    return out


def bag_differences(a: dict[str, list[bytes]], b: dict[str, list[bytes]]) -> list[str]:
    """Where two bags' messages differ, topic by topic in order (empty: identical)."""
    diffs = []
    for topic in sorted(set(a) | set(b)):
        x, y = a.get(topic, []), b.get(topic, [])
        if len(x) != len(y):
            diffs.append(f"{topic}: {len(x)} vs {len(y)} messages")
            continue
        first = next((i for i, (p, q) in enumerate(zip(x, y)) if p != q), None)
        if first is not None:
            diffs.append(f"{topic}: message {first} differs")
    return diffs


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
        for p in run.note_children():
            try:
                cmd = " ".join(p.cmdline())
                name = "graph" if "quad_run.launcher.composed" in cmd else (re.search(r"__node:=(\w+)", cmd) or [None, None])[1]
                if name:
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
        from quad_run.intruders import INTRUDER_CASES, intruder_case, intruder_table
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
