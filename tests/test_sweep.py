"""Sweeps on Ray (quad_studies.sweep): one results table whatever runs it, resume, refusals.

Each sweep is tiny (a few flights of 1-2 s of simulated time) on a Ray instance of its own
(tests/ray_instances.py). Tuning has its tests in tests/test_tune.py.
"""
from __future__ import annotations

import io
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from conftest import in_namespace
from quad_run.paths import CONFIG_DIR
from quad_studies.sweep.engine import PACKAGES
from quad_studies.sweep.sampling import run_table, unit_points
from quad_studies.sweep.spec import Sampling, load_spec
from quad_offline.analysis.sweep_store import RUN_COLUMNS, read_rows
from ray_instances import ENV, ray_temp_dir, write

pytestmark = pytest.mark.slow  # starts Ray clusters and launcher runs: not in the quick tier

TINY = f"""configs: [{CONFIG_DIR / 'paper_T10.yaml'}]
duration: 1.5
controllers: [case1, baseline]
grid:
  simulator.scenario.initial_mass_scale: [1.0, 1.4]
sample:
  method: lhs
  count: 1
  seed: 3
  axes:
    trajectory_generator.period: [8.0, 12.0]
"""


def free_ports(n: int) -> list[int]:
    """n distinct ports of 127.0.0.1 where nothing listens (free once closed)."""
    sockets = [socket.socket() for _ in range(n)]
    for s in sockets:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in sockets]
    for s in sockets:
        s.close()
    return ports


def sweep(spec: Path, out: Path, *args: str, ray_dir: str | None = None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "quad_studies.cli.sweep", str(spec), "--out", str(out), *args]
    cmd += ["--ray-temp-dir", ray_dir] if ray_dir else []
    return subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=900)


def table(out: Path) -> list[dict]:
    """The results rows without the columns of time and place."""
    return [{k: v for k, v in row.items() if k not in RUN_COLUMNS} for row in read_rows(out)]


def test_latin_hypercube_puts_one_point_in_every_stratum_of_every_axis():
    points = unit_points(Sampling("lhs", 7, 11, {"a": (0, 1), "b": (0, 1), "c": (0, 1)}))
    for axis in points.T:
        assert sorted((axis * 7).astype(int)) == list(range(7))


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_progress_line_counts_done_of_total_and_flights_not_done_and_a_note_gets_a_line_of_its_own():
    from quad_studies.sweep.progress import SweepProgress
    stream = _Terminal()
    progress = SweepProgress(5, 1, stream)  # one flight kept from an earlier run
    progress.update("done")
    progress.note("flight 3 (k): its worker died 1 time(s)")
    progress.update("diverged")
    progress.done()
    lines = stream.getvalue().split("\r")
    assert lines[1].startswith("[sweep] 2/5 flights, 0 not done,") and "flights/s" in lines[1]
    assert lines[2].startswith("[sweep] flight 3 (k): its worker died 1 time(s)") and lines[2].endswith("\n")
    assert lines[3].startswith("[sweep] 3/5 flights, 1 not done,") and lines[3].endswith(" s left")
    assert stream.getvalue().endswith("\n")


def test_off_a_terminal_the_progress_is_a_plain_line_each_tenth_of_the_flights_and_at_the_end():
    from quad_studies.sweep.progress import SweepProgress
    stream = io.StringIO()
    progress = SweepProgress(40, 0, stream)
    for i in range(37):
        progress.update("done" if i % 10 else "diverged")
        if i == 5:
            progress.note("flight 5 (k): its worker died 1 time(s)")
    progress.done()
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    counts = [int(line.split()[1].split("/")[0]) for line in lines if "flights," in line]
    assert counts == [4, 8, 12, 16, 20, 24, 28, 32, 36, 37]  # each 10 % of 40, then the end
    assert "[sweep] flight 5 (k): its worker died 1 time(s)" in lines and lines[-1].startswith("[sweep] 37/40 flights, 4 not done,")


