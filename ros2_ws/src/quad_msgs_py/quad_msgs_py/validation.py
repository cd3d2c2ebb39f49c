"""Checks on the graph's input messages before a node computes from them (imports no rclpy).

Every input a node of the graph computes from (/clock, /quad/odom, /quad/reference,
/quad/accel_cmd, /quad/attitude_cmd, /quad/motor_cmd) passes :func:`check_message` (the bytes) and
one of the stamp rules (:func:`check_stamp`, :func:`check_expected_stamp`) before it is decoded. A
message that fails is :class:`Rejected`, with a one-line reason; the node ignores it and reports it
on /diagnostics (:func:`rejection_message`, level WARN), so a foreign publisher can neither crash a
node nor pass a NaN on to the plant. Rules (all ours, none is the article's):

- layout: the CDR layout of quad_msgs_py.codecs: size (up to 8 trailing bytes allowed), frame
  ids, joint names, array lengths (a JointState with three rotors is refused, naming what it holds);
- values: every double of the message finite; attitudes unit quaternions (| |q| - 1 | <= 1e-6);
- stamps: on the lockstep's tick grid (t_k = k / attitude_rate as integer ns), newer than the
  newest tick computed (else "stale", or "duplicate" for that tick or one that waits already), and
  at most ``horizon`` ticks ahead of it ("future");
- conflicts: a second message for a tick that differs from the one that tick holds or was computed
  from is a :class:`Conflict` (the node asks the simulator to abort the run); an identical copy is
  only rejected ("duplicate").
"""
from __future__ import annotations

import struct
from typing import Any

import numpy as np

from quad_msgs_py import codecs
from quad_msgs_py.codecs import Layout
from quad_msgs_py.jit import kernel
from quad_msgs_py.topics import ACCEL_CMD, ATTITUDE_CMD, CLOCK, IMU, MOTOR_CMD, ODOM, REFERENCE, ROTOR_SPEEDS

QUATERNION_TOLERANCE = 1e-6  # allowed | |q| - 1 | of an attitude on the wire (ours: 1e-16 is what we send)
_OK, _SIZE, _FIXED, _NOT_FINITE, _QUATERNION = 0, 1, 2, 3, 4
# bytes allowed after the layout: rclpy's serialize_message appends 8 to some JointStates (docs/bags.md)
_TRAILING = 8


class Rejected(ValueError):
    """An input message a node refuses: the topic, its stamp [ns] (None if unreadable) and why."""

    def __init__(self, topic: str, reason: str, stamp: int | None = None) -> None:
        self.topic, self.reason, self.stamp = topic, reason, stamp
        super().__init__(f"{topic}: {reason}")


class Conflict(Rejected):
    """A second message for a tick on one topic, different from the first (ours): which
    one is genuine cannot be told from the bytes, so the run must not go on silently with either."""


@kernel
def _problem(data: bytes, plan: np.ndarray, quaternions: np.ndarray, tolerance: float, scratch: np.ndarray,
             where: np.ndarray) -> int:
    """0 if ``data`` is the layout of ``plan`` (codecs.Layout.plan of all its double blocks) with
    finite doubles and unit quaternions, else the code of the first problem (``where[0]``: the
    double or quaternion index). A double is not finite when its 11 exponent bits are all set
    (IEEE 754). quaternions: byte offset of each quaternion's x; scratch: uint8 (32,), 8-byte aligned."""
    if len(data) < plan[0] or len(data) > plan[0] + _TRAILING:
        return _SIZE
    if not codecs.fixed_bytes_match(data, plan):
        return _FIXED
    index = 0
    for j in range(codecs.span_count(plan)):
        off, length = codecs.span(plan, j)
        for i in range(0, length, 8):
            top = off + i + 7  # little endian: sign and exponent in the last two bytes
            if (data[top] & 0x7F) == 0x7F and (data[top - 1] & 0xF0) == 0xF0:
                where[0] = index + i // 8
                return _NOT_FINITE
        index += length // 8
    q = scratch.view(np.float64)
    for j in range(quaternions.shape[0]):
        for i in range(32):
            scratch[i] = data[quaternions[j] + i]
        if abs(np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) - 1.0) > tolerance:
            where[0] = j
            return _QUATERNION
    return _OK


