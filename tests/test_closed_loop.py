"""Closed-loop tests on paper_T10.yaml: every mode flies, the baseline follows x_ref when the model is
right, the article's claims that hold in our measurement (docs/reproduction.md), and divergence.

The claims the article makes that do not hold in our measurement (the printed T = 1 s eight, the
16.62 % figure, Case I beating Case II from [k_x k_r], ...) are documented there, not tested here.
"""
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from quad_msgs_py.parameters import parse_set_at
from quad_offline.closed_loop import ClosedLoop
from quad_offline.experiments import EXPERIMENTS, run_offline
from quad_offline.analysis.metrics import MetricsAccumulator, TimeSeries, run_metrics
from quad_run.run_config import load_run_config
from quad_msgs_py import state as S

T10 = Path(__file__).resolve().parents[1] / "config" / "paper_T10.yaml"
MASS_STEP = load_run_config(T10).simulator.scenario.event_time[0]  # the mass step [s]


@lru_cache(maxsize=None)
def fly(overrides: tuple[str, ...], duration: float | None = None) -> tuple[dict, TimeSeries]:
    """(metrics.json dict, series) of paper_T10.yaml with ``overrides``; cached per process."""
    cfg = load_run_config(T10, list(overrides), duration)
    result = ClosedLoop(cfg).run()
    return run_metrics(result.series, cfg, result.status, result.reason, result.wall_s), result.series


def experiment(name: str, *extra: str, duration: float | None = None) -> tuple[dict, TimeSeries]:
    return fly((*EXPERIMENTS[name], *extra), duration)


def window(series: TimeSeries, lo: float, hi: float) -> np.ndarray:
    return (series.t >= lo - 1e-9) & (series.t < hi - 1e-9)


@pytest.mark.parametrize("attitude", ["mrac_nn", "pid"])
@pytest.mark.parametrize("name", ["baseline", "case1", "case2_zero", "case2_baseline", "pid", "pid_nn"])
def test_every_position_mode_flies_with_every_attitude_mode(name, attitude):
    extra = [f"attitude_controller.mode={attitude}"]
    if name == "case2_zero":
        # theta(0) = 0 gives u_base = 0 at start: the vehicle free-falls until the gains adapt, and the
        # simulator has no ground. Measured minimum Z: -0.39 m (mrac_nn), -0.52 m (pid), below the
        # -0.5 m divergence floor with pid (test_case2_from_zero_gains_falls_before_it_adapts).
        extra.append("simulator.min_altitude=-2.0")
    metrics, s = experiment(name, *extra, duration=8.0)
    assert metrics["status"] == "done", metrics["reason"]
    assert np.isfinite(s.state).all()
    # measured over 8 s: max tilt <= 42 deg, Z(8 s) >= 0.16 m (the baseline's steady error is 0.94 m),
    # XY distance to r at 8 s <= 1.4 m (pid's slow loop)
    assert metrics["max_tilt_deg"] < 60.0
    assert s.state[-1, S.Z] > 0.1
    assert np.hypot(*(s.state[-1, S.X:S.Y + 1] - s.reference[-1, 0:2])) < 2.0


@pytest.mark.parametrize("attitude", ["mrac_nn", "pid"])
def test_case2_from_zero_gains_falls_before_it_adapts(attitude):
    metrics, s = experiment("case2_zero", f"attitude_controller.mode={attitude}", "simulator.min_altitude=-2.0",
                            duration=8.0)
    assert s.state[window(s, 0.0, 2.0), S.Z].min() < -0.25  # measured -0.39 / -0.52 m
    assert s.state[-1, S.Z] > 0.5  # then it climbs: measured 0.66 / 0.82 m at 8 s


