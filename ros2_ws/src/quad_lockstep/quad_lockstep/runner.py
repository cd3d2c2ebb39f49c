"""Running graph nodes: one per process (``main`` of every node module) or several on one executor.

rclpy's own signal handlers are off: SIGINT and SIGTERM set a flag, the spin loop then calls every
node's ``interrupt`` (the simulator publishes ``aborted`` so the recorder closes its bag) and keeps
spinning until the nodes finish (at most ``grace`` seconds). A node whose parameters are invalid
stops at construction: its ParameterError is printed as one line and the exit code is 2.
"""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager
from typing import Callable, Iterator, Sequence

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from quad_lockstep import local_bus
from quad_lockstep.exit_timer import ExitTimer
from quad_msgs_py.parameters import ConfigError, ParameterError
from quad_msgs_py.run_status import EXIT_CONFIG


from quad_lockstep.early_signals import LAUNCHED_BY as LAUNCHER_PID  # set by scripts/launch.py for its children

TEARDOWN_TIMEOUT = 5.0  # [s]: how long the rclpy teardown of a finished node may take before the process exits without it
STACK_DUMP_DELAY = 2.0  # [s]: after that, every thread's stack on stderr if the process still runs
STACK_EXIT_DELAY = 2.0  # [s]: after the stacks, the C library's timer exits with the node's code


def discard_output() -> None:
    """From now on this process's stdout and stderr (file descriptors 1 and 2, which rcutils logging
    writes to from C too) go to /dev/null."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for fd in (1, 2):
        os.dup2(devnull, fd)
    os.close(devnull)


class UnreadOutput:
    """``sys.stdout`` / ``sys.stderr`` of a graph process (ours): a write nobody reads any more (the
    launcher's pipe is closed: BrokenPipeError) sends the output to /dev/null instead of raising in
    the callback that printed. A node's "lockstep running" line printed after its launcher was
    SIGKILLed raised in its handshake callback and ended a composed graph, exit 1, before its final
    status (6 of 9 tries, three at a time). Writes from C (rcutils logging) only fail with EPIPE:
    Python ignores SIGPIPE."""

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            discard_output()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            discard_output()

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


class StopSignals:
    """Records SIGINT / SIGTERM instead of raising (installed by ``__init__``, with UnreadOutput on
    stdout and stderr); a process started by the launcher also stops (as on SIGTERM) when the
    launcher is gone, so none is left behind even if the launcher is killed outright (its output
    then goes to /dev/null)."""

    def __init__(self) -> None:
        self.received: list[int] = []
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda number, frame: self.received.append(number))
        self._launcher = int(os.environ.get(LAUNCHER_PID, "0"))
        sys.stdout, sys.stderr = UnreadOutput(sys.stdout), UnreadOutput(sys.stderr)

    def check_launcher(self) -> None:
        if self._launcher and not self.received and os.getppid() != self._launcher:
            discard_output()
            self.received.append(signal.SIGTERM)

    @property
    def name(self) -> str:
        return signal.Signals(self.received[0]).name if self.received else ""


def spin_until_finished(executor, nodes: Sequence, stop: StopSignals, grace: float = 5.0) -> int:
    """Spin until every node is ``finished``; on a stop signal ``interrupt`` them all, in order (the
    simulator first: its ``aborted`` status lets a recorder close its bag), and allow ``grace`` s to
    finish. Returns 128 + the signal number if interrupted, else 0."""
    deadline = None
    # spin_until_future_complete runs callbacks back to back: ~30 % less per hop than a spin_once
    # loop (EventsExecutor, measured); but while callbacks keep coming it does not return at its
    # timeout, and in one process the lockstep never pauses. So it spins until ``turn`` completes:
    # a steady timer completes it when this loop has something to do (a stop signal to pass on,
    # every node finished, the grace run out; else a signal waited for SIGKILL, and a recorder that
    # stopped on a full disk spun on until the simulator's messages ended, measured), and with a
    # LocalBus (the composed layout, whose lockstep runs in bus.drain between executor turns) the
    # bus when it gets work, so an idle spin returns at once
    turn = [Future()]
    bus = local_bus.active()

    def wake() -> None:
        if not turn[0].done():
            turn[0].set_result(True)

    def check() -> None:
        stop.check_launcher()
        if ((stop.received and deadline is None) or all(n.finished for n in nodes)
                or (deadline is not None and time.monotonic() > deadline)):
            wake()
    if bus is not None:
        bus.wake = wake
    timer = nodes[0].create_timer(0.05, check, clock=Clock(clock_type=ClockType.STEADY_TIME))
    while not all(n.finished for n in nodes):
        if turn[0].done():
            turn[0] = Future()
        if bus is not None and bus.pending:
            bus.drain(DRAIN_SLICE)
            executor.spin_once(timeout_sec=0)  # timers, the handshake, outside subscriptions
        else:
            executor.spin_until_future_complete(turn[0], timeout_sec=0.05)
        check()
        if stop.received and deadline is None:
            deadline = time.monotonic() + grace
            for node in nodes:
                if not node.finished:
                    node.interrupt(f"signal {stop.name}")
        if deadline is not None and time.monotonic() > deadline:
            break
    nodes[0].destroy_timer(timer)
    return 128 + stop.received[0] if stop.received else 0


DRAIN_SLICE = 0.01
"""How long [s] the composed layout's LocalBus delivers before the executor gets a turn (a turn costs
about 0.2 ms on this machine, measured: 2 % at this slice)."""

FLUSH_TIMEOUT = 8.0
"""How long [s] the nodes of a completed run (done, diverged, crashed) wait, in all, for their subscribers'
acknowledgements: past FastDDS's 3 s heartbeat period (a lagging reader's repair comes with a
heartbeat), within the recorder's 10 s drain and the launcher's 10 s grace."""
STOPPED_FLUSH_TIMEOUT = 1.0
"""The same for a run that did not complete (aborted, a stop signal): the graph is stopped when a
node died, and a dead reader never acknowledges (waiting 8 s made every crash 8 s slower to
exit, measured); its bag is incomplete anyway, and a live recorder answers within milliseconds."""


RECORDER_WAIT = 4.0
"""How long [s] the nodes of a run that did not complete keep spinning for the recorder's
``closed`` (quad_lockstep.handshake), so that it can still get what it lacks from live
writers: a loaded recorder can be tens of ticks behind when a killed node stops the run."""


def flush(nodes: Sequence, complete: bool, executor=None) -> None:
    """Let every node's last messages reach their subscribers: spin ``executor`` until the recorder,
    if one took part, closed its bag (at most FLUSH_TIMEOUT if the run is ``complete`` (done,
    diverged, crashed), else RECORDER_WAIT), then wait for the acknowledgements (nodes with a ``flush``
    method), at most FLUSH_TIMEOUT in all if complete, else STOPPED_FLUSH_TIMEOUT."""
    waiting = [n.handshake for n in nodes if hasattr(n, "handshake") and n.handshake.awaits_recorder]
    if executor is not None and waiting:
        until = time.monotonic() + (FLUSH_TIMEOUT if complete else RECORDER_WAIT)
        bus = local_bus.active()
        while any(h.awaits_recorder for h in waiting) and time.monotonic() < until:
            if bus is not None and bus.pending:
                bus.drain(DRAIN_SLICE)
            executor.spin_once(timeout_sec=0.02)
    deadline = time.monotonic() + (FLUSH_TIMEOUT if complete else STOPPED_FLUSH_TIMEOUT)
    for node in nodes:
        if hasattr(node, "flush"):
            node.flush(max(0.0, deadline - time.monotonic()))


def flush_outputs() -> None:
    """Python's buffers of stdout and stderr written out (before an exit that skips them)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass


