"""Flight after the loss of a rotor (quad_mrac.rotor_loss, attitude mode `relaxed_hover`): the pair
that flies, the detector's missing share, the reduced-attitude model of Mueller and D'Andrea and its
LQR against hand derivations, the outer loop's limits; the detection on the presets (the loss found,
no false alarm), the pair's thrust and the position after the loss, and the mode through the graph,
bit for bit as offline, with its parameters refused in one line."""
import math

import numpy as np
import pytest

from conftest import CONFIG, ROOT, flown_against_offline, refusal
from quad_msgs_py.rotor import ROTOR_POSITIONS
from quad_msgs_py.vehicle_params import RotorParams
from quad_msgs_py.rotor import thrust_limits
from quad_msgs_py.kinematics import rotation_entries
from quad_msgs_py.rates import LockstepRates
from quad_mrac.attitude_controller_template import AttitudeControllerParams
from quad_mrac.attitude_controllers import make_attitude_controller
from quad_mrac.attitude_controllers.relaxed_hover import RelaxedHoverParams
from quad_mrac.flatness import attitude_from_acceleration
from quad_mrac.position_controller_template import PositionControllerParams
from quad_mrac.position_controllers import make_position_controller
from quad_mrac.position_controllers.indi import IndiPositionParams
from quad_mrac.rotor_loss import (SPIN_MIN, SPIN_RATIO, flying_pair, gain_table, missing_shares, moment_arms,
                                  pair_command, reduced_attitude_model, spin_grid, table_row)
from quad_offline.closed_loop import ClosedLoop
from quad_offline.experiments import LAWS
from quad_run.run_config import load_run_config
from quad_studies.relaxed_hover import relaxed_hover

LAW = LAWS["relaxed_hover"]
INERTIA = (2.9e-5, 3.585e-5, 5.0e-5)  # the shipped nominal inertia [kg m^2]
ARM = RotorParams().arm_offset


def test_the_pair_that_flies_is_the_other_diagonal_with_one_spin_and_the_lost_rotors_partner_idles():
    spin = RotorParams().spin
    for lost in range(4):
        a, b, idle = flying_pair(lost)
        assert sorted((a, b, idle, lost)) == [0, 1, 2, 3]
        np.testing.assert_array_equal(ROTOR_POSITIONS[a], -ROTOR_POSITIONS[b])
        np.testing.assert_array_equal(ROTOR_POSITIONS[idle], -ROTOR_POSITIONS[lost])
        assert spin[a] == spin[b] == -spin[lost]
    assert flying_pair(1) == (2, 0, 3)  # rotor 2 lost: rotors 3 and 1 fly, rotor 4 idles (1-based)


def test_the_missing_share_is_the_part_of_a_rotors_modelled_moment_the_residual_shows():
    """lambda_i = e . m_i / |m_i|^2: 1 for rotor 2's whole moment (l f_2 (1, 1)), -1 for its diagonal
    partner (its moment is the opposite one), 0 for rotors 1 and 3 (theirs is orthogonal), 0.3 for
    30 % of it; a rotor with no modelled thrust shows nothing."""
    arms, thrusts, out = moment_arms(ARM), np.array([0.2, 0.15, 0.2, 0.15]), np.empty(4)
    m2 = ARM * 0.15 * np.array([1.0, 1.0])
    missing_shares(m2[0], m2[1], thrusts, arms, out)
    np.testing.assert_allclose(out, [0.0, 1.0, 0.0, -1.0], atol=1e-12)
    missing_shares(0.3 * m2[0], 0.3 * m2[1], thrusts, arms, out)
    np.testing.assert_allclose(out, [0.0, 0.3, 0.0, -0.3], atol=1e-12)
    missing_shares(m2[0], m2[1], np.array([0.2, 0.0, 0.2, 0.15]), arms, out)
    assert out[1] == 0.0


