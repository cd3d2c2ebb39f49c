"""The graph's processes forked from the launcher (ours), instead of started as new interpreters.

The launcher has imported every node's module and loaded the run's kernels (its warm-up) by the time
it starts the graph, so a forked child begins where a new interpreter would arrive a few seconds of
CPU later (imports, numba's cache). The child then runs as ``python -m quad_lockstep.early_signals
MODULE ARGS...`` would: its own session, stdin from /dev/null, stdout and stderr into one pipe, the
environment it is given, no descriptor of the launcher's, the launcher's exit handlers dropped and
its own run at the end. Its exit status is Python's: the code of ``SystemExit``, 1 after a traceback,
death by SIGINT for an uncaught KeyboardInterrupt.

The launcher has not called ``rclpy.init`` (no DDS participant, no executor thread exists); the
threads it has are idle ones of libraries (OpenBLAS's pool, which handles fork itself, and
LTTng-UST's listeners, which wait on a futex for a session daemon). ``/proc/PID/comm`` names the
node (``ps -o comm``, psutil's ``name()``); the command line stays the launcher's.
"""
from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
import traceback
from pathlib import Path
from typing import IO

from quad_lockstep import early_signals

COMM_LENGTH = 15  # the kernel's limit on /proc/PID/comm, in bytes


def process_name(name: str) -> str:
    """What ``/proc/PID/comm`` of the launcher's child ``name`` says (its first 15 bytes)."""
    return name.encode()[:COMM_LENGTH].decode(errors="ignore")


def module_of(cmd: list[str]) -> tuple[str, list[str]] | None:
    """``(MODULE, ARGS)`` of a command of :func:`quad_lockstep.early_signals.command`, else None."""
    prefix = early_signals.command("")[:-1]
    if cmd[:len(prefix)] == prefix and len(cmd) > len(prefix):
        return cmd[len(prefix)], cmd[len(prefix) + 1:]
    return None


class ForkedProcess:
    """The part of ``subprocess.Popen``'s interface the supervisor uses, for a forked child."""

    def __init__(self, name: str, module: str, args: list[str], env: dict[str, str]) -> None:
        read_end, write_end = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: never returns
            os.close(read_end)
            _run_child(name, module, args, env, write_end)
        os.close(write_end)
        self.pid = pid
        self.returncode: int | None = None
        self.stdout: IO[str] = open(read_end, encoding="utf-8", errors="replace", buffering=1)
        self._reaped = threading.Lock()

    def poll(self) -> int | None:
        return self._wait(os.WNOHANG)

    def wait(self) -> int:
        code = self._wait(0)
        assert code is not None
        return code

    def _wait(self, flags: int) -> int | None:
        if not self._reaped.acquire(blocking=not flags & os.WNOHANG):
            return None  # another thread waits for it (as Popen.poll answers then)
        try:
            if self.returncode is None:
                pid, status = os.waitpid(self.pid, flags)
                if pid == self.pid:
                    self.returncode = os.waitstatus_to_exitcode(status)
            return self.returncode
        finally:
            self._reaped.release()


def _run_child(name: str, module: str, args: list[str], env: dict[str, str], output: int) -> None:
    code = 1
    try:
        os.setsid()
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(output, 1)
        os.dup2(output, 2)
        for fd in [int(entry) for entry in os.listdir("/proc/self/fd")]:
            if fd > 2:
                try:
                    os.close(fd)
                except OSError:  # the directory's own descriptor, closed already
                    pass
        sys.stdin = open(0, closefd=False)
        sys.stdout = open(1, "w", buffering=1, closefd=False)
        sys.stderr = open(2, "w", buffering=1, closefd=False)
        Path("/proc/self/comm").write_text(process_name(name))
        for number in (signal.SIGINT, signal.SIGTERM, signal.SIGCHLD):
            signal.signal(number, signal.SIG_DFL)
        atexit._clear()
        os.environ.clear()
        os.environ.update(env)
        sys.argv = [module, *args]
        sys.modules.pop(module, None)  # it runs afresh as __main__, as under ``python -m``
        early_signals.run(module)
        code = 0
    except SystemExit as stop:
        code = _exit_code(stop.code)
    except KeyboardInterrupt:
        traceback.print_exc()
        code = -signal.SIGINT
    except BaseException:
        traceback.print_exc()
    finally:
        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        if code == -signal.SIGINT:  # as Python dies of an uncaught KeyboardInterrupt
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGINT)
        os._exit(code)


def _exit_code(code: object) -> int:
    """The status ``sys.exit(code)`` ends a process with (its message printed, as Python does)."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code & 0xFF
    print(code, file=sys.stderr)
    return 1
