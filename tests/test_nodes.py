"""Each node of the graph, alone in a ROS domain of its own, fed stamped inputs by a test node.

A node computes tick k only from inputs stamped t_k, publishes outputs stamped t_k, and computes
exactly what its core object computes from the same (decoded) inputs. The simulator is driven
through the start/end handshake by a test node that stands in for the four control nodes.
"""
import dataclasses
import re

import numpy as np
import pytest

from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from quad_msgs_py import codecs
from quad_lockstep import handshake as hs
from quad_lockstep.endpoints import rclpy_qos
from quad_lockstep.ticks import TickSchedule
from quad_msgs_py.parameters import ParameterError, spec
from quad_msgs_py.rates import LockstepRates
from quad_msgs_py.topics import (ACCEL_CMD, ACCEL_TRUE, ATTITUDE_CMD, ATTITUDE_TELEMETRY, CLOCK, CONTROL_NODES,
                                 DELTA_HAT, DIAGNOSTICS, GRAPH_QOS, GRAPH_STATUS, GRAPH_TOPICS, HANDSHAKE_QOS,
                                 MOTOR_CMD, MRAC_TELEMETRY, ODOM, PARAMETER_EVENTS, REFERENCE, SIM_PARAMS,
                                 message_class)
from quad_mrac.attitude_controller_template import AttitudeControllerParams
from quad_mrac.attitude_controllers import make_attitude_controller
from quad_mrac.flatness import FlatnessConverter, FlatnessParams
from quad_mrac.motor_mixer import MotorMixer
from quad_mrac.nodes.attitude_controller_node import AttitudeControllerNode
from quad_mrac.nodes.flatness_converter_node import FlatnessConverterNode
from quad_mrac.nodes.position_controller_node import PositionControllerNode
from quad_mrac.nodes.trajectory_generator_node import TrajectoryGeneratorNode
from quad_mrac.position_controller_template import PositionControllerParams
from quad_mrac.position_controllers import make_position_controller
from quad_mrac.trajectories import make_trajectory
from quad_mrac.trajectory_template import TrajectoryParams
from quad_msgs_py import state as S
from quad_sim.nodes.simulator_node import SimulatorNode
from quad_sim.simulator import Simulator, SimulatorParams
from quad_lockstep.api import LockstepNode
from quad_msgs_py.topics import ATTITUDE_CONTROLLER, POSITION_CONTROLLER, SIMULATOR

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

DiagnosticArray = message_class(DIAGNOSTICS.type)
DiagnosticStatus = message_class(GRAPH_STATUS.type)
SCHEDULE = TickSchedule(1000.0, 500.0)  # position ticks: even k
TIMEOUT = 120.0  # s, for anything to arrive: a hang guard only (minutes: a loaded machine)


class Driver:
    """A test node: raw publishers of a node's inputs, raw subscriptions to its outputs."""

    def __init__(self, ctx, node, inputs, outputs) -> None:
        self.node, self.ctx = node, ctx
        self.me = Node("tester", context=ctx)
        qos = rclpy_qos(GRAPH_QOS)
        self.pub = {t.name: self.me.create_publisher(message_class(t.type), t.name, qos) for t in inputs}
        self.got = {t.name: [] for t in outputs}
        for t in outputs:
            self.me.create_subscription(message_class(t.type), t.name, self.got[t.name].append, qos, raw=True)
        self.executor = EventsExecutor(context=ctx)
        self.executor.add_node(node)
        self.executor.add_node(self.me)
        self.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in self.pub.values())
                        and all(self.me.count_publishers(t) >= 1 for t in self.got))

    def spin_until(self, done, timeout=TIMEOUT) -> None:
        import time
        end = time.monotonic() + timeout
        while not done():
            assert time.monotonic() < end, "timed out"
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        import time
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def send(self, topic, data: bytes) -> None:
        self.pub[topic.name].publish(data)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.me.destroy_node()


