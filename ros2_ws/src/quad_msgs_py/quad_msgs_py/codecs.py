"""numpy vectors <-> the CDR bytes of the graph's standard ROS messages (no rclpy).

One layout per message of docs/architecture.md ("Messages"). Nodes publish and subscribe the
serialized form (rclpy ``raw=True`` subscriptions, ``publish(bytes)``): building or reading a rclpy
message object costs about 100 us for an Odometry here, the bytes below about 2 us. Every per-tick
message has a fixed layout (its strings and sequence lengths never change), so encoding is writing
doubles at fixed offsets of a preallocated buffer and decoding is reading them back
(:class:`Layout`). The bytes are plain XCDR1 little-endian, exactly what rclpy's ``serialize_message``
produces and what the recorder stores, so bag readers decode them with the same functions.

Attitudes travel as quaternions through quad_msgs_py.frames: a decoded state equals
``frames.through_quaternion`` of the sent one, bit for bit (float64 survives CDR), which is what the
offline runner applies.

Stamps: every message of tick k carries header.stamp = t_k, as integer nanoseconds
(:func:`stamp_ns`); nodes pass the stamp of their inputs on to their outputs and match inputs by it
(:func:`stamp_of`), never by float comparison.
"""
from __future__ import annotations

import struct
from functools import cache
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from quad_msgs_py import run_status
from quad_msgs_py.frames import BODY_FRAME, WORLD_FRAME, euler_from_quaternion, quaternion_from_euler
from quad_msgs_py.jit import kernel
from quad_msgs_py.run_status import RunStatus
from quad_msgs_py.topics import (ACCEL_CMD, ATTITUDE_CMD, ATTITUDE_TELEMETRY, CLOCK, DELTA_HAT, DISTURBANCE, IMU,
                                 MOTOR_CMD, MRAC_TELEMETRY, ODOM, PATH_MARKERS, REFERENCE, ROTOR_SPEEDS, SIM_PARAMS,
                                 message_class)

NS_PER_S = 1_000_000_000
_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little endian, no options
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time at the start of every payload
_U32 = struct.Struct("<I")


# ---------------------------------------------------------------- JointState joints
def _joints(*segments: tuple[str, Sequence[str]]) -> tuple[tuple[str, ...], dict[str, slice]]:
    """A JointState's joint names from consecutive named segments of them, and each segment's slice
    of the values: encoders write and readers (quad_offline.analysis) read a field by these slices."""
    names: list[str] = []
    fields: dict[str, slice] = {}
    for field, joints in segments:
        fields[field] = slice(len(names), len(names) + len(joints))
        names += joints
    return tuple(names), fields


_XREF_AXES = ("X", "dX", "Y", "dY", "Z", "dZ")
_ATT_AXES = ("roll", "droll", "pitch", "dpitch", "yaw", "dyaw")
_RPY = ("roll", "pitch", "yaw")
ATTITUDE_CMD_NAMES = ("roll", "pitch", "yaw", "thrust")
ROTOR_NAMES = ("rotor_1", "rotor_2", "rotor_3", "rotor_4")
SIM_PARAMS_NAMES, SIM_PARAMS_FIELDS = _joints(("mass", ["mass"]), ("inertia", ["inertia.x", "inertia.y", "inertia.z"]))
"""/quad/sim/params: mass [kg], inertia (J_x, J_y, J_z) [kg m^2]."""
ATTITUDE_TELEMETRY_NAMES, ATTITUDE_TELEMETRY_FIELDS = _joints(
    ("torque", [f"torque.{a}" for a in _RPY]), ("x_ref", [f"x_ref.{a}" for a in _ATT_AXES]),
    ("delta_hat", [f"delta_hat.{a}" for a in _RPY]))
"""/quad/attitude/telemetry: torque [N m], x_ref [rad, rad/s], delta_hat [rad/s^2]."""


@cache
def position_telemetry_joints(theta_size: int) -> tuple[tuple[str, ...], dict[str, slice]]:
    """/quad/mrac/telemetry: x_ref.*, e_ref.*, norms (w_norm, v_norm), then theta.<i>.<j> of the
    row-major 9x3 Case II gains when ``theta_size`` > 0; (names, fields)."""
    return _joints(("x_ref", [f"x_ref.{a}" for a in _XREF_AXES]), ("e_ref", [f"e_ref.{a}" for a in _XREF_AXES]),
                   ("norms", ["w_norm", "v_norm"]), ("theta", [f"theta.{i // 3}.{i % 3}" for i in range(theta_size)]))


def position_telemetry_names(theta_size: int) -> tuple[str, ...]:
    """Names of /quad/mrac/telemetry (:func:`position_telemetry_joints`)."""
    return position_telemetry_joints(theta_size)[0]


def position_telemetry_theta_size(joints: int) -> int:
    """The size of theta in a /quad/mrac/telemetry of ``joints`` names."""
    return joints - position_telemetry_joints(0)[1]["theta"].start


# ---------------------------------------------------------------- stamps
def stamp_ns(t: float) -> int:
    """Sim time t [s] -> integer nanoseconds of its stamp (nearest)."""
    return round(t * NS_PER_S)


def stamp_of(data: bytes, at: int = 4) -> int:
    """Integer nanoseconds of the header stamp (or Clock.clock) of a serialized message (of the
    builtin_interfaces/Time at byte ``at``: quad_msgs_py.topics.Topic.stamp_at)."""
    sec, nanosec = _STAMP.unpack_from(data, at)
    return sec * NS_PER_S + nanosec


