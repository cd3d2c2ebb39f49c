"""docs/reproduction.md is what its generator writes: every generated block equals what
scripts/reproduce.py computes now from its flights (offline, about 30 s of CPU)."""
import subprocess

import pytest
from conftest import PYTHON, ROOT

pytestmark = pytest.mark.slow  # every flight of the reproduction page: not in the quick tier


def test_every_generated_block_of_the_reproduction_page_is_current():
    result = subprocess.run([PYTHON, str(ROOT / "scripts" / "reproduce.py"), "--check"], capture_output=True,
                            text=True, timeout=3600, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-3000:] + "\nrun: .venv/bin/python scripts/reproduce.py"