def stamps(messages):
    return [codecs.stamp_of(m) for m in messages]


def odom_bytes(k, rng):
    state = rng.normal(size=12) * 0.3
    state[2] += 1.0
    return codecs.OdometryEncoder().encode(SCHEDULE.stamp(k), state)


def ref_bytes(k, rng):
    ref = rng.normal(size=10) * 0.5
    return codecs.ReferenceEncoder().encode(SCHEDULE.stamp(k), ref)


def decoded_state(data):
    out = np.empty(S.SIZE)
    codecs.decode_odometry(data, out)
    return out


def decoded_ref(data):
    out = np.empty(S.REF_SIZE)
    codecs.decode_reference(data, out)
    return out


def test_position_controller_computes_position_ticks_from_inputs_of_their_stamp(ctx):
    rng = np.random.default_rng(1)
    rates = [Parameter("position_rate", value=500.0), Parameter("attitude_rate", value=1000.0)]
    node = PositionControllerNode(context=ctx, parameter_overrides=rates)
    d = Driver(ctx, node, (ODOM, REFERENCE), (ACCEL_CMD, DELTA_HAT, MRAC_TELEMETRY))
    try:
        odom = {k: odom_bytes(k, rng) for k in range(3)}
        ref = {k: ref_bytes(k, rng) for k in (0, 2)}
        d.send(REFERENCE, ref[2])  # early: waits for its tick
        d.send(ODOM, odom[0])
        d.spin_for(0.2)
        assert d.got[ACCEL_CMD.name] == []  # odom alone is not a tick
        d.send(REFERENCE, ref[0])
        d.spin_until(lambda: len(d.got[ACCEL_CMD.name]) == 1)
        d.send(ODOM, odom[1])  # not a position tick (decimation 2): ignored
        d.send(ODOM, odom[2])
        d.spin_until(lambda: len(d.got[MRAC_TELEMETRY.name]) == 2)
        core = make_position_controller(PositionControllerParams(), LockstepRates(position_rate=500.0))
        for i, k in enumerate((0, 2)):
            u = core.update(decoded_state(odom[k]), decoded_ref(ref[k])).copy()
            got = np.empty(3)
            codecs.decode_accel(d.got[ACCEL_CMD.name][i], got)
            assert np.array_equal(got, u)
            codecs.decode_vector3(d.got[DELTA_HAT.name][i], got)
            assert np.array_equal(got, core.telemetry().delta_hat)
        for topic in (ACCEL_CMD, DELTA_HAT, MRAC_TELEMETRY):
            assert stamps(d.got[topic.name]) == [SCHEDULE.stamp(0), SCHEDULE.stamp(2)]
        names, arrays = codecs.decode_joint_state(d.got[MRAC_TELEMETRY.name][1])
        assert dict(zip(names, arrays["position"]))["x_ref.X"] == core.telemetry().x_ref[0]
    finally:
        d.close()


def test_converter_waits_for_all_three_inputs_of_a_stamp(ctx):
    rng = np.random.default_rng(2)
    node = FlatnessConverterNode(context=ctx)
    d = Driver(ctx, node, (ACCEL_CMD, ODOM, REFERENCE), (ATTITUDE_CMD,))
    try:
        u = np.array([0.4, -0.3, 9.5])
        accel = codecs.Vector3Encoder(ACCEL_CMD.name, accel=True).encode(SCHEDULE.stamp(4), u)
        odom, ref = odom_bytes(4, rng), ref_bytes(4, rng)
        d.send(ACCEL_CMD, accel)
        d.send(REFERENCE, ref)
        d.spin_for(0.2)
        assert d.got[ATTITUDE_CMD.name] == []
        d.send(ODOM, odom)
        d.spin_until(lambda: len(d.got[ATTITUDE_CMD.name]) == 1)
        expected = FlatnessConverter(FlatnessParams()).convert(u, decoded_state(odom)[S.YAW], decoded_ref(ref)[S.REF_YAW])
        got = np.empty(4)
        codecs.decode_attitude_cmd(d.got[ATTITUDE_CMD.name][0], got)
        assert np.array_equal(got, expected) and stamps(d.got[ATTITUDE_CMD.name]) == [SCHEDULE.stamp(4)]
    finally:
        d.close()


