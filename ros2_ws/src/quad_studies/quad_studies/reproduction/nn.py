"""What the NN compensator is and does: Fig. 4 (the baseline's steady Z error), the network after a run,
Fig. 6 (how much of Delta it covers) and its ablations."""
from __future__ import annotations

import numpy as np

from quad_mrac.mrac_design import double_integrator, lyapunov_p
from quad_mrac.mrac_law import NN_INPUTS_WITH_CONTROL
from quad_mrac.neural_network import initial_weights
from quad_mrac.reference_model import reference_model_matrices
from quad_offline.analysis.metrics import XY_WINDOW, Z_WINDOWS
from quad_studies.reproduction.flights import (MASS_STEP, T10, Flight, Reproduction, controller_error, experiment,
                                           pct, r_squared, rms)
from quad_studies.reproduction.plots import plot_delta
from quad_studies.reproduction.tables import fmt, table
from quad_run.run_config import RunConfig


def integrator_model(cfg: RunConfig) -> dict:
    """With V = 0 every hidden unit outputs sigma(0) = 1/2 and its W row gets the same update, so
    (13)/(21) reduce to Delta_hat' = Gamma_w [(1 + N2/4) e'PB - sigma_w Delta_hat]. With the error
    quasi-static (e_ref = B (Delta - Delta_hat) / omega_n^2 in position), e'PB = p12 e_pos: a
    first-order lag of Delta_hat toward Delta with gain k = Gamma_w (1 + N2/4) p12 / omega_n^2 and
    the sigma-modification leak lam = Gamma_w sigma_w."""
    pc = cfg.position_controller
    rm = pc.reference_model
    a_ref, _ = reference_model_matrices(rm.omega_n, rm.damping)
    p = lyapunov_p(a_ref, pc.lyapunov_q * np.eye(6))
    gain = pc.nn.gamma_w * (1.0 + pc.nn.hidden / 4.0)
    k = gain * p[0, 1] / rm.omega_n ** 2
    lam = pc.nn.gamma_w * pc.nn.sigma_w
    return {"gain": gain, "leak": lam, "k": k, "tau": 1.0 / (k + lam), "share": k / (k + lam),
            "p": p, "omega_n": rm.omega_n, "dt": cfg.rates.position_dt}


def predicted_z_error(f: Flight) -> tuple[float, float]:
    """Mean Z_d - Z over [30, 35) and [60, 65) s predicted by the first-order model of
    integrator_model driven by the measured Delta_ideal_Z(t)."""
    mdl = integrator_model(f.cfg)
    ideal = f.series.delta_ideal[:, 2]
    hat = np.zeros_like(ideal)
    rate = mdl["k"] + mdl["leak"]
    for i in range(1, len(ideal)):
        hat[i] = hat[i - 1] + mdl["dt"] * (mdl["k"] * ideal[i - 1] - rate * hat[i - 1])
    z_err = -(ideal - hat) / mdl["omega_n"] ** 2
    return tuple(float(z_err[f.mask(*Z_WINDOWS[key])].mean()) for key in ("z_err_30_35", "z_err_60_65"))


def baseline_z_block(rep: Reproduction) -> str:
    rows = []
    base = rep.m("paper_T10.yaml", "baseline")
    for label, f in (("case1 (preset)", rep.main["paper_T10.yaml"]["case1"]),
                     ("case1, sigma_w = sigma_v = 0 (ablation)",
                      experiment(T10, "case1", ["position_controller.nn.sigma_w=0.0",
                                                "position_controller.nn.sigma_v=0.0"]))):
        m = f.metrics
        pre, post = predicted_z_error(f)
        rows.append([label, f"{m['z_err_30_35']:.3f}", f"{m['z_err_60_65']:.3f}",
                     f"{pct(m['z_err_30_35'], base['z_err_30_35']):.1f} / {pct(m['z_err_60_65'], base['z_err_60_65']):.1f}",
                     f"{pre:.3f} / {post:.3f}"])
    rows.insert(0, ["baseline (preset)", f"{base['z_err_30_35']:.3f}", f"{base['z_err_60_65']:.3f}", "-", "-"])
    mdl = integrator_model(rep.main["paper_T10.yaml"]["case1"].cfg)
    cfg = rep.main["paper_T10.yaml"]["baseline"].cfg
    g = cfg.simulator.vehicle.gravity
    ratio = [cfg.simulator.vehicle.mass * s / cfg.position_controller.nominal_mass
             for s in (cfg.simulator.scenario.initial_mass_scale, cfg.simulator.scenario.event_mass_scale[0])]
    text = table(["paper_T10.yaml", "z_err_30_35 [m]", "z_err_60_65 [m]", "reduction vs baseline [%] (before / after 35 s)",
                  "first-order model of the NN, z_err before / after [m]"], rows)
    text += ("\n\n"
             f"- Baseline alone: (7) with m_bar = m / {ratio[0]:.1f} (then m / {ratio[1]:.1f}) and no gravity "
             f"feed-forward needs u_z = (m / m_bar) g = {ratio[0] * g:.2f} (then {ratio[1] * g:.2f}) m/s^2 to "
             f"hover; (17) makes it from k_r Z_d + k_x x_p = omega_n^2 (Z_d - Z), a steady error of "
             f"**{ratio[0] * g / mdl['omega_n'] ** 2:.3f} m** (then **{ratio[1] * g / mdl['omega_n'] ** 2:.3f} m**), "
             f"as measured.\n"
             f"- The NN as the first-order model of section 9: k = {mdl['k']:.4f} 1/s, "
             f"leak = {mdl['leak']:.4f} 1/s, time constant {mdl['tau']:.2f} s, and at equilibrium it covers "
             f"k / (k + leak) = **{100 * mdl['share']:.1f} %** of a constant Delta: the rest, "
             f"{100 * (1 - mdl['share']):.1f} % of the hover Delta_Z, stays as a steady error "
             f"({(1 - mdl['share']) * ratio[0] * g / mdl['omega_n'] ** 2:.3f} m before 35 s, "
             f"{(1 - mdl['share']) * ratio[1] * g / mdl['omega_n'] ** 2:.3f} m after, once converged). "
             f"Without sigma-modification the leak is 0 and the error decays with a time constant of "
             f"{1 / mdl['k']:.2f} s.")
    return text


