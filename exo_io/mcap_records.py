"""Many serialized messages appended to a rosbags mcap writer in one call.

rosbags' ``McapWriter.write`` builds each message record field by field; a processed trial
writes hundreds of thousands of them. :func:`append_records` writes the same records (the
same bytes, chunk boundaries and indexes) with one ``struct`` pack per message. It works on
the writer of the pinned rosbags version and says when a writer is not of that shape, so
the caller falls back to one ``write`` per message.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

from rosbags.rosbag2.storage_mcap import McapWriter

_MESSAGE = 0x05
_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log and publish time
_HEAD_LEN = _HEAD.size - 9  # the record's length counts what follows opcode and length
_CHUNK_BYTES = 2**20  # rosbags closes a chunk past 1 MiB (McapWriter.write)


def fast_mcap(writer: Any) -> McapWriter | None:
    """The storage of a rosbags ``Writer`` when it is the mcap writer this module knows."""
    storage = getattr(writer, "storage", None)
    if type(storage) is not McapWriter or not all(
            hasattr(writer, a) for a in ("counts", "min_timestamp", "max_timestamp")):
        return None
    chunk = getattr(storage, "chunk", None)
    if not all(hasattr(chunk, a) for a in ("bio", "msgs", "message_start_time",
                                           "message_end_time")):
        return None
    return storage


def append_records(
    writer: Any, storage: McapWriter, rows: Sequence[tuple[Any, Sequence[bytes]]],
    log_ns: Sequence[int],
) -> None:
    """Write, frame by frame, one message of every ``(connection, raws)`` of ``rows`` at
    bag time ``log_ns[k]``: ``raws[k]`` of each connection in the order of ``rows``, the
    records ``Writer.write`` called in that order would write.
    """
    ids = [conn.id for conn, _ in rows]
    datas = [raws for _, raws in rows]
    pack, size = _HEAD.pack, _HEAD.size
    chunk = storage.chunk
    offset, index = chunk.bio.tell(), chunk.msgs
    parts: list[bytes] = []
    seg = [0] * len(ids)
    lo, hi = 2**63 - 1, 0
    for k, ts in enumerate(log_ns):
        for j, i in enumerate(ids):
            raw = datas[j][k]
            lo, hi = min(lo, ts), max(hi, ts)
            index[i].append((ts, offset))  # in first-message order, as rosbags
            parts.append(pack(_MESSAGE, _HEAD_LEN + len(raw), i, 0, ts, ts))
            parts.append(raw)
            offset += size + len(raw)
            seg[j] += 1
            if offset > _CHUNK_BYTES:  # as McapWriter.write: the record that crosses closes it
                _flush(writer, storage, ids, parts, seg, lo, hi)
                storage.close_chunk()
                chunk = storage.chunk
                offset, index = chunk.bio.tell(), chunk.msgs
                parts, seg, lo, hi = [], [0] * len(ids), 2**63 - 1, 0
    _flush(writer, storage, ids, parts, seg, lo, hi)


def _flush(writer: Any, storage: McapWriter, ids: Sequence[int], parts: list[bytes],
           seg: Sequence[int], lo: int, hi: int) -> None:
    """Append ``parts`` to the open chunk; its times, the statistics and the counts."""
    if not any(seg):
        return
    chunk = storage.chunk
    chunk.bio.write(b"".join(parts))
    storage.message_start_time = min(lo, storage.message_start_time)
    storage.message_end_time = max(hi, storage.message_end_time)
    chunk.message_start_time = min(lo, chunk.message_start_time)
    chunk.message_end_time = max(hi, chunk.message_end_time)
    writer.min_timestamp = min(lo, writer.min_timestamp)  # the metadata.yaml's start and end
    writer.max_timestamp = max(hi, writer.max_timestamp)
    for i, n in zip(ids, seg, strict=True):
        storage.channel_stats[i] += n
        writer.counts[i] += n