def test_attitude_controller_holds_the_command_between_position_ticks(ctx):
    rng = np.random.default_rng(3)
    node = AttitudeControllerNode(context=ctx, parameter_overrides=[Parameter("position_rate", value=500.0)])
    d = Driver(ctx, node, (ODOM, ATTITUDE_CMD), (MOTOR_CMD, ATTITUDE_TELEMETRY))
    try:
        command = np.array([0.05, -0.02, 0.7, 0.65])
        enc = codecs.attitude_cmd_encoder()
        enc.values["position"][:] = command
        odom = {k: odom_bytes(k, rng) for k in range(2)}
        d.send(ODOM, odom[0])  # a position tick: waits for its attitude command
        d.spin_for(0.2)
        assert d.got[MOTOR_CMD.name] == []
        d.send(ATTITUDE_CMD, enc.encode(SCHEDULE.stamp(0)))
        d.spin_until(lambda: len(d.got[MOTOR_CMD.name]) == 1)
        d.send(ODOM, odom[1])  # between position ticks: computes at once with the held command
        d.spin_until(lambda: len(d.got[ATTITUDE_TELEMETRY.name]) == 2)
        params = AttitudeControllerParams()
        core, mixer = make_attitude_controller(params, LockstepRates()), MotorMixer(params.rotor)
        for i in range(2):
            mixer.mix(command[S.ATT_THRUST], core.update(decoded_state(odom[i]), command))
            speeds, thrusts = np.empty(4), np.empty(4)
            codecs.decode_motor_cmd(d.got[MOTOR_CMD.name][i], speeds, thrusts)
            assert np.array_equal(speeds, mixer.speeds) and np.array_equal(thrusts, mixer.thrusts)
        for topic in (MOTOR_CMD, ATTITUDE_TELEMETRY):
            assert stamps(d.got[topic.name]) == [SCHEDULE.stamp(0), SCHEDULE.stamp(1)]
    finally:
        d.close()


def test_trajectory_generator_publishes_one_position_tick_ahead(ctx):
    node = TrajectoryGeneratorNode(context=ctx, parameter_overrides=[Parameter("position_rate", value=500.0)])
    d = Driver(ctx, node, (ODOM, CLOCK), (REFERENCE,))
    try:
        odom = codecs.OdometryEncoder()
        d.send(CLOCK, codecs.ClockEncoder().encode(SCHEDULE.stamp(1000)))  # a /clock it does not read
        for k in range(4):
            d.send(ODOM, odom.encode(SCHEDULE.stamp(k), np.zeros(12)))
        d.spin_until(lambda: len(d.got[REFERENCE.name]) == 3)
        d.spin_for(0.1)
        # position ticks 0, 2, 4: tick 0 on odometry 0, tick 2 on odometry 1, tick 4 on odometry 3
        assert stamps(d.got[REFERENCE.name]) == [SCHEDULE.stamp(k) for k in (0, 2, 4)]
        traj = make_trajectory(TrajectoryParams())
        for k, data in zip((0, 2, 4), d.got[REFERENCE.name]):
            ref = np.empty(10)
            traj.sample(SCHEDULE.time(k), ref)
            through = ref.copy()
            through[S.REF_YAW] = decoded_ref(codecs.ReferenceEncoder().encode(0, ref))[S.REF_YAW]
            assert np.array_equal(decoded_ref(data), through)
        assert node.get_clock().now().nanoseconds == SCHEDULE.stamp(3)  # its clock follows its ticks
        assert node.get_parameter("use_sim_time").value  # on sim time, yet no subscription to /clock
        assert CLOCK.name not in {subscription.topic_name for subscription in node.subscriptions}
    finally:
        d.close()


