"""The attitude controller's last stage: collective thrust and body torques -> motor command.

Rotor thrusts = M^-1 [T, tau] clamped to the rotor range, speeds = sqrt(T_i / b) (quad_sim.rotor:
the same geometry the plant uses, as the controller's nominal knowledge of the airframe).
"""
from __future__ import annotations

import numpy as np

from quad_sim.rotor import mixer_inverse, rotor_speeds_from_wrench, thrust_limits
from quad_sim.vehicle_params import RotorParams


class MotorMixer:
    """``mix`` fills ``speeds`` [rad/s] and ``thrusts`` [N] (4,) in place; allocation-free."""

    def __init__(self, rotor: RotorParams) -> None:
        self._inverse = mixer_inverse(rotor)
        self._b = rotor.thrust_coefficient
        self._t_min, self._t_max = thrust_limits(rotor)
        self.wrench = np.zeros(4)
        self.speeds = np.zeros(4)
        self.thrusts = np.zeros(4)

    def mix(self, thrust: float, torque: np.ndarray) -> None:
        """Motor command for collective thrust [N] and body torques (3,) [N m]."""
        w = self.wrench
        w[0] = thrust
        w[1:4] = torque
        rotor_speeds_from_wrench(w, self._inverse, self._b, self._t_min, self._t_max,
                                 self.thrusts, self.speeds)