# ---------------------------------------------------------------- layouts
class Layout:
    """The CDR bytes of one message type whose strings and sequence lengths are fixed.

    Built field by field in declaration order; records where each block of doubles starts and
    which bytes are fixed (strings and counts, not padding), which decoders check."""

    def __init__(self, topic: str, type_name: str) -> None:
        self.topic, self.type_name = topic, type_name
        self._b = bytearray(_ENCAPSULATION)
        self.blocks: dict[str, tuple[int, int]] = {}  # name -> (byte offset in the message, count)
        self._fixed: list[tuple[int, int]] = []  # byte ranges of counts and strings (not padding)

    def _put(self, raw: bytes) -> None:
        start = len(self._b)
        self._b += raw
        if self._fixed and self._fixed[-1][1] == start:
            start = self._fixed.pop()[0]
        self._fixed.append((start, len(self._b)))

    # building, in the field order of the .msg definition
    def _align(self, n: int) -> None:
        self._b += bytes(-(len(self._b) - len(_ENCAPSULATION)) % n)

    def time(self) -> Layout:
        self._align(4)
        self._b += bytes(8)
        return self

    def u32(self, value: int) -> Layout:
        self._align(4)
        self._put(_U32.pack(value))
        return self

    def string(self, text: str) -> Layout:
        raw = text.encode() + b"\0"
        self.u32(len(raw))
        self._put(raw)
        return self

    def strings(self, texts: Sequence[str]) -> Layout:
        self.u32(len(texts))
        for text in texts:
            self.string(text)
        return self

    def doubles(self, name: str, count: int) -> Layout:
        self._align(8)
        self.blocks[name] = (len(self._b), count)
        self._b += bytes(8 * count)
        return self

    def f32s(self, values: Sequence[float]) -> Layout:
        """float32 values fixed in the template (a ColorRGBA...)."""
        self._align(4)
        self._put(struct.pack(f"<{len(values)}f", *values))
        return self

    def byte(self, value: int) -> Layout:
        """A bool or uint8 fixed in the template."""
        self._put(bytes((value,)))
        return self

    def double_seq(self, name: str, count: int, width: int = 1) -> Layout:
        """A sequence of ``count`` elements of ``width`` doubles (a Point: 3)."""
        self.u32(count)
        return self.doubles(name, count * width) if count else self

    # using
    @property
    def template(self) -> bytes:
        return bytes(self._b)

    def plan(self, spans: Sequence[tuple[str, int]]) -> np.ndarray:
        """What :func:`gather` walks to check bytes against this layout and copy doubles out:
        [size, n_fixed, (position, byte) * n_fixed, n_spans, (offset, bytes) * n_spans]; ``spans``:
        (block name, doubles wanted from its start), copied in this order."""
        fixed = [(i, self._b[i]) for a, b in self._fixed for i in range(a, b)]
        plan = [len(self._b), len(fixed), *[v for pair in fixed for v in pair], len(spans)]
        for name, count in spans:
            off, n = self.blocks[name]
            assert count <= n
            plan += [off, 8 * count]
        return np.array(plan, dtype=np.int64)


def _stamped(topic: str, type_name: str, frame_id: str) -> Layout:
    return Layout(topic, type_name).time().string(frame_id)


def odometry_layout(topic: str = ODOM.name) -> Layout:
    """nav_msgs/Odometry (/quad/odom, /quad/sim/odom_true): pose = position + orientation (7),
    twist = linear + angular (6)."""
    return (_stamped(topic, ODOM.type, WORLD_FRAME).string(BODY_FRAME)
            .doubles("pose", 7).doubles("pose_covariance", 36)
            .doubles("twist", 6).doubles("twist_covariance", 36))


def reference_layout() -> Layout:
    """trajectory_msgs/MultiDOFJointTrajectory, one point for `base_link`: transform = translation +
    rotation (7), velocity and acceleration = linear + angular (6 each), time_from_start = 0."""
    return (_stamped(REFERENCE.name, REFERENCE.type, WORLD_FRAME).strings([BODY_FRAME])
            .u32(1).u32(1).doubles("transform", 7).u32(1).doubles("velocity", 6)
            .u32(1).doubles("acceleration", 6).time())


def accel_layout(topic: str = ACCEL_CMD.name) -> Layout:
    """geometry_msgs/AccelStamped in `world`: accel = linear + angular (6)."""
    return _stamped(topic, ACCEL_CMD.type, WORLD_FRAME).doubles("accel", 6)


def vector3_layout(topic: str = DELTA_HAT.name) -> Layout:
    """geometry_msgs/Vector3Stamped in `world` (3)."""
    return _stamped(topic, DELTA_HAT.type, WORLD_FRAME).doubles("vector", 3)


def wrench_layout() -> Layout:
    """geometry_msgs/WrenchStamped in `base_link` (/quad/sim/disturbance): force + torque (6)."""
    return _stamped(DISTURBANCE.name, DISTURBANCE.type, BODY_FRAME).doubles("wrench", 6)


def imu_layout() -> Layout:
    """sensor_msgs/Imu in `base_link` (/quad/imu): orientation (4) with its covariance (9; [0] = -1:
    no orientation estimate, REP-145), angular_velocity (3) and linear_acceleration (3, the specific
    force: +g up at rest), each with a covariance (9, zeros: unknown)."""
    return (_stamped(IMU.name, IMU.type, BODY_FRAME).doubles("orientation", 4).doubles("orientation_covariance", 9)
            .doubles("angular_velocity", 3).doubles("angular_velocity_covariance", 9)
            .doubles("linear_acceleration", 3).doubles("linear_acceleration_covariance", 9))


def joint_state_layout(topic: str, names: Sequence[str], fields: Iterable[str]) -> Layout:
    """sensor_msgs/JointState with fixed names; ``fields`` (of position, velocity, effort) carry one
    value per name, the others are empty."""
    fields = set(fields)
    layout = _stamped(topic, ATTITUDE_CMD.type, "").strings(list(names))
    for field in ("position", "velocity", "effort"):
        layout.double_seq(field, len(names) if field in fields else 0)
    return layout


