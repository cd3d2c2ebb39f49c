"""quad_msgs_py.codecs, topics and the lockstep bookkeeping: the bytes are the standard messages.

rclpy's own serializer is the reference: our bytes must deserialize into the messages of the layout
table (docs/architecture.md), and rclpy's bytes of such messages must decode to our vectors, with
attitudes through quad_msgs_py.frames bit for bit.
"""
import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from quad_msgs_py import codecs
from quad_msgs_py.frames import through_quaternion, yaw_through_quaternion
from quad_lockstep.handshake import final_values, published_counts, start_blockers
from quad_lockstep.ticks import StampedInputs, TickSchedule
from quad_msgs_py.parameters import ParameterError
from quad_msgs_py.run_status import RunStatus
from quad_msgs_py.tick_plan import readers
from quad_msgs_py.topics import (CONTROL_NODES, GRAPH_TOPICS, ODOM, PATH_MARKERS, RECORDER, SIMULATOR,
                                 message_class)

Odometry = message_class(ODOM.type)
JointState = message_class("sensor_msgs/msg/JointState")
AccelStamped = message_class("geometry_msgs/msg/AccelStamped")
Vector3Stamped = message_class("geometry_msgs/msg/Vector3Stamped")
Trajectory = message_class("trajectory_msgs/msg/MultiDOFJointTrajectory")
Clock = message_class("rosgraph_msgs/msg/Clock")


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def random_state(rng):
    s = rng.normal(size=12)
    s[3:6] = rng.uniform(-1.4, 1.4, 3)
    return s


def test_odometry_bytes_are_the_standard_message(rng):
    state = random_state(rng)
    data = codecs.OdometryEncoder().encode(12_345_678_901, state)
    msg = deserialize_message(data, Odometry)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345_678_901)
    assert (msg.header.frame_id, msg.child_frame_id) == ("world", "base_link")
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    assert [p.x, p.y, p.z] == list(state[0:3])
    # the quaternion of R = Rz(yaw) Ry(pitch) Rx(roll): rotate body x and compare with R's column
    roll, pitch, yaw = state[3:6]
    x, y, z, w = o.x, o.y, o.z, o.w
    assert math.isclose(x * x + y * y + z * z + w * w, 1.0, rel_tol=1e-12)
    r00 = 1 - 2 * (y * y + z * z)
    assert math.isclose(r00, math.cos(yaw) * math.cos(pitch), abs_tol=1e-12)
    r20 = 2 * (x * z - w * y)
    assert math.isclose(r20, -math.sin(pitch), abs_tol=1e-12)
    t = msg.twist.twist
    assert [t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z] == list(state[6:12])
    assert len(data) == len(serialize_message(msg))


def test_odometry_decodes_rclpy_bytes_exactly_as_through_quaternion(rng):
    for _ in range(20):
        state = random_state(rng)
        msg = deserialize_message(codecs.OdometryEncoder().encode(0, state), Odometry)
        out = np.empty(12)
        codecs.decode_odometry(serialize_message(msg), out)  # rclpy's bytes, padding uninitialised
        expected = state.copy()
        through_quaternion(expected[3:6], np.empty(4))
        assert np.array_equal(out, expected)


def test_reference_layout_and_yaw_through_quaternion(rng):
    ref = rng.normal(size=10)
    data = codecs.ReferenceEncoder().encode(5_000_000, ref)
    msg = deserialize_message(data, Trajectory)
    assert msg.joint_names == ["base_link"] and msg.header.frame_id == "world" and len(msg.points) == 1
    point = msg.points[0]
    tr = point.transforms[0].translation
    assert [tr.x, tr.y, tr.z] == list(ref[0:3])
    v, a = point.velocities[0], point.accelerations[0]
    assert [v.linear.x, v.linear.y, v.linear.z] == list(ref[4:7])
    assert [a.linear.x, a.linear.y, a.linear.z] == list(ref[7:10])
    assert [v.angular.x, a.angular.z] == [0.0, 0.0]
    q = point.transforms[0].rotation
    assert (q.x, q.y) == (0.0, 0.0) and math.isclose(2 * math.atan2(q.z, q.w), ref[3], abs_tol=1e-12)
    out = np.empty(10)
    codecs.decode_reference(serialize_message(msg), out)
    expected = ref.copy()
    expected[3] = yaw_through_quaternion(ref[3])
    assert np.array_equal(out, expected)


