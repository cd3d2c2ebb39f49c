"""A token bucket for a node's /diagnostics reports (ours)."""
from __future__ import annotations

import time


class ReportBudget:
    """At most ``burst`` /diagnostics reports at once and ``rate`` per second after that (a token
    bucket, steady clock; ours): a burst of foreign messages costs a node a counter increment each,
    not a publication each (a report per rejection would starve the lockstep under a flood)."""

    def __init__(self, burst: int = 100, rate: float = 20.0) -> None:
        self.burst, self.rate = burst, rate
        self._tokens, self._at = float(burst), time.monotonic()
        self.suppressed = 0

    def take(self) -> bool:
        now = time.monotonic()
        self._tokens = min(self.burst, self._tokens + (now - self._at) * self.rate)
        self._at = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        self.suppressed += 1
        return False
