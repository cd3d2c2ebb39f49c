"""A recorded run read back from its bag: the offline runner's TimeSeries, the run status, the config.

The bag's topics are decoded with quad_msgs_py.codecs into :class:`quad_run.analysis.metrics.TimeSeries`,
one row per lockstep tick k (the header stamp says which): per-tick topics row by row,
position-rate topics (accel_cmd, delta_hat, telemetry, attitude_cmd, reference) and
/quad/sim/params held until their next message, as the lockstep holds them. The series then goes
through the same :func:`quad_run.analysis.metrics.run_metrics` as an offline run, so a bag of the graph and
the offline runner on the same config give the same metrics (the graph is bit-identical to the loop).

A bag cut short (recorder killed) is read as far as its last complete chunk and the series ends at
the last tick every topic reached. The run's status (done / diverged / aborted, wall time) is the
simulator's last status on /diagnostics. The bag holds no parameters; the launcher writes the run's
params file beside it (``OUT/params.yaml`` for ``OUT/bag``), which :func:`launcher_params` finds
(read it with ``load_run_config(path, launcher_file=True)``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from quad_msgs_py import codecs
from quad_msgs_py.parameters import ScheduledChange
from quad_msgs_py.run_status import ABORTED, FINAL, RunStatus
from quad_msgs_py.topics import (ACCEL_CMD, ACCEL_TRUE, ATTITUDE_CMD, ATTITUDE_TELEMETRY, DELTA_HAT, DIAGNOSTICS,
                                 DISTURBANCE, MOTOR_CMD, MRAC_TELEMETRY, ODOM, ODOM_TRUE, PARAMETER_EVENTS, REFERENCE,
                                 SIM_PARAMS, WIND, Topic)
from quad_run.analysis.metrics import TimeSeries, run_metrics
from quad_run.run_config import RunConfig
from quad_bag.reader import BagError, BagReader

PER_TICK = (ODOM, MOTOR_CMD, ACCEL_TRUE, ATTITUDE_TELEMETRY)  # one message every tick
PER_POSITION_TICK = (REFERENCE, ACCEL_CMD, DELTA_HAT, MRAC_TELEMETRY, ATTITUDE_CMD)  # every decimation ticks
SERIES_TOPICS = (*PER_TICK, *PER_POSITION_TICK, SIM_PARAMS)
"""The topics a TimeSeries needs (a bag without one of them cannot be analysed)."""
TELEMETRY = (DELTA_HAT, MRAC_TELEMETRY, ATTITUDE_TELEMETRY)
"""Topics a node of one's own (launch.py --external) may leave without a message: zeros in the series."""
SCENARIO_TOPICS = (ODOM_TRUE, WIND, DISTURBANCE)
"""Per tick when the scenario disturbs the plant; without them the true state is the measured one
and wind and disturbance are zero (the simulator publishes them only then)."""
LAUNCHER_PARAMS = "params.yaml"  # written by scripts/launch.py next to the bag directory


def _ticks(rows: np.ndarray, tick_ns: float) -> np.ndarray:
    return np.rint(codecs.stamp_rows(rows) / tick_ns).astype(np.int64)


def by_tick(ticks: np.ndarray, values: np.ndarray, n: int, hold: bool) -> np.ndarray:
    """values (m, w) of messages stamped at ``ticks`` -> (n, w), one row per tick (held if ``hold``)."""
    keep = (ticks >= 0) & (ticks < n)
    out = np.zeros((n, values.shape[1]))
    out[ticks[keep]] = values[keep]
    if hold:
        have = np.zeros(n, dtype=bool)
        have[ticks[keep]] = True
        last = np.maximum.accumulate(np.where(have, np.arange(n), 0))
        out = out[last]
    return out


def complete_ticks(ticks: Mapping[str, np.ndarray], decimation: int) -> int:
    """Ticks 0 .. n-1 for which every topic of the series has its message: all of them in a complete
    bag; in a truncated one the ticks before the first topic ends."""
    def counted(t: Topic) -> bool:  # a telemetry topic without any message was not published (TELEMETRY)
        return bool(ticks[t.name].size) or t not in TELEMETRY
    ends = [int(ticks[t.name].max()) + 1 if ticks[t.name].size else 0 for t in PER_TICK if counted(t)]
    ends += [int(ticks[t.name].max()) + decimation if ticks[t.name].size else 0
             for t in PER_POSITION_TICK if counted(t)]
    return max(0, min(ends)) if ticks[SIM_PARAMS.name].size else 0


