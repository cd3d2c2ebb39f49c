"""Figures of one run or of several, as PNG (matplotlib, Agg canvas), in the spirit of the article's
Figures 4-16: position against its reference and the reference-model output x_ref, the XY plane,
Delta_hat of (13) against Delta_ideal = a_true - u (eq 9), attitude against its setpoints, rotor
commands, NN weight norms. Every time axis marks the true mass schedule (a line at each step, a
shaded span over each ramp), read from the series' mass and inertia (/quad/sim/params in a bag).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Mapping, NamedTuple, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from quad_mrac.position_controller_template import POSITION_CONTROLLERS
from quad_offline.analysis.metrics import TimeSeries
from quad_msgs_py import state as S

DPI = 100
WIDTH = 9.0  # figure width [in]
ROW_HEIGHT = 2.3  # height of one time axis [in]
MASS_COLOR = "tab:red"
BUCKETS = 1200  # time axes: a line keeps the min and max of each of this many buckets (~1.3 per pixel column)
PLANE_POINTS = 6000  # XY plane: at most this many points per line
PLANE_MIN_SPAN = 0.2  # XY plane: each axis spans at least this [m] (a hover spans nothing)


class MassChange(NamedTuple):
    """The true mass / inertia changes over [t0, t1] (t0 == t1: a step at t0)."""
    t0: float  # [s]
    t1: float  # [s]
    mass_before: float  # [kg]
    mass_after: float  # [kg]


def mass_changes(series: TimeSeries) -> list[MassChange]:
    """The mass schedule of a run: each run of consecutive ticks whose mass or inertia differs from
    the tick before is one change (a step is one tick, a ramp many)."""
    if len(series.t) < 2:
        return []
    changed = (series.mass[1:] != series.mass[:-1]) | np.any(series.inertia[1:] != series.inertia[:-1], axis=1)
    ticks = np.flatnonzero(changed) + 1
    if ticks.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(ticks) > 1)
    starts = np.concatenate(([ticks[0]], ticks[breaks + 1]))
    ends = np.concatenate((ticks[breaks], [ticks[-1]]))
    return [MassChange(float(series.t[a]), float(series.t[b]), float(series.mass[a - 1]), float(series.mass[b]))
            for a, b in zip(starts, ends)]


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) thinned for drawing: the minimum and the maximum of each of ``buckets`` runs of
    samples, in time order, so every peak survives (drawing 65,000 noisy points costs seconds)."""
    n = len(t)
    size = n // buckets
    if size < 3:
        return t, y
    blocks = y[:size * buckets].reshape(buckets, size)
    base = np.arange(buckets) * size
    keep = np.unique(np.concatenate((base + np.argmin(blocks, axis=1), base + np.argmax(blocks, axis=1),
                                   np.arange(size * buckets, n), [0])))
    return t[keep], y[keep]


def _line(ax: Axes, t: np.ndarray, y: np.ndarray, *fmt: str, **style) -> None:
    ax.plot(*envelope(t, y), *fmt, **style)


