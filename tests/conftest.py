"""The tests' shared set-up: the repository's paths, the ROS environment of a plain venv, and the
fixtures several test files use (a leased ROS domain; an rclpy context on sim time in one).

Test files import the constants (``from conftest import CONFIG, PYTHON, ROOT``) and name the
fixtures. Every rclpy graph the tests start in this process stays on this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, as the launcher sets it for its runs).
"""
import json
import os
import re
import signal
import subprocess
from collections import Counter
from pathlib import Path

import pytest

import rclpy
from rclpy.context import Context

from quad_launcher.domain import DomainLease
from quad_lockstep.run_token import RUN_NONCE_ENV, RUN_TOKEN_ENV
from quad_run.paths import CONFIG_DIR, ROOT
from ray_instances import ray_temp_dir

PYTHON = str(ROOT / ".venv" / "bin" / "python")  # the interpreter of subprocess runs (scripts/bootstrap.sh)
CONFIG = CONFIG_DIR / "paper_T10.yaml"  # the article's scenario cut to 10 s

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# A suite started in the background of a non-interactive shell (`cmd &`) inherits SIGINT ignored,
# and every process it starts would ignore the Ctrl-C the tests send: give the children the default.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

__all__ = ["CONFIG", "EXTERNAL_LINE", "PYTHON", "ROOT", "external_env", "flown_against_offline", "in_namespace",
           "refusal"]


# The launcher's line for a node it leaves to the user (--external): what that node's process needs.
EXTERNAL_LINE = re.compile(r"\[launch\] waiting up to \S+ s for external node '(?P<node>\w+)': start it with "
                           r"ROS_DOMAIN_ID=(?P<domain>\d+) ROS_AUTOMATIC_DISCOVERY_RANGE=(?P<range>\w+) "
                           r"QUAD_MRAC_RUN_TOKEN=\$\(cat (?P<token_file>\S+)\) QUAD_MRAC_RUN_NONCE=(?P<nonce>[0-9a-f]+) "
                           r"FASTRTPS_DEFAULT_PROFILES_FILE=(?P<profiles>\S+) and (?P<args>.*)$")


def external_env(waiting: re.Match) -> dict[str, str]:
    """The run token the launcher drew, from the file its line names (only its owner may read it),
    the run's nonce and its Fast DDS profiles file, from its line."""
    token_file = Path(waiting["token_file"])
    assert token_file.stat().st_mode & 0o777 == 0o600
    return {RUN_TOKEN_ENV: token_file.read_text().strip(), RUN_NONCE_ENV: waiting["nonce"],
            "FASTRTPS_DEFAULT_PROFILES_FILE": waiting["profiles"]}


def refusal(out, *args: str) -> tuple[int, list[str]]:
    """The exit code and stderr lines of scripts/simulate.py on paper_T10.yaml with ``args``, writing
    under ``out``: what a run refused before it flies says."""
    done = subprocess.run([PYTHON, str(ROOT / "scripts" / "simulate.py"), "--config", str(CONFIG), *args, "--quiet",
                           "--out", str(out)], capture_output=True, text=True, timeout=600, cwd=ROOT)
    return done.returncode, done.stderr.strip().splitlines()


def flown_against_offline(out, preset: str, sets, change: str, layout: str) -> dict:
    """scripts/launch.py on paper_T10.yaml and config/scenarios/``preset``.yaml with ``sets``
    (NODE.PARAM=VALUE), the live ``change`` at 0.2 s, 0.4 s in ``layout`` (composed | processes)
    with --check-offline, into ``out``: its metrics.json, once the run is done, every signal is bit
    for bit the offline runner's and the change is on record."""
    files = [CONFIG, ROOT / "config" / "scenarios" / f"{preset}.yaml"]
    cmd = [PYTHON, str(ROOT / "scripts" / "launch.py"), *(a for f in files for a in ("--config", str(f))),
           *(a for s in sets for a in ("--set", s)), "--set-at", "0.2", change, "--duration", "0.4", "--check-offline",
           "--out", str(out), *(["--composed"] if layout == "composed" else [])]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)  # a hang guard only
    assert res.returncode == 0, res.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "done"
    assert set(m["offline_difference"].values()) == {0.0}, m["offline_difference"]  # every signal, bit for bit
    assert m["parameter_changes"] == [f"0.2 {change}"]
    return m


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: starts graphs, launcher runs or Ray clusters; scripts/test.sh "
                                       "--quick leaves it out")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The files with the most slow tests first, the rest in their order: each file's tests run on
    one worker (scripts/test.sh), so the quick files fill the last minutes of the workers instead of
    one worker flying a graph file alone at the end."""
    slow = Counter(item.path for item in items if item.get_closest_marker("slow"))
    items.sort(key=lambda item: -slow[item.path])  # stable: each file's tests keep their order


@pytest.fixture
def ray_dir():
    """A short temporary directory for one Ray instance (socket paths are limited to ~100 bytes);
    afterwards, no process may still name it, and it is removed (Ray's logs and unpacked packages,
    ~1.6 MB a cluster)."""
    with ray_temp_dir() as path:
        yield path


@pytest.fixture
def ros_domain():
    """A ROS domain id no other run on this machine uses (quad_launcher.domain), for one test."""
    lease = DomainLease()
    yield lease.id
    lease.release()


@pytest.fixture(scope="module")
def ctx():
    """An rclpy context on sim time in a leased ROS domain of its own, for one test module; the
    module's nodes join it (ROS_DOMAIN_ID is set to it meanwhile)."""
    lease = DomainLease()
    saved = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(lease.id)
    context = Context()
    rclpy.init(context=context, domain_id=lease.id, args=["--ros-args", "-p", "use_sim_time:=true"])
    yield context
    rclpy.shutdown(context=context)
    lease.release()
    if saved is None:
        os.environ.pop("ROS_DOMAIN_ID", None)
    else:
        os.environ["ROS_DOMAIN_ID"] = saved


def in_namespace(script: str) -> subprocess.CompletedProcess:
    """``script`` (sh) in a user and mount namespace of its own, where it may mount a tmpfs (as
    root, or as anyone where unprivileged user namespaces are allowed); skips if it cannot."""
    try:
        probe = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                               capture_output=True, text=True, timeout=30)
    except FileNotFoundError:
        pytest.skip("no unshare")
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs in a user namespace here: {probe.stderr.strip()}")
    return subprocess.run(["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True, timeout=600,
                          cwd=ROOT)
