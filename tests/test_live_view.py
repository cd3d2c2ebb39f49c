"""The live view (--foxglove): what a Foxglove client gets is what the bag holds, and a viewer never
changes the run.

The client (tests/foxglove_client.py) is written from the protocol's public description, with no
project code: RFC 6455 over a plain socket and the Foxglove WebSocket protocol (subprotocol
``foxglove.sdk.v1``, the ``advertise`` / ``subscribe`` ops, binary ``messageData`` frames); it
decodes the CDR with rosbags from the advertised ``ros2msg`` schema text. Every wait is on a
message or a condition; the timeouts only guard against a hang.
"""
from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from foxglove_client import HANG_GUARD, FoxgloveClient, decoder, free_port
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from quad_bag.live_view import LiveView, LiveViewError, check_address, parse_address
from quad_bag.schema import message_definition
from quad_faults.run import SEQUENTIAL_TOPICS_SKIPPED, Run, bag_differences, bag_messages

ROOT = Path(__file__).resolve().parents[1]


# -- the address, without a graph ---------------------------------------------------------------

def test_an_address_is_host_and_port_with_this_machine_as_the_default_host():
    assert parse_address("8765") == ("127.0.0.1", 8765)
    assert parse_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_address("[::1]:9000") == ("::1", 9000)
    for bad in ("", "port", ":8765", "host:", "host:0", "host:70000"):
        with pytest.raises(LiveViewError, match="is not \\[HOST:\\]PORT"):
            parse_address(bad)


def test_a_port_in_use_and_a_host_that_is_not_here_are_refused_in_one_line():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(LiveViewError, match=f"^127.0.0.1:{port}: the port is in use$"):
            check_address("127.0.0.1", port)
        with pytest.raises(LiveViewError, match="the port is in use"):
            LiveView("127.0.0.1", port)
    with pytest.raises(LiveViewError, match="unknown host no-such-host.invalid"):
        check_address("no-such-host.invalid", 8765)
    with pytest.raises(LiveViewError, match="is not an address of this machine"):
        check_address("192.0.2.1", 8765)  # TEST-NET-1 (RFC 5737): never an address of this machine
    check_address("127.0.0.1", free_port())


def test_a_client_gets_the_bytes_and_log_time_it_was_handed_with_the_bags_schema():
    view = LiveView("127.0.0.1", free_port())
    try:
        definition = message_definition("geometry_msgs/msg/Vector3Stamped")
        view.add_topic("/quad/mrac/delta_hat", "geometry_msgs/msg/Vector3Stamped")
        client = FoxgloveClient(int(view.address.rsplit(":", 1)[1]))
        store = get_typestore(Stores.ROS2_JAZZY)
        types = store.types
        stamp = types["builtin_interfaces/msg/Time"](sec=3, nanosec=5)
        sent = store.serialize_cdr(types["geometry_msgs/msg/Vector3Stamped"](
            header=types["std_msgs/msg/Header"](stamp=stamp, frame_id="world"),
            vector=types["geometry_msgs/msg/Vector3"](x=1.5, y=-2.0, z=0.25)), "geometry_msgs/msg/Vector3Stamped")
        got = []

        def read():
            for message in client.messages({"/quad/mrac/delta_hat"}):
                got.append(message)
                break
        # the subscription reaches the server at some point: log until a message arrives
        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        end = time.monotonic() + HANG_GUARD
        while reader.is_alive() and time.monotonic() < end:
            view.log("/quad/mrac/delta_hat", bytes(sent), 3_000_000_005)
            reader.join(0.01)
        assert got, "no message within the hang guard"
        topic, log_time, payload = got[0]
        channel = client.channels[topic]
        assert (channel["schema"], channel["schemaName"]) == (definition.text, definition.type_name)
        assert (log_time, payload) == (3_000_000_005, bytes(sent))
        message = decoder(channel)(payload)
        assert (message.vector.x, message.vector.y, message.vector.z) == (1.5, -2.0, 0.25)
        assert message.header.frame_id == "world"
        client.close()
    finally:
        view.close()


# -- the launcher ------------------------------------------------------------------------------

def launch(*args: str, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "launch.py"), "--out", str(out), *args],
                          capture_output=True, text=True, timeout=HANG_GUARD, cwd=ROOT)


