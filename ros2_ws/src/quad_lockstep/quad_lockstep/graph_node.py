"""The base of every node of the graph: how one node takes part in the lockstep.

:class:`GraphNode`: parameters declared from the node's dataclasses; raw (serialized) publishers
that count what they publish (quad_lockstep.counted_publisher) and subscriptions that hand over the
bytes (quad_msgs_py.codecs encodes and decodes them: no rclpy message objects on the per-tick
path); its clock on the ticks (quad_lockstep.sim_clock); a wall-clock timer for compute
statistics; and its part in the handshake (quad_lockstep.handshake_channel.Handshake, which any
rclpy node, the recorder too, can take). Every input passes
quad_msgs_py.validation before a node computes from it; a rejected one is ignored and reported on
/diagnostics (:meth:`GraphNode.reject`). Parameter changes while the node runs are checked as at
start (quad_lockstep.ros_parameters.CheckedParameters) and take effect at the node's next
tick boundary (:meth:`GraphNode.tick_boundary`), with the changes its ``set_at`` schedules.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Sequence

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter

from quad_msgs_py import codecs, run_status, validation
from quad_msgs_py.codecs import new_status
from quad_lockstep.run_token import RunToken
from quad_lockstep import handshake as hs
from quad_lockstep import local_bus, parameter_events
from quad_lockstep.counted_publisher import CountedPublisher
from quad_lockstep.endpoints import PARTICIPANTS, foreign_publishers, rclpy_qos, ros_name
from quad_lockstep.handshake_channel import Handshake, signed_members
from quad_lockstep.report_budget import ReportBudget
from quad_lockstep.sim_clock import SimClock
from quad_lockstep.ticks import TickInputs, TickSchedule
from quad_lockstep.ros_parameters import CheckedParameters, declare_parameters
from quad_msgs_py.parameters import ParameterSchedule, apply_changes, output_parameters, parse_entry
from quad_msgs_py.tick_plan import ROLE
from quad_msgs_py.topics import (DIAGNOSTICS, EVERY_NODE, GRAPH_READER_QOS, GRAPH_TOPICS, PARAMETER_EVENTS, Topic,
                                 message_class)
from quad_msgs_py.validation import Conflict, Rejected, rejection_message

REMOTE_CHECK_PERIOD = 0.5  # [s] wall: how often an in-process publisher looks for outside subscriptions
STEADY = ClockType.STEADY_TIME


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
        self.tick_inputs: TickInputs | None = None  # the inputs of this node's ticks (subscribe_ticks)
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
        bus, name = local_bus.active(), ros_name(self, topic)
        if bus is not None and bus.carries(name):
            bus.subscribe(name, self.get_name(), callback)
            return name, callback
        return self.create_subscription(message_class(topic.type), name, callback,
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

    def subscribe_ticks(self, schedule: TickSchedule, on_tick: Callable[[int, list[bytes]], None],
                        measures: tuple[Topic, ...] = ()) -> tuple[Topic, ...]:
        """Subscribe to the inputs of this node's role (quad_msgs_py.tick_plan), and to those of its
        ``measures`` the mode reads, and call ``on_tick(stamp, messages)`` (after ``tick_started``)
        once a tick has every message it computes from, in the plan's order (lockstep.TickInputs).
        Returns the topics of a position tick's messages, in their order."""
        role = ROLE[self.get_name()]
        measured = role.measured(measures)
        topics = tuple(dict.fromkeys((*role.inputs, *role.between, *measured)))
        inputs = self.tick_inputs = TickInputs(schedule, role.needs(schedule.decimation, measured),
                                               [t.name for t in topics])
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
        return role.inputs + measured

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
        held = self.tick_inputs.inputs.held() if self.tick_inputs is not None else None
        values = hs.final_values(self.published(), self.ticks, self.compute_s, self.compute_max_s, held)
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


