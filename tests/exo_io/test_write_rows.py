"""``BagWriter.write_rows`` (whole topics in one call; the mcap storage in one pass,
``exo_io.mcap_records``) writes what ``write_raw`` called message by message writes: rosbags
reads back the same topics, bag times, bytes and order, the same message counts, for mcap
(across many chunks, some closed inside a frame) and sqlite3.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from exo_io import mcap_records
from exo_io.bagio import open_writer
from exo_msgs_py.typestore import get_typestore

TOPICS = (("/a", "std_msgs/msg/String"), ("/b", "std_msgs/msg/String"),
          ("/c", "std_msgs/msg/UInt8MultiArray"))


def _rows(n: int, rng: np.random.Generator) -> list[tuple[str, str, list[bytes]]]:
    """Records of random bytes; lengths from 4 B to 300 kB, so a 1 MiB chunk closes every
    few frames and sometimes on the second or third record of a frame.
    """
    out = []
    for topic, msgtype in TOPICS:
        sizes = rng.choice([4, 17, 1000, 120_000, 300_000], size=n)
        out.append((topic, msgtype, [rng.bytes(int(s)) for s in sizes]))
    return out


def _read(bag: Path) -> tuple[list[tuple[str, int, bytes]], dict[str, int]]:
    with AnyReader([bag], default_typestore=get_typestore()) as r:
        msgs = [(c.topic, t, bytes(raw)) for c, t, raw in r.messages()]
        return msgs, {c.topic: c.msgcount for c in r.connections}


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_write_rows_writes_what_write_raw_writes(tmp_path: Path, storage: str,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(7)
    n = 60
    rows = _rows(n, rng)
    ns = np.cumsum(rng.integers(1, 10_000_000, n)).astype(np.int64) + 1_700_000_000 * 10**9
    calls = []
    real = mcap_records.append_records
    monkeypatch.setattr("exo_io.bagio.append_records",
                        lambda *a: calls.append(1) or real(*a))
    with open_writer(tmp_path / "rows" / "bag", storage) as w:
        w.write_rows(rows, ns)
    with open_writer(tmp_path / "one" / "bag", storage) as w:
        w.write_rows([(topic, msgtype, []) for topic, msgtype, _ in rows], ns[:0])  # connections
        for k, t in enumerate(ns.tolist()):
            for topic, msgtype, raws in rows:
                w.write_raw(topic, msgtype, t, raws[k])
    assert len(calls) == 2 * (storage == "mcap")  # the one-pass path ran for mcap only
    fast, slow = _read(tmp_path / "rows" / "bag"), _read(tmp_path / "one" / "bag")
    assert fast[1] == slow[1] == {t: n for t, _ in TOPICS}
    assert len(fast[0]) == 3 * n
    assert fast[0] == slow[0]
    if storage == "mcap":  # the same records, chunks, indexes and metadata: the same file
        files = [(tmp_path / p / "bag" / "bag.mcap").read_bytes() for p in ("rows", "one")]
        assert files[0] == files[1]


def test_write_rows_refuses_unequal_lengths(tmp_path: Path) -> None:
    with open_writer(tmp_path / "bad") as w, pytest.raises(ValueError, match="/b: 2 messages"):
        w.write_rows([("/a", "std_msgs/msg/String", [b"x"] * 3),
                      ("/b", "std_msgs/msg/String", [b"y"] * 2)], np.arange(3))