class FakeGraph(Driver):
    """Stands in for the four control nodes around the simulator: handshake reports, motor commands."""

    def __init__(self, ctx, node) -> None:
        super().__init__(ctx, node, (MOTOR_CMD,), (CLOCK, ODOM, ACCEL_TRUE, SIM_PARAMS))
        self.status_pub = self.me.create_publisher(DiagnosticStatus, GRAPH_STATUS.name, rclpy_qos(HANDSHAKE_QOS))
        self.me.create_subscription(DiagnosticStatus, GRAPH_STATUS.name, self._on_status, rclpy_qos(HANDSHAKE_QOS))
        self.diagnostics = []
        self.me.create_subscription(DiagnosticArray, DIAGNOSTICS.name, self.diagnostics.append, rclpy_qos(GRAPH_QOS))
        self.phases = []

    def report(self, phase: str, values_of) -> None:
        for name in CONTROL_NODES:
            self.status_pub.publish(codecs.new_status(name, phase, values_of(name)))

    def _on_status(self, msg) -> None:
        if msg.name == "simulator":
            self.phases.append(msg.message)


def test_simulator_ticks_only_after_the_handshake_and_reports_every_count(ctx):
    sim_params = [Parameter("duration", value=0.004), Parameter("final_timeout", value=5.0)]
    node = SimulatorNode(context=ctx, parameter_overrides=sim_params)
    g = FakeGraph(ctx, node)
    try:
        g.spin_for(0.3)
        assert g.got[ODOM.name] == [] and hs.RUNNING not in g.phases  # nobody reported: no tick 0
        g.report(hs.READY, lambda name: {f"pub.{t.name}": "1" for t in GRAPH_TOPICS if t.publisher == name})
        g.spin_until(lambda: len(g.got[ODOM.name]) == 1)
        assert g.phases.count(hs.RUNNING) == 1
        plant = Simulator(SimulatorParams(duration=0.004), LockstepRates())
        speeds = np.array([1500.0, 1510.0, 1490.0, 1505.0])
        motor = codecs.motor_cmd_encoder()
        motor.values["velocity"][:] = speeds
        for k in range(4):
            assert stamps(g.got[ODOM.name]) == [SCHEDULE.stamp(j) for j in range(k + 1)]
            assert np.array_equal(decoded_state(g.got[ODOM.name][k]), plant.measured)
            g.send(MOTOR_CMD, motor.encode(SCHEDULE.stamp(k)))
            g.spin_until(lambda: len(g.got[ACCEL_TRUE.name]) == k + 1)
            plant.step(speeds)
            accel = np.empty(3)
            codecs.decode_accel(g.got[ACCEL_TRUE.name][k], accel)
            assert np.array_equal(accel, plant.accel_true) and codecs.stamp_of(g.got[ACCEL_TRUE.name][k]) == SCHEDULE.stamp(k)
        g.spin_until(lambda: hs.END in g.phases)
        assert len(g.got[ODOM.name]) == 4 and stamps(g.got[CLOCK.name]) == stamps(g.got[ODOM.name])
        assert node.get_clock().now().nanoseconds == SCHEDULE.stamp(3)
        g.report(hs.FINAL, lambda name: hs.final_values({t.name: 7 for t in GRAPH_TOPICS if t.publisher == name}, 4, 1e-4, 5e-5))
        g.spin_until(lambda: node.finished)
        g.spin_until(lambda: any(codecs.decode_run_status(m).status == "done" for m in g.diagnostics))
        run = codecs.decode_run_status(g.diagnostics[-1])
        assert run.status == "done" and run.ticks == 4 and node.exit_code == 0
        assert run.published["/clock"] == 4 and run.published["/quad/odom"] == 4 and run.published["/quad/accel_true"] == 4
        assert run.published["/quad/sim/params"] == len(g.got[SIM_PARAMS.name]) == 1
        assert run.published["/quad/motor_cmd"] == 7 and run.published["/diagnostics"] == len(g.diagnostics)
        assert {s.name for s in g.diagnostics[-1].status} == {"simulator", *CONTROL_NODES}
    finally:
        g.close()


