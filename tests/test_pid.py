"""ParrotMinidroneHover PIDs in ENU/FLU: position/altitude signs, saturation, round trip through (7);
attitude torque signs, integrator leak and clamp, yaw wrap."""
import math

import numpy as np
import pytest

from quad_msgs_py.rates import LockstepRates
from quad_mrac.attitude_controller_template import AttitudeControllerParams
from quad_mrac.attitude_controllers.pid import AttitudePidParams, PidAttitudeController
from quad_mrac.flatness import FlatnessConverter, FlatnessParams
from quad_mrac.position_controller_template import PositionControllerParams
from quad_mrac.position_controllers.pid import PidPositionController
from quad_msgs_py import state as S

P = PositionControllerParams(mode="pid")
KP, KD, KPZ, KDZ, WEIGHT = 0.24, 0.1, 0.8, 0.3, 0.063 * 9.81


def hover_state(yaw=0.0, position=(0.0, 0.0, 1.0), body_velocity=(0.0, 0.0, 0.0), roll=0.0, pitch=0.0):
    x = np.zeros(S.SIZE)
    x[S.POSITION] = position
    x[S.EULER] = roll, pitch, yaw
    x[S.BODY_VELOCITY] = body_velocity
    return x


def reference(position, yaw_d=0.5):
    r = np.zeros(S.REF_SIZE)
    r[S.REF_POSITION] = position
    r[S.REF_YAW] = yaw_d
    return r


@pytest.mark.parametrize("yaw", [0.0, math.pi / 4, 2.0, -2.5])
def test_target_ahead_pitches_nose_down_and_target_left_rolls_right_side_up(yaw):
    pid = PidPositionController(P, LockstepRates())
    d = 0.5
    ahead = (d * math.cos(yaw), d * math.sin(yaw), 1.0)
    pid.update(hover_state(yaw), reference(ahead))
    assert pid.ws["attitude"][S.ATT_PITCH] == pytest.approx(KP * d)
    assert pid.ws["attitude"][S.ATT_ROLL] == pytest.approx(0.0, abs=1e-15)
    left = (-d * math.sin(yaw), d * math.cos(yaw), 1.0)
    pid.update(hover_state(yaw), reference(left))
    assert pid.ws["attitude"][S.ATT_ROLL] == pytest.approx(-KP * d)
    assert pid.ws["attitude"][S.ATT_PITCH] == pytest.approx(0.0, abs=1e-15)
    assert pid.ws["attitude"][S.ATT_YAW] == 0.5


def test_u_points_toward_the_target_in_the_world_for_any_yaw():
    pid = PidPositionController(P, LockstepRates())
    rng = np.random.default_rng(3)
    for _ in range(200):
        yaw, bearing, dist = rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi), rng.uniform(0.05, 0.6)
        d = np.array([math.cos(bearing), math.sin(bearing)])
        u = pid.update(hover_state(yaw, (0.3, -0.2, 1.0)), reference((0.3 + dist * d[0], -0.2 + dist * d[1], 1.0)))
        h = u[:2] / np.linalg.norm(u[:2])
        assert h @ d > 0.995  # same direction up to the small-angle coupling of roll and pitch
        assert np.linalg.norm(u[:2]) == pytest.approx(math.tan(KP * dist) * u[2], rel=0.02)


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, -1.0])
def test_velocity_along_the_heading_is_damped(yaw):
    pid = PidPositionController(P, LockstepRates())
    pid.update(hover_state(yaw, body_velocity=(0.8, 0.0, 0.0)), reference((0.0, 0.0, 1.0)))
    assert pid.ws["attitude"][S.ATT_PITCH] == pytest.approx(-KD * 0.8)
    np.testing.assert_allclose(pid.ws["velocity"], [0.8 * math.cos(yaw), 0.8 * math.sin(yaw), 0.0], atol=1e-15)
    pid.update(hover_state(yaw, body_velocity=(0.0, 0.8, 0.0)), reference((0.0, 0.0, 1.0)))
    assert pid.ws["attitude"][S.ATT_ROLL] == pytest.approx(KD * 0.8)  # drifting left -> roll right side down


