"""The rclpy side shared by every node of the graph.

:class:`GraphNode`: parameters declared from the node's dataclasses; raw (serialized) publishers
that count what they publish and subscriptions that hand over the bytes (quad_msgs_py.codecs
encodes and decodes them: no rclpy message objects on the per-tick path); a wall-clock timer for
compute statistics; and the :class:`Handshake` of quad_msgs_py.lockstep.handshake. Any rclpy node
(the recorder too) can take part in the handshake with ``Handshake(node)``. Every input passes
quad_msgs_py.validation before a node computes from it; a rejected one is ignored and reported on
/diagnostics (:meth:`GraphNode.reject`). Parameter changes while the node runs are checked as at
start (quad_msgs_py.lockstep.ros_parameters.CheckedParameters) and take effect at the node's next
tick boundary (:meth:`GraphNode.tick_boundary`), with the changes its ``set_at`` schedules.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Iterable, Mapping, Sequence

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.time import Time
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from quad_msgs_py import codecs, run_status, validation
from quad_msgs_py.codecs import DiagnosticStatus, new_status, status_values
from quad_msgs_py.run_token import RunToken, without_signature
from quad_msgs_py.lockstep import handshake as hs
from quad_msgs_py.lockstep import local_bus, membership, parameter_events
from quad_msgs_py.lockstep.ticks import TickInputs, TickSchedule
from quad_msgs_py.lockstep.ros_parameters import CheckedParameters, declare_parameters
from quad_msgs_py.parameters import ParameterSchedule, apply_changes, output_parameters, parse_entry
from quad_msgs_py.topics import (CONTROL_NODES, DIAGNOSTICS, EVERY_NODE, GRAPH_QOS, GRAPH_READER_QOS, GRAPH_STATUS,
                                 GRAPH_TOPICS, HANDSHAKE_QOS, HANDSHAKE_READER_QOS, PARAMETER_EVENTS, RECORDER, SIMULATOR, QosProfile, Topic,
                                 graph_name, in_namespace, message_class)
from quad_msgs_py.validation import Conflict, Rejected, rejection_message

_GRAPH_TOPIC_NAMES = frozenset(t.name for t in GRAPH_TOPICS)
REMOTE_CHECK_PERIOD = 0.5  # [s] wall: how often an in-process publisher looks for outside subscriptions
STEADY = ClockType.STEADY_TIME


def rclpy_qos(profile: QosProfile) -> QoSProfile:
    """topics.QosProfile -> rclpy QoSProfile of its history, depth, reliability and durability (the
    other policies: rclpy's defaults, the same as unset)."""
    return QoSProfile(history=HistoryPolicy[profile.history.upper()], depth=profile.depth,
                      reliability=ReliabilityPolicy[profile.reliability.upper()],
                      durability=DurabilityPolicy[profile.durability.upper()])


def ros_name(node: Node, topic: Topic) -> str:
    """The name ``node`` uses for the graph topic ``topic``: under the node's namespace."""
    return in_namespace(topic.name, node.get_namespace())


def endpoint_counts(node: Node) -> dict[str, int]:
    """The handshake's ``ready`` values of ``node``: matched endpoints of its graph-topic publishers
    (``pub.<topic>``, the in-process subscriptions of a LocalBus included) and subscriptions
    (``matched.<topic>``, the smallest over its subscriptions; an in-process one misses nothing),
    under the graph's own topic names (without the node's namespace)."""
    out: dict[str, int] = {}
    bus = local_bus.active()
    if isinstance(node, GraphNode):
        node.refresh_publishers()  # before it reports them matched with an outside subscription
    namespace = node.get_namespace()
    for pub in node.publishers:
        name = graph_name(pub.topic_name, namespace)
        if name in _GRAPH_TOPIC_NAMES:
            local = len(bus.callbacks(name)) if bus is not None and bus.carries(name) else 0
            out[hs.PUB + name] = pub.get_subscription_count() + local
    for sub in node.subscriptions:
        name = graph_name(sub.topic_name, namespace)
        if name in _GRAPH_TOPIC_NAMES:
            key = hs.MATCHED + name
            out[key] = min(out.get(key, 1 << 30), sub.get_publisher_count())
    return out


PARTICIPANTS = (SIMULATOR, *CONTROL_NODES, RECORDER)


def signed_members(handshake: "Handshake") -> set[tuple[str, str]] | None:
    """The run's members as its signed ``ready`` reports name them (quad_msgs_py.lockstep.membership),
    the simulator's own included; None in a run without a token (names alone count)."""
    if not handshake.token.enabled:
        return None
    ready = {name: values for name, (phase, values) in handshake.reports.items() if phase == hs.READY}
    return membership.members(ready) | {(handshake.node.get_name(), handshake.participant.find())}


def start_blockers(node: Node, handshake: "Handshake", expect_recorder: bool,
                   expect_nodes: Sequence[str] = ()) -> list[str]:
    """What keeps the simulator ``node`` from starting tick 0 (handshake.start_blockers on the
    reports received, its own endpoints and the subscriptions the graph shows). Only the run's
    members' endpoints count (signed_members): a stranger's, which may never match, cannot hold the
    start, even under one of the run's node names."""
    signed = signed_members(handshake)
    reports = {name: values for name, (phase, values) in handshake.reports.items()
               if phase == hs.READY and (signed is None or values.get(membership.PARTICIPANT))}
    reports[node.get_name()] = {k: str(v) for k, v in endpoint_counts(node).items()}
    ours = {*PARTICIPANTS, *expect_nodes}
    bus = local_bus.active()
    graph = {t.name: [i.node_name for i in node.get_subscriptions_info_by_topic(ros_name(node, t))
                      if membership.is_member(i, ours, signed)]
             + (bus.subscribers(t.name) if bus is not None else []) for t in GRAPH_TOPICS}
    publishers = {t.name: sum(1 for i in node.get_publishers_info_by_topic(ros_name(node, t))
                              if membership.is_member(i, ours, signed)) for t in GRAPH_TOPICS}
    return hs.start_blockers(reports, (*CONTROL_NODES, *expect_nodes), graph, expect_recorder, publishers)


def foreign_publishers(node: Node, topic: str, ours: tuple[str, ...] = PARTICIPANTS,
                       signed: set[tuple[str, str]] | None = None) -> list[str]:
    """The publishers the graph shows on the graph topic ``topic`` (under ``node``'s namespace) that
    are not the run's: a node name none of ``ours`` has; in a signed run (``signed``: its members)
    a participant that name did not report; else a second publisher under one of our names (either
    may be the stranger). Each as "node 'NAME' gid HEX" (its DDS participant)."""
    out, seen = [], set()
    for info in node.get_publishers_info_by_topic(in_namespace(topic, node.get_namespace())):
        name = info.node_name
        if not membership.is_member(info, ours, signed) or (signed is None and name in seen):
            out.append(f"node '{name}' gid {membership.participant_of(info)}")
        seen.add(name)
    return out


def foreign_endpoints(node: Node, signed: set[tuple[str, str]], names: Iterable[str]) -> list[str]:
    """Endpoints of strangers on the graph's topics and the handshake's: every publisher that is not
    a member's (``names``: the members' names), and every subscription under a member's name in a
    participant that node did not report (a stranger's other subscriptions only listen):
    "node 'NAME' gid HEX (publisher|subscription on TOPIC)"."""
    names = set(names)
    out = []
    for topic in (*GRAPH_TOPICS, GRAPH_STATUS):
        name = ros_name(node, topic)
        for kind, infos in (("publisher", node.get_publishers_info_by_topic(name)),
                            ("subscription", node.get_subscriptions_info_by_topic(name))):
            out += [f"node '{i.node_name}' gid {membership.participant_of(i)} ({kind} on {topic.name})"
                    for i in infos if not membership.is_member(i, names, signed)
                    and (kind == "publisher" or i.node_name in names)]
    return out


class ReportBudget:
    """At most ``burst`` /diagnostics reports at once and ``rate`` per second after that (a token
    bucket, steady clock; ours): a burst of foreign messages costs a node a counter increment each,
    not a publication each (a report per rejection would starve the lockstep under a flood)."""

    def __init__(self, burst: int = 100, rate: float = 20.0) -> None:
        self.burst, self.rate = burst, rate
        self._tokens, self._at = float(burst), time.monotonic()
        self.suppressed = 0

    def take(self) -> bool:
        now = time.monotonic()
        self._tokens = min(self.burst, self._tokens + (now - self._at) * self.rate)
        self._at = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        self.suppressed += 1
        return False


class Handshake:
    """One node's part in the start/end handshake (see quad_msgs_py.lockstep.handshake).

    Reports ``ready`` values (its endpoints' matching, plus ``ready_values``) until the simulator
    says ``running``; on the simulator's ``end`` calls ``on_end(status)`` and answers ``final`` with
    ``final_values()`` (if given). ``reports`` holds the latest message of every node: name ->
    (phase, values). Every message is signed with the run's token and only signed ones count
    (quad_msgs_py.run_token); any other goes to ``on_intrusion(topic, status, why)`` and is
    counted in ``intrusions``."""

    def __init__(self, node: Node, final_values: Callable[[], Mapping[str, Any]] | None = None,
                 on_end: Callable[[str], None] | None = None,
                 on_report: Callable[[str, str, dict[str, str]], None] | None = None,
                 poll_period: float = 0.02, ready_values: Mapping[str, str] | None = None,
                 token: RunToken | None = None,
                 on_intrusion: Callable[[str, Any, str], None] | None = None) -> None:
        self.node = node
        self.token = token or RunToken.from_env()
        self._verifier = self.token.verifier()
        self._on_intrusion = on_intrusion
        self.intrusions = 0
        self._ready_values = dict(ready_values or {})  # sent with every ``ready`` report
        self.reports: dict[str, tuple[str, dict[str, str]]] = {}
        self.running = False
        self.ended = False
        self._final_values, self._on_end, self._on_report = final_values, on_end, on_report
        self.participant = membership.OwnParticipant(node)  # reported in every ``ready``
        self._pub = node.create_publisher(DiagnosticStatus, ros_name(node, GRAPH_STATUS), rclpy_qos(HANDSHAKE_QOS))
        node.create_subscription(DiagnosticStatus, ros_name(node, GRAPH_STATUS), self._on_status,
                                 rclpy_qos(HANDSHAKE_READER_QOS))
        self._last: dict[str, Any] | None = None
        self._timer = node.create_timer(poll_period, self.poll, clock=Clock(clock_type=STEADY))

    def send(self, phase: str, values: Mapping[str, Any]) -> None:
        self._pub.publish(self.token.sign(new_status(self.node.get_name(), phase, values)))

    def poll(self) -> None:
        """Report the endpoints' matching state (and the node's participant) if it changed."""
        values = {**endpoint_counts(self.node), membership.PARTICIPANT: self.participant.find()}
        if values != self._last:
            self._last = values
            self.send(hs.READY, {**values, **self._ready_values})

    def stop_polling(self) -> None:
        self._timer.cancel()

    def _on_status(self, msg: Any) -> None:
        problem = self._verifier.problem(msg)
        if problem:
            self.intrusions += 1
            if self._on_intrusion is not None:
                self._on_intrusion(GRAPH_STATUS.name, msg, problem)
            return
        values = without_signature(status_values(msg))
        self.reports[msg.name] = (msg.message, values)
        if self._on_report is not None:
            self._on_report(msg.name, msg.message, values)
        if msg.name != SIMULATOR or msg.name == self.node.get_name():
            return
        if msg.message == hs.RUNNING and not self.running:
            self.running = True
            self.stop_polling()
            print(f"[{self.node.get_name()}] {hs.JOINED}", flush=True)
        elif msg.message == hs.END and not self.ended:
            self.ended = True
            self.stop_polling()
            if self._on_end is not None:
                self._on_end(values.get("status", ""))
            if self._final_values is not None:
                self.send(hs.FINAL, self._final_values())

    @property
    def awaits_recorder(self) -> bool:
        """A recorder other than this node took part in the run and has not said ``closed`` yet (nor
        ``abort``: a recorder that could not write its bag waits for nothing)."""
        return (self.node.get_name() != RECORDER and RECORDER in self.reports
                and self.reports[RECORDER][0] not in (hs.CLOSED, hs.ABORT))

    def flush(self, timeout: float) -> None:
        """Wait (at most ``timeout`` s) until every subscriber acknowledged our handshake messages."""
        self._pub.wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9)))


