"""Section 1: what the printed eight (T = 1 s) asks of the vehicle, what the vehicle can give, and the
ablations and period sweep around it."""
from __future__ import annotations

import math

import numpy as np

from quad_msgs_py import state as S
from quad_msgs_py.rotor import thrust_limits
from quad_mrac.reference_model import linear_step, reference_model_matrices
from quad_mrac.trajectories import make_trajectory
from quad_offline.analysis.metrics import XY_WINDOW
from quad_studies.reproduction.flights import (NO_ROTOR_LIMITS, T1, T10, Reproduction, experiment, ise,
                                           model_lag_ise, tilt_deg)
from quad_studies.reproduction.plots import plot_t1
from quad_studies.reproduction.tables import SHORT_HEADER, fmt, short_metrics, status_text, table
from quad_msgs_py.run_status import DONE
from quad_run.run_config import load_run_config


def reference_demand(period: float) -> dict:
    """Peak horizontal acceleration of r (the eight) and of x_ref (what reference model (12)
    passes) from the eight's start, and of x_ref once periodic (from max(2 T, 5 s) after the
    start), from the trajectory and reference-model kernels, for a figure-eight period [s]."""
    cfg = load_run_config(T10, [f"trajectory_generator.period={period}"])
    traj = make_trajectory(cfg.trajectory_generator)
    rm = cfg.position_controller.reference_model
    a_ref, b_ref = reference_model_matrices(rm.omega_n, rm.damping)
    dt = cfg.rates.position_dt
    t0 = cfg.trajectory_generator.takeoff_time
    n = round((t0 + max(6.0 * period, 20.0)) / dt)
    ref, scratch = np.zeros(S.REF_SIZE), np.zeros(6)
    x = np.zeros(6)
    x[0::2] = cfg.simulator.initial_position
    peak_r = peak_x = peak_steady = 0.0
    for k in range(n):
        t = k * dt
        traj.sample(t, ref)
        r = ref[S.REF_POSITION].copy()
        if t >= t0:
            acc = a_ref @ x + b_ref @ r
            peak_x = max(peak_x, math.hypot(acc[1], acc[3]))
            if t >= t0 + max(2.0 * period, 5.0):
                peak_steady = max(peak_steady, math.hypot(acc[1], acc[3]))
            peak_r = max(peak_r, math.hypot(ref[S.REF_ACCELERATION][0], ref[S.REF_ACCELERATION][1]))
        linear_step(x, a_ref, b_ref, r, dt, scratch)
    return {"r": peak_r, "x_ref": peak_x, "steady": peak_steady, "omega_y": 4.0 * math.pi / period}


def vehicle_limits() -> dict:
    """What the Mambo can do: total thrust, thrust-to-weight and horizontal acceleration at
    vertical equilibrium, for the heavy (before 35 s) and the nominal mass; the converter's cone."""
    cfg = load_run_config(T10)
    sim = cfg.simulator
    g = sim.vehicle.gravity
    t_max = 4.0 * thrust_limits(sim.vehicle.rotor)[1]
    out = {"thrust_max": t_max, "cone_deg": math.degrees(cfg.flatness_converter.max_tilt),
           "cone_accel": g * math.tan(cfg.flatness_converter.max_tilt)}
    for key, scale in (("heavy", sim.scenario.initial_mass_scale), ("light", sim.scenario.event_mass_scale[0])):
        weight = sim.vehicle.mass * scale * g
        out[key] = {"mass": sim.vehicle.mass * scale, "tw": t_max / weight,
                    "accel": g * math.sqrt((t_max / weight) ** 2 - 1.0),
                    "tilt_deg": math.degrees(math.acos(weight / t_max))}
    return out


