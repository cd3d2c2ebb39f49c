"""One run over two hosts: two network namespaces joined by a virtual Ethernet pair, the simulator on
one, the launcher with every other node and the recorder on the other, over DDS (docs/reliability.md,
"To run across machines"). Needs root (ip netns); skipped where the machine does not allow network
namespaces."""
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from quad_launcher.domain import DomainLease
from quad_lockstep.run_token import RUN_TOKEN_ENV

from conftest import EXTERNAL_LINE, external_env

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
HANG_GUARD = 900.0  # s: minutes on a loaded machine are fine
def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def veth_bytes(ns: str) -> int:
    """Bytes the namespace's end of the pair has sent (its kernel counter)."""
    return int(subprocess.run(["ip", "netns", "exec", ns, "cat", f"/sys/class/net/{ns}v/statistics/tx_bytes"],
                              check=True, capture_output=True, text=True).stdout)


@pytest.fixture
def two_hosts():
    """(netns A, address A, netns B, address B), joined by a veth pair; removed afterwards."""
    tag = os.getpid() % 10_000
    a, b, subnet = f"qm{tag}a", f"qm{tag}b", f"10.79.{tag % 250}"
    try:
        ip("netns", "add", a)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"network namespaces are not allowed here: {getattr(exc, 'stderr', exc)}")
    try:
        ip("netns", "add", b)
        ip("link", "add", f"{a}v", "type", "veth", "peer", "name", f"{b}v")
        for ns, side, host in ((a, f"{a}v", 1), (b, f"{b}v", 2)):
            ip("link", "set", side, "netns", ns)
            ip("-n", ns, "addr", "add", f"{subnet}.{host}/24", "dev", side)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", side, "up")
            ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", side)  # DDS discovery's multicast
        yield a, f"{subnet}.1", b, f"{subnet}.2"
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def test_a_run_spread_over_two_hosts_keeps_its_handshake_and_flies_equal_to_the_offline_runner(tmp_path, two_hosts):
    a, address_a, b, address_b = two_hosts
    lease, out = DomainLease(), tmp_path / "run"
    env = {**os.environ, "QUAD_MRAC_DOMAIN_LOCKS": str(tmp_path / "locks")}
    sent_before = veth_bytes(b)
    env.pop(RUN_TOKEN_ENV, None)
    launcher = subprocess.Popen(
        ["ip", "netns", "exec", a, sys.executable, str(ROOT / "scripts" / "launch.py"), "--config",
         str(ROOT / "config" / "paper_T10.yaml"), "--external", "simulator", "--duration", "0.5", "--check-offline",
         "--domain-id", str(lease.id), "--discovery", "subnet", "--static-peers", address_b, "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
    lines: list[str] = []
    announced = threading.Event()

    def read() -> None:
        for line in launcher.stderr:
            lines.append(line)
            if EXTERNAL_LINE.search(line):
                announced.set()
        announced.set()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert announced.wait(HANG_GUARD)  # a hang guard only
        waiting = next((m for m in map(EXTERNAL_LINE.search, lines) if m), None)
        assert waiting is not None, "".join(lines)[-3000:]
        host_b = {**env, "ROS_DOMAIN_ID": waiting["domain"], "ROS_AUTOMATIC_DISCOVERY_RANGE": waiting["range"],
                  "ROS_STATIC_PEERS": address_a, **external_env(waiting)}
        simulator = subprocess.run(["ip", "netns", "exec", b, sys.executable, "-m", "quad_sim.nodes.simulator_node",
                                    *waiting["args"].split()], env=host_b, capture_output=True, text=True,
                                   timeout=HANG_GUARD)
        sent = veth_bytes(b) - sent_before
        code = launcher.wait(HANG_GUARD)
        reader.join(10)
    finally:
        if launcher.poll() is None:
            launcher.kill()
        lease.release()
    assert waiting["range"] == "SUBNET"
    assert simulator.returncode == 0, simulator.stderr[-3000:]
    assert code == 0, "".join(lines)[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "done" and m["ticks"] == 500 and "bag_missing" not in m
    assert m["intrusions"] == 0 and "still running" not in "".join(lines)  # every node stopped on its own
    assert set(m["offline_difference"].values()) == {0.0}, m["offline_difference"]  # every signal, bit for bit
    # the simulator's messages crossed the pair: more bytes left host B than its odometry in the bag holds
    odometry = sum(len(raw) for raw in bag_payloads(out / "bag", "/quad/odom"))
    assert sent > odometry > 0, (sent, odometry)


def bag_payloads(bag: Path, topic: str) -> list[bytes]:
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        return [bytes(raw) for _, _, raw in reader.messages([c for c in reader.connections if c.topic == topic])]
