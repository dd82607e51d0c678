"""The mcap raw reader (``exo_io.mcap_raw``) gives every topic's records, bag times and
order exactly as rosbags' reader does, and declines (None: rosbags reads the bag) a file whose
message index does not check out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exo_io import bagio, mcap_raw
from exo_io.bagio import open_writer, read_topics
from exo_io.mcap_bag import McapBagWriter
from exo_msgs_py.typestore import get_typestore

ROOT = Path(__file__).resolve().parents[2]
BAGS = sorted(p for p in (ROOT / "bags").iterdir() if (p / "metadata.yaml").exists())


def _by_rosbags(bag: Path, monkeypatch: pytest.MonkeyPatch) -> dict:
    with monkeypatch.context() as m:
        m.setattr(bagio, "_mcap_topics", lambda *a: None)
        return {(r.topic, r.msgtype): r for r in read_topics(bag)}


def _assert_same(bag: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    used = []
    real = bagio._mcap_topics
    with monkeypatch.context() as m:
        m.setattr(bagio, "_mcap_topics", lambda *a: used.append(real(*a)) or used[-1])
        fast = {(r.topic, r.msgtype): r for r in read_topics(bag)}
    assert used[0] is not None  # the mcap reader took the bag
    slow = _by_rosbags(bag, monkeypatch)
    assert fast.keys() == slow.keys()
    for k, a in fast.items():
        b = slow[k]
        assert np.array_equal(a.log_ns, b.log_ns), k
        assert np.array_equal(a.records.lengths, b.records.lengths), k
        assert a.records.data.tobytes() == b.records.data.tobytes(), k


@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.name)
def test_bundled_bags_read_as_rosbags_reads_them(bag: Path, monkeypatch: pytest.MonkeyPatch
                                                 ) -> None:
    assert mcap_raw.read(next(bag.glob("*.mcap")), None) is not None  # the fast path ran
    _assert_same(bag, monkeypatch)


def test_unsorted_duplicate_times_and_small_chunks(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """Log times out of order and repeated, records of two lengths, many chunks (the
    crash-safe writer of ``exo record``): the same order as rosbags (time, chunk, position).
    """
    ts = get_typestore()
    rng = np.random.default_rng(1)
    bag = tmp_path / "rec"
    with McapBagWriter(bag, chunk_size=2000) as w:
        a = w.add_typed_connection("/a", "std_msgs/msg/String", ts)
        b = w.add_typed_connection("/b", "std_msgs/msg/String", ts)
        times = rng.integers(0, 40, 300) * 1_000_000
        for i, t in enumerate(times.tolist()):
            msg = ts.types["std_msgs/msg/String"](data="x" * (i % 3) + str(i))
            w.write(a if i % 4 else b, t, bytes(ts.serialize_cdr(msg, "std_msgs/msg/String")))
            if i % 50 == 0:
                w.flush()
    _assert_same(bag, monkeypatch)
    plain = tmp_path / "plain"
    with open_writer(plain) as w2:
        for t in (5.0, 3.0, 3.0, 9.0, 1.0):
            w2.write("/c", "std_msgs/msg/String", t, w2.new("std_msgs/msg/String"))
    _assert_same(plain, monkeypatch)


def test_a_broken_message_index_is_declined(tmp_path: Path) -> None:
    bag = tmp_path / "rec"
    ts = get_typestore()
    with McapBagWriter(bag) as w:
        c = w.add_typed_connection("/a", "std_msgs/msg/String", ts)
        for i in range(20):
            msg = ts.types["std_msgs/msg/String"](data=str(i))
            w.write(c, i, bytes(ts.serialize_cdr(msg, "std_msgs/msg/String")))
    file = next(bag.glob("*.mcap"))
    assert mcap_raw.read(file, None) is not None
    from mcap.reader import make_reader

    with file.open("rb") as fh:
        chunk = make_reader(fh).get_summary().chunk_indexes[0]
    raw = bytearray(file.read_bytes())
    at = chunk.chunk_start_offset + chunk.chunk_length + 15 + 8  # first entry's offset
    raw[at] ^= 0x01
    file.write_bytes(bytes(raw))
    assert mcap_raw.read(file, None) is None
