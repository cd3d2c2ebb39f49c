"""The recorder: its policy (topic selection, QoS, final status) and the node, both inside one process
on an EventsExecutor and as its own process stopped by the final status, SIGTERM or SIGINT."""
from __future__ import annotations

import os
import struct
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
import rclpy
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.experimental import EventsExecutor
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from mcap_ros2.reader import read_ros2_messages

from quad_msgs_py.parameters import ConfigError, ParameterError
from quad_bag.reader import BagError, BagReader
from quad_bag.writer import BagWriter, recover
from quad_lockstep.endpoints import rclpy_qos
from quad_msgs_py.topics import DIAGNOSTICS, QosProfile
from quad_bag.nodes.recorder_node import create_recorder, from_rclpy
from quad_bag.recorder_params import (PUBLISHER_QOS, RECORDER_QOS, FinalStatus,
                                      RecorderParams, default_bag_name, final_status, request_for, sim_log_time)

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

TOPICS = {"/quad/odom": Odometry, "/quad/sim/params": JointState, "/clock": Clock}
# The test graph's tick: 1 s (tick k stamped k s), as the recorder is told, so that its screen
# (quad_bag.screen) takes every message as the graph's
ONE_SECOND_TICKS = ["-p", "attitude_rate:=1.0", "-p", "position_rate:=1.0"]
ONE_SECOND_RATES = [Parameter("attitude_rate", value=1.0), Parameter("position_rate", value=1.0)]
PUB_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
HANG_GUARD = 600.0  # s: a guard against a hang only; minutes on a loaded machine are fine


# -- policy (no ROS graph) ----------------------------------------------------------------------
def test_default_selection_is_the_graph_contract():
    params = RecorderParams(exclude=("/quad/mrac/*",))
    chosen = [t for t in ("/quad/odom", "/quad/mrac/delta_hat", "/quad/sim/params", "/clock", "/diagnostics",
                          "/rosout", "/parameter_events", "/quad/parameter_events", "/lockstep/status", "/quadx")
              if params.selects(t)]
    assert chosen == ["/quad/odom", "/quad/sim/params", "/clock", "/diagnostics", "/quad/parameter_events"]
    with pytest.raises(ParameterError, match="'include'"):
        RecorderParams(include=()).validate("recorder")


def test_request_adapts_to_offers_but_always_keeps_all():
    best_effort = QosProfile(reliability="best_effort")
    latched = QosProfile(durability="transient_local")
    assert request_for([PUBLISHER_QOS, PUBLISHER_QOS]) == RECORDER_QOS
    assert request_for([PUBLISHER_QOS, best_effort]).reliability == "best_effort"
    assert request_for([latched, latched]).durability == "transient_local"
    assert request_for([latched, PUBLISHER_QOS]).durability == "volatile"
    assert {request_for(o).history for o in ([], [best_effort], [latched])} == {"keep_all"}
    qos = rclpy_qos(RECORDER_QOS)
    assert (qos.history.name, qos.reliability.name, qos.durability.name) == (
        "KEEP_ALL", "RELIABLE", "VOLATILE")
    offered = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline=Duration(seconds=1.5),
                         liveliness=LivelinessPolicy.MANUAL_BY_TOPIC)
    assert from_rclpy(offered) == QosProfile("keep_last", 7, "best_effort", "transient_local",
                                             deadline_ns=1_500_000_000, lifespan_ns=0,
                                             liveliness="manual_by_topic", liveliness_lease_duration_ns=0)


def test_final_status_is_read_from_the_simulators_status_only():
    params = RecorderParams()
    running = ("simulator", {"status": "running", "published./quad/odom": "3"})
    other = ("position_controller", {"status": "done", "published./quad/accel_cmd": "7"})
    assert final_status([running, other], params) is None
    done = final_status([other, ("simulator", {"status": "done", "reason": "t_end",
                                               "published./quad/odom": "5", "published./clock": "5"})], params)
    assert done == FinalStatus("done", {"/quad/odom": 5, "/clock": 5})
    assert done.missing({"/quad/odom": 5, "/clock": 3}) == {"/clock": 2}
    assert done.missing({"/quad/odom": 6, "/clock": 5}) == {}
    assert final_status([("simulator", {"status": "aborted"})], params).status == "aborted"
    excluding = RecorderParams(exclude=("/clock",))
    assert final_status([("simulator", {"status": "done", "published./quad/odom": "5", "published./clock": "5"})],
                        excluding).published == {"/quad/odom": 5}
    assert default_bag_name(0.0).startswith("rosbag2_19") and len(default_bag_name()) == len("rosbag2_2025_01_01-00_00_00")