def feasibility(rep: Reproduction) -> str:
    lim = vehicle_limits()
    d1, d10 = reference_demand(1.0), reference_demand(10.0)
    c1 = rep.main["paper.yaml"]["case1"]
    g = c1.cfg.simulator.vehicle.gravity
    s = c1.series
    eight = c1.mask(5.0, 65.0)
    u_h = np.hypot(s.u[eight, 0], s.u[eight, 1])
    cmd_tilt = tilt_deg(s.attitude_cmd[eight, S.ATT_ROLL], s.attitude_cmd[eight, S.ATT_PITCH])
    at_cone = float(np.mean(cmd_tilt >= lim["cone_deg"] - 1e-6)) * 100.0
    err_att = np.degrees(np.abs(s.state[eight, S.ROLL] - s.attitude_cmd[eight, S.ATT_ROLL]))
    t_min, t_max = thrust_limits(c1.cfg.attitude_controller.rotor)
    thrusts = s.rotor_thrusts[eight]
    clamped = 100.0 * float(np.mean(((thrusts >= t_max - 1e-12) | (thrusts <= t_min + 1e-12)).any(axis=1)))
    still = rep.main["paper_T10.yaml"]["case1"]
    centre = ise(still.series.reference[still.mask(*XY_WINDOW), 0:2]
                 - np.asarray(still.cfg.trajectory_generator.centre), still.dt)
    heavy, light = lim["heavy"], lim["light"]
    lines = [
        f"- Peak horizontal acceleration of the printed eight r(t) (T = 1 s): **{d1['r']:.0f} m/s^2**; "
        f"what the reference model (12) passes on to x_ref: **{d1['x_ref']:.1f} m/s^2** "
        f"(Y at {d1['omega_y']:.1f} rad/s). At T = 10 s: {d10['r']:.2f} and {d10['x_ref']:.2f} m/s^2.",
        f"- Available: 4 rotors x {lim['thrust_max'] / 4:.4f} N = {lim['thrust_max']:.3f} N. "
        f"With the {heavy['mass'] * 1000:.1f} g of the first 35 s: thrust-to-weight {heavy['tw']:.3f}, "
        f"i.e. at most **{heavy['accel']:.1f} m/s^2** horizontally while holding altitude "
        f"(tilt {heavy['tilt_deg']:.0f} deg); with {light['mass'] * 1000:.0f} g: {light['tw']:.3f}, "
        f"{light['accel']:.1f} m/s^2. The converter's tilt cone ({lim['cone_deg']:.0f} deg) caps it "
        f"at g tan(cone) = **{lim['cone_accel']:.2f} m/s^2**.",
        f"- So the printed eight asks for {d1['r'] / heavy['accel']:.0f}x the thrust-limited and "
        f"{d1['r'] / lim['cone_accel']:.0f}x the cone-limited horizontal acceleration; even the "
        f"reference model's filtered x_ref asks for {d1['x_ref'] / lim['cone_accel']:.1f}x the cone "
        f"limit, a tilt of {math.degrees(math.atan(d1['x_ref'] / g)):.0f} deg swinging at "
        f"{d1['omega_y']:.1f} rad/s.",
        f"- Case I at T = 1 s during the {c1.metrics['duration_s'] - 5.0:.2f} s of the eight before it "
        f"diverged: the command u peaks at {u_h.max():.0f} m/s^2 horizontally, the converter's tilt "
        f"command sits on the cone {at_cone:.0f} % of the time, the roll error reaches "
        f"{err_att.max():.0f} deg, the tilt {c1.metrics['max_tilt_deg']:.0f} deg; a rotor sits at a limit of "
        f"the mixer {clamped:.0f} % of that time (a pair at {t_max:.3f} N and a pair at {t_min:.4f} N give "
        f"{2 * (t_max + t_min):.3f} N, less than the weight {heavy['mass'] * g:.3f} N).",
        f"- For scale: a vehicle that stays at the eight's centre scores xy_ise = {centre:.1f} m^2 s.",
    ]
    rep.figures["t1_divergence.png"] = lambda path: plot_t1(path, rep)
    return "\n".join(lines)


def t1_ablations(rep: Reproduction) -> str:
    variants = [
        ("preset (rotor limits, max_tilt 0.785 = 45 deg)", []),
        ("simulator.rotor_limits=false only", ["simulator.rotor_limits=false"]),
        ("no rotor limits (plant and mixer)", list(NO_ROTOR_LIMITS)),
        ("no rotor limits, max_tilt 1.4 (80 deg)", [*NO_ROTOR_LIMITS, "flatness_converter.max_tilt=1.4"]),
        ("no rotor limits, max_tilt 0.35 (20 deg)", [*NO_ROTOR_LIMITS, "flatness_converter.max_tilt=0.35"]),
        ("max_tilt 0.35 (20 deg)", ["flatness_converter.max_tilt=0.35"]),
        ("max_tilt 0.5 (29 deg)", ["flatness_converter.max_tilt=0.5"]),
        ("max_tilt 1.0 (57 deg)", ["flatness_converter.max_tilt=1.0"]),
    ]
    rows = []
    for label, extra in variants:
        for name in ("case1", "baseline"):
            m = experiment(T1, name, extra).metrics
            rows.append([label, name, *short_metrics(m), fmt(m["max_thrust_to_weight"], ".2f")])
    return table(["paper.yaml (T = 1 s) variant", "experiment", *SHORT_HEADER, "max_thrust_to_weight"], rows)


def period_sweep(rep: Reproduction) -> str:
    rows = []
    for period in (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0, 10.0):
        demand = reference_demand(period)
        extra = [f"trajectory_generator.period={period}"]
        c1 = experiment(T10, "case1", extra)
        base = experiment(T10, "baseline", extra).metrics
        floor = model_lag_ise(c1) if c1.metrics["status"] == DONE else None
        rows.append([f"{period:g}", f"{demand['r']:.1f}", f"{demand['x_ref']:.1f}", f"{demand['steady']:.1f}",
                     status_text(c1.metrics), fmt(c1.metrics["xy_ise"], ".2f"), fmt(floor, ".2f"),
                     fmt(c1.metrics["max_tilt_deg"], ".1f"), status_text(base)])
    return table(["T [s]", "peak a_r [m/s^2]", "peak a_xref [m/s^2]", "peak a_xref once periodic", "case1",
                  "case1 xy_ise",
                  "ISE(x_ref - r)", "case1 max_tilt_deg", "baseline"], rows)
