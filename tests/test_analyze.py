"""scripts/analyze.py and scripts/compare.py: bags -> metrics equal to the offline runner's, figures,
report; bad inputs as one-line errors.

One compare.py call records two experiments through the composed graph (case2_zero: NN and Case II
gains; pid: no NN, PID attitude) over the whole 65 s scenario at a 100 Hz lockstep (6,500 ticks each,
so every metric window is reached); most other tests reuse its bags. One more launcher run of 1 s
has its position loop at 200 Hz under the 1 kHz attitude loop.
"""
import json
import re
import shutil
import subprocess
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import CONFIG, PYTHON, ROOT
from quad_msgs_py.topics import ACCEL_CMD, ACCEL_TRUE, ODOM
from quad_msgs_py.parameters import ConfigError, ParameterError
from quad_offline.analysis import metrics as M
from quad_offline.analysis.bag_series import (PER_POSITION_TICK, PER_TICK, PendingTopic, complete_ticks, read_recorded_run,
                                  recorded_metrics, series_from_bag)
from quad_offline.closed_loop import ClosedLoop
from quad_offline.experiments import EXPERIMENTS
from quad_offline.analysis import figures as F
from quad_offline.analysis.figures import OVERLAY_FIGURES, envelope, figures_for, mass_changes
from quad_mrac.position_controller_template import POSITION_CONTROLLERS
from quad_offline.analysis.metrics import TimeSeries, compute_metrics, run_metrics
from quad_run.run_config import load_run_config
from quad_bag.reader import BagReader
from quad_bag.writer import BagWriter

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

