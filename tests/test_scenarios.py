"""The scenario effects of the plant (docs/scenarios.md): Dryden turbulence against its analytic
variance and spectrum, the 1-cosine gust, the motor lag, the CoG moment, sensing, the ground, the
refusal of bad values, and every preset of config/scenarios/ on the graph equal to the offline
runner in both layouts (short runs)."""
import json
import math
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numba import njit
from scipy.linalg import expm, solve_continuous_lyapunov
from scipy.signal import welch

from quad_msgs_py import state as S
from quad_msgs_py.frames import through_quaternion
from quad_msgs_py.parameters import ParameterError
from quad_msgs_py.rates import LockstepRates
from quad_offline.analysis.metrics import SCENARIO_FIELDS, TimeSeries
from quad_offline.closed_loop import ClosedLoop
from quad_studies.robustness.presets import CALM, discover
from quad_run.run_config import load_run_config
from quad_sim.dynamics import ENV_COG, ENV_SIZE, derivative, plant_constants
from quad_sim.effects import GroundParams, RotorEffectsParams, SensorParams
from quad_sim.simulator import _W_LAG, _wind, CRASHED, DONE, RUNNING, Simulator, SimulatorParams
from quad_sim.wind import WindParams, dryden_state_space
from quad_msgs_py.vehicle_params import VehicleParams

ROOT = Path(__file__).resolve().parents[1]
PYTHON = str(ROOT / ".venv" / "bin" / "python")
BASE = ROOT / "config" / "paper_T10.yaml"
PRESETS = {p.name: p for p in discover()}  # every preset, layered as docs/robustness.md flies it
VEHICLE = VehicleParams()
B = VEHICLE.rotor.thrust_coefficient
G = VEHICLE.gravity
DT = 1e-3
RATES = LockstepRates()  # 1 kHz
NO_DRAG = replace(VEHICLE, drag_coefficients=(0.0, 0.0, 0.0))


def hover_speeds(mass):
    return np.full(4, math.sqrt(mass * G / (4 * B)))


# ---------------------------------------------------------------- Dryden turbulence
SIGMA, LENGTH, AIRSPEED = (1.0, 0.8, 0.5), (2.0, 1.5, 1.0), 5.0  # time scales L / V of 0.2-0.4 s
N_SAMPLES = 1 << 22  # 4.2e6 ticks = 70 min of sim time at 1 kHz


@njit(cache=True)
def _sample_wind(model, work, n):
    out = np.empty((n, 3))
    for k in range(n):
        _wind(k, model, work, out[k])
    return out


@pytest.fixture(scope="module")
def turbulence():
    """A long seeded sample of the plant's own wind kernel (no mean wind: u, v, w = world X, Y, Z)."""
    params = SimulatorParams(duration=1.0, seed=7, wind=WindParams(turbulence_sigma=SIGMA, turbulence_length=LENGTH,
                                                                   turbulence_airspeed=AIRSPEED))
    sim = Simulator(params, RATES)
    return _sample_wind(sim.model, sim.work, N_SAMPLES)


def _correlation_sums(axis: int) -> tuple[float, float]:
    """(sum of rho_k, sum of rho_k^2) over all lags k, rho_k the exact autocorrelation of the
    sampled axis: the sample mean has variance sigma^2 sum(rho) / N, the sample variance
    2 sigma^4 sum(rho^2) / N (a Gaussian process, N much longer than its correlation time)."""
    a, b, c = dryden_state_space(SIGMA, LENGTH, AIRSPEED)
    p = solve_continuous_lyapunov(a, -math.pi * b @ b.T)
    step, cov = expm(a * DT), p.copy()
    var = c[axis] @ p @ c[axis]
    total, squares = 1.0, 1.0
    for _ in range(int(20 * LENGTH[axis] / AIRSPEED / DT)):
        cov = step @ cov
        rho = c[axis] @ cov @ c[axis] / var
        total, squares = total + 2.0 * rho, squares + 2.0 * rho * rho
    return total, squares


