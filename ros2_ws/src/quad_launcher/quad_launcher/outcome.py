"""How a launcher run ends, said once (ours): each way is a row of :data:`WAYS`, with the run status
it gives, the launcher's exit code and its line.

The launcher notes a :class:`Finding` for each thing that went wrong (a node that died, a full
disk, a bag that lacks messages, ...), from what it observed (exit codes, the simulator's
status.json, the bag), never from the text of a message. :func:`verdict` takes the first finding
in the table's order: it decides the exit code; every finding's line is printed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from quad_msgs_py.run_status import ABORTED, DONE, EXIT_FAILED, EXIT_OK


@dataclass(frozen=True)
class Way:
    """One way a run ends."""
    status: str | None  # the run status it forces (None: the simulator's own stands)
    exit_code: int | None  # the launcher's exit code (None: 128 + the signal's number)
    line: str  # the launcher's line: str.format of the finding's values


# In order of precedence: the first finding of a run decides its exit code.
WAYS: dict[str, Way] = {
    "interrupted": Way(None, None, "interrupted by signal {signal}"),
    "node_refused_parameters": Way(ABORTED, EXIT_FAILED, "{what} refused its parameters ({exit})"),
    "node_died": Way(ABORTED, EXIT_FAILED, "{what} died ({exit})"),
    "status_unreadable": Way(ABORTED, EXIT_FAILED, "status.json unreadable: {error}"),
    "disk_full": Way(ABORTED, EXIT_FAILED, "disk full: the recorder could not write the bag {bag}"),
    "bag_not_recovered_disk_full": Way(ABORTED, EXIT_FAILED, "{note}"),
    "simulator_not_joined": Way(ABORTED, EXIT_FAILED, "node '{node}' has not reported within {timeout:g} s"),
    "external_not_joined": Way(None, EXIT_FAILED, "external node '{node}' never joined (waited the "
                                                  "simulator's discovery_timeout, {timeout:g} s)"),
    "untrusted": Way(None, EXIT_FAILED, "FAILED: {rejected} input messages rejected, {intrusions} foreign "
                                        "handshake/status messages or publishers, {foreign} foreign messages "
                                        "kept apart in the bag (--tolerate-rejected to accept such a run)"),
    "offline_different": Way(None, EXIT_FAILED, "graph vs offline runner: DIFFERENT: {different}"),
    "bag_lacks_messages": Way(None, EXIT_FAILED, "WARNING: the bag lacks messages that were published: {missing}"),
    "not_done": Way(None, EXIT_FAILED, "{status}: {reason}"),
    "done": Way(None, EXIT_OK, "{status}: {reason}"),
}

CHECKED = ("external_not_joined", "untrusted", "offline_different", "bag_lacks_messages")
"""The ways the launcher finds by its own checks after the run (their lines are printed then)."""


@dataclass(frozen=True)
class Finding:
    """A way the run ended (a key of :data:`WAYS`) with the values its line names."""
    way: str
    values: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.way not in WAYS:
            raise KeyError(f"not a way a run ends: {self.way!r}")

    @property
    def line(self) -> str:
        return WAYS[self.way].line.format(**self.values)

    def exit_code(self) -> int:
        code = WAYS[self.way].exit_code
        return 128 + int(self.values["signal"]) if code is None else code


def final(status: str, reason: str) -> Finding:
    """The simulator's own end: ``done``, or any other final status."""
    return Finding("done" if status == DONE else "not_done", {"status": status, "reason": reason})


def verdict(findings: list[Finding]) -> Finding:
    """The finding that decides the run's exit code: the first in the order of :data:`WAYS`."""
    order = list(WAYS)
    return min(findings, key=lambda f: order.index(f.way))


def forced_status(findings: list[Finding], status: str) -> str:
    """The run status after the findings: ``status`` unless one of them forces another."""
    forced = [WAYS[f.way].status for f in findings if WAYS[f.way].status is not None]
    return forced[0] if forced and status == DONE else status
