"""The ``position_controller`` node: (/quad/odom, /quad/reference) of a position tick ->
/quad/accel_cmd, then /quad/mrac/delta_hat and /quad/mrac/telemetry, all stamped t_k; every
1 / ``markers_rate`` s of sim time the flown path and the reference on /quad/viz/path
(quad_msgs_py.markers; output only).

The law is the ``mode`` of quad_mrac.position_controllers (docs/controllers.md): u_k =
update(odom_k, r_k), on ticks k % (attitude_rate / position_rate) == 0, when both inputs of that
stamp are here (and /quad/imu, /quad/rotor_speeds when the mode measures them: indi).

    python -m quad_mrac.nodes.position_controller_node --ros-args --params-file config/paper.yaml -p use_sim_time:=true
"""
from __future__ import annotations

import sys

from typing import Any, Sequence

import numpy as np

from quad_msgs_py import codecs
from quad_lockstep.graph_node import GraphNode
from quad_lockstep.ticks import TickSchedule
from quad_msgs_py.rates import LockstepRates
from quad_lockstep.runner import node_main
from quad_msgs_py.markers import PathMarkerParams, PathTrail
from quad_msgs_py.parameters import ParameterSchedule
from quad_msgs_py.topics import ACCEL_CMD, DELTA_HAT, MRAC_TELEMETRY, PATH_MARKERS, POSITION_CONTROLLER
from quad_mrac.controller_workspace import retune
from quad_mrac import fused_steps
from quad_mrac.fused_steps import Measurements, PositionOutbox, decode_failed, position_inputs, position_outputs
from quad_mrac.position_controller_template import PositionControllerParams
from quad_mrac.position_controllers import make_position_controller
from quad_msgs_py import state as S

class PositionControllerNode(GraphNode):
    PARAMETERS = (PositionControllerParams, LockstepRates, PathMarkerParams, ParameterSchedule)

    @classmethod
    def warm_up(cls, params: Sequence[Any]) -> None:
        super().warm_up(params)
        fused_steps.warm_up()
        make_position_controller(*params[:2]).update(np.zeros(S.SIZE), np.zeros(S.REF_SIZE))  # (role, rates)

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(POSITION_CONTROLLER, self.PARAMETERS, **node_kwargs)
        params, rates, markers, _ = self.params
        self.schedule = TickSchedule(rates.attitude_rate, rates.position_rate, POSITION_CONTROLLER)
        self.controller = make_position_controller(params, rates)
        self.telemetry = self.controller.telemetry()
        self._state, self._ref = np.zeros(S.SIZE), np.zeros(S.REF_SIZE)
        self._out = PositionOutbox(self.telemetry.theta.size)
        self._accel, self._delta = self.publisher(ACCEL_CMD), self.publisher(DELTA_HAT)
        self._telemetry = self.publisher(MRAC_TELEMETRY)
        self._trail, self._markers = PathTrail(markers), self.publisher(PATH_MARKERS)
        self.inputs = self.subscribe_ticks(self.schedule, self._tick, self.controller.measures)
        self._measured = Measurements(self.inputs[2:], self.controller.ws["sensed"])  # after odometry, reference

    def on_parameters(self, params: list[Any]) -> None:
        retune(self.controller, params[0])

    def _tick(self, stamp: int, inputs: list[bytes]) -> None:
        failed = position_inputs(inputs[0], inputs[1], self._state, self._ref)
        if not failed and len(inputs) > 2:
            measured = self._measured.decode(inputs[2:])
            failed = measured and 2 + measured  # numbered after the role's two inputs
        if failed:
            raise decode_failed(failed, self.inputs)
        ws, out = self.controller.ws, self._out
        self.controller.kernel(self._state, self._ref, ws.buf, ws.layout)
        position_outputs(stamp, ws.buf, ws.layout, out.words, out.slots)
        accel = out.accel.data()
        self.tick_done()
        self._accel.publish(accel)
        self._delta.publish(out.delta.data())
        self._telemetry.publish(out.telemetry.data())
        if self._trail.add(stamp, self._state[S.X:S.Z + 1], self._ref):
            self._markers.publish(codecs.encode_path_markers(stamp, *self._trail.lines()))


NODE_CLASS = PositionControllerNode
main = node_main(PositionControllerNode, POSITION_CONTROLLER)


if __name__ == "__main__":
    sys.exit(main())
