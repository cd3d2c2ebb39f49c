"""MRAC position controllers: `baseline` (17) alone, `case1` (17) + NN (13)/(21), `case2` the
adjustable baseline (18) with (22) + NN, on the plant representation (11) with
x_p = [X, X_dot, Y, Y_dot, Z, Z_dot] and r = [X_d, Y_d, Z_d].
"""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from quad_msgs_py.jit import kernel, view1
from quad_mrac.mrac_law import NN_INPUTS_WITH_CONTROL, NN_INPUTS_WITHOUT_CONTROL, R, U, X_NN, X_P
from quad_mrac.mrac_law import MracLaw, MracSetup, mrac_step, nn_inputs
from quad_mrac.position_controller_template import (PositionController, PositionControllerParams,
                                                    PositionTelemetry)
from quad_sim.dynamics import inertial_velocity


@kernel
def position_inputs(state: np.ndarray, reference: np.ndarray, include_control: bool,
                    buf: np.ndarray, lay: np.ndarray) -> None:
    """x_p of (11) (world velocity R V^b), r = (X_d, Y_d, Z_d) and x_nn into a MracLaw workspace."""
    x_p, r = view1(buf, lay, X_P), view1(buf, lay, R)
    velocity = np.empty(3)
    inertial_velocity(state, velocity)
    for axis in range(3):
        x_p[2 * axis] = state[axis]
        x_p[2 * axis + 1] = velocity[axis]
        r[axis] = reference[axis]
    nn_inputs(state, view1(buf, lay, U), include_control, view1(buf, lay, X_NN))


@kernel
def position_mrac_step(state: np.ndarray, reference: np.ndarray, include_control: bool,
                       buf: np.ndarray, lay: np.ndarray) -> None:
    """Inputs, then the MRAC step (one kernel call per tick)."""
    position_inputs(state, reference, include_control, buf, lay)
    mrac_step(buf, lay)


class MracPositionController(PositionController):
    """Case I: time-invariant baseline (17) plus the NN compensator with the laws (21)."""

    mode: ClassVar[str] = "case1"
    uses_nn: ClassVar[bool] = True
    adjustable_baseline: ClassVar[bool] = False
    nn_sees_control: ClassVar[bool] = True  # Case I's x_nn includes u (12 inputs), Case II's not (9)

    def __init__(self, params: PositionControllerParams) -> None:
        super().__init__(params)
        self.law = MracLaw(MracSetup(
            axes=3, dt=self.dt, reference_model=params.reference_model,
            lyapunov_q=params.lyapunov_q, nn=params.nn if self.uses_nn else None,
            n_nn_inputs=NN_INPUTS_WITH_CONTROL if self.nn_sees_control else NN_INPUTS_WITHOUT_CONTROL,
            case2=params.case2 if self.adjustable_baseline else None,
            external_baseline=False))
        ws = self.law.ws
        self._telemetry = PositionTelemetry(delta_hat=ws["delta"], x_ref=ws["x_ref"], e_ref=ws["e"],
                                            norms=ws["norms"],
                                            theta=ws["theta"].reshape(-1) if self.adjustable_baseline
                                            else np.zeros(0))

    def update(self, state: np.ndarray, reference: np.ndarray) -> np.ndarray:
        ws = self.law.ws
        position_mrac_step(state, reference, self.nn_sees_control, ws.buf, ws.layout)
        return ws["u"]

    def telemetry(self) -> PositionTelemetry:
        return self._telemetry


class BaselinePositionController(MracPositionController):
    """The baseline (17) alone: the article's system "without compensator"."""
    mode = "baseline"
    uses_nn = False


class Case2PositionController(MracPositionController):
    """Case II: adjustable baseline (18) with theta, V, W adjusted by (22); 9 NN inputs."""
    mode = "case2"
    adjustable_baseline = True
    nn_sees_control = False