def test_simulator_aborts_naming_the_input_it_waited_for(ctx):
    params = [Parameter("input_timeout", value=0.3), Parameter("final_timeout", value=0.2)]
    node = SimulatorNode(context=ctx, parameter_overrides=params)
    g = FakeGraph(ctx, node)
    try:
        g.report(hs.READY, lambda name: {f"pub.{t.name}": "1" for t in GRAPH_TOPICS if t.publisher == name})
        g.spin_until(lambda: len(g.got[ODOM.name]) == 1)
        motor = codecs.motor_cmd_encoder()
        motor.values["velocity"][:] = 1500.0
        g.send(MOTOR_CMD, motor.encode(SCHEDULE.stamp(0)))  # tick 0 answered, tick 1 never
        g.spin_until(lambda: node.finished)
        g.spin_until(lambda: g.diagnostics and codecs.decode_run_status(g.diagnostics[-1]).status == "aborted")
        run = codecs.decode_run_status(g.diagnostics[-1])
        assert "no /quad/motor_cmd for tick 1 (t = 0.001 s) within 0.3 s" in run.reason
        assert "no final counts from" in run.reason and run.published["/quad/motor_cmd"] == -1
        assert node.exit_code == 3 and run.ticks == 1
    finally:
        g.close()


@pytest.mark.parametrize("name,value,needle", [
    ("mode", "fuzzy", "baseline | case1 | case2 | indi | l1_se3 | pid | pid_nn | se3"),
    ("position_rate", 300.0, "attitude_rate (1000.0) divided by a whole number"),
    ("nn.hiden", 5, "one of the declared parameters"),
])
def test_a_bad_parameter_stops_the_node_naming_it(ctx, name, value, needle):
    with pytest.raises(ParameterError) as err:
        PositionControllerNode(context=ctx, parameter_overrides=[Parameter(name, value=value)])
    text = str(err.value)
    assert text.startswith("position_controller: parameter") and f"'{name}'" in text and needle in text


class EchoAttitude(LockstepNode):
    """A node of one's own in the attitude role: rotor speeds = the first four state entries, thrusts = k."""
    ROLE = ATTITUDE_CONTROLLER

    def __init__(self, **node_kwargs) -> None:
        super().__init__(**node_kwargs)
        self.seen = []

    def on_tick(self, k, t, inputs):
        self.seen.append((k, t, {name: v.copy() for name, v in inputs.items()}))
        return {MOTOR_CMD.name: np.concatenate([inputs[ODOM.name][:4], np.full(4, float(k))])}


def attitude_cmd_bytes(k, command):
    encoder = codecs.attitude_cmd_encoder()
    encoder.values["position"][:] = command
    return encoder.encode(SCHEDULE.stamp(k))


