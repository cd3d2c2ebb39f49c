"""rosbag2 MCAP bags: BagWriter's output read back by independent readers (rosbags, mcap /
mcap_ros2, rclpy's deserializer) and by BagReader; schema text as rosbag2 builds it; metadata.yaml
against the MCAP statistics; truncation and recovery; one-line errors."""
from __future__ import annotations

import array
import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, Transform, Twist
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from quad_bag.reader import BagError, BagReader
from quad_bag.schema import DELIMITER, SchemaError, message_definition, share_dirs, type_hash
from quad_bag.writer import BagWriter, recover, yaml_text
from quad_bag.recorder_params import PUBLISHER_QOS, qos_yaml

PER_TOPIC = 150
TYPES = {
    "/quad/odom": "nav_msgs/msg/Odometry",
    "/quad/motor_cmd": "sensor_msgs/msg/JointState",
    "/quad/accel_cmd": "geometry_msgs/msg/AccelStamped",
    "/quad/reference": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
}
CLASSES = {"/quad/odom": Odometry, "/quad/motor_cmd": JointState, "/quad/accel_cmd": AccelStamped,
           "/quad/reference": MultiDOFJointTrajectory, "/diagnostics": DiagnosticArray, "/clock": Clock}


def _stamp(k: int) -> Time:
    return Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)


def _message(topic: str, k: int):
    """A message of ``topic`` whose every field depends on k (so order and content both show)."""
    x = 0.001 * k
    if topic == "/quad/odom":
        m = Odometry()
        m.header.stamp, m.header.frame_id, m.child_frame_id = _stamp(k), "world", "base_link"
        m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = x, math.sin(x), -x
        m.pose.pose.orientation.w, m.pose.pose.orientation.z = math.cos(x), math.sin(x)
        cov = np.zeros(36)
        cov[k % 36] = k
        m.pose.covariance = cov
        m.twist.twist.linear.x, m.twist.twist.angular.z = 2 * x, -3 * x
        return m
    if topic == "/quad/motor_cmd":
        return JointState(header=Header(stamp=_stamp(k), frame_id="base_link"),
                          name=[f"rotor_{i}" for i in range(1, 5)],
                          velocity=[1000.0 + k + i for i in range(4)], effort=[0.1 * i + x for i in range(4)])
    if topic == "/quad/accel_cmd":
        m = AccelStamped()
        m.header.stamp, m.header.frame_id = _stamp(k), "world"
        m.accel.linear.x, m.accel.linear.y, m.accel.linear.z = x, -x, 9.81 + x
        return m
    if topic == "/quad/reference":
        m = MultiDOFJointTrajectory()
        m.header.stamp, m.header.frame_id, m.joint_names = _stamp(k), "world", ["base_link"]
        tf = Transform()
        tf.translation.x, tf.translation.y, tf.translation.z = math.cos(x), math.sin(2 * x), 1.0
        tf.rotation.w = 1.0
        vel, acc = Twist(), Twist()
        vel.linear.x, acc.linear.y = -math.sin(x), -4 * math.sin(2 * x)
        m.points = [MultiDOFJointTrajectoryPoint(transforms=[tf], velocities=[vel], accelerations=[acc],
                                                 time_from_start=Duration(sec=k, nanosec=5))]
        return m
    if topic == "/diagnostics":
        m = DiagnosticArray()
        m.header.stamp = _stamp(k)
        m.status = [DiagnosticStatus(level=bytes([k % 3]), name="simulator", message=f"tick {k}",
                                     hardware_id="sim",
                                     values=[KeyValue(key="status", value="running"),
                                             KeyValue(key="published./quad/odom", value=str(k))])]
        return m
    return Clock(clock=_stamp(k))


