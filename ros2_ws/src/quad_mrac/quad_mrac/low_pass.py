"""A second-order Butterworth low-pass filter, one biquad per channel (the INDI modes' filter).

Tal and Karaman (IEEE TCST 2021) pass every measurement an incremental law compares (the specific
force and the thrust of the rotor speeds; the angular acceleration and the moment of the rotor
speeds) through one and the same low-pass filter, so the increments compare signals of equal delay.
Ours: the discretization, the bilinear transform with the cut-off prewarped,

    K = tan(pi f_c / f_s),  n = 1 / (1 + sqrt(2) K + K^2),
    b0 = b2 = K^2 n,  b1 = 2 b0,  a1 = 2 (K^2 - 1) n,  a2 = (1 - sqrt(2) K + K^2) n,
    y_k = b0 x_k + b1 x_k-1 + b2 x_k-2 - a1 y_k-1 - a2 y_k-2   (run as direct form II transposed),

and the start: each channel starts at rest at its first input (y_0 = x_0), so the filter adds no
transient of its own.
"""
from __future__ import annotations

import math

import numpy as np

from quad_msgs_py.jit import kernel

B0, B1, B2, A1, A2 = range(5)
N_COEFFICIENTS = 5


def butterworth(cutoff: float, rate: float) -> np.ndarray:
    """The coefficients (b0, b1, b2, a1, a2) for a cut-off ``cutoff`` [Hz] at the sample rate ``rate``
    [Hz] (cutoff < rate / 2)."""
    k = math.tan(math.pi * cutoff / rate)
    n = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    b0 = k * k * n
    return np.array([b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) * n, (1.0 - math.sqrt(2.0) * k + k * k) * n])


@kernel
def low_pass(x: np.ndarray, c: np.ndarray, memory: np.ndarray, start: bool, y: np.ndarray) -> None:
    """One sample of every channel: ``x`` (n,) in, ``y`` (n,) out; ``memory`` (n, 2) the channels'
    states, which ``start`` sets to rest at ``x`` first."""
    for i in range(x.shape[0]):
        if start:
            memory[i, 0] = (1.0 - c[B0]) * x[i]
            memory[i, 1] = (c[B2] - c[A2]) * x[i]
        out = c[B0] * x[i] + memory[i, 0]
        memory[i, 0] = c[B1] * x[i] - c[A1] * out + memory[i, 1]
        memory[i, 1] = c[B2] * x[i] - c[A2] * out
        y[i] = out
