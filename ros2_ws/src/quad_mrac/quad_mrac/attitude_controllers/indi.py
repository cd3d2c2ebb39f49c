"""`indi`: the attitude part of incremental nonlinear dynamic inversion (Tal and Karaman, IEEE TCST
2021; their equation numbers).

The attitude error (27), the commanded angular acceleration (28) and the moment increment (31):

    xi_e = 2 arccos(q_e,w) q_e,v / sqrt(1 - q_e,w^2),   q_e = q^-1 q_cmd (q_e,w >= 0),
    alpha_c = K_xi xi_e + K_Omega (Omega_ref - Omega_f) + Omega_dot_ref,
    M_c = M_f + J (alpha_c - Omega_dot_f),

q the measured attitude and q_cmd the command's, as quaternions of eq (2)'s Euler angles; M the
moment the measured rotor speeds give through the mixer model (quad_msgs_py.rotor, the
controller's attitude_controller.rotor) and Omega_dot the body rates' difference over the tick
(Omega_k - Omega_k-1) / dt, both over [t_k-1, t_k) and, with the body rates, through the one
low-pass filter (quad_mrac.low_pass). Output: M_c, the body torques.

Ours: J is the nominal inertia (the article's premise); the command carries no angular rate or
acceleration (the reference has no jerk or snap), so Omega_ref = Omega_dot_ref = 0. The gains:
Tal and Karaman's attitude gains as a public PX4 port of the law carries them (its comments cite
eqs (27)-(28); not checked against the paper's table).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from quad_msgs_py.frames import quaternion_from_euler
from quad_msgs_py.jit import Fields, controller_kernel, kernel, view1, view2
from quad_msgs_py.parameters import ParameterError, spec
from quad_msgs_py.rotor import mixer_matrix, wrench_from_rotor_speeds
from quad_msgs_py.state import ATT_PITCH, ATT_ROLL, ATT_YAW
from quad_msgs_py.topics import ROTOR_SPEEDS
from quad_mrac.attitude_controller_template import AttitudeController
from quad_mrac.controller_workspace import HEAD, OUT, SENSED, SENSED_SPEEDS, head_specs
from quad_mrac.low_pass import butterworth, low_pass


@dataclass
class IndiAttitudeParams:
    """Gains of (28) per body axis and the filter of the INDI attitude loop."""
    k_xi: tuple[float, ...] = spec((175.0, 175.0, 82.0), length=3, exclusive_minimum=0.0, unit="1/s^2",
                                   live=True)  # K_xi on the attitude error xi_e
    k_omega: tuple[float, ...] = spec((19.5, 19.5, 19.2), length=3, exclusive_minimum=0.0, unit="1/s",
                                      live=True)  # K_Omega on the filtered body rates
    cutoff: float = spec(20.0, exclusive_minimum=0.0, unit="Hz")  # f_c of the filter (ours), < attitude_rate / 2


@kernel
def attitude_error(roll: float, pitch: float, yaw: float, roll_d: float, pitch_d: float, yaw_d: float,
                   out: np.ndarray) -> None:
    """xi_e (27) (3,) of the attitude (roll, pitch, yaw) against the desired one: the rotation
    q^-1 q_cmd as angle times axis, body frame, the shorter way."""
    q, d = np.empty(4), np.empty(4)
    quaternion_from_euler(roll, pitch, yaw, q)
    quaternion_from_euler(roll_d, pitch_d, yaw_d, d)
    x, y, z, w = -q[0], -q[1], -q[2], q[3]  # q^-1 of a unit quaternion
    ex = w * d[0] + x * d[3] + y * d[2] - z * d[1]  # (q^-1 d), Hamilton product, (x, y, z, w)
    ey = w * d[1] - x * d[2] + y * d[3] + z * d[0]
    ez = w * d[2] + x * d[1] - y * d[0] + z * d[3]
    ew = w * d[3] - x * d[0] - y * d[1] - z * d[2]
    if ew < 0.0:
        ex, ey, ez, ew = -ex, -ey, -ez, -ew
    norm = math.sqrt(ex * ex + ey * ey + ez * ez)  # sqrt(1 - q_e,w^2), to the last bit near q_e,w = 1
    scale = 2.0 * math.atan2(norm, ew) / norm if norm > 0.0 else 2.0  # 2 atan2(|q_v|, w) = 2 arccos(w)
    out[0], out[1], out[2] = scale * ex, scale * ey, scale * ez


INDI = Fields(HEAD)
GAINS = INDI.field("gains")  # (10,): K_xi (3), K_Omega (3), J (3) [kg m^2], 1 / dt [1/s]
ROTOR = INDI.field("rotor")  # (3,): b [N/(rad/s)^2], speed_min, speed_max [rad/s] of the mixer model
MIXER = INDI.field("mixer")  # (4, 4): its mixer matrix (quad_msgs_py.rotor)
SPIN = INDI.field("spin")  # (4,): its spins
INTACT = INDI.field("intact")  # (4,): ones, the efficiencies the model assumes
FILTER = INDI.field("filter")  # (5,): the low-pass coefficients
MEMORY = INDI.field("memory")  # (9, 2): the filter's states of Omega, Omega_dot, M
RAW = INDI.field("raw")  # (9,): Omega [rad/s], Omega_dot [rad/s^2], M [N m] of the step
FILTERED = INDI.field("filtered")  # (9,): their filtered values
PREVIOUS = INDI.field("previous")  # (3,): the body rates of the step before [rad/s]
WRENCH = INDI.field("wrench")  # (4,): T, M of the rotor speeds [N, N m]
ERROR = INDI.field("error")  # (3,): xi_e of the step [rad]
STEPS = INDI.field("steps")  # (1,): steps taken


@controller_kernel
def indi_attitude_step(state: np.ndarray, command: np.ndarray, buf: np.ndarray, lay: np.ndarray) -> None:
    """M_c = M_f + J (K_xi xi_e - K_Omega Omega_f - Omega_dot_f) (27), (28), (31) into OUT."""
    c, rotor, raw, filt = view1(buf, lay, GAINS), view1(buf, lay, ROTOR), view1(buf, lay, RAW), view1(buf, lay, FILTERED)
    previous, wrench, e_xi = view1(buf, lay, PREVIOUS), view1(buf, lay, WRENCH), view1(buf, lay, ERROR)
    steps = view1(buf, lay, STEPS)
    speeds = view1(buf, lay, SENSED)[SENSED_SPEEDS]
    wrench_from_rotor_speeds(speeds, rotor[1], rotor[2], view2(buf, lay, MIXER), rotor[0], view1(buf, lay, SPIN),
                             view1(buf, lay, INTACT), wrench)
    start = steps[0] == 0.0
    for i in range(3):
        rate = state[9 + i]
        raw[i] = rate
        raw[3 + i] = 0.0 if start else (rate - previous[i]) * c[9]
        raw[6 + i] = wrench[1 + i]
        previous[i] = rate
    low_pass(raw, view1(buf, lay, FILTER), view2(buf, lay, MEMORY), start, filt)
    steps[0] += 1.0
    attitude_error(state[3], state[4], state[5], command[ATT_ROLL], command[ATT_PITCH], command[ATT_YAW], e_xi)
    torque = view1(buf, lay, OUT)
    for i in range(3):
        alpha_c = c[i] * e_xi[i] - c[3 + i] * filt[i]
        torque[i] = filt[6 + i] + c[6 + i] * (alpha_c - filt[3 + i])


class IndiAttitudeController(AttitudeController):
    """The INDI attitude loop, parameters attitude_controller.indi.*; it reads /quad/rotor_speeds
    (simulator.imu.publish)."""

    mode: ClassVar[str] = "indi"
    Params = IndiAttitudeParams
    measures = (ROTOR_SPEEDS,)
    tuned_fields = ("gains",)

    def specs(self) -> dict:
        """The workspace fields {name: (shape, value)} of the INDI law (after the head's)."""
        return indi_attitude_specs(self.own, self.params, self.rates)

    def build(self):
        return indi_attitude_step, INDI.workspace(self.specs())


def indi_attitude_specs(own: IndiAttitudeParams, params, rates) -> dict:
    """The workspace fields {name: (shape, value)} of the INDI law (after the head's) for its
    parameters ``own``, the node's ``params`` (AttitudeControllerParams) and ``rates``; a law that
    flies INDI inside its own step (quad_mrac.attitude_controllers.relaxed_hover) lays them out too."""
    rotor, rate = params.rotor, rates.attitude_rate
    if not own.cutoff < 0.5 * rate:
        raise ParameterError("attitude_controller", "indi.cutoff", own.cutoff,
                             f"< attitude_rate / 2 = {0.5 * rate!r} Hz")
    gains = np.array([*own.k_xi, *own.k_omega, *params.nominal_inertia, rate])
    model = np.array([rotor.thrust_coefficient, rotor.speed_min, rotor.speed_max])
    return {**head_specs(), "gains": (gains.shape, gains), "rotor": ((3,), model),
            "mixer": ((4, 4), mixer_matrix(rotor)), "spin": ((4,), np.array(rotor.spin)),
            "intact": ((4,), np.ones(4)), "filter": ((5,), butterworth(own.cutoff, rate)),
            "memory": ((9, 2), None), "raw": ((9,), None), "filtered": ((9,), None), "previous": ((3,), None),
            "wrench": ((4,), None), "error": ((3,), None), "steps": ((1,), None)}
