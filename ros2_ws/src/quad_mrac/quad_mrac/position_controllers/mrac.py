"""MRAC position controllers: `baseline` (17) alone, `case1` (17) + NN (13)/(21), `case2` the
adjustable baseline (18) with (22) + NN, on the plant representation (11) with
x_p = [X, X_dot, Y, Y_dot, Z, Z_dot] and r = [X_d, Y_d, Z_d].
"""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from quad_msgs_py.jit import controller_kernel, kernel, view1
from quad_mrac.controller_workspace import OUT, SENSED, SENSED_FORCE
from quad_mrac.mrac_law import (CONCURRENT, GAINS, GRAVITY, MEASURED, NN_INPUTS_WITH_CONTROL, NN_INPUTS_WITHOUT_CONTROL,
                                R, SCRATCH, TUNED_FIELDS, U, X_P, MracSetup, mrac_step, mrac_workspace, nn_inputs)
from quad_mrac.position_controller_template import AdaptiveBaselineParams, PositionController
from quad_msgs_py.kinematics import inertial_velocity, world_acceleration


@kernel
def position_inputs(state: np.ndarray, reference: np.ndarray, buf: np.ndarray, lay: np.ndarray) -> None:
    """x_p of (11) (world velocity R V^b, eq 3), r = (X_d, Y_d, Z_d) and x_nn into the workspace;
    for concurrent learning the measured acceleration R f - g e3 of the accelerometer's specific
    force f (the tick before, quad_sim.imu) into MEASURED."""
    x_p, r, velocity = view1(buf, lay, X_P), view1(buf, lay, R), view1(buf, lay, SCRATCH)
    inertial_velocity(state, velocity)
    for axis in range(3):
        x_p[2 * axis] = state[axis]
        x_p[2 * axis + 1] = velocity[axis]
        r[axis] = reference[axis]
    nn_inputs(state, buf, lay)
    gains = view1(buf, lay, GAINS)
    if gains[CONCURRENT] != 0.0:
        world_acceleration(state, view1(buf, lay, SENSED)[SENSED_FORCE], gains[GRAVITY], view1(buf, lay, MEASURED))


@controller_kernel
def position_mrac_step(state: np.ndarray, reference: np.ndarray, buf: np.ndarray, lay: np.ndarray) -> None:
    """Inputs, the MRAC step, u into OUT."""
    position_inputs(state, reference, buf, lay)
    mrac_step(buf, lay)
    view1(buf, lay, OUT)[:] = view1(buf, lay, U)


class MracPositionController(PositionController):
    """Case I: time-invariant baseline (17) plus the NN compensator with the laws (21)."""

    mode: ClassVar[str] = "case1"
    uses_nn: ClassVar[bool] = True
    adjustable_baseline: ClassVar[bool] = False
    nn_sees_control: ClassVar[bool] = True  # Case I's x_nn includes u (12 inputs), Case II's not (9)
    tuned_fields = (*TUNED_FIELDS, "theta")  # theta = [k_x k_r]' of (17), from the reference model

    def setup(self) -> MracSetup:
        p = self.params
        return MracSetup(
            axes=3, dt=self.dt, reference_model=p.reference_model, lyapunov_q=p.lyapunov_q,
            nn=p.nn if self.uses_nn else None,
            n_nn_inputs=NN_INPUTS_WITH_CONTROL if self.nn_sees_control else NN_INPUTS_WITHOUT_CONTROL,
            case2=self.own if self.adjustable_baseline else None, gravity=p.gravity)

    def build(self):
        return position_mrac_step, mrac_workspace(self.setup())


class BaselinePositionController(MracPositionController):
    """The baseline (17) alone: the article's system "without compensator"."""
    mode = "baseline"
    uses_nn = False


class Case2PositionController(MracPositionController):
    """Case II: adjustable baseline (18) with theta, V, W adjusted by (22); 9 NN inputs."""
    mode = "case2"
    Params = AdaptiveBaselineParams
    adjustable_baseline = True
    nn_sees_control = False
    tuned_fields = TUNED_FIELDS  # theta is adapted by (22): state