def test_joint_state_layouts(rng):
    enc = codecs.motor_cmd_encoder()
    speeds, thrusts = rng.uniform(300, 2600, 4), rng.uniform(0, 0.3, 4)
    enc.values["velocity"][:] = speeds
    enc.values["effort"][:] = thrusts
    msg = deserialize_message(enc.encode(7), JointState)
    assert msg.name == ["rotor_1", "rotor_2", "rotor_3", "rotor_4"] and list(msg.position) == []
    assert list(msg.velocity) == list(speeds) and list(msg.effort) == list(thrusts)
    got_s, got_t = np.empty(4), np.empty(4)
    codecs.decode_motor_cmd(serialize_message(msg), got_s, got_t)
    assert np.array_equal(got_s, speeds) and np.array_equal(got_t, thrusts)

    att = codecs.attitude_cmd_encoder()
    att.values["position"][:] = [0.1, -0.2, 0.7, 0.6]
    msg = deserialize_message(att.encode(7), JointState)
    assert dict(zip(msg.name, msg.position)) == {"roll": 0.1, "pitch": -0.2, "yaw": 0.7, "thrust": 0.6}
    cmd = np.empty(4)
    codecs.decode_attitude_cmd(serialize_message(msg), cmd)
    assert list(cmd) == [0.1, -0.2, 0.7, 0.6]

    tel = codecs.position_telemetry_encoder(27)
    x_ref, e_ref, norms, theta = rng.normal(size=6), rng.normal(size=6), rng.uniform(0, 1, 2), rng.normal(size=27)
    fields = codecs.position_telemetry_joints(27)[1]
    for name, value in (("x_ref", x_ref), ("e_ref", e_ref), ("norms", norms), ("theta", theta)):
        tel.values["position"][fields[name]] = value
    names, arrays = codecs.decode_joint_state(tel.encode(3))
    msg = deserialize_message(tel.encode(3), JointState)
    assert names == msg.name and names[0] == "x_ref.X" and names[6] == "e_ref.X" and names[12:14] == ["w_norm", "v_norm"]
    assert names[14 + 3 * 4 + 2] == "theta.4.2"
    values = dict(zip(names, arrays["position"]))
    assert values["theta.4.2"] == theta[14] and values["e_ref.dZ"] == e_ref[5] and values["v_norm"] == norms[1]
    assert len(codecs.position_telemetry_names(0)) == 14