def changes_from_bag(bag: Path | BagReader) -> list[ScheduledChange]:
    """Every parameter change the bag's /quad/parameter_events records, as the ScheduledChange that
    flies it again offline: at the time it took effect (its stamp t_k, so at tick k), in bag order."""
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    if PARAMETER_EVENTS.name not in reader.counts():
        return []
    return [ScheduledChange(m.log_time / codecs.NS_PER_S, m.message.node.lstrip("/"), p.name,
                            codecs.parameter_value(p.value))
            for m in reader.decoded([PARAMETER_EVENTS.name]) for p in m.message.changed_parameters]


def series_from_bag(bag: Path | BagReader, run: RunConfig) -> TimeSeries:
    """The TimeSeries of a recorded run (ticks: as many as every topic reached). BagError naming
    the first topic of SERIES_TOPICS the bag lacks."""
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    reader.require(*(t.name for t in SERIES_TOPICS))
    rows = {t.name: reader.stacked(t.name).data for t in SERIES_TOPICS}
    tick_ns = codecs.NS_PER_S / run.rates.attitude_rate
    ticks = {name: _ticks(r, tick_ns) for name, r in rows.items()}
    step = float(np.median(np.diff(codecs.stamp_rows(rows[ODOM.name])))) if len(rows[ODOM.name]) > 1 else tick_ns
    if abs(step - tick_ns) > 0.01 * tick_ns:  # a lost message leaves the median alone (it shows in the counts)
        raise BagError(f"{reader.path}: /quad/odom is not stamped every 1/attitude_rate = {tick_ns / 1e6:g} ms "
                       f"(median step {step / 1e6:g} ms): the bag was not recorded with this config's attitude_rate")
    n = complete_ticks(ticks, run.decimation)
    telemetry = rows[MRAC_TELEMETRY.name]
    names = codecs.decode_joint_state(bytes(telemetry[0]))[0] if len(telemetry) else ()
    theta_size = codecs.position_telemetry_theta_size(len(names)) if len(telemetry) else 0
    series = TimeSeries.allocate(n, theta_size)
    series.t[:] = np.arange(n) * (1.0 / run.rates.attitude_rate)

    def put(topic: Topic, values: np.ndarray, hold: bool) -> np.ndarray:
        return by_tick(ticks[topic.name], values, n, hold)

    def joints(topic: Topic, names: tuple[str, ...], field_name: str = "position",
               fields: tuple[str, ...] = ("position",)) -> np.ndarray:
        return codecs.joint_state_rows(rows[topic.name], topic.name, names, field_name, fields)

    series.state[:] = put(ODOM, codecs.odometry_rows(rows[ODOM.name]), False)
    series.reference[:] = put(REFERENCE, codecs.reference_rows(rows[REFERENCE.name]), True)
    series.u[:] = put(ACCEL_CMD, codecs.vector_rows(rows[ACCEL_CMD.name], accel=True), True)
    series.delta_hat[:] = put(DELTA_HAT, codecs.vector_rows(rows[DELTA_HAT.name], accel=False), True)
    names, fields = codecs.position_telemetry_joints(theta_size)
    tel = put(MRAC_TELEMETRY, joints(MRAC_TELEMETRY, names), True)
    series.x_ref[:], series.nn_norms[:], series.theta[:] = (tel[:, fields[f]] for f in ("x_ref", "norms", "theta"))
    series.attitude_cmd[:] = put(ATTITUDE_CMD, joints(ATTITUDE_CMD, codecs.ATTITUDE_CMD_NAMES), True)
    for field_name, target in (("velocity", series.rotor_speeds), ("effort", series.rotor_thrusts)):
        target[:] = put(MOTOR_CMD, joints(MOTOR_CMD, codecs.ROTOR_NAMES, field_name, ("velocity", "effort")), False)
    series.accel_true[:] = put(ACCEL_TRUE, codecs.vector_rows(rows[ACCEL_TRUE.name], accel=True), False)
    att = put(ATTITUDE_TELEMETRY, joints(ATTITUDE_TELEMETRY, codecs.ATTITUDE_TELEMETRY_NAMES), False)
    fields = codecs.ATTITUDE_TELEMETRY_FIELDS
    series.attitude_torque[:], series.attitude_x_ref[:], series.attitude_delta_hat[:] = (
        att[:, fields[f]] for f in ("torque", "x_ref", "delta_hat"))
    params = put(SIM_PARAMS, joints(SIM_PARAMS, codecs.SIM_PARAMS_NAMES), True)
    fields = codecs.SIM_PARAMS_FIELDS
    series.mass[:], series.inertia[:] = params[:, fields["mass"]][:, 0], params[:, fields["inertia"]]
    series.state_true[:] = series.state
    for topic, target, decode in ((ODOM_TRUE, series.state_true, lambda r: codecs.odometry_rows(r, ODOM_TRUE.name)),
                                  (WIND, series.wind, lambda r: codecs.vector_rows(r, accel=False)),
                                  (DISTURBANCE, series.disturbance, codecs.wrench_rows)):
        data = reader.stacked(topic.name).data if topic.name in reader.topics else ()
        if len(data):
            target[:] = by_tick(_ticks(data, tick_ns), decode(data), n, False)
    return series


