"""``exo bag recover``: a bag left by a killed recorder made whole again, and a bag folder
without ``metadata.yaml`` reindexed from its storage file (as ``ros2 bag reindex`` does).

A truncated mcap file (no footer: its writer was killed) is read record by record from the
start, without its summary; reading stops at the first record that is incomplete or does not
check out (length past the end of the file, bad chunk CRC, unknown opcode, a record that
does not parse), and every message before it is written to a new, complete bag. The readers
(:mod:`exo_io.bagio`) call :func:`check_readable` first: they reindex a folder without
``metadata.yaml`` whose storage files are complete (with a note) and stop with one line
naming ``exo bag recover`` on a truncated mcap file.
"""

from __future__ import annotations

import argparse
import logging
import shutil
import sqlite3
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any

from exo_core.errors import BagError
from exo_io.mcap_bag import MCAP_MAGIC, McapBagWriter, TopicRecord, metadata_text
from exo_io.mcap_bag import write_metadata as _write_metadata

log = logging.getLogger(__name__)

SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3"}
_HEAD = struct.Struct("<BQ")  # record opcode, record length
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_DATA_END = 0x0F
_OP_MAX = 0x0F


class _CorruptError(Exception):
    """A record that does not check out."""


def storage_files(bag: Path) -> list[Path]:
    """The storage files (``.mcap``, ``.db3``) of the bag folder ``bag``, sorted by name."""
    return sorted(p for p in bag.iterdir() if p.suffix in SUFFIXES and p.is_file())


def mcap_complete(path: Path) -> bool:
    """True when the mcap file ``path`` ends with the closing magic (its writer closed it)."""
    try:
        with path.open("rb") as f:
            size = f.seek(0, 2)
            if size < 2 * len(MCAP_MAGIC):
                return False
            f.seek(-len(MCAP_MAGIC), 2)
            return f.read() == MCAP_MAGIC
    except OSError:
        return False


def _hot_journal(db3: Path) -> bool:
    return any(
        (j := db3.with_name(db3.name + suffix)).exists() and j.stat().st_size > 0
        for suffix in ("-journal", "-wal")
    )


def _truncated_line(bag: Path, file: Path) -> str:
    return (
        f"bag {bag}: {file.name} is truncated (no mcap footer: its recorder was killed?): "
        f"run `exo bag recover {bag}`"
    )


def check_readable(path: str | Path) -> None:
    """Make the bag folder ``path`` readable by rosbags or say why it is not: a folder without
    ``metadata.yaml`` whose storage files are complete is reindexed (``metadata.yaml`` written,
    with a note); a truncated mcap file raises :class:`BagError` naming ``exo bag recover``.
    Paths that are not folders are left to the reader.
    """
    bag = Path(path)
    if not bag.is_dir():
        if bag.suffix in SUFFIXES and bag.is_file():
            raise BagError(f"{bag} is a storage file: give its bag folder {bag.parent}")
        return
    files = storage_files(bag)
    for f in files:
        if f.suffix == ".mcap" and not mcap_complete(f):
            raise BagError(_truncated_line(bag, f))
    if (bag / "metadata.yaml").exists():
        return
    if not files:
        raise BagError(f"bag {bag} has no metadata.yaml and no .mcap or .db3 file")
    try:
        reindex(bag)
    except BagError as exc:
        raise BagError(
            f"bag {bag} has no metadata.yaml and cannot be reindexed in place ({exc}): "
            f"run `exo bag recover {bag} --out NEW_BAG`"
        ) from exc
    log.warning("exo: bag %s had no metadata.yaml: reindexed from %s (as `ros2 bag reindex`)",
                bag, ", ".join(f.name for f in files))


def reindex(bag: Path) -> Path:
    """Write ``bag/metadata.yaml`` from the bag's complete storage files (a hot sqlite journal
    is rolled back first); returns its path.
    """
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.rosbag2.metadata import dump_qos_v9
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

    from exo_msgs_py.typestore import get_typestore

    files = storage_files(bag)
    kinds = {SUFFIXES[f.suffix] for f in files}
    if not files or len(kinds) > 1:
        raise BagError(f"bag {bag}: expected .mcap or .db3 files, found {[f.name for f in files]}")
    (kind,) = kinds
    ts = get_typestore()
    topics: dict[tuple[str, str], TopicRecord] = {}
    counts, start, end = [], 2**63 - 1, 0
    for f in files:
        if kind == "sqlite3":
            _rollback_journal(f)
        elif not mcap_complete(f):
            raise BagError(_truncated_line(bag, f))
        reader = (Sqlite3Reader if kind == "sqlite3" else McapReader)(f)
        try:
            reader.open()
        except (ReaderError, OSError) as exc:
            raise BagError(f"cannot reindex {f}: {exc}") from exc
        try:
            n = 0
            for c in reader.connections:
                rec = topics.setdefault(
                    (c.topic, c.msgtype),
                    TopicRecord(
                        c.topic,
                        c.msgtype,
                        c.digest or _type_hash(ts, c.msgtype),
                        c.ext.serialization_format,  # type: ignore[union-attr]  # rosbag2 only
                        dump_qos_v9(c.ext.offered_qos_profiles),  # type: ignore[union-attr]
                    ),
                )
                rec.count += c.msgcount
                n += c.msgcount
            counts.append(n)
            if n:
                start = min(start, reader.metadata.start_time)
                end = max(end, reader.metadata.end_time - 1)  # the reader's end is last + 1
        finally:
            reader.close()
    text = metadata_text([f.name for f in files], kind, topics.values(), start, end, counts)
    return _write_metadata(bag, text)


