"""What a run records, declared once per signal (ours): the fields of its TimeSeries and which
topic of a bag holds each one.

quad_offline.analysis.metrics.TimeSeries has one field per entry of :data:`SIGNALS`, in its order;
quad_offline.analysis.bag_series reads every entry from its topic's decoded rows, and the offline
loop (quad_offline.closed_loop.lockstep) takes the log in this order and writes each signal's line.
A new recorded signal is one entry here and its line in that loop (and, if it is new data, the
topic that carries it).
"""
from __future__ import annotations

from dataclasses import dataclass

from quad_msgs_py import state as S
from quad_msgs_py.topics import (ACCEL_CMD, ACCEL_TRUE, ATTITUDE_CMD, ATTITUDE_TELEMETRY, DELTA_HAT, DISTURBANCE,
                                 MOTOR_CMD, MRAC_TELEMETRY, ODOM, ODOM_TRUE, REFERENCE, SIM_PARAMS, WIND, Topic)


@dataclass(frozen=True)
class Signal:
    """One series of a run: one row per tick k."""
    name: str
    width: int | None  # columns; 0: one value per tick; None: the run's (theta: the controller's gains)
    doc: str  # what it is, in what unit
    topic: Topic | None  # the topic whose decoded rows hold it (None: the tick's time)
    columns: slice | str | None = None  # of those rows: all (None), a slice, or a field of the topic's layout
    undisturbed: str | None = None  # a scenario truth: in an undisturbed run a copy of this signal, or "zeros"


SIGNALS = (
    Signal("t", 0, "t_k [s]", None),
    Signal("state", S.SIZE, "measured state (odometry) at t_k", ODOM),
    Signal("reference", S.REF_SIZE, "trajectory generator output in force at t_k (sampled on position ticks)",
           REFERENCE),
    Signal("u", 3, "position controller output of eq (11) in force at t_k [m/s^2]", ACCEL_CMD),
    Signal("delta_hat", 3, "NN output (13) [m/s^2]; zeros without NN", DELTA_HAT),
    Signal("x_ref", 6, "reference-model state; zeros without one", MRAC_TELEMETRY, "x_ref"),
    Signal("nn_norms", 2, "||W_hat||_F, ||V_hat||_F", MRAC_TELEMETRY, "norms"),
    Signal("attitude_cmd", S.ATT_SIZE, "roll_d, pitch_d, yaw_d [rad], T [N]", ATTITUDE_CMD),
    Signal("rotor_speeds", 4, "motor command [rad/s]", MOTOR_CMD, "velocity"),
    Signal("rotor_thrusts", 4, "commanded rotor thrusts [N]", MOTOR_CMD, "effort"),
    Signal("accel_true", 3, "true inertial acceleration, mean over [t_k, t_k+1) [m/s^2]", ACCEL_TRUE),
    Signal("mass", 0, "true mass over [t_k, t_k+1) [kg]", SIM_PARAMS, "mass"),
    Signal("inertia", 3, "true inertia diagonal [kg m^2]", SIM_PARAMS, "inertia"),
    Signal("attitude_torque", 3, "attitude controller torques [N m]", ATTITUDE_TELEMETRY, "torque"),
    Signal("attitude_x_ref", 6, "attitude reference-model state; zeros for pid", ATTITUDE_TELEMETRY, "x_ref"),
    Signal("attitude_delta_hat", 3, "attitude NN output [rad/s^2]; zeros for pid", ATTITUDE_TELEMETRY, "delta_hat"),
    Signal("theta", None, "Case II gains theta_hat (row-major 9x3); no columns otherwise", MRAC_TELEMETRY, "theta"),
    Signal("state_true", S.SIZE, "true state at t_k (attitude through the quaternion)", ODOM_TRUE,
           undisturbed="state"),
    Signal("wind", 3, "true wind over [t_k, t_k+1), world [m/s]", WIND, undisturbed="zeros"),
    Signal("disturbance", 6, "force, torque the scenario adds, body [N, N m] (quad_sim.simulator)", DISTURBANCE,
           undisturbed="zeros"),
)
SCENARIO_FIELDS = {s.name: s.width for s in SIGNALS if s.undisturbed}
"""The scenario truth: field -> width (what a disturbed run adds; undisturbed, it is derived)."""
UNDISTURBED = {s.name: s.undisturbed for s in SIGNALS if s.undisturbed}
"""The scenario truth: field -> what it holds in an undisturbed run (a signal's name, or "zeros")."""
