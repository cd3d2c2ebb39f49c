"""The recorder's policy, without rclpy: its parameters, which topics it records, the QoS it asks
for, how it writes the offered QoS into the bag, and how it reads the simulator's final status.

QoS profiles are quad_msgs_py.topics.QosProfile values (rmw's policy names ``keep_last``,
``reliable``...); the recorder node turns them into ``rclpy.qos.QoSProfile`` with
quad_lockstep.endpoints.rclpy_qos, as every node does. :data:`PUBLISHER_QOS` is a profile a
publisher of a recorded topic can offer (the graph's own use quad_msgs_py.topics.GRAPH_QOS, keep-last
2000); :data:`RECORDER_QOS` is for a subscriber that must lose nothing.
"""
from __future__ import annotations

import fnmatch
import struct
import time
from dataclasses import dataclass, field, replace
from typing import Iterable, Mapping, Sequence

from quad_msgs_py import run_status
from quad_msgs_py.parameters import ParameterError, spec
from quad_msgs_py.codecs import stamp_of
from quad_msgs_py.topics import GRAPH_TOPICS, QosProfile

from quad_bag.live_view import LiveViewError, parse_address
from quad_bag.writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE, yaml_text

LOG_TIMES = ("sim", "receive")  # RecorderParams.log_time
STAMP_SIZE = 8  # builtin_interfaces/Time: int32 sec, uint32 nanosec [bytes]