def test_a_lockstep_node_of_ones_own_gets_each_ticks_inputs_decoded_and_publishes_stamped_outputs(ctx):
    rng = np.random.default_rng(3)
    rates = [Parameter("position_rate", value=500.0), Parameter("attitude_rate", value=1000.0)]
    node = EchoAttitude(context=ctx, parameter_overrides=rates)
    d = Driver(ctx, node, (ODOM, ATTITUDE_CMD), (MOTOR_CMD, ATTITUDE_TELEMETRY))
    try:
        odom = {k: odom_bytes(k, rng) for k in range(3)}
        commands = {k: rng.normal(size=4) for k in (0, 2)}
        d.send(ODOM, odom[0])
        d.spin_for(0.2)
        assert node.seen == []  # a position tick needs its attitude command too
        d.send(ATTITUDE_CMD, attitude_cmd_bytes(0, commands[0]))
        d.send(ODOM, odom[1])  # between position ticks: the odometry alone
        d.send(ATTITUDE_CMD, attitude_cmd_bytes(2, commands[2]))
        d.send(ODOM, odom[2])
        d.spin_until(lambda: len(d.got[MOTOR_CMD.name]) == 3)
        assert [(k, t, sorted(inputs)) for k, t, inputs in node.seen] == [
            (0, 0.0, [ATTITUDE_CMD.name, ODOM.name]), (1, 0.001, [ODOM.name]), (2, 0.002, [ATTITUDE_CMD.name, ODOM.name])]
        for k, _, inputs in node.seen:
            assert np.array_equal(inputs[ODOM.name], decoded_state(odom[k]))
            if k in commands:
                assert np.array_equal(inputs[ATTITUDE_CMD.name], commands[k])
        assert stamps(d.got[MOTOR_CMD.name]) == [SCHEDULE.stamp(k) for k in range(3)]
        speeds, thrusts = np.empty(4), np.empty(4)
        codecs.decode_motor_cmd(d.got[MOTOR_CMD.name][2], speeds, thrusts)
        assert np.array_equal(speeds, decoded_state(odom[2])[:4]) and np.array_equal(thrusts, np.full(4, 2.0))
        assert d.got[ATTITUDE_TELEMETRY.name] == []  # advertised for the handshake, never published
        assert node.published() == {DIAGNOSTICS.name: 0, MOTOR_CMD.name: 3, ATTITUDE_TELEMETRY.name: 0,
                                    PARAMETER_EVENTS.name: 1}  # its parameters as it started
    finally:
        d.close()


class WrongOutput(LockstepNode):
    ROLE = POSITION_CONTROLLER

    def on_tick(self, k, t, inputs):
        return {MOTOR_CMD.name: np.zeros(8)}


def test_a_lockstep_node_refuses_a_role_it_cannot_take_and_an_output_not_of_its_role(ctx):
    class Simulator(LockstepNode):
        ROLE = SIMULATOR
    with pytest.raises(ValueError, match=re.escape("Simulator.ROLE = 'simulator': allowed position_controller | "
                                                   "flatness_converter | attitude_controller")):
        Simulator(context=ctx)
    rates = [Parameter("position_rate", value=500.0), Parameter("attitude_rate", value=1000.0)]
    node = WrongOutput(context=ctx, parameter_overrides=rates)
    rng = np.random.default_rng(4)
    d = Driver(ctx, node, (ODOM, REFERENCE), (ACCEL_CMD,))
    try:
        d.send(ODOM, odom_bytes(0, rng))
        d.send(REFERENCE, ref_bytes(0, rng))
        with pytest.raises(ValueError, match="returned /quad/motor_cmd: allowed /quad/accel_cmd, /quad/mrac/delta_hat$"):
            d.spin_until(lambda: False)
    finally:
        d.close()


# ---------------------------------------------------------------- live parameters
def parameter_request(kind, *params):
    from rcl_interfaces.srv import GetParameters, SetParameters
    if kind == "get":
        return GetParameters.Request(names=list(params))
    return SetParameters.Request(parameters=[Parameter(n, value=v).to_parameter_msg() for n, v in params])