class SimClock:
    """The sim-time clock of a node, set from the tick it computes (never from a /clock it did not
    publish: /clock is an output, for outside tools; a stranger's /clock moves no node's time).

    rclpy's TimeSource would move a use_sim_time node's clock on every /clock message, anyone's; a
    node adopted here keeps ROS time (use_sim_time) but its TimeSource is detached, and ``set``
    moves every adopted clock to the stamp of the tick being computed."""

    def __init__(self) -> None:
        self.clocks: list[Any] = []

    def adopt(self, node: Node) -> bool:
        """Take over ``node``'s clock if it runs on sim time; returns whether it does."""
        if not node.get_parameter("use_sim_time").value:
            return False
        node._time_source.detach_node()  # noqa: SLF001 (its /clock subscription; rclpy has no public accessor)
        self.clocks.append(node.get_clock())
        return True

    def set(self, stamp: int) -> None:
        if not self.clocks:
            return
        now = Time(nanoseconds=stamp, clock_type=ClockType.ROS_TIME)
        for clock in self.clocks:
            clock.set_ros_time_override(now)


class CountedPublisher:
    """A raw publisher of one graph topic that counts what it publishes; with a LocalBus carrying
    the topic it hands the bytes to the process's subscriptions and uses DDS only while a
    subscription outside the process is matched (:meth:`refresh`)."""
    __slots__ = ("topic", "count", "rclpy_publisher", "_publish", "_bus", "_local", "_remote")

    def __init__(self, node: Node, topic: Topic) -> None:
        self.topic = topic.name
        self.count = 0
        self.rclpy_publisher = node.create_publisher(message_class(topic.type), ros_name(node, topic),
                                                     rclpy_qos(GRAPH_QOS))
        self._publish = self.rclpy_publisher.publish
        bus = local_bus.active()
        self._bus = bus if bus is not None and bus.carries(topic.name) else None
        self._local = self._bus.callbacks(topic.name) if self._bus is not None else []
        self._remote = self._bus is None

    def refresh(self) -> None:
        """With a LocalBus: publish on DDS from now on if a subscription outside the process is
        matched (the process's own subscriptions of the topic are not on DDS)."""
        if self._bus is not None:
            self._remote = self.rclpy_publisher.get_subscription_count() > 0

    def publish(self, data: Any) -> None:
        """Publish serialized bytes (or, off the per-tick path, a message object)."""
        self.count += 1
        if self._local:
            self._bus.deliver(self._local, data if isinstance(data, bytes) else serialize_message(data))
        if self._remote:
            self._publish(data)


