#!/usr/bin/env python3
"""The bare ring: the graph's hops and messages with no work in the callbacks (scripts/bench_graph.py).

Same node names, topics, message types and sizes (the codecs' templates), QoS, use_sim_time
TimeSources and start handshake as the graph; each callback only republishes prebuilt bytes:
simulator: motor_cmd -> clock, odom, accel_true; trajectory_generator: clock -> reference;
position_controller: odom -> accel_cmd, delta_hat, telemetry; flatness_converter: accel_cmd ->
attitude_cmd; attitude_controller: attitude_cmd -> motor_cmd, telemetry (4 hops a tick, as the
graph). Its tick rate is the floor any lockstep with these messages pays here.

    bare_ring.py --ticks N [--node NAME | --composed] [--recorder] --ros-args -p use_sim_time:=true
The simulator (or the composed process) prints one JSON line: {"ticks": N, "wall_s": ..., "rate": ...}.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import quad_msgs_py.nodes  # noqa: E402,F401
import rclpy  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from quad_msgs_py import codecs  # noqa: E402
from quad_msgs_py.nodes import handshake as hs  # noqa: E402
from quad_msgs_py.nodes.graph_node import GraphNode, Handshake, endpoint_counts, rclpy_qos, share_clock  # noqa: E402
from quad_msgs_py.nodes.runner import StopSignals, spin_until_finished  # noqa: E402
from quad_msgs_py.topics import (ACCEL_CMD, ACCEL_TRUE, ATTITUDE_CMD, ATTITUDE_TELEMETRY, CLOCK, CONTROL_NODES,  # noqa: E402
                                 DELTA_HAT, GRAPH_QOS, GRAPH_TOPICS, MOTOR_CMD, MRAC_TELEMETRY, NODE_NAMES, ODOM,
                                 REFERENCE, SIMULATOR, message_class)

# Prebuilt messages of the graph's layouts (the bytes never change: no work in the callbacks).
_BYTES = {
    CLOCK.name: codecs.ClockEncoder().data(),
    ODOM.name: codecs.OdometryEncoder().data(),
    REFERENCE.name: codecs.ReferenceEncoder().data(),
    ACCEL_CMD.name: codecs.Vector3Encoder(ACCEL_CMD.name, accel=True).data(),
    ACCEL_TRUE.name: codecs.Vector3Encoder(ACCEL_TRUE.name, accel=True).data(),
    DELTA_HAT.name: codecs.Vector3Encoder(DELTA_HAT.name, accel=False).data(),
    MRAC_TELEMETRY.name: codecs.position_telemetry_encoder(0).data(),
    ATTITUDE_CMD.name: codecs.attitude_cmd_encoder().data(),
    MOTOR_CMD.name: codecs.motor_cmd_encoder().data(),
    ATTITUDE_TELEMETRY.name: codecs.attitude_telemetry_encoder().data(),
}
# node: (trigger topic, topics it publishes on each trigger, in the graph's order)
RING = {
    SIMULATOR: (MOTOR_CMD, (CLOCK, ODOM, ACCEL_TRUE)),
    "trajectory_generator": (CLOCK, (REFERENCE,)),  # through GraphNode.on_clock
    "position_controller": (ODOM, (ACCEL_CMD, DELTA_HAT, MRAC_TELEMETRY)),
    "flatness_converter": (ACCEL_CMD, (ATTITUDE_CMD,)),
    "attitude_controller": (ATTITUDE_CMD, (MOTOR_CMD, ATTITUDE_TELEMETRY)),
}


class RingNode(GraphNode):
    """One ring node: republishes prebuilt bytes when its trigger arrives (the trajectory generator:
    on /clock, through GraphNode.on_clock, as the graph's does)."""

    PARAMETERS = ()

    def __init__(self, name: str, ticks: int, expect_recorder: bool) -> None:
        self.READS_CLOCK = name != SIMULATOR
        self._trigger, outputs = RING[name]
        self._ticks, self._k, self._expect_recorder, self._started = ticks, 0, expect_recorder, None
        super().__init__(name, self.PARAMETERS)
        qos = rclpy_qos(GRAPH_QOS)
        self._outputs = [(self.create_publisher(message_class(t.type), t.name, qos).publish, _BYTES[t.name])
                         for t in outputs]
        for topic in GRAPH_TOPICS:  # the graph's other endpoints of this node, so matching is the same
            if topic.publisher == name and topic not in outputs:
                self.create_publisher(message_class(topic.type), topic.name, qos)
            if name in topic.subscribers and topic not in (self._trigger, CLOCK):
                self.create_subscription(message_class(topic.type), topic.name, lambda data: None, qos, raw=True)
        if self._trigger is not CLOCK:
            self.subscribe(self._trigger, self._on_trigger)
        if name == SIMULATOR:
            self._timer = self.create_timer(0.02, self._try_start)

    def make_handshake(self) -> Handshake:
        if self.get_name() == SIMULATOR:
            return Handshake(self, on_report=lambda *args: self._try_start())
        return Handshake(self, final_values=lambda: {}, on_end=lambda status: setattr(self, "finished", True))

    def reads_clock_input(self) -> bool:
        return self.get_name() == "trajectory_generator"

    def on_clock(self, stamp: int) -> None:
        if self._trigger is CLOCK:
            self._on_trigger(b"")

    def _on_trigger(self, data: bytes) -> None:
        if self.get_name() == SIMULATOR:
            self._k += 1
            if self._k >= self._ticks:
                self._end()
                return
            self.sim_clock.set(self._k * 1_000_000)
        for publish, out in self._outputs:
            publish(out)

    def _end(self) -> None:
        wall = time.perf_counter() - self._started
        print(json.dumps({"ticks": self._k, "wall_s": wall, "rate": self._k / wall}), flush=True)
        self.handshake.send(hs.END, {"status": "done"})
        self.finished = True

    def _try_start(self) -> None:
        if self._started is not None:
            return
        reports = {n: v for n, (phase, v) in self.handshake.reports.items() if phase == hs.READY}
        reports[SIMULATOR] = {k: str(v) for k, v in endpoint_counts(self).items()}
        graph = {t.name: [i.node_name for i in self.get_subscriptions_info_by_topic(t.name)] for t in GRAPH_TOPICS}
        if hs.start_blockers(reports, CONTROL_NODES, graph, self._expect_recorder):
            return
        self._timer.cancel()
        self.handshake.stop_polling()
        self.handshake.send(hs.RUNNING, {})
        self._started = time.perf_counter()
        for publish, out in self._outputs:
            publish(out)


def main() -> int:
    argv = sys.argv[1:sys.argv.index("--ros-args")] if "--ros-args" in sys.argv else sys.argv[1:]
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=5000)
    ap.add_argument("--node", choices=NODE_NAMES)
    ap.add_argument("--composed", action="store_true")
    ap.add_argument("--recorder", action="store_true", help="the simulator also waits for a recorder")
    args = ap.parse_args(argv)
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    try:
        names = NODE_NAMES if args.composed else (args.node,)
        nodes = [RingNode(name, args.ticks, args.recorder) for name in names]
        recorder = []
        if args.composed and args.recorder:  # the recorder in this process too (-p recorder:bag:=DIR)
            from quad_sim.nodes.recorder_node import create_recorder
            recorder = [create_recorder()]
        if args.composed:
            share_clock(nodes + recorder)
        executor = EventsExecutor()
        for node in nodes + recorder:
            executor.add_node(node)
        code = spin_until_finished(executor, nodes, stop)
        for node in nodes:
            node.handshake.flush(1.0)
        for node in recorder:  # the ring has no final status: close the bag now
            node.interrupt("ring done")
            spin_until_finished(executor, recorder, stop)
        executor.shutdown()
        return code
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