RUNS = ("case2_zero", "pid")
GRAPH_RATES = ["/**.attitude_rate=100", "/**.position_rate=100"]  # what compare.py passes to launch.py
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def analyze(*args):
    return subprocess.run([PYTHON, str(ROOT / "scripts" / "analyze.py"), *map(str, args)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)


def assert_one_line_error(res, code: int, text: str) -> None:
    assert res.returncode == code, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("analyze.py: ") and text in lines[0], res.stderr


def offline_config(name: str):
    return load_run_config(CONFIG, [*EXPERIMENTS[name], *GRAPH_RATES])


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    cmd = [PYTHON, str(ROOT / "scripts" / "compare.py"), "--out", str(out), "--only", ",".join(RUNS), "--jobs", "2"]
    for text in GRAPH_RATES:
        cmd += ["--set", text]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip() == str(out / "report" / "report.md")
    return out


def analysed(out: Path, name: str) -> dict:
    return json.loads((out / "report" / name / "metrics.json").read_text())


@pytest.mark.parametrize("name", RUNS)
def test_bag_metrics_and_series_equal_the_offline_runners(compared, name):
    cfg = offline_config(name)
    offline = ClosedLoop(cfg).run()
    series = series_from_bag(compared / name / "bag", cfg)
    for f in fields(TimeSeries):  # bit-identical: the graph runs the offline loop's kernels
        assert np.array_equal(getattr(series, f.name), getattr(offline.series, f.name)), f.name
    expected = compute_metrics(offline.series, 1.0 / cfg.rates.attitude_rate,
                               POSITION_CONTROLLERS[cfg.position_controller.mode].uses_nn, cfg.simulator.vehicle.gravity)
    m = analysed(compared, name)
    assert {k: m[k] for k in expected} == expected
    windows = ("xy_ise", "z_err_30_35", "z_err_60_65", "max_tilt_deg") + (("delta_rms_err",) if name != "pid" else ())
    assert all(expected[k] is not None for k in windows)  # the 65 s windows were reached
    assert m["ticks"] == 6500 and m["status"] == "done" and not m["truncated"] and m["lost"] == {}
    assert m["position_mode"] == cfg.position_controller.mode and m["config_origin"] == "launcher"
    assert m["config"] == str(compared / name / "params.yaml")
    launcher = json.loads((compared / name / "metrics.json").read_text())  # the launcher's own, same module
    assert {k: launcher[k] for k in expected} == expected


def test_mass_schedule_figures_and_report(compared):
    report = (compared / "report" / "report.md").read_text()
    for name in RUNS:
        m = analysed(compared, name)
        # /quad/sim/params: 1.2 m until 35 s, then m (config/paper_T10.yaml)
        assert m["mass_changes"] == [{"t0": 35.0, "t1": 35.0, "mass_before": 0.063 * 1.2, "mass_after": 0.063}]
        for fig in figures_for(m["position_mode"]):
            assert (compared / "report" / name / f"{fig}.png").read_bytes()[:8] == PNG_MAGIC
        row = next(line for line in report.splitlines() if line.startswith(f"| {name} |"))
        assert f"| {m['position_mode']} | {m['attitude_mode']} | done |" in row and row.endswith("| complete |")
        assert f"{m['xy_ise']:.4g}" in row
    for fig in OVERLAY_FIGURES:
        assert (compared / "report" / f"{fig}.png").read_bytes()[:8] == PNG_MAGIC
    links = re.findall(r"\]\(([^)]+)\)", report)
    assert len(links) == len(OVERLAY_FIGURES) + sum(len(figures_for(analysed(compared, n)["position_mode"])) + 1
                                                    for n in RUNS)
    assert all((compared / "report" / link).is_file() for link in links)
    assert "true mass 0.0756 -> 0.063 kg at t = 35 s" in report


def test_position_rate_topics_are_held_between_their_ticks_across_pieces_and_a_cut_ends_the_series():
    def topic(hold: bool) -> PendingTopic:
        pending = PendingTopic(hold, 1)
        pending.add(np.array([0, 2, 4]), np.array([[1.0], [2.0], [3.0]]), 2)
        return pending
    held = topic(True)
    assert held.rows(0, 3)[:, 0].tolist() == [1, 1, 2] and held.rows(3, 6)[:, 0].tolist() == [2, 3, 3]
    assert topic(False).rows(0, 6)[:, 0].tolist() == [1, 0, 2, 0, 3, 0]
    assert topic(True).end == 6  # the last message, tick 4, holds for ticks 4 and 5
    full = {t.name: 10 for t in (*PER_TICK, *PER_POSITION_TICK)}
    assert complete_ticks(full, True) == 10
    assert complete_ticks(full | {ACCEL_TRUE.name: 7}, True) == 7  # a per-tick topic cut at 7
    assert complete_ticks(full | {ACCEL_CMD.name: 4}, True) == 4  # its last message at tick 2 covers 2, 3
    assert complete_ticks(full, False) == 0  # no /quad/sim/params


def test_mass_changes_find_steps_and_ramps():
    series = TimeSeries.allocate(20, 0)
    series.t[:] = np.arange(20) * 0.5
    series.mass[:] = 2.0
    series.mass[5:] = 1.0  # a step at tick 5
    series.mass[10:15] = np.linspace(0.9, 0.5, 5)  # a ramp over ticks 10-14
    series.mass[15:] = 0.5
    series.inertia[18:] = 1e-4  # an inertia-only step
    assert mass_changes(series) == [(2.5, 2.5, 2.0, 1.0), (5.0, 7.0, 1.0, 0.5), (9.0, 9.0, 0.5, 0.5)]
    assert mass_changes(series.truncated(5)) == []


def test_envelope_keeps_every_buckets_extremes():
    rng = np.random.default_rng(3)
    t = np.arange(10_007) * 1e-3
    y = rng.standard_normal(t.size)
    tt, yy = envelope(t, y, buckets=100)
    assert len(tt) <= 2 * 100 + 7 + 1 and np.all(np.diff(tt) > 0)
    size = t.size // 100
    for b in range(100):
        block = y[b * size:(b + 1) * size]
        assert block.max() in yy and block.min() in yy
    assert np.array_equal(yy, y[np.searchsorted(t, tt)])  # samples of the signal, not averages
    short = np.arange(50.0)
    assert envelope(short, short, buckets=100)[1] is short


def test_truncated_bag_is_analysed_as_far_as_it_goes(compared, tmp_path):
    run = tmp_path / "cut"  # as a SIGKILL leaves it: the MCAP cut short, no metadata.yaml
    (run / "bag").mkdir(parents=True)
    shutil.copy(compared / "pid" / "params.yaml", run / "params.yaml")
    data = (compared / "pid" / "bag" / "bag_0.mcap").read_bytes()
    (run / "bag" / "bag_0.mcap").write_bytes(data[:int(len(data) * 0.55)])
    res = analyze(run / "bag", "--out", tmp_path / "report")
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    m = json.loads((tmp_path / "report" / "cut" / "metrics.json").read_text())
    assert m["truncated"] and "messages before it are readable" in m["bag_problem"]
    assert m["status"] == "aborted" and "truncated" in m["reason"]
    assert 0 < m["ticks"] < 6500 and m["z_err_60_65"] is None  # the article's last window was not reached
    assert m["window_origin"] == "whole flight" and m["window_s"] == [0.0, m["duration_s"]]
    cfg = offline_config("pid")
    full, cut = series_from_bag(compared / "pid" / "bag", cfg), series_from_bag(run / "bag", cfg)
    assert len(cut.t) == m["ticks"]
    for f in fields(TimeSeries):  # what it holds is the run's beginning, exactly
        assert np.array_equal(getattr(cut, f.name), getattr(full, f.name)[:m["ticks"]]), f.name
    report = (tmp_path / "report" / "report.md").read_text()
    assert "| **truncated** |" in report
    assert re.search(r"^- \*\*truncated bag\*\*: .* analysed up to t = [\d.]+ s \(cut\)$", report, re.M)
    assert (tmp_path / "report" / "cut" / "z.png").is_file()


def test_missing_path_not_mcap_and_missing_topic_are_one_line_errors(compared, tmp_path):
    assert_one_line_error(analyze(tmp_path / "nothing", "--out", tmp_path / "r"), 1,
                          f"bag not found: {tmp_path / 'nothing'}")
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "fake_0.mcap").write_text("not a bag\n")
    assert_one_line_error(analyze(fake, "--out", tmp_path / "r"), 1, "is not an MCAP file")
    source = BagReader(compared / "pid" / "bag")
    with BagWriter(tmp_path / "lacking") as writer:  # the run without /quad/accel_true
        for info in source.topics.values():
            if info.name != ACCEL_TRUE.name:
                writer.add_topic(info.name, info.type, info.offered_qos_profiles, info.type_hash)
        for msg in source.messages([t for t in source.topics if t != ACCEL_TRUE.name]):
            writer.write(msg.topic, msg.data, msg.log_time, msg.publish_time)
    res = analyze(tmp_path / "lacking", "--out", tmp_path / "r")
    assert_one_line_error(res, 1, f"lacks topic {ACCEL_TRUE.name}")
    assert ODOM.name in res.stderr  # it lists what the bag has


