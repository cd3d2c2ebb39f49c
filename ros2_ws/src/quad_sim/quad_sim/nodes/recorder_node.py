"""The ``recorder`` node: every selected topic of the graph into one rosbag2 MCAP bag, losing nothing.

It polls the graph for topics (``include``/``exclude`` patterns of :class:`RecorderParams`), and
subscribes to each with ``raw=True`` (no deserialisation) and a reliable keep-all QoS adapted to the
publishers' offers; each message goes to :class:`~quad_sim.bag_writer.BagWriter` with its receive
time (node clock: wall time, or sim time under ``use_sim_time``) as both log and publish time
(rclpy's one-argument callbacks carry no source timestamp). The publishers' offered QoS and type
hash go into the bag as ``ros2 bag record`` writes them.

The bag closes when the simulator's final status arrives on ``/diagnostics`` (once every topic
holds the counts it reports, or after ``drain_timeout``), on SIGINT and on SIGTERM (after taking the
messages already queued). Alone: ``python -m quad_sim.nodes.recorder_node --ros-args -p bag:=DIR``;
in one process with other nodes: :func:`create_recorder`, spin, ``node.close()`` when done.
"""
from __future__ import annotations

import os
import sys

os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("ROS_DISTRO", "jazzy")

import importlib  # noqa: E402
import signal  # noqa: E402
import time  # noqa: E402
import typing  # noqa: E402
from dataclasses import fields  # noqa: E402
from typing import Any, Callable  # noqa: E402

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.exceptions import ParameterUninitializedException  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from quad_msgs_py.parameters import ParameterError, flatten, from_flat  # noqa: E402
from quad_sim.bag_reader import BagError  # noqa: E402
from quad_sim.bag_writer import BagWriter  # noqa: E402
from quad_sim.recorder_params import (RECORDER_QOS, FinalStatus, QosProfile, RecorderParams,  # noqa: E402
                                      default_bag_name, final_status, qos_yaml, request_for)

NODE_NAME = "recorder"
STATUS_TOPIC = "/diagnostics"
_EMPTY_ARRAY_TYPES = {str: Parameter.Type.STRING_ARRAY, float: Parameter.Type.DOUBLE_ARRAY,
                      int: Parameter.Type.INTEGER_ARRAY, bool: Parameter.Type.BOOL_ARRAY}


def to_rclpy(profile: QosProfile) -> QoSProfile:
    """A subscription QoS (history, depth, reliability, durability) as rclpy's QoSProfile."""
    return QoSProfile(history=HistoryPolicy[profile.history.upper()], depth=profile.depth,
                      reliability=ReliabilityPolicy[profile.reliability.upper()],
                      durability=DurabilityPolicy[profile.durability.upper()])