def test_the_reduced_attitude_model_is_the_jacobian_of_eulers_equation_and_the_axis_kinematics():
    """At p = q = 0, n = e_z, any r: the finite-difference Jacobian of Omega_dot = J^-1 (d u -
    Omega x J Omega) (roll, pitch) and n_dot = -Omega x n (x, y; n_z = sqrt(1 - n_x^2 - n_y^2))."""
    j, d = np.array(INERTIA), moment_arms(ARM)[flying_pair(1)[0]]

    def f(s, u, r):
        w = np.array([s[0], s[1], r])
        n = np.array([s[2], s[3], math.sqrt(1.0 - s[2] ** 2 - s[3] ** 2)])
        w_dot = (np.array([d[0] * u, d[1] * u, 0.0]) - np.cross(w, j * w)) / j
        return np.array([w_dot[0], w_dot[1], *(-np.cross(w, n))[:2]])

    for r in (-300.0, -4.0, 0.0, 25.0):
        a, b = reduced_attitude_model(INERTIA, d, r)
        h = 1e-6
        jac = np.column_stack([(f(h * e, 0.0, r) - f(-h * e, 0.0, r)) / (2 * h) for e in np.eye(4)])
        np.testing.assert_allclose(a, jac, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(b[:, 0], (f(np.zeros(4), h, r) - f(np.zeros(4), -h, r)) / (2 * h), rtol=1e-6)


def test_without_spin_the_axis_across_the_pair_cannot_be_controlled_and_with_spin_it_can():
    """The paper's point: one thrust difference moves the axis about d only, rank 2 of 4 at r = 0;
    the spin couples the rest in, rank 4."""
    d = moment_arms(ARM)[0]
    for r, rank in ((0.0, 2), (-1.0, 4), (-300.0, 4)):
        a, b = reduced_attitude_model(INERTIA, d, r)
        ctrb = np.hstack([np.linalg.matrix_power(a, k) @ b for k in range(4)])
        assert np.linalg.matrix_rank(ctrb, tol=1e-9 * np.abs(ctrb).max()) == rank, r


def test_the_gain_table_stabilises_the_model_at_its_spins_and_a_rate_finds_its_nearest_row():
    table, grid, arms = gain_table(INERTIA, ARM, 2.0, 0.1, 0.1), spin_grid(), moment_arms(ARM)
    assert len(table) == 4 * 2 * len(grid)
    for lost in range(4):
        for r in (-250.0, -30.0, -1.0, 2.0, 500.0):
            row = table_row(lost, r)
            spin = grid[row % len(grid)]
            assert abs(math.log(spin / abs(r))) <= 0.5 * math.log(SPIN_RATIO) + 1e-12
            assert (row // len(grid)) == 2 * lost + (r >= 0.0)
            a, b = reduced_attitude_model(INERTIA, arms[flying_pair(lost)[0]], math.copysign(spin, r))
            assert np.linalg.eigvals(a - b @ table[row][None, :]).real.max() < 0.0
    assert table_row(1, 0.0) == 3 * len(grid) and grid[0] == SPIN_MIN  # below the grid: its first row


def test_a_process_builds_each_gain_table_once_and_no_flight_can_change_it():
    table = gain_table(INERTIA, ARM, 2.0, 0.1, 0.1)
    assert gain_table(INERTIA, ARM, 2.0, 0.1, 0.1) is table and not table.flags.writeable
    other = gain_table(INERTIA, ARM, 2.0, 0.1, 0.2)  # another weight: its own table
    assert other is not table and not np.array_equal(other, table)


def test_the_outer_loop_gives_the_pair_no_more_than_its_share_nor_a_tilt_over_the_limit_vertical_first():
    """pair_command on commands from upright to 60 deg and from a tenth to three times F_max: |F'| <=
    F_max, the axis within tilt_max, F'_z = min(F_z, F_max) (the vertical kept first), F'_xy along
    F_xy; a command within the limits passes unchanged, and a limited one is its own limit."""
    most, tilt = 0.63, 0.26
    rng = np.random.default_rng(20)
    for _ in range(2000):
        theta, phi, thrust = rng.uniform(0.0, 1.05), rng.uniform(-math.pi, math.pi), rng.uniform(0.1, 3.0) * most
        axis = (math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta))
        total, *n = pair_command(thrust, *axis, most, math.tan(tilt))
        assert total <= most * (1 + 1e-12) and math.acos(min(n[2], 1.0)) <= tilt + 1e-12
        assert total * n[2] == pytest.approx(min(thrust * axis[2], most), rel=1e-12)
        if math.hypot(n[0], n[1]) > 1e-9:  # none left to it when the vertical takes all of F_max
            assert math.atan2(n[1], n[0]) == pytest.approx(phi, abs=1e-9)
        if thrust <= most and theta <= tilt:
            np.testing.assert_allclose([total, *n], [thrust, *axis], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(pair_command(total, *n, most, math.tan(tilt)), [total, *n], rtol=1e-12, atol=1e-15)


def test_after_the_loss_the_pair_tracks_the_axis_the_converter_meant_at_the_measured_yaw():
    """Eq (7) computes roll_d and pitch_d for the measured yaw (yaw_d only passes through), so the
    command's thrust axis is R(roll_d, pitch_d, yaw) e3 = u / |u|. With the yaw given up after the
    loss, yaw and yaw_d part: at yaw = 1.2 rad against yaw_d = 0, a latched loss of rotor 2 and a
    command within the outer loop's limits, the mode's axis error (its telemetry n_x, n_y) is
    R^T u / |u| of the body's attitude."""
    rates = LockstepRates()
    params = AttitudeControllerParams(mode="relaxed_hover")
    controller = make_attitude_controller(params, rates)
    controller.ws["status"][:2] = (2.0, 0.0)  # rotor 2 lost
    state = np.zeros(12)
    state[3:6] = (0.02, -0.03, 1.2)
    u = np.array([0.8, -0.5, 9.0])  # 5.9 deg from the vertical, inside max_tilt
    command = np.zeros(4)
    attitude_from_acceleration(u, state[5], 0.0, 0.0395, False, 9.81, 1.0, 0.78, command)
    controller.update(state, command)
    body = np.array(rotation_entries(*state[3:6])).reshape(3, 3)
    expected = body.T @ (u / np.linalg.norm(u))
    np.testing.assert_allclose(controller.ws["x_ref"][4:6], expected[:2], rtol=1e-12, atol=1e-15)


@pytest.fixture(scope="module")
def after_drop():
    """rotor_failure_after_drop flown once with the law `relaxed_hover`, for the tests that read it."""
    return flown("rotor_failure_after_drop")


def flown(preset: str, *sets: str):
    cfg = load_run_config([CONFIG, ROOT / "config" / "scenarios" / f"{preset}.yaml"], [*LAW, *sets])
    return cfg, ClosedLoop(cfg).run()


def test_the_loss_after_the_payload_drop_is_found_within_30_ms_and_the_vehicle_flies_on_spinning(after_drop):
    """rotor_failure_after_drop (rotor 2 from 40 s, after the mass step: base mass): rotor 2 found
    lost 20-30 ms after it stops (the 20 Hz filter's lag and the 5 ms hold), nothing found before;
    the run ends `done`, and the yaw rate, given up, follows the yaw balance's first-order spin-up
    r(t) = r_bar (1 - e^{-(t - t_d) / tau}) of quad_studies.relaxed_hover (r_bar, tau = J_z / gamma)
    within 5 %. On the eight it does not hold position (docs/rotor_loss.md: why)."""
    cfg, result = after_drop
    assert result.status == "done", result.reason
    s, fail = result.series, cfg.simulator.rotors.change_time
    lost = s.attitude_x_ref[:, 0]
    found = int(np.argmax(lost > 0.0))
    assert lost[found] == 2.0 and np.all(lost[found:] == 2.0) and np.all(lost[:found] == 0.0)
    assert 0.020 <= s.t[found] - fail <= 0.030, s.t[found] - fail
    vehicle = cfg.simulator.vehicle
    hover = relaxed_hover(vehicle, vehicle.mass, vehicle.inertia, 0.0)
    predicted = hover.r * (1.0 - math.exp(-(s.t[-1] - s.t[found]) / hover.spin_up_s))
    assert s.state_true[-1, 11] == pytest.approx(predicted, rel=0.05)


def test_after_the_loss_the_pair_is_commanded_at_most_its_share_and_the_eight_stays_within_6_5_m(after_drop):
    """From the detection on, rotors 1 and 3 are commanded together no more than thrust_share times
    their most thrust, 2 b w_max^2 (without the outer loop they reach all of it), and the position RMS
    from r over 45-65 s stays under 6.5 m (measured 5.53 m; 11.9 m without the spin knee,
    docs/rotor_loss.md)."""
    cfg, result = after_drop
    s = result.series
    found = int(np.argmax(s.attitude_x_ref[:, 0] > 0.0))
    most = RelaxedHoverParams().thrust_share * 2.0 * thrust_limits(cfg.attitude_controller.rotor)[1]
    assert (s.rotor_thrusts[found + 1:, 0] + s.rotor_thrusts[found + 1:, 2]).max() <= most * (1 + 1e-12)
    assert late_rms(result, 45.0) < 6.5


def late_rms(result, start: float) -> float:
    """The RMS distance from r [m] from ``start`` to the end of the run."""
    s = result.series
    late = s.t >= start
    return math.sqrt(np.mean(np.sum((s.state_true[late, :3] - s.reference[late, :3]) ** 2, axis=1)))


def hovering(*sets: str):
    """rotor_failure_after_drop on a hover at (1, 0, 1.1) m (config/scenarios/hover.yaml), flown offline."""
    files = [CONFIG, *(ROOT / "config" / "scenarios" / f"{name}.yaml" for name in ("hover", "rotor_failure_after_drop"))]
    return ClosedLoop(load_run_config(files, [*LAW, *sets])).run()


def test_the_spin_knee_scales_the_horizontal_gains_by_its_square_and_itself_above_it_and_nothing_else():
    """u of (17), (20) with spin_knee r_k = 20 rad/s against r_k = 0, on one state and reference:
    at |r| = 40 rad/s the difference in X and Y is (K_x / 4 - K_x) e_x + (K_v / 2 - K_v) e_v (s = 1/2),
    none in Z; at |r| = 15 rad/s, under the knee, none at all."""
    gains = IndiPositionParams()
    reference = np.zeros(10)
    reference[:3] = (0.4, -0.3, 1.2)
    reference[4:7] = (0.5, 0.2, 0.0)
    for r, s in ((-40.0, 0.5), (15.0, 1.0)):
        state = np.zeros(12)
        state[11] = r
        modes = [{"indi": IndiPositionParams(spin_knee=knee)} for knee in (0.0, 20.0)]
        u = [make_position_controller(PositionControllerParams(mode="indi", modes=m), LockstepRates())
             .update(state, reference).copy() for m in modes]
        for i in range(2):
            expected = (s * s - 1.0) * gains.kp[i] * reference[i] + (s - 1.0) * gains.kd[i] * reference[4 + i]
            assert u[1][i] - u[0][i] == pytest.approx(expected, abs=1e-14)
        assert u[1][2] == u[0][2]


def test_on_a_hover_the_presets_vehicle_holds_its_position_after_the_recovery():
    """The preset's vehicle (base mass, the pair at 1.06 times its weight) holding a hover when rotor 2
    stops: found lost within 30 ms, the run ends `done`, and once it has climbed back (from 55 s) it
    stays within 0.5 m of r, 0.25 m RMS over 60-65 s (measured 0.20 m at most, 0.08 m RMS, spinning at
    -288 rad/s at 65 s; docs/rotor_loss.md)."""
    result = hovering()
    assert result.status == "done", result.reason
    s = result.series
    assert 0.020 <= s.t[int(np.argmax(s.attitude_x_ref[:, 0] > 0.0))] - 40.0 <= 0.030
    after = s.t >= 55.0
    assert np.linalg.norm(s.state_true[after, :3] - s.reference[after, :3], axis=1).max() < 0.5
    assert late_rms(result, 60.0) < 0.25


def test_without_the_spin_knee_the_same_hover_drifts_metres_off():
    """The same flight with the position loop's gains held as the spin grows (spin_knee = 0): more
    than 2 m RMS from r over 60-65 s (measured 9.03 m): the knee is what holds the position above."""
    result = hovering("position_controller.indi.spin_knee=0.0")
    assert result.status == "done", result.reason
    assert late_rms(result, 60.0) > 2.0


def test_behind_the_se3_position_loop_a_lighter_vehicle_holds_its_relaxed_hover_within_a_metre():
    """The relaxed hover holds position where the pair has thrust to spare and the position loop is
    gentle: rotor_failure_after_drop at 0.8 of the base mass (the pair gives 1.32 times the weight)
    behind the `se3` position loop ends `done`, and from 45 s to the end the vehicle stays within
    1 m RMS of r (measured 0.51 m; 2.36 m behind `indi`, docs/rotor_loss.md)."""
    _, result = flown("rotor_failure_after_drop", "position_controller.mode=se3",
                      "simulator.scenario.event_mass_scale=[0.8]")
    assert result.status == "done", result.reason
    assert late_rms(result, 45.0) < 1.0


@pytest.mark.parametrize("preset", ["noisy_sensors", "rotor_70", "dryden_moderate"])
def test_no_rotor_is_found_lost_where_none_is(preset):
    """The nearest misses of docs/rotor_loss.md: odometry noise, turbulence, and rotor 2 at 70 %
    (its steady share is the 30 % it misses, under the threshold of 40 %)."""
    _, result = flown(preset)
    assert result.status == "done", result.reason
    assert not result.series.attitude_x_ref[:, 0].any()


@pytest.mark.parametrize("given,line", [
    (["--set", "attitude_controller.relaxed_hover.threshold=0"],
     "attitude_controller: parameter 'relaxed_hover.threshold' = 0.0 is invalid; allowed: float > 0.0"),
    (["--set-at", "1.0", "attitude_controller.relaxed_hover.hold=-0.001"],
     "attitude_controller: parameter 'relaxed_hover.hold' = -0.001 is invalid; allowed: float >= 0.0"),
    (["--set-at", "1.0", "attitude_controller.relaxed_hover.thrust_share=1.5"],
     "attitude_controller: parameter 'relaxed_hover.thrust_share' = 1.5 is invalid; allowed: float > 0.0 <= 1.0"),
], ids=["threshold-at-start", "hold-live", "thrust-share-live"])
def test_a_bad_detector_parameter_is_refused_in_one_line_at_start_and_as_a_live_change(tmp_path, given, line):
    assert refusal(tmp_path / "bad", *(a for s in LAW for a in ("--set", s)), *given) == (2, [f"simulate.py: {line}"])


@pytest.mark.slow
def test_the_relaxed_hover_flies_through_the_graph_as_offline_bit_for_bit(tmp_path):
    """Rotor 2 lost at 0.3 s in the climb, the detector armed from the start and its threshold changed
    live at 0.2 s: found lost and flown on its pair within the 0.4 s run, every signal as offline;
    the spin knee at 0.5 rad/s, under the yaw rate on some of its ticks, so its scale flies too."""
    early = ["simulator.rotors.change_time=0.3", "attitude_controller.relaxed_hover.arm_time=0.0",
             "position_controller.indi.spin_knee=0.5"]
    m = flown_against_offline(tmp_path / "run", "rotor_failure_after_drop", [*LAW, *early],
                              "attitude_controller.relaxed_hover.threshold=0.45", "composed")
    assert m["attitude_mode"] == "relaxed_hover"
    _, offline = flown("rotor_failure_after_drop", *early, "simulator.duration=0.4",  # the graph's bits
                       "attitude_controller.relaxed_hover.threshold=0.45")
    lost = offline.series.attitude_x_ref[:, 0]
    assert lost[-1] == 2.0 and 0.3 < offline.series.t[np.argmax(lost > 0.0)] < 0.36
    assert np.abs(offline.series.state_true[:, 11]).max() > 0.5
