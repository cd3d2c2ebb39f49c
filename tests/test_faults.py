"""Faults, divergence, repeatability and isolation of whole-graph runs (scripts/faults.py).

The short fault campaign: each of the six nodes SIGKILLed at a random (seeded) tick (one process
per node), and SIGINT and SIGTERM to the launcher (both layouts), four runs at a time. For each: the launcher's
exit status and how fast it exits, no process left, the bag readable by rosbags and mcap_ros2 with
odometry stamped every tick from 0 on, and the final status naming what happened. Then a run that
diverges, two runs of one config in each layout (identical bags, equal to the offline runner), and
four runs at once (each identical to the run alone). Short runs: about a second of sim time.
"""
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import psutil
import pytest

from quad_bag.reader import BagReader
from quad_msgs_py.topics import DIAGNOSTICS, DISTURBANCE, GRAPH_TOPICS, IMU, ODOM_TRUE, ROTOR_SPEEDS, WIND
from quad_launcher.domain import LOCK_DIR, DomainLease
from quad_launcher.shm import PREFIX, SHM_DIR, ShmLedger
from quad_faults.campaign import NODES, run_fault
from quad_faults.run import Run, bag_differences, bag_messages, discovery_ports, independent_read, wait_gone

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

KILL_TICKS = (400, 900)  # a recorder chunk is ~300 ticks: a killed recorder keeps at least one
EXPECTED = {(f"kill:{n}", "processes"): (1, f"node '{n}' died (killed by SIGKILL)") for n in NODES}
for _layout in ("processes", "composed"):
    EXPECTED.update({("sigint", _layout): (130, "interrupted by signal SIGINT"),
                     ("sigterm", _layout): (143, "interrupted by signal SIGTERM")})


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    base = tmp_path_factory.mktemp("faults")
    with ThreadPoolExecutor(4) as pool:
        futures = {(case, layout): pool.submit(run_fault, case, base / f"{layout}-{case.replace(':', '-')}", 5,
                                               60.0, layout, KILL_TICKS) for case, layout in EXPECTED}
        return {key: f.result() for key, f in futures.items()}


@pytest.mark.parametrize("case,layout", list(EXPECTED), ids=[f"{c}-{lay}" for c, lay in EXPECTED])
def test_a_fault_ends_the_run_cleanly_and_leaves_a_readable_bag(campaign, case, layout):
    r = campaign[case, layout]
    code, words = EXPECTED[case, layout]
    assert r.exit_code == code and r.status == "aborted" and words in r.reason, (r.exit_code, r.reason)
    # stopping everything, closing the bag, metrics.json: every process ended on the launcher's first
    # signal (none outlived its grace to need SIGTERM or SIGKILL), the run's own reason says why it
    # stopped (above), and it stopped long before its 60 s of sim time (a killed simulator reports no
    # ticks: its odometry below shows how far it went; r.exit_s is a measurement only)
    assert r.escalated == [] and r.ticks < 60_000, (r.escalated, r.ticks)
    assert r.left == []
    assert r.shm_seen > 0 and r.shm_left == []  # the FastDDS files of its killed processes removed
    assert r.reader_errors == {}
    ticks = set(r.odom_ticks.values())
    assert len(ticks) == 1  # both readers see the same odometry
    (n,) = ticks
    if case == "kill:recorder":  # its open chunk dies with it: every complete chunk is kept
        # (fault_tick is what the progress line showed when the signal went out; the graph runs on
        # until the signal lands, so the recorder may hold a few ticks more)
        assert n is not None and n > 0 and "recovered" in r.bag_note
    else:
        assert n is not None and n >= r.fault_tick  # every tick up to the fault, from 0, no gap


def test_the_campaign_leaves_none_of_its_runs_fastdds_files_in_dev_shm(campaign):
    seen = sum(r.shm_seen for r in campaign.values())
    left = [f for r in campaign.values() for f in r.shm_left]
    assert seen > 0 and left == []  # counted by the PIDs of each run's processes: others' files are not ours