def test_sim_log_time_is_the_payload_stamp_on_lockstep_topics_else_the_latest_clock():
    encapsulation = b"\x00\x01\x00\x00"
    stamped = encapsulation + struct.pack("<iI", 3, 250) + b"rest of the message"
    assert sim_log_time(stamped, 4, 7) == 3_000_000_250
    assert sim_log_time(stamped, None, 7) == 7  # a topic outside the lockstep: the latest /clock
    array = encapsulation + struct.pack("<I", 2) + struct.pack("<iI", 5, 9)  # a MarkerArray's first marker
    assert sim_log_time(array, 8, 7) == 5_000_000_009
    assert sim_log_time(encapsulation + b"\x01\x02", 4, 7) == 7  # too short to hold a stamp
    assert sim_log_time(encapsulation + struct.pack("<iI", -1, 0), 4, 7) == 7  # before t = 0: no sim time


# -- the node -----------------------------------------------------------------------------------
def _message(topic: str, k: int):
    if topic == "/quad/odom":
        m = Odometry()
        m.header.stamp.sec, m.header.frame_id, m.child_frame_id = k, "world", "base_link"
        m.pose.pose.position.x = 0.5 * k
        return m
    if topic == "/quad/sim/params":  # empty velocity/effort: the wire format rosbags must accept
        m = JointState(name=["rotor_1"], position=[float(k)])
        m.header.stamp.sec = k
        return m
    return Clock(clock=Time(sec=k))


def _sequence(topic: str, msg) -> int:
    return msg.clock.sec if topic == "/clock" else msg.header.stamp.sec


def _status(published: dict[str, int], status: str = "done") -> DiagnosticArray:
    values = [KeyValue(key="status", value=status)] + [
        KeyValue(key=f"published.{t}", value=str(n)) for t, n in published.items()]
    return DiagnosticArray(status=[DiagnosticStatus(name="simulator", values=values)])


class Graph:
    """A test publisher node (as the simulator: TOPICS and /diagnostics) in its own context/domain."""

    def __init__(self, domain: int, extra_nodes=()) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("simulator", context=self.context)
        self.pubs = {t: self.node.create_publisher(c, t, PUB_QOS) for t, c in TOPICS.items()}
        self.diagnostics = self.node.create_publisher(DiagnosticArray, "/diagnostics", PUB_QOS)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.published = {t: 0 for t in TOPICS}

    def spin_until(self, condition, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def wait_for_recorder(self) -> None:
        """Every topic matched: one recorder subscription each, two on /diagnostics (status + raw)."""
        ok = self.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in self.pubs.values())
                             and self.diagnostics.get_subscription_count() >= 2, HANG_GUARD)
        assert ok, "the recorder never subscribed to every topic"

    def publish_tick(self) -> None:
        for topic, pub in self.pubs.items():
            pub.publish(_message(topic, self.published[topic]))
            self.published[topic] += 1

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _check_bag(path: Path, per_topic: dict[str, int], diagnostics: int = 1) -> None:
    """Exactly the published messages, in order and intact, by our reader and by rosbags."""
    expected = dict(per_topic, **{"/diagnostics": diagnostics})
    reader = BagReader(path, strict=True)
    assert reader.counts() == expected
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]} == expected
    qos = yaml.safe_load(reader.topics["/quad/odom"].offered_qos_profiles)
    assert [(q["reliability"], q["durability"]) for q in qos] == [("reliable", "volatile")]
    seen: dict[str, list[int]] = {t: [] for t in TOPICS}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as any_reader:
        for connection, _, raw in any_reader.messages():
            msg = any_reader.deserialize(raw, connection.msgtype)
            if connection.topic in TOPICS:
                seen[connection.topic].append(_sequence(connection.topic, msg))
                if connection.topic == "/quad/odom":
                    assert msg.pose.pose.position.x == 0.5 * seen["/quad/odom"][-1]
    assert seen == {t: list(range(n)) for t, n in per_topic.items()}


@contextmanager
def in_process(tmp_path: Path, domain: int, ticks: int, **params):
    """A recorder on the test graph's executor in ROS domain ``domain``, ``ticks`` ticks published and
    received; yields both."""
    graph = Graph(domain)
    try:
        recorder = create_recorder(RecorderParams(bag=str(tmp_path / "bag"), discovery_period=0.02, **params),
                                   context=graph.context, parameter_overrides=ONE_SECOND_RATES)
        graph.executor.add_node(recorder)
        graph.wait_for_recorder()
        for _ in range(ticks):
            graph.publish_tick()
            graph.executor.spin_once(timeout_sec=0.001)
        yield graph, recorder
        recorder.destroy_node()
    finally:
        graph.close()


