"""The inertial sensors of the plant (ours): the accelerometer of /quad/imu and the rotor-speed
sensors of /quad/rotor_speeds, which the INDI modes read (Tal and Karaman, IEEE TCST 2021: a
measured specific force and measured rotor speeds).

The accelerometer integrates over the tick, as an IMU's delta-velocity output does: the sample of
tick k + 1 is the specific force f = R^T ((V_k+1 - V_k) / dt + g e3) of the tick [t_k, t_k+1)
just integrated (V = R V^b the world velocity, after the ground's contact, so the ground's push is
felt; e3 up: at rest f = +g e3), resolved in the body at t_k+1, plus a constant bias and white
noise per axis. The rotor speeds are those the plant applied over the same tick (after the speed
limits and the motor lag). Both come with the odometry of tick k + 1, stamped t_k+1; tick 0 has
zeros (nothing was integrated yet). The odometry's noise, bias and delay (quad_sim.effects) do not
apply to them; /quad/imu's angular_velocity is the odometry's body rates, as /quad/odom carries them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quad_msgs_py.jit import kernel
from quad_msgs_py.kinematics import inertial_velocity, rotation_entries
from quad_msgs_py.parameters import spec


@dataclass
class ImuParams:
    """The accelerometer and rotor-speed sensors (ours; all off: the article has none)."""
    publish: bool = spec(False)  # publish /quad/imu and /quad/rotor_speeds every tick (the INDI modes read them)
    accel_bias: tuple[float, ...] = spec((0.0, 0.0, 0.0), length=3, unit="m/s^2")  # added to the specific force, body
    accel_sigma: tuple[float, ...] = spec((0.0, 0.0, 0.0), length=3, minimum=0.0, unit="m/s^2")  # white noise, body, per sample

    @property
    def noisy(self) -> bool:
        return any(s > 0.0 for s in self.accel_sigma)


@kernel
def specific_force(state: np.ndarray, velocity_before: np.ndarray, dt: float, gravity: float,
                   bias: np.ndarray, sigma: np.ndarray, noise: np.ndarray, out: np.ndarray) -> None:
    """The accelerometer's sample (3,) [m/s^2] into ``out``: R^T ((V - V_before) / dt + g e3) + bias
    + sigma * noise, R and V of ``state`` (the tick's end), ``velocity_before`` the world velocity
    at its start; then ``velocity_before`` holds V (the next tick's start)."""
    inertial_velocity(state, out)  # V, until the sample replaces it
    a0 = (out[0] - velocity_before[0]) / dt
    a1 = (out[1] - velocity_before[1]) / dt
    a2 = (out[2] - velocity_before[2]) / dt + gravity
    velocity_before[:] = out
    e = rotation_entries(state[3], state[4], state[5])
    for i in range(3):  # R^T a: column i of R
        out[i] = e[i] * a0 + e[3 + i] * a1 + e[6 + i] * a2 + bias[i] + sigma[i] * noise[i]
