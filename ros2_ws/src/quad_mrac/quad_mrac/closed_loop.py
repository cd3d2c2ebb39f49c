"""The offline lockstep: the node graph's core objects, called in the graph's order, without ROS.

Tick k (docs/architecture.md): odometry of x_k -> reference r_k -> (position ticks) u_k and the
attitude command -> torques -> motor command -> integrate [t_k, t_k+1). Every value crosses the same
representation it has on the wire (attitudes through the quaternion), so the graph and this loop
give the same numbers.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from quad_msgs_py.frames import yaw_through_quaternion
from quad_msgs_py.jit import kernel
from quad_mrac.attitude_controllers import make_attitude_controller
from quad_mrac.flatness import FlatnessConverter
from quad_mrac.metrics import TimeSeries
from quad_mrac.motor_mixer import MotorMixer
from quad_mrac.position_controllers import make_position_controller
from quad_mrac.run_config import RunConfig
from quad_mrac.trajectories import make_trajectory
from quad_sim import state as S
from quad_sim.simulator import Simulator

ProgressCallback = Callable[[int, int, float], None]  # (ticks done, n_ticks, wall s since tick 0)


@kernel
def record(rows: tuple, sources: tuple, k: int) -> None:
    """rows[i][k, :] = sources[i] for every logged signal (one call per tick)."""
    for i in range(len(rows)):
        row, src = rows[i], sources[i]
        for j in range(src.shape[0]):
            row[k, j] = src[j]


@dataclass
class RunResult:
    series: TimeSeries  # the ticks actually run
    status: str  # done | diverged
    reason: str
    wall_s: float  # wall time of the simulation loop after its first tick [s]
    startup_s: float  # wall time of the first tick: numba loads (or compiles) its kernels [s]


class ClosedLoop:
    """The five roles of the graph wired as the lockstep wires them."""

    def __init__(self, cfg: RunConfig) -> None:
        self.cfg = cfg
        self.simulator = Simulator(cfg.simulator)
        self.trajectory = make_trajectory(cfg.trajectory_generator)
        self.position = make_position_controller(cfg.position_controller)
        self.converter = FlatnessConverter(cfg.flatness_converter)
        self.attitude = make_attitude_controller(cfg.attitude_controller)
        self.mixer = MotorMixer(cfg.attitude_controller.rotor)

    def run(self, progress: ProgressCallback | None = None, progress_every: int = 1000) -> RunResult:
        """Run to the end (or divergence) and return the recorded series."""
        sim, traj, pos, conv, att, mixer = (self.simulator, self.trajectory, self.position,
                                            self.converter, self.attitude, self.mixer)
        n, decimation, dt = sim.n_ticks, self.cfg.decimation, sim.tick_dt
        pos_tel, att_tel = pos.telemetry(), att.telemetry()
        series = TimeSeries.allocate(n, pos_tel.theta.size)
        odom, ref = sim.measured, np.zeros(S.REF_SIZE)
        u, command = np.zeros(3), np.zeros(S.ATT_SIZE)
        rows = (series.reference, series.u, series.delta_hat, series.x_ref,
                series.nn_norms, series.attitude_cmd, series.rotor_speeds, series.rotor_thrusts,
                series.accel_true, series.inertia, series.attitude_torque, series.attitude_x_ref,
                series.attitude_delta_hat, series.theta)
        sources = (ref, u, pos_tel.delta_hat, pos_tel.x_ref, pos_tel.norms, command,
                   mixer.speeds, mixer.thrusts, sim.accel_true, sim.inertia, att_tel.torque,
                   att_tel.x_ref, att_tel.delta_hat, pos_tel.theta)
        start = first = time.perf_counter()
        k = 0
        while k < n:
            t = k * dt
            traj.sample(t, ref)
            ref[S.REF_YAW] = yaw_through_quaternion(ref[S.REF_YAW])
            if k % decimation == 0:
                u[:] = pos.update(odom, ref)
                command[:] = conv.convert(u, odom[S.YAW], ref[S.REF_YAW])
            mixer.mix(command[S.ATT_THRUST], att.update(odom, command))
            series.t[k] = t
            series.state[k] = odom  # before the step: the odometry of x_k
            sim.step(mixer.speeds)
            record(rows, sources, k)
            series.mass[k] = sim.mass
            k += 1
            if k == 1:
                first = time.perf_counter()
            if progress is not None and k % progress_every == 0:
                progress(k, n, time.perf_counter() - first)
            if sim.status != "running":
                break
        end = time.perf_counter()
        return RunResult(series.truncated(k), sim.status, sim.reason, end - first, first - start)
