"""Every message of an indexed, uncompressed mcap file as raw records per topic, without a
Python object per message (used by :func:`exo_io.bagio.read_topics`).

The summary's chunk index locates each chunk and the message index records after it; the
index gives every message record's offset, and each record's channel, log time and data
bounds are then read (and checked against the index) as numpy columns. Messages come out per
topic in the order rosbags yields them: by log time, ties by chunk position, then by position
within the chunk. Anything else
(compressed chunks, no summary or message index, an index entry that does not point at
its message) returns None and the caller
reads the bag with rosbags.
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np

_MESSAGE = 0x05
_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log time, publish time


def read(file: Path, topics: Collection[str] | None
         ) -> dict[tuple[str, str], tuple[np.ndarray, list[int], bytes]] | None:
    """(topic, type) -> (log times ns, record lengths, records back to back), or None when
    the file is not one this reader takes.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    with file.open("rb") as fh:
        try:
            summary = make_reader(fh).get_summary()
        except (McapError, ValueError, OSError, EOFError):
            return None
        if summary is None or not summary.chunk_indexes:
            return None
        if any(c.compression for c in summary.chunk_indexes):
            return None
        keys: dict[int, tuple[str, str]] = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            if schema is None or ch.message_encoding != "cdr":
                return None
            if topics is None or ch.topic in topics:
                keys[cid] = (ch.topic, schema.name)
        cols: dict[int, list[tuple[Any, ...]]] = {}
        for chunk in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            fh.seek(chunk.chunk_start_offset + 9 + 40)  # opcode, length, chunk header
            data = fh.read(chunk.compressed_size)
            fh.seek(chunk.chunk_start_offset + chunk.chunk_length)
            index = fh.read(chunk.message_index_length)
            if len(data) != chunk.compressed_size:
                return None
            found = _messages(data, index)
            if found is None:
                return None
            buf = np.frombuffer(data, np.uint8)
            for cid, (log_ns, offsets, lengths) in found.items():
                if cid in keys:
                    cols.setdefault(cid, []).append(
                        (log_ns, chunk.chunk_start_offset, offsets, lengths,
                         _extract(buf, offsets, lengths)))
            del data, buf  # only the message bytes are kept, chunk by chunk
    out: dict[tuple[str, str], tuple[np.ndarray, list[int], bytes]] = {
        key: (np.zeros(0, np.int64), [], b"") for key in keys.values()
    }
    for cid in list(cols):
        out[keys[cid]] = _join(cols.pop(cid))
    return out


def _extract(buf: np.ndarray, offsets: np.ndarray, lengths: np.ndarray) -> bytes:
    """The data of the messages at ``offsets`` (``lengths`` bytes each), back to back."""
    if lengths.size and np.all(lengths == lengths[0]):
        return buf[(offsets + _HEAD)[:, None] + np.arange(int(lengths[0]))].tobytes()
    view = memoryview(buf)
    return b"".join([view[a : a + b] for a, b in zip((offsets + _HEAD).tolist(),
                                                      lengths.tolist(), strict=True)])


def _u64(buf: np.ndarray, at: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(buf[at[:, None] + np.arange(8)]).view("<u8")[:, 0]


def _messages(data: bytes, index: bytes
              ) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] | None:
    """Channel -> (log times, record offsets, data lengths) of a chunk's messages, from the
    message index records that follow the chunk, each entry checked against the record it
    points to (a message record of that channel and log time, inside the chunk).
    """
    buf = np.frombuffer(data, np.uint8)
    out = {}
    pos = 0
    pair = np.dtype([("log", "<u8"), ("offset", "<u8")])
    while pos + 9 <= len(index):
        length = int.from_bytes(index[pos + 1 : pos + 9], "little")
        if index[pos] == 0x07:
            if pos + 15 > len(index):
                return None
            cid = int.from_bytes(index[pos + 9 : pos + 11], "little")
            size = int.from_bytes(index[pos + 11 : pos + 15], "little")
            if size % 16 or pos + 15 + size > len(index) or cid in out:
                return None
            pairs = np.frombuffer(index, pair, size // 16, pos + 15)
            offsets = pairs["offset"].astype(np.int64)
            if offsets.size and (offsets.min() < 0 or offsets.max() + _HEAD > buf.size):
                return None
            log_ns = pairs["log"].astype(np.int64)
            rec_len = _u64(buf, offsets + 1).astype(np.int64)
            ok = (buf[offsets] == _MESSAGE) & (rec_len >= _HEAD - 9)
            ok &= offsets + 9 + rec_len <= buf.size
            ok &= np.ascontiguousarray(buf[offsets[:, None] + 9 + np.arange(2)]).view("<u2")[
                :, 0] == cid
            ok &= _u64(buf, offsets + 15).astype(np.int64) == log_ns
            if not np.all(ok):
                return None
            out[cid] = (log_ns, offsets, rec_len - (_HEAD - 9))
        pos += 9 + length
    return out if pos == len(index) else None


def _join(parts: list[tuple[np.ndarray, int, np.ndarray, np.ndarray, bytes]]
          ) -> tuple[np.ndarray, list[int], bytes]:
    """One channel's messages over every chunk, in rosbags' order."""
    log_ns = np.concatenate([p[0] for p in parts])
    chunk = np.concatenate([np.full(p[0].size, p[1]) for p in parts])
    offsets = np.concatenate([p[2] for p in parts])
    lengths = np.concatenate([p[3] for p in parts])
    order = np.lexsort((offsets, chunk, log_ns))  # rosbags' order: time, chunk, position
    data = b"".join([p[4] for p in parts])
    parts.clear()
    if np.any(order != np.arange(order.size)):
        view = memoryview(data)
        starts = (np.cumsum(lengths) - lengths).tolist()
        data = b"".join([view[starts[i] : starts[i] + int(lengths[i])] for i in order.tolist()])
    return log_ns[order], lengths[order].tolist(), data
