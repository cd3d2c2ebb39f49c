"""The offline lockstep: the node graph's kernels, called in the graph's order, without ROS.

Tick k in the order of the tick plan (quad_msgs_py.tick_plan.PLAN): odometry of x_k -> (position
ticks) reference r_k, u_k and the attitude command -> torques -> motor command -> integrate
[t_k, t_k+1). The trajectory is sampled on
position ticks only, as the graph's trajectory generator publishes it: the logged reference of a
tick is the one in force (held between position ticks, like u), the same series a bag gives. Every
value crosses the same representation it has on the wire (attitudes through the quaternion), so
the graph and this loop give the same numbers. The loop itself is one numba kernel that receives
each role's step kernel and workspace (the objects the nodes use), so a tick costs no Python
dispatch at all. A role whose step is plain Python or numpy (not compiled) runs the same loop as
Python (:data:`PYTHON_LOOP`): the same kernels in the same order, so the same bits; for case1 the
loop alone costs 13.5 instead of 4.5 us a tick, before the Python step's own time. Scheduled parameter changes (RunConfig.schedule) split the run into segments: the
loop stops before a change's tick and quad_mrac.controller_workspace.retune applies it, as the node
does at that tick's boundary.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from quad_msgs_py.frames import yaw_through_quaternion
from numba import njit, types

from quad_msgs_py.jit import (CONTROLLER_SIGNATURE, EFFECT_SIGNATURE, F64, F64_2D, LAYOUT, TRAJECTORY_SIGNATURE,
                              compiled, view1)
from quad_mrac.attitude_controllers import make_attitude_controller
from quad_mrac.controller_workspace import (DELTA, NORMS, OUT, SENSED, SENSED_FORCE, SENSED_SPEEDS, THETA, X_REF,
                                            retune)
from quad_mrac.flatness import FlatnessConverter, convert_attitude
from quad_offline.analysis.metrics import TimeSeries
from quad_offline.recorded import SIGNALS
from quad_mrac.motor_mixer import MotorMixer, motor_command
from quad_mrac.position_controllers import make_position_controller
from quad_run.run_config import RunConfig
from quad_mrac.trajectories import make_trajectory
from quad_msgs_py import state as S
from quad_msgs_py.parameters import ScheduledChange, apply_changes
from quad_msgs_py.topics import IMU, ROTOR_SPEEDS
from quad_sim.simulator import (FINE, OUT_ACCEL, OUT_DISTURBANCE, OUT_ROTOR_SPEEDS, OUT_SPECIFIC_FORCE, OUT_TRUE,
                                 OUT_WIND, SCHEDULE_INERTIA, SCHEDULE_MASS, WORK_BODY, Simulator, plant_tick)

ProgressCallback = Callable[[int, int, float], None]  # (ticks done, n_ticks, wall s since tick 0)


_CONTROLLER = types.FunctionType(CONTROLLER_SIGNATURE)
_TRAJECTORY = types.FunctionType(TRAJECTORY_SIGNATURE)
_EFFECT = types.FunctionType(EFFECT_SIGNATURE)
_SIGNATURE = types.UniTuple(types.int64, 2)(
    types.int64, types.int64, types.int64, types.int64, types.float64,  # k0, k1, log row of k0, decimation, dt
    _TRAJECTORY, F64,  # trajectory kernel, coefficients
    _CONTROLLER, F64, LAYOUT,  # position controller kernel, workspace
    F64,  # flatness coefficients
    _CONTROLLER, F64, LAYOUT,  # attitude controller kernel, workspace
    F64_2D, F64, F64, F64, F64,  # mixer inverse, coefficients, wrench, thrusts, speeds
    _EFFECT, F64, types.boolean, F64,  # plant effect kernel, coefficients, whether it acts, its wrench
    F64, F64, F64, F64, types.int64, types.int64, F64_2D, F64,  # plant (see Simulator)
    F64, F64, F64, types.UniTuple(F64_2D, len(SIGNALS)))  # reference, attitude command, measured, log


# where the loop copies the simulator's sensor outputs into a controller's SENSED field
FORCE_AT, SPEEDS_AT = SENSED_FORCE.start, SENSED_SPEEDS.start
SIM_FORCE_AT, SIM_SPEEDS_AT = OUT_SPECIFIC_FORCE.start, OUT_ROTOR_SPEEDS.start


@njit(inline="always", cache=True, nogil=True)  # inlined: as a call it cost the loop 0.2 us a tick
def sense(sim_out: np.ndarray, force: bool, speeds: bool, sensed: np.ndarray) -> None:
    """What the node decodes from /quad/imu (``force``) and /quad/rotor_speeds (``speeds``): the
    simulator's same outputs into a controller's SENSED field."""
    if force:
        for i in range(3):
            sensed[FORCE_AT + i] = sim_out[SIM_FORCE_AT + i]
    if speeds:
        for i in range(4):
            sensed[SPEEDS_AT + i] = sim_out[SIM_SPEEDS_AT + i]


def measured_flags(position: object, attitude: object) -> np.ndarray:
    """The ``measured`` flags of :func:`lockstep`: (force, speeds) read by the position controller,
    then by the attitude controller (each one's ``measures``: its class's, and what its parameters add)."""
    return np.array([float(t in c.measures) for c in (position, attitude) for t in (IMU, ROTOR_SPEEDS)])


@njit(_SIGNATURE, cache=True, nogil=True)
def lockstep(k0, k1, row0, decimation, dt, trajectory, traj_c, position, pos_buf, pos_lay, conv_c,
             attitude, att_buf, att_lay, mix_inv, mix_c, wrench, thrusts, speeds, effect, effect_c, effect_acts,
             effect_wrench, odom, sim_state, sim_model, work, method, substeps, scratch, sim_out, ref, command, measured,
             log):
    """Ticks k0 .. k1 - 1 (or until divergence); returns (next tick, plant_tick's cause).

    measured: which of the simulator's sensor outputs each controller reads, as the node decodes
    them from /quad/imu and /quad/rotor_speeds (:func:`measured_flags`).

    log: 2-D views of the series in the order of quad_offline.recorded.SIGNALS, one row per tick:
    tick k in row k - k0 + row0. This loop is where each signal's offline value comes from."""
    (l_t, l_state, l_ref, l_u, l_delta, l_xref, l_norms, l_cmd, l_speeds, l_thrusts, l_accel, l_mass,
     l_inertia, l_att_torque, l_att_xref, l_att_delta, l_theta, l_true, l_wind, l_dist) = log
    u, torque = view1(pos_buf, pos_lay, OUT), view1(att_buf, att_lay, OUT)
    theta = view1(pos_buf, pos_lay, THETA)
    pos_sensed, att_sensed = view1(pos_buf, pos_lay, SENSED), view1(att_buf, att_lay, SENSED)
    pos_force, pos_speeds, att_force, att_speeds = (measured[0] != 0.0, measured[1] != 0.0, measured[2] != 0.0,
                                                    measured[3] != 0.0)
    body = work[WORK_BODY]  # the true plant of the tick plant_tick integrates
    for k in range(k0, k1):
        t = k * dt
        r = k - k0 + row0
        l_t[r, 0] = t
        l_state[r, :] = odom  # the odometry of x_k, before the step
        l_true[r, :] = sim_out[OUT_TRUE]
        if k % decimation == 0:
            trajectory(t, traj_c, ref)
            ref[S.REF_YAW] = yaw_through_quaternion(ref[S.REF_YAW])
            sense(sim_out, pos_force, pos_speeds, pos_sensed)
            position(odom, ref, pos_buf, pos_lay)
            convert_attitude(u, odom[S.YAW], ref[S.REF_YAW], conv_c, command)
        sense(sim_out, att_force, att_speeds, att_sensed)
        attitude(odom, command, att_buf, att_lay)
        motor_command(command[S.ATT_THRUST], torque, mix_inv, mix_c, wrench, thrusts, speeds)
        if effect_acts:
            effect(t, sim_state, effect_c, effect_wrench)
        cause = plant_tick(k, speeds, sim_state, sim_model, work, method, substeps, scratch, sim_out)
        l_ref[r, :] = ref
        l_u[r, :] = u
        l_delta[r, :] = view1(pos_buf, pos_lay, DELTA)
        l_xref[r, :] = view1(pos_buf, pos_lay, X_REF)
        l_norms[r, :] = view1(pos_buf, pos_lay, NORMS)
        l_theta[r, :] = theta
        l_cmd[r, :] = command
        l_speeds[r, :] = speeds
        l_thrusts[r, :] = thrusts
        l_accel[r, :] = sim_out[OUT_ACCEL]
        l_mass[r, 0] = body[SCHEDULE_MASS]
        l_inertia[r, :] = body[SCHEDULE_INERTIA]
        l_wind[r, :] = sim_out[OUT_WIND]
        l_dist[r, :] = sim_out[OUT_DISTURBANCE]
        l_att_torque[r, :] = torque
        l_att_xref[r, :] = view1(att_buf, att_lay, X_REF)
        l_att_delta[r, :] = view1(att_buf, att_lay, DELTA)
        if cause != FINE:
            return k + 1, cause
    return k1, FINE


PYTHON_LOOP = lockstep.py_func  # the loop above as Python, for steps numba cannot take


@dataclass
class RunResult:
    series: TimeSeries | None  # the ticks actually run (None: they went to ``into``)
    status: str  # done | diverged | crashed (quad_sim.simulator.Simulator.advanced)
    reason: str
    wall_s: float  # wall time of the simulation loop after its first tick [s]
    startup_s: float  # wall time of the first tick: numba loads (or compiles) its kernels [s]


class ClosedLoop:
    """The five roles of the graph wired as the lockstep wires them."""

    def __init__(self, cfg: RunConfig) -> None:
        self.cfg = cfg
        self.simulator = Simulator(cfg.simulator, cfg.rates)
        self.trajectory = make_trajectory(cfg.trajectory_generator)
        self.position = make_position_controller(cfg.position_controller, cfg.rates)
        self.converter = FlatnessConverter(cfg.flatness_converter)
        self.attitude = make_attitude_controller(cfg.attitude_controller, cfg.rates)
        self.mixer = MotorMixer(cfg.attitude_controller.rotor)
        steps = {"trajectory": self.trajectory.kernel, "position controller": self.position.kernel,
                 "attitude controller": self.attitude.kernel, "plant effect": self.simulator.effect.kernel}
        self.python_steps = [role for role, step in steps.items() if not compiled(step)]
        """The roles whose step is not compiled: the loop then runs as Python."""

    def apply(self, change: ScheduledChange) -> None:
        """A scheduled change, between two ticks: the controller node it names takes it (the
        other nodes have no live parameter: RunConfig.with_schedule refuses them)."""
        controller = {"position_controller": self.position, "attitude_controller": self.attitude}[change.node]
        (params,) = apply_changes((type(controller.params),), [controller.params], {change.name: change.value},
                                  change.node)
        retune(controller, params)

    def run(self, progress: ProgressCallback | None = None, chunk: int = 1000,
            into: Callable[[TimeSeries], None] | None = None) -> RunResult:
        """Run to the end (or divergence) and return the recorded series; with ``into``, hand it
        the series ``chunk`` ticks at a time instead, so no more than a chunk is ever held."""
        sim, traj, pos, att, mixer = (self.simulator, self.trajectory, self.position,
                                      self.attitude, self.mixer)
        n = sim.n_ticks
        rows = n if into is None else min(n, chunk)
        series = TimeSeries.allocate(rows, pos.ws["theta"].size)
        log = tuple(getattr(series, signal.name).reshape(rows, -1) for signal in SIGNALS)
        ref, command = np.zeros(S.REF_SIZE), np.zeros(S.ATT_SIZE)
        args = (self.cfg.decimation, sim.tick_dt, traj.kernel, traj.coefficients,
                pos.kernel, pos.ws.buf, pos.ws.layout, self.converter.coefficients,
                att.kernel, att.ws.buf, att.ws.layout, mixer.inverse, mixer.coefficients,
                mixer.wrench, mixer.thrusts, mixer.speeds, sim.effect.kernel, sim.effect.coefficients,
                sim.effect.acts, sim.effect_wrench, sim.measured, sim.state, sim.model,
                sim.work, sim.method, sim.substeps, sim.scratch,
                sim.out, ref, command, measured_flags(pos, att), log)
        due: dict[int, list[ScheduledChange]] = {}
        for change in self.cfg.schedule:
            due.setdefault(change.tick(sim.tick_dt), []).append(change)
        k, cause, filled = 0, FINE, 0  # filled: rows of the series not handed over yet
        loop = PYTHON_LOOP if self.python_steps else lockstep
        start = first = time.perf_counter()
        while k < n and cause == FINE:
            for change in due.pop(k, []):
                self.apply(change)
            end = min([1 if k == 0 else min(n, k + chunk)] + [j for j in due if j > k])
            if into is not None and filled + end - k > rows:  # no room for these ticks: hand the rows over
                into(series.rows(0, filled))
                filled = 0
            k0 = k
            k, cause = loop(k, end, k if into is None else filled, *args)
            filled += k - k0
            if k == 1:  # tick 0 alone: it pays numba's start-up (cache loading)
                first = time.perf_counter()
            if progress is not None:
                progress(k, n, time.perf_counter() - first)
        end = time.perf_counter()
        if into is not None and filled:
            into(series.rows(0, filled))
        sim.advanced(k, cause)
        kept = series.truncated(k) if into is None else None
        return RunResult(kept, sim.status, sim.reason, end - first, first - start)
