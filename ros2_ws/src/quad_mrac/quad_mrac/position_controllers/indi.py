"""`indi`: the position part of incremental nonlinear dynamic inversion with differential flatness
(Tal and Karaman, "Accurate tracking of aggressive quadrotor trajectories using incremental
nonlinear dynamic inversion and differential flatness", IEEE TCST 2021; their equation numbers).

The commanded acceleration (17) and the thrust increment (20), world frame (ENU, e3 up):

    a_c = a_ref + K_x (x_ref - x) + K_v (v_ref - v) + K_a (a_ref - a_f),
    tau_c = tau_f + a_c - a_f,

tau the specific thrust (T / m) e_z of the measured rotor speeds, T = b sum(w_i^2), and a the
measured acceleration R f - g e3 of the accelerometer's specific force f; both through the one
low-pass filter (quad_mrac.low_pass) before they are compared (the subscript f). The attitude that
aligns the body with tau_c under the reference's yaw and the thrust m |tau_c| (21)-(26) are the
flatness converter's eq (7) of u = tau_c (T = m_bar |u|).

In the article's terms u = a_c - Delta_hat with Delta_hat = a_f - tau_f: the acceleration the
thrust does not explain, measured instead of learned (with gravity_feedforward the converter adds g
to u_z, so Delta_hat gains g e3). Ours: m is the nominal mass m_bar (the article's premise), which
the increment makes irrelevant in steady state; b is the thrust coefficient the law assumes; the
reference carries no jerk or snap, so the law has no angular-rate or angular-acceleration
feed-forward (the attitude part, quad_mrac.attitude_controllers.indi); the gains are the se3 mode's
(rotorpy's) with K_a = 0, so the two laws differ by the increment alone.

Ours, for flight on a spinning pair of rotors (docs/rotor_loss.md): above a yaw rate |r| = r_k
(`spin_knee`, 0 for never) the horizontal gains fall as s = r_k / |r|, K_x by s^2 and K_v by s, so
the loop's bandwidth falls as 1/|r| at its damping ratio. A spinning body turns its thrust axis by
precession, at a rate its moment over J_z |r|: the axis the attitude loop can follow slows as the
spin grows, and a position loop that asks the same as before saturates it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from quad_msgs_py.jit import Fields, controller_kernel, view1, view2
from quad_msgs_py.kinematics import inertial_velocity, rotation_entries, world_acceleration
from quad_msgs_py.parameters import ParameterError, spec
from quad_msgs_py.state import REF_ACCELERATION, REF_VELOCITY, R
from quad_msgs_py.topics import IMU, ROTOR_SPEEDS
from quad_msgs_py.vehicle_params import RotorParams
from quad_mrac.controller_workspace import DELTA, HEAD, OUT, SENSED, SENSED_FORCE, SENSED_SPEEDS, head_specs
from quad_mrac.low_pass import butterworth, low_pass
from quad_mrac.position_controller_template import PositionController
from quad_mrac.position_controllers.se3 import Se3PositionParams

_SE3 = Se3PositionParams()


@dataclass
class IndiPositionParams:
    """Gains of (17) per world axis X, Y, Z, the filter and the thrust model of the INDI position loop."""
    kp: tuple[float, ...] = spec(_SE3.kp, length=3, exclusive_minimum=0.0, unit="1/s^2", live=True)  # K_x of (17)
    kd: tuple[float, ...] = spec(_SE3.kd, length=3, exclusive_minimum=0.0, unit="1/s", live=True)  # K_v of (17)
    ka: tuple[float, ...] = spec((0.0, 0.0, 0.0), length=3, minimum=0.0, unit="-", live=True)  # K_a of (17)
    cutoff: float = spec(20.0, exclusive_minimum=0.0, unit="Hz")  # f_c of the filter (ours), < position_rate / 2
    # r_k: above this |yaw rate| the horizontal K_x scale by (r_k / |r|)^2, K_v by r_k / |r| (ours; 0: never)
    spin_knee: float = spec(0.0, minimum=0.0, unit="rad/s", live=True)
    # b the thrust of the rotor speeds assumes (ours: the Mambo's, as quad_msgs_py.vehicle_params)
    thrust_coefficient: float = spec(RotorParams().thrust_coefficient, exclusive_minimum=0.0,
                                     unit="N/(rad/s)^2", live=True)


INDI = Fields(HEAD)
GAINS = INDI.field("gains")  # (12,): K_x (3), K_v (3), K_a (3), g [m/s^2], b / m_bar [N/(rad/s)^2/kg], r_k [rad/s]
FILTER = INDI.field("filter")  # (5,): the low-pass coefficients (quad_mrac.low_pass)
MEMORY = INDI.field("memory")  # (6, 2): the filter's states of tau (3) and a (3)
RAW = INDI.field("raw")  # (6,): tau, a of the step (world) [m/s^2]
FILTERED = INDI.field("filtered")  # (6,): tau_f, a_f [m/s^2]
VELOCITY = INDI.field("velocity")  # (3,): world velocity of the step [m/s]
STEPS = INDI.field("steps")  # (1,): steps taken (the filter starts at the first)
OFFSET = INDI.field("offset")  # (1,): g e3 that Delta_hat gains when the converter adds g [m/s^2]


@controller_kernel
def indi_position_step(state: np.ndarray, reference: np.ndarray, buf: np.ndarray, lay: np.ndarray) -> None:
    """u = tau_f + a_c - a_f (17), (20) into OUT; Delta_hat = a_f - tau_f (+ the offset) into DELTA."""
    c, raw, filt = view1(buf, lay, GAINS), view1(buf, lay, RAW), view1(buf, lay, FILTERED)
    sensed, v, steps = view1(buf, lay, SENSED), view1(buf, lay, VELOCITY), view1(buf, lay, STEPS)
    force, speeds = sensed[SENSED_FORCE], sensed[SENSED_SPEEDS]
    e = rotation_entries(state[3], state[4], state[5])
    squares = 0.0
    for i in range(4):
        squares += speeds[i] * speeds[i]
    thrust = c[10] * squares  # T / m_bar
    for i in range(3):
        raw[i] = thrust * e[3 * i + 2]  # tau = (T / m) R e3
    world_acceleration(state, force, c[9], raw[3:])  # a = R f - g e3
    low_pass(raw, view1(buf, lay, FILTER), view2(buf, lay, MEMORY), steps[0] == 0.0, filt)
    steps[0] += 1.0
    inertial_velocity(state, v)
    u, delta, offset = view1(buf, lay, OUT), view1(buf, lay, DELTA), view1(buf, lay, OFFSET)
    spin = abs(state[R])
    s = c[11] / spin if spin > c[11] > 0.0 else 1.0  # the horizontal gains' scale at this spin
    for i in range(3):
        a_ref = reference[REF_ACCELERATION.start + i]
        kp, kd = (c[i] * s * s, c[3 + i] * s) if i < 2 else (c[i], c[3 + i])
        a_c = (a_ref + kp * (reference[i] - state[i]) + kd * (reference[REF_VELOCITY.start + i] - v[i])
               + c[6 + i] * (a_ref - filt[3 + i]))
        delta[i] = filt[3 + i] - filt[i]
        u[i] = a_c - delta[i]
    delta[2] += offset[0]
    u[2] -= offset[0]


class IndiPositionController(PositionController):
    """The INDI position loop, parameters position_controller.indi.*; it reads /quad/imu and
    /quad/rotor_speeds (simulator.imu.publish)."""

    mode: ClassVar[str] = "indi"
    Params = IndiPositionParams
    measures = (IMU, ROTOR_SPEEDS)
    tuned_fields = ("gains",)

    def specs(self) -> dict:
        """The workspace fields {name: (shape, value)} of the INDI law (after the head's)."""
        own, p = self.own, self.params
        if not own.cutoff < 0.5 * self.rates.position_rate:
            raise ParameterError("position_controller", "indi.cutoff", own.cutoff,
                                 f"< position_rate / 2 = {0.5 * self.rates.position_rate!r} Hz")
        gains = np.array([*own.kp, *own.kd, *own.ka, p.gravity, own.thrust_coefficient / p.nominal_mass, own.spin_knee])
        offset = np.array([p.gravity if p.gravity_feedforward else 0.0])
        return {**head_specs(), "gains": (gains.shape, gains),
                "filter": ((5,), butterworth(own.cutoff, self.rates.position_rate)), "memory": ((6, 2), None),
                "raw": ((6,), None), "filtered": ((6,), None), "velocity": ((3,), None), "steps": ((1,), None),
                "offset": ((1,), offset)}

    def build(self):
        return indi_position_step, INDI.workspace(self.specs())
