"""rosbag2 reading and writing (mcap or sqlite3) with rosbags, no rclpy."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.errors import ReaderError, WriterError

from exo_core.errors import BagError
from exo_io.mcap_records import append_records, fast_mcap
from exo_msgs_py.cdr_arrays import Encoder, Records, TopicArrays, decode
from exo_msgs_py.convert import fill_stamp, float_field, sec_to_ns, stamp_to_ns
from exo_msgs_py.typestore import get_typestore

STORAGE = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}


@dataclass(frozen=True)
class BagMessage:
    """One deserialized message with its topic, type and bag receive time (ns)."""

    topic: str
    msgtype: str
    log_ns: int
    msg: Any

    @property
    def stamp(self) -> float:
        """Header stamp in seconds (the bag time when the message has no header or a zero
        stamp).
        """
        header = getattr(self.msg, "header", None)
        ns = stamp_to_ns(header.stamp) if header is not None else 0
        return (ns if ns else self.log_ns) * 1e-9


def read_bag(path: str | Path, topics: Sequence[str] | None = None) -> Iterator[BagMessage]:
    """Yield messages of ``topics`` (all when None) in bag order; undecodable ones raise."""
    for conn, log_ns, raw, reader in _connections_messages(path, topics):
        try:
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception as exc:
            raise BagError(
                f"{path}: cannot decode a {conn.msgtype} on {conn.topic}: {exc}"
            ) from exc
        yield BagMessage(conn.topic, conn.msgtype, log_ns, msg)


def read_raw(path: str | Path, topics: Sequence[str] | None = None) -> Iterator[RawMessage]:
    """Yield the raw (CDR) messages of ``topics`` (all when None) in bag order."""
    for conn, log_ns, raw, _ in _connections_messages(path, topics):
        yield RawMessage(conn.topic, conn.msgtype, log_ns, bytes(raw))


@dataclass(frozen=True)
class RawMessage:
    """One bag message: topic, type, bag time (ns) and CDR bytes."""

    topic: str
    msgtype: str
    log_ns: int
    raw: bytes


@dataclass
class RawTopic:
    """Every record of one topic and type, in bag order: bag times (ns) and CDR bytes, with
    the type store the bag is read with (its own message definitions).
    """

    path: Path
    topic: str
    msgtype: str
    log_ns: np.ndarray
    records: Records
    typestore: Any

    def __len__(self) -> int:
        return len(self.records)

    def decode(self) -> TopicArrays:
        """The records decoded at array speed (:func:`exo_msgs_py.cdr_arrays.decode`); those
        it cannot take are in ``rest``.
        """
        return decode(self.typestore, self.msgtype, self.records)

    def message(self, i: int) -> BagMessage:
        """Record ``i`` deserialized by rosbags (BagError when it does not decode)."""
        try:
            msg = self.typestore.deserialize_cdr(self.records.record(i), self.msgtype)
        except Exception as exc:
            raise BagError(
                f"{self.path}: cannot decode a {self.msgtype} on {self.topic}: {exc}"
            ) from exc
        return BagMessage(self.topic, self.msgtype, int(self.log_ns[i]), msg)

    def messages(self, rows: Sequence[int] | np.ndarray | None = None) -> Iterator[BagMessage]:
        """The records ``rows`` (all by default) deserialized by rosbags, in order."""
        for i in range(len(self)) if rows is None else rows:
            yield self.message(int(i))

    def stamps(self, arrays: TopicArrays) -> np.ndarray:
        """Header stamps (s) of the decoded records, the bag time where a stamp is zero (as
        :attr:`BagMessage.stamp`).
        """
        ns = arrays.stamps_ns()
        return np.where(ns != 0, ns, self.log_ns[arrays.index]) * 1e-9


def read_topics(path: str | Path, topics: Sequence[str] | None = None) -> list[RawTopic]:
    """Every topic (of ``topics``, all when None) as raw records, one pass over the bag;
    a topic recorded with two types gives two entries.
    """
    path = _checked(path)
    bufs: dict[tuple[str, str], tuple[bytearray, list[int], list[int]]] = {}
    with _reading(path), AnyReader([path], default_typestore=get_typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        store = reader.typestore
        fast = _mcap_topics(path, conns, topics)
        if fast is not None:
            return [
                RawTopic(path, topic, msgtype, log_ns,
                         Records(np.frombuffer(data, np.uint8), np.array(lengths, np.int64)),
                         store)
                for (topic, msgtype), (log_ns, lengths, data) in fast.items()
            ]
        key = {c.id: (c.topic, c.msgtype) for c in conns}
        for k in key.values():
            bufs.setdefault(k, (bytearray(), [], []))
        for conn, log_ns, raw in reader.messages(connections=conns):
            buf, lengths, times = bufs[key[conn.id]]
            buf += raw
            lengths.append(len(raw))
            times.append(log_ns)
    return [
        RawTopic(path, topic, msgtype, np.array(times, np.int64),
                 Records(np.frombuffer(buf, np.uint8), np.array(lengths, np.int64)), store)
        for (topic, msgtype), (buf, lengths, times) in bufs.items()
    ]


def _mcap_topics(path: Path, conns: Sequence[Any], topics: Sequence[str] | None
                 ) -> dict[tuple[str, str], tuple[np.ndarray, list[int], bytes]] | None:
    """:func:`exo_io.mcap_raw.read` of a folder's only mcap file, when it finds the
    very topics, types and message counts rosbags lists (else None: rosbags reads it).
    """
    from exo_io import mcap_raw

    files = sorted(path.glob("*.mcap")) if path.is_dir() else []
    if len(files) != 1:
        return None
    found = mcap_raw.read(files[0], topics)
    if found is None:
        return None
    want: dict[tuple[str, str], int] = {}
    for c in conns:
        want[c.topic, c.msgtype] = want.get((c.topic, c.msgtype), 0) + c.msgcount
    got = {k: len(v[1]) for k, v in found.items()}
    return found if got == want else None


def _connections_messages(
    path: str | Path, topics: Sequence[str] | None
) -> Iterator[tuple[Any, int, bytes, AnyReader]]:
    path = _checked(path)
    with _reading(path), AnyReader([path], default_typestore=get_typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, log_ns, raw in reader.messages(connections=conns):
            yield conn, log_ns, raw, reader


@contextmanager
def _reading(path: Path) -> Iterator[None]:
    """Errors of the bag reader as one-line ``BagError`` s (only the reader's code runs in
    here: a corrupt file can make it raise anything).
    """
    try:
        yield
    except BagError:
        raise
    except (AnyReaderError, ReaderError, FileNotFoundError) as exc:
        raise BagError(f"cannot read bag {path}: {exc}") from exc
    except Exception as exc:
        raise BagError(
            f"cannot read bag {path}: corrupt data ({type(exc).__name__}: {exc}); "
            f"`exo bag recover {path}` may salvage the complete chunks"
        ) from exc


def _checked(path: str | Path) -> Path:
    """``path`` once it exists and is readable: a folder without ``metadata.yaml`` is
    reindexed, a truncated mcap file raises (:func:`exo_io.bag_recover.check_readable`).
    """
    from exo_io.bag_recover import check_readable

    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {path} does not exist")
    check_readable(path)
    return path


def bag_topics(path: str | Path) -> dict[str, tuple[str, int]]:
    """Topic -> (type, message count) of a bag."""
    path = _checked(path)
    with _reading(path), AnyReader([path], default_typestore=get_typestore()) as reader:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}


class BagWriter:
    """Writes typed messages to a new rosbag2 (one connection per topic)."""

    def __init__(self, writer: Writer) -> None:
        """Wrap an opened rosbags writer."""
        self._writer = writer
        self._ts = get_typestore()
        self._conns: dict[str, Any] = {}

    def new(self, msgtype: str) -> Any:
        """An empty message of ``msgtype`` with default fields."""
        return _default(self._ts, msgtype)

    def write(
        self, topic: str, msgtype: str, t: float, msg: Any, log_t: float | None = None
    ) -> None:
        """Serialize and write ``msg``: header stamp ``t`` (s), bag time ``log_t`` (default
        ``t``; a later one records a sample that arrived late).
        """
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self._ts)
            self._conns[topic] = conn
        ns = sec_to_ns(t)
        if hasattr(msg, "header"):
            fill_stamp(msg.header.stamp, ns)
        log_ns = ns if log_t is None else sec_to_ns(log_t)
        self._writer.write(conn, log_ns, self._ts.serialize_cdr(msg, msgtype))


    def encoder(self, msgtype: str, template: Any) -> Encoder:
        """An :class:`~exo_msgs_py.cdr_arrays.Encoder` of ``msgtype`` with the strings and
        array lengths of ``template`` (a message from :meth:`new`).
        """
        return Encoder(self._ts, msgtype, template)

    def write_raw(self, topic: str, msgtype: str, log_ns: int, data: bytes) -> None:
        """Write one serialized message (bag time ``log_ns``)."""
        self._writer.write(self._connection(topic, msgtype), log_ns, data)

    def write_rows(
        self, rows: Sequence[tuple[str, str, Sequence[bytes]]], log_ns: np.ndarray
    ) -> None:
        """Write frame ``k`` of every ``(topic, type, raws)`` of ``rows`` at bag time
        ``log_ns[k]``, frame by frame and in the order of ``rows`` (as :meth:`write_raw`
        called in that order; the mcap storage takes them in one pass).
        """
        stamps = np.asarray(log_ns, np.int64).tolist()
        for topic, _, raws in rows:
            if len(raws) != len(stamps):
                raise ValueError(f"{topic}: {len(raws)} messages for {len(stamps)} stamps")
        conns = [(self._connection(topic, msgtype), raws) for topic, msgtype, raws in rows]
        storage = fast_mcap(self._writer)
        if storage is not None:
            append_records(self._writer, storage, conns, stamps)
            return
        for k, ns in enumerate(stamps):
            for conn, raws in conns:
                self._writer.write(conn, ns, raws[k])

    def _connection(self, topic: str, msgtype: str) -> Any:
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self._ts)
            self._conns[topic] = conn
        return conn


def stamp_fields(t: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Nanoseconds (as :func:`~exo_msgs_py.convert.sec_to_ns` rounds) and the
    ``header.stamp`` fields of stamps ``t`` (s), for :meth:`Encoder.encode`.
    """
    ns = np.rint(np.asarray(t, np.float64) * 1e9).astype(np.int64)
    sec, nanosec = np.divmod(ns, 1_000_000_000)
    return ns, {"header.stamp.sec": sec, "header.stamp.nanosec": nanosec}