def _path(ax: Axes, x: np.ndarray, y: np.ndarray, *fmt: str, **style) -> None:
    step = max(1, len(x) // PLANE_POINTS)
    ax.plot(x[::step], y[::step], *fmt, **style)


def _plane_axes(ax: Axes, title: str, runs: Sequence[TimeSeries]) -> None:
    """Labels, and equal scales on one square span around what ``runs`` flew (at least
    PLANE_MIN_SPAN; the axes box is made square, so matplotlib need not override any limit)."""
    centers, spans = [], [PLANE_MIN_SPAN]
    for i in (0, 1):
        values = np.concatenate([v for s in runs for v in (s.state[:, S.X + i], s.reference[:, i])])
        values = values[np.isfinite(values)]
        lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 0.0)
        centers.append((lo + hi) / 2)
        spans.append(hi - lo)
    half = 0.525 * max(spans)  # 5 % margin
    ax.set_xlim(centers[0] - half, centers[0] + half)
    ax.set_ylim(centers[1] - half, centers[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set(xlabel="X [m]", ylabel="Y [m]", title=title)
    ax.grid(True, alpha=0.3)


def _mark_mass(ax: Axes, changes: Sequence[MassChange]) -> None:
    for i, c in enumerate(changes):
        label = "mass change" if i == 0 else None
        if c.t1 > c.t0:
            ax.axvspan(c.t0, c.t1, color=MASS_COLOR, alpha=0.15, label=label)
        else:
            ax.axvline(c.t0, color=MASS_COLOR, linestyle=":", linewidth=1.2, label=label)


def _time_figure(title: str, rows: Sequence[str], changes: Sequence[MassChange], row_height: float = ROW_HEIGHT,
                 right: float = 0.98) -> tuple[Figure, list[Axes]]:
    """A figure of ``len(rows)`` time axes sharing t (y labels ``rows``), the mass schedule marked;
    ``right``: where the axes end (room for a legend beside them)."""
    height = 0.9 + row_height * len(rows)
    fig = Figure(figsize=(WIDTH, height), dpi=DPI)
    fig.subplots_adjust(left=0.1, right=right, top=1 - 0.45 / height, bottom=0.5 / height, hspace=0.12)
    axes = list(fig.subplots(len(rows), 1, sharex=True, squeeze=False)[:, 0])
    for ax, label in zip(axes, rows):
        _mark_mass(ax, changes)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return fig, axes


def _save(fig: Figure, path: Path, beside: bool = False) -> Path:
    """One legend (the first axes': every axes of a figure draws the same kinds of line), inside
    or ``beside`` the axes, then PNG."""
    first = fig.axes[0]
    if first.get_legend_handles_labels()[0]:
        where = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0)) if beside else dict(loc="upper right")
        first.legend(fontsize="small", framealpha=0.8, **where)
    fig.savefig(path, pil_kwargs={"compress_level": 1})  # zlib level 6 (the default) costs 60 ms a figure
    return path


# ---------------------------------------------------------------- one run
def _position(series: TimeSeries, title: str, changes: Sequence[MassChange], axes_of: Sequence[int]) -> Figure:
    """Position axes ``axes_of`` (indices into X, Y, Z) against r and x_ref."""
    names = ("X", "Y", "Z")
    fig, axes = _time_figure(title, [f"{names[i]} [m]" for i in axes_of], changes)
    has_ref = bool(np.any(series.x_ref))
    for ax, i in zip(axes, axes_of):
        _line(ax, series.t, series.reference[:, i], "k--", linewidth=1.0, label="reference r")
        if has_ref:
            _line(ax, series.t, series.x_ref[:, 2 * i], color="tab:green", linewidth=1.0, label="x_ref")
        _line(ax, series.t, series.state[:, S.X + i], color="tab:blue", linewidth=1.0, label="flown")
        if not np.array_equal(series.state_true[:, S.X + i], series.state[:, S.X + i]):  # corrupted odometry
            _line(ax, series.t, series.state_true[:, S.X + i], color="tab:red", linewidth=0.8, label="true")
    return fig


def _xy_plane(series: TimeSeries, title: str) -> Figure:
    fig = Figure(figsize=(6.0, 6.0), dpi=DPI)
    fig.subplots_adjust(left=0.16, right=0.97, top=0.93, bottom=0.09)
    ax = fig.subplots()
    _path(ax, series.reference[:, 0], series.reference[:, 1], "k--", linewidth=1.0, label="reference")
    _path(ax, series.state[:, S.X], series.state[:, S.Y], color="tab:blue", linewidth=1.0, label="flown")
    ax.plot(series.state[0, S.X], series.state[0, S.Y], "o", color="tab:blue", label="start")
    _plane_axes(ax, title, [series])
    return fig


def _disturbance(series: TimeSeries, title: str, changes: Sequence[MassChange]) -> Figure:
    """The scenario's true wind (world) and the force and torque it adds (body)."""
    fig, axes = _time_figure(title, ["wind [m/s]", "force [N]", "torque [mN m]"], changes)
    for i, a in enumerate("xyz"):
        _line(axes[0], series.t, series.wind[:, i], linewidth=0.8, label=a)
        _line(axes[1], series.t, series.disturbance[:, i], linewidth=0.8, label=a)
        _line(axes[2], series.t, 1e3 * series.disturbance[:, 3 + i], linewidth=0.8, label=a)
    return fig


