"""scripts/launch.py: whole-graph runs in both layouts, modes by --set, refusals, deaths, Ctrl-C.

Short runs (a fraction of a second of sim time); most of the wall time is process start-up.
"""
import io
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import psutil
import pytest

from conftest import PYTHON, ROOT, in_namespace
from quad_msgs_py import codecs
from quad_msgs_py.topics import GRAPH_TOPICS, SIMULATOR
from quad_mrac.attitude_controller_template import ATTITUDE_CONTROLLERS
from quad_mrac.position_controller_template import POSITION_CONTROLLERS
from quad_bag.reader import BagReader
from quad_launcher.supervisor import PROGRESS_LINE, WAITING_FOR_RECORDER, Progress
from quad_launcher.domain import DomainLease
from quad_launcher.fork import process_name
from quad_launcher.graph import child_environment, composed_command, prepare
from quad_run.paths import DEFAULT_CONFIG

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

LAUNCH = [PYTHON, str(ROOT / "scripts" / "launch.py")]

ALLOWED_MODES = "baseline | case1 | case2 | indi | l1_se3 | pid | pid_nn | se3"


def launch(*args, timeout=900):  # a hang guard only: a loaded machine may compile the kernels for minutes
    return subprocess.run([*LAUNCH, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def start(*args):
    return subprocess.Popen([*LAUNCH, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


def descendants(proc) -> list[psutil.Process]:
    try:
        return psutil.Process(proc.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def wait_for_ticks(out: Path, log: str, timeout=900.0) -> None:
    """Until the simulator started ticking (its log says so: tick 0 is published right after). The
    timeout only guards against a hang (a loaded machine may compile the kernels for minutes)."""
    path = out / "logs" / log
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.is_file() and "starting" in path.read_text():
            return
        time.sleep(0.1)
    raise AssertionError(f"no tick started within {timeout} s")


def alive(pids) -> list[int]:
    out = []
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                out.append(pid)
        except psutil.NoSuchProcess:
            pass
    return out


def assert_gone(pids) -> None:
    left = alive(pids)
    assert not left, f"processes left behind: {left}"


@pytest.mark.parametrize("layout", ["composed", "processes"])
def test_short_run_records_every_message_and_equals_the_offline_runner(tmp_path, layout):
    out = tmp_path / layout
    res = launch("--duration", "0.3", "--out", str(out), "--check-offline", "--set", "simulator.progress_period=0.05",
                 *(["--composed"] if layout == "composed" else []))
    assert res.returncode == 0, res.stderr[-3000:]
    m = metrics(out)
    assert m["status"] == "done" and m["ticks"] == 300 and m["position_mode"] == "case1"
    assert set(m["offline_difference"].values()) == {0.0}  # bit-identical, every signal
    assert "identical in every signal" in res.stderr and "real-time factor" in res.stderr
    reader = BagReader(out / "bag")
    counts = reader.counts()
    assert {t: counts.get(t, 0) for t in m["published"]} == m["published"]
    assert m["published"]["/quad/odom"] == 300 and m["published"]["/quad/motor_cmd"] == 300
    # log times are sim times in both layouts (so both layouts' bags agree): each message's stamp
    clock = reader.stacked("/clock")
    assert codecs.stamp_rows(clock.data).tolist() == [k * 1_000_000 for k in range(300)]
    stamp_at = {t.name: t.stamp_at for t in GRAPH_TOPICS}
    for msg in reader.messages([t for t in m["published"] if t != "/diagnostics"]):
        assert msg.log_time == codecs.stamp_of(msg.data, stamp_at[msg.topic]), msg.topic
    assert [msg.log_time for msg in reader.messages(["/diagnostics"])][-1] == 299 * 1_000_000  # the last tick
    assert m["published"]["/quad/reference"] == 301  # one tick ahead: t_end's reference too
    status = json.loads((out / "status.json").read_text())
    assert set(status["nodes"]) == {"simulator", "trajectory_generator", "position_controller",
                                    "flatness_converter", "attitude_controller"}
    assert (out / "params.yaml").is_file()


def test_receive_time_records_wall_receive_times_as_log_times(tmp_path):
    out = tmp_path / "wall"
    before = time.time_ns()
    res = launch("--composed", "--duration", "0.1", "--out", str(out), "--receive-time")
    assert res.returncode == 0, res.stderr[-3000:]
    assert "recorder:\n  ros__parameters:" in (out / "params.yaml").read_text()
    assert "log_time: receive" in (out / "params.yaml").read_text()
    clock = BagReader(out / "bag").stacked("/clock")
    assert codecs.stamp_rows(clock.data).tolist() == [k * 1_000_000 for k in range(100)]
    assert before < clock.log_time.min() <= clock.log_time.max() < time.time_ns()


def test_topics_the_recorder_excludes_are_not_counted_as_lost(tmp_path):
    out = tmp_path / "excluded"
    res = launch("--composed", "--duration", "0.1", "--out", str(out), "--set", 'recorder.exclude=["/quad/mrac/*"]')
    assert res.returncode == 0, res.stderr[-3000:]
    m = metrics(out)
    assert m["status"] == "done" and "bag_missing" not in m and "WARNING" not in res.stderr
    counts = BagReader(out / "bag").counts()
    assert m["published"]["/quad/mrac/telemetry"] == 100 and "/quad/mrac/telemetry" not in counts
    assert counts["/quad/odom"] == 100


# Every position mode beside an attitude mode (the attitude modes in turn, again from the first once
# all have flown): each run swaps in two laws, and every law flies in one run at least.
MODE_PAIRS = [(p, list(ATTITUDE_CONTROLLERS)[i % len(ATTITUDE_CONTROLLERS)]) for i, p in enumerate(POSITION_CONTROLLERS)]


def test_every_mode_is_swapped_in_by_set_and_parallel_runs_do_not_interfere(tmp_path):
    """A composed run of every pair at once, each in its own ROS domain: each runs its modes, and each
    sees exactly its own ticks (different durations: a crossed domain would mix the counts)."""
    assert len(MODE_PAIRS) >= len(ATTITUDE_CONTROLLERS)
    runs = []
    for i, (position, attitude) in enumerate(MODE_PAIRS):
        out = tmp_path / f"{position}-{attitude}"
        ticks = 100 + 20 * i
        measures = POSITION_CONTROLLERS[position].measures or ATTITUDE_CONTROLLERS[attitude].measures
        sensors = ("--set", "simulator.imu.publish=true") if measures else ()  # what the modes read
        runs.append((out, position, attitude, ticks, start(
            "--composed", "--no-bag", "--duration", str(ticks / 1000), "--out", str(out),
            "--set", f"position_controller.mode={position}", "--set", f"attitude_controller.mode={attitude}", *sensors)))
    for out, position, attitude, ticks, proc in runs:
        _, err = proc.communicate(timeout=900)  # a hang guard only: a run per pair at once on a loaded machine
        assert proc.returncode == 0, err[-2000:]
        m = metrics(out)
        assert (m["position_mode"], m["attitude_mode"]) == (position, attitude)
        assert m["status"] == "done" and m["ticks"] == ticks
        assert m["published"]["/clock"] == ticks and m["published"]["/quad/attitude_cmd"] == ticks


def test_a_bad_parameter_is_refused_before_anything_starts(tmp_path):
    res = launch("--no-bag", "--out", str(tmp_path / "bad"), "--set", "position_controller.mode=fuzzy")
    # before anything starts: no output directory, no domain leased, no node's log
    assert res.returncode == 2 and not (tmp_path / "bad").exists() and "ROS_DOMAIN_ID" not in res.stderr
    assert f"position_controller: parameter 'mode' = 'fuzzy' is invalid; allowed: {ALLOWED_MODES}" in res.stderr
    res = launch("--no-bag", "--set", "simulator.vehicle.mass=-1")
    assert res.returncode == 2 and "simulator: parameter 'vehicle.mass' = -1" in res.stderr and "> 0.0" in res.stderr
    res = launch("--no-bag", "--set", "positon_controller.mode=pid")
    assert res.returncode == 2 and "unknown node 'positon_controller'" in res.stderr


def test_a_node_started_alone_with_a_bad_value_exits_2_naming_it(ros_domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    res = subprocess.run([PYTHON, "-m", "quad_mrac.nodes.position_controller_node", "--ros-args", "-p", "mode:=fuzzy"],
                         capture_output=True, text=True, timeout=600, env=env)  # a hang guard only
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1] == (
        f"position_controller: parameter 'mode' = 'fuzzy' is invalid; allowed: {ALLOWED_MODES}")


def test_a_killed_node_stops_the_run_naming_it_and_leaves_no_process(tmp_path):
    out = tmp_path / "killed"
    proc = start("--no-bag", "--duration", "60", "--out", str(out))
    try:
        wait_for_ticks(out, "simulator.log")
        children = descendants(proc)
        victim = next(p for p in children if p.name() == process_name("position_controller"))
        victim.send_signal(signal.SIGKILL)
        _, err = proc.communicate(timeout=900)  # a hang guard only; the claim: it stopped at the death
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert "node 'position_controller' died (killed by SIGKILL)" in err
    m = metrics(out)
    assert m["status"] == "aborted" and m["ticks"] < 60_000  # long before its 60 s of sim time
    assert_gone([p.pid for p in children])


def test_ctrl_c_stops_everything_and_the_bag_is_closed(tmp_path):
    out = tmp_path / "interrupted"
    proc = start("--duration", "60", "--out", str(out))
    try:
        wait_for_ticks(out, "simulator.log")
        children = descendants(proc)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=900)  # a hang guard only; the claim: it stopped at the signal
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signal.SIGINT
    m = metrics(out)
    assert m["status"] == "aborted" and "interrupted by signal SIGINT" in m["reason"] and m["ticks"] < 60_000
    counts = BagReader(out / "bag").counts()  # closed: a complete, readable bag
    assert counts["/quad/odom"] == m["published"]["/quad/odom"] > 0
    assert_gone([p.pid for p in children])


# The launcher's stderr line after which Ctrl-C lands in each phase of its start: importing (none),
# validating the config and compiling the kernels, and the nodes' own imports and start-up.
START_PHASES = (None, "[launch] config ", "[launch] one process per node")


@pytest.mark.parametrize("after", START_PHASES, ids=["importing", "preparing", "nodes-starting"])
def test_ctrl_c_at_any_moment_of_the_start_is_one_line_and_exit_130(tmp_path, after):
    proc = start("--duration", "60", "--out", str(tmp_path / "out"))
    lines = []
    try:
        if after is not None:
            for line in proc.stderr:  # the phase begins when the launcher says so
                lines.append(line)
                if line.startswith(after):
                    break
        children = descendants(proc)
        proc.send_signal(signal.SIGINT)  # a terminal's Ctrl-C: the nodes run in sessions of their own
        _, err = proc.communicate(timeout=900)  # a hang guard only
    finally:
        if proc.poll() is None:
            proc.kill()
    err = "".join(lines) + err
    # 130, or killed by SIGINT before Python's own handler existed (a shell shows both as 130)
    assert proc.returncode in (128 + signal.SIGINT, -signal.SIGINT), err[-3000:]
    assert "Traceback" not in err and 'File "' not in err, err[-3000:]
    assert_gone([p.pid for p in children])


def test_even_a_killed_launcher_leaves_no_process_and_its_graph_says_it_was_interrupted(tmp_path):
    out = tmp_path / "orphans"
    # 600 s of sim time: 600,000 ticks, far beyond the few hundred the graph flies until its runner
    # sees the launcher gone (it looks between slices of ticks, at most 0.05 s of steady time apart:
    # load only makes a slice hold fewer ticks). Had the run reached its end first, the status would
    # say done. (Not hours: the simulator samples its schedule at every tick before tick 0; 36,000 s
    # took over 5 GB and minutes to build.)
    proc = start("--no-bag", "--duration", "600", "--out", str(out), "--composed")
    wait_for_ticks(out, "graph.log")
    children = descendants(proc)
    proc.kill()  # SIGKILL: no chance to stop anything
    proc.wait()
    pids = [p.pid for p in children]
    guard = time.monotonic() + 900  # a hang guard only
    while alive(pids) and time.monotonic() < guard:
        time.sleep(0.2)
    assert_gone(pids)
    status_file = out / "status.json"
    assert status_file.is_file(), "".join(log.read_text()[-2000:] for log in (out / "logs" / "ros").glob("*.log"))
    status = json.loads(status_file.read_text())
    assert status["status"] == "aborted" and status["reason"].startswith("interrupted by signal SIGTERM"), status
    assert 0 < status["ticks"] < 600_000


def test_a_graph_whose_output_nobody_reads_still_flies_its_run_and_writes_its_status(tmp_path):
    """The read end of the graph's output pipe is closed before it printed a line (as when the
    launcher is SIGKILLed before the check that sees it gone), the 'launcher' (this process) alive:
    every print then fails with EPIPE. A node's 'lockstep running' line raised BrokenPipeError in
    its handshake callback and ended the process, exit 1, without status.json."""
    status = tmp_path / "status.json"
    setup = prepare(DEFAULT_CONFIG, [], {SIMULATOR: {"status_file": str(status), "duration": 0.3}},
                    with_recorder=False)
    params = setup.write(tmp_path / "params.yaml")
    with DomainLease() as lease:
        proc = subprocess.Popen(composed_command(params, with_recorder=False),
                                env=child_environment(lease.id, tmp_path / "ros"), stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        proc.stdout.close()
        try:
            code = proc.wait(timeout=900)  # a hang guard only
        finally:
            if proc.poll() is None:
                proc.kill()
    assert code == 0 and status.is_file(), f"exit {code}, status.json: {status.is_file()}"
    run = json.loads(status.read_text())
    assert run["status"] == "done" and run["ticks"] == 300


# -- first contact ---------------------------------------------------------------------------------
def assert_refused_before_start(res, text: str) -> None:
    """Exit 2, one line naming the problem, and no node started (no domain was leased)."""
    assert res.returncode == 2, res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and text in lines[0], res.stderr
    assert "Traceback" not in res.stderr and "ROS_DOMAIN_ID" not in res.stderr


def test_without_config_the_launcher_flies_paper_T10_and_says_so(tmp_path):
    out = tmp_path / "default"
    res = launch("--composed", "--no-bag", "--duration", "0.05", "--out", str(out))
    assert res.returncode == 0, res.stderr[-3000:]
    assert f"[launch] config {ROOT / 'config' / 'paper_T10.yaml'}" in res.stderr.splitlines()
    assert metrics(out)["config"] == str(ROOT / "config" / "paper_T10.yaml")


def test_bad_inputs_of_first_contact_are_one_line_and_exit_2_before_any_node_starts(tmp_path):
    existing = tmp_path / "a_file"
    existing.write_text("not a directory\n")
    assert_refused_before_start(launch("--no-bag", "--out", str(existing)), f"--out {existing}: is a file")
    assert_refused_before_start(launch("--no-bag", "--config", str(tmp_path), "--out", str(tmp_path / "o")),
                                f"config {tmp_path} is a directory, not a parameter file")


def test_a_params_file_with_any_namespace_node_entries_is_read_as_ros_2_reads_it(tmp_path):
    """``/**/position_controller:`` (any namespace) is valid ROS 2 syntax: it names our node; the
    launcher's own values for that node go into the same entry of the params file it writes."""
    text = (ROOT / "config" / "paper_T10.yaml").read_text()
    config = tmp_path / "any_namespace.yaml"
    config.write_text(text.replace("\nposition_controller:\n", "\n/**/position_controller:\n", 1)
                      .replace("\nsimulator:\n", "\n/simulator:\n", 1))
    out = tmp_path / "run"
    res = launch("--composed", "--no-bag", "--duration", "0.05", "--config", str(config), "--out", str(out),
                 "--set", "position_controller.mode=pid")
    assert res.returncode == 0, res.stderr[-3000:]
    m = metrics(out)
    assert m["position_mode"] == "pid" and m["ticks"] == 50
    written = (out / "params.yaml").read_text()
    assert "/**/position_controller" not in written and "\nposition_controller:" in written


class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


def _feed(progress: Progress, n: int, messages: int, held_from: int | None = None) -> None:
    for i in range(messages + 1):
        ticks = i * n // messages
        held = int(held_from is not None and i >= held_from)
        progress.line("simulator", f"[simulator] progress t={ticks / 1000:.3f} t_end={n / 1000:.3f} ticks={ticks} "
                                   f"n_ticks={n} rtf=2.50 held={held}")
    progress.done()


def test_progress_is_one_line_every_10_percent_off_a_terminal_and_parseable():
    stream = _Stream(tty=False)
    _feed(Progress(stream), 8000, 80)  # an 8 s run's 80 progress messages
    lines = stream.getvalue().splitlines()
    assert [int(PROGRESS_LINE.search(line)[1]) for line in lines] == [800 * k for k in range(11)]
    assert "\r" not in stream.getvalue()


def test_progress_states_the_time_left_at_the_rate_so_far_and_when_it_waits_for_the_recorder():
    stream = _Stream(tty=False)
    _feed(Progress(stream, step=0), 8000, 8, held_from=8)  # the last message: held by the recorder
    lines = stream.getvalue().splitlines()
    assert lines[2].endswith("left 2 s")  # (8 - 2) s of sim time at 2.5x: 2.4 s of wall time
    assert lines[0].endswith("left 3 s")  # 8 s / 2.5
    assert lines[-1].endswith(f"left 0 s  {WAITING_FOR_RECORDER}")
    assert not any(WAITING_FOR_RECORDER in line for line in lines[:-1])


def test_progress_on_a_terminal_rewrites_one_line():
    stream = _Stream(tty=True)
    _feed(Progress(stream), 8000, 80)
    text = stream.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n") and text.count("\r\033[K") == 81


# ---------------------------------------------------------------- every end is reported
def test_a_run_aborted_before_tick_0_writes_its_reports_and_exits_non_zero(tmp_path):
    # composed: the other nodes are built after the simulator, in more than 0.2 s; one process per
    # node: the simulator starts last, so it waits for a node that never comes instead
    cases = {"composed": ("--composed", "--set", "simulator.discovery_timeout=0.2"),
             "processes": ("--set", "simulator.discovery_timeout=2.0", "--set", "simulator.expect_nodes=[nobody]")}
    for layout, args in cases.items():
        out = tmp_path / layout
        r = launch("--config", str(ROOT / "config/paper_T10.yaml"), "--out", str(out), *args, timeout=900)
        assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr[-3000:]
        m, status = metrics(out), json.loads((out / "status.json").read_text())
        assert m["status"] == status["status"] == "aborted" and m["ticks"] == 0
        assert m["reason"].startswith("discovery not complete after"), m["reason"]
        assert r.stderr.strip().splitlines()[-1].startswith("[launch] aborted: discovery not complete")


@pytest.mark.parametrize("where", ["--out", "--bag"])
def test_an_output_inside_a_file_or_on_a_read_only_mount_is_refused_before_any_node_starts(tmp_path, where):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    other = ["--bag", str(tmp_path / "bag")] if where == "--out" else ["--out", str(tmp_path / "out")]
    r = launch(where, str(blocker / "x"), *other)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        f"launch.py: {where} {blocker / 'x'}: {blocker} is a file, not a directory"]
    ro = tmp_path / "ro"
    ro.mkdir()
    r = in_namespace(f"mount -t tmpfs -o ro tmpfs {ro} && exec {PYTHON} scripts/launch.py {where} {ro / 'x'} "
                     + " ".join(other))
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        f"launch.py: {where} {ro / 'x'}: cannot write there (Read-only file system)"]
    assert not (tmp_path / "out").exists() and not (tmp_path / "bag").exists()  # nothing started or written


@pytest.mark.parametrize("layout", [[], ["--composed"]], ids=["processes", "composed"])
def test_a_full_disk_under_the_bag_aborts_the_run_names_it_and_what_was_written_stays_readable(tmp_path, layout):
    """The recorder asks the simulator to abort (the handshake's ``abort``): both reports say
    aborted, in either layout (the simulator's status said done when only the launcher knew)."""
    disk, out = tmp_path / "disk", tmp_path / "out"
    disk.mkdir()
    reader = "from quad_bag.reader import BagReader; print('odom', BagReader('%s').counts()['/quad/odom'])" % (disk / "bag")
    r = in_namespace(f"mount -t tmpfs -o size=300k tmpfs {disk} && {PYTHON} scripts/launch.py {' '.join(layout)} --config "
                     f"config/paper_T10.yaml --duration 3 --out {out} --bag {disk / 'bag'} --set recorder.chunk_size=32768; "
                     f"echo exit=$?; "
                     f"{PYTHON} -c \"{reader}\"")
    assert "exit=1" in r.stdout and "Traceback" not in r.stderr, r.stderr[-3000:]
    m, status = metrics(out), json.loads((out / "status.json").read_text())
    assert m["status"] == status["status"] == "aborted"
    assert "disk full" in status["reason"] and "disk full" in m["reason"]
    assert m["bag_note"].startswith("disk full: bag not closed by the recorder, and no room to recover it")
    assert "recorder: disk full: " in r.stderr
    odom = int(r.stdout.split("odom ")[1].split()[0])
    assert odom > 0  # the complete chunks (32 KB each here), read back from the full disk


def test_a_run_whose_simulator_reported_nothing_counts_the_ticks_its_bag_holds(tmp_path):
    """A killed composed process writes no status.json (its simulator died with it): metrics.json
    then gives the ticks its bag holds, not 0, and the run is aborted naming the death."""
    from quad_launcher.run_metrics import run_metrics_from_status
    from quad_run.run_config import load_run_config
    out = tmp_path / "run"
    r = launch("--composed", "--duration", "0.3", "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    run = load_run_config(out / "params.yaml", launcher_file=True)
    died = "process 'graph' died (killed by SIGKILL)"
    m = run_metrics_from_status(run, None, out / "bag", died, 0)
    assert m["status"] == "aborted" and m["reason"] == died
    assert m["ticks"] == metrics(out)["ticks"] == 300 and m["duration_s"] == pytest.approx(0.3)


@pytest.mark.parametrize("layout", ["composed", "processes"])
def test_scheduled_parameter_changes_fly_the_same_retuned_run_as_the_offline_runner(tmp_path, layout):
    """--set-at: each node applies its change at the tick the offline runner applies it; the graph
    equals the offline run with the same schedule bit for bit, differs from the run without it,
    and the bag records each change on /quad/parameter_events, stamped with its tick's sim time."""
    import numpy as np
    from rosbags.highlevel import AnyReader

    from quad_msgs_py.parameters import parse_set_at
    from quad_offline.analysis.bag_series import series_from_bag
    from quad_offline.closed_loop import ClosedLoop
    from quad_run.run_config import load_run_config
    out = tmp_path / layout
    changes = [("0.1505", "position_controller.nn.gamma_w=3"),
               ("0.1", "attitude_controller.mrac.reference_model.omega_n=20")]
    args = [a for t, c in changes for a in ("--set-at", t, c)]
    config = ROOT / "config" / "paper_T10.yaml"
    res = launch("--config", str(config), "--duration", "0.3", "--out", str(out), "--check-offline", *args,
                 *(["--composed"] if layout == "composed" else []))
    assert res.returncode == 0, res.stderr[-3000:]
    m = metrics(out)
    assert m["status"] == "done" and set(m["offline_difference"].values()) == {0.0}
    assert m["parameter_changes"] == ["0.1 attitude_controller.mrac.reference_model.omega_n=20",
                                      "0.1505 position_controller.nn.gamma_w=3"]
    assert load_run_config(out / "params.yaml", launcher_file=True).schedule == tuple(
        sorted((parse_set_at(*c) for c in changes), key=lambda c: c.time))  # analyze.py sees it too
    cfg = load_run_config(config, duration=0.3)
    graph = series_from_bag(out / "bag", cfg)
    unchanged = ClosedLoop(cfg).run().series

    def first_difference(name):
        return np.nonzero(np.any(getattr(graph, name) != getattr(unchanged, name), axis=1))[0][0]
    assert first_difference("attitude_torque") == 100  # P of the new reference model, from tick 100 on
    # gamma_w from tick 151 (the first at or after 0.1505 s): W's update of tick 151 shows in u of tick 152
    assert first_difference("u") == 152
    retuned = ClosedLoop(cfg.with_schedule(parse_set_at(*c) for c in changes)).run().series
    assert np.array_equal(graph.u, retuned.u) and np.array_equal(graph.state, retuned.state)
    seen = []
    with AnyReader([out / "bag"]) as reader:
        events = [c for c in reader.connections if c.topic == "/quad/parameter_events"]
        for con, _, raw in reader.messages(connections=events):
            msg = reader.deserialize(raw, con.msgtype)
            seen += [(msg.node, p.name, p.value.double_value, msg.stamp.sec * 10**9 + msg.stamp.nanosec)
                     for p in msg.changed_parameters]
    assert sorted(seen) == [("/attitude_controller", "mrac.reference_model.omega_n", 20.0, 100_000_000),
                            ("/position_controller", "nn.gamma_w", 3.0, 151_000_000)]


@pytest.mark.parametrize("layout", ["composed", "processes"])
def test_a_live_change_from_a_client_is_recorded_at_its_tick_and_flies_again_offline_bit_for_bit(tmp_path, layout, ctx):
    """A client's /set_parameters while the graph runs: the bag's /quad/parameter_events holds it,
    stamped and logged at the tick it took effect; --check-offline flies the bag's changes and is
    identical; scripts/simulate.py --changes-from BAG flies the same series. The run is long and is
    stopped (Ctrl-C) 500 ticks after the change was accepted, so the change lands while it flies."""
    import numpy as np
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node as RclpyNode
    from rclpy.parameter import Parameter as RclpyParameter

    from quad_offline.analysis.bag_series import changes_from_bag
    from quad_faults.run import Run
    from quad_faults.intruders import PROBE, Probe
    from quad_lockstep.run_token import RUN_TOKEN_ENV, new_token
    domain, token, duration = int(os.environ["ROS_DOMAIN_ID"]), new_token(), 600.0  # the ctx fixture's domain
    out = tmp_path / layout
    probe = Probe(domain, token, out)  # tick 0 waits for it, and it for the client to see the service
    run = Run(out, "--duration", str(duration), "--domain-id", str(domain), "--check-offline",
              "--set", "simulator.progress_period=0.05", "--set", f"simulator.expect_nodes=[{PROBE}]",
              "--set", "simulator.discovery_timeout=900",  # a hang guard: tick 0 waits for the probe, an event
              *(["--composed"] if layout == "composed" else []),
              env={**os.environ, "QUAD_MRAC_DOMAIN_LOCKS": str(tmp_path / "locks"), RUN_TOKEN_ENV: token})
    client_node = RclpyNode("live_client", context=ctx)
    try:
        client = client_node.create_client(SetParameters, "/position_controller/set_parameters")
        assert client.wait_for_service(timeout_sec=600.0)  # a hang guard: the service exists once the node runs
        probe.ready()
        run.wait_for_tick(200)
        future = client.call_async(SetParameters.Request(parameters=[
            RclpyParameter("nn.gamma_w", value=5.0).to_parameter_msg()]))
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(client_node)
        executor.spin_until_future_complete(future, timeout_sec=600.0)
        assert future.result().results[0].successful
        run.wait_for_tick(run.ticks + 500)
        run.proc.send_signal(signal.SIGINT)
    finally:
        client_node.destroy_node()
        probe.close()
    assert run.wait() == 128 + signal.SIGINT, run.stderr[-3000:]
    m = metrics(out)
    assert set(m["offline_difference"].values()) == {0.0}  # the ticks it flew
    (change,) = changes_from_bag(out / "bag")
    assert (change.node, change.name, change.value) == ("position_controller", "nn.gamma_w", 5.0)
    k = round(change.time * 1000)
    assert 200 <= k < m["ticks"] and change.time == k / 1000  # on a tick, after the run was at tick 200
    duration = m["ticks"] / 1000
    res = subprocess.run([PYTHON, str(ROOT / "scripts" / "simulate.py"), "--config", str(DEFAULT_CONFIG),
                          "--duration", str(duration), "--changes-from", str(out / "bag"), "--out", str(tmp_path / "again"),
                          "--quiet"], capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    from quad_offline.analysis.bag_series import series_from_bag
    from quad_run.run_config import load_run_config
    graph = series_from_bag(out / "bag", load_run_config(DEFAULT_CONFIG, duration=duration))
    again = np.load(tmp_path / "again" / "series.npz")
    assert np.array_equal(graph.u, again["u"]) and np.array_equal(graph.state, again["state"])


def test_a_paused_recorder_holds_the_simulator_back_and_the_bag_loses_nothing(tmp_path):
    """The recorder SIGSTOPped (a slow disk, a swapped-out process) while the graph flies on, for
    longer than Fast DDS's own participant lease: the simulator stops within RECORDER_WINDOW ticks of
    the bag (its progress line says so) and goes on once the recorder does; the run ends done with
    every message in the bag. With Fast DDS's 20 s lease the writers forgot the recorder and never
    sent it the backlog: the run's lease comes from its input_timeout."""
    from quad_faults.run import Run
    from quad_launcher.graph import FASTDDS_ANNOUNCEMENT, FASTDDS_LEASE
    # input_timeout: a guard against a recorder that is gone; a loaded machine's resumed recorder took
    # more than the default 10 s to take its 250-tick backlog (measured beside a second test suite)
    ticks = 4000  # the pause at tick 500 and the hold within RECORDER_WINDOW ticks leave most of the run after it
    run = Run(tmp_path / "paused", "--duration", str(ticks / 1000), "--set", "simulator.progress_period=0.05",
              "--set", "simulator.input_timeout=120")
    recorder = None
    try:
        run.wait_for_tick(500)
        recorder = run.child("recorder")
        run.held.clear()
        recorder.suspend()
        assert run.held.wait(timeout=900.0), run.stderr[-3000:]  # a hang guard only
        time.sleep(FASTDDS_LEASE + 2 * FASTDDS_ANNOUNCEMENT + 4.0)  # the fault: a stall past DDS's default lease
    finally:
        if recorder is not None:
            recorder.resume()
    assert run.wait() == 0, run.stderr[-3000:]
    m = run.metrics()
    assert m["status"] == "done" and m["ticks"] == ticks and "bag_missing" not in m
    assert BagReader(run.out / "bag").counts()["/quad/odom"] == m["published"]["/quad/odom"] == ticks
    simulator = json.loads((run.out / "status.json").read_text())["nodes"]["simulator"]
    assert int(simulator["flow_holds"]) > 0  # it did wait for the recorder