def clock_layout() -> Layout:
    return Layout(CLOCK.name, CLOCK.type).time()


# ---------------------------------------------------------------- outgoing messages
class Outgoing:
    """One reusable serialized message of a fixed layout.

    ``values[block]`` are float64 views into the message bytes (8-byte aligned in memory, so numba
    kernels and numpy write into them directly); :meth:`data` returns the bytes to publish."""

    def __init__(self, layout: Layout, mem: np.ndarray | None = None) -> None:
        """mem: uint8 (len(template) + 4,) at an 8-aligned address to hold the message (an
        :class:`Outbox`'s); by default its own."""
        template = layout.template
        self.layout = layout
        self._mem = np.zeros(len(template) + 4, dtype=np.uint8) if mem is None else mem  # message at +4: doubles 8-aligned
        self._mem[4:] = np.frombuffer(template, dtype=np.uint8)
        self.values = {name: self._mem[4 + off:4 + off + 8 * n].view(np.float64)
                       for name, (off, n) in layout.blocks.items()}
        self._stamp = self._mem[8:16].view(np.uint32)
        self._message = self._mem[4:]

    def set_stamp(self, ns: int) -> None:
        sec, nanosec = divmod(ns, NS_PER_S)
        self._stamp[0] = sec
        self._stamp[1] = nanosec

    def data(self) -> bytes:
        return self._message.tobytes()


def _words(nbytes: int) -> int:
    return -(-nbytes // 8)


class Outbox:
    """The outgoing messages of one node in one buffer, each at +4 of an 8-aligned slot, so that
    every double and stamp of every message is a slot of one float64 array (``words``) and one
    kernel writes all of them (fused node steps, ours): :meth:`at` / :meth:`stamp_at` give the
    indices, :func:`put_stamp` writes a stamp. ``messages[i]`` is the :class:`Outgoing` of
    ``layouts[i]`` (its ``data()`` the bytes to publish)."""

    def __init__(self, *layouts: Layout) -> None:
        sizes = [_words(len(layout.template) + 4) for layout in layouts]
        self.starts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)[:-1]  # in words
        self.words = np.zeros(sum(sizes))
        mem = self.words.view(np.uint8)
        self.messages = [Outgoing(layout, mem[8 * a:8 * a + len(layout.template) + 4])
                         for layout, a in zip(layouts, self.starts)]

    def at(self, i: int, block: str) -> int:
        """Index in ``words`` of the first double of ``block`` of message ``i``."""
        off, _ = self.messages[i].layout.blocks[block]
        return int(self.starts[i]) + (4 + off) // 8

    def stamp_at(self, i: int) -> int:
        """Index in ``words`` of message ``i``'s stamp (sec, nanosec: two uint32 in one slot)."""
        return int(self.starts[i]) + 1


@kernel
def put_stamp(words: np.ndarray, at: int, stamp: int) -> None:
    """Stamp ``stamp`` [ns] into slot ``at`` of an :class:`Outbox`'s words (as Outgoing.set_stamp)."""
    halves = words.view(np.uint32)
    halves[2 * at] = stamp // NS_PER_S
    halves[2 * at + 1] = stamp % NS_PER_S


@kernel
def put(words: np.ndarray, at: int, values: np.ndarray) -> None:
    """``values`` into the doubles of an :class:`Outbox` from slot ``at``."""
    for i in range(values.shape[0]):
        words[at + i] = values[i]


@kernel
def _fill_odometry(state: np.ndarray, pose: np.ndarray, twist: np.ndarray) -> None:
    pose[0] = state[0]
    pose[1] = state[1]
    pose[2] = state[2]
    quaternion_from_euler(state[3], state[4], state[5], pose[3:7])
    for i in range(6):
        twist[i] = state[6 + i]


@kernel
def _fill_reference(ref: np.ndarray, transform: np.ndarray, velocity: np.ndarray,
                    acceleration: np.ndarray) -> None:
    transform[0] = ref[0]
    transform[1] = ref[1]
    transform[2] = ref[2]
    quaternion_from_euler(0.0, 0.0, ref[3], transform[3:7])
    for i in range(3):
        velocity[i] = ref[4 + i]
        acceleration[i] = ref[7 + i]


class OdometryEncoder(Outgoing):
    """/quad/odom (or ``topic``) from the state (12, quad_msgs_py.state): position,
    quaternion(roll, pitch, yaw), body twist."""

    def __init__(self, topic: str = ODOM.name) -> None:
        super().__init__(odometry_layout(topic))
        self._pose, self._twist = self.values["pose"], self.values["twist"]

    def encode(self, stamp: int, state: np.ndarray) -> bytes:
        self.set_stamp(stamp)
        _fill_odometry(state, self._pose, self._twist)
        return self.data()


class ReferenceEncoder(Outgoing):
    """/quad/reference from the reference (10, quad_msgs_py.state REF_*); yaw_d as quaternion(0, 0, yaw_d)."""

    def __init__(self) -> None:
        super().__init__(reference_layout())
        v = self.values
        self._transform, self._velocity, self._acceleration = v["transform"], v["velocity"], v["acceleration"]

    def encode(self, stamp: int, ref: np.ndarray) -> bytes:
        self.set_stamp(stamp)
        _fill_reference(ref, self._transform, self._velocity, self._acceleration)
        return self.data()


class Vector3Encoder(Outgoing):
    """A 3-vector in `world`: AccelStamped.accel.linear (``accel=True``) or Vector3Stamped.vector."""

    def __init__(self, topic: str, accel: bool) -> None:
        super().__init__(accel_layout(topic) if accel else vector3_layout(topic))
        self._v = self.values["accel"][0:3] if accel else self.values["vector"]

    def encode(self, stamp: int, vector: np.ndarray) -> bytes:
        self.set_stamp(stamp)
        self._v[:] = vector
        return self.data()