def test_run_table_crosses_configs_controllers_grid_samples_and_repeats_with_distinct_seeds(tmp_path):
    spec = load_spec(write(tmp_path, TINY.replace("count: 1", "count: 3") + """repeats:
  count: 2
  seed: 5
  param: position_controller.nn.seed
"""))
    flights = run_table(spec)
    assert len(flights) == 2 * 2 * 3 * 2
    seeds = {(f.controller, f.values["simulator.scenario.initial_mass_scale"],
              f.values["trajectory_generator.period"], f.values["position_controller.nn.seed"]) for f in flights}
    assert len(seeds) == len(flights)
    assert {f.values["position_controller.nn.seed"] for f in flights} == {5, 6}
    periods = {f.values["trajectory_generator.period"] for f in flights}
    assert len(periods) == 3 and all(8.0 <= p < 12.0 for p in periods)


@pytest.mark.parametrize("field, body, names", [
    ("grid.simulator.no_such_parameter", "grid:\n  simulator.no_such_parameter: [1.0]\n", "no_such_parameter"),
    ("grid.simulator.scenario.initial_mass_scale", "grid:\n  simulator.scenario.initial_mass_scale: []\n", "empty axis"),
    ("sample.axes.trajectory_generator.period",
     "sample:\n  count: 2\n  axes:\n    trajectory_generator.period: [20.0, 7.0]\n", "bad range"),
    ("controllers", "controllers: [case9]\n", "case9"),
])
def test_a_bad_spec_is_refused_before_any_flight_with_one_line_naming_the_field(tmp_path, field, body, names):
    spec = write(tmp_path, f"configs: [{CONFIG_DIR / 'paper_T10.yaml'}]\nduration: 1.0\n" + body)
    out = tmp_path / "out"
    result = sweep(spec, out)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and names in lines[0], result.stderr
    assert not out.exists()  # nothing ran, nothing was written


@pytest.mark.parametrize("scheme", ["", "ray://"], ids=["gcs", "ray_client"])
def test_an_address_where_no_ray_cluster_listens_is_one_line_not_a_hang(tmp_path, scheme):
    (port,) = free_ports(1)
    result = sweep(write(tmp_path, TINY), tmp_path / "out", "--address", f"{scheme}127.0.0.1:{port}")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    # our reachability check said so before ray.init (whose own connect retries would be the hang)
    assert len(lines) == 1 and f"{scheme}127.0.0.1:{port}" in lines[0] and "no Ray cluster" in lines[0], result.stderr


@pytest.fixture(scope="module")
def one_worker_dir(tmp_path_factory):
    """The reference table: the tiny SPEC on one embedded worker. With 1.4 times the mass (and no
    gravity feed-forward, as in the article) the take-off sinks below min_altitude: a diverged
    flight is a row with its status and reason, the sweep goes on."""
    tmp = tmp_path_factory.mktemp("one")
    with ray_temp_dir() as ray:
        result = sweep(write(tmp, TINY), tmp / "out", "--workers", "1", ray_dir=ray)
    assert result.returncode == 0, result.stderr
    rows = table(tmp / "out")
    assert [(r["simulator.scenario.initial_mass_scale"], r["status"]) for r in rows] == [
        (1.0, "done"), (1.4, "diverged")] * 2
    assert all("min_altitude" in r["reason"] for r in rows if r["status"] == "diverged")
    assert (tmp / "out" / "report.md").is_file() and (tmp / "out" / "results.csv").is_file()
    return tmp / "out"


@pytest.fixture(scope="module")
def one_worker(one_worker_dir):
    """The reference table's rows, without the columns of time and place."""
    return table(one_worker_dir)


