"""Rigid-body kinematics of eqs (2)-(3) that plant and controllers share (numba kernels).

R (body -> world) and J (Euler rates from body rates) of eq (2), and the inertial velocity R V^b of
eq (3). The plant integrates with them (quad_sim.dynamics); controllers use them on the measured
state, so they live in the vocabulary rather than in the plant.
"""
from __future__ import annotations

import math

import numpy as np

from quad_msgs_py.jit import kernel


@kernel
def rotation_entries(roll: float, pitch: float, yaw: float) -> tuple:
    """R of eq (2), body -> world, Rz(yaw) Ry(pitch) Rx(roll), as a row-major 9-tuple."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return (cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy,
            cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy,
            -sp, sr * cp, cr * cp)


@kernel
def euler_rate_entries(roll: float, pitch: float) -> tuple:
    """J of eq (2), xi_dot = J omega^b, as a row-major 9-tuple (singular at pitch = +-pi/2)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, tp = math.cos(pitch), math.tan(pitch)
    return (1.0, sr * tp, cr * tp,
            0.0, cr, -sr,
            0.0, sr / cp, cr / cp)


@kernel
def rotation_matrix(roll: float, pitch: float, yaw: float, out: np.ndarray) -> None:
    """R of eq (2) into ``out`` (3, 3)."""
    e = rotation_entries(roll, pitch, yaw)
    for i in range(3):
        for j in range(3):
            out[i, j] = e[3 * i + j]


@kernel
def euler_rate_matrix(roll: float, pitch: float, out: np.ndarray) -> None:
    """J of eq (2) into ``out`` (3, 3)."""
    e = euler_rate_entries(roll, pitch)
    for i in range(3):
        for j in range(3):
            out[i, j] = e[3 * i + j]


@kernel
def inertial_velocity(state: np.ndarray, out: np.ndarray) -> None:
    """(X_dot, Y_dot, Z_dot) = R V^b (eq 3, left) into ``out`` (3,) [m/s], world frame."""
    e = rotation_entries(state[3], state[4], state[5])
    u, v, w = state[6], state[7], state[8]
    out[0] = e[0] * u + e[1] * v + e[2] * w
    out[1] = e[3] * u + e[4] * v + e[5] * w
    out[2] = e[6] * u + e[7] * v + e[8] * w


@kernel
def world_acceleration(state: np.ndarray, specific_force: np.ndarray, gravity: float, out: np.ndarray) -> None:
    """a = R f - g e3 into ``out`` (3,) [m/s^2], world frame (e3 up): the acceleration an
    accelerometer's specific force f (body) [m/s^2] means, R of ``state``'s attitude."""
    e = rotation_entries(state[3], state[4], state[5])
    for i in range(3):
        out[i] = e[3 * i] * specific_force[0] + e[3 * i + 1] * specific_force[1] + e[3 * i + 2] * specific_force[2]
    out[2] -= gravity