def _type_hash(ts: Any, msgtype: str) -> str:
    try:
        return ts.hash_rihs01(msgtype)
    except Exception:  # a type the typestore does not know: rosbag2 leaves it empty too
        return ""


def _rollback_journal(db3: Path) -> None:
    """Let SQLite roll back a hot journal left by a killed writer (it does so on first read
    through a read-write connection).
    """
    if not _hot_journal(db3):
        return
    try:
        con = sqlite3.connect(db3)
        try:
            con.execute("SELECT count(*) FROM sqlite_master").fetchone()
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise BagError(f"cannot roll back the journal of {db3}: {exc}") from exc


@dataclass
class Salvage:
    """What :func:`recover_mcap` kept from a truncated mcap file."""

    messages: int
    topics: int
    good_bytes: int
    size: int
    start_ns: int
    end_ns: int
    reason: str


def _records(read: Any, size: int, base: int = 0) -> Iterator[tuple[int, int, bytes]]:
    """Yield ``(offset, opcode, body)`` of whole records from ``read`` (``size`` bytes in
    all); raise :class:`_CorruptError` at the first one that is incomplete or implausible.
    """
    pos = base
    end = base + size
    while pos < end:
        head = read(_HEAD.size)
        if len(head) < _HEAD.size:
            raise _CorruptError(f"an incomplete record header at byte {pos}")
        op, length = _HEAD.unpack(head)
        if not 0 < op <= _OP_MAX:
            raise _CorruptError(f"an unknown record opcode {op:#x} at byte {pos}")
        if length > end - pos - _HEAD.size:
            raise _CorruptError(f"an incomplete record ({length} bytes announced) at byte {pos}")
        body = read(length)
        if len(body) != length:
            raise _CorruptError(f"an incomplete record at byte {pos}")
        yield pos, op, body
        pos += _HEAD.size + length


def _parse(op: int, body: bytes) -> Any:
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Chunk, Header, Message, Schema

    stream = ReadDataStream(BytesIO(body))
    try:
        if op == _OP_MESSAGE:
            if len(body) < 22:
                raise _CorruptError("a message record shorter than its fields")
            return Message.read(stream, len(body))
        rec = {_OP_HEADER: Header, _OP_SCHEMA: Schema, _OP_CHANNEL: Channel, _OP_CHUNK: Chunk}[
            op
        ].read(stream)  # type: ignore[attr-defined]  # each record class has read()
    except _CorruptError:
        raise
    except Exception as exc:
        raise _CorruptError(f"a record that does not parse ({type(exc).__name__})") from exc
    if stream.count != len(body):
        raise _CorruptError("a record whose fields do not fill its length")
    return rec


def _chunk_records(chunk: Any) -> list[tuple[int, Any]]:
    """The schema, channel and message records of a chunk, all or none."""
    import zlib

    if chunk.compression == "":
        data = chunk.data
    else:
        from mcap.stream_reader import get_chunk_data_stream

        try:
            stream, _ = get_chunk_data_stream(chunk)
            data = stream.read(chunk.uncompressed_size)
        except Exception as exc:
            raise _CorruptError(f"a chunk that does not decompress ({type(exc).__name__})") from exc
    if len(data) != chunk.uncompressed_size:
        raise _CorruptError("a chunk whose size does not match")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise _CorruptError("a chunk whose CRC does not match")
    out = []
    for _, op, body in _records(BytesIO(data).read, len(data)):
        if op in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE):
            out.append((op, _parse(op, body)))
    return out


def recover_mcap(src: Path, dst: Path, file_name: str | None = None) -> Salvage:
    """Write every message of the (possibly truncated) mcap file ``src`` up to its first
    incomplete or corrupt record into the new bag folder ``dst``, with footer and
    ``metadata.yaml``.
    """
    if dst.exists():
        raise BagError(f"output bag {dst} already exists: remove it or choose another --out")
    try:
        return _recover_mcap(src, dst, file_name)
    except BagError:
        shutil.rmtree(dst, ignore_errors=True)
        raise


