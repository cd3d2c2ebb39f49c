"""The article's results flown again: the experiment set, Case I against Case II (r1), PID (r2), PID + NN
(r3), Fig. 5, other yaw setpoints and the sign of Case II's sigma term."""
from __future__ import annotations

import math

import numpy as np

from quad_msgs_py import state as S
from quad_msgs_py.rotor import thrust_limits
from quad_msgs_py.run_status import DONE
from quad_offline.analysis.metrics import XY_WINDOW
from quad_offline.experiments import EXPERIMENTS
from quad_studies.reproduction.feasibility import vehicle_limits
from quad_studies.reproduction.flights import (CONFIGS, MASS_STEP, T10, Flight, Reproduction, experiment,
                                           model_lag_ise, pct, rms, tilt_deg)
from quad_studies.reproduction.plots import plot_xy
from quad_studies.reproduction.tables import METRIC_HEADER, SHORT_HEADER, fmt, metric_cells, short_metrics, table
from quad_run.run_config import load_run_config


def experiment_table(rep: Reproduction) -> str:
    rows = []
    for label in CONFIGS:
        for name in EXPERIMENTS:
            m = rep.m(label, name)
            rows.append([label, name, m["position_mode"], m["attitude_mode"], *metric_cells(m)])
    return table(["config", "experiment", "position", "attitude", *METRIC_HEADER], rows)


def transients(f: Flight) -> list[str]:
    """Take-off dip (min Z over [0, 5) s) and the overshoot after the mass step (max Z - Z_d over
    [35, 40) s), in m."""
    s = f.series
    if f.metrics["status"] != DONE:
        return ["-", "-"]
    take_off, after = f.mask(0.0, 5.0), f.mask(MASS_STEP, MASS_STEP + 5.0)
    return [f"{s.state[take_off, S.Z].min():.3f}",
            f"{(s.state[after, S.Z] - s.reference[after, 2]).max():.3f}"]


def case1_vs_case2(rep: Reproduction) -> str:
    rows = []
    for label in CONFIGS:
        for name in ("case1", "case2_zero", "case2_baseline"):
            f = rep.main[label][name]
            rows.append([label, name, *short_metrics(f.metrics), *transients(f)])
    for label, name, extra in (("case2_zero, attitude pid (ablation)", "case2_zero", "attitude_controller.mode=pid"),
                               ("case1, nn.gamma_w=100 (ablation)", "case1", "position_controller.nn.gamma_w=100")):
        f = experiment(T10, name, [extra])
        rows.append(["paper_T10.yaml", label, *short_metrics(f.metrics), *transients(f)])
    return table(["config", "experiment", *SHORT_HEADER, "min Z take-off [m]", "max Z - Z_d, 35-40 s [m]"],
                 rows)


def pid_block(rep: Reproduction) -> str:
    cfg = load_run_config(T10, EXPERIMENTS["pid"])
    pid, sim = cfg.position_controller.modes["pid"], cfg.simulator
    g = sim.vehicle.gravity
    heavy = sim.vehicle.mass * sim.scenario.initial_mass_scale
    light = sim.vehicle.mass * sim.scenario.event_mass_scale[0]
    rows = []
    for label, extra in ((f"pid (feed-forward mass {pid.mass:g} kg, the default)", []),
                         (f"pid, pid.mass={heavy:g} (ablation)", [f"position_controller.pid.mass={heavy}"])):
        for config in CONFIGS:
            f = experiment(CONFIGS[config], "pid", extra)
            mass = pid.mass if not extra else heavy
            predicted = [(m_true - mass) * g / pid.kp_z for m_true in (heavy, light)]
            rows.append([label, config, *short_metrics(f.metrics),
                         f"{predicted[0]:.3f} / {predicted[1]:.3f}"])
    return table(["variant", "config", *SHORT_HEADER, "PD offset (m - m_ff) g / kp_z, before / after 35 s [m]"],
                 rows)


def pid_nn_block(rep: Reproduction) -> str:
    cone = math.degrees(load_run_config(T10).flatness_converter.max_tilt)
    runs = [("case1 (preset)", rep.main["paper_T10.yaml"]["case1"]),
            ("pid_nn (preset: PID attitude)", rep.main["paper_T10.yaml"]["pid_nn"]),
            ("pid_nn, attitude mrac_nn (ablation)", experiment(T10, "pid_nn", ["attitude_controller.mode=mrac_nn"])),
            ("case1, attitude pid (ablation)", experiment(T10, "case1", ["attitude_controller.mode=pid"])),
            ("pid (preset)", rep.main["paper_T10.yaml"]["pid"])]
    rows = []
    for label, f in runs:
        s = f.series
        eight = f.mask(*XY_WINDOW)
        cmd_tilt = tilt_deg(s.attitude_cmd[eight, S.ATT_ROLL], s.attitude_cmd[eight, S.ATT_PITCH])
        late = f.mask(55.0, 65.0)
        e_late = s.state[late, 0:2] - s.reference[late, 0:2]
        rows.append([label, *short_metrics(f.metrics),
                     f"{np.abs(s.delta_hat[eight, 0:2]).max():.1f}",
                     f"{100.0 * np.mean(cmd_tilt >= cone - 1e-6):.1f}",
                     f"{rms(np.linalg.norm(e_late, axis=1)):.2f}"])
    return table(["flight (paper_T10.yaml)",
                  *SHORT_HEADER, "max abs Delta_hat X/Y [m/s^2]", "tilt command on the cone [% of 5-65 s]",
                  "RMS XY error 55-65 s [m]"], rows)


