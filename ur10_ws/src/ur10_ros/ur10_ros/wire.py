"""The loop's messages as CDR bytes, encoded and decoded with struct from their fixed layout.

The loop nodes publish ``joint_states``, the commands, the desired pose and twist and the
controller's state as serialized bytes and take them with ``raw=True``: converting a Python
message to and from CDR costs more than the control law, while packing a known layout costs a
few microseconds. This module is that layout and nothing else (no ROS import), for
sensor_msgs/JointState, std_msgs/Float64MultiArray, std_msgs/Header,
geometry_msgs/PoseStamped, geometry_msgs/TwistStamped and ur10_msgs/ControllerState.

Format: a 4-byte encapsulation header (``00 01 00 00``: plain CDR, little endian; ``00 00``
big endian is decoded too), then the fields in declaration order, each primitive aligned to
its own size counted from the end of the header; a string is a uint32 length including its
terminating NUL, the bytes, the NUL; a sequence is a uint32 count, then its elements. This is
what Fast DDS writes and reads (an empty sequence of doubles is not padded to 8). Stamps are
integer nanoseconds since the epoch of their clock (``sec * 10**9 + nanosec``).

Decoding checks every length against the buffer and raises :class:`WireFormatError` naming
the field, so a truncated or garbled message is refused and never read as numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import struct

import numpy as np
from numpy.typing import NDArray

from ur10_kinematics.errors import InvalidInputError
from ur10_kinematics.names import tf_prefix_of_joint_names

ENCAPSULATION_LE = b'\x00\x01\x00\x00'
"""CDR encapsulation header of a little-endian plain-CDR payload (what rclpy publishes)."""

_NS = 1_000_000_000
_I32_MIN, _I32_MAX = -(2 ** 31), 2 ** 31 - 1


class WireFormatError(InvalidInputError):
    """Serialized bytes do not hold a valid message of the expected type."""


def stamp_to_ns(sec: int, nanosec: int) -> int:
    """Return a builtin_interfaces/Time (sec, nanosec) as integer nanoseconds."""
    return int(sec) * _NS + int(nanosec)


def peek_stamp(data: bytes | bytearray | memoryview) -> int:
    """Return the header stamp (ns) of a serialized stamped message without decoding it.

    Every message with a std_msgs/Header first (JointState, PoseStamped, ...) starts with it.
    Returns 0 when the bytes are too short to hold one or are no CDR (the full decode then
    says why).
    """
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return 0
    sec, nanosec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return int(sec) * _NS + int(nanosec)


def _split_stamp(stamp_ns: int) -> tuple[int, int]:
    sec, nanosec = divmod(int(stamp_ns), _NS)
    if not _I32_MIN <= sec <= _I32_MAX:
        raise WireFormatError(f'stamp {stamp_ns} ns does not fit builtin_interfaces/Time')
    return sec, nanosec


class _Writer:
    """Appends aligned little-endian CDR primitives to a buffer (offsets after the header)."""

    __slots__ = ('buf',)

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION_LE)

    def align(self, size: int) -> None:
        pad = -(len(self.buf) - 4) % size
        if pad:
            self.buf += b'\x00' * pad

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf += struct.pack('<I', value)

    def stamp(self, stamp_ns: int) -> None:
        self.align(4)
        self.buf += struct.pack('<iI', *_split_stamp(stamp_ns))

    def string(self, text: str) -> None:
        data = text.encode('utf-8')
        if b'\x00' in data:
            raise WireFormatError(f'string {text!r} contains a NUL character')
        self.u32(len(data) + 1)
        self.buf += data + b'\x00'

    def doubles(self, values: Sequence[float] | NDArray[np.float64]) -> None:
        """A fixed-size array of doubles (no count)."""
        arr = np.asarray(values, dtype='<f8')
        if arr.size:
            self.align(8)
            self.buf += arr.tobytes()

    def double_sequence(self, values: Sequence[float] | NDArray[np.float64]) -> None:
        arr = np.asarray(values, dtype='<f8').ravel()
        self.u32(arr.size)
        self.doubles(arr)


class _Reader:
    """Reads aligned CDR primitives from a buffer, checking every length."""

    __slots__ = ('data', 'pos', 'end', 'what', 'order')

    def __init__(self, data: bytes | bytearray | memoryview, what: str) -> None:
        self.data = bytes(data)
        self.what = what
        if len(self.data) < 4:
            raise WireFormatError(f'{what}: {len(self.data)} bytes, shorter than the CDR header')
        kind = self.data[1]
        if self.data[0] != 0 or kind not in (0, 1):
            raise WireFormatError(f'{what}: unsupported CDR encapsulation '
                                  f'{self.data[:2].hex()} (expected 0000 or 0001)')
        self.order = '<' if kind == 1 else '>'
        self.pos = 4
        self.end = len(self.data)

    def _need(self, size: int, field: str) -> None:
        if self.pos + size > self.end:
            raise WireFormatError(f'{self.what}: truncated in {field} (needs {size} bytes at '
                                  f'offset {self.pos - 4}, message has {self.end - 4})')

    def align(self, size: int) -> None:
        self.pos += -(self.pos - 4) % size

    def u32(self, field: str) -> int:
        self.align(4)
        self._need(4, field)
        (value,) = struct.unpack_from(self.order + 'I', self.data, self.pos)
        self.pos += 4
        return int(value)

    def stamp(self, field: str) -> int:
        self.align(4)
        self._need(8, field)
        sec, nanosec = struct.unpack_from(self.order + 'iI', self.data, self.pos)
        self.pos += 8
        if nanosec >= _NS:
            raise WireFormatError(f'{self.what}: {field} nanosec {nanosec} >= 10^9')
        return stamp_to_ns(sec, nanosec)

    def string(self, field: str) -> str:
        size = self.u32(field)
        if size == 0:  # some writers send an empty string without its NUL
            return ''
        self._need(size, field)
        raw = self.data[self.pos:self.pos + size]
        self.pos += size
        if raw[-1] != 0:
            raise WireFormatError(f'{self.what}: {field} is not NUL-terminated')
        try:
            return raw[:-1].decode('utf-8')
        except UnicodeDecodeError as err:
            raise WireFormatError(f'{self.what}: {field} is not UTF-8: {err}') from err

    def doubles(self, count: int, field: str) -> NDArray[np.float64]:
        if count == 0:
            return np.zeros(0)
        self.align(8)
        self._need(8 * count, field)
        arr = np.frombuffer(self.data, dtype=self.order + 'f8', count=count, offset=self.pos)
        self.pos += 8 * count
        return arr.astype(np.float64)

    def double_sequence(self, field: str) -> NDArray[np.float64]:
        return self.doubles(self.u32(field + ' count'), field)

    def boolean(self, field: str) -> bool:
        self._need(1, field)
        value = self.data[self.pos]
        self.pos += 1
        if value > 1:
            raise WireFormatError(f'{self.what}: {field} is {value}, not a bool (0 or 1)')
        return bool(value)


# --- sensor_msgs/JointState -------------------------------------------------------------------

@dataclass(frozen=True)
class JointStateData:
    """The fields of a sensor_msgs/JointState.

    Attributes:
        stamp_ns: header stamp, ns.
        frame_id: header frame.
        name: joint names, in message order.
        position: rad (revolute joints), message order.
        velocity: rad/s, message order (may be empty).
        effort: N m, message order (may be empty).
    """

    stamp_ns: int
    frame_id: str
    name: tuple[str, ...]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    effort: NDArray[np.float64]


def encode_joint_state(stamp_ns: int, name: Sequence[str],
                       position: Sequence[float] | NDArray[np.float64],
                       velocity: Sequence[float] | NDArray[np.float64] = (),
                       effort: Sequence[float] | NDArray[np.float64] = (),
                       frame_id: str = '') -> bytes:
    """Return the CDR bytes of a sensor_msgs/JointState.

    Args:
        stamp_ns: header stamp, ns.
        name: joint names.
        position: rad, one per name (or empty).
        velocity: rad/s (or empty).
        effort: N m (or empty).
        frame_id: header frame.

    Example:
        ``decode_joint_state(encode_joint_state(1_500_000_000, ['j'], [0.5])).position``
        is ``array([0.5])``.
    """
    w = _Writer()
    w.stamp(stamp_ns)
    w.string(frame_id)
    w.u32(len(name))
    for n in name:
        w.string(n)
    w.double_sequence(position)
    w.double_sequence(velocity)
    w.double_sequence(effort)
    return bytes(w.buf)


def decode_joint_state(data: bytes | bytearray | memoryview) -> JointStateData:
    """Return the fields of a serialized sensor_msgs/JointState.

    Raises:
        WireFormatError: truncated, unsupported encapsulation, non-UTF-8 names, or array
            lengths that do not fit the buffer.
    """
    r = _Reader(data, 'joint_states')
    stamp = r.stamp('header.stamp')
    frame = r.string('header.frame_id')
    count = r.u32('name count')
    if count > (r.end - r.pos) // 4:
        raise WireFormatError(f'joint_states: name claims {count} strings, more than the '
                              'message holds')
    names = tuple(r.string(f'name[{i}]') for i in range(count))
    position = r.double_sequence('position')
    velocity = r.double_sequence('velocity')
    effort = r.double_sequence('effort')
    return JointStateData(stamp, frame, names, position, velocity, effort)


class JointStateEncoder:
    """Encodes the joint states of one arm (fixed names and frame) in a few microseconds.

    The bytes from the frame to the position count never change, so they are built once;
    each message packs only the stamp, the positions and the velocities (effort is empty).
    """

    def __init__(self, name: Sequence[str], frame_id: str = '') -> None:
        """Create an encoder for joint states with these names (at least one) and frame.

        Raises:
            WireFormatError: no names.
        """
        if not name:
            raise WireFormatError('JointStateEncoder needs at least one joint name')
        template = encode_joint_state(0, name, np.zeros(len(name)), np.zeros(len(name)),
                                      (), frame_id)
        self.name = tuple(name)
        n = len(self.name)
        # Layout: header + stamp (8) | middle | position doubles | velocity count, pad,
        # doubles | effort count 0.
        tail = 8 * n + 4 + 4 + 8 * n
        tail_start = len(template) - 4 - tail
        self._middle = template[12:tail_start]
        vel_count_at = tail_start + 8 * n
        self._gap = template[vel_count_at:vel_count_at + 8]  # count + padding to 8
        self._n = n
        self._pack = struct.Struct(f'<iI{len(self._middle)}s{n}d8s{n}dI')

    def encode(self, stamp_ns: int, position: Sequence[float] | NDArray[np.float64],
               velocity: Sequence[float] | NDArray[np.float64]) -> bytes:
        """Return the CDR bytes of the joint state at ``stamp_ns`` (ns) with these values.

        Args:
            stamp_ns: ns.
            position: rad, one per name.
            velocity: rad/s, one per name.
        """
        sec, nanosec = _split_stamp(stamp_ns)
        return ENCAPSULATION_LE + self._pack.pack(sec, nanosec, self._middle, *position,
                                                  self._gap, *velocity, 0)


class JointStateDecoder:
    """Decodes joint states into arrays in a fixed joint order, mapping by name.

    The mapping from message order to ``joint_names`` order is computed from the names and
    kept while a message's bytes from the frame to the position count are the same as the
    previous one's (a driver's names do not change from message to message), so a message
    of the known layout costs two ``unpack_from`` calls.
    """

    def __init__(self, joint_names: Sequence[str]) -> None:
        """Create a decoder that returns positions and velocities in ``joint_names`` order."""
        self.joint_names = tuple(joint_names)
        self._prefix = b''
        self._pick: Callable[[tuple[float, ...]], tuple[float, ...]] | None = None
        self._count = 0
        self._pos_at = 0
        self._values = struct.Struct('<0d')
        self._frame_id = ''

    def decode(self, data: bytes | bytearray | memoryview
               ) -> tuple[int, NDArray[np.float64], NDArray[np.float64] | None, str]:
        """Return ``(stamp_ns, q, q_dot, frame_id)``: ns, rad and rad/s in joint_names order.

        q_dot is None when the message has no velocities.

        Raises:
            WireFormatError: the bytes are not a valid JointState.
            InvalidInputError: a joint is missing or named twice, arrays of inconsistent
                lengths, or NaN / inf in a position or velocity.
        """
        raw = bytes(data)
        at = self._pos_at
        n = self._count
        if (self._pick is not None and len(raw) >= at + 8 * n + 4
                and raw[:2] == b'\x00\x01' and raw[12:at] == self._prefix):
            stamp = stamp_to_ns(*struct.unpack_from('<iI', raw, 4))
            position = self._values.unpack_from(raw, at)
            at += 8 * n
            (vcount,) = struct.unpack_from('<I', raw, at)
            velocity: tuple[float, ...] | None = None
            if vcount == n:
                at += 8  # the count and the padding to 8
                if len(raw) < at + 8 * n:
                    raise WireFormatError('joint_states: truncated in velocity')
                velocity = self._values.unpack_from(raw, at)
                at += 8 * n
            elif vcount != 0:
                raise InvalidInputError(f'joint_states has {n} names but {vcount} velocities')
            else:
                at += 4
            # The effort sequence (not used) must be there and fit.
            if len(raw) < at + 4:
                raise WireFormatError('joint_states: truncated in effort count')
            (ecount,) = struct.unpack_from('<I', raw, at)
            if ecount and len(raw) < at + 4 + (-at % 8) + 8 * ecount:
                raise WireFormatError('joint_states: truncated in effort')
            return self._finish(stamp, position, velocity, self._frame_id)
        msg = decode_joint_state(raw)
        self._learn(raw, msg)
        vel = tuple(msg.velocity.tolist()) if len(msg.velocity) else None
        return self._finish(msg.stamp_ns, tuple(msg.position.tolist()), vel, msg.frame_id)

    def _learn(self, raw: bytes, msg: JointStateData) -> None:
        """Compute the name mapping of this message and remember its layout."""
        self._pick = None
        names = list(msg.name)
        if len(msg.position) != len(names):
            raise InvalidInputError(
                f'joint_states has {len(names)} names but {len(msg.position)} positions')
        index: dict[str, int] = {}
        for i, n in enumerate(names):
            if n in index:
                raise InvalidInputError(f'joint_states names joint {n!r} twice')
            index[n] = i
        missing = [n for n in self.joint_names if n not in index]
        if missing:
            raise InvalidInputError(f'joint_states lacks joint(s) {missing} (got {names})'
                                    + prefix_hint(self.joint_names, names))
        if msg.velocity.size not in (0, len(names)):
            raise InvalidInputError(
                f'joint_states has {len(names)} names but {msg.velocity.size} velocities')
        order = [index[n] for n in self.joint_names]
        self._pick = lambda values: tuple(values[i] for i in order)
        self._count = len(names)
        self._values = struct.Struct(f'<{len(names)}d')
        # The position doubles start after the position count, aligned to 8.
        r = _Reader(raw, 'joint_states')
        r.stamp('header.stamp')
        r.string('header.frame_id')
        for i in range(r.u32('name count')):
            r.string(f'name[{i}]')
        r.u32('position count')
        if self._count:
            r.align(8)
        self._pos_at = r.pos
        # Only little-endian messages take the cached path; others are decoded in full.
        self._prefix = raw[12:r.pos] if raw[:2] == b'\x00\x01' else b'\xff'
        self._frame_id = msg.frame_id

    def _finish(self, stamp: int, position: tuple[float, ...],
                velocity: tuple[float, ...] | None, frame_id: str
                ) -> tuple[int, NDArray[np.float64], NDArray[np.float64] | None, str]:
        assert self._pick is not None
        q_values = self._pick(position)
        if not math.isfinite(sum(q_values)):  # NaN or inf somewhere (or an overflowing sum)
            _check_finite(q_values, self.joint_names, 'position')
        q = np.array(q_values)
        q_dot = None
        if velocity is not None:
            qd_values = self._pick(velocity)
            if not math.isfinite(sum(qd_values)):
                _check_finite(qd_values, self.joint_names, 'velocity')
            q_dot = np.array(qd_values)
        return stamp, q, q_dot, frame_id


def _check_finite(values: tuple[float, ...], names: tuple[str, ...], what: str) -> None:
    bad = [n for n, v in zip(names, values) if not math.isfinite(v)]
    if bad:
        raise InvalidInputError(f'joint_states {what} is NaN or inf for {bad}')


# --- std_msgs/Float64MultiArray ---------------------------------------------------------------

_COMMAND_PREFIX = ENCAPSULATION_LE + struct.pack('<II', 0, 0)  # no layout dims, data_offset 0


def encode_float64_array(values: Sequence[float] | NDArray[np.float64]) -> bytes:
    """Return the CDR bytes of a std_msgs/Float64MultiArray with an empty layout.

    That is what ur_robot_driver's forward_velocity_controller takes: ``data`` only.
    """
    arr = np.asarray(values, dtype='<f8').ravel()
    if arr.size == 0:
        return _COMMAND_PREFIX + b'\x00\x00\x00\x00'
    return _COMMAND_PREFIX + struct.pack('<I', arr.size) + b'\x00' * 4 + arr.tobytes()


def decode_float64_array(data: bytes | bytearray | memoryview) -> NDArray[np.float64]:
    """Return ``data`` of a serialized std_msgs/Float64MultiArray (the layout is skipped).

    Raises:
        WireFormatError: the bytes are not a valid Float64MultiArray.
    """
    raw = bytes(data)
    if len(raw) >= 68 and raw[:16] == _COMMAND_PREFIX + b'\x06\x00\x00\x00':
        return np.frombuffer(raw, '<f8', 6, 20).astype(np.float64)  # the loop's own layout
    r = _Reader(raw, 'Float64MultiArray')
    dims = r.u32('layout.dim count')
    if dims > (r.end - r.pos) // 12:
        raise WireFormatError(f'Float64MultiArray: layout claims {dims} dimensions, more '
                              'than the message holds')
    for i in range(dims):
        r.string(f'layout.dim[{i}].label')
        r.u32(f'layout.dim[{i}].size')
        r.u32(f'layout.dim[{i}].stride')
    r.u32('layout.data_offset')
    return r.double_sequence('data')


# --- std_msgs/Header ------------------------------------------------------------------------


def prefix_hint(expected: Sequence[str], received: Sequence[str]) -> str:
    """The tf_prefix part of a names-mismatch message ('' when it is not a prefix mismatch).

    Says which prefix ``received`` carries against the one ``expected`` has; '' when either
    is not a full UR joint set or both have the same prefix.
    """
    mine, theirs = tf_prefix_of_joint_names(expected), tf_prefix_of_joint_names(received)
    if mine is None or theirs is None or mine == theirs:
        return ''
    return (f': those are the joints of tf_prefix {theirs!r}, this node has tf_prefix '
            f"{mine!r} (set its tf_prefix parameter to the arm's)")


def encode_header(stamp_ns: int, frame_id: str = '') -> bytes:
    """Return the CDR bytes of a std_msgs/Header."""
    w = _Writer()
    w.stamp(stamp_ns)
    w.string(frame_id)
    return bytes(w.buf)


def decode_header(data: bytes | bytearray | memoryview) -> tuple[int, str]:
    """Return ``(stamp_ns, frame_id)`` of a serialized std_msgs/Header.

    Raises:
        WireFormatError: the bytes are not a valid Header.
    """
    r = _Reader(data, 'Header')
    return r.stamp('stamp'), r.string('frame_id')


# --- geometry_msgs/PoseStamped and TwistStamped ---------------------------------------------


def encode_pose_stamped(stamp_ns: int, frame_id: str,
                        position: Sequence[float] | NDArray[np.float64],
                        quaternion_xyzw: Sequence[float] | NDArray[np.float64]) -> bytes:
    """Return the CDR bytes of a geometry_msgs/PoseStamped.

    Args:
        stamp_ns: header stamp, ns.
        frame_id: header frame.
        position: (3,) m, in frame_id.
        quaternion_xyzw: (4,) orientation (x, y, z, w).
    """
    w = _Writer()
    w.stamp(stamp_ns)
    w.string(frame_id)
    w.align(8)
    w.buf += struct.pack('<7d', *position, *quaternion_xyzw)
    return bytes(w.buf)


def encode_path(stamp_ns: int, frame_id: str, stamps_ns: Sequence[int],
                positions: NDArray[np.float64], quaternions_xyzw: NDArray[np.float64]) -> bytes:
    """Return the CDR bytes of a nav_msgs/Path: one PoseStamped per pose, all in ``frame_id``.

    Encoded here rather than by rclpy's message conversion, which holds the GIL for the whole
    path in one call (about 6 ms for 1000 poses on the project's machine) and so delays a loop
    thread of the same process; this Python loop hands the GIL over at every switch interval.

    Args:
        stamp_ns: the path's header stamp, ns.
        frame_id: the frame of the header and of every pose.
        stamps_ns: (N,) each pose's stamp, ns.
        positions: (N, 3) m, in frame_id.
        quaternions_xyzw: (N, 4) orientations (x, y, z, w).
    """
    n = len(stamps_ns)
    if positions.shape != (n, 3) or quaternions_xyzw.shape != (n, 4):
        raise WireFormatError(f'Path: {n} stamps, positions {positions.shape}, quaternions '
                              f'{quaternions_xyzw.shape}')
    w = _Writer()
    w.stamp(stamp_ns)
    w.string(frame_id)
    w.u32(n)
    values = np.hstack([positions, quaternions_xyzw]).astype('<f8')
    for stamp, row in zip(stamps_ns, values):
        w.stamp(int(stamp))
        w.string(frame_id)
        w.align(8)
        w.buf += row.tobytes()
    return bytes(w.buf)


def decode_pose_stamped(data: bytes | bytearray | memoryview
                        ) -> tuple[int, str, NDArray[np.float64], NDArray[np.float64]]:
    """Return ``(stamp_ns, frame_id, position (3,) m, quaternion (4,) x y z w)``.

    Raises:
        WireFormatError: the bytes are not a valid PoseStamped.
    """
    r = _Reader(data, 'PoseStamped')
    stamp, frame = r.stamp('header.stamp'), r.string('header.frame_id')
    values = r.doubles(7, 'pose')
    return stamp, frame, values[:3], values[3:]


def encode_twist_stamped(stamp_ns: int, frame_id: str,
                         twist: Sequence[float] | NDArray[np.float64]) -> bytes:
    """Return the CDR bytes of a geometry_msgs/TwistStamped of ``[v; w]`` (6,), SI units."""
    w = _Writer()
    w.stamp(stamp_ns)
    w.string(frame_id)
    w.align(8)
    w.buf += struct.pack('<6d', *twist)
    return bytes(w.buf)


class TwistStampedEncoder:
    """Encodes TwistStamped messages of one frame: the header bytes are built once."""

    def __init__(self, frame_id: str) -> None:
        """Create an encoder for twists in ``frame_id``."""
        head = encode_twist_stamped(0, frame_id, np.zeros(6))[12:-48]
        self._pack = struct.Struct(f'<iI{len(head)}s6d')
        self._head = head

    def encode(self, stamp_ns: int, linear: Sequence[float], angular: Sequence[float]) -> bytes:
        """Return the CDR bytes of the twist ``[linear; angular]`` (m/s or m, rad) at stamp_ns."""
        sec, nanosec = _split_stamp(stamp_ns)
        return ENCAPSULATION_LE + self._pack.pack(sec, nanosec, self._head, *linear, *angular)


def decode_twist_stamped(data: bytes | bytearray | memoryview
                         ) -> tuple[int, str, NDArray[np.float64]]:
    """Return ``(stamp_ns, frame_id, [v; w] (6,))`` of a serialized TwistStamped.

    Raises:
        WireFormatError: the bytes are not a valid TwistStamped.
    """
    r = _Reader(data, 'TwistStamped')
    stamp, frame = r.stamp('header.stamp'), r.string('header.frame_id')
    return stamp, frame, r.doubles(6, 'twist')


# --- ur10_msgs/ControllerState ----------------------------------------------------------------

_STATE_STAMPS = struct.Struct('<iIiIiI')
"""desired_stamp, desired_twist_stamp, desired_twist_rate_from (sec, nanosec each)."""
_STATE_VALUES = struct.Struct('<35d??')
"""What follows the three desired stamps (8-aligned): desired_carry, desired_pose (7),
desired_twist (6), desired_twist_rate (6), position_error and orientation_error (3 each),
command (6), velocity_scale, sigma_min, damping, then the two bools."""


Vector = NDArray[np.float64]
"""A vector field of a decoded message (its length in the field's description)."""


@dataclass(frozen=True)
class ControllerStateData:
    """A decoded ur10_msgs/ControllerState (see its .msg file for every field's meaning).

    Attributes:
        stamp_ns: the joint state answered, ns.
        frame_id: the law's base frame.
        status: the cycle status (ur10_controller CycleStatus value).
        answers_joint_state: False for the watchdog's stop.
        desired_stamp_ns: stamp of the desired sample used, ns (0: none).
        desired_twist_stamp_ns: stamp of the sample whose twist was carried, ns (0: none).
        desired_twist_rate_from_ns: stamp of the sample the twist rate is against (0: none).
        desired_carry_s: s the sample was carried to ``stamp_ns``.
        desired_position: (3,) m; desired_quaternion: (4,) x y z w (NaN: law not run).
        desired_twist: (6,) [v; w], m/s and rad/s.
        desired_twist_rate: (6,) the carry's twist rate, m/s^2 and rad/s^2.
        ep: (3,) m; eo: (3,) rad (NaN: law not run).
        command: (6,) rad/s.
        velocity_scale, sigma_min, damping: the law's (see the .msg file).
        acceleration_limited, orientation_damped: which limits acted.
    """

    stamp_ns: int
    frame_id: str
    status: str
    answers_joint_state: bool
    desired_stamp_ns: int
    desired_twist_stamp_ns: int
    desired_twist_rate_from_ns: int
    desired_carry_s: float
    desired_position: Vector
    desired_quaternion: Vector
    desired_twist: Vector
    desired_twist_rate: Vector
    ep: Vector
    eo: Vector
    command: Vector
    velocity_scale: float
    sigma_min: float
    damping: float
    acceleration_limited: bool
    orientation_damped: bool


class ControllerStateEncoder:
    """Encodes ControllerState messages of one frame.

    The bytes between the stamp and the desired stamps (frame, status, the bool, padding)
    depend on the status only: they are built once per status, so a message costs one pack.
    """

    def __init__(self, frame_id: str) -> None:
        """Create an encoder for states in ``frame_id`` (the law's base frame)."""
        self._frame_id = frame_id
        self._middle: dict[tuple[str, bool], tuple[bytes, bytes]] = {}

    def _parts(self, status: str, answers_joint_state: bool) -> tuple[bytes, bytes]:
        key = (status, answers_joint_state)
        parts = self._middle.get(key)
        if parts is None:
            w = _Writer()
            w.stamp(0)
            w.string(self._frame_id)
            w.string(status)
            w.buf += b'\x01' if answers_joint_state else b'\x00'
            w.align(4)
            before = bytes(w.buf[12:])
            w.buf += bytes(_STATE_STAMPS.size)
            at = len(w.buf)
            w.align(8)
            parts = self._middle[key] = (before, bytes(w.buf[at:]))
        return parts

    def encode(self, stamp_ns: int, status: str, answers_joint_state: bool,
               desired_stamps_ns: tuple[int, int, int], desired_carry_s: float,
               desired_pose: Sequence[float], desired_twist: Sequence[float],
               desired_twist_rate: Sequence[float],
               ep: Sequence[float], eo: Sequence[float], command: Sequence[float],
               velocity_scale: float, sigma_min: float, damping: float,
               acceleration_limited: bool, orientation_damped: bool) -> bytes:
        """Return the CDR bytes of one state (units and frames: :class:`ControllerStateData`).

        ``desired_stamps_ns`` is (desired stamp, twist stamp, twist rate from), ns;
        ``desired_pose`` is (7,): position m, quaternion x y z w.
        """
        before, pad = self._parts(status, answers_joint_state)
        sec, nanosec = _split_stamp(stamp_ns)
        d_sec, d_nanosec = _split_stamp(desired_stamps_ns[0])
        t_sec, t_nanosec = _split_stamp(desired_stamps_ns[1])
        r_sec, r_nanosec = _split_stamp(desired_stamps_ns[2])
        return b''.join((
            ENCAPSULATION_LE, struct.pack('<iI', sec, nanosec), before,
            _STATE_STAMPS.pack(d_sec, d_nanosec, t_sec, t_nanosec, r_sec, r_nanosec), pad,
            _STATE_VALUES.pack(desired_carry_s, *desired_pose, *desired_twist,
                               *desired_twist_rate, *ep, *eo, *command, velocity_scale,
                               sigma_min, damping, acceleration_limited, orientation_damped)))


def decode_controller_state(data: bytes | bytearray | memoryview) -> ControllerStateData:
    """Decode a serialized ur10_msgs/ControllerState.

    Raises:
        WireFormatError: the bytes are not a valid ControllerState.
    """
    r = _Reader(data, 'ControllerState')
    stamp, frame = r.stamp('header.stamp'), r.string('header.frame_id')
    status = r.string('status')
    answers = r.boolean('answers_joint_state')
    desired_stamp = r.stamp('desired_stamp')
    twist_stamp = r.stamp('desired_twist_stamp')
    rate_from = r.stamp('desired_twist_rate_from')
    v = r.doubles(35, 'desired_carry .. damping')
    acceleration_limited = r.boolean('acceleration_limited')
    orientation_damped = r.boolean('orientation_damped')
    return ControllerStateData(
        stamp, frame, status, answers, desired_stamp, twist_stamp, rate_from, float(v[0]),
        v[1:4], v[4:8], v[8:14], v[14:20], v[20:23], v[23:26], v[26:32], float(v[32]),
        float(v[33]), float(v[34]), acceleration_limited, orientation_damped)
