"""Child processes of a run: each in its own process group, output logged and forwarded, stopped
with SIGINT, then SIGTERM, then SIGKILL, and no process left behind in any case.

The simulator prints ``[simulator] progress t=... t_end=... ticks=... n_ticks=... rtf=... held=0|1`` lines; the
supervisor turns them into one progress line on stderr (rewritten in place on a terminal, one line
each 10 % of the run otherwise). Every node prints ``[<node>] lockstep running`` when the run
starts; the supervisor keeps that to itself (it bounds the wait for an external simulator).
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable, TextIO

import psutil

from quad_launcher.fork import ForkedProcess, module_of
from quad_lockstep.early_signals import HANDLED
from quad_lockstep import handshake as hs

JOINED = re.compile(r"^\[\w+\] " + re.escape(hs.JOINED) + "$")  # a node saw the run start (not shown)
PROGRESS = re.compile(r"\[simulator\] progress t=(?P<t>\S+) t_end=(?P<t_end>\S+) ticks=(?P<ticks>\d+) "
                      r"n_ticks=(?P<n>\d+) rtf=(?P<rtf>\S+) held=(?P<held>[01])")


class Child:
    """One node process (or the composed graph) in its own session / process group: forked from the
    launcher when it is one of ours (quad_launcher.fork), else a new process of ``cmd``."""

    def __init__(self, name: str, cmd: list[str], env: dict[str, str], log_path: Path,
                 on_line: Callable[[str, str], None]) -> None:
        self.name = name
        self.handles_signals = False  # it said so (quad_lockstep.early_signals.HANDLED)
        self.log = log_path.open("w")
        ours = module_of(cmd)
        self.proc: subprocess.Popen | ForkedProcess = ForkedProcess(name, *ours, env) if ours else subprocess.Popen(
            cmd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            bufsize=1, start_new_session=True)
        self.pgid = self.proc.pid  # start_new_session: the child leads its own group
        self._pump = threading.Thread(target=self._read, args=(on_line,), daemon=True)
        self._pump.start()

    def _read(self, on_line: Callable[[str, str], None]) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            if not self.handles_signals and line.rstrip("\n") == HANDLED:
                self.handles_signals = True
                continue
            self.log.write(line)
            self.log.flush()
            on_line(self.name, line.rstrip("\n"))

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def describe_exit(self) -> str:
        code = self.proc.returncode
        if code is None:
            return "running"
        if code < 0:
            return f"killed by {signal.Signals(-code).name}"
        return f"exit code {code}"

    def signal(self, sig: int) -> None:
        try:
            os.killpg(self.pgid, sig)
        except ProcessLookupError:
            pass

    def group_alive(self) -> bool:
        try:
            os.killpg(self.pgid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def close(self) -> None:
        """After the process ended: kill whatever is left of its group, finish the log."""
        if self.group_alive():
            self.signal(signal.SIGKILL)
        self.proc.wait()
        self._pump.join(timeout=2.0)
        self.log.close()


# the line Progress prints, off a terminal: ticks done (group 1), ticks in all (2), real-time factor (3)
PROGRESS_LINE = re.compile(r"\[launch\] sim t = .* ticks (\d+)/(\d+)\s+real-time factor\s+(\S+)x")
WAITING_FOR_RECORDER = "waiting for the recorder"  # the line's end while the bag is RECORDER_WINDOW ticks behind


def time_left(t: float, t_end: float, rtf: float) -> str:
    """The wall time the rest of the run takes at the real-time factor so far ("-" before it has one)."""
    if rtf <= 0.0:
        return "-"
    left = max(t_end - t, 0.0) / rtf
    return f"{left:.0f} s" if left < 120.0 else f"{left / 60.0:.0f} min"


class Progress:
    """The run's progress line from the simulator's progress output (stderr): on a terminal one
    line rewritten in place; otherwise a line each time the run passes another ``step`` of its
    ticks (0.1: every 10 %; 0: every progress message), ``[launch] sim t = ... ticks K/N
    real-time factor F x  left L`` (:data:`PROGRESS_LINE`), ending in :data:`WAITING_FOR_RECORDER`
    while the simulator waits for the bag."""

    def __init__(self, stream: TextIO = sys.stderr, step: float = 0.1) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self.step = step
        self.last: dict[str, float] = {}
        self._printed = -1  # the last step printed (not on a terminal)
        self._held = "0"  # whether the last line printed said the simulator waits for the recorder
        self._lock = threading.Lock()
        self.started = threading.Event()  # a node saw the simulator start tick 0

    def line(self, name: str, text: str) -> None:
        if JOINED.match(text):
            self.started.set()
            return
        m = PROGRESS.search(text)
        with self._lock:
            if m is None:
                if self.tty and self.last:
                    self.stream.write("\r\033[K")
                self.stream.write(f"{text}\n" if text.startswith("[") else f"[{name}] {text}\n")
                return
            t, t_end, ticks, n, rtf = float(m["t"]), float(m["t_end"]), int(m["ticks"]), int(m["n"]), float(m["rtf"])
            self.last = {"t": t, "ticks": ticks, "n_ticks": n, "rtf": rtf}
            text = (f"[launch] sim t = {t:7.2f} / {t_end:.2f} s  ticks {ticks}/{n}  "
                    f"real-time factor {rtf:5.2f}x  left {time_left(t, t_end, rtf)}")
            if m["held"] == "1":
                text += f"  {WAITING_FOR_RECORDER}"
            if self.tty:
                self.stream.write(f"\r\033[K{text}")
            else:
                reached = int(ticks / n / self.step + 1e-9) if self.step > 0 and n > 0 else ticks
                if reached <= self._printed and m["held"] == self._held:
                    return
                self._printed, self._held = reached, m["held"]
                self.stream.write(f"{text}\n")
            self.stream.flush()

    def done(self) -> None:
        if self.tty and self.last:
            self.stream.write("\n")


ESCALATED = "still running"  # stop_all's line when a child outlived its signal's grace


def _cpu_seconds(process: psutil.Process) -> float | None:
    try:
        times = process.cpu_times()
    except psutil.Error:
        return None
    return times.user + times.system


def wait_while_stopping(children: list[Child], grace: float, period: float = 0.05) -> None:
    """Until every child ended, or one of them stopped progressing: no CPU time for ``grace`` s (it
    hangs), or ``grace`` s of CPU time since now (it runs on instead of stopping). Ours: a wall
    deadline fired on a loaded machine, where a stopping process's teardown got a few % of a core
    (simulator still running 10 s after SIGINT, its last log line 9 s before; measured at load 20-30)."""
    procs = {}
    for child in children:
        try:
            procs[child] = psutil.Process(child.proc.pid)
        except psutil.Error:
            pass
    first = {c: _cpu_seconds(p) for c, p in procs.items()}
    last, since = dict(first), {c: time.monotonic() for c in procs}
    while any(c.returncode is None for c in children):
        now = time.monotonic()
        for child, process in procs.items():
            used = _cpu_seconds(process) if child.returncode is None else None
            if used is None or first[child] is None:
                continue
            if used > last[child]:
                last[child], since[child] = used, now
            if now - since[child] > grace or used - first[child] > grace:
                return
        time.sleep(period)


def stop_all(children: list[Child], grace: float, first: int = signal.SIGINT) -> None:
    """``first`` (SIGINT, or the signal the launcher got) to every running child, SIGTERM once one
    made no progress for ``grace`` s (:func:`wait_while_stopping`), SIGKILL after 2 s more; then reap.
    Each signal comes with SIGCONT, so a stopped (SIGSTOPped, frozen) process handles it too instead
    of waiting for the SIGKILL. A child that needs the SIGTERM or SIGKILL is named on stderr
    (``ESCALATED``)."""
    steps = ((first, grace), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0))
    for i, (sig, wait) in enumerate(steps):
        running = [c for c in children if c.returncode is None]
        if not running:
            break
        if i:
            print(f"[launch] {ESCALATED} {', '.join(c.name for c in running)} "
                  f"{'without progress ' if i == 1 else ''}{steps[i - 1][1]:g} s after "
                  f"{signal.Signals(steps[i - 1][0]).name}: {signal.Signals(sig).name}", file=sys.stderr)
        for child in running:  # one still in Python's start-up would print a KeyboardInterrupt traceback
            child.signal(sig if child.handles_signals else signal.SIGKILL)
            child.signal(signal.SIGCONT)
        if i == 0:
            wait_while_stopping(running, wait)
            continue
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and any(c.returncode is None for c in running):
            time.sleep(0.02)
    for child in children:
        child.close()