class WrenchEncoder(Outgoing):
    """/quad/sim/disturbance from (force, torque) (6,) [N, N m], body frame."""

    def __init__(self) -> None:
        super().__init__(wrench_layout())
        self._v = self.values["wrench"]

    def encode(self, stamp: int, wrench: np.ndarray) -> bytes:
        self.set_stamp(stamp)
        self._v[:] = wrench
        return self.data()


class ImuEncoder(Outgoing):
    """/quad/imu from the body rates (3) [rad/s] and the specific force (3) [m/s^2], body frame."""

    def __init__(self) -> None:
        super().__init__(imu_layout())
        v = self.values
        v["orientation_covariance"][0] = -1.0
        self._rates, self._force = v["angular_velocity"], v["linear_acceleration"]

    def encode(self, stamp: int, rates: np.ndarray, specific_force: np.ndarray) -> bytes:
        self.set_stamp(stamp)
        self._rates[:] = rates
        self._force[:] = specific_force
        return self.data()


class JointStateEncoder(Outgoing):
    """A JointState with fixed names; fill ``values[field]`` (position / velocity / effort), then encode."""

    def __init__(self, topic: str, names: Sequence[str], fields: Iterable[str] = ("position",)) -> None:
        super().__init__(joint_state_layout(topic, names, fields))

    def encode(self, stamp: int) -> bytes:
        self.set_stamp(stamp)
        return self.data()


class ClockEncoder(Outgoing):
    def __init__(self) -> None:
        super().__init__(clock_layout())

    def encode(self, stamp: int) -> bytes:
        self.set_stamp(stamp)
        return self.data()


def attitude_cmd_encoder() -> JointStateEncoder:
    """/quad/attitude_cmd: position = (roll_d, pitch_d, yaw_d [rad], T [N])."""
    return JointStateEncoder(ATTITUDE_CMD.name, ATTITUDE_CMD_NAMES, ("position",))


def motor_cmd_encoder() -> JointStateEncoder:
    """/quad/motor_cmd: velocity = rotor speeds [rad/s], effort = rotor thrusts [N]."""
    return JointStateEncoder(MOTOR_CMD.name, ROTOR_NAMES, ("velocity", "effort"))


def rotor_speeds_encoder() -> JointStateEncoder:
    """/quad/rotor_speeds: velocity = the speeds the rotors turned at [rad/s]."""
    return JointStateEncoder(ROTOR_SPEEDS.name, ROTOR_NAMES, ("velocity",))


def sim_params_encoder() -> JointStateEncoder:
    """/quad/sim/params: position = (mass [kg], J_x, J_y, J_z [kg m^2]), the true values."""
    return JointStateEncoder(SIM_PARAMS.name, SIM_PARAMS_NAMES, ("position",))


def position_telemetry_encoder(theta_size: int) -> JointStateEncoder:
    """/quad/mrac/telemetry, names of :func:`position_telemetry_names`."""
    return JointStateEncoder(MRAC_TELEMETRY.name, position_telemetry_names(theta_size), ("position",))


def attitude_telemetry_encoder() -> JointStateEncoder:
    """/quad/attitude/telemetry: torque.* [N m], x_ref.* [rad, rad/s], delta_hat.* [rad/s^2]."""
    return JointStateEncoder(ATTITUDE_TELEMETRY.name, ATTITUDE_TELEMETRY_NAMES, ("position",))


def encode_sim_params(encoder: JointStateEncoder, mass: float, inertia: np.ndarray) -> None:
    """Fill a :func:`sim_params_encoder` (fields :data:`SIM_PARAMS_FIELDS`)."""
    v, f = encoder.values["position"], SIM_PARAMS_FIELDS
    v[f["mass"]] = mass
    v[f["inertia"]] = inertia


# ---------------------------------------------------------------- decoding
# A :meth:`Layout.plan` is read only through the three kernels below (decoders and quad_msgs_py.validation).
@kernel
def fixed_bytes_match(data: bytes, plan: np.ndarray) -> bool:
    """Whether ``data`` holds at least the bytes of the plan's layout and its fixed bytes (strings, counts)."""
    if len(data) < plan[0]:
        return False
    for i in range(plan[1]):
        if data[plan[2 + 2 * i]] != plan[3 + 2 * i]:
            return False
    return True


@kernel
def span_count(plan: np.ndarray) -> int:
    """How many spans of doubles the plan names."""
    return plan[2 + 2 * plan[1]]


@kernel
def span(plan: np.ndarray, j: int) -> tuple[int, int]:
    """Span ``j`` of the plan: (byte offset in the message, length in bytes)."""
    at = 3 + 2 * plan[1] + 2 * j
    return plan[at], plan[at + 1]


@kernel
def gather(data: bytes, plan: np.ndarray, scratch: np.ndarray) -> bool:
    """Check ``data`` against the plan's layout (:func:`fixed_bytes_match`) and copy its spans of
    doubles into ``scratch`` (uint8, 8-byte aligned), in order."""
    if not fixed_bytes_match(data, plan):
        return False
    n = 0
    for j in range(span_count(plan)):
        off, length = span(plan, j)
        for i in range(length):
            scratch[n + i] = data[off + i]
        n += length
    return True


@kernel
def _decode_doubles(data: bytes, plan: np.ndarray, scratch: np.ndarray, out: np.ndarray) -> bool:
    if not gather(data, plan, scratch):
        return False
    f = scratch.view(np.float64)
    for i in range(out.shape[0]):
        out[i] = f[i]
    return True