# The controller knows the true mass (nominal_mass = 0.063 kg, scales 1.0), the plant has no drag, g is
# fed forward and the attitude MRAC knows the true inertia: the plant is then the double integrator
# (11) with Delta = 0 up to attitude-loop lag, rotational drag and K_c. yaw_d = 0 = the initial yaw,
# so no yaw step saturates the mixer at take-off; the step take-off still saturates the rotors for
# the first ~0.7 s (T/W 2.11), so the bound starts at 1 s.
TRUE_MODEL = ("position_controller.nominal_mass=0.063", "flatness_converter.nominal_mass=0.063",
              "position_controller.gravity_feedforward=true", "flatness_converter.gravity_feedforward=true",
              "simulator.scenario.initial_mass_scale=1.0", "simulator.scenario.initial_inertia_scale=1.0",
              "simulator.scenario.event_mass_scale=[1.0]", "simulator.scenario.event_inertia_scale=[1.0]",
              "simulator.vehicle.drag_coefficients=[0.0, 0.0, 0.0]",
              "attitude_controller.nominal_inertia=[5.8e-5, 7.17e-5, 1.0e-4]", "trajectory_generator.yaw=0.0")


def position_error_to_x_ref(s: TimeSeries) -> np.ndarray:
    """(n, 3) X, Y, Z minus x_ref of the same tick."""
    return s.state[:, S.X:S.Z + 1] - s.x_ref[:, 0::2]


def test_baseline_follows_x_ref_when_the_controller_knows_the_true_mass():
    metrics, s = experiment("baseline", *TRUE_MODEL, duration=10.0)
    assert metrics["status"] == "done"
    e = position_error_to_x_ref(s)[window(s, 1.0, 10.0)]
    # measured max |e|: X 1.4 mm, Y 16 mm (the attitude loop's ~80 ms lag on the eight's Y
    # acceleration), Z 10 mm; 3 cm leaves a 2x margin
    assert np.abs(e).max() < 0.03
    # the same measure with the article's m_bar = m / 2.4: the steady Z error of (17) alone
    _, nominal = experiment("baseline", "trajectory_generator.yaw=0.0", duration=10.0)
    assert np.abs(position_error_to_x_ref(nominal)[window(nominal, 1.0, 10.0), 2]).max() > 0.5


# The article's claims that hold at T = 10 s (docs/reproduction.md), with margins on the measurement.
def test_case1_removes_most_of_the_baselines_steady_z_error():
    base, c1 = experiment("baseline")[0], experiment("case1")[0]
    assert base["z_err_30_35"] > 0.5 and base["z_err_60_65"] > 0.5  # measured 0.94, 0.78 m
    assert abs(c1["z_err_30_35"]) < 0.25 * base["z_err_30_35"]  # measured 0.11 m
    assert abs(c1["z_err_60_65"]) < 0.25 * base["z_err_60_65"]  # measured 0.06 m


def test_case1_beats_case2_from_zero_gains():
    c1, c2 = experiment("case1")[0], experiment("case2_zero")[0]
    assert c1["xy_ise"] < 0.75 * c2["xy_ise"]  # measured 10.96 vs 21.06 m^2 s
    assert c1["xy_ise_ref"] < 0.2 * c2["xy_ise_ref"]  # 0.14 vs 4.92
    assert c1["max_tilt_deg"] < 0.6 * c2["max_tilt_deg"]  # 14 vs 40 deg


def test_pid_keeps_a_steady_z_error_until_the_mass_step():
    pid = experiment("pid")[0]
    # feed-forward for 0.063 kg against 1.2 x 0.063 kg: (m - m_ff) g / kp_z = 0.155 m; measured 0.173 m,
    # then 0.016 m once the mass is back to 0.063 kg
    assert pid["z_err_30_35"] > 0.1
    assert abs(pid["z_err_60_65"]) < 0.3 * pid["z_err_30_35"]


def test_pid_nn_tracks_worse_than_case1():
    assert experiment("pid_nn")[0]["xy_ise"] > 2.0 * experiment("case1")[0]["xy_ise"]  # measured 759 vs 11


