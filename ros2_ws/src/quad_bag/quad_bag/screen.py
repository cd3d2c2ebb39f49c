"""Which messages on a graph topic are the graph's own, and which go apart (ours; imports no rclpy).

rclpy hands a subscription's callback no publisher identity (the EventsExecutor takes no
MessageInfo, and FastDDS's MessageInfo has no publisher GID), so the recorder tells the graph's
messages from a stranger's by the lockstep's own rules, as the consumers of a topic do: a message is
the graph's if it passes the topic's input checks (quad_msgs_py.validation, for the topics nodes
compute from) and carries the stamp the topic's publisher sends next (Topic.cadence: the next tick,
the next position tick, or a later stamp). Anything else (stale, a copy, off the grid, in the
future, malformed) is foreign and goes into the bag under quad_msgs_py.topics.FOREIGN_PREFIX. A
message for the expected tick that differs from the one already filed for that tick is a
:class:`~quad_msgs_py.validation.Conflict`, as at a consumer: the run is aborted, since which of the
two the graph published is not known. /diagnostics has no tick stamp: its statuses are signed
(quad_lockstep.run_token), and the recorder node checks those.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from quad_msgs_py.codecs import stamp_of
from quad_lockstep.ticks import TickSchedule
from quad_msgs_py.topics import (EVERY_POSITION_TICK, EVERY_TICK, FOREIGN_PREFIX, GRAPH_TOPICS, PARAMETER_EVENTS,
                                 UNSTAMPED, Topic)
from quad_msgs_py.validation import CHECKS, Conflict, Rejected

from quad_bag.recorder_params import event_order

_TOPICS = {t.name: t for t in GRAPH_TOPICS}


def foreign_topic(topic: str) -> str:
    """Where the bag keeps the foreign messages of ``topic``."""
    return FOREIGN_PREFIX + topic


@dataclass
class _Filed:
    stamp: int = -1  # the newest stamp filed under the topic [ns] (-1: none yet)
    data: bytes = b""  # the message filed with it


@dataclass
class Screen:
    """The graph's messages of every graph topic, as they arrive. ``participants``: the graph's own
    node names (the nodes a /quad/parameter_events message may name)."""

    schedule: TickSchedule
    participants: frozenset[str]
    ticks: int | None = None  # the run's ticks, once the simulator said (its ``running``): nothing is later
    _filed: dict[str, _Filed] = field(default_factory=dict)

    def check(self, topic: str, data: bytes) -> None:
        """Return if ``data`` is the graph's next message of ``topic`` (and file it), raise Rejected
        (foreign: why) or Conflict (a second, different message for a tick already filed)."""
        spec = _TOPICS.get(topic)
        if spec is None or spec.cadence == UNSTAMPED:
            return
        if topic in CHECKS:
            stamp = CHECKS[topic].stamp(data)
        elif len(data) >= spec.stamp_at + 8:
            stamp = stamp_of(data, spec.stamp_at)
        else:
            raise Rejected(topic, f"{len(data)} bytes: too short for a stamp", -1)
        if self.ticks is not None and stamp > self.schedule.stamp(self.ticks - 1 + spec.ahead):
            raise Rejected(topic, f"stamped {stamp} ns, after the run's last tick", stamp)
        key = topic
        if topic == PARAMETER_EVENTS.name:
            node = event_order(data)[1].rstrip(b"\0").decode(errors="replace").lstrip("/")
            if node not in self.participants:
                raise Rejected(topic, f"names node {node!r}, not one of the run's", stamp)
            key = f"{topic} {node}"
        filed = self._filed.setdefault(key, _Filed())
        expected = self._next(spec, filed.stamp)
        if expected is None:  # GROWING: a node's events of one tick, or a change at the tick it started
            if stamp < filed.stamp:
                raise Rejected(topic, f"stale: stamped {stamp} ns after {filed.stamp} ns", stamp)
        elif stamp == filed.stamp:
            if bytes(data) != filed.data:
                raise Conflict(topic, f"stamped {stamp} ns, differs from the message recorded for that tick", stamp)
            raise Rejected(topic, f"duplicate: a second message stamped {stamp} ns", stamp)
        elif stamp != expected:
            raise Rejected(topic, f"stamped {stamp} ns where the graph's next is {expected} ns", stamp)
        filed.stamp, filed.data = stamp, bytes(data)

    def _next(self, spec: Topic, newest: int) -> int | None:
        """The stamp the graph's publisher sends next (None: any later one)."""
        step = 1 if spec.cadence == EVERY_TICK else self.schedule.decimation if spec.cadence == EVERY_POSITION_TICK else None
        if step is None:
            return None
        tick = -step if newest < 0 else self.schedule.tick(newest)
        return self.schedule.stamp(tick + step)