def nn_block(rep: Reproduction) -> str:
    f = rep.main["paper_T10.yaml"]["case1"]
    ws = f.loop.position.ws
    v, w = ws["v"], ws["w"]
    mdl = integrator_model(f.cfg)
    nn = f.cfg.position_controller.nn
    e = controller_error(f.series)
    _, b_p = double_integrator()  # Case I's B_p of (11)
    epb = e @ mdl["p"] @ b_p
    hat = np.zeros_like(f.series.delta_hat)
    for i in range(1, len(hat)):
        hat[i] = hat[i - 1] + mdl["dt"] * nn.gamma_w * (
            (1.0 + nn.hidden / 4.0) * epb[i - 1] - nn.sigma_w * hat[i - 1])
    rec_err = np.abs(hat - f.series.delta_hat).max()
    lines = [
        f"- After the 65 s of case1 (paper_T10.yaml): ||V||_F = {np.linalg.norm(v):.2e}; the largest "
        f"difference between two hidden units' input weights (columns of V) is {np.ptp(v, axis=1).max():.1e} "
        f"and between two output rows of W {np.ptp(w[1:], axis=0).max():.1e}; each of the {nn.hidden} rows "
        f"equals {np.mean(w[1:] / w[0]):.4f} x the bias row W_0 (max deviation "
        f"{np.abs(w[1:] / w[0] - 0.5).max():.1e}). The network is one hidden unit, and that unit's "
        f"sigma(V'x_nn) = 1/2 + O(||V||): Delta_hat = (1 + N2/4) W_0 = {1 + nn.hidden / 4:.1f} W_0, "
        f"an adaptive bias per axis.",
        f"- Rebuilt from the recorded e_ref alone as the leaky integrator Delta_hat' = Gamma_w "
        f"[(1 + N2/4) e'PB - sigma_w Delta_hat] (gain {mdl['gain']:.0f}, leak {mdl['leak']:.3f} 1/s), "
        f"the NN output matches the recorded one to {rec_err:.1e} m/s^2 (max over the run; its RMS is "
        f"{rms(f.series.delta_hat):.1f} m/s^2).",
    ]
    return "\n".join(lines)


def coverage_rows(f: Flight) -> list[list[str]]:
    s = f.series
    ideal, hat = s.delta_ideal, s.delta_hat
    rows = []
    for lo, hi in ((5.0, MASS_STEP), (MASS_STEP, 65.0)):
        mk = f.mask(lo, hi)
        for axis in range(3):
            y, yh = ideal[mk, axis], hat[mk, axis]
            rows.append([f"[{lo:g}, {hi:g})", "XYZ"[axis], f"{y.mean():.3f}", f"{yh.mean():.3f}",
                         f"{y.std():.3f}", f"{rms(yh - y):.3f}", f"{rms(yh - y) / rms(y):.3f}",
                         f"{r_squared(yh, y):.3f}" if axis < 2 else "n/a"])
    return rows