def test_a_config_that_does_not_match_the_bag_or_is_invalid_is_refused(compared, tmp_path):
    bag = compared / "pid" / "bag"
    res = analyze(bag, "--out", tmp_path / "r", "--config", CONFIG)  # 1 kHz config, 100 Hz bag
    assert_one_line_error(res, 1, "/quad/odom is not stamped every 1/attitude_rate = 1 ms (median step 10 ms)")
    res = analyze(bag, "--out", tmp_path / "r", "--set", "position_controller.mode=fuzzy")
    assert_one_line_error(res, 2, "position_controller: parameter 'mode' = 'fuzzy' is invalid")


EIGHT_FROM = 0.3  # [s]


@pytest.fixture(scope="module")
def position_at_200hz(tmp_path_factory):
    """A 1 s launcher run (composed), position loop at 200 Hz, attitude loop and lockstep at 1 kHz, the
    figure eight from 0.3 s on (so the reference moves)."""
    out = tmp_path_factory.mktemp("rate200") / "run"
    res = subprocess.run([PYTHON, str(ROOT / "scripts" / "launch.py"), "--config", str(CONFIG), "--composed",
                          "--duration", "1", "--out", str(out), "--check-offline", "--set", "/**.position_rate=200",
                          "--set", f"trajectory_generator.takeoff_time={EIGHT_FROM}"],
                         capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    return out


def test_bag_equals_offline_with_the_position_loop_slower_than_the_attitude_loop(position_at_200hz, monkeypatch):
    out = position_at_200hz
    cfg = load_run_config(out / "params.yaml", launcher_file=True)
    assert (cfg.decimation, cfg.rates.attitude_rate) == (5, 1000.0)
    assert set(json.loads((out / "metrics.json").read_text())["offline_difference"].values()) == {0.0}
    offline = ClosedLoop(cfg).run().series
    rec = read_recorded_run(out / "bag", cfg)
    for f in fields(TimeSeries):
        assert np.array_equal(getattr(rec.series, f.name), getattr(offline, f.name)), f.name
    # the reference is r of the last position tick, held over the next four ticks, as u is (on the
    # figure eight a reference sampled every tick would differ)
    periods = offline.reference.reshape(-1, 5, offline.reference.shape[1])
    assert np.array_equal(offline.reference, np.repeat(periods[:, 0], 5, axis=0))
    moving = offline.t[::5] >= EIGHT_FROM
    assert np.all(np.diff(periods[moving, 0, 1]) > 0)  # Y_d rises from 0 as the eight begins
    # the metric windows moved into the 1 s run, so every metric has a value
    monkeypatch.setattr(M, "XY_WINDOW", (EIGHT_FROM, 1.0))
    monkeypatch.setattr(M, "Z_WINDOWS", {"z_err_30_35": (0.0, 0.5), "z_err_60_65": (0.5, 1.0)})
    expected = run_metrics(offline, cfg, "done", "", 1.0)
    keys = compute_metrics(offline, 1e-3, True).keys()
    assert all(expected[k] is not None for k in keys)
    got = recorded_metrics(rec, cfg)
    assert {k: got[k] for k in keys} == {k: expected[k] for k in keys}


def test_a_launcher_params_file_loads_with_its_node_only_values_left_out(position_at_200hz, tmp_path):
    params = position_at_200hz / "params.yaml"
    with pytest.raises(ParameterError, match="simulator: parameter '(status_file|expect_recorder)'"):
        load_run_config(params)  # node-only values are not the simulator dataclass's
    cfg = load_run_config(params, launcher_file=True)
    given = ["/**.position_rate=200"]
    given.append(f"trajectory_generator.takeoff_time={EIGHT_FROM}")
    assert cfg == replace(load_run_config(CONFIG, given, duration=1.0), source=str(params))
    tree = yaml.safe_load(params.read_text())
    tree["position_controller"]["ros__parameters"]["mode"] = "fuzzy"  # a control-node value is still checked
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(tree))
    with pytest.raises(ParameterError, match="position_controller: parameter 'mode' = 'fuzzy'"):
        load_run_config(tmp_path / "params.yaml", launcher_file=True)
    del tree["recorder"]  # so is the set of nodes
    tree["rogue_node"] = {"ros__parameters": {"x": 1}}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(tree))
    with pytest.raises(ConfigError, match="unknown node 'rogue_node'"):
        load_run_config(tmp_path / "params.yaml", launcher_file=True)


