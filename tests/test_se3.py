"""The SE(3) geometric controller (quad_mrac position_controllers/se3.py, attitude_controllers/se3.py)
against Lee, Leok and McClamroch (CDC 2010): its attitude error, the convergence from a large
attitude error it claims, and, on the article's plant, the altitude sag of a law that knows only
the nominal mass; both SE(3) laws (plain and with L1) through the graph, bit for bit as offline."""
import math

import numpy as np
import pytest

from conftest import CONFIG, flown_against_offline, refusal
from quad_msgs_py import state as S
from quad_msgs_py.vehicle_params import VehicleParams
from quad_mrac.attitude_controller_template import AttitudeControllerParams
from quad_mrac.attitude_controllers import make_attitude_controller
from quad_mrac.attitude_controllers.se3 import attitude_error
from quad_msgs_py.rates import LockstepRates
from quad_offline.closed_loop import ClosedLoop
from quad_run.run_config import load_run_config
from quad_sim.dynamics import ENV_SIZE, EULER, SCRATCH_ROWS, integrate, plant_constants

SE3 = ["position_controller.mode=se3", "attitude_controller.mode=se3"]


def test_the_attitude_error_of_a_rotation_about_one_axis_is_the_sine_of_its_angle_on_that_axis():
    """R = Rx(a) against R_d = I: R_d^T R - R^T R_d = 2 sin(a) [e1]_x, so e_R = (sin a, 0, 0)."""
    out = np.empty(3)
    for angle in (0.3, 2.5, -1.0):
        attitude_error(angle, 0.0, 0.0, 0.0, 0.0, 0.0, out)
        np.testing.assert_allclose(out, [math.sin(angle), 0.0, 0.0], atol=1e-15)
        attitude_error(0.0, 0.0, 0.4 + angle, 0.0, 0.0, 0.4, out)  # about the vertical, from any heading
        np.testing.assert_allclose(out, [0.0, 0.0, math.sin(angle)], atol=1e-15)
    attitude_error(0.2, -0.1, 0.7, 0.2, -0.1, 0.7, out)
    assert not out.any()


def test_the_attitude_error_is_half_the_vee_of_rd_t_r_minus_its_transpose_for_any_two_attitudes():
    """Against matrices built independently (scipy's intrinsic z-y'-x'' Euler angles: R of eq (2)),
    on random pairs that do not commute."""
    from scipy.spatial.transform import Rotation
    rng, out = np.random.default_rng(7), np.empty(3)
    for _ in range(50):
        (roll, pitch, yaw), desired = rng.uniform(-1.4, 1.4, 3), rng.uniform(-1.4, 1.4, 3)
        r = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        d = Rotation.from_euler("ZYX", desired[::-1]).as_matrix()
        skew = d.T @ r - r.T @ d
        attitude_error(roll, pitch, yaw, *desired, out)
        np.testing.assert_allclose(out, 0.5 * np.array([skew[2, 1], skew[0, 2], skew[1, 0]]), atol=1e-14)


def psi(state: np.ndarray) -> float:
    """Lee's attitude error function Psi = tr(I - R_d^T R) / 2 against R_d = I: 1 - cos of the
    rotation angle, from the Euler angles of ``state``."""
    roll, pitch, yaw = state[S.EULER]
    trace = (math.cos(pitch) * math.cos(yaw) + math.sin(roll) * math.sin(pitch) * math.sin(yaw)
             + math.cos(roll) * math.cos(yaw) + math.cos(roll) * math.cos(pitch))
    return 0.5 * (3.0 - trace)


def test_from_148_degrees_of_attitude_error_the_attitude_converges_exponentially():
    """Lee et al., the attitude controlled flight mode: for Psi(0) < 2 (less than 180 deg) the
    attitude error converges exponentially. On the Mambo's rigid body of eqs (3)-(4) (its restoring
    and drag torques included, which the law does not model), with the inertia known, from
    (roll, pitch, yaw) = (2.5, 0.3, -0.4) rad at rest, 148 deg from the command: |e_R| (the sine of the angle left) falls by more than 100 every 0.25 s
    once the vehicle has turned back (from 0.5 s on)."""
    vehicle = VehicleParams()
    params = AttitudeControllerParams(mode="se3", nominal_inertia=vehicle.inertia)
    controller = make_attitude_controller(params, LockstepRates(1000.0, 1000.0))
    state, command = np.zeros(S.SIZE), np.zeros(S.ATT_SIZE)
    state[S.ROLL], state[S.PITCH], state[S.YAW] = 2.5, 0.3, -0.4
    assert psi(state) > 1.7
    constants, env, scratch = plant_constants(vehicle), np.zeros(ENV_SIZE), np.zeros((SCRATCH_ROWS, S.SIZE))
    inertia, accel, e_r, errors = np.array(vehicle.inertia), np.zeros(3), np.zeros(3), []
    for k in range(1, 1501):
        torque = controller.update(state, command)
        integrate(EULER, state, 0.0, torque, 0.0, vehicle.mass, inertia, constants, env, 1e-3, 1, scratch, accel)
        if k >= 500 and k % 250 == 0:
            attitude_error(*state[S.EULER], 0.0, 0.0, 0.0, e_r)
            errors.append(float(np.linalg.norm(e_r)))
    assert errors[0] < 0.01 and all(later < 0.01 * earlier for earlier, later in zip(errors, errors[1:])), errors


