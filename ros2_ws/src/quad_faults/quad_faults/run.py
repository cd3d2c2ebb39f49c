"""A launcher run watched from outside, and the independent checks of what it left.

:class:`Run` starts ``scripts/launch.py`` in a process of its own and follows it by its output (its
progress line, its children, its ROS domain); :meth:`Run.leftovers` and :func:`wait_gone` find the
processes it left; :func:`independent_read` reads its bag with two readers that are not ours
(rosbags, mcap_ros2); :func:`bag_messages` and :func:`bag_differences` compare two bags message by
message. The fault campaign (quad_faults.campaign), the strangers (quad_faults.intruders) and the
tests use them.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import psutil

from quad_launcher.fork import process_name
from quad_launcher.graph import LAUNCH_COMMAND
from quad_launcher.shm import ShmLedger, is_port
from quad_launcher.supervisor import PROGRESS_LINE, WAITING_FOR_RECORDER
from quad_run.paths import ROOT

_DOMAIN = re.compile(r"ROS_DOMAIN_ID=(\d+)")
# /diagnostics holds wall-clock values by design (progress, wall_s, compute times): it differs run to run
SEQUENTIAL_TOPICS_SKIPPED = ("/diagnostics",)


class Run:
    """One ``scripts/launch.py`` process: its stderr collected line by line (domain id, progress)."""

    def __init__(self, out: Path, *args: str, config: str = "config/paper_T10.yaml",
                 env: dict[str, str] | None = None) -> None:
        self.out = Path(out)
        # every progress message as a line (not one each 10 %): the ticks a fault waits for
        cmd = [*LAUNCH_COMMAND, "--config", str(ROOT / config), "--out", str(self.out), "--progress-step", "0", *args]
        self.started = time.monotonic()
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                                     env=env)
        self.lines: list[str] = []
        self.domain: int | None = None
        self.ticks = 0
        self.rtf: list[tuple[float, int, float]] = []  # (wall s since start, ticks, rtf)
        self.held = threading.Event()  # a progress line said the simulator waits for the recorder
        self.children: dict[int, str] = {}  # pid -> "name: command line", as seen while it ran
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
            if m := PROGRESS_LINE.search(line):
                self.ticks = int(m[1])
                self.rtf.append((time.monotonic() - self.started, self.ticks, float(m[3])))
                if line.rstrip().endswith(WAITING_FOR_RECORDER):
                    self.held.set()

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
                self.children.setdefault(p.pid, f"{p.name()}: {' '.join(p.cmdline())}")
            except psutil.Error:
                pass
        self.shm.note(p.pid for p in found)
        return found

    def shm_left(self) -> list[str]:
        """FastDDS segments seen in this run's processes that no live process uses once they are gone
        (ports are shared with the other runs on the machine: quad_launcher.shm)."""
        return [p for p in self.shm.left() if not is_port(p)]

    def child(self, node: str) -> psutil.Process:
        """The process of ``node`` (process layout; the composed graph for ``graph``), by the name
        the launcher gives its children (quad_launcher.fork)."""
        for p in self.note_children():
            try:
                if p.name() == process_name(node):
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
        """Processes of this run still alive: remembered children, or any process started before the
        launcher exited (ours excluded) with the launcher's command line (a child forked from it) or
        with this run's ROS_DOMAIN_ID in its environment (a process the run started anew). A later
        process with that id belongs to a new run: the launcher frees its domain on exit and a run
        started after it may draw the same id."""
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
                    ours = p.cmdline() == self.proc.args or p.environ().get("ROS_DOMAIN_ID") == str(self.domain)
                    if ours and _alive(p.pid):
                        left.append(f"{p.pid} {' '.join(p.cmdline())[:120]}")
                except psutil.Error:
                    continue
        return left


def discovery_ports(domain: int) -> tuple[int, int]:
    """The UDP ports of DDS discovery on ``domain`` (the RTPS well-known ports, PB + DG * domain +
    d0 or d1 + PG * participant with PB = 7400, DG = 250, d0 = 0, d1 = 10, PG = 2): the multicast
    one, and the unicast one of a process's first participant."""
    base = 7400 + 250 * domain
    return base, base + 10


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
    from quad_lockstep.ticks import TickSchedule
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


