"""`pid`: the position and altitude loops of MathWorks' ParrotMinidroneHover (classic layout,
controllerVars.m and its flightController), in our ENU world / FLU body frames, output as u of eq (11).

MATLAB (NED world, FRD body): pitch_ref = -kp e_xb + kd v_xb, roll_ref = kp e_yb - kd v_yb,
T_ned = kp_z (z_ref - z) - kd_z v_z - m g. To ENU/FLU: x (forward) is common; y and z flip
(y_left = -y_right, Z = -z_ned); pitch flips (FLU +pitch is nose down, FRD +pitch nose up); roll
keeps its sign (both: right side down); the thrust magnitude is -T_ned. Hence, with the heading-frame
errors e = Rz(yaw)' (p_d - p) (each component saturated to +-xy_error_limit) and heading-frame
velocities v = Rz(yaw)' R V^b:
    pitch_d = kp e_x - kd v_x       (target ahead -> nose down -> thrust tilts forward)
    roll_d  = -(kp e_y - kd v_y)    (target to the left -> right side up -> thrust tilts left)
    T       = kp_z (Z_d - Z) - kd_z Z_dot + m g, clamped to [0, thrust_limit].
The loop uses no velocity feed-forward (as MathWorks'), nor the take-off thrust override (our
trajectory does the take-off). (roll_d, pitch_d, T) go out as u = R(roll_d, pitch_d, yaw) e3 T / m_bar,
the inverse of (7) with the converter's nominal mass, so the converter gives them back exactly
(unless its floor or tilt cone engages).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from quad_msgs_py.jit import Fields, controller_kernel, kernel, view1
from quad_mrac.controller_workspace import HEAD, OUT, head_specs
from quad_mrac.flatness import acceleration_from_attitude
from quad_mrac.position_controller_template import PositionController, PositionControllerParams
from quad_msgs_py.parameters import spec
from quad_msgs_py.kinematics import inertial_velocity
from quad_msgs_py.state import ATT_PITCH, ATT_ROLL, ATT_SIZE, ATT_THRUST, ATT_YAW, REF_YAW, YAW, Z

# Layout of the coefficient array of pid_position_law.
KP_XY, KD_XY, XY_LIMIT, KP_Z, KD_Z, WEIGHT, THRUST_LIMIT, NOMINAL_MASS, GRAVITY, GRAVITY_FF = range(10)
N_COEFFICIENTS = 10


@dataclass
class PositionPidParams:
    """ParrotMinidroneHover position and altitude loops (classic layout), in our ENU frame.

    Values: MathWorks' Parrot minidrone model (controllerVars.m)."""
    kp_xy: float = spec(0.24, minimum=0.0, unit="rad/m", live=True)  # tilt per heading-frame position error
    kd_xy: float = spec(0.1, minimum=0.0, unit="rad/(m/s)", live=True)  # tilt per heading-frame velocity
    xy_error_limit: float = spec(3.0, exclusive_minimum=0.0, unit="m", live=True)  # saturation of the XY error
    kp_z: float = spec(0.8, minimum=0.0, unit="N/m", live=True)  # thrust per altitude error
    kd_z: float = spec(0.3, minimum=0.0, unit="N/(m/s)", live=True)  # thrust per vertical speed
    # Mass of the PID's gravity feed-forward w0 = m g. The article does not say which mass it fed
    # the PID; default: the Mambo's true 0.063 kg, for which MathWorks set the gains.
    mass: float = spec(0.063, exclusive_minimum=0.0, unit="kg")
    thrust_limit: float = spec(1.20204, exclusive_minimum=0.0, unit="N")  # total thrust saturation


@kernel
def pid_position_law(state: np.ndarray, reference: np.ndarray, c: np.ndarray, velocity: np.ndarray,
                     attitude: np.ndarray, u: np.ndarray) -> None:
    """The PID law of the module docstring. Writes the world velocity R V^b (3,), the PID's attitude
    command (roll_d, pitch_d, yaw_d, T) (4,) and u = R e3 T / m_bar (- g e3 with feed-forward) (3,)."""
    inertial_velocity(state, velocity)
    cy, sy = math.cos(state[YAW]), math.sin(state[YAW])
    ex_w, ey_w = reference[0] - state[0], reference[1] - state[1]
    limit = c[XY_LIMIT]
    ex = min(max(cy * ex_w + sy * ey_w, -limit), limit)
    ey = min(max(-sy * ex_w + cy * ey_w, -limit), limit)
    vx = cy * velocity[0] + sy * velocity[1]
    vy = -sy * velocity[0] + cy * velocity[1]
    attitude[ATT_PITCH] = c[KP_XY] * ex - c[KD_XY] * vx
    attitude[ATT_ROLL] = -(c[KP_XY] * ey - c[KD_XY] * vy)
    attitude[ATT_YAW] = reference[REF_YAW]
    thrust = c[KP_Z] * (reference[2] - state[Z]) - c[KD_Z] * velocity[2] + c[WEIGHT]
    attitude[ATT_THRUST] = min(max(thrust, 0.0), c[THRUST_LIMIT])
    acceleration_from_attitude(attitude[ATT_ROLL], attitude[ATT_PITCH], state[YAW], attitude[ATT_THRUST],
                               c[NOMINAL_MASS], c[GRAVITY_FF] != 0.0, c[GRAVITY], u)


def pid_fields(params: PositionControllerParams, pid: PositionPidParams) -> dict:
    """The PID's workspace fields {name: (shape, value)}: coefficients of pid_position_law from the
    gains ``pid`` and the node's shared values, world velocity R V^b [m/s] and the PID's own attitude
    command (roll_d, pitch_d, yaw_d, T) of the step."""
    c = np.zeros(N_COEFFICIENTS)
    c[[KP_XY, KD_XY, XY_LIMIT, KP_Z, KD_Z]] = pid.kp_xy, pid.kd_xy, pid.xy_error_limit, pid.kp_z, pid.kd_z
    c[WEIGHT] = pid.mass * params.gravity
    c[THRUST_LIMIT] = pid.thrust_limit
    c[NOMINAL_MASS] = params.nominal_mass
    c[GRAVITY] = params.gravity
    c[GRAVITY_FF] = float(params.gravity_feedforward)
    return {"coefficients": (c.shape, c), "velocity": ((3,), None), "attitude": ((ATT_SIZE,), None)}


def declare_pid_fields(base: Fields) -> tuple[Fields, int, int, int]:
    """The PID's fields (those of :func:`pid_fields`) after ``base``'s: the fields and their indices."""
    fields = Fields(base)
    return fields, fields.field("coefficients"), fields.field("velocity"), fields.field("attitude")


PID, COEFFICIENTS, VELOCITY, ATTITUDE = declare_pid_fields(HEAD)


@controller_kernel
def pid_step(state: np.ndarray, reference: np.ndarray, buf: np.ndarray, lay: np.ndarray) -> None:
    """The PID law on its workspace, u into OUT."""
    pid_position_law(state, reference, view1(buf, lay, COEFFICIENTS), view1(buf, lay, VELOCITY),
                     view1(buf, lay, ATTITUDE), view1(buf, lay, OUT))


class PidPositionController(PositionController):
    """ParrotMinidroneHover position + altitude PID, parameters position_controller.pid.*
    (params.gravity_feedforward, shared with the converter: u then excludes g)."""

    mode: ClassVar[str] = "pid"
    Params = PositionPidParams
    tuned_fields = ("coefficients",)

    def build(self):
        return pid_step, PID.workspace({**head_specs(), **pid_fields(self.params, self.own)})