@contextmanager
def open_writer(path: str | Path, storage: str = "mcap") -> Iterator[BagWriter]:
    """Create a new bag at ``path`` (must not exist) and yield a :class:`BagWriter`."""
    path = Path(path)
    if path.exists():
        raise BagError(f"output bag {path} already exists: remove it or choose another --out")
    if storage not in STORAGE:
        raise BagError(f"unknown storage {storage!r}; choose one of {sorted(STORAGE)}")
    try:
        writer = Writer(path, version=9, storage_plugin=STORAGE[storage])
        writer.open()
    except WriterError as exc:
        raise BagError(f"cannot create bag {path}: {exc}") from exc
    except OSError as exc:  # e.g. a parent that is a file, or no permission
        raise BagError(f"cannot create bag {path}: {exc.strerror or exc}") from None
    try:
        yield BagWriter(writer)
    finally:
        writer.close()


def new_message(msgtype: str) -> Any:
    """An empty rosbags message of ``msgtype`` (zero/empty fields), as :meth:`BagWriter.new`."""
    return _default(get_typestore(), msgtype)


def _default(ts: Any, msgtype: str) -> Any:
    """Instantiate a rosbags message with zero/empty defaults, recursively."""
    cls = ts.types[msgtype]
    fields = ts.fielddefs[msgtype][1]
    kwargs = {}
    for name, desc in fields:
        kwargs[name] = _default_field(ts, desc)
    return cls(**kwargs)


def _default_field(ts: Any, desc: Any) -> Any:
    node, detail = desc
    kind = int(node)
    if kind == 1:  # base type
        base = detail[0]
        if base == "string":
            return ""
        return False if base == "bool" else 0 if base not in ("float32", "float64") else 0.0
    if kind == 2:  # named message
        return _default(ts, detail)
    # arrays / sequences
    sub = detail[0]
    if int(sub[0]) == 1 and sub[1][0] not in ("string",):
        count = detail[1] if kind == 3 else 0
        return np.zeros(count, dtype=_NUMPY.get(sub[1][0], np.float64))
    return []


_NUMPY = {
    "float64": np.float64,
    "float32": np.float32,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
}


def set_floats(msg: Any, **arrays: Any) -> Any:
    """Assign float64[] fields of a rosbags message from array-likes; returns ``msg``."""
    for key, val in arrays.items():
        setattr(msg, key, float_field(msg, np.ascontiguousarray(val, dtype=np.float64)))
    return msg
