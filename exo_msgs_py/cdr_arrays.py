"""Whole topics of CDR records decoded into numpy arrays, and encoded from them.

A topic of a fixed-layout message (``WrenchStamped``, ``Imu``, a ``JointState`` whose name
list does not change, the ``exo_msgs`` types) is a run of records that differ only in their
numbers: every string, sequence length and so every byte offset is the same. Such records are
decoded all at once: the records of one length form a ``(N, length)`` byte matrix; one record
(the template) is walked field by field (:func:`layout`) to find where each number lies and
which bytes are structure (the encapsulation, sequence lengths, strings with their lengths and
terminators); every record whose structural bytes equal the template's has the template's
layout, and its numbers are read as columns of the matrix.

Nothing is taken on trust: each template is also decoded by rosbags, and its layout is used
only when every field agrees, bit for bit. A record that matches no checked template (another
endianness, another frame id or name list beyond :data:`MAX_TEMPLATES` variants, a truncated
or corrupt record) is left in :attr:`TopicArrays.rest` for rosbags to decode (or reject).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exo_core.errors import ExoError

MAX_TEMPLATES = 16  # layouts tried per record length; past that, records go to rosbags
_LE = b"\x00\x01"  # CDR little-endian encapsulation (the only one decoded here)
_SIZE = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
         "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8}
_DTYPE = {"bool": "|b1", "byte": "|u1", "char": "|u1", "int8": "|i1", "uint8": "|u1",
          "int16": "<i2", "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8",
          "uint64": "<u8", "float32": "<f4", "float64": "<f8"}
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4


class LayoutError(ExoError, ValueError):
    """A record does not parse as its message type (runs past its end, bad string)."""


@dataclass
class Leaf:
    """One numeric field: its dtype and the byte offset of each of its elements in the
    record; ``array`` when the field is an array or sequence (a column per element).
    """

    dtype: str
    offsets: list[int]
    array: bool

    def take(self, block: np.ndarray) -> np.ndarray:
        """The field of every row of a ``(N, length)`` uint8 matrix: ``(N,)`` or ``(N, k)``."""
        size = np.dtype(self.dtype).itemsize
        k = len(self.offsets)
        o = self.offsets[0] if k else 0
        if k and self.offsets == list(range(o, o + k * size, size)):
            cols = np.ascontiguousarray(block[:, o : o + k * size])
        else:
            idx = (np.asarray(self.offsets, int)[:, None] + np.arange(size)).ravel()
            cols = np.ascontiguousarray(block[:, idx])
        values = cols.view(self.dtype).reshape(block.shape[0], k)
        return values if self.array else values[:, 0]

    def put(self, block: np.ndarray, values: np.ndarray) -> None:
        """Write ``values`` (``(N,)`` or ``(N, k)``) into every row of ``block``."""
        dt = np.dtype(self.dtype)
        size = dt.itemsize
        n, k = block.shape[0], len(self.offsets)
        values = np.asarray(values)
        if dt.kind in "iu" and values.size:
            info = np.iinfo(dt)
            if values.min() < info.min or values.max() > info.max:
                raise ValueError(f"value out of range for {self.dtype}")
        raw = np.ascontiguousarray(np.broadcast_to(values, (n, k) if self.array else (n,)),
                                   dtype=self.dtype).reshape(n, k).view(np.uint8)
        for j, o in enumerate(self.offsets):
            block[:, o : o + size] = raw[:, j * size : (j + 1) * size]


@dataclass
class Layout:
    """Where a record's numbers and structure lie (offsets from the record's first byte)."""

    length: int
    leaves: dict[str, Leaf] = field(default_factory=dict)
    strings: dict[str, str | tuple[str, ...]] = field(default_factory=dict)
    structure: list[tuple[int, int]] = field(default_factory=list)  # [start, end) ranges

    def mask(self) -> np.ndarray:
        """The structural bytes, as a boolean mask over the record."""
        m = np.zeros(self.length, bool)
        m[:2] = True  # encapsulation: little endian
        for a, b in self.structure:
            m[a:b] = True
        return m


def layout(ts: Any, msgtype: str, raw: bytes) -> Layout:
    """Walk one little-endian CDR record of ``msgtype`` (rosbags type store ``ts``)."""
    if len(raw) < 4 or raw[:2] != _LE:
        raise LayoutError("not a little-endian CDR record")
    out = Layout(len(raw))
    end = _walk(ts, msgtype, raw, 4, "", out)
    if end > len(raw):
        raise LayoutError("record shorter than its fields")
    return out


def _align(pos: int, size: int) -> int:
    return 4 + ((pos - 4 + size - 1) & -size)


def _u32(raw: bytes, pos: int) -> int:
    if pos + 4 > len(raw):
        raise LayoutError("length past the end of the record")
    return int.from_bytes(raw[pos : pos + 4], "little")


def _string(raw: bytes, pos: int, out: Layout) -> tuple[str, int]:
    pos = _align(pos, 4)
    n = _u32(raw, pos)
    end = pos + 4 + n
    if n < 1 or end > len(raw) or raw[end - 1] != 0:
        raise LayoutError("bad string")
    out.structure.append((pos, end))
    try:
        return raw[pos + 4 : end - 1].decode(), end
    except UnicodeDecodeError as exc:
        raise LayoutError("string is not UTF-8") from exc


def _walk(ts: Any, msgtype: str, raw: bytes, pos: int, prefix: str, out: Layout) -> int:
    for name, (kind, detail) in ts.fielddefs[msgtype][1]:
        path = f"{prefix}{name}"
        node = int(kind)
        if node == _NAME:
            pos = _walk(ts, detail, raw, pos, f"{path}.", out)
        elif node == _BASE:
            pos = _base(detail[0], raw, pos, path, out, None)
        else:
            sub, count = detail
            if node == _SEQUENCE:
                pos = _align(pos, 4)
                count = _u32(raw, pos)
                out.structure.append((pos, pos + 4))
                pos += 4
            if int(sub[0]) == _BASE:
                pos = _base(sub[1][0], raw, pos, path, out, count)
            else:
                for i in range(count):
                    pos = _walk(ts, sub[1], raw, pos, f"{path}[{i}].", out)
    return pos


def _base(kind: str, raw: bytes, pos: int, path: str, out: Layout, count: int | None) -> int:
    if kind == "string":
        if count is None:
            out.strings[path], pos = _string(raw, pos, out)
            return pos
        items = []
        for _ in range(count):
            s, pos = _string(raw, pos, out)
            items.append(s)
        out.strings[path] = tuple(items)
        return pos
    if kind not in _SIZE:
        raise LayoutError(f"unsupported field type {kind}")
    size = _SIZE[kind]
    n = 1 if count is None else count
    if n:
        pos = _align(pos, size)
    if pos + n * size > len(raw):
        raise LayoutError("field past the end of the record")
    offsets = list(range(pos, pos + n * size, size))
    out.leaves[path] = Leaf(_DTYPE[kind], offsets, count is not None)
    return pos + n * size


def _value(msg: Any, path: str) -> Any:
    obj = msg
    for part in path.split("."):
        if part.endswith("]"):
            name, i = part[:-1].split("[")
            obj = getattr(obj, name)[int(i)]
        else:
            obj = getattr(obj, part)
    return obj


def agrees(ts: Any, msgtype: str, raw: bytes, lay: Layout) -> bool:
    """Whether rosbags decodes ``raw`` (the template of ``lay``) to the same fields, bit for
    bit.
    """
    try:
        msg = ts.deserialize_cdr(raw, msgtype)
    except Exception:
        return False
    row = np.frombuffer(raw, np.uint8)[None, :]
    for path, leaf in lay.leaves.items():
        mine = leaf.take(row)[0]
        theirs = np.asarray(_value(msg, path))
        if theirs.shape != mine.shape:
            return False
        if np.ascontiguousarray(theirs, dtype=leaf.dtype).tobytes() != mine.tobytes():
            return False
    for path, text in lay.strings.items():
        theirs = _value(msg, path)
        if (tuple(theirs) if isinstance(text, tuple) else theirs) != text:
            return False
    return True


@dataclass
class TopicArrays:
    """The records of one topic that decoded at array speed, and the ones that did not.

    ``index``: positions (in the input order) of the decoded records, ascending; ``fields``:
    each numeric field over those records; ``strings``: each string field per record (an
    object array of ``str`` or tuples); ``rest``: positions left for rosbags.
    """

    msgtype: str
    index: np.ndarray
    fields: dict[str, np.ndarray]
    strings: dict[str, np.ndarray]
    rest: np.ndarray

    def __len__(self) -> int:
        return int(self.index.size)

    def stamps_ns(self) -> np.ndarray:
        """``header.stamp`` as int64 nanoseconds."""
        sec = self.fields["header.stamp.sec"].astype(np.int64)
        return sec * 1_000_000_000 + self.fields["header.stamp.nanosec"].astype(np.int64)

    def groups(self, path: str) -> list[tuple[Any, np.ndarray]]:
        """(value, positions into ``index``) for each distinct value of string ``path``, in
        order of first appearance.
        """
        col = self.strings[path]
        seen: dict[Any, list[int]] = {}
        for i, v in enumerate(col):
            seen.setdefault(v, []).append(i)
        return [(v, np.asarray(rows, int)) for v, rows in seen.items()]


@dataclass
class Records:
    """Many CDR records back to back in one buffer: ``data`` (uint8) and each record's
    length (its start is the sum of the lengths before it).
    """

    data: np.ndarray
    lengths: np.ndarray
    starts: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        """Offsets from the lengths."""
        self.lengths = np.asarray(self.lengths, np.int64)
        self.starts = np.cumsum(self.lengths) - self.lengths

    @classmethod
    def of(cls, raws: Sequence[bytes]) -> Records:
        """The records of a list of byte strings."""
        data = np.frombuffer(b"".join(raws), np.uint8)
        return cls(data, np.fromiter(map(len, raws), np.int64, len(raws)))

    def __len__(self) -> int:
        return int(self.lengths.size)

    def record(self, i: int) -> bytes:
        """Record ``i``'s bytes."""
        a = int(self.starts[i])
        return self.data[a : a + int(self.lengths[i])].tobytes()

    def block(self, rows: np.ndarray, length: int) -> np.ndarray:
        """The records ``rows`` (all ``length`` bytes long) as a ``(len(rows), length)``
        matrix (a view when they are the whole buffer).
        """
        if rows.size * length == self.data.size:
            return self.data.reshape(rows.size, length)
        return self.data[self.starts[rows][:, None] + np.arange(length)]