def _recover_mcap(src: Path, dst: Path, file_name: str | None) -> Salvage:
    size = src.stat().st_size
    with src.open("rb") as f:
        magic = f.read(len(MCAP_MAGIC))
        if len(magic) < len(MCAP_MAGIC):
            raise BagError(f"{src} is empty or shorter than an mcap header: nothing to recover")
        if magic != MCAP_MAGIC:
            raise BagError(f"{src} is not an mcap file")
        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        out_channel: dict[int, int] = {}
        good = len(MCAP_MAGIC)
        reason = "it ends after a whole record"
        start, end, n = 2**63 - 1, 0, 0
        with McapBagWriter(dst, chunk_size=1024 * 1024, file_name=file_name) as w:

            def take(op: int, rec: Any) -> None:
                nonlocal start, end, n
                if op == _OP_SCHEMA:
                    schemas[rec.id] = rec
                elif op == _OP_CHANNEL:
                    channels[rec.id] = rec
                elif op == _OP_MESSAGE:
                    cid = out_channel.get(rec.channel_id)
                    if cid is None:
                        cid = out_channel[rec.channel_id] = _add_channel(w, rec, schemas, channels)
                    w.write(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
                    start, end, n = min(start, rec.log_time), max(end, rec.log_time), n + 1

            try:
                for pos, op, body in _records(f.read, size - good, good):
                    if op in (_OP_FOOTER, _OP_DATA_END):
                        reason = "its data section is whole, only the summary is cut"
                        good = pos
                        break
                    if op == _OP_HEADER:
                        if _parse(op, body).profile != "ros2":
                            raise BagError(f"{src} is not a ROS 2 mcap file (profile not ros2)")
                    elif op == _OP_CHUNK:
                        try:
                            records = _chunk_records(_parse(op, body))
                        except _CorruptError as exc:
                            raise _CorruptError(f"the chunk at byte {pos}: {exc}") from exc
                        for rop, rec in records:
                            take(rop, rec)
                    elif op in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE):
                        take(op, _parse(op, body))
                    good = pos + _HEAD.size + len(body)
            except _CorruptError as exc:
                reason = f"stopped at {exc}"
    return Salvage(n, len(out_channel), good, size, start if n else 0, end, reason)


def _add_channel(w: McapBagWriter, msg: Any, schemas: dict, channels: dict) -> int:
    ch = channels.get(msg.channel_id)
    if ch is None:
        raise _CorruptError(f"a message on channel {msg.channel_id}, which was never defined")
    schema = schemas.get(ch.schema_id)
    if schema is None:
        raise _CorruptError(f"channel {ch.topic} without its schema")
    return w.add_connection(
        ch.topic,
        schema.name,
        schema.data.decode("utf-8", errors="replace"),
        serialization_format=ch.message_encoding,
        schema_encoding=schema.encoding,
        metadata=dict(ch.metadata),
    )


def recover(path: str | Path, out: str | Path | None = None) -> str:
    """Make the bag ``path`` readable; returns what was done, in a line or two.

    A truncated mcap file is salvaged into ``out`` (a new bag folder), or, without ``out``,
    in place: the recovered bag takes the name ``path`` and the original folder is kept as
    ``path.orig``. A folder without ``metadata.yaml`` (or a sqlite3 bag with a hot journal)
    is reindexed in place, or in a copy at ``out``. A complete bag is left alone.
    """
    bag = Path(path)
    if bag.is_file() and bag.suffix in SUFFIXES:
        bag = bag.parent
    if not bag.is_dir():
        raise BagError(f"bag {bag} does not exist or is not a folder")
    files = storage_files(bag)
    if not files:
        raise BagError(f"bag {bag} has no .mcap or .db3 file")
    dst = None if out is None else Path(out)
    if dst is not None and dst.exists():
        raise BagError(f"output bag {dst} already exists: remove it or choose another --out")
    truncated = [f for f in files if f.suffix == ".mcap" and not mcap_complete(f)]
    if not truncated:
        journal = any(_hot_journal(f) for f in files if f.suffix == ".db3")
        if (bag / "metadata.yaml").exists() and not journal:
            return f"bag {bag} is complete: nothing to recover"
        if dst is not None:
            shutil.copytree(bag, dst)
            target = dst
        else:
            target = bag
        reindex(target)
        return f"reindexed {target}: wrote {target / 'metadata.yaml'} from " + ", ".join(
            f.name for f in files
        )
    if len(files) > 1:
        raise BagError(f"bag {bag} has several storage files; recover them one by one")
    (src,) = truncated
    if dst is not None:
        s = recover_mcap(src, dst)
        where = f"wrote {dst} ({bag} unchanged)"
    else:
        orig = bag.with_name(bag.name + ".orig")
        if orig.exists():
            raise BagError(f"{orig} already exists: move it away or use --out")
        tmp = bag.with_name(bag.name + ".recovering")
        if tmp.exists():
            shutil.rmtree(tmp)  # left by an interrupted recovery
        s = recover_mcap(src, tmp, file_name=src.name)
        bag.rename(orig)
        tmp.rename(bag)
        where = f"recovered bag in {bag}, original kept as {orig}"
    span = (s.end_ns - s.start_ns) * 1e-9 if s.messages else 0.0
    return (
        f"{src.name} was truncated: kept {s.good_bytes} of {s.size} bytes ({s.reason}); "
        f"{_n(s.messages, 'message')} on {_n(s.topics, 'topic')} over {span:.3f} s; {where}"
    )


def _n(count: int, word: str) -> str:
    return f"{count} {word}{'' if count == 1 else 's'}"


def cmd_recover(args: argparse.Namespace) -> int:
    """``exo bag recover``."""
    print(f"exo bag recover: {recover(args.bag, args.out)}")
    return 0