def test_dryden_filters_have_the_mil_variance_in_state_space():
    a, b, c = dryden_state_space(SIGMA, LENGTH, AIRSPEED)
    p = solve_continuous_lyapunov(a, -math.pi * b @ b.T)  # unit one-sided PSD = intensity pi
    np.testing.assert_allclose(np.diag(c @ p @ c.T), np.square(SIGMA), rtol=1e-12)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_dryden_sample_mean_and_variance_match_within_their_sampling_error(turbulence, axis):
    x = turbulence[:, axis]
    total, squares = _correlation_sums(axis)
    mean_std = SIGMA[axis] * math.sqrt(total / N_SAMPLES)
    var_rel_std = math.sqrt(2.0 * squares / N_SAMPLES)
    assert abs(np.mean(x)) < 4.0 * mean_std
    assert abs(np.var(x) / SIGMA[axis] ** 2 - 1.0) < 4.0 * var_rel_std, (np.var(x), var_rel_std)
    assert var_rel_std < 0.02  # the test can tell a 10 % error


def _phi(axis: int, omega: np.ndarray) -> np.ndarray:
    """MIL-F-8785C one-sided spectra [m^2/s^2 per rad/s]."""
    sigma, length = SIGMA[axis], LENGTH[axis]
    x = (length * omega / AIRSPEED) ** 2
    if axis == 0:
        return sigma ** 2 * 2.0 * length / (math.pi * AIRSPEED) / (1.0 + x)
    return sigma ** 2 * length / (math.pi * AIRSPEED) * (1.0 + 3.0 * x) / (1.0 + x) ** 2


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_dryden_sample_spectrum_matches_the_mil_spectrum_in_every_band(turbulence, axis):
    nperseg = 1 << 15
    f, psd = welch(turbulence[:, axis], fs=1.0 / DT, nperseg=nperseg)  # one-sided, per Hz
    segments = 2 * N_SAMPLES // nperseg - 1  # Hann, 50 % overlap
    analytic = 2.0 * math.pi * _phi(axis, 2.0 * math.pi * f)  # per Hz
    edges = np.geomspace(0.1, 30.0, 13)
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (f >= lo) & (f < hi)
        bins = int(band.sum())
        ratio = psd[band].mean() / analytic[band].mean()
        # Welch bins are chi^2 with ~2 x 0.95 segments degrees of freedom each (overlapping Hann
        # segments are not independent): relative std 1 / sqrt(0.95 segments bins)
        tolerance = 5.0 / math.sqrt(0.95 * segments * bins)
        assert abs(ratio - 1.0) < tolerance, (lo, hi, ratio, tolerance)


def test_the_same_seed_gives_the_same_turbulence_and_another_seed_another():
    def wind(seed):
        sim = Simulator(SimulatorParams(duration=1.0, seed=seed, wind=WindParams(turbulence_sigma=SIGMA)), RATES)
        return _sample_wind(sim.model, sim.work, 2000)
    assert np.array_equal(wind(3), wind(3)) and not np.allclose(wind(3), wind(4))


