"""INDI with differential flatness (quad_mrac position_controllers/indi.py, attitude_controllers/indi.py)
against Tal and Karaman (IEEE TCST 2021): its filter and attitude error, the rejection of an
external force pulling the vehicle in hover that the paper claims (its rope test), and the law
through the graph, bit for bit as offline, with the accelerometer it reads in the bag."""
import math

import numpy as np
import pytest

from conftest import CONFIG, ROOT, flown_against_offline, refusal
from quad_msgs_py.jit import effect_kernel
from quad_msgs_py.kinematics import rotation_entries
from quad_mrac.attitude_controllers.indi import attitude_error
from quad_mrac.low_pass import butterworth, low_pass
from quad_offline.closed_loop import ClosedLoop
from quad_run.run_config import load_run_config
from quad_sim.plant_effect_template import PlantEffect

INDI = ["position_controller.mode=indi", "attitude_controller.mode=indi", "simulator.imu.publish=true"]


def test_the_filter_passes_a_constant_and_halves_the_power_at_its_cutoff():
    """H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2): H(1) = 1, and with the cut-off
    prewarped |H(e^{j 2 pi f_c / f_s})| = 1 / sqrt(2) exactly, the Butterworth's -3 dB."""
    for cutoff, rate in ((20.0, 1000.0), (5.0, 100.0), (200.0, 1000.0)):
        b0, b1, b2, a1, a2 = butterworth(cutoff, rate)
        z = np.exp(-1j * 2 * math.pi * cutoff / rate)
        assert (b0 + b1 + b2) / (1 + a1 + a2) == pytest.approx(1.0, abs=1e-13)
        assert abs((b0 + b1 * z + b2 * z * z) / (1 + a1 * z + a2 * z * z)) == pytest.approx(2 ** -0.5, abs=1e-12)


def test_the_filter_starts_at_rest_at_its_first_input_and_follows_a_step_as_a_butterworth():
    """A channel that starts at x_0 stays at x_0; its response to a step matches scipy's lfilter of
    the same coefficients (from rest at zero) to rounding."""
    from scipy.signal import lfilter
    c, memory, y = butterworth(20.0, 1000.0), np.zeros((2, 2)), np.zeros(2)
    low_pass(np.array([3.0, -1.5]), c, memory, True, y)
    for _ in range(50):
        low_pass(np.array([3.0, -1.5]), c, memory, False, y)
        np.testing.assert_allclose(y, [3.0, -1.5], rtol=1e-13)
    step, out, memory = np.r_[0.0, np.ones(199)], [], np.zeros((1, 2))
    for k, x in enumerate(step):
        low_pass(np.array([x]), c, memory, k == 0, y[:1])
        out.append(y[0])
    np.testing.assert_allclose(out, lfilter(c[:3], [1.0, *c[3:]], step), atol=1e-14)


def test_the_attitude_error_is_the_rotation_from_the_attitude_to_the_command_as_angle_times_axis():
    """(27): about one axis the angle itself (not its sine, as SE(3)'s e_R); for random pairs the
    rotation vector of R^T R_d (scipy, R of eq (2) as intrinsic z-y'-x''), the shorter way round."""
    from scipy.spatial.transform import Rotation
    out = np.empty(3)
    attitude_error(0.0, 0.0, 0.0, 2.5, 0.0, 0.0, out)
    np.testing.assert_allclose(out, [2.5, 0.0, 0.0], atol=1e-15)
    attitude_error(0.0, 0.0, 3.0, 0.0, 0.0, -3.0, out)  # 6 rad one way is 2 pi - 6 the other
    np.testing.assert_allclose(out, [0.0, 0.0, 2 * math.pi - 6.0], atol=1e-14)
    rng = np.random.default_rng(11)
    for _ in range(50):
        (roll, pitch, yaw), desired = rng.uniform(-1.4, 1.4, 3), rng.uniform(-1.4, 1.4, 3)
        r = Rotation.from_euler("ZYX", [yaw, pitch, roll])
        d = Rotation.from_euler("ZYX", desired[::-1])
        attitude_error(roll, pitch, yaw, *desired, out)
        np.testing.assert_allclose(out, (r.inv() * d).as_rotvec(), atol=1e-13)


ROPE_FORCE, ROPE_START = (0.01, 0.0, 0.0), 2.0  # [N] world, [s]: about 3 % of the vehicle's weight


