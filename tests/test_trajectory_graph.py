"""The trajectories beside the figure eight, flown through the node graph: the graph publishes the
kind's own r(t) (read back with rosbags) and equals the offline runner bit for bit.

Short runs (1.5 s of sim time) with an early take-off, so the moving part is flown.
"""
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from quad_mrac.trajectories import make_trajectory
from quad_msgs_py import state as S
from quad_msgs_py.parameters import parse_override
from quad_run.run_config import load_run_config

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

ROOT = Path(__file__).resolve().parents[1]
PYTHON = str(ROOT / ".venv" / "bin" / "python")
DURATION = 1.5  # [s]
FLIGHTS = {
    # above the start point (1, 0, 0), step take-off: in paper.yaml case1 falls below -0.5 m from a
    # smooth take-off this short, and tilts over 80 deg stepping to a point 0.36 m aside
    "hover": ["kind=hover", "hover_position=[1.0,0.0,0.9]", "takeoff_time=0.5"],
    "waypoints": ["kind=waypoints", "hover_position=[1.0,0.0,1.1]", "takeoff_time=0.2", "waypoint_time=[0.3,0.9]",
                  "waypoint_duration=[0.5,0.5]", "waypoint_x=[1.2,1.2]", "waypoint_y=[0.3,-0.2]",
                  "waypoint_z=[1.1,1.3]"],
    "circle": ["kind=circle", "radius=1.0", "period=3.0", "takeoff_time=0.3"],
    "lissajous": ["kind=lissajous", "period=3.0", "frequency_ratio=2.5", "phase=0.6", "amplitude_y=0.5",
                  "takeoff_time=0.3"],
}


def published_references(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """(stamp [ns], (n, 9) position, velocity, acceleration) of /quad/reference, decoded by rosbags."""
    stamps, rows = [], []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if c.topic == "/quad/reference"]
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            point = msg.points[0]
            p, v, a = point.transforms[0].translation, point.velocities[0].linear, point.accelerations[0].linear
            stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            rows.append([p.x, p.y, p.z, v.x, v.y, v.z, a.x, a.y, a.z])
    return np.array(stamps), np.array(rows)


@pytest.mark.parametrize("kind,layout", [(kind, "composed") for kind in FLIGHTS] + [("lissajous", "processes")])
def test_each_trajectory_flies_through_the_graph_as_its_kernel_and_equals_the_offline_runner(tmp_path, kind, layout):
    overrides = [f"trajectory_generator.{o}" for o in FLIGHTS[kind]]
    out = tmp_path / kind
    res = subprocess.run([PYTHON, str(ROOT / "scripts" / "launch.py"), "--duration", str(DURATION), "--out", str(out),
                          "--check-offline", *(["--composed"] if layout == "composed" else []),
                          *[a for o in overrides for a in ("--set", o)]],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "done" and m["ticks"] == round(DURATION * 1000)
    assert set(m["offline_difference"].values()) == {0.0}  # bit-identical, every signal
    # what the graph published is the kernel's r(t), feed-forward included, to the bit
    params = load_run_config(ROOT / "config" / "paper.yaml", overrides).trajectory_generator
    assert params.kind == kind and [parse_override(o)[2] for o in overrides][0] == kind
    traj = make_trajectory(params)
    stamps, rows = published_references(out / "bag")
    assert len(stamps) == m["published"]["/quad/reference"] > DURATION * 1000
    expected = np.empty((len(stamps), S.REF_SIZE))
    for i, stamp in enumerate(stamps):
        traj.sample(round(stamp / 1e6) * 1e-3, expected[i])  # t_k = k dt, as the node's schedule
    ff = np.r_[S.REF_POSITION.start:S.REF_POSITION.stop, S.REF_VELOCITY.start:S.REF_VELOCITY.stop,
               S.REF_ACCELERATION.start:S.REF_ACCELERATION.stop]
    np.testing.assert_array_equal(rows, expected[:, ff])
    if kind != "hover":  # it moved: the run covered more than the take-off hold
        assert np.ptp(rows[:, 0:3], axis=0).max() > 0.1