# ---------------------------------------------------------------- gust
def test_one_cosine_gust_rises_to_its_amplitude_and_falls_back():
    amplitude = np.array([1.0, -2.0, 0.5])
    sim = Simulator(SimulatorParams(duration=1.0, wind=WindParams(gust_start=0.2, gust_duration=0.4,
                                                                  gust_amplitude=tuple(amplitude))), RATES)
    winds = []
    while sim.status == RUNNING:
        sim.step(hover_speeds(sim.mass))
        winds.append(sim.wind.copy())
    winds = np.array(winds)  # row k: the wind of tick k, t_k = k ms
    assert np.all(winds[:200] == 0.0) and np.all(winds[601:] == 0.0)
    np.testing.assert_array_equal(winds[400], amplitude)  # the peak, at t_0 + d
    for k in (250, 300, 350, 500):  # A (1 - cos(pi (t - t_0) / d)) / 2, d = 0.2 s
        np.testing.assert_allclose(winds[k], amplitude * (1 - math.cos(math.pi * (k * DT - 0.2) / 0.2)) / 2,
                                   rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(winds[300], amplitude / 2, atol=1e-15)
    np.testing.assert_allclose(winds.sum(axis=0) * DT, amplitude * 0.4 / 2, rtol=1e-9)  # area A d


# ---------------------------------------------------------------- rotors
def test_motor_lag_step_response_is_first_order_exact_at_every_tick():
    tau, command = 0.02, 2000.0
    sim = Simulator(SimulatorParams(duration=0.2, rotor_limits=False, initial_position=(0.0, 0.0, 10.0),
                                    rotors=RotorEffectsParams(time_constant=tau)), RATES)
    a = math.exp(-DT / tau)
    for n in range(100):
        sim.step(np.full(4, command))
        end = command * (1.0 - math.exp(-(n + 1) * DT / tau))  # w(t) = w_c (1 - e^(-t/tau))
        mean = command * (1.0 - tau / DT * math.exp(-n * DT / tau) * (1.0 - a))  # its mean over tick n
        np.testing.assert_allclose(sim.work[_W_LAG], end, rtol=1e-12)
        assert sim.wrench[0] == pytest.approx(4 * B * mean ** 2, rel=1e-12)
    assert sim.wrench[0] > 0.98 * 4 * B * command ** 2  # 5 tau later: speed 99.3 %, thrust 98.7 %


def test_a_rotor_at_70_percent_loses_30_percent_of_its_thrust_and_its_drag_torque_from_its_time():
    rotors = RotorEffectsParams(change_time=0.0045, efficiency_after=(1.0, 0.7, 1.0, 1.0))
    sim = Simulator(SimulatorParams(duration=0.02, rotors=rotors), RATES)
    speeds = hover_speeds(sim.mass)
    t_i = B * speeds[0] ** 2
    for k in range(10):
        sim.step(speeds)
        lost = 0.0 if k < 5 else 0.3 * t_i
        assert sim.wrench[0] == pytest.approx(4 * t_i - lost, rel=1e-12)
        # rotor 2 rear left (-l, +l) pushes roll + and pitch +: losing it tips roll - and pitch -
        l = VEHICLE.rotor.arm_offset
        assert sim.wrench[1] == pytest.approx(-l * lost, abs=1e-15)
        assert sim.disturbance[2] == pytest.approx(-lost, abs=1e-15)


# ---------------------------------------------------------------- CoG
def test_cog_offset_moment_of_thrust_and_drag_against_a_hand_derived_value():
    c = np.array([0.01, -0.02, 0.005])  # CoG ahead, right of and above the rotor centre [m]
    thrust, mass = 0.8, VEHICLE.mass
    inertia = np.array(VEHICLE.inertia)
    constants = plant_constants(VEHICLE)
    x = np.zeros(S.SIZE)
    x[S.BODY_VELOCITY] = (1.5, 0.0, 0.0)  # forward flight: drag -C_x rho S_x u^2 / 2 along -x
    env, still = np.zeros(ENV_SIZE), np.zeros(ENV_SIZE)
    env[ENV_COG] = c
    with_c, without = np.empty(S.SIZE), np.empty(S.SIZE)
    derivative(x, thrust, np.zeros(3), 0.0, mass, inertia, constants, env, with_c)
    derivative(x, thrust, np.zeros(3), 0.0, mass, inertia, constants, still, without)
    drag = VEHICLE.drag_coefficients[0] * VEHICLE.air_density * VEHICLE.drag_areas[0] * 1.5 ** 2 / 2  # [N]
    # Force F = (-drag, 0, T) at the rotor centre, r = -c from the CoG: M = r x F = F x c
    #   M_x = 0 * c_z - T c_y = 0.016, M_y = T c_x - (-drag) c_z, M_z = -drag c_y - 0 * c_x
    expected = np.array([-thrust * c[1], thrust * c[0] + drag * c[2], -drag * c[1]])
    np.testing.assert_allclose((with_c - without)[S.BODY_RATES] * inertia, expected, rtol=1e-12)
    assert expected[1] > 0  # the tail pushed up: nose down, positive pitch (FLU)
    np.testing.assert_array_equal(with_c[:9], without[:9])  # translation is the CoG's, unchanged


def test_cog_offset_needs_a_steady_torque_to_hover_and_the_disturbance_reports_it():
    c = (0.005, 0.003, 0.0)
    sim = Simulator(SimulatorParams(duration=0.01, scenario=replace(SimulatorParams().scenario, initial_cog_offset=c,
                                                                    event_cog_offset=c)), RATES)
    sim.step(hover_speeds(sim.mass))
    weight = sim.mass * G
    np.testing.assert_allclose(sim.disturbance[3:], [-weight * c[1], weight * c[0], 0.0], rtol=1e-12)
    assert sim.state[S.P] < 0 < sim.state[S.Q]


# ---------------------------------------------------------------- sensing
def test_odometry_is_biased_noisy_and_delayed_while_the_true_state_is_kept():
    bias = tuple(0.001 * (i + 1) for i in range(S.SIZE))
    sensors = SensorParams(position_sigma=(0.01, 0.02, 0.03), bias=bias, delay_ticks=3)
    sim = Simulator(SimulatorParams(duration=3.0, seed=5, sensors=sensors, initial_position=(0.0, 0.0, 50.0)), RATES)
    true, measured = [sim.measured_true.copy()], [sim.measured.copy()]
    speeds = hover_speeds(sim.mass) * 1.01
    for _ in range(2999):
        sim.step(speeds)
        true.append(sim.measured_true.copy())
        measured.append(sim.measured.copy())
    true, measured = np.array(true), np.array(measured)
    error = measured[3:] - true[:-3]  # 3 ticks old
    np.testing.assert_allclose(error[:, 3:], np.tile(bias[3:], (len(error), 1)), atol=1e-12)
    n = len(error)
    for i, sigma in enumerate((0.01, 0.02, 0.03)):
        assert abs(error[:, i].mean() - bias[i]) < 4 * sigma / math.sqrt(n)
        assert abs(error[:, i].std() / sigma - 1) < 4 / math.sqrt(2 * n)
    np.testing.assert_array_equal(measured[0], measured[3])  # before 3 ticks: the first measurement
    plain = sim.state.copy()
    through_quaternion(plain[3:6], np.empty(4))
    np.testing.assert_array_equal(sim.measured_true, plain)


# ---------------------------------------------------------------- ground
def test_ground_rests_the_vehicle_without_penetration_and_a_hard_landing_crashes():
    resting = Simulator(SimulatorParams(duration=0.5, ground=GroundParams(enabled=True)), RATES)
    while resting.status == RUNNING:
        resting.step(hover_speeds(resting.mass) * 0.5)
    assert resting.status == DONE and resting.state[S.Z] == 0.0 and np.all(resting.state[6:11] == 0.0)

    h = 1.0  # a free fall from 1 m hits at sqrt(2 g h) = 4.4 m/s > crash_speed = 2 m/s
    falling = Simulator(SimulatorParams(duration=2.0, initial_position=(0.0, 0.0, h), rotor_limits=False,
                                        vehicle=NO_DRAG, ground=GroundParams(enabled=True)), RATES)
    while falling.status == RUNNING:
        falling.step(np.zeros(4))
    assert falling.status == CRASHED and "crash_speed" in falling.reason
    assert falling.t == pytest.approx(math.sqrt(2 * h / G), abs=2e-3)


def test_ground_friction_stops_a_slide_at_mu_g():
    sim = Simulator(SimulatorParams(duration=1.0, rotor_limits=False, vehicle=NO_DRAG,
                                    ground=GroundParams(enabled=True, friction=0.5)), RATES)
    sim.state[S.U] = 1.0  # 1 m/s forward, no thrust: stops after v / (mu g) = 0.204 s
    speeds = []
    while sim.status == RUNNING:
        sim.step(np.zeros(4))
        speeds.append(sim.state[S.U])
    np.testing.assert_allclose(speeds[:100], 1.0 - 0.5 * G * DT * np.arange(1, 101), rtol=1e-9)
    assert speeds[203] == 0.0 < speeds[202]


# ---------------------------------------------------------------- parameters
@pytest.mark.parametrize("text,needle", [
    ("simulator.rotors.time_constant=-0.01", "'rotors.time_constant' = -0.01 is invalid; allowed: float >= 0.0"),
    ("simulator.rotors.efficiency_after=[1.0, 1.5, 1.0, 1.0]", ">= 0.0 <= 1.0 of length 4"),
    ("simulator.wind.turbulence_sigma=[1.0, -1.0, 0.0]", "'wind.turbulence_sigma'"),
    ("simulator.sensors.delay_ticks=-1", "'sensors.delay_ticks' = -1"),
    ("simulator.scenario.event_cog_offset=[0.0, 0.0]", "3 values (the same after every event) or 3, 3 per entry"),
])
def test_bad_scenario_values_are_refused_in_one_line_naming_them(text, needle):
    with pytest.raises(ParameterError) as err:
        load_run_config(BASE, [text])
    assert needle in str(err.value) and str(err.value).startswith("simulator: parameter") and "\n" not in str(err.value)


def test_bad_values_stop_simulate_py_with_exit_2_and_one_line():
    res = subprocess.run([PYTHON, str(ROOT / "scripts" / "simulate.py"), "--config", str(BASE), "--set",
                          "simulator.rotors.efficiency=[1, 1, 2, 1]", "--out", "/nonexistent"],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert res.returncode == 2 and res.stderr.strip().count("\n") == 0
    assert "simulator: parameter 'rotors.efficiency'" in res.stderr


# ---------------------------------------------------------------- presets
def test_the_defaults_and_the_calm_preset_leave_the_article_plant_as_it_was():
    params = load_run_config(BASE).simulator
    sim = Simulator(params, RATES)
    assert not sim.disturbed and not params.ground.enabled and params.scenario_name == "article"
    calm = load_run_config([BASE, ROOT / "config" / "scenarios" / "calm.yaml"]).simulator
    assert replace(calm, ground=params.ground, scenario_name="article") == params


# Presets whose event comes after a short run: moved into it for the graph test.
EARLY = {"gust": ["simulator.wind.gust_start=0.05", "simulator.wind.gust_duration=0.2"],
         "rotor_70": ["simulator.rotors.change_time=0.1"], "rotor_failure": ["simulator.rotors.change_time=0.1"],
         "payload_drop": ["simulator.scenario.event_time=[0.15]"], "cog_offset": ["simulator.scenario.event_time=[0.15]"]}


# The layout changes how messages travel, not the simulator's code: every preset flies composed, and
# one process per node flies a disturbed preset (the three truth topics on DDS) and a trajectory one
# (each process: ~10 s of start-up, ~2 min for all fourteen).
BY_LAYOUT = [(preset, "composed") for preset in PRESETS] + [("dryden_moderate", "processes"), ("waypoints", "processes")]


@pytest.mark.slow
@pytest.mark.parametrize("preset,layout", BY_LAYOUT, ids=[f"{p}-{lay}" for p, lay in BY_LAYOUT])
def test_every_preset_runs_on_the_graph_equal_to_the_offline_runner(tmp_path, preset, layout):
    out = tmp_path / "run"
    cmd = [PYTHON, str(ROOT / "scripts" / "launch.py"), *(a for f in PRESETS[preset].files for a in ("--config", str(f))),
           "--duration", "0.3", "--out", str(out), "--check-offline", *(["--composed"] if layout == "composed" else [])]
    for text in EARLY.get(preset, []):
        cmd += ["--set", text]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "done" and m["ticks"] == 300
    assert m["scenario"] == (CALM if PRESETS[preset].trajectory else preset)
    assert set(m["offline_difference"].values()) == {0.0}, m["offline_difference"]  # bit for bit, every signal
    disturbed = not (preset == CALM or PRESETS[preset].trajectory)  # the ground alone publishes no truth
    for topic in ("/quad/sim/wind", "/quad/sim/disturbance", "/quad/sim/odom_true"):
        assert m["published"][topic] == (300 if disturbed else 0)


@pytest.mark.slow
def test_analysis_of_a_disturbed_bag_names_the_scenario_and_plots_wind_and_disturbance(tmp_path):
    out = tmp_path / "run"
    res = subprocess.run([PYTHON, str(ROOT / "scripts" / "launch.py"), "--composed", "--config", str(BASE), "--config",
                          str(ROOT / "config" / "scenarios" / "dryden_light.yaml"), "--duration", "0.2",
                          "--out", str(out)], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    report = tmp_path / "report"
    res = subprocess.run([PYTHON, str(ROOT / "scripts" / "analyze.py"), str(out / "bag"), "--out", str(report)],
                         capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    m = json.loads((report / "run" / "metrics.json").read_text())
    assert m["scenario"] == "dryden_light"
    assert "| run | dryden_light | case1 | mrac_nn | done |" in (report / "report.md").read_text()
    assert (report / "run" / "disturbance.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cfg = load_run_config(out / "params.yaml", launcher_file=True)
    offline = ClosedLoop(replace(cfg, simulator=replace(cfg.simulator, duration=0.2))).run().series
    assert np.any(offline.wind != 0.0) and np.any(offline.disturbance[:, :3] != 0.0)
    assert np.array_equal(offline.state_true, offline.state)  # exact odometry in this preset


def test_a_sweep_takes_scenario_parameters_as_axes_and_tables_their_flights(tmp_path):
    from quad_studies.sweep.flight import OFFLINE, run_flight
    from quad_studies.sweep.plan import plan
    from quad_studies.sweep.spec import SpecError, load_spec
    from quad_offline.analysis.sweep_store import ResultStore, read_rows
    spec_file = tmp_path / "spec.yaml"
    spec_file.write_text(f"""configs: [{BASE}]
duration: 0.5
controllers: [case1]
grid:
  simulator.wind.mean: [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]
sample:
  method: lhs
  count: 1
  seed: 3
  axes:
    simulator.rotors.time_constant: [0.01, 0.05]
""")
    tasks = plan(load_spec(spec_file), OFFLINE, tmp_path / "out")
    assert [t.cfg.simulator.wind.mean for t in tasks] == [(0.0, 0.0, 0.0), (2.0, 0.0, 0.0)]
    assert all(0.01 <= t.cfg.simulator.rotors.time_constant < 0.05 for t in tasks)
    store = ResultStore(tmp_path / "out", [t.key for t in tasks])
    for task in tasks:
        store.add(run_flight(task))
    rows = read_rows(tmp_path / "out")
    assert [r["simulator.wind.mean"] for r in rows] == ["[0.0, 0.0, 0.0]", "[2.0, 0.0, 0.0]"]
    assert [r["status"] for r in rows] == ["done", "done"] and rows[0]["xy_ise"] != rows[1]["xy_ise"]
    spec_file.write_text(f"configs: [{BASE}]\nduration: 0.5\ngrid:\n  simulator.rotors.efficiency: [[1, 1, 2, 1]]\n")
    with pytest.raises(SpecError, match=r"^grid.simulator.rotors.efficiency: simulator: parameter 'rotors.efficiency' "
                                        r"= \(1.0, 1.0, 2.0, 1.0\) is invalid; allowed: tuple >= 0.0 <= 1.0"):
        load_spec(spec_file)


def test_series_files_keep_the_scenario_truth_only_when_it_differs_from_the_undisturbed_values(tmp_path):
    calm = ClosedLoop(load_run_config(BASE, duration=0.2)).run().series
    noisy = ClosedLoop(load_run_config([BASE, ROOT / "config" / "scenarios" / "noisy_sensors.yaml"],
                                       duration=0.2)).run().series
    for name, series in (("calm", calm), ("noisy", noisy)):
        series.save(tmp_path / f"{name}.npz")
        back = TimeSeries.load(tmp_path / f"{name}.npz")
        for field in ("state", "state_true", "wind", "disturbance"):
            assert np.array_equal(getattr(back, field), getattr(series, field)), (name, field)
    assert not set(SCENARIO_FIELDS) & set(np.load(tmp_path / "calm.npz").files)  # an article run's file as before
    assert set(np.load(tmp_path / "noisy.npz").files) >= {"state_true"} and not np.array_equal(noisy.state_true,
                                                                                                 noisy.state)
