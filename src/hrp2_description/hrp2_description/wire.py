"""Per-tick messages as serialized bytes (the CDR rclpy would write), written and read directly.

Publishing a message object makes rclpy convert it field by field into C and serialize it:
10–35 µs per message here, 0.18 ms of each 5 ms tick for the bridge's ten state topics. Two
helpers write the same bytes directly, and ``Publisher.publish(bytes)`` hands them to the
middleware as they are (≈1.3 µs):

- :class:`FixedLayout`: a message whose wire size never changes (fixed array lengths and
  strings: joint states, odometry, wrenches, IMU, clock, the box pose, the robot state).
  Its template is serialized once by rclpy itself, with sentinel numbers in every slot;
  the sentinels' byte offsets are where each tick's numbers are written.
- :func:`contact_array_bytes` and :func:`wbc_state_bytes`: ``hrp2_interfaces/ContactArray``
  and ``WbcState``, whose lengths and strings change every tick, written by small CDR
  writers for those layouts.

And one reader: :func:`read_robot_state` decodes ``/sim/robot_state`` (the controller's
input) from the bytes of a ``raw=True`` subscription, without message objects.

All are tested against ``rclpy.serialization`` (``test/unit/test_wire.py``).
"""

from __future__ import annotations

import dataclasses
import functools
import struct
from typing import Callable, Sequence

import numpy as np
from rclpy.serialization import serialize_message

CDR_LE_HEADER = b'\x00\x01\x00\x00'   # encapsulation: plain CDR, little endian
_STAMP_SENTINEL = (1_234_567_891, 987_654_321)


class LayoutError(RuntimeError):
    """A template's slots could not be found unambiguously in its serialization."""


def _sentinels(slot: int, n: int) -> np.ndarray:
    # distinct, exactly representable, and never a plausible physical value
    return 1.0e200 * (slot + 1) + np.arange(n, dtype=float) * 1.0e186


def _find_once(blob: bytes, pattern: bytes, what: str) -> int:
    at = blob.find(pattern)
    if at < 0 or blob.find(pattern, at + 1) >= 0:
        raise LayoutError(f'{what}: its sentinel is {"missing" if at < 0 else "ambiguous"} '
                          'in the serialized template')
    return at


def _find_all(blob: bytes, pattern: bytes) -> list[int]:
    found, at = [], blob.find(pattern)
    while at >= 0:
        found.append(at)
        at = blob.find(pattern, at + 1)
    return found


class FixedLayout:
    """A message of fixed wire size whose numbers are written into its serialized bytes.

    Args:
        template: a message with every array and string at its final length and value.
        slots: name -> (number of float64 values, setter(msg, values)) writing them into a
            message object the usual way; used once, to find where they are serialized.
        stamp_setter: how to put a (sec, nanosec) into the template everywhere a
            ``builtin_interfaces/Time`` goes (``Clock.clock``, one per marker); default:
            ``msg.header.stamp``.
    """

    def __init__(self, template, slots: dict[str, tuple[int, Callable]],
                 stamp_setter: Callable | None = None) -> None:
        for i, (name, (n, setter)) in enumerate(slots.items()):
            setter(template, _sentinels(i, n))
        (stamp_setter or _set_header_stamp)(template, *_STAMP_SENTINEL)
        blob = serialize_message(template)
        if not blob.startswith(CDR_LE_HEADER):
            raise LayoutError(f'unexpected encapsulation {blob[:4]!r}')
        self._buffer = bytearray(blob)
        self._views: dict[str, np.ndarray] = {}
        for i, (name, (n, _)) in enumerate(slots.items()):
            at = _find_once(blob, _sentinels(i, n).astype('<f8').tobytes(), name)
            self._views[name] = np.frombuffer(self._buffer, dtype='<f8', count=n, offset=at)
        self._stamps_at = _find_all(blob, struct.pack('<iI', *_STAMP_SENTINEL))
        if not self._stamps_at:
            raise LayoutError('stamp: its sentinel is missing in the serialized template')

    def filled(self, sec: int, nanosec: int, **values) -> bytes:
        """The serialized message with this stamp (every one of them: a MarkerArray has one
        per marker) and these slots' numbers (as many as each was declared with; a slot not
        named keeps what it had)."""
        for at in self._stamps_at:
            struct.pack_into('<iI', self._buffer, at, sec, nanosec)
        for name, v in values.items():
            self._views[name][:] = v
        return bytes(self._buffer)