def test_the_launcher_refuses_a_port_in_use_and_a_bad_host_in_one_line_before_any_node_starts(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = launch("--foxglove", str(port), out=tmp_path / "in_use")
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"launch.py: --foxglove 127.0.0.1:{port}: the port is in use"]
    done = launch("--foxglove", "no-such-host.invalid:8765", out=tmp_path / "bad_host")
    assert done.returncode == 2 and len(done.stderr.splitlines()) == 1
    assert done.stderr.startswith("launch.py: --foxglove no-such-host.invalid:8765: unknown host no-such-host.invalid")
    assert not (tmp_path / "in_use").exists() and not (tmp_path / "bad_host").exists()  # nothing started


# -- the graph: live view against the bag, and the run with and without a viewer ----------------

RUN_ARGS = ("--duration", "4")
SERVED = "live on ws://"  # the recorder's line once its server listens


def served(run: Run) -> None:
    """Until the recorder's server listens (its log line), or the run ended."""
    end = time.monotonic() + HANG_GUARD
    while not any(SERVED in line for line in run.lines):
        assert run.proc.poll() is None, f"the run ended before its live view listened:\n{run.stderr[-3000:]}"
        assert time.monotonic() < end, "the live view did not listen within the hang guard"
        time.sleep(0.01)


class Viewer(threading.Thread):
    """A client in a thread of its own: takes every message of ``topics`` (None: every topic) until the
    server closes; with ``stall`` it stops reading after the first message of /quad/odom (a viewer
    that hangs: its socket stays open and full until the run is over)."""

    def __init__(self, port: int, topics: set[str] | None, stall: bool = False) -> None:
        super().__init__(daemon=True)
        self.client = FoxgloveClient(port)
        self.topics, self.stall = topics, stall
        self.got: list[tuple[str, int, bytes]] = []
        self.stalled = threading.Event()

    def run(self) -> None:
        for message in self.client.messages(self.topics):
            self.got.append(message)
            if self.stall and message[0] == "/quad/odom":
                self.stalled.set()
                return


def bag_by_stamp(bag: Path, topics: set[str]) -> dict[tuple[str, int], tuple[int, bytes, object]]:
    """(topic, header stamp [ns]) -> (log time, CDR bytes, message) of the bag, read by rosbags."""
    out = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for con, log_time, raw in reader.messages([c for c in reader.connections if c.topic in topics]):
            message = reader.deserialize(raw, con.msgtype)
            stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
            out[(con.topic, stamp)] = (log_time, bytes(raw), message)
    return out


def odom_values(m) -> tuple:
    p, q, v, w = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist.linear, m.twist.twist.angular
    return (m.header.frame_id, m.child_frame_id, p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z)


def vector_values(m) -> tuple:
    return m.header.frame_id, m.vector.x, m.vector.y, m.vector.z


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """One configuration flown three times: composed without a viewer; composed with a viewer taking
    every topic; one process per node with a viewer of /quad/odom and /quad/mrac/delta_hat beside
    one that stops reading (the recorder acknowledges the ticks the simulator waits for, so a
    recorder held by a viewer would hold the run)."""
    base = tmp_path_factory.mktemp("live")
    plain = Run(base / "plain", *RUN_ARGS, "--composed")
    assert plain.wait(HANG_GUARD) == 0, plain.stderr[-3000:]
    flown = {"plain": (plain, [])}
    for name, layout, viewers in (("composed", ["--composed"], [None]),
                                  ("processes", [], [{"/quad/odom", "/quad/mrac/delta_hat"}, "stall"])):
        port = free_port()
        run = Run(base / name, *RUN_ARGS, *layout, "--foxglove", str(port))
        served(run)
        started = [Viewer(port, None if v in (None, "stall") else v, stall=v == "stall") for v in viewers]
        for viewer in started:
            viewer.start()
        assert run.wait(HANG_GUARD) == 0, run.stderr[-3000:]
        for viewer in started:
            viewer.join(HANG_GUARD if not viewer.stall else 0)
            viewer.client.close()
        flown[name] = (run, started)
    return flown


@pytest.mark.slow
@pytest.mark.parametrize("layout", ["composed", "processes"])
def test_a_run_with_a_viewer_connected_records_the_same_bag_as_without(flights, layout):
    plain, _ = flights["plain"]
    run, viewers = flights[layout]
    assert all(v.got for v in viewers), "a viewer got nothing: it was not connected during the run"
    if layout == "processes":
        assert viewers[1].stalled.is_set()  # and one stopped reading while the run went on
    assert bag_differences(bag_messages(plain.out / "bag"), bag_messages(run.out / "bag")) == []
    results = [json.loads((r.out / "status.json").read_text()) for r in (plain, run)]
    ends = [(s["status"], s["ticks"], {t: n for t, n in s["published"].items() if t not in SEQUENTIAL_TOPICS_SKIPPED})
            for s in results]
    assert ends[0] == ends[1]