class GraphNode(CheckedParameters, Node):
    """Base of the graph's nodes: parameters from ``param_classes`` (``self.params``, in order),
    counted raw publishers, raw subscriptions, compute statistics, the handshake.

    Live parameters: a change accepted while the node runs (any rclpy client's ``/set_parameters``)
    waits for the next tick boundary; there ``self.params`` takes it and ``on_parameters`` applies
    it. A node with a quad_msgs_py.parameters.ParameterSchedule among its classes also applies the
    changes of its ``set_at`` entries, each at the boundary of the first tick at or after its time
    (through the same checks, and on /parameter_events), so a schedule gives the same flight every time.

    Sim time: the node's clock is set to the stamp of each tick it computes (:class:`SimClock`, at
    :meth:`tick_boundary`); no node reads /clock.

    Subclasses compute in their callbacks, wrapping the work of one tick in ``tick_started()`` /
    ``tick_done()``; they set ``finished`` (and ``exit_code``) when they are done. Before the first
    tick, :meth:`warm_up` calls their core objects once on throwaway instances (numba compiles or
    loads kernels on first use, which would otherwise land in tick 0's wall time)."""

    schedule: TickSchedule | None = None  # set by nodes that know the lockstep's ticks

    def __init__(self, name: str, param_classes: Sequence[type], **node_kwargs: Any) -> None:
        super().__init__(name, **node_kwargs)
        self.params = declare_parameters(self, param_classes)
        self.parameter_classes = tuple(param_classes)
        self._scheduled = self._parameter_schedule()
        self.latest_parameters = list(self.params)
        self._pending: list[Any] | None = None  # accepted since the last tick boundary
        self.warm_up(self.params)
        self.sim_clock = SimClock()
        self.sim_clock.adopt(self)
        self.publishers_by_topic: dict[str, CountedPublisher] = {}
        self.finished = False
        self.exit_code = 0
        self.ticks = 0
        self.compute_s = 0.0
        self.compute_max_s = 0.0
        self._tick_start = 0.0
        self.diagnostics = self.publisher(DIAGNOSTICS)  # input rejections (the simulator: its run status too)
        self._parameter_events = self.publisher(PARAMETER_EVENTS)
        self._started_with: list[Parameter] | None = parameter_events.snapshot(  # sent at the first tick
            self, output_parameters(self.parameter_classes))
        self._changed: dict[str, Parameter] = {}  # accepted since the last tick boundary, by name
        if local_bus.active() is not None:  # which in-process topics an outside subscription wants too
            self.create_timer(REMOTE_CHECK_PERIOD, self.refresh_publishers, clock=Clock(clock_type=STEADY))
        self.rejected = 0  # input messages rejected (quad_msgs_py.validation)
        self.intrusions = 0  # handshake / status messages not from the run's participants
        self.report_budget = ReportBudget()
        self.run_token = RunToken.from_env()
        self.handshake = self.make_handshake()

    @classmethod
    def warm_up(cls, params: Sequence[Any]) -> None:
        """Compile (or load from numba's cache) every kernel the node runs, on throwaway instances of
        its core objects; ``params``: its parameter instances, in ``PARAMETERS`` order. Each node
        calls it after its parameters are checked; the launcher calls it for every node once before
        starting them, so that no node compiles while the simulator waits for the others
        (``discovery_timeout``: on a cold cache, compiling took longer)."""
        codecs.warm_up()
        validation.warm_up()

    def make_handshake(self) -> Handshake:
        return Handshake(self, self.final_values, self.on_run_end, token=self.run_token, on_intrusion=self.intrusion)

    # -- live parameters
    def _parameter_schedule(self) -> list:
        """The node's ``set_at`` changes in time order, each checked (as a runtime change would be,
        after the earlier ones) now, so a bad schedule stops the node at start."""
        entries = [e for p in self.params if isinstance(p, ParameterSchedule) for e in p.set_at]
        changes = sorted((parse_entry(self.get_name(), e) for e in entries), key=lambda c: c.time)
        latest = self.params
        for change in changes:
            latest = apply_changes(self.parameter_classes, latest, {change.name: change.value}, self.get_name())
        return changes

    def accepted(self, instances: list[Any], parameters: list[Parameter]) -> None:
        self._pending = instances
        for parameter in parameters:
            self._changed[parameter.name] = parameter

    def tick_boundary(self, stamp: int) -> None:
        """Before computing the tick stamped ``stamp``: the node's clock goes to the tick's time, the
        scheduled changes due by then are set, then every change accepted since the last boundary
        takes effect (``on_parameters``). On /quad/parameter_events, stamped ``stamp``: the node's
        parameters as it started, at its first tick, and the changes that take effect now."""
        self.sim_clock.set(stamp)
        if self._started_with is not None:
            self._parameter_events.publish(parameter_events.encode(stamp, self.get_name(), new=self._started_with))
            self._started_with = None
        scheduled, schedule = self._scheduled, self.schedule
        while scheduled and scheduled[0].tick(schedule.tick_dt) <= schedule.tick(stamp):
            change = scheduled.pop(0)
            result = self.set_parameters_atomically([Parameter(change.name, value=change.value)])
            if not result.successful:  # only if a client's change since the start made it invalid
                self.get_logger().error(f"scheduled change at {change.time} s refused: {result.reason}")
        if self._pending is not None:
            self.params, self._pending = self._pending, None
            self.on_parameters(self.params)
            changed, self._changed = self._changed, {}
            self._parameter_events.publish(parameter_events.encode(stamp, self.get_name(), changed=changed.values()))

    def on_parameters(self, params: list[Any]) -> None:
        """New parameters (the instances of every class), at a tick boundary: apply the live ones."""

    # -- wiring
    def publisher(self, topic: Topic) -> CountedPublisher:
        pub = CountedPublisher(self, topic)
        self.publishers_by_topic[topic.name] = pub
        return pub

    def subscribe(self, topic: Topic, callback: Callable[[bytes], None]) -> Any:
        """A raw subscription: in-process when a LocalBus carries the topic, else on DDS. Returns
        what :meth:`unsubscribe` takes."""
        bus = local_bus.active()
        if bus is not None and bus.carries(topic.name):
            bus.subscribe(topic.name, self.get_name(), callback)
            return topic.name, callback
        return self.create_subscription(message_class(topic.type), ros_name(self, topic), callback,
                                        rclpy_qos(GRAPH_READER_QOS), raw=True)

    def unsubscribe(self, subscription: Any) -> None:
        if isinstance(subscription, tuple):
            topic, callback = subscription
            local_bus.active().unsubscribe(topic, self.get_name(), callback)
        else:
            self.destroy_subscription(subscription)

    def refresh_publishers(self) -> None:
        for pub in self.publishers_by_topic.values():
            pub.refresh()

    def subscribe_ticks(self, schedule: TickSchedule, topics: Sequence[Topic],
                        needs: Callable[[int], Sequence[str]], on_tick: Callable[[int, list[bytes]], None]) -> None:
        """Subscribe to ``topics`` and call ``on_tick(stamp, messages)`` (after ``tick_started``) once
        a tick has every topic ``needs(k)`` names (lockstep.TickInputs)."""
        inputs = TickInputs(schedule, needs, [t.name for t in topics])
        for topic in topics:
            def on_message(data: bytes, name: str = topic.name) -> None:
                try:
                    tick = inputs.offer(name, data)
                except Rejected as exc:
                    self.reject(exc)
                    return
                if tick is not None:
                    self.tick_boundary(tick[0])
                    self.tick_started()
                    on_tick(*tick)
            self.subscribe(topic, on_message)

    def reject(self, rejected: Rejected) -> None:
        """An input message refused: ignore it, say why (log, and WARN on /diagnostics, within the
        report budget). Two different messages for one tick (a Conflict) end the run: :meth:`conflict`."""
        self.rejected += 1
        if isinstance(rejected, Conflict):
            self.conflict(rejected)
        if not self.report_budget.take():
            return
        self.get_logger().warning(f"rejected {rejected}", throttle_duration_sec=1.0)
        stamp = self.get_clock().now().nanoseconds
        msg = rejection_message(self.get_name(), rejected, self.rejected, stamp)
        self.run_token.sign(msg.status[0])
        self.diagnostics.publish(msg)

    def conflict_reason(self, conflict: Conflict) -> str:
        """The abort reason of a Conflict: topic, tick, and the foreign publishers the graph shows."""
        topic = conflict.topic
        expected = next((t.publisher for t in GRAPH_TOPICS if t.name == topic), "")
        foreign = foreign_publishers(self, topic, PARTICIPANTS if expected == EVERY_NODE else (expected,),
                                     signed_members(self.handshake))
        tick = self.schedule.tick(conflict.stamp) if self.schedule is not None else conflict.stamp
        return (f"{self.get_name()}: two different {topic} messages for tick {tick} ({conflict.reason}); "
                f"foreign publishers on {topic}: {', '.join(foreign) or 'none seen in the graph'}")

    def conflict(self, conflict: Conflict) -> None:
        """Ask the simulator to abort the run (signed ``abort`` on the handshake topic)."""
        reason = self.conflict_reason(conflict)
        self.get_logger().error(reason)
        self.handshake.send(hs.ABORT, {"reason": reason})

    def intrusion(self, topic: str, status: Any, problem: str) -> None:
        """A status on ``topic`` that is not the run's: count it, report it (within the budget)."""
        self.intrusions += 1
        if not self.report_budget.take():
            return
        what = f"intrusion on {topic}: '{status.name}' {status.message!r} {problem}"
        self.get_logger().warning(what, throttle_duration_sec=1.0)
        foreign = ", ".join(foreign_publishers(self, topic, signed=signed_members(self.handshake))) or \
            "none seen in the graph"
        report = new_status(f"{self.get_name()}/intrusions", what,
                            {"node": self.get_name(), "topic": topic, "name": status.name, "phase": status.message,
                             "problem": problem, "intrusions": self.intrusions, "foreign_publishers": foreign},
                            codecs.WARN)
        msg = codecs.DiagnosticArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.get_clock().now().nanoseconds, codecs.NS_PER_S)
        msg.status = [self.run_token.sign(report)]
        self.diagnostics.publish(msg)

    # -- statistics
    def tick_started(self) -> None:
        self._tick_start = time.perf_counter()

    def tick_done(self) -> None:
        dt = time.perf_counter() - self._tick_start
        self.ticks += 1
        self.compute_s += dt
        if dt > self.compute_max_s:
            self.compute_max_s = dt

    def published(self) -> dict[str, int]:
        return {name: pub.count for name, pub in self.publishers_by_topic.items()}

    def final_values(self) -> dict[str, Any]:
        values = hs.final_values(self.published(), self.ticks, self.compute_s, self.compute_max_s)
        values["rejected"] = self.rejected
        values["intrusions"] = self.intrusions
        return values

    # -- end
    end_status = ""  # the run's status as the simulator ended it ("" until then)

    @property
    def run_completed(self) -> bool:
        """Whether the run ended done, diverged or crashed: its bag should then hold every message."""
        return self.end_status in run_status.COMPLETED

    def on_run_end(self, status: str) -> None:
        """The simulator ended the run (its final report follows): stop."""
        self.end_status = status
        self.finished = True

    def interrupt(self, reason: str) -> None:
        """SIGINT / SIGTERM: stop now."""
        self.get_logger().info(f"stopping: {reason}")
        self.finished = True

    def flush(self, timeout: float) -> None:
        """Before destruction: wait (at most ``timeout`` s in all) until every subscriber acknowledged
        every message of this node: the handshake's, and those of every graph topic. A reader that
        missed samples (a loaded recorder) gets them again only from a live writer, on its next
        heartbeat; a node that exited at once left the recorder short of the run's last messages."""
        deadline = time.monotonic() + timeout
        self.handshake.flush(timeout)
        for pub in self.publishers_by_topic.values():
            left = deadline - time.monotonic()
            if left <= 0 or not pub.rclpy_publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self.get_logger().warning(f"exiting before every subscriber acknowledged {pub.topic} "
                                          f"(waited {timeout:g} s)")
                return


def share_clock(nodes: Sequence[Node]) -> None:
    """Nodes in one process with the simulator: its SimClock sets every node's clock at each tick it
    starts (one rclpy Time for all, instead of one per node and tick), and theirs set nothing. Their
    clocks still follow the lockstep's ticks only: the simulator starts tick k before any node
    computes it."""
    leader = next((n for n in nodes if isinstance(n, GraphNode) and n.get_name() == SIMULATOR), None)
    if leader is None:
        return
    for node in nodes:
        if node is not leader and isinstance(node, GraphNode):
            leader.sim_clock.clocks += node.sim_clock.clocks
            node.sim_clock.clocks = []