def decode(ts: Any, msgtype: str, records: Records | Sequence[bytes]) -> TopicArrays:
    """Decode the records of ``msgtype`` at array speed (see the module doc); ``ts`` is the
    rosbags type store the bag is read with.
    """
    recs = records if isinstance(records, Records) else Records.of(records)
    parts: list[tuple[np.ndarray, Layout, np.ndarray]] = []
    rest: list[np.ndarray] = []
    for length in np.unique(recs.lengths):
        rows = np.flatnonzero(recs.lengths == length)
        block = recs.block(rows, int(length))
        todo = np.arange(rows.size)
        for _ in range(MAX_TEMPLATES):
            if not todo.size:
                break
            first = block[todo[0]].tobytes()
            try:
                lay = layout(ts, msgtype, first)
            except LayoutError:
                lay = None
            if lay is None or not agrees(ts, msgtype, first, lay):
                rest.append(rows[todo[:1]])
                todo = todo[1:]
                continue
            m = np.flatnonzero(lay.mask())
            if todo.size == rows.size:
                same = np.all(block[:, m] == block[todo[0], m], axis=1)
            else:
                same = np.all(block[np.ix_(todo, m)] == block[todo[0], m], axis=1)
            hit = todo[same]
            parts.append((rows[hit], lay, block if hit.size == rows.size else block[hit]))
            todo = todo[~same]
        if todo.size:
            rest.append(rows[todo])
    return _assemble(msgtype, parts, rest)