@pytest.mark.slow
def test_a_viewer_decodes_from_the_advertised_schema_the_values_the_bag_holds_at_the_same_stamps(flights):
    run, (viewer, _) = flights["processes"]
    topics = {"/quad/odom", "/quad/mrac/delta_hat"}
    bag = bag_by_stamp(run.out / "bag", topics)
    decode = {t: decoder(viewer.client.channels[t]) for t in topics}
    seen = {t: 0 for t in topics}
    for topic, log_time, payload in viewer.got:
        message = decode[topic](payload)
        stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        bag_log_time, bag_bytes, bag_message = bag[(topic, stamp)]
        assert (log_time, payload) == (bag_log_time, bag_bytes)  # sim time: the stamp, as in the bag
        values = odom_values if topic == "/quad/odom" else vector_values
        assert values(message) == values(bag_message)
        seen[topic] += 1
    assert all(seen.values()), seen
    assert any(v != 0.0 for _, _, m in bag.values() if hasattr(m, "vector") for v in vector_values(m)[1:])


@pytest.mark.slow
@pytest.mark.parametrize("layout", ["composed", "processes"])
def test_a_viewer_changes_a_live_gain_through_the_nodes_checks_and_the_bag_records_the_change(tmp_path, layout):
    """The protocol's parameters while the graph flies: the viewer lists only the live parameters,
    reads one, sets it (a whole number for a double: it arrives as a double), and a bad value comes
    back refused with the node's reason and the value it keeps; the bag records the one change."""
    import signal
    port = free_port()
    run = Run(tmp_path / "run", "--duration", "600", *(["--composed"] if layout == "composed" else []),
              "--foxglove", str(port), "--set", "simulator.progress_period=0.05")
    gain = "position_controller.nn.gamma_w"
    try:
        served(run)
        client = FoxgloveClient(port)
        run.wait_for_tick(200)
        client.send_json({"op": "getParameters", "parameterNames": [], "id": "all"})
        listed = {p["name"] for p in client.next_op({"parameterValues"})["parameters"]}
        assert {gain, "attitude_controller.mrac.nn.gamma_w"} <= listed
        assert "position_controller.mode" not in listed and not any(n.startswith("simulator.") for n in listed)
        client.send_json({"op": "getParameters", "parameterNames": [gain], "id": "get"})
        got = client.next_op({"parameterValues"})
        assert got["id"] == "get" and [(p["name"], p["value"]) for p in got["parameters"]] == [(gain, 10.0)]
        client.send_json({"op": "setParameters", "parameters": [{"name": gain, "value": 5}], "id": "set"})
        got = client.next_op({"parameterValues", "status"})
        assert got["op"] == "parameterValues" and got["id"] == "set", got
        assert [(p["name"], p["value"]) for p in got["parameters"]] == [(gain, 5.0)]
        client.send_json({"op": "setParameters", "parameters": [{"name": gain, "value": -1.0}], "id": "bad"})
        answers = {op["op"]: op for op in (client.next_op({"parameterValues", "status"}) for _ in range(2))}
        assert answers["status"]["level"] == 2 and f"{gain} = -1.0 refused" in answers["status"]["message"]
        assert "nn.gamma_w" in answers["status"]["message"].split("refused: ", 1)[1]  # the node's own reason
        assert [(p["name"], p["value"]) for p in answers["parameterValues"]["parameters"]] == [(gain, 5.0)]
        run.wait_for_tick(run.ticks + 300)
        run.proc.send_signal(signal.SIGINT)
        client.close()
    finally:
        if run.proc.poll() is None:
            run.proc.send_signal(signal.SIGINT)
    assert run.wait(HANG_GUARD) == 128 + signal.SIGINT, run.stderr[-3000:]
    changes = []
    with AnyReader([run.out / "bag"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        events = [c for c in reader.connections if c.topic == "/quad/parameter_events"]
        for con, _, raw in reader.messages(events):
            event = reader.deserialize(raw, con.msgtype)
            changes += [(event.node, p.name, p.value.double_value) for p in event.changed_parameters]
    assert changes == [("/position_controller", "nn.gamma_w", 5.0)]