@effect_kernel
def rope(t, state, c, wrench):
    """A constant world-frame pull c[0:3] from t = c[3] on, at the CoG, in the body frame."""
    on = 1.0 if t >= c[3] else 0.0
    e = rotation_entries(state[3], state[4], state[5])
    for i in range(3):
        wrench[i] = on * (e[i] * c[0] + e[3 + i] * c[1] + e[6 + i] * c[2])
        wrench[3 + i] = 0.0


class Rope(PlantEffect):
    """The instrument of this test: a rope pulling the hovering vehicle, as the paper's flight test."""
    effect = "test_rope"

    def build(self):
        return rope, np.array([*ROPE_FORCE, ROPE_START])


HOVER = ["trajectory_generator.kind=hover", "trajectory_generator.hover_position=[1.0, 0.0, 1.1]",
         "simulator.effect=test_rope", "simulator.duration=10", "simulator.imu.publish=true"]


def settled_offset(law: str) -> tuple[np.ndarray, object]:
    cfg = load_run_config(CONFIG, HOVER + [f"position_controller.mode={law}", f"attitude_controller.mode={law}"])
    result = ClosedLoop(cfg).run()
    assert result.status == "done", result.reason
    s = result.series
    window = s.t >= 8.0  # 6 s after the pull starts
    return np.mean(s.state_true[window, :3] - s.reference[window, :3], axis=0), cfg


def test_indi_holds_the_hover_against_a_rope_and_its_mass_error_where_se3_gives_way():
    """Tal and Karaman: INDI tracks despite external forces, with no model of them (their rope pull
    in hover). On the article's plant (true mass twice m_bar) with a 0.01 N pull along X from 2 s:
    SE(3)'s PD settles m_bar k_x e_x = F_x downwind (within 10 %; its attitude loop holds the tilt
    short) and sags g (m / m_bar - 1) / k_z; INDI, whose increment measures both, settles within
    1 % of SE(3)'s offset on X and 0.1 mm on Z."""
    se3, cfg = settled_offset("se3")
    own, m_bar, g = cfg.position_controller.modes["se3"], cfg.position_controller.nominal_mass, cfg.simulator.vehicle.gravity
    assert se3[0] == pytest.approx(ROPE_FORCE[0] / (m_bar * own.kp[0]), rel=0.1)
    mass = cfg.simulator.vehicle.mass * cfg.simulator.scenario.initial_mass_scale
    assert -se3[2] == pytest.approx(g * (mass / m_bar - 1.0) / own.kp[2], rel=0.01)
    indi, _ = settled_offset("indi")
    assert abs(indi[0]) < 0.01 * se3[0] and abs(indi[1]) < 1e-4 and abs(indi[2]) < 1e-4, indi


def test_on_the_eight_indi_tracks_r_an_order_of_magnitude_closer_than_se3():
    """The calm eight (paper_T10.yaml, after the 5 s take-off): the incremental law's position RMS
    against r, beside SE(3)'s, which sags by its mass error."""
    rms = {}
    for law in ("se3", "indi"):
        cfg = load_run_config(CONFIG, [f"position_controller.mode={law}", f"attitude_controller.mode={law}",
                                       "simulator.imu.publish=true"])
        s = ClosedLoop(cfg).run().series
        after = s.t >= 5.0
        rms[law] = float(np.sqrt(np.mean(np.sum((s.state_true[after, :3] - s.reference[after, :3]) ** 2, axis=1))))
    assert rms["indi"] < 0.1 * rms["se3"], rms


def test_a_mode_that_measures_is_refused_in_one_line_without_the_sensors_it_reads(tmp_path):
    assert refusal(tmp_path / "bad", "--set", "position_controller.mode=indi") == (2, [
        "simulate.py: position_controller.mode 'indi' reads /quad/imu, /quad/rotor_speeds, which the simulator "
        "publishes only with simulator.imu.publish: true"])


