"""DIR/report.md of a sweep, with figures (ours).

Per controller and axis value: box plots of xy_ise and the Z errors, and the success rate (share
of flights that reached ``done``: neither diverged nor failed); every metric against each
continuous (sampled) axis, a scatter with a least-squares line per controller; a table of
medians and 5 / 95 % quantiles per controller. A metric is taken over the flights that have it
(a flight too short for the article's windows has none).
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from quad_offline.analysis.sweep_store import DESCRIPTION, read_rows

METRICS = (("xy_ise", "xy_ise [m^2 s]"), ("z_err_30_35", "Z error 30-35 s [m]"),
           ("z_err_60_65", "Z error 60-65 s [m]"))
TABLE_METRICS = (*METRICS, ("max_tilt_deg", "max tilt [deg]"), ("max_thrust_to_weight", "max T/W"))
DONE = "done"


def _values(rows: list[dict], metric: str) -> np.ndarray:
    return np.array([r[metric] for r in rows if r.get(metric) is not None and math.isfinite(r[metric])])


def _fmt(x: Any) -> str:
    return "-" if x is None else f"{x:.4g}" if isinstance(x, float) else str(x)


def summary(rows: list[dict], controllers: list[str]) -> list[dict[str, Any]]:
    """Per controller: flights, success rate, and median / q05 / q95 of each table metric."""
    out = []
    for name in controllers:
        mine = [r for r in rows if r["controller"] == name]
        entry: dict[str, Any] = {"controller": name, "flights": len(mine),
                                 "success": sum(r["status"] == DONE for r in mine) / len(mine) if mine else None}
        for metric, _ in TABLE_METRICS:
            v = _values(mine, metric)
            entry[metric] = tuple(float(q) for q in np.quantile(v, (0.5, 0.05, 0.95))) if v.size else None
        out.append(entry)
    return out


def _box_figure(rows, controllers, axes, metrics, path: Path) -> None:
    import matplotlib.pyplot as plt
    columns = axes or [None]
    fig, grid = plt.subplots(len(metrics) + 1, len(columns), figsize=(4.8 * len(columns), 2.6 * (len(metrics) + 1)),
                             squeeze=False)
    width = 0.8 / len(controllers)
    for j, axis in enumerate(columns):
        levels = sorted({r[axis] for r in rows}) if axis else [None]
        for i, (metric, label) in enumerate([*metrics, ("success", "success rate")]):
            ax = grid[i, j]
            for c, name in enumerate(controllers):
                pos = np.arange(len(levels)) + (c - (len(controllers) - 1) / 2) * width
                groups = [[r for r in rows if r["controller"] == name and (axis is None or r[axis] == lv)]
                          for lv in levels]
                color = f"C{c}"
                if metric == "success":
                    rate = [sum(r["status"] == DONE for r in g) / len(g) if g else 0.0 for g in groups]
                    ax.bar(pos, rate, width * 0.9, color=color, label=name)
                    ax.set_ylim(0, 1.05)
                else:
                    data = [_values(g, metric) for g in groups]
                    keep = [k for k, d in enumerate(data) if d.size]
                    if keep:
                        ax.boxplot([data[k] for k in keep], positions=pos[keep], widths=width * 0.8,
                                   patch_artist=True, boxprops={"facecolor": color, "alpha": 0.6},
                                   medianprops={"color": "k"}, showfliers=True)
                ax.set_xticks(np.arange(len(levels)), [_fmt(lv) if axis else "all" for lv in levels])
            ax.set_ylabel(label)
            if i == len(metrics):
                ax.set_xlabel(axis or "all flights")
            if i == 0 and j == 0:
                handles = [plt.Rectangle((0, 0), 1, 1, color=f"C{c}") for c in range(len(controllers))]
                ax.legend(handles, controllers, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _trend_figure(rows, controllers, axes, metrics, path: Path) -> None:
    import matplotlib.pyplot as plt
    fig, grid = plt.subplots(len(metrics), len(axes), figsize=(4.8 * len(axes), 2.8 * len(metrics)), squeeze=False)
    for j, axis in enumerate(axes):
        for i, (metric, label) in enumerate(metrics):
            ax = grid[i, j]
            for c, name in enumerate(controllers):
                pts = np.array([(r[axis], r[metric]) for r in rows if r["controller"] == name
                                and r.get(metric) is not None and math.isfinite(r[metric])]).reshape(-1, 2)
                if not pts.size:
                    continue
                ax.scatter(pts[:, 0], pts[:, 1], s=10, color=f"C{c}", label=name)
                if len(np.unique(pts[:, 0])) > 1:
                    slope, icpt = np.polyfit(pts[:, 0], pts[:, 1], 1)
                    xs = np.linspace(pts[:, 0].min(), pts[:, 0].max(), 2)
                    ax.plot(xs, slope * xs + icpt, color=f"C{c}")
            ax.set_xlabel(axis)
            ax.set_ylabel(label)
            if i == 0 and j == 0:
                ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_report(directory: str | Path, out: str | Path | None = None) -> Path:
    """Write OUT/report.md (OUT: the sweep directory) and its figures; returns the report's path."""
    import matplotlib
    matplotlib.use("Agg")
    directory = Path(directory)
    out = Path(out) if out else directory
    out.mkdir(parents=True, exist_ok=True)
    rows = read_rows(directory)
    desc = json.loads((directory / DESCRIPTION).read_text())
    controllers = [c for c in desc["controllers"] if any(r["controller"] == c for r in rows)]
    discrete, continuous = desc["grid_axes"] + desc["repeat_axes"], desc["sampled_axes"]
    metrics = [m for m in METRICS if _values(rows, m[0]).size]
    lines = [f"# Sweep {desc['spec']}", "",
             f"{len(rows)} of {desc['total']} flights ({desc['engine']}); controllers: {', '.join(controllers)}; "
             f"axes: {', '.join(discrete + continuous) or 'none'}.", ""]
    head = "| controller | flights | success | " + " | ".join(
        f"{label} median (5 %, 95 %)" for _, label in TABLE_METRICS) + " |"
    lines += [head, "|" + "---|" * (3 + len(TABLE_METRICS))]
    for s in summary(rows, controllers):
        cells = [f"{s[m][0]:.4g} ({s[m][1]:.4g}, {s[m][2]:.4g})" if s[m] else "-" for m, _ in TABLE_METRICS]
        lines.append(f"| {s['controller']} | {s['flights']} | {s['success']:.0%} | " + " | ".join(cells) + " |")
    if rows:
        _box_figure(rows, controllers, discrete, metrics, out / "sweep_boxes.png")
        lines += ["", "Per controller and axis value: box plots of the metrics, and the success rate "
                  "(share of flights that reached `done`).", "", "![boxes](sweep_boxes.png)"]
        if continuous and metrics:
            _trend_figure(rows, controllers, continuous, metrics, out / "sweep_trends.png")
            lines += ["", "Each metric against each sampled axis, with a least-squares line per controller.", "",
                      "![trends](sweep_trends.png)"]
    not_done = [r for r in rows if r["status"] != DONE]
    if not_done:
        lines += ["", "Flights that did not reach `done`:", ""]
        lines += [f"- {r['controller']} {r['key']}: {r['status']}: {r['reason']}" for r in not_done[:50]]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report