def _set_header_stamp(msg, sec: int, nanosec: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec


def set_point(attr: str) -> Callable:
    """Setter of a Point/Vector3 field (3 values) reached by a dotted path."""
    def setter(msg, v):
        target = _walk(msg, attr)
        target.x, target.y, target.z = (float(x) for x in v)
    return setter


def set_pose(attr: str) -> Callable:
    """Setter of a Pose field (7 values: position x y z, orientation x y z w)."""
    def setter(msg, v):
        pose = _walk(msg, attr)
        pose.position.x, pose.position.y, pose.position.z = (float(x) for x in v[:3])
        o = pose.orientation
        o.x, o.y, o.z, o.w = (float(x) for x in v[3:7])
    return setter


def set_quaternion(attr: str) -> Callable:
    """Setter of a Quaternion field (4 values x y z w)."""
    def setter(msg, v):
        o = _walk(msg, attr)
        o.x, o.y, o.z, o.w = (float(x) for x in v)
    return setter


def set_array(attr: str) -> Callable:
    """Setter of a float64[] field."""
    def setter(msg, v):
        setattr(msg, attr, [float(x) for x in v])
    return setter


def _walk(msg, dotted: str):
    """``a.b.c`` of a message; a number indexes a sequence (``markers.3.pose``)."""
    for part in dotted.split('.'):
        msg = msg[int(part)] if part.isdigit() else getattr(msg, part)
    return msg


# -- /sim/contacts ------------------------------------------------------------------------
# Alignment counts from the end of the encapsulation header. A string is a uint32 length
# (with the NUL), its bytes and the NUL, 4-aligned; a float64 is 8-aligned.

@functools.lru_cache(maxsize=4096)
def cdr_string(text: str) -> bytes:
    """A string as serialized, padded to a multiple of 4 (what follows it is 4- or
    8-aligned). Cached: the bridge serializes the same few dozen names every tick."""
    data = text.encode() + b'\x00'
    body = struct.pack('<I', len(data)) + data
    return body + b'\x00' * (-len(body) % 4)


@functools.lru_cache(maxsize=4096)
def _contact_names(names: tuple[str, str, str, str, str]) -> bytes:
    return b''.join(cdr_string(n) for n in names)


_CONTACT_NUMBERS = struct.Struct('<5d')   # position x y z, distance, normal_force


def contact_array_bytes(sec: int, nanosec: int, frame_id: str,
                        contacts: Sequence[tuple[tuple[str, str, str, str, str], tuple]]
                        ) -> bytes:
    """Serialized ``hrp2_interfaces/ContactArray``.

    Args:
        contacts: per contact its names (geom1, geom2, body1, body2, kind) and its 5 numbers
            (position x, y, z, distance, normal_force).
    """
    w = _Writer()
    w.pack('iI', sec, nanosec, alignment=4)
    w.string(frame_id)
    w.pack('I', len(contacts), alignment=4)
    for names, numbers in contacts:
        w.put(_contact_names(names), 4)
        w.put(_CONTACT_NUMBERS.pack(*numbers), 8)
    return w.getvalue()


class _Writer:
    """Little-endian CDR of one message, alignment counted after the encapsulation header."""

    def __init__(self) -> None:
        self.parts: list[bytes] = [CDR_LE_HEADER]
        self.size = 0

    def put(self, blob: bytes, alignment: int) -> None:
        """Bytes already serialized, after the padding their first field needs."""
        pad = -self.size % alignment
        if pad:
            self.parts.append(b'\x00' * pad)
        self.parts.append(blob)
        self.size += pad + len(blob)

    def pack(self, fmt: str, *values, alignment: int) -> None:
        self.put(struct.pack('<' + fmt, *values), alignment)

    def string(self, text: str) -> None:
        self.put(cdr_string(text), 4)

    def strings(self, texts) -> None:
        self.pack('I', len(texts), alignment=4)
        for text in texts:
            self.string(text)

    def doubles(self, values) -> None:
        """A float64[]: its length, then the numbers (no padding when it is empty)."""
        values = np.asarray(values, dtype='<f8').ravel()
        self.pack('I', len(values), alignment=4)
        if len(values):
            self.put(values.tobytes(), 8)

    def getvalue(self) -> bytes:
        return b''.join(self.parts)


# -- /sim/robot_state, read ----------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class RobotStateView:
    """The numbers of one serialized ``hrp2_interfaces/RobotState`` (see :func:`read_robot_state`)."""

    sec: int
    nanosec: int
    joint_names: tuple[str, ...]
    joint_positions: np.ndarray     # (n,)
    joint_velocities: np.ndarray    # (n,)
    base_pose: np.ndarray           # (7,) position x y z, orientation x y z w
    wrench_frames: tuple[str, ...]
    wrenches: np.ndarray            # (m, 6) force x y z, torque x y z


RECENT_STRING_BLOCKS = 8      # string[] blocks a reader recognises by their bytes
# (block, decoded), newest first: a string[] is exactly the bytes of its block, so a blob
# that holds a known block at a string[]'s offset holds those strings there
_RECENT_STRING_BLOCKS: list[tuple[bytes, tuple[str, ...]]] = []


class _Reader:
    """Little-endian CDR, alignment counted from the end of the encapsulation header."""

    def __init__(self, blob: bytes) -> None:
        if blob[:4] != CDR_LE_HEADER:
            raise ValueError(f'not little-endian CDR (encapsulation {blob[:4]!r})')
        self.blob, self.at = blob, 4

    def _take(self, size: int, alignment: int) -> int:
        self.at += -(self.at - 4) % alignment
        start = self.at
        self.at += size
        if self.at > len(self.blob):
            raise ValueError(f'truncated message: {len(self.blob)} bytes, needs {self.at}')
        return start

    def header(self) -> tuple[int, int]:
        """A std_msgs/Header: its stamp (sec, nanosec); the frame id is skipped."""
        sec, nanosec = struct.unpack_from('<iI', self.blob, self._take(8, 4))
        self._take(self.uint32(), 1)
        return sec, nanosec

    def uint32(self) -> int:
        return struct.unpack_from('<I', self.blob, self._take(4, 4))[0]

    def strings(self) -> tuple[str, ...]:
        """A string[]; decoded once per distinct byte block (the names rarely change), and
        a block seen lately is recognised by comparing bytes, without walking its strings
        one by one in Python (15 of the 20 µs of a robot state's 30 joint names)."""
        self.at += -(self.at - 4) % 4
        start = self.at
        for block, names in _RECENT_STRING_BLOCKS:
            if self.blob.startswith(block, start):
                self.at = start + len(block)
                return names
        for _ in range(self.uint32()):
            self._take(self.uint32(), 1)
        block = self.blob[start:self.at]
        names = _decode_strings(block)
        _RECENT_STRING_BLOCKS.insert(0, (block, names))
        del _RECENT_STRING_BLOCKS[RECENT_STRING_BLOCKS:]
        return names

    def doubles(self, n: int) -> np.ndarray:
        if not n:     # an empty float64[] is not aligned (nothing follows its count)
            return np.zeros(0)
        return np.frombuffer(self.blob, dtype='<f8', count=n, offset=self._take(8 * n, 8))


@functools.lru_cache(maxsize=64)
def _decode_strings(block: bytes) -> tuple[str, ...]:
    # block: the uint32 count, then per string its uint32 length, bytes and NUL (4-aligned
    # at the block's start: the block starts 4-aligned, so offsets within it are the same)
    n, at, out = struct.unpack_from('<I', block)[0], 4, []
    for _ in range(n):
        at += -at % 4
        length = struct.unpack_from('<I', block, at)[0]
        out.append(block[at + 4:at + 4 + length - 1].decode())
        at += 4 + length
    return tuple(out)


def read_robot_state(blob: bytes) -> RobotStateView:
    """Decode a serialized ``hrp2_interfaces/RobotState`` (what a ``raw=True`` subscription
    delivers) without building message objects: 45 µs per message with rclpy here.

    Raises:
        ValueError: truncated or not little-endian CDR.
    """
    r = _Reader(blob)
    sec, nanosec = r.header()
    names = r.strings()
    positions = r.doubles(r.uint32())
    velocities = r.doubles(r.uint32())
    base = r.doubles(7)
    frames = r.strings()
    wrenches = r.doubles(6 * r.uint32()).reshape(-1, 6)
    return RobotStateView(sec, nanosec, names, positions, velocities, base, frames, wrenches)


def read_joint_command(blob: bytes) -> tuple[int, int, tuple[str, ...], np.ndarray]:
    """Stamp (sec, nanosec), names and positions of a serialized ``sensor_msgs/JointState``
    (its velocities and efforts are not read): 20 µs less per command than rclpy's message.

    Raises:
        ValueError: truncated or not little-endian CDR.
    """
    r = _Reader(blob)
    sec, nanosec = r.header()
    names = r.strings()
    return sec, nanosec, names, r.doubles(r.uint32())


# -- /wbc/state ----------------------------------------------------------------------------
def wbc_state_bytes(sec: int, nanosec: int, frame_id: str, points, polygon_xy,
                    com_margin: float, qp_solve_time: float, qp_iterations: int,
                    qp_status: str, task_names, task_errors, hand_forces, phase: str,
                    task_id: str, plan_progress: float) -> bytes:
    """Serialized ``hrp2_interfaces/WbcState``.

    Args:
        points: (5, 3) com, com_reference, static_balancing_point,
            balancing_point_reference, balance_shift [m].
        polygon_xy: (n, 2) support polygon (z = 0).
    """
    w = _Writer()
    w.pack('iI', sec, nanosec, alignment=4)
    w.string(frame_id)
    w.put(np.asarray(points, dtype='<f8').reshape(15).tobytes(), 8)
    polygon = np.asarray(polygon_xy, dtype=float).reshape(-1, 2)
    w.pack('I', len(polygon), alignment=4)
    if len(polygon):
        w.put(np.column_stack((polygon, np.zeros(len(polygon)))).astype('<f8').tobytes(), 8)
    w.pack('dd', com_margin, qp_solve_time, alignment=8)
    w.pack('i', qp_iterations, alignment=4)
    w.string(qp_status)
    w.strings(task_names)
    w.doubles(task_errors)
    w.doubles(hand_forces)
    w.string(phase)
    w.string(task_id)
    w.pack('d', plan_progress, alignment=8)
    return w.getvalue()