def _delta(series: TimeSeries, title: str, changes: Sequence[MassChange]) -> Figure:
    """Delta_hat (13) against Delta_ideal = a_true - u (eq 9), per world axis."""
    fig, axes = _time_figure(title, [f"Delta {a} [m/s^2]" for a in "xyz"], changes)
    ideal = series.delta_ideal
    for i, ax in enumerate(axes):
        _line(ax, series.t, ideal[:, i], color="0.55", linewidth=0.8, label="Delta_ideal = a_true - u")
        _line(ax, series.t, series.delta_hat[:, i], color="tab:orange", linewidth=1.0, label="Delta_hat")
    return fig


def _attitude(series: TimeSeries, title: str, changes: Sequence[MassChange]) -> Figure:
    names = ("roll", "pitch", "yaw")
    fig, axes = _time_figure(title, [f"{n} [deg]" for n in names], changes)
    for i, ax in enumerate(axes):
        _line(ax, series.t, np.degrees(series.attitude_cmd[:, S.ATT_ROLL + i]), "k--", linewidth=1.0,
                label="setpoint")
        _line(ax, series.t, np.degrees(series.state[:, S.ROLL + i]), color="tab:blue", linewidth=1.0, label="flown")
    return fig


def _tracking_error(series: TimeSeries, title: str, changes: Sequence[MassChange]) -> Figure:
    """True position minus reference per axis, and its norm (ours; the metrics' errors)."""
    fig, axes = _time_figure(title, ["X - X_d [m]", "Y - Y_d [m]", "Z - Z_d [m]", "|p - p_d| [m]"], changes)
    error = series.state_true[:, S.X:S.Z + 1] - series.reference[:, 0:3]
    for i in range(3):
        _line(axes[i], series.t, error[:, i], color="tab:red", linewidth=1.0, label="flown - reference")
    _line(axes[3], series.t, np.linalg.norm(error, axis=1), color="tab:red", linewidth=1.0)
    return fig


ROTOR_STYLES = ("-", "--", "-.", ":")  # with the colours, so four rotors that agree do not hide each other


def _rotors(series: TimeSeries, title: str, changes: Sequence[MassChange]) -> Figure:
    """The mean of the four rotors, and each rotor's departure from that mean (four nearly equal
    traces drawn on one scale would hide each other)."""
    fig, axes = _time_figure(title, ["mean speed [rad/s]", "speed - mean [rad/s]", "mean thrust [N]",
                                     "thrust - mean [N]"], changes)
    for k, values in enumerate((series.rotor_speeds, series.rotor_thrusts)):
        mean = values.mean(axis=1)
        _line(axes[2 * k], series.t, mean, color="k", linewidth=1.0)
        for j in range(S.N_ROTORS):
            _line(axes[2 * k + 1], series.t, values[:, j] - mean, linestyle=ROTOR_STYLES[j], linewidth=0.9,
                  label=f"rotor {j + 1}")
    return fig


def _nn_norms(series: TimeSeries, title: str, changes: Sequence[MassChange]) -> Figure:
    fig, axes = _time_figure(title, ["||W_hat||_F", "||V_hat||_F"], changes)
    _line(axes[0], series.t, series.nn_norms[:, 0], color="tab:purple", linewidth=1.0)
    _line(axes[1], series.t, series.nn_norms[:, 1], color="tab:purple", linewidth=1.0)
    return fig


def _theta(series: TimeSeries, title: str, changes: Sequence[MassChange]) -> Figure:
    fig, (ax,) = _time_figure(title, ["||Theta_hat||_F"], changes)
    _line(ax, series.t, np.linalg.norm(series.theta, axis=1), color="tab:purple", linewidth=1.0)
    return fig


RUN_FIGURES: dict[str, tuple[str, Callable[[TimeSeries, str, Sequence[MassChange]], Figure]]] = {
    "z": ("altitude Z against Z_d and x_ref", lambda s, t, c: _position(s, t, c, (2,))),
    "xy_time": ("X and Y against X_d, Y_d and x_ref", lambda s, t, c: _position(s, t, c, (0, 1))),
    "xy_plane": ("XY plane", lambda s, t, c: _xy_plane(s, t)),
    "tracking_error": ("tracking error: position minus reference", _tracking_error),
    "disturbance": ("wind (world) and the wrench the scenario adds (body)", _disturbance),
    "delta": ("Delta_hat against Delta_ideal = a_true - u", _delta),
    "attitude": ("roll, pitch, yaw against their setpoints", _attitude),
    "rotors": ("rotor commands", _rotors),
    "nn_norms": ("NN weight norms", _nn_norms),
    "theta": ("Case II gains Theta_hat", _theta),
}
"""name -> (caption, builder(series, title, mass changes)); the PNG is ``<name>.png``."""

