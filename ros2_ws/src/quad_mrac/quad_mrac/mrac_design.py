"""Design-time MRAC quantities: plant matrices of (11), baseline gains of (17), P of the Lyapunov eq.

Computed once at start (numpy/scipy), never typed in: k_x = -B_p^+ (A_p - A_ref), k_r = B_p^+ B_ref.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_lyapunov


def double_integrator(axes: int = 3, input_gain: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(A_p, B_p) of eq (11): A_p = I (x) [[0, 1], [0, 0]], B_p = (input_gain I) (x) [0, 1]'.

    input_gain = 1 is Case I (9); Case II (10) has the unknown m_bar/m (only its sign is used)."""
    a = np.kron(np.eye(axes), np.array([[0.0, 1.0], [0.0, 0.0]]))
    b = np.kron(input_gain * np.eye(axes), np.array([[0.0], [1.0]]))
    return a, b


def baseline_gains(a_p: np.ndarray, b_p: np.ndarray, a_ref: np.ndarray,
                   b_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k_x, k_r) of eq (17) with the Moore-Penrose pseudo-inverse of B_p."""
    b_pinv = np.linalg.pinv(b_p)
    return -b_pinv @ (a_p - a_ref), b_pinv @ b_ref


def lyapunov_p(a_ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """P = P' > 0 solving A_ref' P + P A_ref = -Q (Theorems 1 and 2)."""
    # scipy solves A X + X A^H = Q; with A = A_ref' this is A_ref' P + P A_ref = -Q.
    p = solve_continuous_lyapunov(a_ref.T, -q)
    return 0.5 * (p + p.T)