def test_vectors_clock_and_sim_params(rng):
    u = rng.normal(size=3)
    msg = deserialize_message(codecs.Vector3Encoder("/quad/accel_cmd", accel=True).encode(1, u), AccelStamped)
    assert [msg.accel.linear.x, msg.accel.linear.y, msg.accel.linear.z] == list(u) and msg.header.frame_id == "world"
    out = np.empty(3)
    codecs.decode_accel(serialize_message(msg), out)
    assert np.array_equal(out, u)
    msg = deserialize_message(codecs.Vector3Encoder("/quad/mrac/delta_hat", accel=False).encode(1, u), Vector3Stamped)
    codecs.decode_vector3(serialize_message(msg), out)
    assert np.array_equal(out, u)
    clock = deserialize_message(codecs.ClockEncoder().encode(65_000_000_000), Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == (65, 0)
    enc = codecs.sim_params_encoder()
    codecs.encode_sim_params(enc, 0.0756, np.array([6.96e-5, 8.6e-5, 1.2e-4]))
    mass, inertia = codecs.decode_sim_params(enc.encode(0))
    assert mass == 0.0756 and list(inertia) == [6.96e-5, 8.6e-5, 1.2e-4]


def test_foreign_layout_is_refused():
    msg = Odometry()
    msg.header.frame_id = "map"
    msg.child_frame_id = "base_link"
    with pytest.raises(ValueError, match="/quad/odom"):
        codecs.decode_odometry(serialize_message(msg), np.empty(12))
    js = JointState()
    js.name = ["rotor_1", "rotor_2", "rotor_3"]
    js.velocity = [1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match="/quad/motor_cmd"):
        codecs.decode_motor_cmd(serialize_message(js), np.empty(4))


def test_stamps_identify_ticks_exactly():
    schedule = TickSchedule(1000.0, 200.0)
    stamps = [schedule.stamp(k) for k in range(65_001)]
    assert len(set(stamps)) == len(stamps)
    assert all(schedule.tick(s) == k for k, s in enumerate(stamps))
    assert stamps[1234] == codecs.stamp_ns(1234 * (1.0 / 1000.0)) == 1_234_000_000
    assert codecs.stamp_of(codecs.ClockEncoder().encode(stamps[4321])) == stamps[4321]
    assert schedule.decimation == 5 and schedule.time(7) == 7 * (1.0 / 1000.0)
    assert [k for k in range(12) if schedule.is_position_tick(k)] == [0, 5, 10]
    with pytest.raises(ParameterError, match="position_rate.*divided by a whole number"):
        TickSchedule(1000.0, 300.0, "attitude_controller")


def test_stamped_inputs_wait_for_every_topic_of_a_stamp():
    inputs = StampedInputs(("odom", "ref"), depth=3)
    inputs.put("ref", 2, b"r2")  # one tick early
    inputs.put("ref", 1, b"r1")
    assert inputs.take(1, ("odom", "ref")) is None
    inputs.put("odom", 1, b"o1")
    assert inputs.take(1, ("odom", "ref")) == [b"o1", b"r1"]
    with pytest.raises(ValueError, match="after tick"):
        inputs.put("odom", 1, b"late")
    with pytest.raises(ValueError, match="two different messages"):
        inputs.put("ref", 2, b"again")
    inputs.put("odom", 2, b"o2")
    assert inputs.take(2, ("odom", "ref")) == [b"o2", b"r2"]  # the early one waited for its tick
    inputs.put("odom", 3, b"o3")
    assert inputs.take(3, ("odom",)) == [b"o3"]  # a tick that needs odometry only
    for k in (4, 5, 6):
        inputs.put("odom", k, b"o")
    with pytest.raises(ValueError, match="an input is missing"):
        inputs.put("odom", 7, b"o7")


def _ready_reports():
    """A complete graph: each node matched with what the graph shows."""
    graph = {t.name: list(readers(t)) for t in GRAPH_TOPICS}
    reports = {}
    for node in (SIMULATOR, *CONTROL_NODES):
        values = {f"pub.{t.name}": str(len(graph[t.name])) for t in GRAPH_TOPICS if t.publisher == node}
        values.update({f"matched.{t.name}": "1" for t in GRAPH_TOPICS if node in readers(t)})
        reports[node] = values
    return reports, graph


def test_start_waits_for_every_node_and_every_match():
    reports, graph = _ready_reports()
    assert start_blockers(reports, CONTROL_NODES, graph, expect_recorder=False) == []
    missing = dict(reports)
    del missing["flatness_converter"]
    assert start_blockers(missing, CONTROL_NODES, graph, False) == ["node 'flatness_converter' has not reported"]
    unmatched = {**reports, "attitude_controller": {**reports["attitude_controller"], "matched./quad/odom": "0"}}
    assert "sees no publisher" in start_blockers(unmatched, CONTROL_NODES, graph, False)[0]
    # a recorder subscription the position controller's publisher has not matched yet
    with_recorder = {t: subs + [RECORDER] for t, subs in graph.items()}
    blockers = start_blockers(reports, CONTROL_NODES, with_recorder, expect_recorder=True)
    assert any("/quad/accel_cmd matched with 1 of 2" in b for b in blockers)
    assert start_blockers(reports, CONTROL_NODES, graph, expect_recorder=True)[-1].startswith(
        "recorder does not subscribe to /clock")


def test_start_waits_until_the_recorders_subscriptions_see_every_publisher():
    """The writer side matched is not enough: a reader that has not matched the writer drops its
    samples. Tick 0 waits for the recorder's own report, and for every publisher on each topic."""
    reports, graph = _ready_reports()
    graph = {t: subs + [RECORDER] for t, subs in graph.items()}
    for node in (SIMULATOR, *CONTROL_NODES):
        reports[node] = {k: str(int(v) + 1) if k.startswith("pub.") else v for k, v in reports[node].items()}
    publishers = {t.name: 1 for t in GRAPH_TOPICS} | {"/diagnostics": 5}
    assert start_blockers(reports, CONTROL_NODES, graph, True, publishers) == ["node 'recorder' has not reported"]
    recorder = {f"matched.{t.name}": "1" for t in GRAPH_TOPICS}
    assert start_blockers({**reports, RECORDER: recorder}, CONTROL_NODES, graph, True, publishers) == [
        "recorder: its subscription to /diagnostics sees 1 of 5 publishers"]
    recorder["matched./quad/motor_cmd"] = "0"
    recorder["matched./diagnostics"] = "5"
    assert start_blockers({**reports, RECORDER: recorder}, CONTROL_NODES, graph, True, publishers) == [
        "recorder: its subscription to /quad/motor_cmd sees no publisher"]
    recorder["matched./quad/motor_cmd"] = "1"
    assert start_blockers({**reports, RECORDER: recorder}, CONTROL_NODES, graph, True, publishers) == []


def test_start_waits_for_a_subscription_its_node_reports_before_the_graph_shows_it():
    """A writer that matches a volatile reader only after a write counts that sample as acknowledged
    by it: the publisher must match every subscription the reports count, even one the simulator's
    view of the graph does not show yet."""
    reports, graph = _ready_reports()
    for node in (SIMULATOR, *CONTROL_NODES):
        reports[node].update({f"subs.{t.name}": "1" for t in GRAPH_TOPICS if node in readers(t)})
    assert start_blockers(reports, CONTROL_NODES, graph, False) == []
    late = {t: [n for n in subs if n != "attitude_controller"] if t == ODOM.name else subs for t, subs in graph.items()}
    simulator = {**reports[SIMULATOR], f"pub.{ODOM.name}": str(len(late[ODOM.name]))}
    blockers = start_blockers({**reports, SIMULATOR: simulator}, CONTROL_NODES, late, False)
    assert blockers == [f"{SIMULATOR}: {ODOM.name} matched with {len(late[ODOM.name])} of {len(graph[ODOM.name])} "
                        f"subscriptions (the graph shows {', '.join(sorted(late[ODOM.name]))})"]
    twice = {**reports, "attitude_controller": {**reports["attitude_controller"], f"subs.{ODOM.name}": "2"}}
    assert f"of {len(graph[ODOM.name]) + 1} subscriptions" in start_blockers(twice, CONTROL_NODES, graph, False)[0]


def test_start_waits_only_for_the_topics_the_recorder_records():
    reports, graph = _ready_reports()
    excluded = ("/quad/mrac/delta_hat", "/quad/mrac/telemetry")
    graph = {t: subs + ([] if t in excluded else [RECORDER]) for t, subs in graph.items()}
    for node in (SIMULATOR, *CONTROL_NODES):
        reports[node] = {k: str(len(graph[k[4:]])) if k.startswith("pub.") else v for k, v in reports[node].items()}
    recorded = [t.name for t in GRAPH_TOPICS if t.name not in excluded]
    recorder = {f"matched.{t}": "1" for t in recorded}
    assert start_blockers({**reports, RECORDER: recorder}, CONTROL_NODES, graph, True) == [
        "recorder does not subscribe to /quad/mrac/delta_hat, /quad/mrac/telemetry"]
    recorder["records"] = ",".join(recorded)
    assert start_blockers({**reports, RECORDER: recorder}, CONTROL_NODES, graph, True) == []
    recorder["records"] = ",".join(recorded[:-1] + ["/quad/mrac/telemetry"])
    assert start_blockers({**reports, RECORDER: recorder}, CONTROL_NODES, graph, True) == [
        "recorder does not subscribe to /quad/mrac/telemetry"]


def test_final_counts_name_every_graph_topic():
    finals = {SIMULATOR: {"published./clock": "10", "published./quad/odom": "10", "published./diagnostics": "3"},
              "attitude_controller": final_values({"/quad/motor_cmd": 10, "/diagnostics": 2}, 10, 0.001, 0.0002)}
    counts, missing = published_counts(finals)
    assert set(counts) == {t.name for t in GRAPH_TOPICS}
    assert counts["/clock"] == 10 and counts["/quad/motor_cmd"] == 10 and counts["/quad/accel_cmd"] == -1
    assert counts["/diagnostics"] == 5  # every node that published there
    assert missing == ["flatness_converter", "position_controller", "trajectory_generator"]
    assert finals["attitude_controller"]["compute_mean_us"] == pytest.approx(100.0)


def test_run_status_round_trip():
    run = RunStatus("done", "reached t_end", 1000, 1.0, 0.4, {"/clock": 1000, "/diagnostics": 2})
    msg = codecs.encode_run_status(run, 10**9, [codecs.new_status("position_controller", "final", {"ticks": 5})])
    back = deserialize_message(serialize_message(msg), type(msg))
    assert codecs.decode_run_status(back) == run and back.status[1].name == "position_controller"
    values = codecs.status_values(back.status[0])
    assert values["status"] == "done" and values["published./clock"] == "1000" and float(values["rtf"]) == 2.5


def test_path_markers_are_the_marker_array_rclpy_would_serialize():
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray
    flown = np.array([[1.0, 2.0, 3.0], [1.5, 2.5, -0.25]])
    reference = np.zeros((0, 3))
    data = codecs.encode_path_markers(3_000_000_007, flown, reference)
    expected = MarkerArray()
    for marker_id, (points, text, rgb) in enumerate(((flown, "flown", (0.12, 0.47, 0.71)),
                                                     (reference, "reference", (0.3, 0.3, 0.3)))):
        m = Marker(ns="path", id=marker_id, type=Marker.LINE_STRIP, action=Marker.ADD, text=text)
        m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 3, 7, "world"
        m.pose.orientation.w, m.scale.x = 1.0, 0.01
        m.color.r, m.color.g, m.color.b, m.color.a = *rgb, 1.0
        m.points = [Point(x=x, y=y, z=z) for x, y, z in points]
        expected.markers.append(m)
    reference_bytes = serialize_message(expected)
    # the same message (colours as float32) in the same layout (rclpy leaves the padding uninitialised)
    assert deserialize_message(data, MarkerArray) == deserialize_message(reference_bytes, MarkerArray)
    assert len(data) == len(reference_bytes) + (-len(reference_bytes) % 4)  # padded to 4 bytes, as DDS pads it
    assert codecs.stamp_of(data, PATH_MARKERS.stamp_at) == 3_000_000_007  # where the recorder finds its sim time


def test_a_parameter_event_is_the_cdr_an_independent_serializer_writes_with_zeroed_padding():
    """quad_msgs_py.codecs.encode_parameter_event against rosbags' own serializer of the same
    message (every ParameterValue type), and read back by rclpy."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    params = [("a", 3, 1.5), ("s", 9, ["x", "yy"]), ("b", 1, True), ("i", 2, -3), ("t", 4, "abc"),
              ("d", 8, [1.0, 2.0]), ("ia", 7, [1, 2]), ("ba", 6, [True, False]), ("by", 5, [7])]
    data = codecs.encode_parameter_event(1_500_000_001, "/node", params, params[:2])
    msg = store.deserialize_cdr(data, "rcl_interfaces/msg/ParameterEvent")
    assert store.serialize_cdr(msg, "rcl_interfaces/msg/ParameterEvent") == data
    assert (msg.stamp.sec, msg.stamp.nanosec, msg.node) == (1, 500_000_001, "/node")
    assert [(p.name, p.value.type) for p in msg.new_parameters] == [(n, k) for n, k, _ in params]
    ours = deserialize_message(data, ParameterEvent)
    assert ours.new_parameters[1].value.string_array_value == ["x", "yy"] and ours.changed_parameters[0].value.double_value == 1.5
    assert ours.new_parameters[3].value.integer_value == -3 and not ours.deleted_parameters
