"""The Foxglove layout shipped in config/foxglove/ and the path markers it draws.

One short composed run with its bag; the layout's every topic and message path is resolved against
the schemas that bag holds (the ros2msg text of each MCAP Schema record, parsed here, not by a ROS
library), and /quad/viz/path is checked against the odometry and reference of the same bag.
"""
import json
import re
import subprocess

import numpy as np
import pytest
from conftest import PYTHON, ROOT
from quad_bag.reader import BagReader
from quad_msgs_py.markers import PathMarkerParams, PathTrail

LAYOUT = ROOT / "config" / "foxglove" / "quad_mrac.json"
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}
NUMERIC = PRIMITIVES - {"string", "wstring"}
RPY = ("roll", "pitch", "yaw")  # the fields of Foxglove's .@rpy of a geometry_msgs/Quaternion
SCALAR_FUNCTIONS = {"degrees", "radians", "abs", "negative"}


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("foxglove") / "run"
    res = subprocess.run([PYTHON, str(ROOT / "scripts" / "launch.py"), "--composed", "--duration", "1.1",
                          "--check-offline", "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "identical in every signal" in res.stderr  # the markers are output only
    return BagReader(out / "bag")


def definitions(reader: BagReader) -> dict[str, dict[str, str]]:
    """{pkg/Type: {field: type}} from every schema of the bag (rosbag2's concatenated .msg text)."""
    types: dict[str, dict[str, str]] = {}
    for schema in reader.schemas.values():
        assert schema.encoding == "ros2msg"
        name = schema.name.replace("/msg/", "/")
        for section in schema.data.decode().split("=" * 80):
            lines = section.strip().splitlines()
            if lines and lines[0].startswith("MSG: "):
                name, lines = lines[0][5:].strip(), lines[1:]
            package = name.split("/")[0]
            fields = {}
            for line in lines:
                parts = line.split("#", 1)[0].split()
                if len(parts) < 2 or "=" in line:  # blank, or a constant NAME=value
                    continue
                kind, field = parts[:2]
                base = re.sub(r"<=\d+$", "", re.sub(r"\[.*\]$", "", kind))
                if base not in PRIMITIVES and "/" not in base:
                    base = "std_msgs/Header" if base == "Header" else f"{package}/{base}"
                fields[field] = base + ("[]" if kind.endswith("]") else "")
            types.setdefault(name, fields)
    return types


def resolve(path: str, topics: dict[str, str], types: dict[str, dict[str, str]]) -> str:
    """The type a Foxglove message path ends on (AssertionError naming what does not exist)."""
    topic = re.match(r"/[A-Za-z0-9_/]+", path)[0]
    assert topic in topics, f"{path}: the bag has no topic {topic}"
    kind = topics[topic].replace("/msg/", "/")
    for token in re.findall(r"\.@\w+|\.\w+|\[-?\d+\]", path[len(topic):]):
        if token.startswith(".@"):
            function = token[2:]
            if function == "rpy":
                assert kind == "geometry_msgs/Quaternion", f"{path}: .@rpy of {kind}"
                kind = "rpy"
            else:
                assert function in SCALAR_FUNCTIONS and kind in NUMERIC, f"{path}: .@{function} of {kind}"
        elif token.startswith("["):
            assert kind.endswith("[]"), f"{path}: {token} of {kind}, not an array"
            kind = kind[:-2]
        elif kind == "rpy":
            assert token[1:] in RPY, f"{path}: .@rpy has no {token}"
            kind = "float64"
        else:
            fields = types.get(kind)
            assert fields is not None and token[1:] in fields, f"{path}: {kind} has no field {token[1:]}"
            kind = fields[token[1:]]
    return kind


def test_every_topic_and_message_path_of_the_layout_is_in_the_bag(bag):
    layout = json.loads(LAYOUT.read_text())
    panels = layout["configById"]
    assert {p.split("!")[0] for p in panels} == {"3D", "Plot"}
    used = re.findall(r'"((?:3D|Plot)![^"]+)"', json.dumps(layout["layout"]))
    assert sorted(used) == sorted(panels)  # every panel is placed, none is missing
    topics = {name: info.type for name, info in bag.topics.items()}
    types = definitions(bag)
    three_d = panels["3D!vehicle"]["topics"]
    assert sorted(three_d) == ["/quad/odom", "/quad/viz/path"] and all(t in topics for t in three_d)
    assert topics["/quad/viz/path"] == "visualization_msgs/msg/MarkerArray"
    plotted = [p["value"] for name, panel in panels.items() if name.startswith("Plot!") for p in panel["paths"]]
    assert len(plotted) == 6 + 6 + 4 + 3
    for path in plotted:
        assert resolve(path, topics, types) in NUMERIC, path
    with pytest.raises(AssertionError, match="has no field"):  # the checker refuses what is not there
        resolve("/quad/odom.pose.pose.position.w", topics, types)


def test_the_path_markers_are_the_flown_path_and_its_reference_every_half_second(bag):
    odom = {m.log_time: m.message.pose.pose.position for m in bag.decoded(["/quad/odom"])}
    ref = {m.log_time: m.message.points[0].transforms[0].translation for m in bag.decoded(["/quad/reference"])}
    markers = list(bag.decoded(["/quad/viz/path"]))
    assert [m.log_time for m in markers] == [0, 500_000_000, 1_000_000_000]  # markers_rate 2 Hz of sim time
    step = 50_000_000  # markers_path_step 0.05 s
    for m in markers:
        flown, reference = m.message.markers
        stamps = range(0, m.log_time + 1, step)
        assert [(p.x, p.y, p.z) for p in flown.points] == [(odom[t].x, odom[t].y, odom[t].z) for t in stamps]
        assert [(p.x, p.y, p.z) for p in reference.points] == [(ref[t].x, ref[t].y, ref[t].z) for t in stamps]
        for marker in (flown, reference):
            assert marker.header.frame_id == "world" and marker.type == 4  # LINE_STRIP
            assert marker.header.stamp.sec * 1_000_000_000 + marker.header.stamp.nanosec == m.log_time


def test_a_path_message_shows_the_latest_window_of_the_path_not_the_whole_run():
    """A message's size does not grow with the run: markers_path_window of sim time at most."""
    trail = PathTrail(PathMarkerParams(markers_rate=2.0, markers_path_step=0.05, markers_path_window=1.0))
    for k in range(0, 3_000_000_001, 10_000_000):  # 3 s of sim time at 100 Hz
        trail.add(k, np.array([k * 1e-9, 0.0, 1.0]), np.array([0.0, k * 1e-9, 1.0]))
    flown, reference = trail.lines()
    assert flown[:, 0].tolist() == pytest.approx([2.0 + 0.05 * i for i in range(21)])  # 2.0 .. 3.0 s
    assert reference[:, 1].tolist() == flown[:, 0].tolist()
