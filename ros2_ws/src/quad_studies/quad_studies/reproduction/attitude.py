"""The attitude loop alone: its frequency response against the reference models', and how it follows
its setpoints in flight."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.optimize import brentq

from quad_msgs_py import state as S
from quad_msgs_py.run_status import RUNNING
from quad_mrac.attitude_controllers import make_attitude_controller
from quad_mrac.motor_mixer import MotorMixer
from quad_offline.analysis.metrics import XY_WINDOW
from quad_studies.reproduction.flights import T10, Reproduction, rms
from quad_studies.reproduction.plots import plot_bode
from quad_studies.reproduction.tables import fmt, table
from quad_run.run_config import load_run_config
from quad_sim.simulator import Simulator


def attitude_response(mode: str, axis: int, omega: float, amplitude: float = 0.1) -> tuple[float, float]:
    """Gain and phase [deg] of angle / setpoint for a sinusoidal roll (axis 0) or pitch (axis 1)
    setpoint of ``amplitude`` [rad] at ``omega`` [rad/s]: paper_T10.yaml's attitude controller,
    mixer and plant alone (the mass and inertia of t = 0, hovering at 10 m with the thrust
    m g / (cos roll cos pitch) of the true mass, yaw_d = 0), 2 s to settle, fitted over whole periods."""
    period = 2.0 * math.pi / omega
    n_periods = max(3, math.ceil(6.0 / period))
    duration = 2.0 + n_periods * period
    cfg = load_run_config(T10, [f"attitude_controller.mode={mode}", "simulator.initial_position=[0.0, 0.0, 10.0]"],
                          duration)
    sim = Simulator(cfg.simulator, cfg.rates)
    att = make_attitude_controller(cfg.attitude_controller, cfg.rates)
    mixer = MotorMixer(cfg.attitude_controller.rotor)
    g = cfg.simulator.vehicle.gravity
    command, odom = np.zeros(S.ATT_SIZE), np.zeros(S.SIZE)
    t = np.arange(sim.n_ticks) * sim.tick_dt
    angle = np.zeros(sim.n_ticks)
    for k in range(sim.n_ticks):
        sim.odometry(odom)
        angle[k] = odom[S.ROLL + axis]
        command[axis] = amplitude * math.sin(omega * t[k])
        command[S.ATT_THRUST] = sim.mass_at(k) * g / (math.cos(odom[S.ROLL]) * math.cos(odom[S.PITCH]))
        mixer.mix(command[S.ATT_THRUST], att.update(odom, command))
        sim.step(mixer.speeds)
        if sim.status != RUNNING and k < sim.n_ticks - 1:
            raise RuntimeError(f"attitude sweep {mode} at {omega} rad/s: {sim.reason}")
    fit = t >= duration - n_periods * period - 1e-9
    basis = np.column_stack([np.sin(omega * t[fit]), np.cos(omega * t[fit]), np.ones(int(fit.sum()))])
    a, b, _ = np.linalg.lstsq(basis, angle[fit], rcond=None)[0]
    return math.hypot(a, b) / amplitude, math.degrees(math.atan2(b, a))


def bandwidth(omegas: Sequence[float], gains: Sequence[float]) -> float | None:
    """First -3 dB crossing, log-interpolated between the sampled frequencies [rad/s]."""
    level = 1.0 / math.sqrt(2.0)
    for i in range(1, len(omegas)):
        if gains[i] < level <= gains[i - 1]:
            f = (math.log(gains[i - 1]) - math.log(level)) / (math.log(gains[i - 1]) - math.log(gains[i]))
            return math.exp(math.log(omegas[i - 1]) + f * (math.log(omegas[i]) - math.log(omegas[i - 1])))
    return None


def model_bandwidth(omega_n: float, damping: float) -> float:
    """-3 dB frequency of omega_n^2 / (s^2 + 2 zeta omega_n s + omega_n^2) [rad/s]."""
    gain = lambda w: abs(omega_n ** 2 / complex(omega_n ** 2 - w * w, 2.0 * damping * omega_n * w))  # noqa: E731
    return brentq(lambda w: gain(w) - 1.0 / math.sqrt(2.0), 1e-6, 100.0 * omega_n)


def attitude_block(rep: Reproduction) -> str:
    omegas = [1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 16.0, 20.0, 30.0, 50.0]
    response = {(mode, axis): [attitude_response(mode, axis, w) for w in omegas]
                for mode in ("mrac_nn", "pid") for axis in (0, 1)}
    cfg = load_run_config(T10)
    rm = cfg.position_controller.reference_model
    arm = cfg.attitude_controller.mrac.reference_model
    rows = [[f"{w:g}", *[f"{response[key][i][0]:.3f} / {response[key][i][1]:.0f}" for key in response]]
            for i, w in enumerate(omegas)]
    rows.append(["**-3 dB [rad/s]**", *[fmt(bandwidth(omegas, [gp[0] for gp in response[key]]), ".1f")
                                        for key in response]])
    text = table(["omega [rad/s]", "mrac_nn roll: gain / phase [deg]", "mrac_nn pitch", "pid roll", "pid pitch"], rows)
    text += (f"\n\nFor comparison: the position reference model (12) (omega_n = {rm.omega_n:g}, damping "
             f"{rm.damping:g}) has its -3 dB point at **{model_bandwidth(rm.omega_n, rm.damping):.2f} rad/s**; "
             f"the attitude MRAC's own reference model (omega_n = {arm.omega_n:g}, damping {arm.damping:g}) at "
             f"{model_bandwidth(arm.omega_n, arm.damping):.1f} rad/s, and its low-frequency delay "
             f"2 zeta / omega_n is {2000 * arm.damping / arm.omega_n:.0f} ms.\n\n")
    flights = [("case1 (attitude mrac_nn)", rep.main["paper_T10.yaml"]["case1"]),
               ("baseline (attitude mrac_nn)", rep.main["paper_T10.yaml"]["baseline"]),
               ("pid (attitude pid)", rep.main["paper_T10.yaml"]["pid"]),
               ("pid_nn (attitude pid)", rep.main["paper_T10.yaml"]["pid_nn"])]
    rows = []
    for label, f in flights:
        eight = f.mask(*XY_WINDOW)
        cells = [label]
        for axis in (0, 1):
            sp = f.series.attitude_cmd[eight, axis]
            y = f.series.state[eight, S.ROLL + axis]
            lag = lag_ticks(sp, y, round(0.5 / f.dt))
            cells += [f"{math.degrees(rms(y - sp)):.2f}", f"{math.degrees(sp.std()):.2f}", f"{lag * f.dt * 1000:.0f}"]
        rows.append(cells)
    text += table(["flight, paper_T10.yaml, 5-65 s", "RMS roll error [deg]", "RMS roll setpoint [deg]", "roll lag [ms]",
                   "RMS pitch error [deg]", "RMS pitch setpoint [deg]", "pitch lag [ms]"], rows)
    rep.figures["attitude_response.png"] = lambda path: plot_bode(path, omegas, response, rm)
    return text


def lag_ticks(setpoint: np.ndarray, angle: np.ndarray, max_lag: int) -> int:
    """The delay (in ticks, 0..max_lag) that best aligns angle with setpoint (cross-correlation)."""
    sp, y = setpoint - setpoint.mean(), angle - angle.mean()
    scores = [float(np.dot(sp[:len(sp) - lag], y[lag:])) for lag in range(max_lag + 1)]
    return int(np.argmax(scores))
