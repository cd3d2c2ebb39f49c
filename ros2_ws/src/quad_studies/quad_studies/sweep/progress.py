"""The sweep's live line on stderr: done / total, failures, flights per second, time left (ours).

On a terminal one line, rewritten in place after every flight; in a log (stderr not a terminal) a
plain line each time the sweep passes another ``step`` of its flights, and at the end, as the
launcher's progress does (quad_launcher.supervisor.Progress).
"""
from __future__ import annotations

import sys
import time
from typing import TextIO


class SweepProgress:
    """Call :meth:`update` after each finished flight, :meth:`done` at the end."""

    def __init__(self, total: int, already: int, stream: TextIO = sys.stderr, step: float = 0.1) -> None:
        self.total, self.done_count, self.failures = total, already, 0
        self.stream, self.start, self.ran = stream, time.monotonic(), 0
        self.tty, self.step = stream.isatty(), step
        self._printed_step, self._printed_count = self._step(), already  # off a terminal: the last line's

    def _step(self) -> int:
        return int(self.done_count / self.total / self.step + 1e-9) if self.total else 0

    def line(self) -> str:
        elapsed = time.monotonic() - self.start
        rate = self.ran / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done_count) / rate if rate > 0 else float("nan")
        eta = f"{left:6.0f} s left" if left == left else "   ? s left"
        return (f"[sweep] {self.done_count}/{self.total} flights, {self.failures} not done, "
                f"{rate:5.2f} flights/s, {eta}")

    def _print(self) -> None:
        self._printed_step, self._printed_count = self._step(), self.done_count
        self.stream.write(self.line() + "\n")

    def update(self, status: str) -> None:
        self.done_count += 1
        self.ran += 1
        self.failures += status != "done"
        if self.tty:
            self.stream.write("\r" + self.line())
        elif self._step() > self._printed_step:
            self._print()
        self.stream.flush()

    def note(self, text: str) -> None:
        """``text`` on a line of its own (on a terminal over the live line, which the next update
        writes again)."""
        self.stream.write(("\r" + f"[sweep] {text}".ljust(len(self.line())) if self.tty else f"[sweep] {text}") + "\n")
        self.stream.flush()

    def done(self) -> None:
        if self.tty:
            self.stream.write("\r" + self.line() + "\n")
        elif self._printed_count != self.done_count:
            self._print()
        self.stream.flush()