def tree(value):
    """Any reader's message object (rclpy, rosbags, mcap_ros2) as plain nested dicts and lists."""
    if hasattr(value, "get_fields_and_field_types"):
        return {name: tree(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if dataclasses.is_dataclass(value):
        return {f.name: tree(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith("__") and not f.name.isupper()}  # rosbags keeps constants as fields
    if hasattr(value, "__slots__") and not isinstance(value, (str, bytes)):
        return {name: tree(getattr(value, name)) for name in value.__slots__}
    if isinstance(value, bytes) and len(value) == 1:
        return value[0]
    if isinstance(value, (list, tuple, np.ndarray, array.array)):
        return [tree(v) for v in value]
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    return value


def write_bag(path: Path, compression: str = "none", chunk_size: int = 8 * 1024):
    """A bag of PER_TOPIC messages on each topic, interleaved; returns {topic: [(log, pub, tree)]}."""
    written: dict[str, list] = {topic: [] for topic in TYPES}
    with BagWriter(path, compression=compression, chunk_size=chunk_size) as writer:
        for topic, type_name in TYPES.items():
            writer.add_topic(topic, type_name, qos_yaml([PUBLISHER_QOS]))
        i = 0
        for k in range(PER_TOPIC):
            for topic in TYPES:
                msg = _message(topic, k)
                log_time = 1_700_000_000_000_000_000 + 1000 * i
                writer.write(topic, serialize_message(msg), log_time, log_time + 7)
                written[topic].append((log_time, log_time + 7, tree(msg)))
                i += 1
    return written


@pytest.fixture(scope="module", params=["none", "zstd"])
def bag(request, tmp_path_factory):
    path = tmp_path_factory.mktemp(request.param) / "run"
    return path, write_bag(path, request.param)


def test_layout_and_metadata_agree_with_mcap_statistics(bag):
    path, written = bag
    assert sorted(p.name for p in path.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(path / "run_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        rosbag2_records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    stats = summary.statistics
    by_channel = {c.topic: stats.channel_message_counts[c.id] for c in summary.channels.values()}
    assert by_channel == {t: len(v) for t, v in written.items()}
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]} == by_channel
    assert info["message_count"] == stats.message_count == sum(by_channel.values())
    assert info["starting_time"]["nanoseconds_since_epoch"] == stats.message_start_time
    assert info["duration"]["nanoseconds"] == stats.message_end_time - stats.message_start_time
    assert info["files"] == [{"path": "run_0.mcap", "message_count": stats.message_count,
                              "starting_time": info["starting_time"], "duration": info["duration"]}]
    assert (info["version"], info["storage_identifier"], info["ros_distro"]) == (9, "mcap", "jazzy")
    assert stats.chunk_count > 10  # small chunks: the readers cross many chunk boundaries
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert (schema.name, schema.encoding, channel.message_encoding) == (TYPES[channel.topic], "ros2msg", "cdr")
        assert schema.data.decode() == message_definition(schema.name).text
        assert channel.metadata == {"offered_qos_profiles": qos_yaml([PUBLISHER_QOS]),
                                    "topic_type_hash": type_hash(schema.name)}
    # rosbag2's metadata record: written at open (no topics) and at close (the final counts).
    first, last = (yaml.safe_load(m.metadata["serialized_metadata"]) for m in rosbag2_records)
    assert first["topics_with_message_count"] == [] and last == info


def test_rosbags_anyreader_decodes_every_message(bag):
    path, written = bag
    got: dict[str, list] = {t: [] for t in TYPES}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic: (c.msgtype, c.msgcount) for c in reader.connections} == {
            t: (TYPES[t], PER_TOPIC) for t in TYPES}
        for connection, timestamp, raw in reader.messages():
            got[connection.topic].append((timestamp, tree(reader.deserialize(raw, connection.msgtype))))
    assert got == {t: [(log, msg) for log, _, msg in v] for t, v in written.items()}


def test_rosbags_rosbag2_reader_sees_metadata_qos_and_messages(bag):
    path, written = bag
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Rosbag2Reader(path) as reader:
        assert reader.message_count == PER_TOPIC * len(TYPES)
        assert reader.ros_distro == "jazzy"
        connections = {c.topic: c for c in reader.connections}
        qos = connections["/quad/odom"].ext.offered_qos_profiles[0]
        assert (qos.depth, qos.history.name, qos.reliability.name, qos.deadline.sec) == (
            100, "KEEP_LAST", "RELIABLE", 9223372036)
        assert connections["/quad/odom"].digest == type_hash("nav_msgs/msg/Odometry")
        got: dict[str, list] = {t: [] for t in TYPES}
        for connection, timestamp, raw in reader.messages():
            got[connection.topic].append(tree(typestore.deserialize_cdr(raw, connection.msgtype)))
    assert got == {t: [msg for _, _, msg in v] for t, v in written.items()}


def test_mcap_ros2_and_rclpy_decode_every_message(bag):
    path, written = bag
    got: dict[str, list] = {t: [] for t in TYPES}
    for m in read_ros2_messages(str(path / "run_0.mcap")):
        got[m.channel.topic].append((m.log_time_ns, m.publish_time_ns, tree(m.ros_msg)))
    assert got == written
    ours: dict[str, list] = {t: [] for t in TYPES}
    for m in BagReader(path).messages():
        ours[m.topic].append((m.log_time, m.publish_time, tree(deserialize_message(m.data, CLASSES[m.topic]))))
    assert ours == written


def test_bag_reader_topics_and_decoded_messages(bag):
    path, written = bag
    reader = BagReader(path)
    assert not reader.truncated and reader.problem is None and reader.ros_distro == "jazzy"
    assert {t: (i.type, i.count) for t, i in reader.topics.items()} == {t: (TYPES[t], PER_TOPIC) for t in TYPES}
    decoded = [(m.log_time, tree(m.message)) for m in reader.decoded(["/quad/reference"])]
    assert decoded == [(log, msg) for log, _, msg in written["/quad/reference"]]


def test_stacked_rows_are_the_messages(bag):
    path, written = bag
    reader = BagReader(path)
    stacked = reader.stacked("/quad/accel_cmd")
    raw = list(reader.messages(["/quad/accel_cmd"]))
    assert stacked.data.shape == (PER_TOPIC, len(raw[0].data))
    assert [bytes(row) for row in stacked.data] == [m.data for m in raw]
    assert stacked.log_time.tolist() == [log for log, _, _ in written["/quad/accel_cmd"]]
    assert stacked.publish_time.tolist() == [pub for _, pub, _ in written["/quad/accel_cmd"]]
    # the message ends with accel.linear (x, y, z = k/1000, -k/1000, 9.81 + k/1000) and accel.angular = 0
    tail = stacked.data[:, -48:].copy().view("<f8")
    k = 0.001 * np.arange(PER_TOPIC)
    assert np.array_equal(tail, np.column_stack([k, -k, 9.81 + k, 0 * k, 0 * k, 0 * k]))
    with pytest.raises(BagError, match="differ in size"):
        reader.stacked("/diagnostics")  # 'tick 9' and 'tick 10' differ in length


def test_schema_text_is_rosbag2s_full_text_for_odometry():
    text = message_definition("nav_msgs/msg/Odometry").text
    share = share_dirs()[0]
    sections = text.split("\n" + DELIMITER)
    # Root verbatim, then its dependencies depth first, each file's dependencies in sorted order.
    order = ["geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose", "geometry_msgs/Point",
             "geometry_msgs/Quaternion", "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist",
             "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time"]
    assert sections[0] == (share / "nav_msgs/msg/Odometry.msg").read_text()
    assert [s.split("\n", 1)[0] for s in sections[1:]] == [f"MSG: {name}" for name in order]
    for name, section in zip(order, sections[1:]):
        package, type_ = name.split("/")
        assert section.split("\n", 1)[1] == (share / package / "msg" / f"{type_}.msg").read_text()


def _parsed(text: str, root: str) -> dict:
    types = get_types_from_msg(text.split("\n" + DELIMITER)[0].split(DELIMITER)[0], root)
    for section in text.split(DELIMITER)[1:]:
        header, body = section.split("\n", 1)
        package, name = header[len("MSG: "):].split("/")
        types.update(get_types_from_msg(body, f"{package}/msg/{name}"))
    return types


@pytest.mark.parametrize("type_name", sorted(set(TYPES.values())))
def test_schema_text_defines_what_rosbags_generator_defines(type_name):
    ours = message_definition(type_name).text
    theirs, _ = get_typestore(Stores.ROS2_JAZZY).generate_msgdef(type_name, ros_version=2)
    assert _parsed(ours, type_name) == _parsed(theirs, type_name)


def test_schema_falls_back_to_idl_and_names_missing_types(tmp_path):
    (tmp_path / "demo_msgs" / "msg").mkdir(parents=True)
    (tmp_path / "demo_msgs/msg/Wrapper.idl").write_text(
        '#include "demo_msgs/msg/Inner.idl"\nmodule demo_msgs { module msg { struct Wrapper { '
        'demo_msgs::msg::Inner inner; }; }; };\n')
    (tmp_path / "demo_msgs/msg/Inner.idl").write_text("module demo_msgs { module msg { struct Inner { "
                                                       "double x; }; }; };\n")
    definition = message_definition("demo_msgs/msg/Wrapper", dirs=[tmp_path])
    assert definition.encoding == "ros2idl"
    inner = (tmp_path / "demo_msgs/msg/Inner.idl").read_text()
    wrapper = (tmp_path / "demo_msgs/msg/Wrapper.idl").read_text()
    assert definition.text == (DELIMITER + "IDL: demo_msgs/msg/Wrapper\n" + wrapper
                               + "\n" + DELIMITER + "IDL: demo_msgs/msg/Inner\n" + inner)
    with pytest.raises(SchemaError, match="demo_msgs/msg/Missing"):
        message_definition("demo_msgs/msg/Missing", dirs=[tmp_path])
    assert type_hash("demo_msgs/msg/Wrapper", dirs=[tmp_path]) == ""


def test_yaml_layout_is_yaml_cpps():
    assert qos_yaml([]) == "[]"
    assert qos_yaml([PUBLISHER_QOS]) == "\n".join([
        "- history: keep_last", "  depth: 100", "  reliability: reliable", "  durability: volatile",
        "  deadline:", "    sec: 9223372036", "    nsec: 854775807",
        "  lifespan:", "    sec: 9223372036", "    nsec: 854775807",
        "  liveliness: automatic", "  liveliness_lease_duration:", "    sec: 9223372036", "    nsec: 854775807",
        "  avoid_ros_namespace_conventions: false"])
    value = {"a": {"b": [{"c": {"d": 1}, "e": ""}, {"f": []}], "g": None}, "h": "x: y", "i": "true"}
    assert yaml_text(value) == "\n".join([
        "a:", "  b:", "    - c:", "        d: 1", '      e: ""', "    - f: []", "  g: ~",
        'h: "x: y"', 'i: "true"'])
    assert yaml.safe_load(yaml_text(value)) == value


def _chunks(src: Path) -> list:
    with open(src / "run_0.mcap", "rb") as f:
        return make_reader(f).get_summary().chunk_indexes


def _cut(src: Path, dst: Path, cut: int) -> None:
    """Copy a bag as a SIGKILL would leave it: the MCAP file cut at byte ``cut``, no metadata.yaml."""
    dst.mkdir()
    (dst / f"{dst.name}_0.mcap").write_bytes((src / "run_0.mcap").read_bytes()[:cut])


@pytest.mark.parametrize("fraction", [0.37, 0.81])
def test_truncated_bag_is_read_to_its_last_complete_chunk_and_recovered(bag, tmp_path, fraction):
    """Cut at a fraction of the data section (the chunks), most likely inside a chunk."""
    src, written = bag
    chunks = _chunks(src)
    cut = int((chunks[-1].chunk_start_offset + chunks[-1].chunk_length) * fraction)
    _cut(src, tmp_path / "run", cut)
    last = max(c.message_end_time for c in chunks if c.chunk_start_offset + c.chunk_length <= cut)
    expected = {t: [(log, msg) for log, _, msg in v if log <= last] for t, v in written.items()}
    reader = BagReader(tmp_path / "run")
    assert reader.truncated and 0 < reader.dropped_bytes < cut
    assert f"of {cut}" in reader.problem and "\n" not in reader.problem
    got: dict[str, list] = {t: [] for t in TYPES}
    for m in reader.decoded():
        got[m.topic].append((m.log_time, tree(m.message)))
    assert got == expected and 0 < sum(map(len, got.values())) < PER_TOPIC * len(TYPES)
    with pytest.raises(BagError, match="truncated"):
        BagReader(tmp_path / "run", strict=True)

    result = recover(tmp_path / "run")
    assert result.counts == {t: len(v) for t, v in expected.items()}
    assert result.original.name == "run_0.mcap.truncated" and result.original.stat().st_size == cut
    with AnyReader([tmp_path / "run"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as any_reader:
        recovered: dict[str, list] = {t: [] for t in TYPES}
        for connection, timestamp, raw in any_reader.messages():
            recovered[connection.topic].append((timestamp, tree(any_reader.deserialize(raw, connection.msgtype))))
    assert recovered == expected
    again = BagReader(tmp_path / "run", strict=True)
    assert again.counts() == result.counts
    assert again.topics["/quad/odom"].offered_qos_profiles == qos_yaml([PUBLISHER_QOS])


def test_bag_cut_in_its_summary_keeps_every_message(bag, tmp_path):
    src, _ = bag
    size = (src / "run_0.mcap").stat().st_size
    _cut(src, tmp_path / "run", size - 100)
    reader = BagReader(tmp_path / "run")
    assert reader.truncated and "summary" in reader.problem
    assert reader.counts() == {t: PER_TOPIC for t in TYPES}
    assert recover(tmp_path / "run").counts == reader.counts()
    with open(tmp_path / "run" / "run_0.mcap", "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == PER_TOPIC * len(TYPES)


def test_recover_keeps_a_bag_cut_inside_its_first_chunk_readable(bag, tmp_path):
    src, _ = bag
    dst = tmp_path / "run"
    _cut(src, dst, _chunks(src)[0].chunk_start_offset + 100)
    result = recover(dst, keep_original=False)
    assert sum(result.counts.values()) == 0 and set(result.counts) == set(TYPES)
    assert not (dst / "run_0.mcap.truncated").exists()
    assert BagReader(dst, strict=True).topics["/clock"].type == "rosgraph_msgs/msg/Clock"


def test_bad_inputs_give_one_line_bag_errors(bag, tmp_path):
    src, _ = bag
    (tmp_path / "text").mkdir()
    (tmp_path / "text" / "text_0.mcap").write_text("hello, not a bag\n")
    (tmp_path / "empty").mkdir()
    cases = [(tmp_path / "nowhere", "bag not found"), (tmp_path / "text", "not an MCAP file"),
             (tmp_path / "empty", "holds no MCAP file")]
    for path, words in cases:
        with pytest.raises(BagError, match=words) as info:
            BagReader(path)
        assert "\n" not in str(info.value) and str(path) in str(info.value)
    reader = BagReader(src)
    with pytest.raises(BagError, match="lacks topic /quad/mrac/delta_hat") as info:
        reader.require("/quad/odom", "/quad/mrac/delta_hat")
    assert "\n" not in str(info.value)
    with pytest.raises(BagError, match="lacks topic /nope"):
        next(reader.messages(["/nope"]))


def test_damaged_chunk_in_a_complete_file_is_a_bag_error(bag, tmp_path):
    src, _ = bag
    shutil.copytree(src, tmp_path / "run")
    chunk = _chunks(src)[3]
    data = bytearray((src / "run_0.mcap").read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length - 5] ^= 0xFF  # a byte of the chunk's records
    (tmp_path / "run" / "run_0.mcap").write_bytes(bytes(data))
    with pytest.raises(BagError, match=f"is damaged: damaged chunk .* at byte {chunk.chunk_start_offset}"):
        list(BagReader(tmp_path / "run").messages())


def test_a_record_overrunning_its_chunk_is_damage_or_the_end_of_a_cut_bag(tmp_path):
    """The bulk index checks every record against its chunk: a chunk without CRC whose second
    record claims more bytes than the chunk holds (uncompressed: records edited in place)."""
    src = tmp_path / "src" / "run"
    written = write_bag(src)
    chunk = _chunks(src)[2]
    data = bytearray((src / "run_0.mcap").read_bytes())
    body = chunk.chunk_start_offset + 9
    data[body + 24:body + 28] = bytes(4)  # uncompressed CRC 0: none, the records are taken as they are
    records = body + 28 + 4 + 8  # after the empty compression name and the records' length
    first_length = int.from_bytes(data[records + 1:records + 9], "little")
    second = records + 9 + first_length
    data[second + 1:second + 9] = (1 << 40).to_bytes(8, "little")
    shutil.copytree(src, tmp_path / "run")
    (tmp_path / "run" / "run_0.mcap").write_bytes(bytes(data))
    reader = BagReader(tmp_path / "run")  # its summary says complete
    with pytest.raises(BagError, match=f"is damaged: record cut short inside a chunk .* at byte {chunk.chunk_start_offset}"):
        reader.stacked("/quad/odom")
    _cut(tmp_path / "run", tmp_path / "cut", chunk.chunk_start_offset + chunk.chunk_length + 10)
    cut = BagReader(tmp_path / "cut")  # no summary: read up to the bad chunk
    assert cut.truncated and f"at byte {chunk.chunk_start_offset} " in cut.problem
    before = max(c.message_end_time for c in _chunks(src)[:2])
    expected = {t: [(log, pub) for log, pub, _ in v if log <= before] for t, v in written.items()}
    got: dict[str, list] = {t: [] for t in TYPES}
    for m in cut.messages():
        got[m.topic].append((m.log_time, m.publish_time))
    assert got == expected and cut.counts() == {t: len(v) for t, v in expected.items()}


def test_writer_refuses_misuse(tmp_path):
    writer = BagWriter(tmp_path / "b")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    assert writer.add_topic("/clock", "rosgraph_msgs/msg/Clock") == 1
    with pytest.raises(BagError, match="already in the bag as rosgraph_msgs/msg/Clock"):
        writer.add_topic("/clock", "nav_msgs/msg/Odometry")
    with pytest.raises(BagError, match="no .msg file for no_msgs/msg/Thing"):
        writer.add_topic("/thing", "no_msgs/msg/Thing")
    with pytest.raises(BagError, match="topic /odom was not added"):
        writer.write("/odom", b"\x00\x01\x00\x00", 1, 1)
    writer.write("/clock", serialize_message(Clock()), 5, 5)
    writer.close()
    writer.close()
    with pytest.raises(BagError, match="closed"):
        writer.write("/clock", serialize_message(Clock()), 6, 6)
    assert writer.counts == {"/clock": 1}
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "b")
    with pytest.raises(BagError, match="compression 'lz4'"):
        BagWriter(tmp_path / "c", compression="lz4")


def test_empty_bag_is_valid(tmp_path):
    BagWriter(tmp_path / "e").close()
    reader = BagReader(tmp_path / "e", strict=True)
    assert reader.topics == {} and list(reader.messages()) == []
    with Rosbag2Reader(tmp_path / "e") as r:
        assert r.message_count == 0


def test_recover_leaves_a_complete_bag_alone(bag, tmp_path):
    src, _ = bag
    before = (src / "run_0.mcap").read_bytes()
    shutil.copytree(src, tmp_path / "run")
    assert recover(tmp_path / "run").original is None
    assert (tmp_path / "run" / "run_0.mcap").read_bytes() == before
