"""The ``attitude_controller`` node: (/quad/odom of tick k, /quad/attitude_cmd of the latest position
tick) -> /quad/motor_cmd, then /quad/attitude/telemetry, stamped t_k.

Every tick: torques = update(odom_k, command) (the ``mode`` of quad_mrac.attitude_controllers,
docs/controllers.md), then the rotor mixer (quad_mrac.motor_mixer: thrusts clamped to the rotor range, speeds).
On a position tick it waits for that tick's attitude command; between position ticks it holds the
last one, as the offline runner does. A mode that measures the rotor speeds (indi) waits for
/quad/rotor_speeds of the tick as well.

    python -m quad_mrac.nodes.attitude_controller_node --ros-args --params-file config/paper.yaml -p use_sim_time:=true
"""
from __future__ import annotations

import sys

from typing import Any, Sequence

import numpy as np

from quad_lockstep.graph_node import GraphNode
from quad_lockstep.ticks import TickSchedule
from quad_msgs_py.rates import LockstepRates
from quad_lockstep.runner import node_main
from quad_msgs_py.parameters import ParameterSchedule
from quad_msgs_py.topics import ATTITUDE_CONTROLLER, ATTITUDE_TELEMETRY, MOTOR_CMD
from quad_mrac.attitude_controller_template import AttitudeControllerParams
from quad_mrac.attitude_controllers import make_attitude_controller
from quad_mrac.controller_workspace import retune
from quad_mrac import fused_steps
from quad_mrac.fused_steps import AttitudeOutbox, Measurements, decode_failed, attitude_inputs, attitude_outputs
from quad_mrac.motor_mixer import MotorMixer
from quad_msgs_py import state as S

class AttitudeControllerNode(GraphNode):
    PARAMETERS = (AttitudeControllerParams, LockstepRates, ParameterSchedule)

    @classmethod
    def warm_up(cls, params: Sequence[Any]) -> None:
        super().warm_up(params)
        fused_steps.warm_up()
        make_attitude_controller(*params[:2]).update(np.zeros(S.SIZE), np.zeros(S.ATT_SIZE))

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(ATTITUDE_CONTROLLER, self.PARAMETERS, **node_kwargs)
        params, rates, _ = self.params
        self.schedule = TickSchedule(rates.attitude_rate, rates.position_rate, ATTITUDE_CONTROLLER)
        self.controller = make_attitude_controller(params, rates)
        self.mixer = MotorMixer(params.rotor)
        self._state, self._command = np.zeros(S.SIZE), np.zeros(S.ATT_SIZE)
        self._out = AttitudeOutbox()
        self._motor, self._telemetry = self.publisher(MOTOR_CMD), self.publisher(ATTITUDE_TELEMETRY)
        self.inputs = self.subscribe_ticks(self.schedule, self._tick, self.controller.measures)
        self._measured = Measurements(self.inputs[2:], self.controller.ws["sensed"])  # after odometry, command

    def on_parameters(self, params: list[Any]) -> None:
        retune(self.controller, params[0])

    def _tick(self, stamp: int, inputs: list[bytes]) -> None:
        # a position tick brings its new attitude command; between them the last one holds
        own = len(inputs) - len(self._measured.topics)  # 2 on a position tick, 1 between
        failed = attitude_inputs(inputs[0], inputs[1] if own > 1 else b"", self._state, self._command)
        if not failed and own < len(inputs):
            measured = self._measured.decode(inputs[own:])
            failed = measured and 2 + measured  # numbered after the role's two inputs
        if failed:
            raise decode_failed(failed, self.inputs)
        ws, mixer, out = self.controller.ws, self.mixer, self._out
        self.controller.kernel(self._state, self._command, ws.buf, ws.layout)
        attitude_outputs(stamp, self._command, ws.buf, ws.layout, mixer.inverse, mixer.coefficients, mixer.wrench,
                         out.words, out.slots)
        data = out.motor.data()
        self.tick_done()
        self._motor.publish(data)
        self._telemetry.publish(out.telemetry.data())


NODE_CLASS = AttitudeControllerNode
main = node_main(AttitudeControllerNode, ATTITUDE_CONTROLLER)


if __name__ == "__main__":
    sys.exit(main())
