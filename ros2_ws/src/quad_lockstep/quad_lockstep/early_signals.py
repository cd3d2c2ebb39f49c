"""Ctrl-C or SIGTERM before a process has set up its own handling: one line and exit 128 + N.

Python raises KeyboardInterrupt wherever a SIGINT lands, so one that comes while the launcher or a
node is still importing (their first second) would end in a traceback. Every process of the graph
therefore starts as ``python -m quad_lockstep.early_signals MODULE ARGS...`` (:func:`run`): the
handlers are installed before ``MODULE`` and its imports load, then ``MODULE`` runs as ``__main__``,
as ``python -m MODULE ARGS...`` would run it. The process's own handlers (quad_lockstep.runner, the launcher's) replace it once there is
something to stop cleanly. Until then there is nothing to close, and the process ends at once
(``os._exit``): an exception raised from the handler would unwind through whatever was running,
numba's compiler included, and print its traceback. A process the launcher started says on stdout
(:data:`HANDLED`) that its handler is in place; before that line (Python's own start-up, its
packages' ``__init__``) the launcher stops it with SIGKILL, which prints nothing.
"""
from __future__ import annotations

import os
import runpy
import signal
import sys

LAUNCHED_BY = "QUAD_MRAC_LAUNCHER_PID"  # set by the launcher for its children
HANDLED = "[early_signals] handled"  # a launched process's first line: its signals are handled


def install(command: str = "") -> None:
    """``command``: what the line names (default: the program, ``simulator_node.py``)."""
    command = command or os.path.basename(sys.argv[0])

    def stop(number: int, frame: object) -> None:
        print(f"{command}: interrupted by {signal.Signals(number).name} before it started", file=sys.stderr,
              flush=True)
        os._exit(128 + number)

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, stop)
    if os.environ.get(LAUNCHED_BY):
        try:
            print(HANDLED, flush=True)
        except OSError:  # nobody reads the output (the launcher is gone): the node still flies
            pass


def run(module: str, command: str = "") -> None:
    """Installs the handlers, then runs ``module`` as ``__main__`` with the remaining arguments;
    the line names ``command`` (default: the module's file, ``simulator_node.py``)."""
    install(command or f"{module.rsplit('.', 1)[-1]}.py")
    runpy.run_module(module, run_name="__main__", alter_sys=True)


def command(module: str) -> list[str]:
    """The command line that starts ``module`` in a process of its own, handlers first."""
    return [sys.executable, "-m", "quad_lockstep.early_signals", module]


if __name__ == "__main__":
    run(sys.argv.pop(1))
