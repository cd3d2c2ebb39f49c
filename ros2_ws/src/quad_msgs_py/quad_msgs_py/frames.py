"""Frames and attitude representations on the wire (plain numba kernels, no rclpy).

Messages carry attitude as a unit quaternion (x, y, z, w) in ENU/FLU, while the article's model and
controllers work with Euler angles (roll, pitch, yaw), R = Rz(yaw) Ry(pitch) Rx(roll) (eq 2).
The offline runner passes every attitude through the same two conversions the message codecs use,
so both paths see bit-identical numbers.
"""
from __future__ import annotations

import math

import numpy as np

from quad_msgs_py.jit import kernel

WORLD_FRAME = "world"  # ENU, Z up
BODY_FRAME = "base_link"  # FLU


@kernel
def wrap_angle(angle: float) -> float:
    """angle in [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@kernel
def quaternion_from_euler(roll: float, pitch: float, yaw: float, out: np.ndarray) -> None:
    """(x, y, z, w) of Rz(yaw) Ry(pitch) Rx(roll) into ``out`` (4,)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    out[0] = sr * cp * cy - cr * sp * sy
    out[1] = cr * sp * cy + sr * cp * sy
    out[2] = cr * cp * sy - sr * sp * cy
    out[3] = cr * cp * cy + sr * sp * sy


@kernel
def euler_from_quaternion(x: float, y: float, z: float, w: float, out: np.ndarray) -> None:
    """(roll, pitch, yaw) of a unit quaternion into ``out`` (3,); pitch in [-pi/2, pi/2]."""
    out[0] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    out[1] = math.asin(s)
    out[2] = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@kernel
def through_quaternion(euler: np.ndarray, scratch: np.ndarray) -> None:
    """Replace the Euler angles ``euler`` (3,) in place by what a receiver decodes from the
    quaternion a sender encodes (the odometry and reference round trip); scratch: (4,)."""
    quaternion_from_euler(euler[0], euler[1], euler[2], scratch)
    euler_from_quaternion(scratch[0], scratch[1], scratch[2], scratch[3], euler)


@kernel
def yaw_through_quaternion(yaw: float) -> float:
    """The yaw setpoint a receiver decodes from quaternion(0, 0, yaw) (the reference round trip)."""
    q = np.empty(4)
    e = np.empty(3)
    quaternion_from_euler(0.0, 0.0, yaw, q)
    euler_from_quaternion(q[0], q[1], q[2], q[3], e)
    return e[2]
