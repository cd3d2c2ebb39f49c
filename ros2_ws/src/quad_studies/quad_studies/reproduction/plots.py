"""The figures of docs/reproduction.md (docs/figures/*.png), small PNGs drawn with matplotlib (Agg)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from quad_msgs_py import state as S
from quad_offline.experiments import EXPERIMENTS
from quad_studies.reproduction.flights import MASS_STEP, Flight

if TYPE_CHECKING:
    from quad_studies.reproduction.flights import Reproduction


def save(fig: plt.Figure, path: Path) -> None:
    """Write a figure small enough for the repository (90 dpi PNG) and free it."""
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_z(path: Path, rep: Reproduction) -> None:
    fig, ax = plt.subplots(figsize=(8, 3.6))
    runs = rep.main["paper_T10.yaml"]
    s0 = runs["case1"].series
    step = 20
    ax.plot(s0.t[::step], s0.reference[::step, 2], "k--", lw=1, label="Z_d")
    for name in EXPERIMENTS:
        s = runs[name].series
        ax.plot(s.t[::step], s.state[::step, S.Z], lw=1, label=name)
    ax.axvline(MASS_STEP, color="grey", lw=0.6)
    ax.set(xlabel="t [s]", ylabel="Z [m]", title="paper_T10.yaml: Z (mass 1.2 m until 35 s, then m)")
    ax.legend(ncol=4, fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    save(fig, path)


def plot_xy(path: Path, rep: Reproduction) -> None:
    runs = rep.main["paper_T10.yaml"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 4.6), sharex=True)
    s = runs["case1"].series
    mk = runs["case1"].mask(5.0, 25.0)
    for i, axis_name in enumerate("XY"):
        ax = axes[i]
        ax.plot(s.t[mk], s.reference[mk, i], "k--", lw=1, label=f"{axis_name}_d (r)")
        ax.plot(s.t[mk], s.x_ref[mk, 2 * i], color="grey", lw=1, label=f"{axis_name}_ref (12)")
        for name in ("baseline", "case1"):
            f = runs[name]
            ax.plot(f.series.t[mk], f.series.state[mk, i], lw=1, label=name)
        ax.set_ylabel(f"{axis_name} [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=4, fontsize=7)
    axes[0].set_title("paper_T10.yaml, 5-25 s: the plant follows x_ref; x_ref lags r")
    axes[1].set_xlabel("t [s]")
    save(fig, path)


def plot_delta(path: Path, f: Flight) -> None:
    s = f.series
    block = 10  # 10 ms means of the 1 ms series
    n = len(s.t) // block * block
    mean = lambda x: x[:n].reshape(-1, block, *x.shape[1:]).mean(axis=1)  # noqa: E731
    t, ideal, hat = mean(s.t), mean(s.delta_ideal), mean(s.delta_hat)
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for axis in range(3):
        ax = axes[axis]
        ax.plot(t, ideal[:, axis], lw=0.6, label="Delta_ideal = a_true - u")
        ax.plot(t, hat[:, axis], lw=1.2, label="Delta_hat (NN)")
        ax.axvline(MASS_STEP, color="grey", lw=0.6)
        ax.set_ylabel(f"{'XYZ'[axis]} [m/s^2]")
        ax.grid(alpha=0.3)
    axes[2].set_ylim(np.percentile(ideal[:, 2], 0.5) - 2.0, 1.0)
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].set_title("case1, paper_T10.yaml (10 ms means)")
    axes[2].set_xlabel("t [s]")
    save(fig, path)


def plot_t1(path: Path, rep: Reproduction) -> None:
    f = rep.main["paper.yaml"]["case1"]
    s = f.series
    mk = f.mask(4.5, 65.0)
    fig, axes = plt.subplots(3, 1, figsize=(8, 5.4), sharex=True)
    for i, name in enumerate(("roll", "pitch")):
        axes[i].plot(s.t[mk], np.degrees(s.attitude_cmd[mk, i]), lw=1, label=f"{name}_d (converter)")
        axes[i].plot(s.t[mk], np.degrees(s.state[mk, S.ROLL + i]), lw=1, label=name)
        axes[i].set_ylabel("[deg]")
        axes[i].legend(fontsize=7, loc="upper left")
        axes[i].grid(alpha=0.3)
    axes[2].plot(s.t[mk], s.reference[mk, 2], "k--", lw=1, label="Z_d")
    axes[2].plot(s.t[mk], s.state[mk, S.Z], lw=1, label="Z")
    axes[2].plot(s.t[mk], s.rotor_thrusts[mk].sum(axis=1), lw=1, label="total thrust [N]")
    axes[2].legend(fontsize=7, loc="lower left")
    axes[2].grid(alpha=0.3)
    axes[2].set_xlabel("t [s]")
    axes[0].set_title("case1, paper.yaml (T = 1 s): the eight starts at 5 s")
    save(fig, path)


def plot_bode(path: Path, omegas: Sequence[float], response: dict, rm) -> None:
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for (mode, axis), values in response.items():
        label = f"{mode} {'roll' if axis == 0 else 'pitch'}"
        axes[0].semilogx(omegas, [20 * math.log10(g) for g, _ in values], "o-", ms=3, label=label)
        axes[1].semilogx(omegas, [p for _, p in values], "o-", ms=3, label=label)
    for ax in axes:
        ax.axvline(rm.omega_n, color="grey", lw=0.8, ls="--")
        ax.grid(alpha=0.3, which="both")
    axes[0].axhline(-3.0, color="grey", lw=0.6)
    axes[0].set(ylabel="gain [dB]", title="attitude loop alone: angle / setpoint (dashed: position omega_n)")
    axes[1].set(ylabel="phase [deg]", xlabel="omega [rad/s]")
    axes[0].legend(fontsize=7)
    save(fig, path)
