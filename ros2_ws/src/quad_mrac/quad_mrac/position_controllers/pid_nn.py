"""`pid_nn`: the ParrotMinidroneHover PID augmented with the same NN compensator, u = u_pid - Delta_hat.

The article's last comparison (Figs 15-16): the NN (13) with the laws (21) and Case I inputs, its
error e_ref taken against the same reference model (12) as the MRAC; only the baseline differs.
"""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from quad_mrac.mrac_law import NN_INPUTS_WITH_CONTROL, MracLaw, MracSetup
from quad_mrac.position_controller_template import (PositionController, PositionControllerParams,
                                                    PositionTelemetry)
from quad_mrac.position_controllers.mrac import position_mrac_step
from quad_mrac.position_controllers.pid import PidPositionController


class PidNnPositionController(PositionController):
    """PID baseline (the `pid` mode's law) + NN compensator."""

    mode: ClassVar[str] = "pid_nn"

    def __init__(self, params: PositionControllerParams) -> None:
        super().__init__(params)
        self.pid = PidPositionController(params)
        self.law = MracLaw(MracSetup(axes=3, dt=self.dt, reference_model=params.reference_model,
                                     lyapunov_q=params.lyapunov_q, nn=params.nn,
                                     n_nn_inputs=NN_INPUTS_WITH_CONTROL, case2=None,
                                     external_baseline=True))
        ws = self.law.ws
        self._u_base = ws["u_base"]
        self._telemetry = PositionTelemetry(delta_hat=ws["delta"], x_ref=ws["x_ref"], e_ref=ws["e"],
                                            norms=ws["norms"], theta=np.zeros(0))

    def update(self, state: np.ndarray, reference: np.ndarray) -> np.ndarray:
        ws = self.law.ws
        self._u_base[:] = self.pid.pid_acceleration(state, reference)
        position_mrac_step(state, reference, True, ws.buf, ws.layout)
        return ws["u"]

    def telemetry(self) -> PositionTelemetry:
        return self._telemetry