@pytest.mark.parametrize("log_time", ["sim", "receive"])
def test_log_times_are_sim_times_or_on_request_wall_receive_times(tmp_path, log_time, ros_domain):
    """sim: every lockstep message at its stamp (k s at tick k), a topic outside the lockstep (one
    outside the contract, recorded through ``extra_topics``) at the /clock received before it; the
    publish time is the wall receive time. receive: both wall time."""
    graph = Graph(ros_domain)
    note = graph.node.create_publisher(String, "/quad/extra/note", PUB_QOS)
    try:
        recorder = create_recorder(RecorderParams(bag=str(tmp_path / "bag"), discovery_period=0.02,
                                                  log_time=log_time, extra_topics=("/quad/extra/*",)),
                                   context=graph.context, parameter_overrides=ONE_SECOND_RATES)
        graph.executor.add_node(recorder)
        graph.wait_for_recorder()
        assert graph.spin_until(lambda: note.get_subscription_count() >= 1, HANG_GUARD)
        before = time.time_ns()
        for k in range(5):
            graph.publish_tick()  # odom, sim params, clock stamped k s
            assert graph.spin_until(lambda: recorder.counts.get("/clock", 0) == k + 1, HANG_GUARD)
            note.publish(String(data=str(k)))
            assert graph.spin_until(lambda: recorder.counts.get("/quad/extra/note", 0) == k + 1, HANG_GUARD)
        assert graph.spin_until(lambda: all(recorder.counts.get(t, 0) == 5 for t in TOPICS), HANG_GUARD)
        after = time.time_ns()
        recorder.destroy_node()
    finally:
        graph.close()
    times: dict[str, list[tuple[int, int]]] = {}
    for m in read_ros2_messages(str(tmp_path / "bag" / "bag_0.mcap")):  # an independent reader
        times.setdefault(m.channel.topic, []).append((m.log_time_ns, m.publish_time_ns))
    assert sorted(times) == sorted([*TOPICS, "/quad/extra/note"])
    for topic, rows in times.items():
        assert len(rows) == 5 and all(before <= pub <= after for _, pub in rows)
        if log_time == "sim":
            assert [log for log, _ in rows] == [k * 1_000_000_000 for k in range(5)], topic
        else:
            assert all(log == pub for log, pub in rows)


def test_recorder_in_one_process_closes_on_done_once_every_count_arrived(tmp_path, ros_domain):
    with in_process(tmp_path, ros_domain, 200, drain_timeout=5.0) as (graph, recorder):
        # The final status announces 5 more messages per topic than published so far: they are in
        # flight; the recorder must wait for them, then close by itself.
        graph.diagnostics.publish(_status({**{t: n + 5 for t, n in graph.published.items()}, DIAGNOSTICS.name: 1}))
        graph.spin_until(lambda: False, 0.1)
        assert not recorder.finished
        for _ in range(5):
            graph.publish_tick()
        assert graph.spin_until(lambda: recorder.finished, HANG_GUARD)
        graph.publish_tick()  # after the close: ignored, not an error
        graph.spin_until(lambda: False, 0.05)
    _check_bag(tmp_path / "bag", {t: 205 for t in TOPICS})


def test_recorder_closes_after_drain_timeout_when_counts_never_arrive(tmp_path, ros_domain):
    with in_process(tmp_path, ros_domain, 50, drain_timeout=0.3, compression="zstd") as (graph, recorder):
        graph.diagnostics.publish(_status({"/quad/odom": 60}, status="aborted"))
        start = time.monotonic()
        assert graph.spin_until(lambda: recorder.finished, HANG_GUARD)
        assert time.monotonic() - start >= 0.3
    _check_bag(tmp_path / "bag", {t: 50 for t in TOPICS})
    assert BagReader(tmp_path / "bag").compressions == {"zstd"}


def test_interrupted_recorder_closes_once_the_queue_is_quiet(tmp_path, ros_domain):
    # drain_timeout an hour: closing at all shows it closed on the quiet queue, not at the deadline
    with in_process(tmp_path, ros_domain, 30, quiet_period=0.2, drain_timeout=3600.0) as (graph, recorder):
        recorder.interrupt("launcher stopping")
        for _ in range(10):  # still arriving after the interrupt: recorded
            graph.publish_tick()
        start = time.monotonic()
        assert graph.spin_until(lambda: recorder.finished, HANG_GUARD)
        assert 0.2 <= time.monotonic() - start
    _check_bag(tmp_path / "bag", {t: 40 for t in TOPICS}, diagnostics=0)


def test_recorder_refuses_to_overwrite_a_bag(tmp_path, ros_domain):
    BagWriter(tmp_path / "bag").close()
    graph = Graph(ros_domain)
    try:
        with pytest.raises(ConfigError, match=r"^recorder: .*bag_0.mcap exists already"):
            create_recorder(RecorderParams(bag=str(tmp_path / "bag")), context=graph.context)
    finally:
        graph.close()


