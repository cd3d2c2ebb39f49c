"""`pid`: the attitude loop of MathWorks' ParrotMinidroneHover (classic layout,
controllerVars.m and its flightController), in FLU.

Per axis (roll, pitch, yaw): tau = kp e + ki s - kd omega, e = wrap(angle_d - angle) in [-pi, pi),
omega the body rate (p, q, r). The integrator s is MATLAB's forward Euler with leak and clamp:
the output uses s_k, then s_{k+1} = clamp(s_k + dt (e_k - leak s_k), +-limit), at the controller dt
(MATLAB runs it at 200 Hz; we run it at attitude_rate). Yaw is a PD (ki = 0).
The NED -> FLU change flips pitch, yaw, q, r and tau_pitch, tau_yaw together and keeps roll, p and
tau_roll, so every axis keeps MATLAB's signs. Output: body torques; the mixer is applied downstream.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from quad_msgs_py.jit import Fields, controller_kernel, kernel, view1, view2
from quad_mrac.controller_workspace import HEAD, OUT, head_specs
from quad_mrac.attitude_controller_template import AttitudeController
from quad_msgs_py.frames import wrap_angle
from quad_msgs_py.parameters import spec
from quad_msgs_py.state import EULER, BODY_RATES


@dataclass
class AttitudePidParams:
    """ParrotMinidroneHover attitude loop (classic layout), ENU/FLU signs.

    Values: MathWorks' Parrot minidrone model (controllerVars.m)."""
    kp_roll: float = spec(0.01, minimum=0.0, unit="N m/rad", live=True)  # proportional gain of roll
    ki_roll: float = spec(0.01, minimum=0.0, unit="N m/(rad s)", live=True)  # integral gain of roll
    kd_roll: float = spec(0.0028, minimum=0.0, unit="N m/(rad/s)", live=True)  # on the body rate p
    kp_pitch: float = spec(0.013, minimum=0.0, unit="N m/rad", live=True)  # proportional gain of pitch
    ki_pitch: float = spec(0.01, minimum=0.0, unit="N m/(rad s)", live=True)  # integral gain of pitch
    kd_pitch: float = spec(0.002, minimum=0.0, unit="N m/(rad/s)", live=True)  # on the body rate q
    integrator_limit: float = spec(2.0, minimum=0.0, unit="rad s", live=True)  # clamp of the integrator state
    integrator_leak: float = spec(0.001, minimum=0.0, unit="1/s", live=True)  # integrator input e - leak * state
    kp_yaw: float = spec(0.004, minimum=0.0, unit="N m/rad", live=True)  # proportional gain of yaw
    kd_yaw: float = spec(0.0012, minimum=0.0, unit="N m/(rad/s)", live=True)  # on the body rate r


_ANGLE = EULER.start
_RATE = BODY_RATES.start
KP, KI, KD = 0, 1, 2  # columns of the (3, 3) gain array, rows roll, pitch, yaw


@kernel
def pid_attitude_law(state: np.ndarray, command: np.ndarray, gains: np.ndarray, limit: float,
                     leak: float, dt: float, integral: np.ndarray, torque: np.ndarray) -> None:
    """One step of the law of the module docstring: torque (3,) [N m]; integral (3,) in place."""
    for i in range(3):
        e = wrap_angle(command[i] - state[_ANGLE + i])
        torque[i] = gains[i, KP] * e + gains[i, KI] * integral[i] - gains[i, KD] * state[_RATE + i]
        integral[i] = min(max(integral[i] + dt * (e - leak * integral[i]), -limit), limit)


PID = Fields(HEAD)  # the PID's fields after the shared head
GAINS = PID.field("gains")  # (3, 3): kp, ki, kd per roll, pitch, yaw
INTEGRAL = PID.field("integral")  # (3,): integrator states of roll, pitch (yaw unused) [rad s]
CONSTANTS = PID.field("constants")  # (N_CONSTANTS,): the entries below
LIMIT, LEAK, DT = range(3)  # entries of CONSTANTS
N_CONSTANTS = 3


@controller_kernel
def pid_attitude_step(state: np.ndarray, command: np.ndarray, buf: np.ndarray, lay: np.ndarray) -> None:
    """The PID law on its workspace, torques into OUT."""
    c = view1(buf, lay, CONSTANTS)
    pid_attitude_law(state, command, view2(buf, lay, GAINS), c[LIMIT], c[LEAK], c[DT],
                     view1(buf, lay, INTEGRAL), view1(buf, lay, OUT))


class PidAttitudeController(AttitudeController):
    """ParrotMinidroneHover attitude PID, parameters attitude_controller.pid.*.

    Workspace fields: ``gains`` (3 x 3: kp, ki, kd per roll, pitch, yaw), ``integral`` (integrator
    states of roll, pitch; yaw unused) [rad s]."""

    mode: ClassVar[str] = "pid"
    Params = AttitudePidParams
    tuned_fields = ("gains", "constants")

    def build(self):
        p = self.own
        gains = np.array([[p.kp_roll, p.ki_roll, p.kd_roll],
                          [p.kp_pitch, p.ki_pitch, p.kd_pitch],
                          [p.kp_yaw, 0.0, p.kd_yaw]])
        constants = np.zeros(N_CONSTANTS)
        constants[[LIMIT, LEAK, DT]] = p.integrator_limit, p.integrator_leak, self.dt
        return pid_attitude_step, PID.workspace({**head_specs(), "gains": (gains.shape, gains),
                                                 "integral": ((3,), None), "constants": (constants.shape, constants)})