def test_analyze_reads_a_sweep_directory_into_its_report(one_worker_dir, tmp_path):
    result = subprocess.run([sys.executable, "-m", "quad_offline.cli.analyze", str(one_worker_dir), "--out",
                             str(tmp_path)], capture_output=True, text=True, env=ENV)
    assert result.returncode == 0, result.stderr
    report = (tmp_path / "report.md").read_text()
    # two flights per controller, one of them diverged: a success rate of 50 %
    assert "| case1 | 2 | 50% |" in report and "| baseline | 2 | 50% |" in report
    assert (tmp_path / "sweep_boxes.png").stat().st_size > 0


def test_two_workers_give_the_one_worker_table_bit_for_bit(tmp_path, one_worker, ray_dir):
    result = sweep(write(tmp_path, TINY), tmp_path / "out", "--workers", "2", ray_dir=ray_dir)
    assert result.returncode == 0, result.stderr
    rows = read_rows(tmp_path / "out")
    assert len({r["pid"] for r in rows}) == 2  # both workers flew
    assert table(tmp_path / "out") == one_worker


def test_a_started_local_cluster_gives_the_same_table_bit_for_bit_by_address_by_auto_and_by_ray_client(
        tmp_path, one_worker, ray_dir):
    port, client_port = free_ports(2)  # Ray Client's default 10001 may be another user's
    ray_bin = Path(sys.executable).parent / "ray"
    # --block: `ray start` stays in the foreground and stops what it started when terminated, so
    # the test stops its own cluster only (`ray stop` would stop every Ray instance of the machine).
    head = subprocess.Popen([str(ray_bin), "start", "--head", "--block", f"--port={port}",
                             f"--ray-client-server-port={client_port}",
                             f"--temp-dir={ray_dir}", "--num-cpus=2", "--object-store-memory=83886080",
                             "--include-dashboard=false", "--disable-usage-stats"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
    try:
        up_by = time.monotonic() + 600.0  # a hang guard only: minutes on a loaded machine are fine
        while True:  # the GCS port answers once the head is up
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
                break
            except OSError:
                assert head.poll() is None and time.monotonic() < up_by, "ray start --head did not come up"
                time.sleep(0.2)
        result = sweep(write(tmp_path, TINY), tmp_path / "out", "--address", f"127.0.0.1:{port}")
        assert result.returncode == 0, result.stderr
        assert table(tmp_path / "out") == one_worker
        # the job's runtime environment: the product's packages, unpacked by the cluster for its workers
        unpacked = {p.name for p in Path(ray_dir).glob("session_*/runtime_resources/py_modules_files/*/*")}
        assert set(PACKAGES) <= unpacked, unpacked
        # auto: the cluster `ray start` recorded in its temporary directory (not any Ray process found)
        env = {k: v for k, v in ENV.items() if k != "RAY_ADDRESS"}
        auto = subprocess.run([sys.executable, "-m", "quad_studies.cli.sweep", str(tmp_path / "spec.yaml"), "--out",
                               str(tmp_path / "auto"), "--address", "auto", "--ray-temp-dir", ray_dir],
                              capture_output=True, text=True, env=env, timeout=900)
        assert auto.returncode == 0, auto.stderr
        assert table(tmp_path / "auto") == one_worker
        # Ray Client: the driver is a client of the head's proxy; its flights run on the cluster
        result = sweep(write(tmp_path, TINY), tmp_path / "client", "--address", f"ray://127.0.0.1:{client_port}")
        assert result.returncode == 0, result.stderr
        assert table(tmp_path / "client") == one_worker
    finally:
        head.terminate()
        head.wait(timeout=60)


def test_a_ray_client_connection_the_head_refused_is_tried_again_and_at_last_is_one_line(monkeypatch, capsys):
    """The head's proxy sometimes fails to start a job's client server (Initialization failure from
    server, docs/sweeps.md): the engine connects again, at most CLIENT_TRIES times; any other failure,
    and any failure of a GCS address, is one line at once."""
    import ray

    from quad_studies.sweep import engine
    calls = []

    def refusing(times):
        def init(**kwargs):
            calls.append(kwargs["address"])
            if len(calls) - calls.count("shutdown") <= times:
                raise ConnectionAbortedError("Initialization failure from server:\n")
        return init
    monkeypatch.setattr(ray, "shutdown", lambda: calls.append("shutdown"))
    monkeypatch.setattr(ray, "init", refusing(1))
    engine._init(address="ray://h:1")
    assert calls == ["ray://h:1", "shutdown", "ray://h:1"]
    assert capsys.readouterr().err == "[ray] ray://h:1: Initialization failure from server; connecting again (2 of 3)\n"
    calls.clear()
    monkeypatch.setattr(ray, "init", refusing(engine.CLIENT_TRIES))
    with pytest.raises(engine.EngineError, match=r"^Ray at ray://h:1: Initialization failure from server: \(tried 3 times\)$"):
        engine._init(address="ray://h:1")
    assert calls.count("ray://h:1") == engine.CLIENT_TRIES
    calls.clear()
    with pytest.raises(engine.EngineError, match="^Ray at h:1: Initialization failure"):
        engine._init(address="h:1")
    assert calls == ["h:1"]


def test_address_auto_without_a_recorded_cluster_is_one_line(tmp_path, ray_dir):
    env = {k: v for k, v in ENV.items() if k != "RAY_ADDRESS"}
    result = subprocess.run([sys.executable, "-m", "quad_studies.cli.sweep", str(write(tmp_path, TINY)), "--out",
                             str(tmp_path / "out"), "--address", "auto", "--ray-temp-dir", ray_dir],
                            capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--address auto: no RAY_ADDRESS and no cluster recorded" in lines[0], result.stderr


def test_a_sweep_on_a_full_disk_is_one_line_keeps_its_last_complete_table_and_resumes_once_there_is_room(
        tmp_path, one_worker, ray_dir):
    """A 24 KB tmpfs holds sweep.json and the table of a row or so: the next rewrite fails, the
    sweep stops with one line (no traceback) and the files on disk are the last complete table;
    with room (the tmpfs remounted larger) the same command resumes to the one-worker table."""
    disk = tmp_path / "disk"
    disk.mkdir()
    cmd = (f"{sys.executable} -m quad_studies.cli.sweep {write(tmp_path, TINY)} --out {disk / 'out'} --workers 1 "
           f"--ray-temp-dir {ray_dir}")
    r = in_namespace(f"mount -t tmpfs -o size=24k tmpfs {disk} && {cmd} 2> {tmp_path / 'full.err'}; echo full=$?; "
                     f"cp -r {disk / 'out'} {tmp_path / 'full'}; mount -o remount,size=4m {disk} && "
                     f"{cmd} 2> {tmp_path / 'resumed.err'}; echo resumed=$?; cp -r {disk / 'out'} {tmp_path / 'resumed'}")
    full, resumed = (tmp_path / "full.err").read_text(), (tmp_path / "resumed.err").read_text()
    assert "full=1" in r.stdout and "Traceback" not in full, full
    kept = read_rows(tmp_path / "full")
    assert len(kept) < 4 and not list((tmp_path / "full").glob("*.tmp"))
    assert full.strip().splitlines()[-1] == (
        f"sweep.py: disk full: {disk / 'out' / 'results.parquet'} (No space left on device); {len(kept)} of 4 "
        f"flights kept in {disk / 'out'}; make room and run the same command again to resume")
    assert "resumed=0" in r.stdout, resumed
    assert f"resuming: {len(kept)} of 4" in resumed or not kept
    assert table(tmp_path / "resumed") == one_worker


def test_a_flight_whose_worker_is_killed_is_run_again_by_ray_and_the_sweep_gets_the_same_table(
        tmp_path, one_worker, ray_dir):
    """SIGKILL the worker process of the first flight while it runs (its first task imports the
    packages and loads the kernels, long enough to be caught): Ray runs the flight again on a new
    worker, the row says attempt 1, the log says so, and the table is the one-worker table."""
    cmd = [sys.executable, "-m", "quad_studies.cli.sweep", str(write(tmp_path, TINY)), "--out", str(tmp_path / "out"),
           "--workers", "1", "--ray-temp-dir", ray_dir]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=ENV)
    raylet = None
    while raylet is None:  # this instance's raylet: its command line names the instance's directory
        assert proc.poll() is None, proc.stderr.read()
        for p in psutil.process_iter(["cmdline"]):
            cmdline = p.info["cmdline"] or []
            if cmdline and cmdline[0].endswith("/raylet") and any(ray_dir in part for part in cmdline):
                raylet = p
        time.sleep(0.01)
    killed = None
    while killed is None:  # a worker shows the task it runs as its process title
        assert proc.poll() is None, proc.stderr.read()
        for child in raylet.children():
            try:
                if " ".join(child.cmdline()).startswith("ray::run_flight"):
                    child.send_signal(signal.SIGKILL)
                    killed = child.pid
                    break
            except psutil.NoSuchProcess:
                pass
        time.sleep(0.01)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    rows = read_rows(tmp_path / "out")
    assert sorted(r["attempt"] for r in rows) == [0, 0, 0, 1] and killed not in {r["pid"] for r in rows}
    retried = next(r for r in rows if r["attempt"] == 1)
    assert f"flight {retried['index']} ({retried['key']}): its worker died 1 time(s)" in err
    assert table(tmp_path / "out") == one_worker


def test_an_interrupted_sweep_keeps_its_rows_and_resumes_to_the_same_table(tmp_path, ray_dir):
    # flights long enough (10 s simulated each) that the sweep is still running when SIGINT lands
    spec = write(tmp_path, TINY.replace("duration: 1.5", "duration: 10.0"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "quad_studies.cli.sweep", str(spec), "--out", str(out), "--workers", "1",
           "--ray-temp-dir", ray_dir]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=ENV)
    while not (out / "results.parquet").exists():  # the first row is on disk
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=600)  # a hang guard only
    assert proc.returncode == 130, err
    kept = read_rows(out)
    assert 1 <= len(kept) < 4
    assert "run the same command again to resume" in err
    resumed = sweep(spec, out, "--workers", "1", ray_dir=ray_dir)
    assert resumed.returncode == 0, resumed.stderr
    assert f"resuming: {len(kept)} of 4" in resumed.stderr
    rows = read_rows(out)
    assert [r for r in rows if r["key"] in {k["key"] for k in kept}] == kept  # kept rows untouched
    fresh = sweep(spec, tmp_path / "fresh", "--workers", "1", ray_dir=ray_dir)
    assert fresh.returncode == 0, fresh.stderr
    assert table(out) == table(tmp_path / "fresh")


def test_a_graph_sweep_gives_the_offline_sweeps_metrics_bit_for_bit(tmp_path, ray_dir):
    """--graph flies each row through the launcher (its own ROS domain, a bag): the metrics, computed
    from the bag, are the offline runner's."""
    spec = write(tmp_path, TINY.replace("duration: 1.5", "duration: 1.0").replace("[1.0, 1.4]", "[1.0]")
                 .replace("[case1, baseline]", "[case1]"))
    graph = sweep(spec, tmp_path / "graph", "--graph", ray_dir=ray_dir)
    assert graph.returncode == 0, graph.stderr
    offline = sweep(spec, tmp_path / "offline", ray_dir=ray_dir)
    assert offline.returncode == 0, offline.stderr
    drop = {"key", *RUN_COLUMNS}  # the key names the engine
    g, o = ([{k: v for k, v in r.items() if k not in drop and k in read_rows(tmp_path / "offline")[0]}
             for r in read_rows(tmp_path / d)] for d in ("graph", "offline"))
    assert len(g) == 1 and g == o
    assert all((tmp_path / "graph" / "flights" / r["key"] / "bag").is_dir() for r in read_rows(tmp_path / "graph"))
