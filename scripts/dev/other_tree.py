"""Another revision of this repository beside the working tree, for scripts that compare the two
(scripts/dev/fingerprints.py, scripts/dev/bench_against.py): a temporary git worktree, and the environment
that makes a Python process import that tree's packages ahead of the editable install."""
from __future__ import annotations

import contextlib
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Iterator

ROOT = Path(__file__).resolve().parents[2]


@contextlib.contextmanager
def checkout(rev: str) -> Iterator[Path]:
    """The tree of ``rev`` in a temporary git worktree, removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(root), rev], check=True)
        try:
            yield root
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(root)], check=True)


def environment(root: Path) -> dict[str, str]:
    """This process's environment with the packages of the tree at ``root`` first on PYTHONPATH."""
    packages = [str(p.parent) for p in sorted((root / "ros2_ws" / "src").glob("*/setup.py"))]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(packages)}