@kernel
def _decode_odometry(data: bytes, plan: np.ndarray, scratch: np.ndarray, state: np.ndarray) -> bool:
    """pose (7) then twist (6) -> state (12), Euler angles from the quaternion."""
    if not gather(data, plan, scratch):
        return False
    f = scratch.view(np.float64)
    state[0] = f[0]
    state[1] = f[1]
    state[2] = f[2]
    euler_from_quaternion(f[3], f[4], f[5], f[6], state[3:6])
    for i in range(6):
        state[6 + i] = f[7 + i]
    return True


@kernel
def _decode_reference(data: bytes, plan: np.ndarray, scratch: np.ndarray, ref: np.ndarray) -> bool:
    """transform (7), velocity.linear (3), acceleration.linear (3) -> reference (10), yaw_d from the
    quaternion."""
    if not gather(data, plan, scratch):
        return False
    f = scratch.view(np.float64)
    ref[0] = f[0]
    ref[1] = f[1]
    ref[2] = f[2]
    euler = f[13:16]  # scratch beyond the copied blocks
    euler_from_quaternion(f[3], f[4], f[5], f[6], euler)
    ref[3] = euler[2]
    for i in range(6):
        ref[4 + i] = f[7 + i]
    return True


class Decoder:
    """Reads some double blocks of one fixed layout from serialized bytes, checking the layout's
    fixed bytes (strings, counts) first; one numba call per message."""

    def __init__(self, layout: Layout, spans: Sequence[tuple[str, int]]) -> None:
        """spans: (block name, doubles wanted from its start), copied in this order."""
        self.layout = layout
        self.plan = layout.plan(spans)
        self.scratch = np.zeros(8 * (sum(c for _, c in spans) + 3), dtype=np.uint8)

    def failed(self) -> ValueError:
        return ValueError(f"{self.layout.topic}: bytes are not the {self.layout.type_name} layout of "
                          f"quad_msgs_py.codecs (frame ids, names or sizes differ)")


_ODOM = Decoder(odometry_layout(), [("pose", 7), ("twist", 6)])
_REFERENCE = Decoder(reference_layout(), [("transform", 7), ("velocity", 3), ("acceleration", 3)])
_ACCEL = Decoder(accel_layout(), [("accel", 3)])
_VECTOR3 = Decoder(vector3_layout(), [("vector", 3)])
_ATTITUDE_CMD = Decoder(joint_state_layout(ATTITUDE_CMD.name, ATTITUDE_CMD_NAMES, ("position",)), [("position", 4)])
_MOTOR_LAYOUT = joint_state_layout(MOTOR_CMD.name, ROTOR_NAMES, ("velocity", "effort"))
_MOTOR_SPEEDS = Decoder(_MOTOR_LAYOUT, [("velocity", 4)])
_MOTOR_THRUSTS = Decoder(_MOTOR_LAYOUT, [("effort", 4)])
_IMU_FORCE = Decoder(imu_layout(), [("linear_acceleration", 3)])
_ROTOR_SPEEDS = Decoder(joint_state_layout(ROTOR_SPEEDS.name, ROTOR_NAMES, ("velocity",)), [("velocity", 4)])
_SIM_PARAMS = Decoder(joint_state_layout(SIM_PARAMS.name, SIM_PARAMS_NAMES, ("position",)), [("position", 4)])


# The decoders of the control nodes' inputs as kernels, which fused node steps (quad_mrac.fused_steps)
# call too: False if the bytes are not the layout.
_ODOM_PLAN, _REFERENCE_PLAN, _ACCEL_PLAN = _ODOM.plan, _REFERENCE.plan, _ACCEL.plan
_ATTITUDE_CMD_PLAN = _ATTITUDE_CMD.plan
_IMU_FORCE_PLAN, _ROTOR_SPEEDS_PLAN = _IMU_FORCE.plan, _ROTOR_SPEEDS.plan


@kernel
def _scratch(doubles: int) -> np.ndarray:
    """An 8-aligned uint8 scratch for :func:`gather` of ``doubles`` doubles (+3 for Euler angles)."""
    return np.empty(doubles + 3).view(np.uint8)


@kernel
def odometry_into(data: bytes, state: np.ndarray) -> bool:
    """/quad/odom bytes -> state (:func:`decode_odometry`)."""
    return _decode_odometry(data, _ODOM_PLAN, _scratch(13), state)


@kernel
def reference_into(data: bytes, ref: np.ndarray) -> bool:
    """/quad/reference bytes -> reference (:func:`decode_reference`)."""
    return _decode_reference(data, _REFERENCE_PLAN, _scratch(13), ref)


@kernel
def accel_into(data: bytes, linear: np.ndarray) -> bool:
    """AccelStamped bytes -> accel.linear (:func:`decode_accel`)."""
    return _decode_doubles(data, _ACCEL_PLAN, _scratch(3), linear)


@kernel
def attitude_cmd_into(data: bytes, command: np.ndarray) -> bool:
    """/quad/attitude_cmd bytes -> command (:func:`decode_attitude_cmd`)."""
    return _decode_doubles(data, _ATTITUDE_CMD_PLAN, _scratch(4), command)


@kernel
def imu_into(data: bytes, specific_force: np.ndarray) -> bool:
    """/quad/imu bytes -> linear_acceleration (3,): the specific force, body [m/s^2]."""
    return _decode_doubles(data, _IMU_FORCE_PLAN, _scratch(3), specific_force)


@kernel
def rotor_speeds_into(data: bytes, speeds: np.ndarray) -> bool:
    """/quad/rotor_speeds bytes -> velocity (4,) [rad/s]."""
    return _decode_doubles(data, _ROTOR_SPEEDS_PLAN, _scratch(4), speeds)


