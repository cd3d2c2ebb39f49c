"""FastDDS shared-memory files of a run's processes, and their removal once those processes died (ours).

FastDDS keeps a segment per participant and a port per listener in /dev/shm (``fastrtps_*``); a
process that exits normally removes its own, a SIGKILLed one leaves them (16-25 files, 0.3-0.6 MB
a run, measured), and nothing removes them later. The names carry no PID, so the launcher notes,
while its children live, which of these files each has mapped or open (/proc/PID/maps, /proc/PID/fd),
and at the end removes those that no live process maps or holds open. A file seen in one of its
processes need not be the run's own: a reader maps the segment of every writer it is matched with,
and ports are shared by the participants of every run on the machine (measured: the fault
campaign's four runs at once shared them). Removing a segment that a live participant of another
run still owned broke that run: two graphs in their own namespaces on one domain, the composed
one ended first and removed 6 files, and in the other a recorder no longer heard the trajectory
generator, or the simulator never heard two of its nodes report. Files it never saw in one of its
own processes are never touched.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

SHM_DIR = Path("/dev/shm")
PREFIX = "fastrtps_"


def _paths_of(pid: int | str) -> set[str]:
    """The FastDDS /dev/shm files process ``pid`` maps or holds open (empty if it is gone or not ours)."""
    found: set[str] = set()
    prefix = str(SHM_DIR / PREFIX)
    try:
        with open(f"/proc/{pid}/maps") as maps:
            for line in maps:
                at = line.find(prefix)
                if at >= 0:
                    found.add(line[at:].rstrip("\n").removesuffix(" (deleted)"))
    except OSError:
        pass
    try:
        for fd in os.scandir(f"/proc/{pid}/fd"):
            try:
                target = os.readlink(fd.path)
            except OSError:
                continue
            if target.startswith(prefix):
                found.add(target)
    except OSError:
        pass
    return found


def is_port(path: str) -> bool:
    return os.path.basename(path).startswith(PREFIX + "port")


def in_use() -> set[str]:
    """Every FastDDS /dev/shm file some live process (that we may inspect) maps or holds open."""
    used: set[str] = set()
    for entry in os.scandir("/proc"):
        if entry.name.isdigit():
            used |= _paths_of(entry.name)
    return used


class ShmLedger:
    """The FastDDS files seen in a run's processes (``note``), removed at the end (``remove_dead``)."""

    def __init__(self) -> None:
        self.seen: set[str] = set()

    def note(self, pids: Iterable[int]) -> None:
        for pid in pids:
            self.seen |= _paths_of(pid)

    def left(self) -> list[str]:
        """The files seen that still exist and that no live process maps or holds open."""
        left = {p for p in self.seen if os.path.exists(p)}
        return sorted(left - in_use() if left else left)

    def remove_dead(self) -> list[str]:
        """Once the run's processes are gone: remove the files seen that no live process uses
        (``left``); returns what was removed."""
        removed = []
        for path in self.left():
            try:
                os.unlink(path)
                removed.append(path)
            except OSError:
                continue
        return removed
