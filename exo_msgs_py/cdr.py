"""Little-endian CDR for the per-frame live messages, without rclpy's message objects.

The live nodes publish ``bytes`` (``publisher.publish(raw)`` sends them unchanged) and take
``/joint_states/measured`` raw: building an rclpy message validates every array element in
Python and converting it to C copies it again, which costs several times what these
encoders and the decoder do (``docs/live.md``). The layout is plain CDR (XCDR1) as Fast
DDS writes it: a 4-byte encapsulation header (``00 01`` = little endian), then fields
aligned to their size counted from the end of that header.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from exo_core.errors import ExoError

_LE = b"\x00\x01\x00\x00"  # CDR_LE encapsulation
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


class CdrError(ExoError, ValueError):
    """Raised for bytes that are not the expected little-endian CDR message."""


def _pad(n: int, align: int) -> int:
    return -n % align


def _string(out: bytearray, s: str) -> None:
    out += b"\0" * _pad(len(out), 4)
    data = s.encode() + b"\0"
    out += _U32.pack(len(data)) + data


_F64 = struct.Struct("<d")


def _float_slot(out: bytearray) -> int:
    """Append an aligned float64 placeholder; its offset in the message."""
    out += b"\0" * _pad(len(out), 8)
    out += bytes(8)
    return len(_LE) + len(out) - 8


def _strings(out: bytearray, items: Sequence[str]) -> None:
    out += b"\0" * _pad(len(out), 4)
    out += _U32.pack(len(items))
    for s in items:
        _string(out, s)


def _float_slots(out: bytearray, n: int) -> list[int]:
    out += b"\0" * _pad(len(out), 4)
    out += _U32.pack(n)
    return [_float_slot(out) for _ in range(n)]


class GaitPhaseCdr:
    """Encoder of ``exo_msgs/GaitPhase`` (empty frame id). A frame's strings pick a layout,
    laid out once and cached (activities and phases are a small set); the stamp and floats
    are then written into a copy of it.
    """

    MAX_LAYOUTS = 1024  # past this many distinct string sets, the cache starts over

    def __init__(self) -> None:
        """An empty layout cache."""
        self._layouts: dict[tuple[Any, ...], tuple[bytes, tuple[int, ...]]] = {}

    def _layout(self, key: tuple[Any, ...]) -> tuple[bytes, tuple[int, ...]]:
        activity, activity_phase, leg, phase, sub_phase, n_cycle, n_stride = key
        body = bytearray(8)  # stamp
        for text in ("", activity, activity_phase):  # frame_id first
            _string(body, text)
        slots = [_float_slot(body)]
        for names in (leg, phase, sub_phase):
            _strings(body, names)
        slots += _float_slots(body, n_cycle) + _float_slots(body, n_stride)
        slots.append(_float_slot(body))
        if len(self._layouts) >= self.MAX_LAYOUTS:
            self._layouts.clear()
        self._layouts[key] = (_LE + bytes(body), tuple(slots))
        return self._layouts[key]

    def encode(
        self,
        sec: int,
        nanosec: int,
        activity: str,
        activity_phase: str,
        activity_fraction: float,
        leg: Sequence[str],
        phase: Sequence[str],
        sub_phase: Sequence[str],
        cycle_fraction: Sequence[float],
        stride_time: Sequence[float],
        cadence: float,
    ) -> bytes:
        """The serialized message, fields in message order."""
        key = (activity, activity_phase, tuple(leg), tuple(phase), tuple(sub_phase),
               len(cycle_fraction), len(stride_time))  # fmt: skip
        raw, slots = self._layouts.get(key) or self._layout(key)
        buf = bytearray(raw)
        _STAMP.pack_into(buf, 4, sec, nanosec)
        values = (activity_fraction, *cycle_fraction, *stride_time, cadence)
        for off, x in zip(slots, values, strict=True):
            _F64.pack_into(buf, off, x)
        return bytes(buf)


class NamedArraysCdr:
    """Encoder of ``std_msgs/Header header``, ``string[] name`` and then ``n_arrays``
    ``float64[]`` fields of ``len(names)`` values each, for fixed names and frame id:
    ``sensor_msgs/JointState`` (3 arrays) and ``exo_msgs/JointStateEstimate`` (6).

    The message is laid out once in a buffer; a frame writes its stamp and values into it
    and returns a copy (one encoder per thread: the buffer is reused).
    """

    def __init__(self, names: Sequence[str], n_arrays: int, frame_id: str = "") -> None:
        """Lay the message out once; only the stamp and the values change per frame."""
        if not names:
            raise ValueError("NamedArraysCdr needs at least one name")
        self.n = len(names)
        body = bytearray(8)  # stamp, packed per message
        _string(body, frame_id)
        body += b"\0" * _pad(len(body), 4) + _U32.pack(self.n)
        for s in names:
            _string(body, s)
        offsets = []
        for _ in range(n_arrays):
            body += b"\0" * _pad(len(body), 4) + _U32.pack(self.n)
            body += b"\0" * _pad(len(body), 8)
            offsets.append(len(_LE) + len(body))
            body += bytes(8 * self.n)
        self._buf = bytearray(_LE + body)
        self._views = [np.frombuffer(self._buf, "<f8", self.n, off) for off in offsets]

    def encode(
        self, sec: int, nanosec: int, *arrays: np.ndarray, index: np.ndarray | None = None
    ) -> bytes:
        """The serialized message with stamp ``sec``/``nanosec`` and ``arrays`` (float64,
        ``len(names)`` each, in field order); ``index``: write ``a[index]`` for each array
        (a reordering, without the intermediate arrays).
        """
        if len(arrays) != len(self._views):
            raise ValueError(f"expected {len(self._views)} arrays, got {len(arrays)}")
        _STAMP.pack_into(self._buf, 4, sec, nanosec)
        for view, a in zip(self._views, arrays, strict=True):
            if index is not None and np.ndim(a) == 1:
                np.take(a, index, out=view)  # index has n entries; out of range raises
            elif np.shape(a) != (self.n,):
                raise ValueError(f"array of shape {np.shape(a)}, expected ({self.n},)")
            else:
                view[:] = a
        return bytes(self._buf)


def _read_string(raw: bytes, off: int) -> tuple[str, int]:
    off += _pad(off - 4, 4)
    (n,) = _U32.unpack_from(raw, off)
    end = off + 4 + n
    if n < 1 or end > len(raw):
        raise CdrError("string runs past the message")
    return raw[off + 4 : end - 1].decode(), end


def decode_joint_state(raw: bytes) -> tuple[int, int, tuple[str, ...], np.ndarray]:
    """(stamp sec, nanosec, names, positions) of a little-endian CDR
    ``sensor_msgs/JointState`` (velocity and effort are not read).
    """
    if len(raw) < 16 or raw[1] != 1:
        raise CdrError("not a little-endian CDR message")
    try:
        return _joint_state(raw)
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f"truncated or corrupt JointState: {exc}") from None


_WRENCH_HEAD = struct.Struct("<iII")  # after the encapsulation: stamp, frame_id length
_WRENCH = struct.Struct("<6d")


def decode_wrench(raw: bytes) -> tuple[float, tuple[float, ...]]:
    """(stamp s, (force, moment) as 6 floats) of a little-endian CDR
    ``geometry_msgs/WrenchStamped``; :class:`CdrError` for anything else (the caller may
    then let rclpy decode it).
    """
    if len(raw) < 16 or raw[1] != 1:
        raise CdrError("not a little-endian CDR message")
    try:
        sec, nsec, n = _WRENCH_HEAD.unpack_from(raw, 4)
        off = 16 + n  # 4 encapsulation + 8 stamp + 4 length + n (frame_id with its NUL)
        off += -(off - 4) % 8  # float64 alignment, relative to the CDR body
        return (sec * 1_000_000_000 + nsec) * 1e-9, _WRENCH.unpack_from(raw, off)
    except struct.error as exc:
        raise CdrError(f"truncated or corrupt WrenchStamped: {exc}") from None


_last_names: tuple[bytes, tuple[str, ...]] = (b"", ())  # a stream repeats its names


def _joint_state(raw: bytes) -> tuple[int, int, tuple[str, ...], np.ndarray]:
    global _last_names  # noqa: PLW0603 - a one-entry cache of the frame_id + names block
    sec, nanosec = _STAMP.unpack_from(raw, 4)
    block, names = _last_names
    if block and raw.startswith(block, 12):
        off = 12 + len(block)
    else:
        _, off = _read_string(raw, 12)  # frame_id
        off += _pad(off - 4, 4)
        (count,) = _U32.unpack_from(raw, off)
        off += 4
        read = []
        for _ in range(count):
            name, off = _read_string(raw, off)
            read.append(name)
        names = tuple(read)
        _last_names = (raw[12:off], names)
    off += _pad(off - 4, 4)
    (count,) = _U32.unpack_from(raw, off)
    off += 4
    if count:
        off += _pad(off - 4, 8)
    if off + 8 * count > len(raw):
        raise CdrError("position array runs past the message")
    return sec, nanosec, names, np.frombuffer(raw, "<f8", count, off).copy()