# -- analysis that fits any run ---------------------------------------------------------------------
def _tracking(n: int, dt: float, offset: float) -> TimeSeries:
    """n ticks of a hover at Z = 1 m flown ``offset`` m off in X and 0.1 m low, 0.2 m under ground at tick 3."""
    s = TimeSeries.allocate(n, 0)
    s.t[:] = np.arange(n) * dt
    s.mass[:] = 1.0
    s.reference[:, 2] = 1.0
    s.state[:, 0] = offset
    s.state[:, 2] = 0.9
    s.state[3, 2] = -0.2
    s.state_true[:] = s.state  # exact odometry: the metrics are the true state's
    return s


def test_metrics_window_is_the_given_one_else_the_articles_when_covered_else_the_whole_flight():
    dt = 0.01
    short = _tracking(1000, dt, 0.1)  # 10 s: e_x = 0.1 m, e_z = 0.1 m (0.9 m at tick 3)
    whole = compute_metrics(short, dt, uses_nn=False)
    assert whole["window_s"] == [0.0, 10.0] and whole["window_origin"] == "whole flight"
    assert whole["xy_ise"] == pytest.approx(0.01 * 1000 * dt)  # sum e^2 dt
    assert whole["z_err"] == pytest.approx((999 * 0.1 + 1.2) / 1000)
    assert whole["z_err_30_35"] is None and whole["z_err_60_65"] is None
    assert whole["min_z"] == -0.2 and whole["below_ground_t"] == pytest.approx(0.03)
    given = compute_metrics(short, dt, uses_nn=False, window=(5.0, 7.0))
    assert given["window_origin"] == "given" and given["xy_ise"] == pytest.approx(0.01 * 200 * dt)
    assert given["z_err"] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="not inside the flight"):
        compute_metrics(short, dt, uses_nn=False, window=(5.0, 30.0))
    article = compute_metrics(_tracking(6600, dt, 0.1), dt, uses_nn=False)  # 66 s covers 5-65 s
    assert article["window_s"] == [5.0, 65.0] and article["window_origin"] == "article"
    assert article["xy_ise"] == pytest.approx(0.01 * 6000 * dt) and article["z_err_60_65"] == pytest.approx(0.1)
    assert compute_metrics(_tracking(1000, dt, 0.0), dt, uses_nn=False)["xy_ise"] == 0.0


def test_panels_are_only_those_the_mode_has():
    assert figures_for("pid") == figures_for("baseline") == (
        "z", "xy_time", "xy_plane", "tracking_error", "attitude", "rotors")
    assert figures_for("case1") == figures_for("pid_nn") == (
        "z", "xy_time", "xy_plane", "tracking_error", "delta", "attitude", "rotors", "nn_norms")
    assert figures_for("case2") == figures_for("case1") + ("theta",)  # only Case II adapts Theta_hat
    assert figures_for("pid", disturbed=True) == (  # the scenario's wind and wrench after the tracking
        "z", "xy_time", "xy_plane", "tracking_error", "disturbance", "attitude", "rotors")


