"""Bad messages on the graph's input topics (quad_msgs_py.validation).

The checks themselves, case by case (fast, no ROS); the simulator aborting on a lockstep that a
rejection starved, naming it; and one whole graph (one process per node) with a foreign rclpy node publishing
every kind of bad message on every input topic during the run: each is rejected with a WARN on
/diagnostics that says why, the run ends ``done``, and what the graph's own nodes published is
identical, message by message, to a run without the intruder (no foreign value reached the plant).
"""
import json
import math
import os
import re
import subprocess
import time
from types import SimpleNamespace

import numpy as np
import pytest

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from quad_faults.run import Run, bag_differences, bag_messages
from quad_bag.recorder_params import event_order
from quad_faults.intruders import PROBE, Foreign, Probe, intruder_case, run_beside
from quad_launcher.domain import DomainLease
from quad_msgs_py import codecs
from quad_lockstep import handshake as hs
from quad_lockstep.endpoints import foreign_endpoints, rclpy_qos
from quad_lockstep.membership import UNNAMED
from quad_lockstep.ticks import TickInputs, TickSchedule
from quad_msgs_py.rates import LockstepRates
from quad_msgs_py.run_status import RunStatus
from quad_msgs_py.topics import (ACCEL_CMD, ATTITUDE_CMD, CLOCK, CONTROL_NODES, DIAGNOSTICS, FOREIGN_PREFIX,
                                 GRAPH_QOS, GRAPH_STATUS, GRAPH_TOPICS, HANDSHAKE_QOS, HANDSHAKE_READER_QOS,
                                 HISTORY_DEPTH, MOTOR_CMD, ODOM,
                                 PARAMETER_EVENTS, POSITION_CONTROLLER, RECORDER, REFERENCE, SIMULATOR, message_class)
from quad_msgs_py.validation import CHECKS, Rejected, check_expected_stamp, check_message, check_stamp
from quad_msgs_py.tick_plan import ROLE
from quad_bag.reader import BagReader
from quad_sim.nodes.simulator_node import SimulatorNode

from conftest import PYTHON

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

MS = 1_000_000  # one tick of the 1 kHz lockstep [ns]


def good(topic: str, stamp: int) -> bytes:
    """A valid message of an input topic (a plausible hover)."""
    if topic == CLOCK.name:
        return codecs.ClockEncoder().encode(stamp)
    if topic == ODOM.name:
        return codecs.OdometryEncoder().encode(stamp, np.array([1.0, 0, 1.1, 0.01, -0.02, 0.7, 0, 0, 0, 0, 0, 0]))
    if topic == REFERENCE.name:
        return codecs.ReferenceEncoder().encode(stamp, np.array([1.0, 0, 1.1, 0.785, 0, 0, 0, 0, 0, 0]))
    if topic == ACCEL_CMD.name:
        return codecs.Vector3Encoder(ACCEL_CMD.name, accel=True).encode(stamp, np.array([0.1, -0.2, 0.3]))
    enc = codecs.attitude_cmd_encoder() if topic == ATTITUDE_CMD.name else codecs.motor_cmd_encoder()
    for values in enc.values.values():
        values[:] = 0.3 if topic == ATTITUDE_CMD.name else 1500.0
    return enc.encode(stamp)


def with_value(data: bytes, topic: str, block: str, index: int, value: float) -> bytes:
    raw = bytearray(data)
    off = CHECKS[topic].layout.blocks[block][0] + 8 * index
    raw[off:off + 8] = np.float64(value).tobytes()
    return bytes(raw)


def three_names(topic: str, stamp: int) -> bytes:
    """The topic's JointState with only its first three names (and values)."""
    names = codecs.ROTOR_NAMES if topic == MOTOR_CMD.name else codecs.ATTITUDE_CMD_NAMES
    fields = ("velocity", "effort") if topic == MOTOR_CMD.name else ("position",)
    enc = codecs.JointStateEncoder(topic, names[:3], fields)
    for values in enc.values.values():
        values[:] = 1.0
    return enc.encode(stamp)


INPUTS = (ODOM.name, REFERENCE.name, ACCEL_CMD.name, ATTITUDE_CMD.name, MOTOR_CMD.name)


# ---------------------------------------------------------------- the checks, case by case
@pytest.mark.parametrize("topic", [CLOCK.name, *INPUTS])
def test_every_valid_input_passes_and_gives_its_stamp(topic):
    assert check_message(topic, good(topic, 42 * MS)) == 42 * MS


@pytest.mark.parametrize("topic", INPUTS)
def test_only_the_bytes_object_that_passed_last_skips_the_checks_and_a_rejected_one_never_does(topic):
    ok = good(topic, 7 * MS)
    block = next(iter(CHECKS[topic].layout.blocks))
    bad = with_value(ok, topic, block, 0, math.nan)  # same stamp, one value NaN
    assert check_message(topic, ok) == 7 * MS
    assert check_message(topic, ok) == 7 * MS  # the remembered object (in-process: every subscription's)
    for _ in range(2):  # the bad bytes after the good ones, twice: rejected both times
        with pytest.raises(Rejected, match="is nan"):
            check_message(topic, bad)
    assert check_message(topic, good(topic, 8 * MS)) == 8 * MS  # a new object: checked, its own stamp