def rosbag2_qos(profile: QosProfile) -> dict:
    """rosbag2's YAML structure for one profile (rosbag2_storage qos.cpp, metadata version 9)."""
    def duration(ns: int) -> dict:
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
    p = profile
    return {"history": p.history, "depth": p.depth, "reliability": p.reliability, "durability": p.durability,
            "deadline": duration(p.deadline_ns), "lifespan": duration(p.lifespan_ns), "liveliness": p.liveliness,
            "liveliness_lease_duration": duration(p.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": p.avoid_ros_namespace_conventions}


# A publisher profile for recorded topics: reliable, volatile, the last 100 messages kept until delivered
# (ours: 100 ms of a 1 kHz loop, so a subscriber that stalls briefly still gets every message).
PUBLISHER_QOS = QosProfile(history="keep_last", depth=100, reliability="reliable", durability="volatile")
# What the recorder asks for: reliable and keep-all, so nothing that reached it is ever dropped.
RECORDER_QOS = QosProfile(history="keep_all", depth=0, reliability="reliable", durability="volatile")


def qos_yaml(profiles: Sequence[QosProfile]) -> str:
    """The ``offered_qos_profiles`` string rosbag2 writes into the channel metadata
    (``serialize_rclcpp_qos_vector``: a YAML sequence, ``[]`` when there are none)."""
    return yaml_text([rosbag2_qos(p) for p in profiles]) if profiles else "[]"


def request_for(offers: Sequence[QosProfile]) -> QosProfile:
    """The subscription QoS for a topic with these publishers, as rosbag2's
    ``adapt_request_to_offers`` chooses it (reliable only if every publisher is, transient-local only
    if every publisher is) but always keep-all, so the recorder never drops what it received."""
    reliable = all(o.reliability == "reliable" for o in offers)
    transient = bool(offers) and all(o.durability == "transient_local" for o in offers)
    return replace(RECORDER_QOS, reliability="reliable" if reliable else "best_effort",
                   durability="transient_local" if transient else "volatile")


@dataclass
class RecorderParams:
    """Parameters of the ``recorder`` node."""

    bag: str = ""  # bag directory; "" = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory, as ros2 bag record
    # Topics to record: fnmatch patterns ('*' also matches '/'); ours: exactly the graph's contract
    # topics (docs/architecture.md), so a stranger's topic (e.g. /quad/odom_typo) stays out of the bag.
    include: tuple[str, ...] = tuple(t.name for t in GRAPH_TOPICS)
    extra_topics: tuple[str, ...] = field(default_factory=tuple)  # fnmatch patterns recorded besides include
    exclude: tuple[str, ...] = field(default_factory=tuple)  # fnmatch patterns never recorded
    compression: str = spec("none", choices=COMPRESSIONS)  # MCAP chunk compression
    chunk_size: int = spec(DEFAULT_CHUNK_SIZE, minimum=1024, unit="B")  # bytes of messages per chunk
    discovery_period: float = spec(0.1, exclusive_minimum=0.0, unit="s")  # graph polling period (rosbag2's default)
    status_name: str = run_status.STATUS_NAME  # DiagnosticStatus.name whose final status closes the bag
    final_statuses: tuple[str, ...] = run_status.FINAL  # values of its 'status' key that end the run
    # After the final status, wait (wall clock) at most this long for the published counts to arrive;
    # after SIGINT/SIGTERM, take queued messages at most this long (ours: messages in flight; above
    # FastDDS's 3 s reliable heartbeat, so a sample resent after a late match still arrives)
    drain_timeout: float = spec(10.0, minimum=0.0, unit="s")
    # After SIGINT/SIGTERM: stop taking queued messages once none came for this long (ours)
    quiet_period: float = spec(0.1, minimum=0.0, unit="s")
    # Log time of each message: "sim" = its simulated time (header stamp on the lockstep topics, the
    # latest /clock on any other), as `ros2 bag record --use-sim-time`; "receive" = the recorder's
    # receive time on its own clock (wall time, or sim time under use_sim_time)
    log_time: str = spec("sim", choices=LOG_TIMES)
    # Ours: serve what is recorded, as it is written, on a Foxglove WebSocket server at [HOST:]PORT
    # (quad_bag.live_view; HOST defaults to 127.0.0.1); "" = no live view
    live_view: str = spec("", output=True)

    def validate(self, node: str) -> None:
        if not self.include:
            raise ParameterError(node, "include", list(self.include), "at least one topic pattern")
        if self.live_view:
            try:
                parse_address(self.live_view)
            except LiveViewError:
                raise ParameterError(node, "live_view", self.live_view, "'' or [HOST:]PORT, PORT in 1-65535") from None
        if not self.final_statuses:
            raise ParameterError(node, "final_statuses", list(self.final_statuses), "at least one status")

    def selects(self, topic: str) -> bool:
        """Whether ``topic`` is to be recorded."""
        return (any(fnmatch.fnmatchcase(topic, p) for p in (*self.include, *self.extra_topics))
                and not any(fnmatch.fnmatchcase(topic, p) for p in self.exclude))


LOCKSTEP_TOPICS = {t.name: t.stamp_at for t in GRAPH_TOPICS}
"""Topics whose messages carry their sim time, and at which byte of the CDR (Topic.stamp_at)."""


def event_order(data: bytes) -> tuple[int, bytes]:
    """(stamp [ns], node name) of a serialized rcl_interfaces/ParameterEvent: the order in which the
    recorder writes the events of /quad/parameter_events ((-1, b"") for one too short to carry them)."""
    if len(data) < 16:
        return -1, b""
    (length,) = struct.unpack_from("<I", data, 12)
    return stamp_of(data, 4), bytes(data[16:16 + length])


def sim_log_time(data: bytes, stamp_at: int | None, clock_ns: int) -> int:
    """The log time [ns] of a message under ``log_time: sim``: the builtin_interfaces/Time at byte
    ``stamp_at`` of its CDR (its topic's :data:`LOCKSTEP_TOPICS` entry; None: it has none) if that
    is a time (a foreign message too short or stamped before 0 has none), else ``clock_ns``, the
    latest /clock."""
    if stamp_at is not None and len(data) >= stamp_at + STAMP_SIZE:
        stamp = stamp_of(data, stamp_at)
        if stamp >= 0:
            return stamp
    return clock_ns


def default_bag_name(now: float | None = None) -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS`` (local time), the name ``ros2 bag record`` gives a bag."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S", time.localtime(now))


@dataclass(frozen=True)
class FinalStatus:
    """The simulator's last word: its status and how many messages it says each topic carried."""

    status: str
    published: dict[str, int]

    def missing(self, received: Mapping[str, int]) -> dict[str, int]:
        """Topics whose published count exceeds what was received: {topic: messages missing}."""
        return {t: n - received.get(t, 0) for t, n in self.published.items() if received.get(t, 0) < n}


def final_status(statuses: Iterable[tuple[str, Mapping[str, str]]], params: RecorderParams) -> FinalStatus | None:
    """The final run status among a DiagnosticArray's (name, {key: value}) statuses, or None. Its
    ``published`` keeps the topics the recorder records (``params.selects``) whose count is known:
    what the bag must hold."""
    for name, values in statuses:
        if name != params.status_name or values.get(run_status.STATUS_KEY) not in params.final_statuses:
            continue
        try:
            run = run_status.parse_status(values)
        except ValueError:  # a number that is none: not the simulator's status
            continue
        return FinalStatus(run.status, {t: n for t, n in run.published.items() if params.selects(t) and n >= 0})
    return None
