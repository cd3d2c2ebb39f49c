"""The sweep's live line on stderr: done / total, failures, flights per second, time left (ours)."""
from __future__ import annotations

import sys
import time
from typing import TextIO


class SweepProgress:
    """Call :meth:`update` after each finished flight, :meth:`done` at the end."""

    def __init__(self, total: int, already: int, stream: TextIO = sys.stderr) -> None:
        self.total, self.done_count, self.failures = total, already, 0
        self.stream, self.start, self.ran = stream, time.monotonic(), 0

    def line(self) -> str:
        elapsed = time.monotonic() - self.start
        rate = self.ran / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done_count) / rate if rate > 0 else float("nan")
        eta = f"{left:6.0f} s left" if left == left else "   ? s left"
        return (f"[sweep] {self.done_count}/{self.total} flights, {self.failures} not done, "
                f"{rate:5.2f} flights/s, {eta}")

    def update(self, status: str) -> None:
        self.done_count += 1
        self.ran += 1
        self.failures += status != "done"
        self.stream.write("\r" + self.line())
        self.stream.flush()

    def note(self, text: str) -> None:
        """``text`` on a line of its own, over the live line (which the next update writes again)."""
        self.stream.write("\r" + f"[sweep] {text}".ljust(len(self.line())) + "\n")
        self.stream.flush()

    def done(self) -> None:
        self.stream.write("\r" + self.line() + "\n")
        self.stream.flush()