def test_a_fastdds_file_a_live_process_still_holds_is_not_removed_at_the_end_of_a_run():
    # Another run's participant maps a segment our processes mapped too (two graphs in their own
    # namespaces on one domain): removing it broke that run. A child holds a fastrtps_ file open.
    path = SHM_DIR / f"{PREFIX}quad_mrac_test_{os.getpid()}"
    path.write_bytes(b"\0" * 64)
    holder = subprocess.Popen([sys.executable, "-c", f"f = open({str(path)!r}); print('open', flush=True); input()"],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "open\n"
        ledger = ShmLedger()
        ledger.note([holder.pid])
        assert ledger.seen == {str(path)}
        other = ShmLedger()
        other.seen = set(ledger.seen)  # a run that saw it in its own (now dead) process
        assert other.remove_dead() == [] and path.exists()
        holder.communicate("\n")
        assert ledger.remove_dead() == [str(path)] and not path.exists()
    finally:
        holder.kill()
        path.unlink(missing_ok=True)


def test_a_diverging_run_ends_diverged_naming_the_tick_and_still_writes_its_bag(tmp_path):
    run = Run(tmp_path / "div", "--composed", "--duration", "3", "--set", "position_controller.reference_model.omega_n=1000")
    assert run.wait() == 1
    m = run.metrics()
    assert m["status"] == "diverged" and m["reason"].startswith(f"tick {m['ticks'] - 1} (state at t = ")
    assert "tilt" in m["reason"] or "altitude" in m["reason"] or "finite" in m["reason"]
    assert 0 < m["ticks"] < 3000
    found = independent_read(tmp_path / "div" / "bag")
    assert len(found["rosbags"]["odom_stamps"]) == len(found["mcap_ros2"]["odom_stamps"]) == m["ticks"]
    assert wait_gone(run) == []


@pytest.fixture(scope="module")
def alone(tmp_path_factory):
    """Two runs of one config in each layout, one at a time, each checked against the offline runner."""
    base = tmp_path_factory.mktemp("alone")
    runs = {}
    for layout in ("composed", "processes"):
        for i in range(2):
            run = Run(base / f"{layout}{i}", "--duration", "1.0", "--check-offline",
                      *(["--composed"] if layout == "composed" else []))
            assert run.wait() == 0, run.stderr[-3000:]
            runs[layout, i] = run
    return runs


def test_two_runs_give_identical_bags_in_both_layouts_and_the_offline_runners_numbers(alone):
    bags = {key: bag_messages(run.out / "bag") for key, run in alone.items()}
    first = bags["composed", 0]
    # every topic but /diagnostics, the scenario truth (the simulator publishes it only in a disturbed
    # run) and the inertial sensors (only with simulator.imu.publish)
    assert len(first["/quad/odom"]) == 1000 and set(first) == {
        t.name for t in GRAPH_TOPICS if t not in (DIAGNOSTICS, ODOM_TRUE, WIND, DISTURBANCE, IMU, ROTOR_SPEEDS)}
    for key, messages in bags.items():
        assert bag_differences(messages, first) == [], key
    log_times = {key: {t: [m.log_time for m in BagReader(run.out / "bag").messages([t])] for t in first}
                 for key, run in alone.items()}
    for key, times in log_times.items():  # sim log times: the same in both layouts too
        assert times == log_times["composed", 0], key
    for run in alone.values():
        m = run.metrics()
        assert m["status"] == "done" and set(m["offline_difference"].values()) == {0.0}
        assert "bag_missing" not in m  # every message published is in the bag
        assert "identical in every signal" in run.stderr


def test_four_runs_at_once_each_give_the_result_of_the_run_alone(alone, tmp_path):
    # --domain-id N: a domain leased as the launcher leases one, held by this test in the machine's
    # lock directory for the whole test (no other run or test suite takes it): a run asking for it
    # there is refused; run 0, leasing in a lock directory of its own, gets it
    lease = DomainLease()
    fixed = ("--domain-id", str(lease.id))
    try:
        taken = Run(tmp_path / "taken", "--duration", "1.0", "--composed", *fixed)
        assert taken.wait() == 2 and taken.lines[-1] == (
            f"launch.py: ROS domain id {lease.id} is in use by another run ({LOCK_DIR})")
        own = {**os.environ, "QUAD_MRAC_DOMAIN_LOCKS": str(tmp_path / "locks")}
        runs = [Run(tmp_path / f"parallel{i}", "--duration", "1.0", "--composed", *(fixed if i == 0 else ()),
                    env=own if i == 0 else None) for i in range(4)]
        bound: set[int] = set()  # the UDP ports of run 1's graph, once its DDS participant is up
        while runs[1].proc.poll() is None and not (runs[1].domain is not None
                                                   and discovery_ports(runs[1].domain)[1] in bound):
            try:
                bound = {c.laddr.port for c in runs[1].child("graph").net_connections("udp")}
            except (LookupError, psutil.Error):  # not forked yet, or ending
                pass
            time.sleep(0.05)  # between looks: the four runs share the cores with this loop
        assert [r.wait() for r in runs] == [0] * 4
    finally:
        lease.release()
    assert runs[0].domain == lease.id and len({r.domain for r in runs}) == 4  # a ROS domain each
    multicast, unicast = discovery_ports(runs[1].domain)  # its DDS is on the domain it was given, and
    assert unicast in bound and multicast not in bound  # discovers on this host only (no multicast)
    reference = bag_messages(alone["composed", 0].out / "bag")
    for run in runs:
        assert bag_differences(bag_messages(run.out / "bag"), reference) == []
        counts = {t: n for t, n in run.metrics()["published"].items() if t != "/diagnostics"}  # wall-clock progress
        assert counts == {t: n for t, n in alone["composed", 0].metrics()["published"].items() if t != "/diagnostics"}


def test_discovery_stays_on_this_machine_unless_asked(monkeypatch, tmp_path):
    from quad_launcher.graph import child_environment
    monkeypatch.setenv("ROS_STATIC_PEERS", "192.0.2.7")  # the user's own settings do not leak into a run
    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "0")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    env = child_environment(150, tmp_path)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"] == "150"
    assert "ROS_STATIC_PEERS" not in env and "ROS_LOCALHOST_ONLY" not in env
    env = child_environment(7, tmp_path, discovery="subnet", static_peers="192.0.2.7;192.0.2.8")
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and env["ROS_STATIC_PEERS"] == "192.0.2.7;192.0.2.8"