@pytest.fixture(scope="module")
def se3_eight():
    cfg = load_run_config(CONFIG, SE3)
    result = ClosedLoop(cfg).run()
    return cfg, result


def window(series, lo: float, hi: float) -> np.ndarray:
    return (series.t >= lo) & (series.t < hi)


def test_on_the_articles_plant_the_se3_law_settles_below_the_reference_by_its_mass_error(se3_eight):
    """With the nominal mass only, m_bar u_z = m g settles e_z = -g (m / m_bar - 1) / k_z: 0.916 m
    at 1.2 m (until 35 s), 0.654 m at m after the mass step (m_bar = m / 2)."""
    cfg, result = se3_eight
    s, g, kz = result.series, cfg.simulator.vehicle.gravity, cfg.position_controller.modes["se3"].kp[2]
    assert result.status == "done"
    for (lo, hi), scale in (((30.0, 35.0), 1.2), ((60.0, 65.0), 1.0)):
        ratio = scale * cfg.simulator.vehicle.mass / cfg.position_controller.nominal_mass
        sag = np.mean(s.reference[window(s, lo, hi), 2] - s.state_true[window(s, lo, hi), S.Z])
        assert sag == pytest.approx(g * (ratio - 1.0) / kz, rel=0.01)


@pytest.mark.parametrize("given,line", [
    (["--set", "position_controller.se3.kp=[6.5, .nan, 15.0]"],
     "position_controller: parameter 'se3.kp' = [6.5, nan, 15.0] is invalid; allowed: tuple > 0.0 of length 3"),
    (["--set", "attitude_controller.se3.kr=-1"], "attitude_controller: parameter 'se3.kr' = -1.0 is invalid; allowed: float > 0.0"),
    (["--set-at", "1.0", "attitude_controller.se3.kw=-3"],
     "attitude_controller: parameter 'se3.kw' = -3.0 is invalid; allowed: float > 0.0"),
], ids=["nan-at-start", "negative-at-start", "negative-live"])
def test_a_bad_se3_gain_is_refused_in_one_line_at_start_and_as_a_live_change(tmp_path, given, line):
    assert refusal(tmp_path / "bad", *(a for s in SE3 for a in ("--set", s)), *given) == (2, [f"simulate.py: {line}"])


GRAPH_CASES = [  # (law, preset, layout, early event, live change)
    ("se3", "gust", "composed", ["simulator.wind.gust_start=0.05", "simulator.wind.gust_duration=0.2"],
     "attitude_controller.se3.kr=400"),
    ("se3", "rotor_70", "composed", ["simulator.rotors.change_time=0.1"], "attitude_controller.se3.kr=400"),
    ("l1_se3", "wind_steady", "composed", ["position_controller.l1_se3.l1.engage_time=0.05",
                                           "attitude_controller.l1_se3.l1.engage_time=0.05"],
     "position_controller.l1_se3.l1.cutoff=20"),
    ("l1_se3", "rotor_70", "processes", ["simulator.rotors.change_time=0.1"], "attitude_controller.l1_se3.l1.a_s=5"),
]


@pytest.mark.slow
@pytest.mark.parametrize("law,preset,layout,early,change", GRAPH_CASES, ids=[f"{c[0]}-{c[1]}-{c[2]}" for c in GRAPH_CASES])
def test_the_comparators_fly_presets_through_the_graph_as_offline_bit_for_bit_with_a_live_gain_change(
        tmp_path, law, preset, layout, early, change):
    m = flown_against_offline(tmp_path / "run", preset, [f"position_controller.mode={law}",
                                                         f"attitude_controller.mode={law}", *early], change, layout)
    assert (m["position_mode"], m["attitude_mode"]) == (law, law)
