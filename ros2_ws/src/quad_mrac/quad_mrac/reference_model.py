"""Reference model of eq (12): one second-order system per axis.

x_ref' = A_ref x_ref + B_ref r, A_ref = I_n (x) [[0, 1], [a0, a1]], B_ref = I_n (x) [0, omega_n^2],
a0 = -omega_n^2, a1 = -2 zeta omega_n, state ordered (pos_1, vel_1, pos_2, vel_2, ...).
"""
from __future__ import annotations

import numpy as np

from quad_msgs_py.jit import kernel


def reference_model_matrices(omega_n: float, damping: float, axes: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(A_ref (2n x 2n), B_ref (2n x n)) of eq (12)."""
    a_axis = np.array([[0.0, 1.0], [-omega_n**2, -2.0 * damping * omega_n]])
    b_axis = np.array([[0.0], [omega_n**2]])
    return np.kron(np.eye(axes), a_axis), np.kron(np.eye(axes), b_axis)


@kernel
def linear_step(x: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray, dt: float,
                scratch: np.ndarray) -> None:
    """One forward-Euler step of x' = A x + B r, in place (eq 12 for the reference model)."""
    n = x.shape[0]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += a[i, j] * x[j]
        for j in range(r.shape[0]):
            acc += b[i, j] * r[j]
        scratch[i] = acc
    for i in range(n):
        x[i] += dt * scratch[i]
