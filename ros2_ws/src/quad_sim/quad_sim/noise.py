"""Seeded Gaussian numbers for the plant: one kernel, so the graph and the offline runner draw the
same ones (ours).

Counter-based: the j-th normal of tick k in stream s is a pure function of (seed, s, k, j), no
generator state, so the simulator node and the offline lockstep, which call the same tick kernel,
agree bit for bit whatever the order of calls (numpy's and numba's np.random streams differ).
Uniforms are SplitMix64 outputs at position ``counter`` of the sequence keyed by (seed, stream)
(Steele, Lea & Flood 2014: the 64-bit finaliser of x_n = key + n * 0x9E3779B97F4A7C15), the
53 high bits scaled to [0, 1); normals come in pairs from the Box-Muller transform.
"""
from __future__ import annotations

import math

import numpy as np

from quad_msgs_py.jit import kernel

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TWO_M53 = 1.0 / 9007199254740992.0  # 2^-53
PAIRS_PER_TICK = 8  # normals of one tick and stream: at most 2 * PAIRS_PER_TICK

# Streams: independent sequences of one seed.
TURBULENCE = 1
SENSORS = 2
TURBULENCE_START = 3  # the stationary initial state of the Dryden filters
ACCELEROMETER = 4  # the accelerometer's white noise (quad_sim.imu)


@kernel
def mix64(z: np.uint64) -> np.uint64:
    """SplitMix64's output function (a bijection of 64-bit words)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@kernel
def uniform(key: np.uint64, counter: np.uint64) -> float:
    """U[0, 1): the 53 high bits of SplitMix64 at position ``counter`` of the sequence ``key``."""
    return float(mix64(key + (counter + np.uint64(1)) * _GAMMA) >> _S11) * _TWO_M53


@kernel
def stream_key(seed: float, stream: int) -> np.uint64:
    """The key of one stream of a seed (an integer < 2^53 held as float64)."""
    return mix64(np.uint64(seed) * _GAMMA + np.uint64(stream))


@kernel
def normals(seed: float, stream: int, tick: int, out: np.ndarray) -> None:
    """Standard normals into ``out`` (at most 2 PAIRS_PER_TICK), the ones of ``tick`` in ``stream``:
    Box-Muller on uniform pairs (u1 in (0, 1], so the logarithm is finite)."""
    key = stream_key(seed, stream)
    base = np.uint64(tick) * np.uint64(2 * PAIRS_PER_TICK)
    n = out.shape[0]
    for pair in range((n + 1) // 2):
        u1 = 1.0 - uniform(key, base + np.uint64(2 * pair))
        u2 = uniform(key, base + np.uint64(2 * pair + 1))
        radius = math.sqrt(-2.0 * math.log(u1))
        angle = 2.0 * math.pi * u2
        out[2 * pair] = radius * math.cos(angle)
        if 2 * pair + 1 < n:
            out[2 * pair + 1] = radius * math.sin(angle)
