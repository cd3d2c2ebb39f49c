"""`pid_nn`: the ParrotMinidroneHover PID augmented with the same NN compensator, u = u_pid - Delta_hat.

The article's last comparison (Figs 15-16): the NN (13) with the laws (21) and Case I inputs, its
error e_ref taken against the same reference model (12) as the MRAC; only the baseline differs.
"""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from quad_msgs_py.jit import controller_kernel, view1
from quad_mrac.controller_workspace import OUT
from quad_mrac.mrac_law import (MRAC, NN_INPUTS_WITH_CONTROL, TUNED_FIELDS, U, U_BASE, MracSetup, mrac_step,
                                mrac_workspace)
from quad_mrac.position_controller_template import PositionController
from quad_mrac.position_controllers.mrac import position_inputs
from quad_mrac.position_controllers.pid import PidPositionController, declare_pid_fields, pid_fields, pid_position_law

PID_NN, COEFFICIENTS, VELOCITY, ATTITUDE = declare_pid_fields(MRAC)  # the PID's fields after the MRAC ones


@controller_kernel
def pid_nn_step(state: np.ndarray, reference: np.ndarray, buf: np.ndarray, lay: np.ndarray) -> None:
    """u_base = the PID's u, then the MRAC step with the NN, u into OUT."""
    pid_position_law(state, reference, view1(buf, lay, COEFFICIENTS), view1(buf, lay, VELOCITY),
                     view1(buf, lay, ATTITUDE), view1(buf, lay, U_BASE))
    position_inputs(state, reference, buf, lay)
    mrac_step(buf, lay)
    view1(buf, lay, OUT)[:] = view1(buf, lay, U)


class PidNnPositionController(PositionController):
    """PID baseline (the `pid` mode's law) + NN compensator."""

    mode: ClassVar[str] = "pid_nn"
    uses_nn: ClassVar[bool] = True
    tuned_fields = (*TUNED_FIELDS, "theta", "coefficients")  # theta: unused (the PID is the baseline)

    def build(self):
        p = self.params
        setup = MracSetup(axes=3, dt=self.dt, reference_model=p.reference_model,
                          lyapunov_q=p.lyapunov_q, nn=p.nn, n_nn_inputs=NN_INPUTS_WITH_CONTROL,
                          case2=None, external_baseline=True, gravity=p.gravity)
        return pid_nn_step, mrac_workspace(setup, PID_NN, pid_fields(p, p.modes[PidPositionController.mode]))
