"""A ROS_DOMAIN_ID of its own for every run, so two runs at once never see each other.

Ids come from a lock-file range: the lease holds an exclusive ``flock`` on
``<lock_dir>/domain_<id>.lock`` (``domain_<id>_uav1.lock`` for a run under the namespace /uav1,
which shares the domain with runs in other namespaces) for as long as the run lasts (the kernel drops it if the launcher
dies, so a crashed run never blocks an id). Discovery is localhost-only on top of that.
"""
from __future__ import annotations

import fcntl
import os
import random
from pathlib import Path

# FastDDS maps a domain to UDP ports 7400 + 250 * id (+ offsets): ids above 232 overflow the port
# range. Ours: 101-199 stays clear of the default 0 and of small ids people pick by hand.
DOMAIN_RANGE = range(101, 200)
LOCK_DIR = Path(os.environ.get("QUAD_MRAC_DOMAIN_LOCKS", "/tmp/quad_mrac_domains"))


class DomainBusy(RuntimeError):
    """No id of the range asked for is free."""


class DomainLease:
    """An exclusive ROS domain id (``id``) until :meth:`release` (or the process ends)."""

    def __init__(self, lock_dir: Path = LOCK_DIR, ids: range = DOMAIN_RANGE, namespace: str = "") -> None:
        suffix = namespace.replace("/", "_").rstrip("_")
        lock_dir.mkdir(parents=True, exist_ok=True)
        candidates = list(ids)
        random.shuffle(candidates)  # parallel launchers rarely race for the same id
        for domain in candidates:
            fd = os.open(lock_dir / f"domain_{domain}{suffix}.lock", os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            self.id, self._fd = domain, fd
            return
        what = f"ROS domain id {ids.start} is" if len(ids) == 1 else f"every ROS domain id in {ids.start}-{ids.stop - 1} is"
        where = f" in namespace {namespace}" if namespace else ""
        raise DomainBusy(f"{what} in use by another run{where} ({lock_dir})")

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "DomainLease":
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
