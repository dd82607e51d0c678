"""Whole-topic CDR decoding at array speed against rosbags' own decoding, record by record:
on every topic of every bundled bag, on records of other layouts mixed in, and on corrupted
records (hypothesis). Equality is bit for bit: both read the same bytes as the same type.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exo_io.bagio import read_topics
from exo_msgs_py import cdr_arrays as ca
from exo_msgs_py.typestore import get_typestore as get_ts

ROOT = Path(__file__).resolve().parents[2]
BAGS = sorted(p for p in (ROOT / "bags").iterdir() if (p / "metadata.yaml").exists())


def _same(ts, msgtype: str, raw: bytes, arrays: ca.TopicArrays, k: int) -> None:
    """Row ``k`` of ``arrays`` is what rosbags decodes from ``raw``, every field."""
    msg = ts.deserialize_cdr(raw, msgtype)
    for path, col in arrays.fields.items():
        theirs = np.asarray(ca._value(msg, path))
        assert theirs.tobytes() == np.ascontiguousarray(col[k], theirs.dtype).tobytes(), path
    for path, col in arrays.strings.items():
        theirs = ca._value(msg, path)
        assert (tuple(theirs) if isinstance(col[k], tuple) else theirs) == col[k], path


@pytest.mark.slow
@pytest.mark.parametrize("bag", BAGS, ids=lambda p: p.name)
def test_every_record_of_every_bundled_bag(bag: Path) -> None:
    for rt in read_topics(bag):
        arrays = rt.decode()
        assert arrays.rest.size == 0, rt.topic  # fixed layouts: nothing left to rosbags
        assert np.array_equal(arrays.index, np.arange(len(rt)))
        for k, i in enumerate(arrays.index):
            _same(rt.typestore, rt.msgtype, rt.records.record(int(i)), arrays, k)


def _joint_states() -> tuple[object, list[bytes]]:
    rt = next(r for r in read_topics(ROOT / "bags" / "walk_5kmh", ["/joint_states/measured"]))
    return rt.typestore, [rt.records.record(i) for i in range(40)]


def test_changing_names_frame_id_and_endianness() -> None:
    """Other name lists and frame ids are their own layouts (strings per record); a
    big-endian record is left to rosbags; rows stay in input order.
    """
    ts, raws = _joint_states()
    mt = "sensor_msgs/msg/JointState"
    other = ts.deserialize_cdr(raws[5], mt)
    other.header.frame_id = "lab"
    other.name = [*other.name[:-1], "extra_joint"]
    big = ts.serialize_cdr(ts.deserialize_cdr(raws[7], mt), mt, little_endian=False)
    mixed = [*raws[:10], bytes(ts.serialize_cdr(other, mt)), bytes(big), *raws[10:]]
    arrays = ca.decode(ts, mt, mixed)
    assert list(arrays.rest) == [11]
    assert list(arrays.index) == [i for i in range(len(mixed)) if i != 11]
    for k, i in enumerate(arrays.index):
        _same(ts, mt, mixed[i], arrays, k)
    assert [v for v, _ in arrays.groups("header.frame_id")] == ["", "lab"]


def test_sequences_of_another_length_are_not_mixed() -> None:
    """A record with fewer positions: a field whose length changes is not given as one
    array, and no value is shifted into another record's columns.
    """
    ts, raws = _joint_states()
    mt = "sensor_msgs/msg/JointState"
    short = ts.deserialize_cdr(raws[3], mt)
    short.name, short.position = short.name[:2], short.position[:2]
    short.velocity, short.effort = short.velocity[:2], short.effort[:2]
    arrays = ca.decode(ts, mt, [*raws[:5], bytes(ts.serialize_cdr(short, mt)), *raws[5:]])
    assert "position" not in arrays.fields
    assert len(arrays) == 41
    assert not arrays.rest.size
    assert "header.stamp.sec" in arrays.fields


def _mutate(raws: list[bytes], edits: list[tuple[int, int, int, int]]) -> list[bytes]:
    out = [bytearray(r) for r in raws]
    for kind, i, pos, byte in edits:
        r = out[i % len(out)]
        if not r:
            continue
        if kind == 0:
            r[pos % len(r)] = byte  # overwrite a byte
        elif kind == 1:
            del r[pos % len(r):]  # truncate
        elif kind == 2:
            r += bytes([byte]) * (pos % 12)  # trailing bytes
        elif len(r) > 1:  # a record truncated to one byte has no flag left to flip
            r[1] = byte & 1  # endianness flag
    return [bytes(r) for r in out]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          derandomize=True, database=None)  # the same examples every run; bench/fuzz.py varies
@given(st.lists(st.tuples(st.integers(0, 3), st.integers(0, 39), st.integers(0, 400),
                          st.integers(0, 255)), min_size=1, max_size=6))
@pytest.mark.slow
def test_corrupted_records_are_never_decoded_wrong(edits: list[tuple[int, int, int, int]]
                                                   ) -> None:
    """Whatever was broken: a record decoded at array speed is one rosbags decodes to the
    same values; every other record is left in ``rest`` (for rosbags to decode or reject).
    """
    ts, raws = _joint_states()
    mt = "sensor_msgs/msg/JointState"
    bad = _mutate(raws, edits)
    arrays = ca.decode(ts, mt, bad)
    assert sorted([*arrays.index, *arrays.rest]) == list(range(len(bad)))
    for k, i in enumerate(arrays.index):
        _same(ts, mt, bad[i], arrays, k)


def test_wrench_fields_are_columns() -> None:
    rt = next(r for r in read_topics(ROOT / "bags" / "walk_5kmh", ["/forceplate/left/wrench"]))
    arrays = rt.decode()
    msg = rt.message(17).msg
    assert arrays.fields["wrench.force.z"][17] == msg.wrench.force.z
    assert arrays.fields["wrench.torque.x"].shape == (len(rt),)
    ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    assert arrays.stamps_ns()[17] == ns


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_encoded_topics_read_back_exactly(tmp_path: Path, storage: str) -> None:
    """Whole topics encoded from arrays (NaN, infinities, -0.0 among the values) are the
    bytes rosbags serializes message by message, and rosbags reads back every value.
    """
    from exo_io.bagio import open_writer, read_bag, set_floats, stamp_fields

    rng = np.random.default_rng(3)
    n, names = 50, [f"j{i}" for i in range(7)]
    values = {f: rng.normal(size=(n, 7)) for f in ("position", "velocity", "effort")}
    values["position"][3, 2], values["velocity"][4] = np.nan, -0.0
    values["effort"][5, 1] = np.inf
    t = 1.7e9 + np.cumsum(rng.uniform(1e-3, 2e-2, n))
    ns, stamp = stamp_fields(t)
    wrench = {f"wrench.{v}.{a}": rng.normal(size=n) for v in ("force", "torque") for a in "xyz"}
    with open_writer(tmp_path / "b", storage) as w:
        js = set_floats(w.new("sensor_msgs/msg/JointState"), **dict.fromkeys(values, np.zeros(7)))
        js.name = names
        raws = w.encoder("sensor_msgs/msg/JointState", js).encode(n, **stamp, **values)
        tmpl = w.new("geometry_msgs/msg/WrenchStamped")
        tmpl.header.frame_id = "plate_a"
        wraws = w.encoder("geometry_msgs/msg/WrenchStamped", tmpl).encode(n, **stamp, **wrench)
        for k in range(n):
            w.write_raw("/js", "sensor_msgs/msg/JointState", int(ns[k]), raws[k])
            w.write_raw("/w", "geometry_msgs/msg/WrenchStamped", int(ns[k]), wraws[k])
    got = {"/js": [], "/w": []}
    for m in read_bag(tmp_path / "b"):
        got[m.topic].append(m)
    assert [len(v) for v in got.values()] == [n, n]
    ts = get_ts()
    for k, m in enumerate(got["/js"]):
        assert m.log_ns == ns[k]
        assert list(m.msg.name) == names
        assert m.msg.header.stamp.sec * 10**9 + m.msg.header.stamp.nanosec == ns[k]
        for f, v in values.items():
            assert getattr(m.msg, f).tobytes() == v[k].tobytes(), f
        assert bytes(ts.serialize_cdr(m.msg, m.msgtype)) == raws[k]
    for k, m in enumerate(got["/w"]):
        assert m.msg.header.frame_id == "plate_a"
        for path, v in wrench.items():
            assert ca._value(m.msg, path) == v[k]
        assert bytes(ts.serialize_cdr(m.msg, m.msgtype)) == wraws[k]


def test_encoder_refuses_out_of_range_and_unknown_fields() -> None:
    ts = get_ts()
    enc = ca.Encoder(ts, "geometry_msgs/msg/WrenchStamped",
                     ts.types["geometry_msgs/msg/WrenchStamped"](
                         ts.types["std_msgs/msg/Header"](
                             ts.types["builtin_interfaces/msg/Time"](0, 0), ""),
                         ts.types["geometry_msgs/msg/Wrench"](
                             ts.types["geometry_msgs/msg/Vector3"](0.0, 0.0, 0.0),
                             ts.types["geometry_msgs/msg/Vector3"](0.0, 0.0, 0.0))))
    with pytest.raises(ValueError, match="out of range"):
        enc.encode(2, **{"header.stamp.sec": np.array([0, 2**31])})
    with pytest.raises(KeyError):
        enc.encode(1, wrench=np.zeros(1))
