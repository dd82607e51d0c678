"""Crash-safe mcap bags: the writer's files read by rosbags and by the mcap package; a file cut
at random offsets or with corrupt bytes is recovered up to its last whole chunk or refused in
one line, never with a traceback; a folder without metadata.yaml is reindexed.
"""

import logging
import random
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from exo_cli import main as cli
from exo_io.bag_recover import check_readable, recover
from exo_io.bagio import BagError, bag_topics, read_bag
from exo_io.mcap_bag import McapBagWriter
from exo_msgs_py.typestore import get_typestore

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "bags" / "walk_5kmh"
JS = "sensor_msgs/msg/JointState"
N, PER_CHUNK = 600, 50


def _joint_state(ts, i: int) -> bytes:
    T = ts.types
    msg = T[JS](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=i // 100, nanosec=(i % 100) * 10_000_000),
            frame_id="",
        ),
        name=["seq"],
        position=np.array([float(i)]),
        velocity=np.zeros(1),
        effort=np.zeros(1),
    )
    return bytes(ts.serialize_cdr(msg, JS))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, list[int]]:
    """A bag of N joint states on two topics, flushed every PER_CHUNK messages; the file size
    after each flush.
    """
    ts = get_typestore()
    bag = tmp_path_factory.mktemp("rec") / "bag"
    sizes = []
    with McapBagWriter(bag) as w:
        chans = [w.add_typed_connection(f"/js{k}", JS, ts) for k in (0, 1)]
        for i in range(N):
            w.write(chans[i % 2], 1_000_000_000 + i * 10_000_000, _joint_state(ts, i))
            if (i + 1) % PER_CHUNK == 0:
                w.flush()
                sizes.append(w.file.stat().st_size)
    return bag, sizes


def _seqs(bag: Path) -> list[int]:
    return [int(m.msg.position[0]) for m in read_bag(bag)]


def _copy(src: Path, dst: Path, cut: int | None = None, metadata: bool = False) -> Path:
    dst.mkdir()
    (mcap,) = src.glob("*.mcap")
    data = mcap.read_bytes()
    (dst / mcap.name).write_bytes(data if cut is None else data[:cut])
    if metadata:
        shutil.copy(src / "metadata.yaml", dst / "metadata.yaml")
    return dst


def test_written_bag_reads_in_rosbags_and_mcap(recorded):
    bag, _ = recorded
    assert _seqs(bag) == list(range(N))
    assert bag_topics(bag) == {"/js0": (JS, N // 2), "/js1": (JS, N // 2)}
    from mcap.reader import make_reader

    with (bag / "bag.mcap").open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == N
        assert len(summary.chunk_indexes) == N // PER_CHUNK
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        schema = next(iter(summary.schemas.values()))
        assert schema.data.decode() == get_typestore().generate_msgdef(JS, ros_version=2)[0]
        assert sum(1 for _ in reader.iter_messages()) == N
    assert recover(bag).endswith("complete: nothing to recover")


@pytest.mark.slow
def test_truncated_at_random_offsets(recorded, tmp_path):
    bag, sizes = recorded
    size = (bag / "bag.mcap").stat().st_size
    rng = random.Random(19)
    cuts = [0, 5, 8, 20, sizes[0] - 1, sizes[0], sizes[0] + 3, size - 8, size - 1]
    cuts += rng.sample(range(size), 25)
    for k, cut in enumerate(cuts):
        dst = _copy(bag, tmp_path / f"cut{k}", cut, metadata=k % 2 == 0)
        with pytest.raises(BagError, match=r"truncated .* run `exo bag recover"):
            list(read_bag(dst))
        if cut < 8:  # not even the magic: nothing to recover, said in one line
            with pytest.raises(BagError, match=r"nothing to recover$"):
                recover(dst)
            continue
        recover(dst)
        assert (tmp_path / f"cut{k}.orig" / "bag.mcap").stat().st_size == cut
        got = _seqs(dst)
        whole = sum(1 for s in sizes if s <= cut) * PER_CHUNK  # chunks wholly before the cut
        assert got == list(range(len(got))), cut  # a prefix, in order
        assert len(got) >= whole, (cut, len(got), whole)
        if cut >= sizes[-1]:
            assert len(got) == N


def test_corrupt_chunk_stops_there(recorded, tmp_path):
    bag, sizes = recorded
    data = bytearray((bag / "bag.mcap").read_bytes())
    mid = (sizes[2] + sizes[3]) // 2  # inside the fourth chunk
    data[mid : mid + 4] = b"\xde\xad\xbe\xef"
    data = data[:-8]  # and no closing magic, as a killed writer leaves it
    dst = tmp_path / "bad"
    dst.mkdir()
    (dst / "bad.mcap").write_bytes(bytes(data))
    out = tmp_path / "fixed"
    line = recover(dst, out)
    assert "stopped at" in line
    assert _seqs(out) == list(range(3 * PER_CHUNK))
    assert not (tmp_path / "bad.orig").exists()  # --out leaves the original alone
    assert (dst / "bad.mcap").read_bytes() == bytes(data)


def test_not_an_mcap(tmp_path):
    dst = tmp_path / "junk"
    dst.mkdir()
    (dst / "junk.mcap").write_bytes(b"not an mcap file at all, no")
    with pytest.raises(BagError, match="not an mcap file"):
        recover(dst)
    assert (dst / "junk.mcap").exists()
    assert not (tmp_path / "junk.recovering").exists()


def test_folder_without_metadata_is_reindexed(recorded, tmp_path, caplog):
    bag, _ = recorded
    dst = _copy(bag, tmp_path / "nometa")
    with caplog.at_level(logging.WARNING):
        assert _seqs(dst) == list(range(N))
    assert "reindexed" in caplog.text
    assert (dst / "metadata.yaml").exists()
    assert bag_topics(dst) == bag_topics(bag)


def test_demo_bag_and_sqlite_reindexed(tmp_path):
    demo = tmp_path / "demo"
    shutil.copytree(DEMO, demo)
    (demo / "metadata.yaml").unlink()
    assert "reindexed" in recover(demo)
    assert bag_topics(demo) == bag_topics(DEMO)
    ts = get_typestore()
    db = tmp_path / "db"
    with Writer(db, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/js", JS, typestore=ts)
        for i in range(20):
            w.write(c, 5 + i, _joint_state(ts, i))
    (db / "metadata.yaml").unlink()
    check_readable(db)
    assert _seqs(db) == list(range(20))
    assert bag_topics(db) == {"/js": (JS, 20)}


def test_cli_one_line_and_exit_2(recorded, tmp_path, capsys):
    bag, sizes = recorded
    cut = _copy(bag, tmp_path / "cut", sizes[3] + 100)
    config = str(ROOT / "config" / "demo.yaml")
    for argv in (
        ["process", str(cut), "--config", config, "--out", str(tmp_path / "o"), "--quiet"],
        ["size", str(cut), "--config", config],
    ):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1, err
        assert f"run `exo bag recover {cut}`" in err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert cli.main(["process", str(empty), "--config", config, "--out", str(tmp_path / "o")]) == 2
    assert "no metadata.yaml and no .mcap" in capsys.readouterr().err
    assert cli.main(["bag", "recover", str(cut)]) == 0
    assert "original kept as" in capsys.readouterr().out
    assert _seqs(cut) == list(range(4 * PER_CHUNK))
    assert cli.main(["bag", "recover", str(cut)]) == 0
    assert "nothing to recover" in capsys.readouterr().out
    assert cli.main(["bag", "recover", str(tmp_path / "missing")]) == 2