@contextmanager
def teardown_guard(code: int, armed: bool, timeout: float = TEARDOWN_TIMEOUT) -> Iterator[None]:
    """Around the rclpy teardown (executor shutdown, destroy_node, rclpy shutdown) of a process whose
    nodes finished (``armed``: their messages flushed, the recorder's bag closed): should it take
    longer than ``timeout`` s, the process writes one line on stderr and exits with its own ``code``
    without it. Ours: that teardown deadlocks now and then on a loaded machine (docs/reliability.md,
    "Known issues"), once seen spinning in Fast DDS's participant teardown with the GIL held. Should
    the hang hold the GIL, so that the watchdog thread cannot run, faulthandler writes every thread's
    stack on stderr STACK_DUMP_DELAY s later (where it hangs, for the log), and STACK_EXIT_DELAY s
    after that :class:`~quad_lockstep.exit_timer.ExitTimer`, which needs no Python, exits with
    ``code``: the process ends by itself, a launcher's or not."""
    if not armed:
        yield
        return

    def leave() -> None:
        flush_outputs()  # os._exit does not flush them
        os.write(2, f"[{os.getpid()}] rclpy teardown still running after {timeout:g} s: "
                    f"exiting {code} without it (every output was complete)\n".encode())
        os._exit(code)
    flush_outputs()  # the exit timer flushes nothing
    watchdog = threading.Timer(timeout, leave)
    watchdog.daemon = True
    watchdog.start()
    faulthandler.dump_traceback_later(timeout + STACK_DUMP_DELAY, file=sys.__stderr__)
    last_resort = ExitTimer(timeout + STACK_DUMP_DELAY + STACK_EXIT_DELAY, code)
    try:
        yield
    finally:
        last_resort.cancel()
        faulthandler.cancel_dump_traceback_later()
        watchdog.cancel()


def run_node(factory: Callable[[], object], name: str, args: list[str] | None = None) -> int:
    """Run one graph node in this process until it finishes; returns the process exit code."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    try:
        try:
            node = factory()
        except (ParameterError, ConfigError) as exc:
            print(f"{name}: {exc}" if not str(exc).startswith(f"{name}:") else str(exc), file=sys.stderr)
            return EXIT_CONFIG
        executor = EventsExecutor()
        executor.add_node(node)
        interrupted = spin_until_finished(executor, [node], stop)
        flush([node], complete=not interrupted and getattr(node, "run_completed", False), executor=executor)
        code = node.exit_code or interrupted
        with teardown_guard(code, armed=bool(getattr(node, "finished", False))):
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
        return code
    finally:
        rclpy.try_shutdown()


def node_main(factory: Callable[[], object], name: str) -> Callable[[list[str] | None], int]:
    """The ``main(args=None) -> exit code`` of a node module (and its console command)."""
    def main(args: list[str] | None = None) -> int:
        return run_node(factory, name, args)
    return main