def last_run_status(reader: BagReader) -> RunStatus | None:
    """The simulator's last status among the bag's /diagnostics messages (None if there is none)."""
    if DIAGNOSTICS.name not in reader.topics:
        return None
    diagnostics = [m.data for m in reader.messages([DIAGNOSTICS.name])]
    decode = reader.decoder(DIAGNOSTICS.name)
    for data in reversed(diagnostics):
        status = codecs.decode_run_status(decode(data))
        if status is not None:
            return status
    return None


@dataclass
class RecordedRun:
    """What a bag says about its run."""
    bag: Path
    series: TimeSeries
    status: RunStatus | None  # the simulator's last status (None: the bag has none)
    recorded: dict[str, int]  # messages per topic in the readable part of the bag
    truncated: bool
    problem: str | None  # where a truncated bag ends
    extra: dict[str, Any] = field(default_factory=dict)  # more keys for metrics.json (config origin...)


def read_recorded_run(bag: Path, run: RunConfig) -> RecordedRun:
    """Open ``bag`` (a directory or its .mcap; BagError with a one-line message) and read its run."""
    reader = BagReader(bag)
    series = series_from_bag(reader, run)
    status = last_run_status(reader)
    return RecordedRun(Path(bag), series, status, reader.counts(), reader.truncated, reader.problem)


def recorded_metrics(rec: RecordedRun, run: RunConfig, window: tuple[float, float] | None = None) -> dict[str, Any]:
    """metrics.json of a recorded run: :func:`run_metrics` of its series (the offline runner's
    function), with the status, reason and wall time the simulator reported in the bag; for a bag
    without a final status, ``aborted`` and why. Plus the bag's own keys (truncated, counts, loss)."""
    status = rec.status
    t_end = len(rec.series.t) / run.rates.attitude_rate
    if status is not None and status.status in FINAL:
        name, reason = status.status, status.reason
    else:
        name = ABORTED
        reason = f"the bag has no final run status (it ends at t = {t_end:.3f} s)"
    if rec.truncated:
        reason = f"{reason}; bag truncated: {rec.problem}"
    wall_s = status.wall_s if status is not None else 0.0
    metrics = run_metrics(rec.series, run, name, reason, wall_s, window)
    published = status.published if status is not None else {}
    metrics.update(bag=str(rec.bag), truncated=rec.truncated, bag_problem=rec.problem,
                   recorded=rec.recorded, published=published,
                   # a topic without a channel was not selected for recording (recorder.exclude)
                   lost={t: n - rec.recorded[t] for t, n in published.items()
                         if t in rec.recorded and n > rec.recorded[t]},
                   **rec.extra)
    return metrics


def launcher_params(bag: Path) -> Path | None:
    """The params file scripts/launch.py wrote beside ``bag`` (``OUT/params.yaml`` for ``OUT/bag``,
    its ``recorder.bag`` naming this bag); None if there is none."""
    bag = Path(bag)
    directory = bag.parent if bag.is_file() else bag
    path = directory.parent / LAUNCHER_PARAMS
    if not path.is_file():
        return None
    try:
        recorded_bag = yaml.safe_load(path.read_text())["recorder"]["ros__parameters"]["bag"]
    except (yaml.YAMLError, KeyError, TypeError):
        return None
    return path if Path(str(recorded_bag)).name == directory.name else None