def from_rclpy(qos: QoSProfile) -> QosProfile:
    """An endpoint's QoS (as graph discovery reports it) as a QosProfile for the bag."""
    return QosProfile(history=qos.history.name.lower(), depth=qos.depth,
                      reliability=qos.reliability.name.lower(), durability=qos.durability.name.lower(),
                      deadline_ns=qos.deadline.nanoseconds, lifespan_ns=qos.lifespan.nanoseconds,
                      liveliness=qos.liveliness.name.lower(),
                      liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
                      avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


def message_class(type_name: str) -> type:
    """The Python message class of ``pkg/msg/Type``."""
    package, namespace, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


def declare_params(node: Node, defaults: RecorderParams) -> RecorderParams:
    """Declare the recorder's parameters (defaults from ``defaults``) and read them back, validated."""
    hints = typing.get_type_hints(RecorderParams)
    flat = flatten(defaults)
    values: dict[str, Any] = {}
    for f in fields(RecorderParams):
        default = flat[f.name]
        if default == []:
            node.declare_parameter(f.name, _EMPTY_ARRAY_TYPES[typing.get_args(hints[f.name])[0]])
        else:
            node.declare_parameter(f.name, default)
        try:
            values[f.name] = node.get_parameter(f.name).value
        except ParameterUninitializedException:
            values[f.name] = default
    return from_flat(RecorderParams, values, node.get_name())


class RecorderNode(Node):
    """Records the graph into ``params.bag``; ``closed`` once the bag is complete on disk."""

    def __init__(self, params: RecorderParams | None = None, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        self.params = declare_params(self, params or RecorderParams())
        self.bag_path = self.params.bag or default_bag_name()
        self.writer = BagWriter(self.bag_path, self.params.compression, self.params.chunk_size)
        if self.get_parameter("use_sim_time").value:
            clock = self.get_clock()
            self._now: Callable[[], int] = lambda: clock.now().nanoseconds
        else:
            self._now = time.time_ns
        self._recorded: dict[str, Any] = {}
        self._final: FinalStatus | None = None
        self._drain_deadline = 0.0
        self._drain_timer = None
        self._closed = False
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_subscription(DiagnosticArray, STATUS_TOPIC, self._on_status, to_rclpy(RECORDER_QOS))
        self._poll_timer = self.create_timer(self.params.discovery_period, self.discover, clock=self._steady)
        self.discover()
        self.get_logger().info(f"recording into {self.bag_path}")

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def counts(self) -> dict[str, int]:
        """Messages recorded so far, per topic."""
        return self.writer.counts

    def discover(self) -> None:
        """Subscribe to every selected topic that has appeared in the graph since the last poll."""
        if self._closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or not self.params.selects(topic):
                continue
            if len(types) != 1:
                self.get_logger().warning(f"not recording {topic}: it has several types {types}")
                self._recorded[topic] = None
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: wait for a publisher and its QoS
            offers = [from_rclpy(p.qos_profile) for p in publishers]
            hashes = {str(p.topic_type_hash) for p in publishers}
            self.writer.add_topic(topic, types[0], qos_yaml(offers), hashes.pop() if len(hashes) == 1 else "")
            self._recorded[topic] = self.create_subscription(
                message_class(types[0]), topic, self._writer_for(topic), to_rclpy(request_for(offers)),
                raw=True)

    def _writer_for(self, topic: str) -> Callable[[bytes], None]:
        write = self.writer.write
        now = self._now

        def on_message(data: bytes) -> None:
            if not self._closed:
                stamp = now()
                write(topic, data, stamp, stamp)
        return on_message

    def _on_status(self, msg: DiagnosticArray) -> None:
        if self._final is not None or self._closed:
            return
        found = final_status(((s.name, {kv.key: kv.value for kv in s.values}) for s in msg.status), self.params)
        if found is None:
            return
        self._final = found
        self._drain_deadline = time.monotonic() + self.params.drain_timeout
        self._drain_timer = self.create_timer(0.01, self._drain, clock=self._steady)
        self._drain()

    def _drain(self) -> None:
        """After the final status: close once every topic holds its published count (or on timeout)."""
        assert self._final is not None
        missing = self._final.missing(self.writer.counts)
        if missing and time.monotonic() < self._drain_deadline:
            return
        if missing:
            self.get_logger().error(f"closing with messages missing after {self.params.drain_timeout} s: "
                                    + ", ".join(f"{t}: {n}" for t, n in sorted(missing.items())))
        self.close(f"simulator status '{self._final.status}'")

    def close(self, reason: str = "closed") -> None:
        """Finish the bag (summary, metadata.yaml); idempotent. Later messages are ignored."""
        if self._closed:
            return
        self._closed = True
        for timer in (self._poll_timer, self._drain_timer):
            if timer is not None:
                timer.cancel()
        self.writer.close()
        counts = self.writer.counts
        self.get_logger().info(f"bag {self.bag_path} closed ({reason}): {sum(counts.values())} messages "
                               f"on {len(counts)} topics")


def create_recorder(params: RecorderParams | None = None, **node_kwargs: Any) -> RecorderNode:
    """A recorder node, not spinning: add it to an executor (rclpy must be initialised)."""
    return RecorderNode(params, **node_kwargs)


def drain(node: RecorderNode, executor: Any) -> None:
    """Keep taking queued messages until none came for ``quiet_period`` (at most ``drain_timeout``)."""
    start = last = time.monotonic()
    seen = sum(node.counts.values())
    while (time.monotonic() - last < node.params.quiet_period
           and time.monotonic() - start < node.params.drain_timeout):
        executor.spin_once(timeout_sec=0.01)
        now_seen = sum(node.counts.values())
        if now_seen != seen:
            seen, last = now_seen, time.monotonic()


def main(args: list[str] | None = None) -> int:
    """Run the recorder alone until the final status, SIGINT or SIGTERM; the bag is always closed."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda number, frame: stop.append(number))
    try:
        node = create_recorder()
    except (ParameterError, BagError) as exc:
        print(f"{NODE_NAME}: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while not node.closed and not stop:
            executor.spin_once(timeout_sec=0.05)
        if not node.closed:
            drain(node, executor)
            node.close(f"signal {signal.Signals(stop[0]).name}")
    finally:
        node.close("shutdown")
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