def test_case1_lowers_the_xy_error_of_the_baseline():
    base, c1 = experiment("baseline")[0], experiment("case1")[0]
    assert c1["xy_ise"] < base["xy_ise"]  # measured -5.4 % (the article's -16.62 % is not reproduced)
    assert c1["xy_ise_ref"] < 0.85 * base["xy_ise_ref"]  # measured -29 %


def test_delta_hat_takes_the_level_of_delta_ideal_and_does_not_peak_at_the_mass_step():
    _, s = experiment("case1")
    late = window(s, 30.0, MASS_STEP)
    assert s.delta_hat[late, 2].mean() / s.delta_ideal[late, 2].mean() > 0.8  # measured 88.5 %
    before, settled = s.delta_hat[window(s, 34.5, MASS_STEP), 2].mean(), s.delta_hat[window(s, 60.0, 65.0), 2].mean()
    after = s.delta_hat[window(s, MASS_STEP, 45.0), 2]
    lo, hi = min(before, settled), max(before, settled)
    # measured: it leaves [lo, hi] by 0.017 m/s^2 at most, while Delta_ideal_Z jumps by 3.6 m/s^2
    assert after.min() > lo - 0.2 and after.max() < hi + 0.2


def test_the_flight_does_not_depend_on_the_yaw_setpoint_when_it_starts_there():
    ref = experiment("case1")[0]
    other = experiment("case1", "trajectory_generator.yaw=1.5707963267948966",
                       "simulator.initial_yaw=1.5707963267948966")[0]
    assert other["status"] == "done"
    assert abs(other["xy_ise"] / ref["xy_ise"] - 1.0) < 0.02  # measured 0.2 %
    assert abs(other["z_err_30_35"] - ref["z_err_30_35"]) < 0.01  # measured 2 mm


@pytest.mark.parametrize("override", ["position_controller.reference_model.omega_n=1000.0",
                                      "position_controller.nn.gamma_w=1.0e6"])
def test_absurd_gains_end_in_divergence_with_a_reason(override):
    metrics, s = experiment("case1", override, duration=5.0)
    assert metrics["status"] == "diverged"
    assert "tilt" in metrics["reason"] or "min_altitude" in metrics["reason"]
    assert metrics["duration_s"] < 5.0 and len(s.t) == metrics["ticks"]  # measured: 1.6 s, 1.9 s


def test_a_streamed_run_writes_the_series_and_metrics_a_kept_run_gives_bit_for_bit(tmp_path):
    """run_offline streams the series into its metrics and series.npz a chunk at a time; the file
    holds the kept series' every value and the metrics are the kept series' (a scheduled change
    splits a chunk; the payload drop at 35 s is inside the run)."""
    cfg = load_run_config(T10, ["position_controller.mode=case2"], 41.0).with_schedule(
        [parse_set_at("37.3", "position_controller.case2.gamma_theta=50.0")])
    kept = ClosedLoop(cfg).run()
    metrics = run_offline(cfg, tmp_path)
    streamed = TimeSeries.load(tmp_path / "series.npz")
    for name, value in vars(kept.series).items():
        assert np.array_equal(value, getattr(streamed, name)), name
    expected = run_metrics(kept.series, cfg, kept.status, kept.reason, metrics["wall_s"])
    assert {k: v for k, v in metrics.items() if k not in ("rtf", "startup_s")} == \
        {k: v for k, v in expected.items() if k != "rtf"}
    assert not list(tmp_path.glob(".series-*"))  # the raw files are gone


def test_the_metrics_do_not_depend_on_the_pieces_a_series_comes_in():
    _, series = experiment("case1", duration=20.0)
    whole = MetricsAccumulator(1e-3, True)
    whole.add(series)
    pieces = MetricsAccumulator(1e-3, True)
    for start, stop in [(0, 1), (1, 4095), (4095, 4097), (4097, 12000), (12000, len(series.t))]:
        pieces.add(series.rows(start, stop))
    assert whole.result() == pieces.result()