@pytest.mark.parametrize("given,line", [
    (["--set", "position_controller.indi.kp=[6.5, .nan, 15.0]"],
     "position_controller: parameter 'indi.kp' = [6.5, nan, 15.0] is invalid; allowed: tuple > 0.0 of length 3"),
    (["--set", "attitude_controller.indi.k_xi=[175.0, -1.0, 82.0]"],
     "attitude_controller: parameter 'indi.k_xi' = (175.0, -1.0, 82.0) is invalid; allowed: tuple > 0.0 of length 3"),
    (["--set-at", "1.0", "position_controller.indi.ka=[0.0, 0.0, -0.5]"],
     "position_controller: parameter 'indi.ka' = (0.0, 0.0, -0.5) is invalid; allowed: tuple >= 0.0 of length 3"),
    (["--set", "attitude_controller.indi.cutoff=600"],
     "attitude_controller: parameter 'indi.cutoff' = 600.0 is invalid; allowed: < attitude_rate / 2 = 500.0 Hz"),
], ids=["nan-at-start", "negative-at-start", "negative-live", "cutoff-over-nyquist"])
def test_a_bad_indi_gain_is_refused_in_one_line_at_start_and_as_a_live_change(tmp_path, given, line):
    assert refusal(tmp_path / "bad", *(a for s in INDI for a in ("--set", s)), *given) == (2, [f"simulate.py: {line}"])


GRAPH_CASES = [  # (preset, layout, early event, live change)
    ("rotor_70", "composed", ["simulator.rotors.change_time=0.1"], "attitude_controller.indi.k_xi=[150, 150, 80]"),
    ("wind_steady", "processes", [], "position_controller.indi.kp=[5.0, 5.0, 12.0]"),
]


@pytest.mark.slow
@pytest.mark.parametrize("preset,layout,early,change", GRAPH_CASES, ids=[f"{c[0]}-{c[1]}" for c in GRAPH_CASES])
def test_indi_flies_presets_through_the_graph_as_offline_bit_for_bit_and_its_bag_holds_the_imu(
        tmp_path, preset, layout, early, change):
    """And the bag's /quad/imu, read by an independent reader (rosbags) from its own schema: one
    message a tick in `base_link`, no orientation (REP-145), a specific force of +g while the
    vehicle rests on the ground plane, and in the air R^T (a + g e3) of the tick before: its true
    mean acceleration a (/quad/accel_true) and its true attitude at the tick's end (/quad/sim/odom_true)."""
    m = flown_against_offline(tmp_path / "run", preset, [*INDI, *early], change, layout)
    assert (m["position_mode"], m["attitude_mode"]) == ("indi", "indi")

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    from scipy.spatial.transform import Rotation
    cfg = load_run_config([CONFIG, ROOT / "config" / "scenarios" / f"{preset}.yaml"])
    got: dict[str, dict[int, object]] = {"/quad/imu": {}, "/quad/rotor_speeds": {}, "/quad/sim/params": {},
                                         "/quad/sim/odom_true": {}, "/quad/accel_true": {}}
    with AnyReader([tmp_path / "run" / "bag"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        wanted = [c for c in reader.connections if c.topic in got]
        for connection, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, connection.msgtype)
            got[connection.topic][msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = msg
    imu, speeds = got["/quad/imu"], got["/quad/rotor_speeds"]
    assert len(imu) == len(speeds) == 400 and sorted(imu) == sorted(speeds)
    first = imu[min(imu)]
    assert first.header.frame_id == "base_link" and first.orientation_covariance[0] == -1.0
    mass = got["/quad/sim/params"][0].position[0]  # the true mass at t = 0 (no mass event in these presets)
    b, g, tick = cfg.simulator.vehicle.rotor.thrust_coefficient, cfg.simulator.vehicle.gravity, 10**6
    height = {stamp: odom.pose.pose.position.z for stamp, odom in got["/quad/sim/odom_true"].items()}
    per_mass = {stamp: b * np.sum(np.square(speeds[stamp].velocity)) / mass for stamp in speeds}  # thrust / m
    resting = [s for s in sorted(imu)[1:] if height[s - tick] == height[s] == 0.0 and per_mass[s] < 0.9 * g]
    flying = [s for s in sorted(imu)[1:] if height[s - tick] > 0.0 and height[s] > 0.0]
    assert len(resting) > 10 and len(flying) > 100, (len(resting), len(flying))
    for stamp in resting:  # the ground carries the rest of the weight
        assert imu[stamp].linear_acceleration.z == pytest.approx(g, abs=1e-9)
    for stamp in flying:
        q = got["/quad/sim/odom_true"][stamp].pose.pose.orientation
        a = got["/quad/accel_true"][stamp - tick].accel.linear
        expected = Rotation.from_quat([q.x, q.y, q.z, q.w]).inv().apply([a.x, a.y, a.z + g])
        f = imu[stamp].linear_acceleration
        np.testing.assert_allclose([f.x, f.y, f.z], expected, atol=1e-9)
