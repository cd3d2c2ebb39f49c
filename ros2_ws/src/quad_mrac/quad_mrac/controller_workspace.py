"""The workspace layout every controller kernel shares: its outputs and telemetry first.

A controller is a step kernel plus one quad_msgs_py.jit.Workspace. The first fields are the same for
every position and attitude controller, so a node, the offline lockstep and the recorder read any
controller's output and telemetry without knowing which law it runs.
"""
from __future__ import annotations

import numpy as np

from quad_msgs_py.jit import Workspace

# Field indices of the shared head of every controller workspace.
OUT, DELTA, X_REF, E_REF, NORMS, THETA = range(6)
N_SHARED = 6


def controller_workspace(theta: np.ndarray | None = None) -> Workspace:
    """A Workspace with the shared head declared: OUT (3: u [m/s^2] or torque [N m]), DELTA (3: NN
    output), X_REF (6: reference-model state), E_REF (6: x_p - x_ref), NORMS (2: ||W||, ||V||),
    THETA (Case II gains, 9 x 3, or 0 x 3). Add the law's own fields after these, then build()."""
    ws = Workspace()
    ws.add("out", (3,))
    ws.add("delta", (3,))
    ws.add("x_ref", (6,))
    ws.add("e_ref", (6,))
    ws.add("norms", (2,))
    theta = np.zeros((0, 3)) if theta is None else theta
    ws.add("theta", theta.shape, theta)
    return ws
