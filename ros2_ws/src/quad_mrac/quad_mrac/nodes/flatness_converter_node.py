"""The ``flatness_converter`` node: (/quad/accel_cmd, /quad/odom, /quad/reference) of a position
tick -> /quad/attitude_cmd stamped t_k: (roll_d, pitch_d, yaw_d, T) = convert(u_k, yaw_k, yaw_d,k)
of quad_mrac.flatness (eq (7)).

    python -m quad_mrac.nodes.flatness_converter_node --ros-args --params-file config/paper.yaml -p use_sim_time:=true
"""
from __future__ import annotations

import sys

from typing import Any, Sequence

from quad_lockstep.graph_node import GraphNode
from quad_lockstep.ticks import TickSchedule
from quad_msgs_py.rates import LockstepRates
from quad_lockstep.runner import node_main
from quad_msgs_py.topics import ATTITUDE_CMD, FLATNESS_CONVERTER
from quad_mrac.flatness import FlatnessConverter, FlatnessParams
from quad_mrac import fused_steps
from quad_mrac.fused_steps import FlatnessOutbox, decode_failed, flatness_step

class FlatnessConverterNode(GraphNode):
    PARAMETERS = (FlatnessParams, LockstepRates)

    @classmethod
    def warm_up(cls, params: Sequence[Any]) -> None:
        super().warm_up(params)
        fused_steps.warm_up()

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(FLATNESS_CONVERTER, self.PARAMETERS, **node_kwargs)
        params, rates = self.params
        self.schedule = TickSchedule(rates.attitude_rate, rates.position_rate, FLATNESS_CONVERTER)
        self.converter = FlatnessConverter(params)
        self._out = FlatnessOutbox()
        self._pub = self.publisher(ATTITUDE_CMD)
        self.inputs = self.subscribe_ticks(self.schedule, self._tick)

    def _tick(self, stamp: int, inputs: list[bytes]) -> None:
        accel, odom, ref = inputs
        out = self._out
        failed = flatness_step(accel, odom, ref, stamp, out.io, self.converter.coefficients, out.words, out.slots)
        if failed:
            raise decode_failed(failed, self.inputs)
        data = out.command.data()
        self.tick_done()
        self._pub.publish(data)


NODE_CLASS = FlatnessConverterNode
main = node_main(FlatnessConverterNode, FLATNESS_CONVERTER)


if __name__ == "__main__":
    sys.exit(main())
