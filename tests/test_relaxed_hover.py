"""The relaxed hover after the loss of rotor 2 (quad_studies/relaxed_hover.py, Mueller and D'Andrea,
ICRA 2014): its thrust-to-weight against hand-derived values, its equilibrium against the plant's
own equations (quad_sim.dynamics, eqs (3)-(5)), and docs/rotor_loss.md's table up to date."""
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from quad_msgs_py import state as S
from quad_msgs_py.rotor import mixer_matrix, wrench_from_rotor_speeds
from quad_msgs_py.vehicle_params import VehicleParams
from quad_sim.dynamics import ENV_SIZE, derivative, plant_constants
from quad_studies.relaxed_hover import relaxed_hover

VEHICLE = VehicleParams()
SCALED = {1.2: (VEHICLE.mass * 1.2, tuple(1.2 * j for j in VEHICLE.inertia)), 1.0: (VEHICLE.mass, VEHICLE.inertia)}


def test_two_rotors_carry_2_b_w_max_squared_short_of_the_heavier_weight_and_above_the_base_one():
    """rho = 0: f_1 = f_3 = f carry the weight alone, at most 2 b w_max^2 = 0.653 N; the preset's
    weight is 1.2 m g = 0.742 N before its mass step (no hover) and m g = 0.618 N after (one, at
    f = m g / 2 and r = -2 kappa f / gamma with gamma = k_res l^2)."""
    rotor = VEHICLE.rotor
    most = 2 * rotor.thrust_coefficient * rotor.speed_max ** 2
    heavy = relaxed_hover(VEHICLE, *SCALED[1.2], 0.0)
    assert not heavy.feasible and heavy.thrust_max == pytest.approx(most) and heavy.weight == pytest.approx(
        1.2 * VEHICLE.mass * VEHICLE.gravity)
    base = relaxed_hover(VEHICLE, *SCALED[1.0], 0.0)
    kappa, gamma = rotor.torque_coefficient / rotor.thrust_coefficient, VEHICLE.k_res * rotor.arm_offset ** 2
    assert base.feasible and base.thrust == pytest.approx(VEHICLE.mass * VEHICLE.gravity / 2, rel=1e-9)
    assert base.r == pytest.approx(-2 * kappa * base.thrust / gamma, rel=1e-9) and base.p == base.q == 0.0
    assert base.spin_up_s == pytest.approx(VEHICLE.inertia[2] / gamma)


@pytest.mark.parametrize("rho", [0.5, 1.0])
def test_the_three_rotor_hover_is_an_equilibrium_of_the_plants_equations(rho):
    """At the computed rates, with the body tilted so that the spin axis is vertical, the plant's
    derivative of eqs (3)-(5) (which also has what the computation leaves out: the rotors' angular
    momentum, the air's resistance to roll and pitch, the restoring torque) turns the body rates by
    less than 3 % of what rotor 4's moment alone would, and holds the height to 1e-9 g."""
    mass, inertia = SCALED[1.2]
    hover = relaxed_hover(VEHICLE, mass, inertia, rho)
    rotor = VEHICLE.rotor
    thrusts = np.array([hover.thrust, 0.0, hover.thrust, rho * hover.thrust])
    speeds = np.sqrt(np.maximum(thrusts, rotor.thrust_coefficient * rotor.speed_min ** 2) / rotor.thrust_coefficient)
    wrench = np.zeros(4)
    gyro = wrench_from_rotor_speeds(speeds, rotor.speed_min, rotor.speed_max, mixer_matrix(rotor),
                                    rotor.thrust_coefficient, np.array(rotor.spin), np.array([1.0, 0.0, 1.0, 1.0]), wrench)
    assert wrench[0] == pytest.approx((2 + rho) * hover.thrust, rel=1e-12)
    rates = np.array([hover.p, hover.q, hover.r])
    n = np.sign(hover.r) * rates / np.linalg.norm(rates)  # the spin axis in the body, up: R^T e3 = n
    state = np.zeros(S.SIZE)
    state[S.ROLL], state[S.PITCH] = math.atan2(n[1], n[2]), -math.asin(n[0])
    state[S.BODY_RATES] = rates
    out = np.zeros(S.SIZE)
    derivative(state, wrench[0], wrench[1:], gyro, mass, np.array(inertia), plant_constants(VEHICLE),
               np.zeros(ENV_SIZE), out)
    scale = rotor.arm_offset * rho * hover.thrust / np.array(inertia)  # rotor 4's moment per inertia
    assert np.all(np.abs(out[S.BODY_RATES][:2]) < 0.03 * scale[:2]), (out[S.BODY_RATES], scale)
    assert abs(out[S.BODY_RATES][2]) < 0.03 * scale[2], (out[S.BODY_RATES], scale)
    e = np.array([-math.sin(state[S.PITCH]), math.sin(state[S.ROLL]) * math.cos(state[S.PITCH]),
                  math.cos(state[S.ROLL]) * math.cos(state[S.PITCH])])  # the third row of R
    assert abs(e @ out[S.BODY_VELOCITY]) < 1e-9 * VEHICLE.gravity  # at rest: d/dt V = R dV^b/dt


def test_the_rotor_loss_page_holds_the_computed_table():
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "relaxed_hover.py"), "--check"],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