def test_overlays_draw_each_runs_own_reference_and_rotors_do_not_hide_each_other():
    a, b = _tracking(100, 0.01, 0.1), _tracking(100, 0.01, 0.2)
    b.reference[:, 2] = 2.0
    fig = F._overlay_time({"a": a, "b": b}, 2, [])
    dashed = [line.get_ydata().tolist() for line in fig.axes[0].get_lines() if line.get_linestyle() == "--"]
    assert dashed == [[1.0] * 100, [2.0] * 100]
    a.rotor_speeds[:] = [100.0, 100.0, 100.0, 100.0]
    a.rotor_speeds[50:, 0] = 101.0
    fig = F._rotors(a, "rotors", [])
    deviations = fig.axes[1].get_lines()  # speed - mean of the four: rotor 1 stands out
    assert len({line.get_linestyle() for line in deviations}) == 4
    assert deviations[0].get_ydata()[-1] == pytest.approx(0.75) and deviations[1].get_ydata()[-1] == pytest.approx(-0.25)


@pytest.fixture(scope="module")
def offline_runs(tmp_path_factory):
    """Two 1 s offline runs (scripts/simulate.py) of config/paper_T10.yaml: case1 and pid."""
    base = tmp_path_factory.mktemp("offline")
    for name, modes in (("case1", []), ("pid", ["position_controller.mode=pid", "attitude_controller.mode=pid"])):
        cmd = [PYTHON, str(ROOT / "scripts" / "simulate.py"), "--config", CONFIG, "--duration", "1", "--quiet",
               "--out", base / name, *[a for m in modes for a in ("--set", m)]]
        res = subprocess.run(list(map(str, cmd)), capture_output=True, text=True, timeout=300, cwd=ROOT)
        assert res.returncode == 0, res.stderr[-3000:]
    return base


def test_offline_series_are_analysed_with_their_own_parameters_panels_and_no_library_warning(offline_runs, tmp_path):
    out = tmp_path / "report"
    res = analyze(offline_runs / "case1", offline_runs / "pid" / "series.npz", "--out", out,
                  "--set", "/**.gravity_feedforward=false")  # accepted as launch.py accepts it
    assert res.returncode == 0, res.stderr
    assert all(line.startswith("[analyze] ") for line in res.stderr.splitlines()), res.stderr  # nothing else
    for name in ("case1", "pid"):
        m = json.loads((out / name / "metrics.json").read_text())
        saved = json.loads((offline_runs / name / "metrics.json").read_text())  # simulate.py's, same function
        mine = ("startup_s", "config")  # where the parameters were read from: simulate.py's config, its params.yaml
        assert {k: m[k] for k in saved if k not in mine} == {k: v for k, v in saved.items() if k not in mine}
        assert m["config"] == str(offline_runs / name / "params.yaml") and m["config_origin"] == "offline"
        assert m["window_origin"] == "whole flight"
        assert sorted(p.stem for p in (out / name).glob("*.png")) == sorted(figures_for(m["position_mode"]))
    assert json.loads((out / "pid" / "metrics.json").read_text())["position_mode"] == "pid"
    report = (out / "report.md").read_text()
    assert "tracking metrics over the whole flight, t = 0-1 s" in report
    assert re.search(r"\*\*below ground\*\*: Z < 0 from t = 0\.\d+ s", report)  # the take-off sinks first
    res = analyze(offline_runs / "pid", "--out", tmp_path / "window", "--window", "0.2:0.8", "--no-figures")
    assert res.returncode == 0, res.stderr
    m = json.loads((tmp_path / "window" / "pid" / "metrics.json").read_text())
    assert m["window_s"] == [0.2, 0.8] and m["window_origin"] == "given"
    assert_one_line_error(analyze(offline_runs / "pid", "--out", tmp_path / "w", "--window", "0.5:3"), 1,
                          "window 0.5:3 s is not inside the flight (0:1 s)")


def test_a_bag_still_being_written_is_refused_in_one_line(offline_runs, tmp_path):
    with BagWriter(tmp_path / "live") as writer:
        writer.add_topic(ODOM.name, "nav_msgs/msg/Odometry")
        res = analyze(tmp_path / "live", "--out", tmp_path / "r")
    assert_one_line_error(res, 1, f"{tmp_path / 'live'} is still being written")