def test_running_nodes_refuse_bad_or_read_only_changes_with_the_start_message_and_apply_a_good_one_at_the_next_tick(ctx):
    """/set_parameters from a plain rclpy client: a bad mode, a negative gain, a string for a float,
    NaN and a read-only parameter are refused with one line (the start-up message for a bad value);
    a good gain is accepted, reported by get_parameters and /parameter_events, and the next tick is
    computed with it, exactly as quad_mrac.controller_workspace.retune (the offline runner's) gives."""
    import math
    from rcl_interfaces.msg import ParameterEvent
    from rcl_interfaces.srv import GetParameters, SetParameters
    from quad_mrac.controller_workspace import retune
    rng = np.random.default_rng(7)
    node = PositionControllerNode(context=ctx, parameter_overrides=[Parameter("mode", value="pid")])
    sim = SimulatorNode(context=ctx)
    d = Driver(ctx, node, (ODOM, REFERENCE), (ACCEL_CMD,))
    d.executor.add_node(sim)
    events = []
    d.me.create_subscription(ParameterEvent, "/parameter_events", events.append, 100)
    try:
        def client(name, srv_type, service):
            c = d.me.create_client(srv_type, f"/{name}/{service}")
            d.spin_until(c.service_is_ready)
            return c

        def answer(c, request):
            future = c.call_async(request)
            d.spin_until(future.done)
            return future.result()

        pos_set = client("position_controller", SetParameters, "set_parameters")
        sim_set = client("simulator", SetParameters, "set_parameters")
        pos_get = client("position_controller", GetParameters, "get_parameters")
        refusals = {("mode", "fuzzy"): "parameter 'mode' = 'fuzzy' is invalid; allowed: baseline | case1",
                    ("pid.kp_z", -5.0): "parameter 'pid.kp_z' = -5.0 is invalid; allowed: float >= 0.0",
                    ("pid.kp_z", "abc"): "parameter 'pid.kp_z' = 'abc' is invalid; allowed: float >= 0.0",
                    ("reference_model.omega_n", math.nan): "parameter 'reference_model.omega_n' = nan is invalid",
                    ("mode", "case2"): "parameter 'mode' = 'case2' is read-only while the node runs"}
        for (name, value), words in refusals.items():
            (result,) = answer(pos_set, parameter_request("set", (name, value))).results
            assert not result.successful and result.reason.startswith("position_controller: " + words), result.reason
            assert "\n" not in result.reason
        for name, value in (("vehicle.mass", 1.0), ("duration", 10.0)):
            (result,) = answer(sim_set, parameter_request("set", (name, value))).results
            assert not result.successful and result.reason == (
                f"simulator: parameter '{name}' = {value!r} is read-only while the node runs "
                "(it is fixed at start: config file or --set)")
        got = answer(pos_get, parameter_request("get", "mode", "pid.kp_z")).values
        assert (got[0].string_value, got[1].double_value) == ("pid", 0.8)  # nothing refused was stored

        odom = {k: odom_bytes(k, rng) for k in range(2)}
        ref = {k: ref_bytes(k, rng) for k in range(2)}
        core = make_position_controller(PositionControllerParams(mode="pid"), LockstepRates())
        d.send(REFERENCE, ref[0])
        d.send(ODOM, odom[0])
        d.spin_until(lambda: len(d.got[ACCEL_CMD.name]) == 1)
        core.update(decoded_state(odom[0]), decoded_ref(ref[0]))
        (result,) = answer(pos_set, parameter_request("set", ("pid.kp_z", 2))).results  # an int for a float
        assert result.successful, result.reason
        got = answer(pos_get, parameter_request("get", "pid.kp_z")).values
        assert got[0].type == 3 and got[0].double_value == 2.0  # stored as the double it was validated as
        d.spin_until(lambda: any(e.node == "/position_controller" and e.changed_parameters for e in events))
        (change,) = [p for e in events if e.node == "/position_controller" for p in e.changed_parameters]
        assert (change.name, change.value.double_value) == ("pid.kp_z", 2.0)
        d.send(REFERENCE, ref[1])
        d.send(ODOM, odom[1])
        d.spin_until(lambda: len(d.got[ACCEL_CMD.name]) == 2)
        retune(core, PositionControllerParams(mode="pid", modes={**core.params.modes, "pid": dataclasses.replace(core.own, kp_z=2.0)}))
        assert core.own.kp_z == 2.0  # the mode's own parameters follow the change
        expected = core.update(decoded_state(odom[1]), decoded_ref(ref[1])).copy()
        unchanged = make_position_controller(PositionControllerParams(mode="pid"), LockstepRates())
        unchanged.update(decoded_state(odom[0]), decoded_ref(ref[0]))
        before = unchanged.update(decoded_state(odom[1]), decoded_ref(ref[1]))
        got = np.empty(3)
        codecs.decode_accel(d.got[ACCEL_CMD.name][1], got)
        assert np.array_equal(got, expected) and not np.array_equal(got, before)
    finally:
        d.executor.remove_node(sim)
        sim.destroy_node()
        d.close()