def _start_recorder(bag: Path, domain: int, *ros_args: str) -> subprocess.Popen:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen([sys.executable, "-m", "quad_bag.nodes.recorder_node", "--ros-args",
                             "-p", f"bag:={bag}", "-p", "discovery_period:=0.02", *ONE_SECOND_TICKS, *ros_args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@contextmanager
def recorder_process(bag: Path, domain: int, ticks: int, *ros_args: str):
    """A recorder process recording into ``bag``, matched with the test graph in ROS domain
    ``domain``, ``ticks`` ticks published; yields (graph, process). Then the graph is closed and the
    process killed if it still runs."""
    recorder = _start_recorder(bag, domain, *ros_args)
    graph = Graph(domain)
    try:
        graph.wait_for_recorder()
        for _ in range(ticks):
            graph.publish_tick()
            graph.executor.spin_once(timeout_sec=0.001)
        yield graph, recorder
    finally:
        graph.close()
        if recorder.poll() is None:
            recorder.kill()


def test_recorder_process_records_exactly_what_was_published_and_exits_on_done(tmp_path, ros_domain):
    with recorder_process(tmp_path / "bag", ros_domain, 300) as (graph, recorder):
        # as the simulator's final status does, its count of /diagnostics includes the status itself:
        # the recorder closes once that message too is in the bag
        graph.diagnostics.publish(_status({**graph.published, DIAGNOSTICS.name: 1}))
        graph.spin_until(lambda: recorder.poll() is not None, HANG_GUARD)
    out = recorder.communicate()[0]
    assert recorder.returncode == 0, out
    assert "closed (simulator status 'done')" in out
    _check_bag(tmp_path / "bag", {t: 300 for t in TOPICS})


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_recorder_process_stopped_by_a_signal_keeps_everything_it_received(tmp_path, signum, ros_domain):
    with recorder_process(tmp_path / "bag", ros_domain, 100) as (graph, recorder):
        before = dict(graph.published)
        graph.spin_until(lambda: False, 0.5)  # delivered well before the signal
        recorder.send_signal(signum)
        stop_publishing = time.monotonic() + 0.3
        while time.monotonic() < stop_publishing:
            graph.publish_tick()  # still publishing while the recorder stops
            graph.executor.spin_once(timeout_sec=0.002)
        graph.spin_until(lambda: recorder.poll() is not None, HANG_GUARD)
    out = recorder.communicate()[0]
    assert recorder.returncode == 128 + signum, out  # the runner's convention for a stop by signal
    assert f"closed (signal {signal.Signals(signum).name})" in out
    counts = BagReader(tmp_path / "bag", strict=True).counts()
    assert all(counts[t] >= before[t] for t in TOPICS), (counts, before)
    # No message after the signal is missing in the middle: every topic is a gap-free prefix.
    _check_bag(tmp_path / "bag", {t: counts[t] for t in TOPICS}, diagnostics=0)


def test_recorder_process_refuses_a_bad_parameter(tmp_path, ros_domain):
    recorder = _start_recorder(tmp_path / "bag", ros_domain, "-p", "compression:=lz4")
    out = recorder.communicate(timeout=HANG_GUARD)[0]
    assert recorder.returncode == 2
    assert "recorder: parameter 'compression' = 'lz4' is invalid; allowed: none | zstd" in out
    assert "Traceback" not in out


def test_recorder_process_killed_leaves_its_complete_chunks_recoverable(tmp_path, ros_domain):
    with recorder_process(tmp_path / "bag", ros_domain, 300, "-p", "chunk_size:=4096") as (graph, recorder):
        # 300 ticks: about 100 chunks of 4 KiB. Killed once its complete chunks on disk hold 90 % of them
        written = {"messages": 0}

        def on_disk() -> bool:
            try:
                written["messages"] = sum(BagReader(tmp_path / "bag").counts().values())
            except BagError:  # not created yet, or not yet a readable start
                return False
            return written["messages"] > 0.9 * 300 * len(TOPICS)
        assert graph.spin_until(on_disk, HANG_GUARD)
        recorder.kill()
        recorder.wait(HANG_GUARD)
    assert not (tmp_path / "bag" / "metadata.yaml").exists()
    damaged = BagReader(tmp_path / "bag")
    assert damaged.truncated
    kept = damaged.counts()
    assert sum(kept.values()) >= written["messages"]  # the kill loses at most the chunk being filled
    result = recover(tmp_path / "bag")
    assert result.counts == kept
    _check_bag(tmp_path / "bag", {t: kept[t] for t in TOPICS}, diagnostics=0)