class MessageCheck:
    """The checks of one input topic's bytes (its codecs layout; ``quaternions``: (block, index) of
    each attitude quaternion x, y, z, w in the layout's double blocks)."""

    def __init__(self, layout: Layout, quaternions: tuple[tuple[str, int], ...] = ()) -> None:
        self.layout = layout
        blocks = sorted(layout.blocks.items(), key=lambda item: item[1][0])
        self.doubles = [f"{name}[{i}]" for name, (_, n) in blocks for i in range(n)]
        self.plan = layout.plan([(name, n) for name, (_, n) in blocks])
        self.quaternions = quaternions
        self._quaternion_at = np.array([layout.blocks[name][0] + 8 * index for name, index in quaternions],
                                       dtype=np.int64)
        self._where = np.zeros(1, dtype=np.int64)
        self._scratch = np.zeros(32, dtype=np.uint8)
        self._passed: tuple[bytes | None, int] = (None, 0)  # the bytes object passed last, its stamp

    def stamp(self, data: bytes) -> int:
        """The stamp [ns] of ``data`` once it passes :meth:`check`. The ``bytes`` object that passed
        last is remembered (immutable, so its verdict stands): in-process delivery hands one object
        to every subscription of a topic, which then checks it once (ours)."""
        passed = self._passed
        if passed[0] is data:
            return passed[1]
        self.check(data)
        stamp = codecs.stamp_of(data)
        if type(data) is bytes:
            self._passed = (data, stamp)
        return stamp

    def check(self, data: bytes) -> None:
        """Raise Rejected naming the first problem of ``data``."""
        code = _problem(data, self.plan, self._quaternion_at, QUATERNION_TOLERANCE, self._scratch, self._where)
        if code == _OK:
            return
        topic = self.layout.topic
        stamp = codecs.stamp_of(data) if len(data) >= 12 else None
        if code == _NOT_FINITE:
            name = self.doubles[self._where[0]]
            raise Rejected(topic, f"{name} is {self._value(data, name)} (every value must be finite)", stamp)
        if code == _QUATERNION:
            name, index = self.quaternions[self._where[0]]
            off = self.layout.blocks[name][0] + 8 * index
            q = np.frombuffer(data, dtype="<f8", count=4, offset=off)
            raise Rejected(topic, f"{name}[{index}:{index + 4}] quaternion has norm {np.linalg.norm(q):.9g} (must be 1 "
                                  f"within {QUATERNION_TOLERANCE:g})", stamp)
        raise Rejected(topic, _layout_mismatch(self.layout, data), stamp)

    def _value(self, data: bytes, name: str) -> float:
        block, index = name[:-1].split("[")
        return float(np.frombuffer(data, dtype="<f8", count=1, offset=self.layout.blocks[block][0] + 8 * int(index))[0])


def _layout_mismatch(layout: Layout, data: bytes) -> str:
    """Why ``data`` is not ``layout`` (frame id, joint names, array lengths, size), in words."""
    expected = f"{len(layout.template)} bytes of {layout.type_name} as quad_msgs_py.codecs lays it out"
    if len(layout.template) <= 12 or len(data) < 17:  # a Clock, or no room for a frame id
        return f"{len(data)} bytes, expected {expected}"
    template = layout.template
    try:
        frame, after = codecs.read_string(data, 12)
        want_frame, want_after = codecs.read_string(template, 12)
        if frame != want_frame:
            return f"frame_id '{frame}', expected '{want_frame}'"
        if layout.type_name == ATTITUDE_CMD.type:  # JointState: names and array lengths
            names, arrays = codecs.decode_joint_state(data)
            want_names, want_arrays = codecs.decode_joint_state(template)
            if names != want_names:
                return f"{len(names)} joint names {names}, expected {len(want_names)}: {want_names}"
            for field, values in arrays.items():
                if len(values) != len(want_arrays[field]):
                    return f"{field} has {len(values)} values, expected {len(want_arrays[field])}"
        elif layout.type_name == ODOM.type:
            child, _ = codecs.read_string(data, after)
            want_child, _ = codecs.read_string(template, want_after)
            if child != want_child:
                return f"child_frame_id '{child}', expected '{want_child}'"
    except (ValueError, IndexError, struct.error):  # too short to say more
        pass
    return f"{len(data)} bytes, expected {expected} (names or array lengths differ)"


