"""Fewer compiled calls per tick for the position controller, flatness converter and attitude
controller nodes (ours): each node's decode of its input CDR bytes, its kernels and its encode into
one quad_msgs_py.codecs.Outbox, in as few numba calls as numba allows.

The steps call the very kernels the offline runner (quad_offline.closed_loop) and the separate
decode / update / encode calls use, in the same order, so their outputs are the same bits; they save
the Python between those calls (about a microsecond per numpy or numba call). The flatness
converter is one call. A controller's step kernel cannot be inside a cached call (it would have to
come as a first-class function: from Python that costs 20-100 us a call, or as a closure, which
numba's disk cache never finds again: every process would compile it), so the controllers take three:
``*_inputs`` (decode), the controller's kernel, ``*_outputs`` (the rest, encoding). An ``*_inputs``
or a one-call step returns 0, or the number of the input whose bytes are not their layout (1 = the
first), which the node raises as :func:`decode_failed`. Inputs are validated
(quad_msgs_py.validation) before a step runs, as before.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from quad_msgs_py import codecs
from quad_msgs_py.codecs import (ATTITUDE_TELEMETRY_FIELDS, accel_into, attitude_cmd_into, imu_into, odometry_into, put,
                                 put_stamp, reference_into, rotor_speeds_into)
from quad_msgs_py.jit import kernel, view1
from quad_msgs_py import state as S
from quad_msgs_py.topics import (ACCEL_CMD, ATTITUDE_CMD, ATTITUDE_TELEMETRY, DELTA_HAT, IMU, MOTOR_CMD, MRAC_TELEMETRY,
                                 ROTOR_SPEEDS, Topic)
from quad_mrac.controller_workspace import (DELTA, E_REF, HEAD, NORMS, OUT, SENSED_FORCE, SENSED_SPEEDS, THETA, X_REF,
                                            head_specs)
from quad_mrac.flatness import convert_attitude
from quad_mrac.motor_mixer import motor_command


def decode_failed(code: int, topics: Sequence[Topic]) -> ValueError:
    """The error of a step that returned ``code`` for inputs ``topics`` (in the step's order)."""
    return codecs.failed(topics[code - 1].name)


_MEASUREMENTS = {IMU.name: (imu_into, SENSED_FORCE), ROTOR_SPEEDS.name: (rotor_speeds_into, SENSED_SPEEDS)}


class Measurements:
    """What a controller's mode measures beyond its role's inputs (its class's ``measures``, in the
    tick plan's order): :meth:`decode` writes those messages into its workspace's SENSED field."""

    def __init__(self, topics: Sequence[Topic], sensed: np.ndarray) -> None:
        self.topics = tuple(topics)
        self._into = [(_MEASUREMENTS[t.name][0], sensed[_MEASUREMENTS[t.name][1]]) for t in self.topics]

    def decode(self, messages: Sequence[bytes]) -> int:
        """0, or the number of the first message (1 = the first) whose bytes are not their layout."""
        for i, (data, (into, out)) in enumerate(zip(messages, self._into)):
            if not into(data, out):
                return i + 1
        return 0


def _slots(*indices: int) -> np.ndarray:
    return np.array(indices, dtype=np.int64)


class PositionOutbox(codecs.Outbox):
    """/quad/accel_cmd, /quad/mrac/delta_hat, /quad/mrac/telemetry (theta of ``theta_size``);
    ``slots``: where :func:`position_outputs` writes."""

    def __init__(self, theta_size: int) -> None:
        names = codecs.position_telemetry_names(theta_size)
        super().__init__(codecs.accel_layout(ACCEL_CMD.name), codecs.vector3_layout(DELTA_HAT.name),
                         codecs.joint_state_layout(MRAC_TELEMETRY.name, names, ("position",)))
        self.accel, self.delta, self.telemetry = self.messages
        fields, at = codecs.position_telemetry_joints(theta_size)[1], self.at(2, "position")
        self.slots = _slots(self.stamp_at(0), self.at(0, "accel"), self.stamp_at(1), self.at(1, "vector"),
                            self.stamp_at(2), *(at + fields[f].start for f in ("x_ref", "e_ref", "norms", "theta")))


@kernel
def position_inputs(odom: bytes, reference: bytes, state: np.ndarray, ref: np.ndarray) -> int:
    """/quad/odom and /quad/reference bytes -> state (12,), reference (10,) (codecs.decode_*); 0 | 1 | 2."""
    if not odometry_into(odom, state):
        return 1
    if not reference_into(reference, ref):
        return 2
    return 0


@kernel
def position_outputs(stamp: int, buf: np.ndarray, layout: np.ndarray, words: np.ndarray, slots: np.ndarray) -> None:
    """A position controller's workspace (quad_mrac.controller_workspace) after its step -> the
    messages of a :class:`PositionOutbox`: u, Delta_hat, telemetry (x_ref, e_ref, norms, theta)."""
    put_stamp(words, slots[0], stamp)
    put(words, slots[1], view1(buf, layout, OUT))
    put_stamp(words, slots[2], stamp)
    put(words, slots[3], view1(buf, layout, DELTA))
    put_stamp(words, slots[4], stamp)
    put(words, slots[5], view1(buf, layout, X_REF))
    put(words, slots[6], view1(buf, layout, E_REF))
    put(words, slots[7], view1(buf, layout, NORMS))
    put(words, slots[8], view1(buf, layout, THETA))


class FlatnessOutbox(codecs.Outbox):
    """/quad/attitude_cmd; ``io``: u (3), state (12), reference (10) decoded by :func:`flatness_step`."""

    def __init__(self) -> None:
        super().__init__(codecs.joint_state_layout(ATTITUDE_CMD.name, codecs.ATTITUDE_CMD_NAMES, ("position",)))
        (self.command,) = self.messages
        self.slots = _slots(self.stamp_at(0), self.at(0, "position"))
        self.io = np.zeros(3 + S.SIZE + S.REF_SIZE)


@kernel
def flatness_step(accel: bytes, odom: bytes, reference: bytes, stamp: int, io: np.ndarray, coefficients: np.ndarray,
                  words: np.ndarray, slots: np.ndarray) -> int:
    """(/quad/accel_cmd, /quad/odom, /quad/reference) bytes -> /quad/attitude_cmd of a
    :class:`FlatnessOutbox`: eq (7) by quad_mrac.flatness.convert_attitude; 0 | 1 | 2 | 3."""
    u, state, ref = io[0:3], io[3:3 + S.SIZE], io[3 + S.SIZE:]
    if not accel_into(accel, u):
        return 1
    if not odometry_into(odom, state):
        return 2
    if not reference_into(reference, ref):
        return 3
    put_stamp(words, slots[0], stamp)
    at = slots[1]
    convert_attitude(u, state[S.YAW], ref[S.REF_YAW], coefficients, words[at:at + S.ATT_SIZE])
    return 0


class AttitudeOutbox(codecs.Outbox):
    """/quad/motor_cmd, /quad/attitude/telemetry; ``slots``: where :func:`attitude_outputs` writes."""

    def __init__(self) -> None:
        super().__init__(codecs.joint_state_layout(MOTOR_CMD.name, codecs.ROTOR_NAMES, ("velocity", "effort")),
                         codecs.joint_state_layout(ATTITUDE_TELEMETRY.name, codecs.ATTITUDE_TELEMETRY_NAMES,
                                                   ("position",)))
        self.motor, self.telemetry = self.messages
        at, fields = self.at(1, "position"), ATTITUDE_TELEMETRY_FIELDS
        self.slots = _slots(self.stamp_at(0), self.at(0, "velocity"), self.at(0, "effort"), self.stamp_at(1),
                            *(at + fields[f].start for f in ("torque", "x_ref", "delta_hat")))


@kernel
def attitude_inputs(odom: bytes, command_bytes: bytes, state: np.ndarray, command: np.ndarray) -> int:
    """/quad/odom bytes -> state (12,), and /quad/attitude_cmd bytes -> command (4,) unless they are
    empty (a tick between position ticks holds the command); 0 | 1 | 2."""
    if not odometry_into(odom, state):
        return 1
    if len(command_bytes) and not attitude_cmd_into(command_bytes, command):
        return 2
    return 0


@kernel
def attitude_outputs(stamp: int, command: np.ndarray, buf: np.ndarray, layout: np.ndarray, inverse: np.ndarray,
                     coefficients: np.ndarray, wrench: np.ndarray, words: np.ndarray, slots: np.ndarray) -> None:
    """An attitude controller's workspace after its step -> the rotor mixer (quad_mrac.motor_mixer,
    with a MotorMixer's ``inverse``, ``coefficients``, ``wrench``) -> the messages of an
    :class:`AttitudeOutbox`: rotor speeds and thrusts, telemetry (torque, x_ref, delta_hat)."""
    torque = view1(buf, layout, OUT)
    put_stamp(words, slots[0], stamp)
    speeds, thrusts = slots[1], slots[2]
    motor_command(command[S.ATT_THRUST], torque, inverse, coefficients, wrench, words[thrusts:thrusts + 4],
                  words[speeds:speeds + 4])
    put_stamp(words, slots[3], stamp)
    put(words, slots[4], torque)
    put(words, slots[5], view1(buf, layout, X_REF))
    put(words, slots[6], view1(buf, layout, DELTA))


def warm_up() -> None:
    """Load (or compile) every step kernel once, before the lockstep starts (quad_lockstep
    GraphNode.warm_up)."""
    state, ref, command = np.zeros(S.SIZE), np.zeros(S.REF_SIZE), np.zeros(S.ATT_SIZE)
    odom, reference = codecs.OdometryEncoder().encode(0, state), codecs.ReferenceEncoder().encode(0, ref)
    position_inputs(odom, reference, state, ref)
    ws = HEAD.workspace(head_specs())
    buf, layout = ws.buf, ws.layout
    box = PositionOutbox(0)
    position_outputs(0, buf, layout, box.words, box.slots)
    flat = FlatnessOutbox()
    accel = codecs.Vector3Encoder(ACCEL_CMD.name, accel=True).encode(0, np.zeros(3))
    flatness_step(accel, odom, reference, 0, flat.io, np.ones(5), flat.words, flat.slots)
    att = AttitudeOutbox()
    attitude_inputs(odom, flat.command.data(), state, command)
    attitude_outputs(0, command, buf, layout, np.zeros((4, 4)), np.ones(3), np.zeros(4), att.words, att.slots)