def coverage_block(rep: Reproduction) -> str:
    f = rep.main["paper_T10.yaml"]["case1"]
    s = f.series
    text = table(["window [s]", "axis", "mean Delta_ideal", "mean Delta_hat", "std Delta_ideal",
                  "RMS(Delta_hat - Delta_ideal)", "RMS ratio", "R^2"], coverage_rows(f))
    m_bar = f.cfg.position_controller.nominal_mass
    g = f.cfg.simulator.vehicle.gravity
    # (9): Delta = u (m_bar - m) / m + Delta_bar, Delta_bar = -g e3 (no feed-forward) + drag + ...
    model = s.u * (m_bar / s.mass - 1.0)[:, None]
    model[:, 2] -= g
    eight = f.mask(*XY_WINDOW)
    fit = [f"{'XYZ'[a]}: {rms(model[eight, a] - s.delta_ideal[eight, a]):.3f} m/s^2 RMS"
           + (f" (R^2 {r_squared(model[eight, a], s.delta_ideal[eight, a]):.3f})" if a < 2 else "")
           for a in range(3)]
    converged = f.mask(30.0, MASS_STEP)
    before = f.mask(MASS_STEP - 0.5, MASS_STEP)
    after = f.mask(MASS_STEP, MASS_STEP + 10.0)
    hat_z = s.delta_hat[:, 2]
    lo, hi = sorted((hat_z[before].mean(), hat_z[f.mask(60.0, 65.0)].mean()))
    outside = np.maximum(hat_z[after] - hi, lo - hat_z[after]).max()
    jump = s.delta_ideal[f.mask(MASS_STEP, MASS_STEP + 0.5), 2].mean() - s.delta_ideal[before, 2].mean()
    e = controller_error(s)
    text += ("\n\n"
             f"- R^2 is left out for Z: within a window Delta_ideal_Z is nearly constant (its std above), "
             f"so its mean is the yardstick. Over 30-35 s the NN's Z output covers "
             f"**{100 * hat_z[converged].mean() / s.delta_ideal[converged, 2].mean():.1f} %** of it.\n"
             f"- The mass-mismatch term of (9), u (m_bar - m) / m, plus -g e3 (no gravity feed-forward), "
             f"differs from the measured Delta_ideal over 5-65 s by {'; '.join(fit)}: on every axis the "
             f"uncertainty is the mass term (drag, tilt and attitude transients are the rest). In X and Y it "
             f"is the eight's own acceleration command scaled by m_bar / m - 1, an oscillation an adaptive "
             f"bias follows only in part.\n"
             f"- The mass step at 35 s moves the mean of Delta_ideal_Z by {jump:+.2f} m/s^2 within half a "
             f"second; Delta_hat_Z moves from {hat_z[before].mean():.2f} to {hat_z[f.mask(60.0, 65.0)].mean():.2f} "
             f"m/s^2 and leaves that interval by at most {max(outside, 0.0):.3f} m/s^2 over 35-45 s: no "
             f"peaking. The position error does move: max |e_ref Z| over 35-40 s is "
             f"{np.abs(e[after & f.mask(MASS_STEP, MASS_STEP + 5.0), 4]).max():.3f} m against "
             f"{np.abs(e[f.mask(30.0, MASS_STEP), 4]).max():.3f} m over 30-35 s.")
    rep.figures["delta_case1_T10.png"] = lambda path: plot_delta(path, f)
    return text


def nn_ablations(rep: Reproduction) -> str:
    variants = [("preset: V(0) = W(0) = 0, Gamma_v = 1e-8", []),
                ("sigma_w = sigma_v = 0", ["position_controller.nn.sigma_w=0.0", "position_controller.nn.sigma_v=0.0"]),
                ("nn.init=random (+-0.1, seed 0)", ["position_controller.nn.init=random"]),
                ("nn.init=random, gamma_v = 1", ["position_controller.nn.init=random", "position_controller.nn.gamma_v=1.0"]),
                ("V(0) = 0, gamma_v = 1", ["position_controller.nn.gamma_v=1.0"]),
                ("V(0) = 0, gamma_v = 100", ["position_controller.nn.gamma_v=100.0"]),
                ("gamma_w = 100", ["position_controller.nn.gamma_w=100.0"])]
    rows = []
    for label, extra in variants:
        f = rep.main["paper_T10.yaml"]["case1"] if not extra else experiment(T10, "case1", extra)
        m, s = f.metrics, f.series
        v = f.loop.position.ws["v"]
        v0, _ = initial_weights(NN_INPUTS_WITH_CONTROL, 3, f.cfg.position_controller.nn)
        eight = f.mask(*XY_WINDOW)
        r2 = [r_squared(s.delta_hat[eight, a], s.delta_ideal[eight, a]) for a in range(2)]
        rows.append([label, fmt(m["xy_ise"], ".2f"), fmt(m["xy_ise_ref"], ".3f"), fmt(m["z_err_30_35"], ".3f"),
                     fmt(m["z_err_60_65"], ".3f"), fmt(m["delta_rms_err"], ".2f"),
                     f"{r2[0]:.2f} / {r2[1]:.2f}", f"{np.linalg.norm(v):.2g}", f"{np.linalg.norm(v - v0):.2g}",
                     f"{np.ptp(v, axis=1).max():.2g}"])
    return table(["case1, paper_T10.yaml", "xy_ise", "xy_ise_ref", "z_err_30_35", "z_err_60_65", "delta_rms_err",
                  "R^2 X / Y (5-65 s)", "norm V(65 s)", "norm V(65 s) - V(0)",
                  "max spread of V across hidden units"], rows)