def test_altitude_loop_signs_and_hand_values():
    pid = PidPositionController(P, LockstepRates())
    u = pid.update(hover_state(position=(0.0, 0.0, 0.9)), reference((0.0, 0.0, 1.0)))
    assert pid.ws["attitude"][S.ATT_THRUST] == pytest.approx(KPZ * 0.1 + WEIGHT)
    np.testing.assert_allclose(u, [0.0, 0.0, (KPZ * 0.1 + WEIGHT) / P.nominal_mass], atol=1e-12)
    pid.update(hover_state(position=(0.0, 0.0, 1.2)), reference((0.0, 0.0, 1.0)))
    assert pid.ws["attitude"][S.ATT_THRUST] == pytest.approx(WEIGHT - KPZ * 0.2)
    # climbing at 0.5 m/s, measured through R V^b of a pitched vehicle
    pitch = 0.3
    body = (-0.5 * math.sin(pitch), 0.0, 0.5 * math.cos(pitch))  # world velocity (0, 0, 0.5)
    pid.update(hover_state(pitch=pitch, body_velocity=body), reference((0.0, 0.0, 1.0)))
    assert pid.ws["attitude"][S.ATT_THRUST] == pytest.approx(WEIGHT - KDZ * 0.5)


def test_saturations():
    pid = PidPositionController(P, LockstepRates())
    pid.update(hover_state(0.7), reference((10.0 * math.cos(0.7), 10.0 * math.sin(0.7), 1.0)))
    assert pid.ws["attitude"][S.ATT_PITCH] == pytest.approx(KP * 3.0)  # error saturated at 3 m
    pid.update(hover_state(), reference((0.0, 0.0, 10.0)))
    assert pid.ws["attitude"][S.ATT_THRUST] == 1.20204
    u = pid.update(hover_state(), reference((0.0, 0.0, -10.0)))
    assert pid.ws["attitude"][S.ATT_THRUST] == 0.0
    np.testing.assert_array_equal(u, 0.0)


@pytest.mark.parametrize("gravity_ff", [False, True])
def test_converter_gives_back_the_pid_attitude_command(gravity_ff):
    pid = PidPositionController(PositionControllerParams(mode="pid", gravity_feedforward=gravity_ff), LockstepRates())
    conv = FlatnessConverter(FlatnessParams(nominal_mass=P.nominal_mass, gravity_feedforward=gravity_ff))
    rng = np.random.default_rng(5)
    for _ in range(200):
        yaw = rng.uniform(-math.pi, math.pi)
        # altitude error and climb rate small enough that T stays above the converter's floor
        x = hover_state(yaw, rng.uniform(-1, 1, 3) * [1, 1, 0.1] + [0, 0, 1], rng.uniform(-0.5, 0.5, 3),
                        rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))
        r = reference(rng.uniform(-1, 1, 3) * [1, 1, 0.1] + [0, 0, 1], rng.uniform(-1, 1))
        u = pid.update(x, r).copy()
        if gravity_ff:
            assert u[2] == pytest.approx(pid.ws["attitude"][S.ATT_THRUST] / P.nominal_mass
                                         * math.cos(pid.ws["attitude"][0]) * math.cos(pid.ws["attitude"][1]) - 9.81)
        np.testing.assert_allclose(conv.convert(u, yaw, r[S.REF_YAW]), pid.ws["attitude"], rtol=0, atol=1e-12)


def test_a_pid_thrust_below_the_converter_floor_becomes_the_upright_floor_thrust():
    pid = PidPositionController(P, LockstepRates())
    u = pid.update(hover_state(position=(0.0, 0.0, 1.75)), reference((0.0, 0.0, 1.0)))
    assert 0.0 < pid.ws["attitude"][S.ATT_THRUST] < P.nominal_mass * FlatnessParams().min_vertical_accel
    att = FlatnessConverter(FlatnessParams(nominal_mass=P.nominal_mass)).convert(u, 0.0, 0.5)
    np.testing.assert_allclose(att, [0.0, 0.0, 0.5, P.nominal_mass * FlatnessParams().min_vertical_accel])