def xy_block(rep: Reproduction) -> str:
    rows = []
    for label in CONFIGS:
        base, c1 = rep.m(label, "baseline"), rep.m(label, "case1")
        if base["xy_ise"] is None or c1["xy_ise"] is None:
            rows.append([label, fmt(base["xy_ise"]), fmt(c1["xy_ise"]), "-", "-", "-", "-"])
            continue
        floor = model_lag_ise(rep.main[label]["case1"])
        rows.append([label, f"{base['xy_ise']:.3f}", f"{c1['xy_ise']:.3f}",
                     f"**{pct(c1['xy_ise'], base['xy_ise']):.1f}**",
                     f"{base['xy_ise_ref']:.4f} -> {c1['xy_ise_ref']:.4f}",
                     f"{pct(c1['xy_ise_ref'], base['xy_ise_ref']):.1f}", f"{floor:.3f}"])
    rep.figures["xy_T10.png"] = lambda path: plot_xy(path, rep)
    return table(["config", "baseline xy_ise", "case1 xy_ise", "reduction [%] (article: 16.62)",
                  "xy_ise_ref baseline -> case1", "its reduction [%]", "ISE(x_ref - r), the reference model's own lag"],
                 rows)


def yaw_block(rep: Reproduction) -> str:
    rows = []
    yaws = [("0", 0.0), ("pi/4 (preset)", math.pi / 4), ("pi/2", math.pi / 2), ("3 pi/4", 3 * math.pi / 4),
            ("pi", math.pi), ("-pi/2", -math.pi / 2)]
    for label, yaw in yaws:
        starts = [("0 (preset)", [])] + ([("= yaw_d", [f"simulator.initial_yaw={yaw!r}"])] if yaw else [])
        for start, extra in starts:
            f = experiment(T10, "case1", [f"trajectory_generator.yaw={yaw!r}", *extra])
            rep.yaw[(label, start)] = f.metrics
            s = f.series
            if label == "pi/2" and not extra:
                demand = np.abs(s.attitude_torque[f.mask(0.0, 0.1), 2]).max()
                rotor = f.cfg.attitude_controller.rotor
            first = f.mask(0.0, 1.5)
            sat = np.mean((s.rotor_thrusts[first] >= thrust_limits(f.cfg.attitude_controller.rotor)[1] - 1e-12)
                          .any(axis=1)) * 1.5
            rows.append([label, start, *short_metrics(f.metrics), f"{sat:.2f}",
                         f"{s.state[first, S.Z].min():.3f}"])
    t_min, t_max = thrust_limits(rotor)
    most = 2.0 * (t_max - t_min) * rotor.torque_coefficient / rotor.thrust_coefficient
    limit = vehicle_limits()["heavy"]["tw"]
    at_limit = [f"{config} {name}" for config in CONFIGS for name in EXPERIMENTS
                if (rep.main[config][name].series.rotor_thrusts >= t_max - 1e-12).all(axis=1).any()]
    c1 = rep.main["paper_T10.yaml"]["case1"].series
    k_peak = int(np.argmax(c1.rotor_thrusts.sum(axis=1) / c1.mass))
    return table(["yaw_d", "initial yaw", *SHORT_HEADER, "time with a rotor at its maximum, 0-1.5 s [s]",
                  "min Z, 0-1.5 s [m]"], rows) + (
        f"\n\nyaw_d = pi/2 from yaw 0: the attitude MRAC asks for a yaw torque of {demand * 1000:.1f} mN m in the "
        f"first 0.1 s; the X mixer gives at most 2 (T_max - T_min) k / b = {most * 1000:.2f} mN m (two rotors at "
        f"{t_max:.3f} N, two at {t_min:.4f} N: a collective thrust of {2 * (t_max + t_min):.3f} N).\n\n"
        f"All four rotors sit at T_max at some tick (max_thrust_to_weight = 4 T_max / (m g), {limit:.3f} with "
        f"the heavy mass) in: {', '.join(at_limit)}; "
        f"for case1 on paper_T10.yaml the peak is at t = {c1.t[k_peak]:.2f} s, during the take-off's yaw step "
        f"(with yaw_d = 0 its max_thrust_to_weight is {rep.yaw[('0', '0 (preset)')]['max_thrust_to_weight']:.3f}).")


def case2_block(rep: Reproduction) -> str:
    cfg = load_run_config(T10, EXPERIMENTS["case2_zero"])
    c2 = cfg.position_controller.modes["case2"]
    rows = []
    for name in ("case2_zero", "case2_baseline"):
        for sign in ("printed", "stabilizing"):
            f = (rep.main["paper_T10.yaml"][name] if sign == "printed"
                 else experiment(T10, name, ["position_controller.case2.leakage_sign=stabilizing"]))
            th = f.series.theta
            rows.append([name, sign, *short_metrics(f.metrics), f"{np.linalg.norm(th[0]):.2f}",
                         f"{np.linalg.norm(th[-1]):.2f}"])
    rate = c2.gamma_theta * c2.sigma_theta
    text = table(["experiment", "leakage_sign", *SHORT_HEADER, "norm theta(0)", "norm theta(65 s)"], rows)
    text += (f"\n\nWith the printed sign the sigma term is an anti-leakage: alone it grows theta as "
             f"exp(Gamma_theta sigma_theta t) = exp({rate:g} t), a factor {math.exp(rate * 65.0):.3f} over "
             f"65 s and a doubling time of {math.log(2.0) / rate:.0f} s; the stabilizing sign shrinks it at "
             f"the same rate.")
    return text
