"""Rotor model and X-frame mixer (FLU body frame).

Rotor i: thrust T_i = b w_i^2 along body +z, drag torque Q_i = k w_i^2 against its spin
(RotorParams; speeds limited to [speed_min, speed_max]). The mixer M gives
[T, tau_roll, tau_pitch, tau_yaw] = M [T_1 .. T_4].

Geometry, from the mixer of MathWorks' Parrot minidrone model (NED/FRD):
tau_pitch_FRD = x_i T_i = -l [1 1 -1 -1] T and tau_roll_FRD = -y_i T_i = -l [1 -1 -1 1] T place the
rotors, in FLU (x forward, y left), at
    rotor 1 rear-right (-l, -l), rotor 2 rear-left (-l, +l),
    rotor 3 front-left (+l, +l), rotor 4 front-right (+l, -l),
with spins (+1, -1, +1, -1) about body +z (rotors 1 and 3 counter-clockwise seen from above).
In FLU a thrust T_i at (x_i, y_i) gives tau_roll = y_i T_i, tau_pitch = -x_i T_i, and the drag torque
on the body is -spin_i k w_i^2 = -spin_i (k / b) T_i about +z: these rows equal the MATLAB rows with
roll kept, pitch and yaw negated (FRD -> FLU), and k/b = 2.4131e-3 m against MATLAB's 2.4137e-3 m.

Gyroscopic speed omega_r of eq (4): the rotors' angular momentum about body +z is
J_r sum(spin_i w_i); Euler's equation then adds -omega x h = (-q, +p, 0) J_r sum(spin_i w_i).
Eq (4) prints (+q omega_r, -p omega_r) J_r, so omega_r = -sum(spin_i w_i): the rotor speeds summed
with the sign of clockwise (seen from above) rotation.
"""
from __future__ import annotations

import math

import numpy as np

from quad_msgs_py.jit import kernel
from quad_msgs_py.vehicle_params import RotorParams

# Rotor positions in units of the arm offset l, FLU (x forward, y left); see the module docstring.
ROTOR_POSITIONS = np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, 1.0], [1.0, -1.0]])


def mixer_matrix(rotor: RotorParams) -> np.ndarray:
    """M (4, 4): [T, tau_roll, tau_pitch, tau_yaw] = M [T_1 .. T_4], FLU."""
    l = rotor.arm_offset
    spin = np.asarray(rotor.spin, dtype=float)
    return np.vstack([np.ones(4),
                      l * ROTOR_POSITIONS[:, 1],
                      -l * ROTOR_POSITIONS[:, 0],
                      -spin * rotor.torque_coefficient / rotor.thrust_coefficient])


def mixer_inverse(rotor: RotorParams) -> np.ndarray:
    """M^-1 (4, 4): rotor thrusts from [T, tau_roll, tau_pitch, tau_yaw]."""
    return np.linalg.inv(mixer_matrix(rotor))


def thrust_limits(rotor: RotorParams) -> tuple[float, float]:
    """(b speed_min^2, b speed_max^2): the thrust range of one rotor [N]."""
    b = rotor.thrust_coefficient
    return b * rotor.speed_min ** 2, b * rotor.speed_max ** 2


@kernel
def rotor_speeds_from_wrench(wrench: np.ndarray, mixer_inv: np.ndarray, thrust_coefficient: float,
                             thrust_min: float, thrust_max: float, thrusts: np.ndarray,
                             speeds: np.ndarray) -> None:
    """Motor command: wrench (T, tau_roll, tau_pitch, tau_yaw) -> rotor thrusts M^-1 wrench clamped to
    [thrust_min, thrust_max] into ``thrusts`` (4,) [N] -> speeds sqrt(T_i / b) into ``speeds`` (4,)
    [rad/s]. thrust_min must be >= 0."""
    clamped_thrusts(wrench, mixer_inv, thrust_min, thrust_max, thrusts)
    for i in range(4):
        speeds[i] = math.sqrt(thrusts[i] / thrust_coefficient)


@kernel
def clamped_thrusts(wrench: np.ndarray, mixer_inv: np.ndarray, thrust_min: float, thrust_max: float,
                    thrusts: np.ndarray) -> None:
    """The rotor thrusts M^-1 wrench, each clamped to [thrust_min, thrust_max], into ``thrusts`` (4,) [N]."""
    for i in range(4):
        t = (mixer_inv[i, 0] * wrench[0] + mixer_inv[i, 1] * wrench[1]
             + mixer_inv[i, 2] * wrench[2] + mixer_inv[i, 3] * wrench[3])
        thrusts[i] = min(max(t, thrust_min), thrust_max)


@kernel
def rotor_thrust(speed: float, speed_min: float, speed_max: float, thrust_coefficient: float) -> tuple:
    """(w, b w^2): a rotor's speed ``speed`` clamped to [speed_min, speed_max] [rad/s] and the thrust
    it gives at it [N]."""
    w = min(max(speed, speed_min), speed_max)
    return w, thrust_coefficient * w * w


@kernel
def wrench_from_rotor_speeds(speeds: np.ndarray, speed_min: float, speed_max: float, mixer: np.ndarray,
                             thrust_coefficient: float, spin: np.ndarray, efficiency: np.ndarray,
                             wrench: np.ndarray) -> float:
    """Plant: rotor speeds [rad/s], clamped to [speed_min, speed_max], -> wrench (T, tau_roll,
    tau_pitch, tau_yaw) = M diag(efficiency) b w^2 into ``wrench`` (4,) [N, N m]; returns the
    gyroscopic speed omega_r = -sum(spin_i w_i) of eq (4) [rad/s]. ``efficiency`` (4,) [-]: the share
    of its thrust (and drag torque) each rotor delivers, 1 = intact (ours: the article has 1)."""
    for j in range(4):
        wrench[j] = 0.0
    gyro_speed = 0.0
    for i in range(4):
        w, thrust = rotor_thrust(speeds[i], speed_min, speed_max, thrust_coefficient)
        t = efficiency[i] * thrust
        for j in range(4):
            wrench[j] += mixer[j, i] * t
        gyro_speed -= spin[i] * w
    return gyro_speed
