"""The workspace layout every controller kernel shares: its outputs and telemetry first.

A controller is a step kernel plus one quad_msgs_py.jit.Workspace. The first fields are the same for
every position and attitude controller, so a node, the offline lockstep and the recorder read any
controller's output and telemetry without knowing which law it runs. A law declares its own fields
after these with ``Fields(HEAD)`` and builds its workspace from ``{**head_specs(), **its specs}``.
:func:`retune` applies a change of live parameters to a running controller (ours).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from quad_msgs_py.jit import Fields

HEAD = Fields()
OUT = HEAD.field("out")  # (3,): u [m/s^2] or torque [N m]
DELTA = HEAD.field("delta")  # (3,): NN output Delta_hat
X_REF = HEAD.field("x_ref")  # (6,): reference-model state
E_REF = HEAD.field("e_ref")  # (6,): x_p - x_ref
NORMS = HEAD.field("norms")  # (2,): ||W_hat||_F, ||V_hat||_F
THETA = HEAD.field("theta")  # (9, 3): Case II gains, or (0, 3)
# (7,): what a mode measures beyond the odometry (its class's ``measures``), written before its step
# by the node (decoded) and the offline loop (the simulator's outputs); zeros for a mode that measures none
SENSED = HEAD.field("sensed")
SENSED_FORCE = slice(0, 3)  # of SENSED: the specific force of /quad/imu, body [m/s^2]
SENSED_SPEEDS = slice(3, 7)  # of SENSED: the rotor speeds of /quad/rotor_speeds [rad/s]


def head_specs(theta: np.ndarray | None = None) -> dict[str, tuple[tuple[int, ...], np.ndarray | None]]:
    """(shape, initial value) of the head's fields; ``theta``: the Case II gains, if any."""
    theta = np.zeros((0, 3)) if theta is None else theta
    return {"out": ((3,), None), "delta": ((3,), None), "x_ref": ((6,), None), "e_ref": ((6,), None),
            "norms": ((2,), None), "theta": (theta.shape, theta), "sensed": ((7,), None)}


def retune(controller: Any, params: Any) -> None:
    """Give a running position or attitude controller new parameters at a tick boundary: the
    workspace fields its class names in ``tuned_fields`` (those computed from parameters alone:
    gains, design matrices) are rebuilt from ``params``; every other field (weights, reference-model
    and integrator states, the previous u) carries on. Only live parameters may differ from the
    running ones (quad_msgs_py.parameters ``live``; the rest fix shapes and modes). The node and the
    offline runner apply a change with this one function."""
    fresh = type(controller)(params, controller.rates)
    for name in controller.tuned_fields:
        controller.ws[name][...] = fresh.ws[name]
    controller.params, controller.own = params, fresh.own