def failed(topic: str) -> ValueError:
    """The error of a decoder of ``topic``'s layout (a fused step's failed input)."""
    decoders = (_ODOM, _REFERENCE, _ACCEL, _ATTITUDE_CMD, _IMU_FORCE, _ROTOR_SPEEDS)
    return next(d for d in decoders if d.layout.topic == topic).failed()


def _doubles(decoder: Decoder, data: bytes, out: np.ndarray) -> None:
    if not _decode_doubles(data, decoder.plan, decoder.scratch, out):
        raise decoder.failed()


def decode_odometry(data: bytes, state: np.ndarray) -> None:
    """/quad/odom bytes -> state (12,); Euler angles from the quaternion (frames.euler_from_quaternion)."""
    if not odometry_into(data, state):
        raise _ODOM.failed()


def decode_reference(data: bytes, ref: np.ndarray) -> None:
    """/quad/reference bytes -> reference (10,); yaw_d from the quaternion."""
    if not reference_into(data, ref):
        raise _REFERENCE.failed()


def decode_accel(data: bytes, linear: np.ndarray) -> None:
    """AccelStamped bytes (/quad/accel_cmd, /quad/accel_true) -> accel.linear (3,)."""
    if not accel_into(data, linear):
        raise _ACCEL.failed()


def decode_vector3(data: bytes, vector: np.ndarray) -> None:
    """Vector3Stamped bytes (/quad/mrac/delta_hat) -> vector (3,)."""
    _doubles(_VECTOR3, data, vector)


def decode_attitude_cmd(data: bytes, command: np.ndarray) -> None:
    """/quad/attitude_cmd bytes -> (roll_d, pitch_d, yaw_d, T)."""
    if not attitude_cmd_into(data, command):
        raise _ATTITUDE_CMD.failed()


def decode_motor_cmd(data: bytes, speeds: np.ndarray, thrusts: np.ndarray | None = None) -> None:
    """/quad/motor_cmd bytes -> rotor speeds [rad/s] (and thrusts [N])."""
    _doubles(_MOTOR_SPEEDS, data, speeds)
    if thrusts is not None:
        _doubles(_MOTOR_THRUSTS, data, thrusts)


def decode_sim_params(data: bytes) -> tuple[float, np.ndarray]:
    """/quad/sim/params bytes -> (mass [kg], inertia (3,) [kg m^2])."""
    out = np.empty(len(SIM_PARAMS_NAMES))
    _doubles(_SIM_PARAMS, data, out)
    return float(out[SIM_PARAMS_FIELDS["mass"]][0]), out[SIM_PARAMS_FIELDS["inertia"]].copy()


def read_u32(data: bytes, off: int) -> tuple[int, int]:
    """The CDR uint32 at byte ``off`` of a message (aligned first) and the offset after it."""
    off += -(off - 4) % 4
    (n,) = _U32.unpack_from(data, off)
    return n, off + 4


def read_string(data: bytes, off: int) -> tuple[str, int]:
    """The CDR string at byte ``off`` of a message and the offset after it; ValueError if its length
    does not fit the bytes."""
    n, off = read_u32(data, off)
    if n < 1 or off + n > len(data):
        raise ValueError(f"a string of {n} bytes at byte {off} of {len(data)}")
    return bytes(data[off:off + n - 1]).decode(errors="replace"), off + n


def decode_joint_state(data: bytes) -> tuple[list[str], dict[str, np.ndarray]]:
    """Any serialized JointState -> (names, {position, velocity, effort: arrays}) (telemetry readers)."""
    _, off = read_string(data, 4 + _STAMP.size)  # frame_id
    count, off = read_u32(data, off)
    names = []
    for _ in range(count):
        name, off = read_string(data, off)
        names.append(name)
    arrays = {}
    for field in ("position", "velocity", "effort"):
        n, off = read_u32(data, off)
        if n:
            off += -(off - 4) % 8
        arrays[field] = np.frombuffer(data, dtype="<f8", count=n, offset=off).copy()
        off += 8 * n
    return names, arrays


# ---------------------------------------------------------------- many messages at once (bags)
@kernel
def _euler_rows(quaternions: np.ndarray, out: np.ndarray) -> None:
    for i in range(quaternions.shape[0]):
        q = quaternions[i]
        euler_from_quaternion(q[0], q[1], q[2], q[3], out[i])


def stamp_rows(rows: np.ndarray) -> np.ndarray:
    """Stamps [ns] of serialized messages stacked as rows (n, size) of uint8 (a bag's topic)."""
    if not len(rows):
        return np.zeros(0, np.int64)
    sec = np.ascontiguousarray(rows[:, 4:8]).view("<i4")[:, 0].astype(np.int64)
    nanosec = np.ascontiguousarray(rows[:, 8:12]).view("<u4")[:, 0].astype(np.int64)
    return sec * NS_PER_S + nanosec


def block_rows(layout: Layout, rows: np.ndarray, name: str) -> np.ndarray:
    """One block of doubles of every row (n, size) of one layout: (n, count) float64. The first row
    is checked against the layout."""
    if len(rows) and not gather(bytes(rows[0]), layout.plan([]), np.zeros(8, np.uint8)):
        raise Decoder(layout, []).failed()
    off, count = layout.blocks[name]
    if not len(rows):
        return np.zeros((0, count))
    return np.ascontiguousarray(rows[:, off:off + 8 * count]).view("<f8").astype(np.float64)


def odometry_rows(rows: np.ndarray, topic: str = ODOM.name) -> np.ndarray:
    """/quad/odom (or ``topic``) rows -> states (n, 12), exactly as :func:`decode_odometry` decodes each."""
    layout = odometry_layout(topic)
    pose = block_rows(layout, rows, "pose")
    states = np.empty((len(rows), 12))
    states[:, 0:3] = pose[:, 0:3]
    _euler_rows(np.ascontiguousarray(pose[:, 3:7]), states[:, 3:6])
    states[:, 6:12] = block_rows(layout, rows, "twist")
    return states


