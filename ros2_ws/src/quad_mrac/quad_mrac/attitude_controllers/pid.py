"""`pid`: the attitude loop of MathWorks' ParrotMinidroneHover (classic layout; see
../shared/reference/parrot_mambo.md), in FLU.

Per axis (roll, pitch, yaw): tau = kp e + ki s - kd omega, e = wrap(angle_d - angle) in [-pi, pi),
omega the body rate (p, q, r). The integrator s is MATLAB's forward Euler with leak and clamp:
the output uses s_k, then s_{k+1} = clamp(s_k + dt (e_k - leak s_k), +-limit), at the controller dt
(MATLAB runs it at 200 Hz; we run it at attitude_rate). Yaw is a PD (ki = 0).
The NED -> FLU change flips pitch, yaw, q, r and tau_pitch, tau_yaw together and keeps roll, p and
tau_roll, so every axis keeps MATLAB's signs. Output: body torques; the mixer is applied downstream.
"""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from quad_msgs_py.jit import kernel
from quad_mrac.attitude_controller_template import (AttitudeController, AttitudeControllerParams,
                                                    AttitudeTelemetry)
from quad_msgs_py.frames import wrap_angle
from quad_sim.state import EULER, BODY_RATES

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


class PidAttitudeController(AttitudeController):
    """ParrotMinidroneHover attitude PID, parameters AttitudeControllerParams.pid."""

    mode: ClassVar[str] = "pid"

    def __init__(self, params: AttitudeControllerParams) -> None:
        super().__init__(params)
        p = params.pid
        self.gains = np.array([[p.kp_roll, p.ki_roll, p.kd_roll],
                               [p.kp_pitch, p.ki_pitch, p.kd_pitch],
                               [p.kp_yaw, 0.0, p.kd_yaw]])
        self.integral = np.zeros(3)  # integrator states of roll, pitch (yaw unused) [rad s]
        self.torque = np.zeros(3)
        self._telemetry = AttitudeTelemetry(torque=self.torque, x_ref=np.zeros(6), delta_hat=np.zeros(3))

    def update(self, state: np.ndarray, command: np.ndarray) -> np.ndarray:
        pid_attitude_law(state, command, self.gains, self.params.pid.integrator_limit,
                         self.params.pid.integrator_leak, self.dt, self.integral, self.torque)
        return self.torque

    def telemetry(self) -> AttitudeTelemetry:
        return self._telemetry
