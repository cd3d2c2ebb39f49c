"""The run's metrics.json from the bag it recorded (quad_mrac.metrics, the offline runner's module).

The bag's topics are decoded with quad_msgs_py.codecs into the offline runner's TimeSeries, one row
per tick k (the stamp says which): per-tick topics row by row, position-rate topics (accel_cmd,
delta_hat, telemetry, attitude_cmd, reference) and /quad/sim/params held until their next message,
as the lockstep holds them. Without a bag the metrics of the series are null; the run's identity,
status and speed are always there.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quad_msgs_py import codecs
from quad_msgs_py.topics import (ACCEL_CMD, ACCEL_TRUE, ATTITUDE_CMD, ATTITUDE_TELEMETRY, DELTA_HAT, MOTOR_CMD,
                                 MRAC_TELEMETRY, ODOM, REFERENCE, SIM_PARAMS)
from quad_mrac.metrics import TimeSeries, run_metrics
from quad_mrac.run_config import RunConfig
from quad_sim.bag_reader import BagError, BagReader


def _by_tick(rows: np.ndarray, values: np.ndarray, n: int, tick_ns: float, hold: bool) -> np.ndarray:
    """values (m, w) of messages stamped at some ticks -> (n, w), one row per tick (held if ``hold``)."""
    ticks = np.rint(codecs.stamp_rows(rows) / tick_ns).astype(np.int64)
    keep = ticks < n
    out = np.zeros((n, values.shape[1]))
    out[ticks[keep]] = values[keep]
    if hold:
        have = np.zeros(n, dtype=bool)
        have[ticks[keep]] = True
        last = np.maximum.accumulate(np.where(have, np.arange(n), 0))
        out = out[last]
    return out


def series_from_bag(bag: Path, run: RunConfig) -> TimeSeries:
    """The TimeSeries of a recorded run (ticks = the odometry messages)."""
    reader = BagReader(bag)
    rows = {t.name: reader.stacked(t.name).data for t in (ODOM, REFERENCE, ACCEL_CMD, DELTA_HAT, MRAC_TELEMETRY,
                                                          ATTITUDE_CMD, MOTOR_CMD, ACCEL_TRUE, ATTITUDE_TELEMETRY,
                                                          SIM_PARAMS)}
    tick_ns = codecs.NS_PER_S / run.simulator.attitude_rate
    n = len(rows[ODOM.name])
    telemetry = rows[MRAC_TELEMETRY.name]
    theta_size = len(codecs.decode_joint_state(bytes(telemetry[0]))[0]) - 14 if len(telemetry) else 0
    series = TimeSeries.allocate(n, theta_size)
    series.t[:] = np.arange(n) * (1.0 / run.simulator.attitude_rate)

    def put(topic: str, values: np.ndarray, hold: bool) -> np.ndarray:
        return _by_tick(rows[topic], values, n, tick_ns, hold)

    series.state[:] = put(ODOM.name, codecs.odometry_rows(rows[ODOM.name]), False)
    series.reference[:] = put(REFERENCE.name, codecs.reference_rows(rows[REFERENCE.name]), True)
    series.u[:] = put(ACCEL_CMD.name, codecs.vector_rows(rows[ACCEL_CMD.name], accel=True), True)
    series.delta_hat[:] = put(DELTA_HAT.name, codecs.vector_rows(rows[DELTA_HAT.name], accel=False), True)
    tel = put(MRAC_TELEMETRY.name, codecs.joint_state_rows(telemetry, MRAC_TELEMETRY.name,
                                                            codecs.position_telemetry_names(theta_size), "position"),
              True)
    series.x_ref[:], series.nn_norms[:], series.theta[:] = tel[:, 0:6], tel[:, 12:14], tel[:, 14:]
    series.attitude_cmd[:] = put(ATTITUDE_CMD.name, codecs.joint_state_rows(
        rows[ATTITUDE_CMD.name], ATTITUDE_CMD.name, codecs.ATTITUDE_CMD_NAMES, "position"), True)
    motor = rows[MOTOR_CMD.name]
    for field, target in (("velocity", series.rotor_speeds), ("effort", series.rotor_thrusts)):
        target[:] = put(MOTOR_CMD.name, codecs.joint_state_rows(motor, MOTOR_CMD.name, codecs.ROTOR_NAMES, field,
                                                                ("velocity", "effort")), False)
    series.accel_true[:] = put(ACCEL_TRUE.name, codecs.vector_rows(rows[ACCEL_TRUE.name], accel=True), False)
    att = put(ATTITUDE_TELEMETRY.name, codecs.joint_state_rows(rows[ATTITUDE_TELEMETRY.name], ATTITUDE_TELEMETRY.name,
                                                               codecs.ATTITUDE_TELEMETRY_NAMES, "position"), False)
    series.attitude_torque[:], series.attitude_x_ref[:], series.attitude_delta_hat[:] = att[:, 0:3], att[:, 3:9], att[:, 9:12]
    params = put(SIM_PARAMS.name, codecs.joint_state_rows(rows[SIM_PARAMS.name], SIM_PARAMS.name,
                                                          codecs.SIM_PARAMS_NAMES, "position"), True)
    series.mass[:], series.inertia[:] = params[:, 0], params[:, 1:4]
    return series


def offline_difference(series: TimeSeries, run: RunConfig) -> dict[str, float | None]:
    """Largest |graph - offline| of every signal of the series, against quad_mrac.closed_loop run on
    the same configuration for as many ticks (None where the lengths differ)."""
    from dataclasses import fields, replace

    from quad_mrac.closed_loop import ClosedLoop
    ticks = len(series.t)
    duration = ticks / run.simulator.attitude_rate
    offline = ClosedLoop(replace(run, simulator=replace(run.simulator, duration=duration))).run().series
    out: dict[str, float | None] = {}
    for f in fields(TimeSeries):
        a, b = getattr(series, f.name), getattr(offline, f.name)
        out[f.name] = None if a.shape != b.shape else float(np.max(np.abs(a - b), initial=0.0))
    return out


def run_metrics_from_status(run: RunConfig, status: dict | None, bag: Path | None, died: str | None,
                            stop_signal: int, check_offline: bool = False) -> dict[str, Any]:
    """metrics.json of a graph run: quad_mrac.metrics.run_metrics of the bag's series when there is
    a bag, with the status, ticks and wall time the simulator reported."""
    if status is None:
        reason = died or (f"stopped by signal {stop_signal}" if stop_signal else "the simulator wrote no status")
        status = {"status": "aborted", "reason": reason, "ticks": 0, "wall_s": 0.0, "published": {}}
    elif died:
        status = {**status, "status": "aborted" if status["status"] == "done" else status["status"],
                  "reason": f"{died}; {status['reason']}"}
    series, bag_error = TimeSeries.allocate(0, 0), None
    if bag is not None:
        try:
            series = series_from_bag(bag, run)
        except (BagError, ValueError) as exc:
            bag_error = str(exc)
    metrics = run_metrics(series, run, status["status"], status["reason"], status["wall_s"])
    if bag_error:
        metrics["bag_error"] = bag_error
    if check_offline:
        metrics["offline_difference"] = offline_difference(series, run) if len(series.t) else None
    metrics.update(ticks=status["ticks"], duration_s=status["ticks"] / run.simulator.attitude_rate,
                   rtf=status.get("rtf"), wall_s=status["wall_s"], bag=str(bag) if bag else None,
                   published=status["published"])
    return metrics
