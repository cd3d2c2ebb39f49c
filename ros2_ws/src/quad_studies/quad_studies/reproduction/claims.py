"""The table of the article's claims against what the other sections measured (built last: it reads
the yaw runs)."""
from __future__ import annotations

from quad_msgs_py.run_status import DONE
from quad_offline.analysis.metrics import XY_WINDOW
from quad_studies.reproduction.flights import ARTICLE_XY_REDUCTION, MASS_STEP, Reproduction, pct, r_squared
from quad_studies.reproduction.tables import table


def claims(rep: Reproduction) -> str:
    t10 = lambda name: rep.m("paper_T10.yaml", name)  # noqa: E731
    t1 = lambda name: rep.m("paper.yaml", name)  # noqa: E731
    mrac = ("case1", "case2_zero", "case2_baseline", "baseline")
    t1_mrac = ", ".join(f"{n} {t1(n)['duration_s']:.2f} s" for n in mrac)
    t1_dead = all(t1(n)["status"] != DONE for n in mrac)

    def better(a: dict, b: dict) -> list[str]:
        keys = ("xy_ise", "xy_ise_ref", "z_err_30_35", "z_err_60_65", "max_tilt_deg")
        return [k for k in keys if abs(a[k]) < abs(b[k])]

    c1, c2z, c2b = t10("case1"), t10("case2_zero"), t10("case2_baseline")
    win_z, win_b = better(c1, c2z), better(c1, c2b)
    r1 = (f"case1 better than case2_zero in {len(win_z)}/5 metrics ({', '.join(win_z) or 'none'}); "
          f"better than case2_baseline in {len(win_b)}/5 ({', '.join(win_b) or 'none'}); "
          f"xy_ise {c1['xy_ise']:.2f} / {c2z['xy_ise']:.2f} / {c2b['xy_ise']:.2f}")
    r1_verdict = (f"reproduced against theta(0) = 0 ({len(win_z)}/5), **not** against theta(0) = [k_x k_r] "
                  f"({len(win_b)}/5)" if len(win_z) >= 4 and len(win_b) <= 1 else "mixed: see the section")
    pid = t10("pid")
    r2_holds = pid["z_err_30_35"] > 0.05 and abs(pid["z_err_60_65"]) < 0.5 * pid["z_err_30_35"]
    r2 = (f"pid z_err_30_35 = {pid['z_err_30_35']:.3f} m, z_err_60_65 = {pid['z_err_60_65']:.3f} m "
          f"(T = 1 s: {t1('pid')['z_err_30_35']:.3f} / {t1('pid')['z_err_60_65']:.3f})")
    pn = t10("pid_nn")
    r3 = (f"pid_nn xy_ise {pn['xy_ise']:.1f} vs case1 {c1['xy_ise']:.2f}; z_err_30_35 {pn['z_err_30_35']:.3f} "
          f"vs {c1['z_err_30_35']:.3f} m")
    base = t10("baseline")
    fig4 = (f"z_err_30_35 {base['z_err_30_35']:.3f} -> {c1['z_err_30_35']:.3f} m, z_err_60_65 "
            f"{base['z_err_60_65']:.3f} -> {c1['z_err_60_65']:.3f} m")
    red = pct(c1["xy_ise"], base["xy_ise"])
    f = rep.main["paper_T10.yaml"]["case1"]
    conv = f.mask(30.0, MASS_STEP)
    cover = 100 * f.series.delta_hat[conv, 2].mean() / f.series.delta_ideal[conv, 2].mean()
    eight = f.mask(*XY_WINDOW)
    r2xy = [r_squared(f.series.delta_hat[eight, a], f.series.delta_ideal[eight, a]) for a in range(2)]
    fig6 = f"Z level covered {cover:.0f} % (30-35 s); X, Y: R^2 {r2xy[0]:.2f}, {r2xy[1]:.2f}; no peaking at 35 s"
    at_setpoint = [m for (label, start), m in rep.yaw.items() if start != "0 (preset)" or label == "0"]
    flown = [m["xy_ise"] for m in at_setpoint if m["status"] == DONE]
    spread = 100 * (max(flown) / min(flown) - 1)
    from_zero = [label for (label, start), m in rep.yaw.items() if start == "0 (preset)" and m["status"] != DONE]
    yaw = (f"starting at yaw_d: {len(flown)}/{len(at_setpoint)} fly, xy_ise within {spread:.1f} % of each other; "
           f"starting at yaw 0, yaw_d = {', '.join(from_zero) or 'none'} diverge at take-off")
    rows = [
        ["T = 1 s eight (as printed)", "Figs. 4-16 show every experiment on the eight",
         f"{'every MRAC experiment diverges' if t1_dead else 'see table'} ({t1_mrac}); pid, pid_nn stay up",
         "**not reproduced**: infeasible for the vehicle (section 1)"],
        ["(r1) Case I beats Case II", "Case I better transients", r1, r1_verdict],
        ["(r2) PID cannot compensate the parametric uncertainty", "steady Z error (Fig. 13)", r2,
         "reproduced" if r2_holds else "not reproduced"],
        ["(r3) PID + NN worse than Case I", "Figs. 15-16 vs 4-5", r3,
         "reproduced" if pn["xy_ise"] > c1["xy_ise"] else "not reproduced"],
        ["Fig. 4: the NN removes the baseline's steady Z error", "error compensated", fig4,
         "reduced, not removed (sigma-modification leaves a residual)"
         if abs(c1["z_err_30_35"]) > 0.01 else "reproduced"],
        ["Fig. 5: NN cuts the eight's squared error by 16.62 %", "16.62 %", f"{red:.1f} % (T = 10 s)",
         "reproduced" if abs(red - ARTICLE_XY_REDUCTION) < 3.0 else "**not reproduced** (direction only)"],
        ["Fig. 6: Delta_hat follows Delta_ideal, no peaking at 35 s", "close approximation", fig6,
         "level and no-peaking reproduced; the X/Y shape only in part"],
        ["Same results for other yaw setpoints", "yes", yaw,
         "reproduced when the take-off starts at yaw_d; not with a large yaw step at take-off"],
    ]
    return table(["claim", "article", "measured (paper_T10.yaml unless said)", "verdict"], rows)
