"""Bring your own node: ``launch.py --external NODE`` leaves a role to a separate process written
with quad_lockstep.api (examples/pd_position_controller), and ``--namespace`` lets two
graphs share one ROS domain. Short runs; most of the wall time is process start-up."""
import json
import os
import re
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages
from quad_msgs_py.parameters import ConfigError
from quad_lockstep.run_token import RUN_TOKEN_ENV
from quad_msgs_py.topics import graph_name, in_namespace
from quad_launcher.domain import DOMAIN_RANGE, DomainLease
from quad_launcher.graph import check_namespace
from rosbags.highlevel import AnyReader
from scipy.spatial.transform import Rotation

from conftest import EXTERNAL_LINE, external_env

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

ROOT = Path(__file__).resolve().parents[1]
PYTHON = str(ROOT / ".venv" / "bin" / "python")
LAUNCH = [PYTHON, str(ROOT / "scripts" / "launch.py"), "--config", str(ROOT / "config" / "paper_T10.yaml")]
EXAMPLE = ROOT / "examples" / "pd_position_controller"
# The vehicle's mass until 35 s in config/paper_T10.yaml (1.2 x 0.063 kg). A PD has no integral action:
# with the article's m_bar = 0.0315 kg its thrust would hold 42 % of the weight, so it gets the true mass.
TRUE_MASS = 1.2 * 0.063
class Launcher:
    """scripts/launch.py in the background; its stderr lines collected, the --external line awaited."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([*LAUNCH, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     cwd=ROOT, env={k: v for k, v in os.environ.items() if k != RUN_TOKEN_ENV})
        self.lines: list[str] = []
        self.waiting: re.Match | None = None
        self._announced = threading.Event()
        self._stderr = threading.Thread(target=self._read, daemon=True)
        self._stderr.start()
        self._stdout = threading.Thread(target=self.proc.stdout.read, daemon=True)
        self._stdout.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line)
            match = EXTERNAL_LINE.search(line.rstrip("\n"))
            if match and self.waiting is None:
                self.waiting = match
                self._announced.set()
        self._announced.set()

    def wait_for_external(self, timeout: float = 900.0) -> re.Match:  # a hang guard only
        assert self._announced.wait(timeout), "the launcher never said which node it waits for"
        assert self.waiting is not None, "".join(self.lines)[-3000:]
        return self.waiting

    def finish(self, timeout: float = 900.0) -> tuple[int, str]:  # a hang guard only
        code = self.proc.wait(timeout)
        self._stderr.join(10)
        return code, "".join(self.lines)


def start_example(waiting: re.Match) -> subprocess.Popen:
    """The example controller as its own process, with what the launcher's line says it needs."""
    env = dict(os.environ, ROS_DOMAIN_ID=waiting["domain"], ROS_AUTOMATIC_DISCOVERY_RANGE=waiting["range"],
               PYTHONPATH=str(EXAMPLE), **external_env(waiting))
    return subprocess.Popen([PYTHON, "-m", "pd_position_controller.node", *waiting["args"].split()], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def messages(bag: Path, topic: str) -> dict[int, object]:
    """Stamp [ns] -> message of ``topic``, read by mcap_ros2 (not ours)."""
    out = {}
    for m in read_ros2_messages(str(next(bag.glob("*.mcap"))), topics=[topic]):
        stamp = m.ros_msg.header.stamp
        out[stamp.sec * 1_000_000_000 + stamp.nanosec] = m.ros_msg
    return out


def vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def test_a_pd_controller_of_its_own_joins_through_external_and_its_law_is_what_flew(tmp_path):
    out = tmp_path / "pd"
    launcher = Launcher("--external", "position_controller", "--duration", "1.5", "--out", str(out),
                        "--set", "position_controller.kp=5.0", "--set", f"/**.nominal_mass={TRUE_MASS}")
    waiting = launcher.wait_for_external()
    assert waiting["node"] == "position_controller"
    params = yaml_section(out / "params.yaml", "position_controller")
    assert params == {"kp": 5.0}  # its own --set only: the config's section describes our node, not this one
    example = start_example(waiting)
    code, stderr = launcher.finish()
    example_out, _ = example.communicate(timeout=900)  # a hang guard only
    assert code == 0, stderr[-3000:]
    assert example.returncode == 0, example_out[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "done" and m["ticks"] == 1500
    assert m["published"]["/quad/accel_cmd"] == 1500 and m["published"]["/quad/mrac/delta_hat"] == 0
    assert "bag_missing" not in m  # every published message is in the bag
    # the bag's commands are the PD law of the example on the bag's own odometry and reference
    odom, ref, accel = (messages(out / "bag", t) for t in ("/quad/odom", "/quad/reference", "/quad/accel_cmd"))
    assert len(accel) == 1500 and set(accel) <= set(odom) and set(accel) <= set(ref)
    worst = 0.0
    for stamp, cmd in accel.items():
        o, r = odom[stamp], ref[stamp]
        q = o.pose.pose.orientation
        velocity = Rotation.from_quat([q.x, q.y, q.z, q.w]).apply(vec(o.twist.twist.linear))
        point = r.points[0]
        u = (vec(point.accelerations[0].linear) + 5.0 * (vec(point.transforms[0].translation) - vec(o.pose.pose.position))
             + 3.0 * (vec(point.velocities[0].linear) - velocity) + np.array([0.0, 0.0, 9.81]))
        worst = max(worst, float(np.abs(vec(cmd.accel.linear) - u).max()))
    assert worst < 1e-12, worst


def test_the_simulator_too_can_be_external_and_the_run_completes_with_its_bag(tmp_path):
    """Our own simulator node started by hand in place of the launcher's: it gets the run's values
    (duration, status file, the recorder to wait for) from the params file the launcher names."""
    out = tmp_path / "sim"
    launcher = Launcher("--external", "simulator", "--duration", "0.3", "--out", str(out))
    waiting = launcher.wait_for_external()
    env = dict(os.environ, ROS_DOMAIN_ID=waiting["domain"], ROS_AUTOMATIC_DISCOVERY_RANGE=waiting["range"],
               **external_env(waiting))
    simulator = subprocess.run([PYTHON, "-m", "quad_sim.nodes.simulator_node", *waiting["args"].split()], env=env,
                               capture_output=True, text=True, timeout=900)
    code, stderr = launcher.finish()
    assert simulator.returncode == 0, simulator.stdout[-2000:] + simulator.stderr[-2000:]
    assert code == 0, stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "done" and m["ticks"] == 300 and m["published"]["/quad/motor_cmd"] == 300
    assert "bag_missing" not in m


def yaml_section(path: Path, node: str) -> dict:
    import yaml
    return yaml.safe_load(path.read_text())[node]["ros__parameters"]


@pytest.mark.parametrize("node", ["attitude_controller", "simulator"])
def test_an_external_node_that_never_joins_is_named_in_one_line_and_fails_the_run(tmp_path, node):
    """The simulator's discovery_timeout bounds the wait (for an external simulator, the launcher
    waits that long for the nodes to see tick 0). From the config: an external node's own --set
    values go to it unchecked, not into the launcher's copy of our node's parameters."""
    config = tmp_path / "short.yaml"
    config.write_text((ROOT / "config" / "paper_T10.yaml").read_text().replace(
        "simulator:\n  ros__parameters:\n", "simulator:\n  ros__parameters:\n    discovery_timeout: 2.0\n"))
    launcher = Launcher("--config", str(config), "--external", node, "--duration", "0.2", "--no-bag",
                        "--out", str(tmp_path / "absent"))
    assert launcher.wait_for_external()["node"] == node
    code, stderr = launcher.finish()
    assert code == 1
    assert f"[launch] external node '{node}' never joined (waited the simulator's discovery_timeout, 2 s)" in stderr


def test_two_graphs_in_their_own_namespaces_share_one_domain_and_each_equals_the_offline_runner(tmp_path):
    with DomainLease(ids=DOMAIN_RANGE) as lease:  # an id no other un-namespaced run holds now
        domain = lease.id
    runs = {"/uav1": ("--set", "position_controller.mode=pid", "--set-at", "0.2", "position_controller.pid.kp_z=2"),
            "/uav2": ("--composed",)}
    launchers = {ns: Launcher("--namespace", ns, "--domain-id", str(domain), "--duration", "0.5", "--check-offline",
                              "--out", str(tmp_path / ns.strip("/")), *extra) for ns, extra in runs.items()}
    for ns, launcher in launchers.items():
        code, stderr = launcher.finish()
        assert code == 0, f"{ns}: {stderr[-3000:]}"
        assert f"ROS_DOMAIN_ID={domain}, namespace {ns}" in stderr and "identical in every signal" in stderr
        m = json.loads((tmp_path / ns.strip("/") / "metrics.json").read_text())
        assert m["ticks"] == 500 and m["position_mode"] == ("pid" if ns == "/uav1" else "case1")
        assert set(m["offline_difference"].values()) == {0.0}
        assert m["published"]["/quad/odom"] == 500  # its own graph's messages only, none of the other's
    # /uav1's bag holds its own graph's parameter record, under the graph's names
    with AnyReader([tmp_path / "uav1" / "bag"]) as reader:
        changes = [(msg.node, p.name, p.value.double_value) for con, _, raw in reader.messages()
                   if con.topic == "/quad/parameter_events"
                   for msg in [reader.deserialize(raw, con.msgtype)] for p in msg.changed_parameters]
    assert changes == [("/position_controller", "pid.kp_z", 2.0)]


def test_graph_topics_move_under_a_namespace_and_back():
    assert in_namespace("/quad/odom", "/uav1") == "/uav1/quad/odom" == in_namespace("/quad/odom", "/uav1/")
    assert in_namespace("/clock", "/") == "/clock"
    assert graph_name("/uav1/quad/odom", "/uav1") == "/quad/odom"
    assert graph_name("/uav10/quad/odom", "/uav1") is None and graph_name("/quad/odom", "/uav1") is None
    assert graph_name("/quad/odom", "/") == "/quad/odom"
    assert check_namespace("/team_a/uav1") == "/team_a/uav1"
    for bad in ("uav1", "/uav1/", "/1uav", "/uav-1"):
        with pytest.raises(ConfigError, match="allowed an absolute ROS namespace"):
            check_namespace(bad)