@pytest.mark.parametrize("value,word", [(math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf")])
@pytest.mark.parametrize("topic", INPUTS)
def test_a_non_finite_value_in_any_field_is_rejected_naming_the_field(topic, value, word):
    layout = CHECKS[topic].layout
    for block, (_, count) in layout.blocks.items():
        for index in {0, count - 1}:
            with pytest.raises(Rejected) as err:
                check_message(topic, with_value(good(topic, 0), topic, block, index, value))
            assert str(err.value) == f"{topic}: {block}[{index}] is {word} (every value must be finite)"


@pytest.mark.parametrize("topic,field", [(ODOM.name, "frame_id"), (REFERENCE.name, "frame_id"),
                                         (ACCEL_CMD.name, "frame_id"), (ODOM.name, "child_frame_id")])
def test_a_wrong_frame_id_is_rejected_naming_both_frames(topic, field):
    data = good(topic, 0)
    if field == "frame_id":
        bad, expected = data.replace(b"world\0", b"earth\0", 1), "frame_id 'earth', expected 'world'"
    else:
        bad, expected = data.replace(b"base_link\0", b"base_lank\0", 1), "child_frame_id 'base_lank', expected 'base_link'"
    with pytest.raises(Rejected, match=f"^{topic}: {expected}$"):
        check_message(topic, bad)
    from nav_msgs.msg import Odometry  # a frame id of another length, as another rclpy node sends it
    if topic == ODOM.name and field == "frame_id":
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id, msg.pose.pose.orientation.w = "map", "base_link", 1.0
        with pytest.raises(Rejected, match="frame_id 'map', expected 'world'"):
            check_message(topic, serialize_message(msg))


@pytest.mark.parametrize("topic", [MOTOR_CMD.name, ATTITUDE_CMD.name])
def test_a_joint_state_with_three_joints_is_rejected_naming_them(topic):
    with pytest.raises(Rejected) as err:
        check_message(topic, three_names(topic, 0))
    names = list(codecs.ROTOR_NAMES if topic == MOTOR_CMD.name else codecs.ATTITUDE_CMD_NAMES)
    assert str(err.value) == f"{topic}: 3 joint names {names[:3]}, expected 4: {names}"


def test_a_joint_state_with_an_array_of_the_wrong_length_is_rejected():
    from sensor_msgs.msg import JointState
    msg = JointState(name=list(codecs.ROTOR_NAMES), velocity=[1500.0] * 3, effort=[0.1] * 4)
    with pytest.raises(Rejected, match="velocity has 3 values, expected 4"):
        check_message(MOTOR_CMD.name, serialize_message(msg))
    msg.velocity = [1500.0] * 4  # the same message, right: accepted from any rclpy publisher
    assert check_message(MOTOR_CMD.name, serialize_message(msg)) == 0


@pytest.mark.parametrize("topic", [ODOM.name, REFERENCE.name])
def test_an_attitude_that_is_not_a_unit_quaternion_is_rejected(topic):
    block = "pose" if topic == ODOM.name else "transform"
    data = with_value(good(topic, 0), topic, block, 6, 2.0)  # w
    with pytest.raises(Rejected, match=rf"{block}\[3:7\] quaternion has norm 2\.\d+ \(must be 1 within 1e-06\)"):
        check_message(topic, data)


@pytest.mark.parametrize("topic", [CLOCK.name, *INPUTS])
def test_a_truncated_message_is_rejected_with_its_size(topic):
    data = good(topic, 0)
    with pytest.raises(Rejected, match=f"{len(data) - 8} bytes"):
        check_message(topic, data[:-8])


def test_stamps_off_the_grid_stale_duplicate_and_future_are_rejected():
    dt = 0.001
    assert check_stamp(ODOM.name, 7 * MS, dt, 6 * MS, 4) == 7
    assert check_stamp(ODOM.name, 0, dt, -1, 4) == 0  # the first tick
    cases = [(7 * MS + 1, 6 * MS, "stamped 7000001 ns (t = 0.007 s), which is no tick of the 1000 Hz lockstep"),
             (5 * MS, 6 * MS, "stale: stamped 5000000 ns (t = 0.005 s), tick 5, but tick 6 is computed already"),
             (6 * MS, 6 * MS, "duplicate: stamped 6000000 ns (t = 0.006 s), tick 6, which is computed already"),
             (11 * MS, 6 * MS, "future: stamped 11000000 ns (t = 0.011 s), tick 11, more than 4 ticks after tick 6"),
             (5 * MS, -1, "future: stamped 5000000 ns (t = 0.005 s), tick 5, more than 4 ticks after tick 0"),
             (-MS, -1, "which is no tick")]
    for stamp, newest, reason in cases:
        with pytest.raises(Rejected, match=reason.replace("(", r"\(").replace(")", r"\)")):
            check_stamp(ODOM.name, stamp, dt, newest, 4)
    with pytest.raises(Rejected, match=r"^/quad/motor_cmd: stale: stamped 3000000 ns .* while waiting for 4000000 ns"):
        check_expected_stamp(MOTOR_CMD.name, 3 * MS, 4 * MS)
    with pytest.raises(Rejected, match="future"):
        check_expected_stamp(MOTOR_CMD.name, 5 * MS, 4 * MS)


def test_tick_inputs_ignore_a_rejected_message_and_go_on():
    schedule = TickSchedule(1000.0, 500.0)
    inputs = TickInputs(schedule, ROLE[POSITION_CONTROLLER].needs(schedule.decimation), (ODOM.name, REFERENCE.name))
    ref = good(REFERENCE.name, 2 * MS)
    assert inputs.offer(REFERENCE.name, ref) is None  # early: waits for tick 2
    with pytest.raises(Rejected, match="duplicate: two messages stamped 2000000 ns"):
        inputs.offer(REFERENCE.name, ref)
    with pytest.raises(Rejected, match="is nan"):
        inputs.offer(ODOM.name, with_value(good(ODOM.name, 2 * MS), ODOM.name, "twist", 0, math.nan))
    with pytest.raises(Rejected, match="future: .* more than 8 ticks after tick 0"):  # 4 position periods
        inputs.offer(ODOM.name, good(ODOM.name, 10 * MS))
    odom = good(ODOM.name, 2 * MS)
    assert inputs.offer(ODOM.name, odom) == (2 * MS, [odom, ref])  # the valid ones, untouched
    with pytest.raises(Rejected, match="duplicate: .* tick 2, which is computed already"):
        inputs.offer(ODOM.name, odom)
    with pytest.raises(Rejected, match="stale"):
        inputs.offer(REFERENCE.name, good(REFERENCE.name, 0))


def test_a_final_report_counts_the_messages_each_input_holds_for_ticks_not_computed():
    schedule = TickSchedule(1000.0, 500.0)  # a position tick every 2 ms
    inputs = TickInputs(schedule, ROLE[POSITION_CONTROLLER].needs(schedule.decimation), (ODOM.name, REFERENCE.name))
    for stamp in (0, 2 * MS):
        assert inputs.offer(REFERENCE.name, good(REFERENCE.name, stamp)) is None
    held = hs.final_values({}, 0, 0.0, 0.0, inputs.inputs.held())
    assert (held[hs.HELD + ODOM.name], held[hs.HELD + REFERENCE.name]) == (0, 2)  # the odometry never came
    assert inputs.offer(ODOM.name, good(ODOM.name, 0)) is not None  # tick 0 computed: its messages go
    assert inputs.inputs.held() == {ODOM.name: 0, REFERENCE.name: 1}


# ---------------------------------------------------------------- a starved lockstep aborts naming why
def spin_until(executor, done, timeout=900.0) -> None:  # a hang guard only (as the launches: a loaded machine)
    end = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < end, "timed out"
        executor.spin_once(timeout_sec=0.01)


class Local:
    """A node under test and a foreign node (raw publishers of ``inputs``, raw subscriptions to
    ``outputs``, and /diagnostics) on one executor, matched."""

    def __init__(self, ctx, node, inputs, outputs) -> None:
        self.node, self.me = node, Node("intruder", context=ctx)
        qos = rclpy_qos(GRAPH_QOS)
        self.pub = {t.name: self.me.create_publisher(message_class(t.type), t.name, qos) for t in inputs}
        self.got = {t.name: [] for t in outputs}
        for t in outputs:
            self.me.create_subscription(message_class(t.type), t.name, self.got[t.name].append, qos, raw=True)
        self.diagnostics = []
        self.me.create_subscription(message_class(DIAGNOSTICS.type), DIAGNOSTICS.name, self.diagnostics.append, qos)
        self.executor = EventsExecutor(context=ctx)
        self.executor.add_node(node)
        self.executor.add_node(self.me)
        self.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in self.pub.values())
                        and all(self.me.count_publishers(t) >= 1 for t in (*self.got, DIAGNOSTICS.name)))

    def spin_until(self, done) -> None:
        spin_until(self.executor, done)

    def warnings(self) -> list:
        return [s for m in self.diagnostics for s in m.status if s.level == codecs.WARN]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.me.destroy_node()


def test_a_nan_motor_command_never_reaches_the_plant_and_the_abort_names_it(ctx):
    sim = SimulatorNode(context=ctx, parameter_overrides=[Parameter("input_timeout", value=0.5),
                                                          Parameter("final_timeout", value=0.2)])
    g = Local(ctx, sim, (MOTOR_CMD,), (ODOM,))
    status = g.me.create_publisher(message_class(GRAPH_STATUS.type), GRAPH_STATUS.name, rclpy_qos(HANDSHAKE_QOS))
    try:
        for name in CONTROL_NODES:  # stand in for the control nodes in the start handshake
            values = {f"pub.{t.name}": "1" for t in GRAPH_TOPICS if t.publisher == name}
            status.publish(codecs.new_status(name, hs.READY, values))
        g.spin_until(lambda: len(g.got[ODOM.name]) == 1)
        state = sim.sim.state.copy()
        g.pub[MOTOR_CMD.name].publish(with_value(good(MOTOR_CMD.name, 0), MOTOR_CMD.name, "velocity", 2, math.nan))
        g.spin_until(lambda: sim.finished)
        g.spin_until(lambda: any((codecs.decode_run_status(m) or RunStatus("", "", 0, 0, 0, {})).status
                                 == "aborted" for m in g.diagnostics))
        assert sim.sim.k == 0 and np.array_equal(sim.sim.state, state)  # the plant never stepped
        warn = g.warnings()
        assert [s.message for s in warn] == ["rejected /quad/motor_cmd: velocity[2] is nan (every value must be finite)"]
        assert {kv.key: kv.value for kv in warn[0].values}["stamp"] == "0"
        run = codecs.decode_run_status(g.diagnostics[-1])
        assert run.reason.startswith("no /quad/motor_cmd for tick 0 (t = 0.000 s) within 0.5 s; last rejected input: "
                                     "simulator rejected /quad/motor_cmd: velocity[2] is nan")
        assert sim.exit_code == 3 and sim.rejected == 1
    finally:
        g.close()


def test_a_controller_warns_of_an_identical_copy_and_computes_from_the_first(ctx):
    from quad_mrac.nodes.position_controller_node import PositionControllerNode
    from quad_mrac.position_controller_template import PositionControllerParams
    from quad_mrac.position_controllers import make_position_controller
    node = PositionControllerNode(context=ctx)
    g = Local(ctx, node, (ODOM, REFERENCE), (ACCEL_CMD,))
    try:
        ref = good(REFERENCE.name, 0)
        g.pub[REFERENCE.name].publish(ref)
        g.pub[REFERENCE.name].publish(ref)  # the same bytes again: nothing to choose between
        g.spin_until(lambda: g.diagnostics)
        finals = node.final_values()
        assert (finals[hs.HELD + REFERENCE.name], finals[hs.HELD + ODOM.name]) == (1, 0)  # waits for the odometry
        g.pub[ODOM.name].publish(good(ODOM.name, 0))
        g.spin_until(lambda: g.got[ACCEL_CMD.name])
        (status,) = g.warnings()
        assert status.name == "position_controller/inputs"
        assert status.message == "rejected /quad/reference: duplicate: two messages stamped 0 ns"
        state, r, u = np.empty(12), np.empty(10), np.empty(3)
        codecs.decode_odometry(good(ODOM.name, 0), state)
        codecs.decode_reference(ref, r)
        codecs.decode_accel(g.got[ACCEL_CMD.name][0], u)
        assert np.array_equal(u, make_position_controller(PositionControllerParams(), LockstepRates()).update(state, r))
        assert len(g.got[ACCEL_CMD.name]) == 1 and node.rejected == 1
    finally:
        g.close()


FLOODER = """
import sys, numpy as np
import quad_lockstep, rclpy
from rclpy.duration import Duration
from quad_msgs_py import codecs
from quad_lockstep.endpoints import rclpy_qos
from quad_msgs_py.topics import GRAPH_QOS, REFERENCE, message_class
rclpy.init()
node = rclpy.create_node("flooder")
genuine, foreign = (node.create_publisher(message_class(REFERENCE.type), REFERENCE.name, rclpy_qos(GRAPH_QOS)) for _ in "gf")
while genuine.get_subscription_count() < 1 or foreign.get_subscription_count() < 1:
    rclpy.spin_once(node, timeout_sec=0.05)
enc, r = codecs.ReferenceEncoder(), np.array([1.0, 0, 1.1, 0.785, 0, 0, 0, 0, 0, 0])
genuine.publish(enc.encode(0, r))
for i in range(int(sys.argv[1])):
    foreign.publish(enc.encode((10**9 + i) * 1_000_000, r))
assert genuine.wait_for_all_acked(Duration(seconds=600)) and foreign.wait_for_all_acked(Duration(seconds=600))
print("acked", flush=True)
sys.stdin.read()  # until the test closes it: then an orderly end, which removes FastDDS's shared memory
node.destroy_node()
rclpy.shutdown()
"""


def test_a_strangers_flood_beyond_the_history_depth_never_pushes_a_genuine_input_out_of_a_nodes_queue(ctx):
    # The node does not spin while another process sends the genuine reference of tick 0 and then
    # HISTORY_DEPTH + 1000 foreign ones far in the future: its queue holds all of them. A keep-last
    # HISTORY_DEPTH queue would drop tick 0's, and the node would never compute.
    from quad_mrac.nodes.position_controller_node import PositionControllerNode
    node = PositionControllerNode(context=ctx)
    g = Local(ctx, node, (ODOM,), (ACCEL_CMD,))
    n = HISTORY_DEPTH + 1000
    flooder = subprocess.Popen([PYTHON, "-c", FLOODER, str(n)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert flooder.stdout.readline() == "acked\n"  # every message is in the node's queue (or was dropped)
        g.pub[ODOM.name].publish(good(ODOM.name, 0))
        # the genuine reference computes tick 0; how many foreign ones arrive is the flooder's writer's
        # business (its keep-last history drops what the reader had not acknowledged yet)
        g.spin_until(lambda: g.got[ACCEL_CMD.name])
        assert codecs.stamp_of(g.got[ACCEL_CMD.name][0]) == 0 and node.rejected > 0
    finally:
        flooder.stdin.close()
        try:
            flooder.wait(timeout=600)  # a hang guard only
        except subprocess.TimeoutExpired:
            flooder.kill()
            flooder.wait()
        g.close()


@pytest.mark.parametrize("when", ["waiting", "computed"])
def test_two_different_messages_for_one_tick_make_the_node_ask_for_an_abort_naming_topic_tick_and_publisher(ctx, when):
    from quad_mrac.nodes.position_controller_node import PositionControllerNode
    node = PositionControllerNode(context=ctx)
    g = Local(ctx, node, (ODOM, REFERENCE), (ACCEL_CMD,))
    asks = []
    g.me.create_subscription(message_class(GRAPH_STATUS.type), GRAPH_STATUS.name,
                             lambda m: asks.append(m) if m.message == hs.ABORT else None, rclpy_qos(HANDSHAKE_QOS))
    try:
        ref = good(REFERENCE.name, 0)
        other = with_value(ref, REFERENCE.name, "transform", 0, 5.0)  # same stamp, other values
        g.pub[REFERENCE.name].publish(ref)
        if when == "computed":
            g.pub[ODOM.name].publish(good(ODOM.name, 0))
            g.spin_until(lambda: g.got[ACCEL_CMD.name])
        g.pub[REFERENCE.name].publish(other)
        g.spin_until(lambda: asks)
        reason = codecs.status_values(asks[0])["reason"]
        assert reason.startswith("position_controller: two different /quad/reference messages for tick 0 (")
        assert "foreign publishers on /quad/reference: node 'intruder' gid " in reason
        assert node.rejected == 1
    finally:
        g.close()


# ---------------------------------------------------------------- a whole graph with an intruder
# (case, topic, node that must reject it, words its reason holds): every bad message the intruder sends
CASES = [
    ("odom-nan", ODOM.name, "position_controller", "is nan"),
    ("odom-inf", ODOM.name, "attitude_controller", "is inf"),
    ("odom-frame", ODOM.name, "flatness_converter", "frame_id 'earth', expected 'world'"),
    ("odom-quaternion", ODOM.name, "attitude_controller", "quaternion has norm"),
    ("odom-off-grid", ODOM.name, "position_controller", "which is no tick"),
    ("reference-nan", REFERENCE.name, "position_controller", "is nan"),
    ("reference-stale", REFERENCE.name, "flatness_converter", "stale"),
    ("reference-duplicate", REFERENCE.name, "position_controller", "duplicate|stale"),
    ("reference-future", REFERENCE.name, "position_controller", "future"),
    ("accel-nan", ACCEL_CMD.name, "flatness_converter", "is nan"),
    ("accel-frame", ACCEL_CMD.name, "flatness_converter", "frame_id 'earth', expected 'world'"),
    ("attitude-three-joints", ATTITUDE_CMD.name, "attitude_controller", "3 joint names"),
    ("attitude-inf", ATTITUDE_CMD.name, "attitude_controller", "is inf"),
    ("motor-three-rotors", MOTOR_CMD.name, "simulator", "3 joint names"),
    ("motor-nan", MOTOR_CMD.name, "simulator", "is nan"),
    ("motor-stale", MOTOR_CMD.name, "simulator", "stale"),
    ("motor-future", MOTOR_CMD.name, "simulator", "future"),
    # no node reads /clock: the recorder keeps a stranger's apart (quad_bag.screen)
    ("clock-stale", CLOCK.name, RECORDER, ""),
    ("clock-duplicate", CLOCK.name, RECORDER, ""),
    ("clock-future", CLOCK.name, RECORDER, ""),
    ("clock-truncated", CLOCK.name, RECORDER, ""),
]
FUTURE = 10**6  # ticks ahead: past the end of the run


def bad_message(case: str, k: int, seen: dict[str, dict[int, bytes]]) -> bytes | None:
    """The intruder's message of ``case`` when the graph is at tick k (None: nothing to copy yet).
    Stale and duplicate messages are copies of the graph's own (``seen``: topic -> tick -> bytes):
    a different message for a tick is a conflict, which aborts the run (tested apart)."""
    kind = case.split("-", 1)[1]
    topic = next(t for c, t, _, _ in CASES if c == case)
    now, soon = k * MS, (k + 1) * MS
    if kind == "nan":
        block = {ODOM.name: "twist", REFERENCE.name: "velocity", ACCEL_CMD.name: "accel", MOTOR_CMD.name: "velocity"}[topic]
        return with_value(good(topic, soon), topic, block, 1, math.nan)
    if kind == "inf":
        block = "pose" if topic == ODOM.name else "position"
        return with_value(good(topic, soon), topic, block, 0, math.inf)
    if kind == "frame":
        return good(topic, soon).replace(b"world\0", b"earth\0", 1)
    if kind == "quaternion":
        return with_value(good(topic, soon), topic, "pose", 6, 0.5)
    if kind == "off-grid":
        return good(topic, soon + MS // 2)
    if kind in ("three-joints", "three-rotors"):
        return three_names(topic, soon)
    if kind == "stale":
        if topic == CLOCK.name:
            return good(topic, max(0, k - 10) * MS)
        old = max((j for j in seen[topic] if j <= k - 10), default=None)
        return None if old is None else seen[topic][old]
    if kind == "duplicate":
        return good(topic, now) if topic == CLOCK.name else max(seen[topic].items(), default=(0, None))[1]
    if kind == "future":
        return good(topic, (k + FUTURE) * MS)
    if kind == "truncated":
        return good(topic, now)[:8]
    raise AssertionError(case)


class Intruder(Foreign):
    """A foreign rclpy node in the run's domain: on every 10th /clock it publishes the next bad message."""

    def __init__(self, domain: int) -> None:
        super().__init__(domain, "intruder")
        topics = {t.name: t for t in GRAPH_TOPICS}
        self.pub = {name: self.node.create_publisher(message_class(topics[name].type), name, self.qos)
                    for name in (CLOCK.name, *INPUTS)}
        self.seen: dict[str, dict[int, bytes]] = {t: {} for t in INPUTS}
        for name in INPUTS:
            self.node.create_subscription(message_class(topics[name].type), name,
                                          lambda data, name=name: self._on_input(name, data), self.qos, raw=True)
        self.sent: dict[str, int] = {c: 0 for c, *_ in CASES}
        self.clocks = 0  # /clock messages of the graph seen
        self._newest = -1

    def _on_input(self, topic: str, data: bytes) -> None:
        """Keep the graph's own messages of the last 100 ticks (the first of each stamp)."""
        try:
            stamp = check_message(topic, data)
        except Rejected:
            return
        k = stamp // MS
        if stamp % MS or not 0 <= k <= self._newest + 5:  # not the graph's (its own future or off-grid ones)
            return
        mine = self.seen[topic]
        mine.setdefault(k, bytes(data))
        if len(mine) > 100:
            del mine[min(mine)]

    def _on_clock(self, data: bytes) -> None:
        if len(data) < 12:  # its own truncated clock
            return
        k = round(codecs.stamp_of(data) / MS)
        if self._newest >= 0 and not self._newest < k < self._newest + 100:  # its own stale or future clocks
            return
        self._newest = k
        self.clocks += 1
        if k % 10:
            return
        case, topic, *_ = CASES[(k // 10) % len(CASES)]
        msg = bad_message(case, k, self.seen)
        if msg is not None and self.pub[topic].get_subscription_count() > 0:
            self.pub[topic].publish(msg)
            self.sent[case] += 1


DURATION = 1.5  # s of sim time: every case about 7 times (21 cases, one every 10 ticks)


@pytest.fixture(scope="module")
def intruded(tmp_path_factory):
    """(the run with the intruder, the same run without it, what the intruder sent). The intruder
    and the probe join the run's domain first (leased here and handed to the launcher with
    --domain-id and its own lock dir); tick 0 waits for the probe, the probe for the intruder.
    One process per node: in the composed layout a node hears its process's own topics in-process
    only, so a foreign publisher of them is not heard at all (quad_lockstep.local_bus)."""
    base = tmp_path_factory.mktemp("intruded")
    args = ("--duration", str(DURATION), "--tolerate-rejected")
    clean = Run(base / "clean", *args)
    lease = DomainLease()
    try:
        intruder = Intruder(lease.id)
        run = run_beside(intruder, base / "intruded", *args)
    finally:
        lease.release()
    assert run.wait() == 0, run.stderr[-3000:]
    assert clean.wait() == 0, clean.stderr[-3000:]
    assert intruder.clocks > 0, intruder.sent  # in the run from tick 0 (it may fall behind the graph)
    return run, clean, intruder.sent


def rejections(run: Run) -> list[tuple[str, str, str]]:
    """(node, topic, reason) of every WARN on /diagnostics in the run's bag."""
    out = []
    for m in BagReader(run.out / "bag").decoded([DIAGNOSTICS.name]):
        for s in m.message.status:
            if s.level == 1 and s.name.endswith("/inputs"):
                values = {kv.key: kv.value for kv in s.values}
                out.append((values["node"], values["topic"], values["reason"]))
    return out


def test_the_intruded_run_goes_on_and_its_own_messages_equal_the_clean_run(intruded):
    run, clean, sent = intruded
    m = run.metrics()
    assert m["status"] == "done" and m["ticks"] == round(DURATION * 1000)
    assert all(n >= 1 for n in sent.values()), sent
    assert m["rejected"] > 0 and m["intrusions"] > 0  # counted: its messages, its publishers (the run was told to tolerate them)
    assert all(n >= 1 for n in sent.values()), sent
    ours, reference = bag_messages(run.out / "bag"), bag_messages(clean.out / "bag")
    kept_apart = {t for t in ours if t.startswith(FOREIGN_PREFIX + "/")}
    assert kept_apart >= {FOREIGN_PREFIX + t for _, t, _, _ in CASES}  # a stranger's message of every case
    # every graph topic of the bag is the clean run's, message for message: nothing foreign reached a
    # node's output or the plant, and nothing foreign is recorded as the graph's
    # (/quad/parameter_events but the simulator's: its own differs, told to wait for the probe)
    own = {t: v for t, v in ours.items() if t not in kept_apart}
    simulator_s = [i for i, e in enumerate(own[PARAMETER_EVENTS.name]) if event_order(e)[1] == b"/simulator\0"]
    for messages in (own, reference):
        messages[PARAMETER_EVENTS.name] = [e for e in messages[PARAMETER_EVENTS.name] if event_order(e)[1] != b"/simulator\0"]
    assert simulator_s == [3] and bag_differences(own, reference) == []
    assert m["foreign"] == {t[len(FOREIGN_PREFIX):]: len(ours[t]) for t in kept_apart}
    finals = json.loads((run.out / "status.json").read_text())["nodes"]
    for node in {node for _, _, node, _ in CASES} - {RECORDER}:  # each node counts its rejections
        assert int(finals[node]["rejected"]) > 0


@pytest.mark.parametrize("case,topic,node,words", CASES, ids=[c[0] for c in CASES])
def test_each_bad_message_is_rejected_with_a_warning_that_says_why(intruded, case, topic, node, words):
    run, _, sent = intruded
    assert sent[case] >= 1
    if node == RECORDER:  # kept apart in the bag, not rejected by a node
        assert run.metrics()["foreign"].get(topic, 0) >= sent[case]
        return
    found = [reason for name, t, reason in rejections(run) if name == node and t == topic and re.search(words, reason)]
    assert found, f"{node} reported no rejection of {topic} with '{words}'"


# ---------------------------------------------------------------- a stranger's handshake, status and conflicting input
def test_a_strangers_handshake_and_status_messages_change_nothing_but_are_reported(tmp_path):
    r = intruder_case("forged-status", tmp_path / "run")
    run = tmp_path / "run"
    status = json.loads((run / "status.json").read_text())
    assert r["status"] == "done" and r["ticks"] == 500 and not r["bag_missing"], r
    counts = BagReader(run / "bag").counts()
    assert status["published"]["/quad/odom"] == 500 == r["recorded_odom"]  # the true counts, all recorded
    assert r["foreign"]["/quad/odom"] == r["pings"] and r["foreign"]["/diagnostics"] == 1  # its pings, its status
    assert status["published"]["/quad/accel_cmd"] == counts["/quad/accel_cmd"] > 10  # not the forged 10
    assert r["intrusions"] >= 7 and 0 < r["rejected"] <= 4 * r["pings"]  # its pings only (4 odometry readers)
    assert r["exit_code"] == 1  # a run that saw strangers fails unless --tolerate-rejected
    reports = [s for msg in BagReader(run / "bag").decoded([DIAGNOSTICS.name]) for s in msg.message.status
               if s.name.endswith("/intrusions")]
    problems = {codecs.status_values(s)["problem"] for s in reports}
    assert "not signed with the run's token" in problems and any(p.startswith("replayed") for p in problems)
    assert any("node 'stranger' gid" in codecs.status_values(s)["foreign_publishers"] for s in reports)


def test_a_strangers_input_for_a_tick_ahead_aborts_the_run_naming_topic_tick_and_publisher(tmp_path):
    """Both readers of /quad/accel_cmd compare what they get for a tick: the flatness converter (its
    input) and the recorder; whichever gets the genuine message second ends the run."""
    r = intruder_case("conflict", tmp_path / "run")
    assert r["exit_code"] == 1 and r["status"] == "aborted", r
    assert re.search(r"(flatness_converter: two different /quad/accel_cmd messages for tick \d+ "
                     r"|recorder: two different /quad/accel_cmd messages for one tick \(stamped \d+ ns).*"
                     r"foreign publishers on /quad/accel_cmd: node 'stranger' gid [0-9a-f]{24}", r["reason"]), r["reason"]
    assert 100 <= r["ticks"] < 500


def test_a_burst_of_future_clocks_costs_the_graph_nothing_and_a_foreign_topic_stays_out_of_the_bag(tmp_path):
    burst = intruder_case("clock-burst", tmp_path / "burst")
    assert burst["status"] == "done" and burst["ticks"] == 500 and not burst["bag_missing"], burst
    # no node reads /clock; the recorder keeps apart and counts what reaches it: the run is flagged.
    # (A burst this fast may lose some of its messages on the way on a loaded machine.)
    assert burst["rejected"] <= 4 * burst["pings"] and burst["exit_code"] == 1  # its pings only
    assert set(burst["foreign"]) == {CLOCK.name, ODOM.name} and 0 < burst["foreign"][CLOCK.name] <= burst["sent"]
    assert burst["foreign"][ODOM.name] <= burst["pings"]
    typo = intruder_case("foreign-topic", tmp_path / "typo")
    assert typo["sent"] > 0 and typo["status"] == "done" and not typo["foreign_topic_in_bag"], typo


def test_a_different_message_for_a_waiting_or_computed_tick_is_a_conflict_and_a_copy_is_not():
    from quad_msgs_py.validation import Conflict
    schedule = TickSchedule(1000.0, 500.0)
    inputs = TickInputs(schedule, ROLE[POSITION_CONTROLLER].needs(schedule.decimation), (ODOM.name, REFERENCE.name))
    ref = good(REFERENCE.name, 2 * MS)
    other = with_value(ref, REFERENCE.name, "transform", 0, 5.0)
    inputs.offer(REFERENCE.name, ref)
    with pytest.raises(Conflict, match="two different messages stamped 2000000 ns"):
        inputs.offer(REFERENCE.name, other)
    odom = good(ODOM.name, 2 * MS)
    assert inputs.offer(ODOM.name, odom) == (2 * MS, [odom, ref])  # computed from the first
    with pytest.raises(Conflict, match="differs from the message that tick was computed from"):
        inputs.offer(REFERENCE.name, other)
    with pytest.raises(Rejected) as copy:
        inputs.offer(REFERENCE.name, ref)
    assert not isinstance(copy.value, Conflict) and "computed already" in str(copy.value)


def flown_and_flagged(run: Run, code: int, ticks: int) -> list[str]:
    """Assert that ``run`` flew all its ``ticks`` to done and was flagged (exit 1, intrusions
    counted), as every intrusion is; return the ``problem`` of every intrusion report in its bag."""
    m = run.metrics()
    assert m["status"] == "done" and m["ticks"] == ticks, m["reason"]
    assert code == 1 and m["intrusions"] > 0
    return [codecs.status_values(s)["problem"] for msg in BagReader(run.out / "bag").decoded([DIAGNOSTICS.name])
            for s in msg.message.status if s.name.endswith("/intrusions")]


def test_a_stranger_under_a_nodes_name_is_named_as_foreign_and_the_run_starts_without_it(tmp_path):
    """A node called position_controller, not started by the launcher, whose /quad/odom subscription
    never matches (it asks for transient_local): it used to hold the start until the discovery
    timeout. Membership is by the signed handshake: the run starts, flies, and names it."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from quad_lockstep.run_token import RUN_TOKEN_ENV, new_token
    lease = DomainLease()
    context = Context()
    rclpy.init(context=context, domain_id=lease.id)
    try:
        impostor = rclpy.create_node("position_controller", context=context)
        never = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        impostor.create_subscription(message_class(ODOM.type), ODOM.name, lambda data: None, never, raw=True)
        token, out = new_token(), tmp_path / "run"
        probe = Probe(lease.id, token, out)  # tick 0 waits until the impostor sees the graph's odometry
        run = Run(out, "--duration", "1.0", "--domain-id", str(lease.id), "--set", f"simulator.expect_nodes=[{PROBE}]",
                  "--set", "simulator.progress_period=0.05", "--set", "simulator.discovery_timeout=900",
                  env={**os.environ, "QUAD_MRAC_DOMAIN_LOCKS": str(tmp_path / "locks"), RUN_TOKEN_ENV: token})
        while not impostor.count_publishers(ODOM.name) and run.proc.poll() is None:
            time.sleep(0.01)
        probe.ready()
        code = run.wait()
        probe.close()
        impostor.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        lease.release()
    problems = flown_and_flagged(run, code, 1000)
    assert any(re.search(r"foreign node under the run's name: node 'position_controller' gid [0-9a-f]{24} "
                         r"\(subscription on /quad/odom\)", p) for p in problems), problems


def test_a_replay_of_an_earlier_runs_handshake_with_the_same_token_neither_delays_nor_changes_the_run(tmp_path):
    """The user's one QUAD_MRAC_RUN_TOKEN in two runs: a stranger records the first run's signed
    handshake and replays it, over and over, into the second. Before the per-run nonce it kept the
    second from ever starting (its counters ran ahead of the genuine ones); now every replayed
    message is from another run: refused, counted, and the run flies as it would alone."""
    import threading
    from rclpy.executors import SingleThreadedExecutor
    from quad_lockstep.run_token import RUN_TOKEN_ENV, new_token
    DiagnosticStatus = message_class(GRAPH_STATUS.type)
    lease = DomainLease()
    token = new_token()
    env = {**os.environ, "QUAD_MRAC_DOMAIN_LOCKS": str(tmp_path / "locks"), RUN_TOKEN_ENV: token}
    context = Context()
    rclpy.init(context=context, domain_id=lease.id)
    try:
        node = rclpy.create_node("replayer", context=context)
        heard: list = []
        node.create_subscription(DiagnosticStatus, GRAPH_STATUS.name, heard.append, rclpy_qos(HANDSHAKE_READER_QOS))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        first = Run(tmp_path / "first", "--duration", "0.3", "--domain-id", str(lease.id), env=env)
        while first.proc.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        assert first.wait() == 0, first.stderr[-3000:]
        recorded = list(heard)
        assert any(m.name == SIMULATOR for m in recorded)  # what it heard (it may have matched late)
        replay = node.create_publisher(DiagnosticStatus, GRAPH_STATUS.name, rclpy_qos(HANDSHAKE_QOS))  # only now
        probe = Probe(lease.id, token, tmp_path / "second")  # tick 0 waits until the replay reaches the graph
        second = Run(tmp_path / "second", "--duration", "0.3", "--domain-id", str(lease.id),
                     "--set", f"simulator.expect_nodes=[{PROBE}]", "--set", "simulator.discovery_timeout=900",
                     # every node checks every replayed message: on a loaded machine the recorder
                     # fell more than the default 10 s behind its first odometry (CI)
                     "--set", "simulator.input_timeout=900", env=env)
        stop = threading.Event()

        def replaying() -> None:
            while not stop.is_set():
                for message in recorded:
                    replay.publish(message)
                stop.wait(0.01)
        thread = threading.Thread(target=replaying)
        thread.start()
        try:
            graph = len((SIMULATOR, *CONTROL_NODES, RECORDER))  # every one reads the handshake topic
            while replay.get_subscription_count() < graph and second.proc.poll() is None:
                time.sleep(0.01)
            probe.ready()
            code = second.wait()
        finally:
            stop.set()
            thread.join()
            probe.close()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        lease.release()
    reports = flown_and_flagged(second, code, 300)
    replayed = [p for p in reports if p.startswith("from another run")]
    assert replayed and set(reports) - set(replayed) <= {  # and the replayer's publisher is named
        p for p in reports if re.fullmatch(r"a foreign publisher: node 'replayer' gid [0-9a-f]{24} "
                                           r"\(publisher on /lockstep/status\)", p)}, set(reports)


def test_a_strangers_clock_one_tick_ahead_moves_no_nodes_time_and_the_bag_keeps_the_graphs_clock(tmp_path):
    """A /clock 1 ms ahead of the simulator's on every tick used to make the trajectory generator stamp
    its references by it, stall and abort the run. No node reads /clock: the run ends done with
    every message, the stranger is named, and the bag's /clock is the graph's, every tick once."""
    r = intruder_case("clock-ahead", tmp_path / "ahead")
    assert r["status"] == "done" and r["ticks"] == 500 and not r["bag_missing"] and r["sent"] > 100, r
    assert r["exit_code"] == 1  # flagged
    bag = BagReader(tmp_path / "ahead" / "bag")
    assert codecs.stamp_rows(bag.stacked(CLOCK.name).data).tolist() == [k * MS for k in range(500)]
    # kept apart, in the order sent from its first (on tick 100's odometry): all of them but those
    # still in flight when the run's own messages were all in and the bag closed
    apart = codecs.stamp_rows(bag.stacked(FOREIGN_PREFIX + CLOCK.name).data).tolist()
    assert apart and apart == [(k + 1) * MS for k in range(100, 100 + len(apart))]
    assert len(apart) == r["foreign"][CLOCK.name] <= r["sent"]


def test_an_unnamed_endpoint_is_a_members_in_a_participant_a_member_reported_and_a_strangers_elsewhere():
    """rmw names an endpoint _NODE_NAME_UNKNOWN_ until its participant's node names arrive (seen in a
    fleet run on a loaded machine, counted then as a stranger's publisher): in a participant a member
    reported it is the run's own node's; in any other participant it stays a stranger's."""
    member, stranger = bytes(range(12)), bytes(range(1, 13))

    def info(name: str, participant: bytes) -> SimpleNamespace:
        return SimpleNamespace(node_name=name, endpoint_gid=list(participant + bytes(4)))

    class Graph:  # what a node's graph queries return
        def get_namespace(self) -> str:
            return "/uav1"

        def get_publishers_info_by_topic(self, name: str) -> list:
            if name != "/uav1" + ACCEL_CMD.name:
                return []
            return [info("position_controller", member), info(UNNAMED, member), info(UNNAMED, stranger)]

        def get_subscriptions_info_by_topic(self, name: str) -> list:
            return []

    signed = {("position_controller", member.hex())}
    assert foreign_endpoints(Graph(), signed, {"position_controller"}) == [
        f"node '{UNNAMED}' gid {stranger.hex()} (publisher on {ACCEL_CMD.name})"]