NN_FIGURES = ("delta", "nn_norms")  # what only a mode with the NN compensator has
ADAPTIVE_GAIN_MODES = ("case2",)  # the modes whose Theta_hat adapts (Case II, eq 22)


def figures_for(position_mode: str, disturbed: bool = False) -> tuple[str, ...]:
    """The RUN_FIGURES a run of this position-controller mode has (ours): the NN panels only with
    the NN compensator, the Theta_hat panel only where Theta_hat adapts, the disturbance panel only
    for a ``disturbed`` run (TimeSeries.disturbed)."""
    return tuple(n for n in RUN_FIGURES if (n not in NN_FIGURES or POSITION_CONTROLLERS[position_mode].uses_nn)
                 and (n != "theta" or position_mode in ADAPTIVE_GAIN_MODES) and (n != "disturbance" or disturbed))


def run_figures(series: TimeSeries, out: Path, label: str,
                names: Sequence[str] = tuple(RUN_FIGURES)) -> dict[str, Path]:
    """The figures ``names`` of RUN_FIGURES (default: all) for one run into ``out``; {} for a run
    without a tick."""
    if len(series.t) == 0:
        return {}
    out.mkdir(parents=True, exist_ok=True)
    changes = mass_changes(series)
    made = {}
    for name in names:
        caption, build = RUN_FIGURES[name]
        made[name] = _save(build(series, f"{label}: {caption}", changes), out / f"{name}.png")
    return made


# ---------------------------------------------------------------- several runs on shared axes
def _overlay_time(runs: Mapping[str, TimeSeries], axis: int, changes: Sequence[MassChange]) -> Figure:
    name = "XYZ"[axis]
    fig, (ax,) = _time_figure(f"{name} of every run (dashed: its reference)", [f"{name} [m]"], changes,
                              row_height=3.2, right=0.83)
    for i, (label, series) in enumerate(runs.items()):
        color = f"C{i % 10}"
        _line(ax, series.t, series.reference[:, axis], "--", color=color, linewidth=0.9, alpha=0.7)
        _line(ax, series.t, series.state[:, S.X + axis], color=color, linewidth=1.0, label=label)
    return fig


def _overlay_plane(runs: Mapping[str, TimeSeries]) -> Figure:
    fig = Figure(figsize=(9.0, 6.5), dpi=DPI)
    fig.subplots_adjust(left=0.08, right=0.8, top=0.93, bottom=0.09)
    ax = fig.subplots()
    for i, (label, series) in enumerate(runs.items()):
        color = f"C{i % 10}"
        _path(ax, series.reference[:, 0], series.reference[:, 1], "--", color=color, linewidth=0.9, alpha=0.7)
        _path(ax, series.state[:, S.X], series.state[:, S.Y], color=color, linewidth=1.0, label=label)
    _plane_axes(ax, "XY plane of every run (dashed: its reference)", list(runs.values()))
    return fig


OVERLAY_FIGURES = {"overlay_z": "Z of every run", "overlay_x": "X of every run", "overlay_y": "Y of every run",
                   "overlay_xy": "XY plane of every run"}
"""name -> caption of the figures of :func:`overlay_figures`."""


def overlay_figures(runs: Mapping[str, TimeSeries], out: Path) -> dict[str, Path]:
    """Z, X, Y against t and the XY plane of every run (label -> series) on shared axes, each run's
    own reference dashed in its colour, the mass changes of every run marked."""
    runs = {label: s for label, s in runs.items() if len(s.t)}
    if not runs:
        return {}
    out.mkdir(parents=True, exist_ok=True)
    changes = sorted({c for s in runs.values() for c in mass_changes(s)})
    figures = {f"overlay_{'xyz'[axis]}": _overlay_time(runs, axis, changes) for axis in (2, 0, 1)}
    figures["overlay_xy"] = _overlay_plane(runs)
    return {name: _save(fig, out / f"{name}.png", beside=True) for name, fig in figures.items()}