def test_pid_law_is_a_pure_function_of_its_inputs():
    pid = PidPositionController(P, LockstepRates())
    x, r = hover_state(0.4, (0.1, 0.2, 0.8), (0.3, -0.1, 0.2)), reference((0.5, -0.5, 1.1))
    first = pid.update(x, r).copy()
    pid.update(hover_state(), reference((3.0, 3.0, 3.0)))
    np.testing.assert_array_equal(pid.update(x, r), first)
    assert pid.update(x, r) is pid.update(x, r)


# --- attitude ----------------------------------------------------------------------------------

AP = AttitudePidParams()


def attitude_pid(**pid):
    return PidAttitudeController(AttitudeControllerParams(mode="pid", modes={"pid": AttitudePidParams(**pid)}), LockstepRates())


def test_torque_sign_and_value_per_axis():
    ctrl = attitude_pid()
    x = np.zeros(S.SIZE)
    np.testing.assert_allclose(ctrl.update(x, np.array([0.1, -0.2, 0.3, 0.6])),
                               [AP.kp_roll * 0.1, -AP.kp_pitch * 0.2, AP.kp_yaw * 0.3], atol=1e-18)
    ctrl = attitude_pid()
    x[S.BODY_RATES] = 1.0, -2.0, 0.5
    np.testing.assert_allclose(ctrl.update(x, np.zeros(4)),
                               [-AP.kd_roll * 1.0, AP.kd_pitch * 2.0, -AP.kd_yaw * 0.5], atol=1e-18)
    assert ctrl.telemetry().torque is ctrl.ws["out"]


def test_integrator_is_forward_euler_with_leak():
    leak, n, e = 0.5, 400, 0.05
    ctrl = attitude_pid(integrator_leak=leak)
    command = np.array([e, -e, 0.2, 0.6])
    for _ in range(n):
        tau = ctrl.update(np.zeros(S.SIZE), command)
    s = e / leak * (1.0 - (1.0 - ctrl.dt * leak) ** (n - 1))  # output uses the state before the update
    assert tau[0] == pytest.approx(AP.kp_roll * e + AP.ki_roll * s, rel=1e-12)
    assert tau[1] == pytest.approx(-(AP.kp_pitch * e + AP.ki_pitch * s), rel=1e-12)
    assert tau[2] == pytest.approx(AP.kp_yaw * 0.2, rel=1e-12)  # yaw: no integral action
    before = ctrl.ws["integral"][0]
    ctrl.update(np.zeros(S.SIZE), np.array([0.0, 0.0, 0.0, 0.6]))
    assert ctrl.ws["integral"][0] == pytest.approx(before * (1.0 - ctrl.dt * leak), rel=1e-12)


def test_integrator_clamps_at_the_limit():
    ctrl = attitude_pid(integrator_limit=0.01)
    for _ in range(2000):
        tau = ctrl.update(np.zeros(S.SIZE), np.array([0.5, -0.5, 0.0, 0.6]))
    np.testing.assert_allclose(ctrl.ws["integral"][:2], [0.01, -0.01], rtol=0, atol=0)
    assert tau[0] == pytest.approx(AP.kp_roll * 0.5 + AP.ki_roll * 0.01)


@pytest.mark.parametrize("yaw,yaw_d,error", [(-3.0, 3.0, 6.0 - 2 * math.pi), (3.0, -3.0, 2 * math.pi - 6.0),
                                             (0.2, 0.5, 0.3), (-math.pi + 0.1, math.pi - 0.1, -0.2)])
def test_yaw_error_takes_the_short_way(yaw, yaw_d, error):
    x = np.zeros(S.SIZE)
    x[S.YAW] = yaw
    tau = attitude_pid().update(x, np.array([0.0, 0.0, yaw_d, 0.6]))
    assert tau[2] == pytest.approx(AP.kp_yaw * error)