@dataclasses.dataclass
class ThrustGain:
    k: float = spec(1.0, minimum=0.0, unit="N", live=True)  # thrust per tick
    label: str = spec("a")  # fixed at start


class GainAttitude(LockstepNode):
    """A node of one's own whose thrusts are k times the tick index."""
    ROLE = ATTITUDE_CONTROLLER
    PARAMETERS = (ThrustGain,)

    def on_tick(self, k, t, inputs):
        (gain,) = self.params
        return {MOTOR_CMD.name: np.concatenate([np.zeros(4), np.full(4, gain.k * k)])}


def test_a_lockstep_node_of_ones_own_has_descriptors_refuses_bad_changes_and_applies_live_ones_at_the_next_tick(ctx):
    """The public API's node is checked as the graph's are: a bad or read-only change is refused with
    the start-up line; a live one (a client's, or its set_at: launch.py --set-at on an --external
    node) is what the next tick computes with."""
    rng = np.random.default_rng(5)
    overrides = [Parameter("position_rate", value=500.0), Parameter("attitude_rate", value=1000.0),
                 Parameter("set_at", value=["0.002 k=3.0"])]
    node = GainAttitude(context=ctx, parameter_overrides=overrides)
    d = Driver(ctx, node, (ODOM, ATTITUDE_CMD), (MOTOR_CMD,))
    try:
        k_desc, label_desc = node.describe_parameters(["k", "label"])
        assert not k_desc.read_only and label_desc.read_only and k_desc.description == "thrust per tick [N]"
        assert k_desc.floating_point_range[0].from_value == 0.0
        assert [r.reason for r in node.set_parameters([Parameter("k", value=-1.0), Parameter("label", value="b")])] == [
            f"{ATTITUDE_CONTROLLER}: parameter 'k' = -1.0 is invalid; allowed: float >= 0.0",
            f"{ATTITUDE_CONTROLLER}: parameter 'label' = 'b' is read-only while the node runs "
            "(it is fixed at start: config file or --set)"]
        d.send(ATTITUDE_CMD, attitude_cmd_bytes(0, rng.normal(size=4)))
        d.send(ODOM, odom_bytes(0, rng))
        d.spin_until(lambda: len(d.got[MOTOR_CMD.name]) == 1)
        assert node.set_parameters([Parameter("k", value=2.0)])[0].successful
        d.send(ODOM, odom_bytes(1, rng))  # tick 1: k = 2 (the client's); tick 2: k = 3 (set_at 0.002 s)
        d.send(ATTITUDE_CMD, attitude_cmd_bytes(2, rng.normal(size=4)))
        d.send(ODOM, odom_bytes(2, rng))
        d.spin_until(lambda: len(d.got[MOTOR_CMD.name]) == 3)
        thrusts = []
        for data in d.got[MOTOR_CMD.name]:
            speeds, thrust = np.empty(4), np.empty(4)
            codecs.decode_motor_cmd(data, speeds, thrust)
            thrusts.append(float(thrust[0]))
        assert thrusts == [0.0, 2.0, 6.0] and node.params == [ThrustGain(k=3.0)]
    finally:
        d.close()