def reference_rows(rows: np.ndarray) -> np.ndarray:
    """/quad/reference rows -> references (n, 10), exactly as :func:`decode_reference` decodes each."""
    layout = _REFERENCE.layout
    transform = block_rows(layout, rows, "transform")
    euler = np.empty((len(rows), 3))
    _euler_rows(np.ascontiguousarray(transform[:, 3:7]), euler)
    refs = np.empty((len(rows), 10))
    refs[:, 0:3] = transform[:, 0:3]
    refs[:, 3] = euler[:, 2]
    refs[:, 4:7] = block_rows(layout, rows, "velocity")[:, 0:3]
    refs[:, 7:10] = block_rows(layout, rows, "acceleration")[:, 0:3]
    return refs


def wrench_rows(rows: np.ndarray) -> np.ndarray:
    """/quad/sim/disturbance rows -> (force, torque) (n, 6)."""
    return block_rows(wrench_layout(), rows, "wrench")


def joint_state_rows(rows: np.ndarray, topic: str, names: Sequence[str], field: str,
                     fields: Iterable[str] = ("position",)) -> np.ndarray:
    """Rows of one JointState layout (``names``; ``fields`` filled) -> values of ``field`` (n, len(names))."""
    return block_rows(joint_state_layout(topic, names, fields), rows, field)


def vector_rows(rows: np.ndarray, accel: bool) -> np.ndarray:
    """AccelStamped (accel.linear) or Vector3Stamped rows -> (n, 3)."""
    if accel:
        return block_rows(_ACCEL.layout, rows, "accel")[:, 0:3]
    return block_rows(_VECTOR3.layout, rows, "vector")


# ---------------------------------------------------------------- /diagnostics (message objects: not per tick)
DiagnosticArray = message_class("diagnostic_msgs/msg/DiagnosticArray")
DiagnosticStatus = message_class("diagnostic_msgs/msg/DiagnosticStatus")
KeyValue = message_class("diagnostic_msgs/msg/KeyValue")

OK, WARN, ERROR = b"\x00", b"\x01", b"\x02"  # diagnostic_msgs/DiagnosticStatus levels


def new_status(name: str, message: str, values: Mapping[str, Any], level: bytes = OK) -> Any:
    """A DiagnosticStatus with key-values (floats as repr, so they read back exactly)."""
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = name
    status.message = message
    status.level = level
    status.values = [KeyValue(key=k, value=repr(v) if isinstance(v, float) else str(v)) for k, v in values.items()]
    return status


def status_values(status: Any) -> dict[str, str]:
    """DiagnosticStatus -> {key: value} (strings, as on the wire)."""
    return {kv.key: kv.value for kv in status.values}


def encode_run_status(run: RunStatus, stamp: int, nodes: Iterable[Any] = ()) -> Any:
    """DiagnosticArray: the run status named ``simulator`` (key-values of
    quad_msgs_py.run_status.status_values), then the per-node statuses ``nodes`` (DiagnosticStatus)."""
    level = ERROR if run.status in (run_status.DIVERGED, run_status.CRASHED, run_status.ABORTED) else OK
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, NS_PER_S)
    msg.status = [new_status(run_status.STATUS_NAME, run.status, run_status.status_values(run), level)] + list(nodes)
    return msg


def decode_run_status(msg: Any) -> RunStatus | None:
    """The simulator's status in a /diagnostics DiagnosticArray, or None if it holds none."""
    for status in msg.status:
        if status.name == run_status.STATUS_NAME:
            return run_status.parse_status(status_values(status))
    return None


def warm_up() -> None:
    """Run every encoder and decoder once, so the numba kernels they call are loaded before the
    lockstep starts (the first call of a kernel in a process costs milliseconds)."""
    state, ref, v3 = np.zeros(12), np.zeros(10), np.zeros(3)
    decode_odometry(OdometryEncoder().encode(0, state), state)
    decode_reference(ReferenceEncoder().encode(0, ref), ref)
    decode_accel(Vector3Encoder(ACCEL_CMD.name, accel=True).encode(0, v3), v3)
    decode_attitude_cmd(attitude_cmd_encoder().encode(0), np.zeros(4))
    decode_motor_cmd(motor_cmd_encoder().encode(0), np.zeros(4), np.zeros(4))


# ---------------------------------------------------------------- path markers (quad_msgs_py.markers)
PATH_MARKER_NS = "path"
PATH_MARKER_STYLE = (("flown", (0.12, 0.47, 0.71)), ("reference", (0.3, 0.3, 0.3)))  # by id: (text, rgb)
PATH_LINE_WIDTH = 0.01  # [m]
MARKER_LINE_STRIP, MARKER_ADD = 4, 0  # visualization_msgs/Marker constants