def _assemble(msgtype: str, parts: list[tuple[np.ndarray, Layout, np.ndarray]],
              rest: list[np.ndarray]) -> TopicArrays:
    if not parts:
        empty = np.zeros(0, int)
        return TopicArrays(msgtype, empty, {}, {}, np.sort(np.concatenate([empty, *rest])))
    index = np.concatenate([p[0] for p in parts])
    order = np.argsort(index, kind="stable")
    paths = parts[0][1].leaves.keys()
    fields: dict[str, np.ndarray] = {}
    shapes = {p: {len(lay.leaves[p].offsets) for _, lay, _ in parts if p in lay.leaves}
              for p in paths}
    for p in paths:
        if len(shapes[p]) != 1 or any(p not in lay.leaves for _, lay, _ in parts):
            continue  # a sequence whose length changes: only per group (strings stay)
        fields[p] = np.concatenate([lay.leaves[p].take(b) for _, lay, b in parts])[order]
    strings: dict[str, np.ndarray] = {}
    for p in parts[0][1].strings:
        col = np.empty(index.size, object)
        at = 0
        for rows, lay, _ in parts:
            same = np.empty(rows.size, object)
            same.fill(lay.strings.get(p))
            col[at : at + rows.size] = same
            at += rows.size
        strings[p] = col[order]
    leftover = np.sort(np.concatenate(rest)) if rest else np.zeros(0, int)
    return TopicArrays(msgtype, index[order], fields, strings, leftover)


class Encoder:
    """Records of one message type and fixed structure (strings, sequence lengths) from
    arrays: a template message serialized once by rosbags, its numbers overwritten per row.
    """

    def __init__(self, ts: Any, msgtype: str, template: Any) -> None:
        """``template``: a rosbags message with the strings and array lengths to keep."""
        raw = bytes(ts.serialize_cdr(template, msgtype, little_endian=True))
        self.layout = layout(ts, msgtype, raw)
        if not agrees(ts, msgtype, raw, self.layout):
            raise LayoutError(f"{msgtype}: the template does not read back")
        self._row = np.frombuffer(raw, np.uint8)

    def encode(self, n: int, **values: Any) -> list[bytes]:
        """``n`` records; ``values``: field path -> ``(n,)`` / ``(n, k)`` array (or one value
        for every row); fields not given keep the template's values.
        """
        unknown = sorted(set(values) - set(self.layout.leaves))
        if unknown:
            raise KeyError(f"no numeric field {unknown}")
        block = np.tile(self._row, (n, 1))
        for path, v in values.items():
            self.layout.leaves[path].put(block, np.asarray(v))
        buf = block.tobytes()
        size = self.layout.length
        return [buf[i * size : (i + 1) * size] for i in range(n)]
