"""Crash-safe rosbag2 (mcap) writing with the ``mcap`` package, and ``metadata.yaml`` files.

:class:`McapBagWriter` writes a rosbag2 folder whose mcap file is readable up to the last
:meth:`~McapBagWriter.flush` even if the process is killed: every flush closes the chunk in
progress and hands it to the operating system (``fsync`` too when asked), so a killed writer
leaves complete chunks followed by at most one incomplete record, which ``exo bag recover``
drops. The footer, the summary and ``metadata.yaml`` are written at :meth:`close`. The file is
what ROS 2 and rosbags write: profile ``ros2``, schemas ``ros2msg`` (the message definition
text rosbags generates), messages ``cdr``, chunk and message indexes, statistics.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import yaml

from exo_core.errors import BagError

MCAP_MAGIC = b"\x89MCAP0\r\n"
DISTRO = "jazzy"
LIBRARY = "exo"


@dataclass
class TopicRecord:
    """One topic of a bag as ``metadata.yaml`` lists it, with its message count."""

    name: str
    msgtype: str
    type_hash: str = ""
    serialization_format: str = "cdr"
    offered_qos_profiles: list[Any] = field(default_factory=list)
    count: int = 0


def metadata_text(
    storage_files: Sequence[str],
    storage_id: str,
    topics: Iterable[TopicRecord],
    start_ns: int,
    end_ns: int,
    file_counts: Sequence[int] | None = None,
) -> str:
    """The ``metadata.yaml`` text (rosbag2 version 9) of a bag; ``end_ns`` is the last message
    time (the duration is ``end_ns - start_ns``, as rosbags writes it).
    """
    topics = list(topics)
    count = sum(t.count for t in topics)
    if not count:
        start_ns = end_ns = 0
    duration = max(0, end_ns - start_ns)
    counts = list(file_counts) if file_counts is not None else [count]
    info = {
        "version": 9,
        "storage_identifier": storage_id,
        "relative_file_paths": list(storage_files),
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.msgtype,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": t.offered_qos_profiles,
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "files": [
            {
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": start_ns},
                "duration": {"nanoseconds": duration},
                "message_count": n,
            }
            for name, n in zip(storage_files, counts, strict=True)
        ],
        "custom_data": None,
        "ros_distro": DISTRO,
    }
    return yaml.safe_dump({"rosbag2_bagfile_information": info}, default_flow_style=False)


def write_metadata(bag: Path, text: str) -> Path:
    """Write ``bag/metadata.yaml`` atomically (a temporary file renamed over it)."""
    path = bag / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        raise BagError(f"cannot write {path}: {exc}") from exc
    return path


def _qos_list(text: str) -> list[Any]:
    """The QoS profiles of a channel's ``offered_qos_profiles`` text, as ``metadata.yaml``
    lists them (an empty list when unreadable).
    """
    try:
        value = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return value if isinstance(value, list) else []


class McapBagWriter:
    """A new rosbag2 folder ``path`` (must not exist) with one mcap file (``file_name``, by
    default ``<folder name>.mcap``), written in chunks of about ``chunk_size`` bytes at most;
    :meth:`flush` ends the chunk in progress.
    """

    def __init__(
        self,
        path: str | Path,
        chunk_size: int = 256 * 1024,
        fsync: bool = False,
        file_name: str | None = None,
    ) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        if self.path.exists():
            raise BagError(
                f"output bag {self.path} already exists: remove it or choose another --out"
            )
        self.file = self.path / (file_name or f"{self.path.name}.mcap")
        self.fsync = fsync
        self.topics: dict[int, TopicRecord] = {}
        self._schemas: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self.start_ns: int | None = None
        self.end_ns = 0
        self._pending = 0
        try:
            self.path.mkdir(parents=True)
            self._stream = self.file.open("xb")
        except OSError as exc:
            raise BagError(f"cannot create bag {self.path}: {exc}") from exc
        self._mcap = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._closed = False

    def add_connection(
        self,
        topic: str,
        msgtype: str,
        msgdef: str,
        type_hash: str = "",
        qos: str = "[]",
        serialization_format: str = "cdr",
        schema_encoding: str = "ros2msg",
        metadata: dict[str, str] | None = None,
    ) -> int:
        """Register ``topic`` of ``msgtype`` (its definition text ``msgdef``, its QoS as
        rosbag2 serializes them); returns the channel id for :meth:`write`. ``metadata``
        replaces the channel metadata built from ``qos`` and ``type_hash``.
        """
        schema = self._schemas.get(msgtype)
        if schema is None:
            schema = self._mcap.register_schema(msgtype, schema_encoding, msgdef.encode())
            self._schemas[msgtype] = schema
        if metadata is None:
            metadata = {"offered_qos_profiles": qos}
            if type_hash:
                metadata["topic_type_hash"] = type_hash
        channel = self._mcap.register_channel(topic, serialization_format, schema, metadata)
        self.topics[channel] = TopicRecord(
            topic,
            msgtype,
            type_hash or metadata.get("topic_type_hash", ""),
            serialization_format,
            _qos_list(metadata.get("offered_qos_profiles", "")),
        )
        self._sequence[channel] = 0
        return channel

    def add_typed_connection(self, topic: str, msgtype: str, typestore: Any) -> int:
        """:meth:`add_connection` with the definition and hash rosbags generates for
        ``msgtype`` from ``typestore``.
        """
        msgdef, _ = typestore.generate_msgdef(msgtype, ros_version=2)
        return self.add_connection(topic, msgtype, msgdef, typestore.hash_rihs01(msgtype))

    def write(
        self,
        channel: int,
        log_ns: int,
        data: bytes,
        publish_ns: int | None = None,
        sequence: int | None = None,
    ) -> None:
        """Add one serialized message (bag time ``log_ns``) to the chunk in progress; the
        sequence number counts the channel's messages unless given.
        """
        seq = self._sequence[channel] = (self._sequence[channel] + 1) & 0xFFFFFFFF
        self._mcap.add_message(
            channel,
            log_ns,
            bytes(data),
            log_ns if publish_ns is None else publish_ns,
            seq if sequence is None else sequence,
        )
        self.topics[channel].count += 1
        self.start_ns = log_ns if self.start_ns is None else min(self.start_ns, log_ns)
        self.end_ns = max(self.end_ns, log_ns)
        self._pending += 1

    @property
    def pending(self) -> int:
        """Messages written since the last :meth:`flush`."""
        return self._pending

    def flush(self) -> None:
        """End the chunk in progress and pass it to the OS (and the disk, with ``fsync``)."""
        if self._closed:
            return
        self._mcap.flush()
        if self.fsync:
            os.fsync(self._stream.fileno())
        self._pending = 0

    def metadata_text(self) -> str:
        """The bag's ``metadata.yaml`` as it stands."""
        return metadata_text(
            [self.file.name],
            "mcap",
            self.topics.values(),
            self.start_ns or 0,
            self.end_ns,
        )

    def close(self) -> None:
        """Write the last chunk, the summary and footer, then ``metadata.yaml``."""
        if self._closed:
            return
        self._closed = True
        text = self.metadata_text()
        info = yaml.safe_load(text)["rosbag2_bagfile_information"]
        self._mcap.flush()
        self._mcap.add_metadata(
            "rosbag2", {"serialized_metadata": yaml.safe_dump(info, default_flow_style=False)}
        )
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        write_metadata(self.path, text)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