def encode_path_markers(stamp: int, flown: np.ndarray, reference: np.ndarray) -> bytes:
    """The CDR of a visualization_msgs/MarkerArray of two LINE_STRIPs in the world frame stamped
    ``stamp``: id 0 the flown path, id 1 the reference (rows of X, Y, Z [m]); each replaces the
    previous one of its id. Written with :class:`Layout` (an rclpy message of 6,000 points costs
    about 0.1 s to build and serialize; this a fraction of a millisecond)."""
    sec, nanosec = divmod(stamp, NS_PER_S)
    layout = Layout(PATH_MARKERS.name, PATH_MARKERS.type).u32(2)
    for marker_id, (points, (text, rgb)) in enumerate(zip((flown, reference), PATH_MARKER_STYLE)):
        (layout.u32(sec).u32(nanosec).string(WORLD_FRAME)  # header
         .string(PATH_MARKER_NS).u32(marker_id).u32(MARKER_LINE_STRIP).u32(MARKER_ADD)
         .doubles(f"pose{marker_id}", 7).doubles(f"scale{marker_id}", 3).f32s((*rgb, 1.0))
         .u32(0).u32(0).byte(0)  # lifetime 0 (forever), frame_locked false
         .double_seq(f"points{marker_id}", len(points), 3).u32(0)  # points, colors (none)
         .string("").u32(0).u32(0).string("").string("").u32(0)  # texture_resource, texture (header, format, data)
         .u32(0).string(text).string("")  # uv_coordinates, text, mesh_resource
         .string("").u32(0).byte(0))  # mesh_file (filename, data), mesh_use_embedded_materials
    data = bytearray(layout.template)
    data += bytes(-len(data) % 4)  # as DDS sends it (padded to 4 bytes): the same bytes in both layouts
    view = memoryview(data)
    for marker_id, points in enumerate((flown, reference)):
        at, _ = layout.blocks[f"pose{marker_id}"]
        view[at + 48:at + 56] = struct.pack("<d", 1.0)  # orientation.w
        at, _ = layout.blocks[f"scale{marker_id}"]
        view[at:at + 8] = struct.pack("<d", PATH_LINE_WIDTH)  # scale.x: the line width
        if len(points):
            at, count = layout.blocks[f"points{marker_id}"]
            view[at:at + 8 * count] = np.ascontiguousarray(points, dtype="<f8").tobytes()
    return bytes(data)


class _Cdr:
    """A little-endian CDR (XCDR1) writer with zeroed padding: the same message gives the same bytes
    every time (rclpy's serialize_message leaves padding and slack bytes uninitialised)."""

    def __init__(self) -> None:
        self.out = bytearray(b"\x00\x01\x00\x00")

    def align(self, n: int) -> None:
        self.out += bytes(-(len(self.out) - 4) % n)

    def put(self, fmt: str, *values: Any) -> None:
        self.align(struct.calcsize(fmt[-1]))
        self.out += struct.pack("<" + fmt, *values)

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.put("I", len(data))
        self.out += data

    def sequence(self, fmt: str, values: Sequence[Any]) -> None:
        self.put("I", len(values))
        if values:
            self.put(f"{len(values)}{fmt}", *values)


# rcl_interfaces/msg/ParameterType: the ParameterValue field each type fills
PARAMETER_BOOL, PARAMETER_INTEGER, PARAMETER_DOUBLE, PARAMETER_STRING = 1, 2, 3, 4
PARAMETER_BYTE_ARRAY, PARAMETER_BOOL_ARRAY, PARAMETER_INTEGER_ARRAY = 5, 6, 7
PARAMETER_DOUBLE_ARRAY, PARAMETER_STRING_ARRAY = 8, 9
PARAMETER_VALUE_FIELDS = {PARAMETER_BOOL: "bool_value", PARAMETER_INTEGER: "integer_value",
                          PARAMETER_DOUBLE: "double_value", PARAMETER_STRING: "string_value",
                          PARAMETER_BYTE_ARRAY: "byte_array_value", PARAMETER_BOOL_ARRAY: "bool_array_value",
                          PARAMETER_INTEGER_ARRAY: "integer_array_value",
                          PARAMETER_DOUBLE_ARRAY: "double_array_value", PARAMETER_STRING_ARRAY: "string_array_value"}


def parameter_value(value: Any) -> Any:
    """The Python value of a decoded rcl_interfaces/msg/ParameterValue (lists for arrays)."""
    got = getattr(value, PARAMETER_VALUE_FIELDS[value.type])
    return got if isinstance(got, (bool, int, float, str)) else list(got)


def _parameter_value(cdr: _Cdr, kind: int, value: Any) -> None:
    """rcl_interfaces/msg/ParameterValue: the type and the one field it names (the others empty)."""
    cdr.put("B", kind)
    cdr.put("?", bool(value) if kind == PARAMETER_BOOL else False)
    cdr.put("q", int(value) if kind == PARAMETER_INTEGER else 0)
    cdr.put("d", float(value) if kind == PARAMETER_DOUBLE else 0.0)
    cdr.string(str(value) if kind == PARAMETER_STRING else "")
    cdr.sequence("B", list(value) if kind == PARAMETER_BYTE_ARRAY else [])
    cdr.sequence("?", [bool(v) for v in value] if kind == PARAMETER_BOOL_ARRAY else [])
    cdr.sequence("q", [int(v) for v in value] if kind == PARAMETER_INTEGER_ARRAY else [])
    cdr.sequence("d", [float(v) for v in value] if kind == PARAMETER_DOUBLE_ARRAY else [])
    strings = [str(v) for v in value] if kind == PARAMETER_STRING_ARRAY else []
    cdr.put("I", len(strings))
    for text in strings:
        cdr.string(text)


Parameters = Sequence[tuple[str, int, Any]]  # (name, rcl_interfaces ParameterType, value)


def encode_parameter_event(stamp: int, node: str, new: Parameters = (), changed: Parameters = ()) -> bytes:
    """rcl_interfaces/msg/ParameterEvent stamped ``stamp`` [ns] of ``node`` (its full name)."""
    cdr = _Cdr()
    cdr.put("iI", *divmod(stamp, NS_PER_S))
    cdr.string(node)
    for parameters in (new, changed, ()):  # deleted_parameters: none (a node's parameters stay declared)
        cdr.put("I", len(parameters))
        for name, kind, value in parameters:
            cdr.string(name)
            _parameter_value(cdr, kind, value)
    return bytes(cdr.out)
