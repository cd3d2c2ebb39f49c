"""Ray instances for the tests of sweeps and tuning: each in a temporary directory of its own, and
no process naming it may outlive the test (other people's Ray instances on this machine are never
touched)."""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time
from pathlib import Path

import psutil

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def write(tmp: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp / name
    path.write_text(text)
    return path


def assert_no_process_left(path: str) -> None:
    """No process names ``path`` (a Ray instance's temporary directory) any more."""
    def ours() -> list[psutil.Process]:
        found = []
        for proc in psutil.process_iter(["cmdline"]):
            try:
                if any(path in part for part in proc.info["cmdline"] or ()):
                    found.append(proc)
            except (psutil.NoSuchProcess, psutil.AccessDenied):
                pass
        return found
    gone_by = time.monotonic() + 300.0  # Ray's processes exit on their own after shutdown (seconds; minutes under load)
    while ours() and time.monotonic() < gone_by:
        time.sleep(0.2)
    left = ours()
    for proc in left:  # only processes of this test's instance
        proc.kill()
    assert not left, f"Ray processes outlived the test: {[p.pid for p in left]}"


@contextlib.contextmanager
def ray_temp_dir():
    path = tempfile.mkdtemp(prefix="qsw", dir="/tmp")
    try:
        yield path
        assert_no_process_left(path)
    finally:
        shutil.rmtree(path, ignore_errors=True)