CHECKS: dict[str, MessageCheck] = {
    CLOCK.name: MessageCheck(codecs.clock_layout()),
    ODOM.name: MessageCheck(codecs.odometry_layout(), (("pose", 3),)),
    REFERENCE.name: MessageCheck(codecs.reference_layout(), (("transform", 3),)),
    ACCEL_CMD.name: MessageCheck(codecs.accel_layout()),
    ATTITUDE_CMD.name: MessageCheck(codecs.joint_state_layout(ATTITUDE_CMD.name, codecs.ATTITUDE_CMD_NAMES,
                                                              ("position",))),
    MOTOR_CMD.name: MessageCheck(codecs.joint_state_layout(MOTOR_CMD.name, codecs.ROTOR_NAMES,
                                                           ("velocity", "effort"))),
    IMU.name: MessageCheck(codecs.imu_layout()),
    ROTOR_SPEEDS.name: MessageCheck(codecs.joint_state_layout(ROTOR_SPEEDS.name, codecs.ROTOR_NAMES, ("velocity",))),
}
"""The input topics of the graph and their checks."""


def check_message(topic: str, data: bytes) -> int:
    """The stamp [ns] of an input message of ``topic`` whose bytes pass its checks; else Rejected."""
    return CHECKS[topic].stamp(data)


def _stamp_text(stamp: int) -> str:
    return f"{stamp} ns (t = {stamp / codecs.NS_PER_S:.6g} s)"


def check_stamp(topic: str, stamp: int, tick_dt: float, newest: int, horizon: int) -> int:
    """The tick of ``stamp`` [ns] if an input may carry it now: a tick of the grid t_k = k * tick_dt,
    later than ``newest`` (the newest stamp the node computed or took, -1: none) and at most
    ``horizon`` ticks after it (after tick 0 if none); else Rejected."""
    ns_per_tick = codecs.NS_PER_S * tick_dt
    tick = round(stamp / ns_per_tick)
    if stamp < 0 or codecs.stamp_ns(tick * tick_dt) != stamp:
        raise Rejected(topic, f"stamped {_stamp_text(stamp)}, which is no tick of the "
                              f"{1.0 / tick_dt:g} Hz lockstep", stamp)
    if stamp < newest:
        raise Rejected(topic, f"stale: stamped {_stamp_text(stamp)}, tick {tick}, but tick "
                              f"{round(newest / ns_per_tick)} is computed already", stamp)
    if stamp == newest:
        raise Rejected(topic, f"duplicate: stamped {_stamp_text(stamp)}, tick {tick}, which is computed already",
                       stamp)
    base = round(newest / ns_per_tick) if newest >= 0 else 0
    if tick > base + horizon:
        raise Rejected(topic, f"future: stamped {_stamp_text(stamp)}, tick {tick}, more than "
                              f"{horizon} ticks after tick {base}", stamp)
    return tick


def check_expected_stamp(topic: str, stamp: int, expected: int) -> None:
    """An input that only tick ``expected`` [ns] may carry (the simulator's motor command)."""
    if stamp != expected:
        kind = "stale" if stamp < expected else "future"
        raise Rejected(topic, f"{kind}: stamped {_stamp_text(stamp)} while waiting for "
                              f"{_stamp_text(expected)}", stamp)


def rejection_message(node: str, rejected: Rejected, count: int, stamp: int) -> Any:
    """The /diagnostics DiagnosticArray (stamped ``stamp`` [ns], the node's sim time) a node
    publishes for a rejected input: one status named ``<node>/inputs`` (hardware_id: the node; not
    the run status, which is named ``simulator``), level WARN, message ``rejected <topic>: <reason>``,
    keys node, topic, reason, stamp and ``rejected`` (its count so far)."""
    values = {"node": node, "topic": rejected.topic, "reason": rejected.reason, "rejected": count,
              "stamp": "" if rejected.stamp is None else rejected.stamp}
    status = codecs.new_status(f"{node}/inputs", f"rejected {rejected}", values, codecs.WARN)
    status.hardware_id = node
    msg = codecs.DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, codecs.NS_PER_S)
    msg.status = [status]
    return msg


def warm_up() -> None:
    """Run the check kernel once per topic, so numba loads it before the lockstep starts."""
    for check in CHECKS.values():
        _problem(check.layout.template, check.plan, check._quaternion_at, QUATERNION_TOLERANCE,  # noqa: SLF001
                 check._scratch, check._where)  # noqa: SLF001
