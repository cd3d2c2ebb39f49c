"""The composed layout's in-process delivery (quad_lockstep.local_bus): the graph's
messages go node to node in publication order, and DDS still carries every topic to a
subscription outside the process."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from quad_lockstep.local_bus import LocalBus
from quad_msgs_py.topics import RECORDER, SIMULATOR
from quad_faults.run import bag_differences, bag_messages, independent_read
from quad_launcher.domain import DomainLease
from quad_launcher.graph import child_environment, composed_command, node_command

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "paper_T10.yaml"
LAUNCH = [sys.executable, str(ROOT / "scripts" / "launch.py")]


def test_deliveries_keep_publication_order_and_those_they_cause_come_after():
    bus, seen = LocalBus(("simulator", "attitude_controller")), []
    odom, motor = bus.callbacks("/quad/odom"), bus.callbacks("/quad/motor_cmd")
    bus.subscribe("/quad/odom", "attitude_controller", lambda d: (seen.append(("att", d)), bus.deliver(motor, d + b"'")))
    bus.subscribe("/quad/odom", "recorder", lambda d: seen.append(("rec", d)))
    bus.subscribe("/quad/motor_cmd", "simulator", lambda d: seen.append(("sim", d)))
    bus.deliver(odom, b"k0")
    bus.deliver(odom, b"k1")
    bus.drain(1.0)
    assert seen == [("att", b"k0"), ("rec", b"k0"), ("att", b"k1"), ("rec", b"k1"), ("sim", b"k0'"), ("sim", b"k1'")]
    assert not bus.pending and bus.subscribers("/quad/odom") == ["attitude_controller", "recorder"]


def test_a_drain_slice_ends_with_the_rest_still_queued():
    bus, n = LocalBus(("simulator",)), [0]
    clock = bus.callbacks("/clock")

    def forever(data: bytes) -> None:  # every delivery causes the next, as the lockstep does
        n[0] += 1
        bus.deliver(clock, data)
    bus.subscribe("/clock", "trajectory_generator", forever)
    bus.deliver(clock, b"t")
    bus.drain(0.01)
    assert n[0] > 0 and bus.pending


def test_only_topics_published_in_the_process_go_in_process():
    bus = LocalBus(("simulator", "trajectory_generator"))
    assert bus.carries("/quad/odom") and bus.carries("/quad/reference") and bus.carries("/diagnostics")
    assert not bus.carries("/quad/accel_cmd") and not bus.carries("/quad/odom_typo")


def test_a_recorder_in_another_process_gets_every_message_of_a_composed_run(tmp_path):
    """The composed graph records in-process; the same run with the recorder in its own process
    (every message on DDS) gives the same bag, message for message."""
    inproc = tmp_path / "inproc"
    res = subprocess.run([*LAUNCH, "--config", str(CONFIG), "--composed", "--duration", "1", "--out", str(inproc)],
                         capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    tree = yaml.safe_load((inproc / "params.yaml").read_text())
    out = tmp_path / "outside"
    (out / "logs").mkdir(parents=True)
    tree[RECORDER]["ros__parameters"]["bag"] = str(out / "bag")
    tree[SIMULATOR]["ros__parameters"]["status_file"] = str(out / "status.json")
    assert tree[SIMULATOR]["ros__parameters"]["expect_recorder"] is True  # tick 0 waits for it
    params = out / "params.yaml"
    params.write_text(yaml.safe_dump(tree))
    lease = DomainLease()
    try:
        env = child_environment(lease.id, out / "logs")
        recorder = subprocess.Popen(node_command(RECORDER, params), env=env, cwd=ROOT,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        graph = subprocess.run(composed_command(params, with_recorder=False), env=env, cwd=ROOT,
                               capture_output=True, text=True, timeout=900)
        recorder_log = recorder.communicate(timeout=900)[0]
    finally:
        lease.release()
    assert graph.returncode == 0, graph.stderr[-3000:]
    assert recorder.returncode == 0, recorder_log[-3000:]
    assert bag_differences(bag_messages(out / "bag"), bag_messages(inproc / "bag")) == []
    published = json.loads((out / "status.json").read_text())["published"]
    read = independent_read(out / "bag")
    counts = {reader: read[reader]["counts"] for reader in ("rosbags", "mcap_ros2")}
    assert counts["rosbags"] == counts["mcap_ros2"] == {t: n for t, n in published.items() if n > 0}
