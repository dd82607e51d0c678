"""exo_msgs_py.cdr: the hand-laid CDR decodes as rclpy's and rosbags' own (rclpy leaves junk in
the padding bytes, so the bytes are compared by length and content, not byte for byte).
"""

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")
from exo_msgs.msg import JointStateEstimate
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from exo_msgs_py.cdr import CdrError, NamedArraysCdr, decode_joint_state
from exo_msgs_py.typestore import get_typestore


def _same(raw: bytes, msg: object, msgtype: str) -> None:
    """``raw`` is ``msg``: same size as rclpy's bytes, same fields through rclpy and rosbags."""
    assert len(raw) == len(bytes(serialize_message(msg)))
    back = deserialize_message(raw, type(msg))
    fields = msg.get_fields_and_field_types()  # type: ignore[attr-defined]
    for f in fields:
        a, b = getattr(back, f), getattr(msg, f)
        if f == "header":
            assert (a.stamp.sec, a.stamp.nanosec, a.frame_id) == (
                b.stamp.sec,
                b.stamp.nanosec,
                b.frame_id,
            )
        elif fields[f] == "sequence<string>":
            assert list(a) == list(b)
        else:
            np.testing.assert_array_equal(np.asarray(a, float), np.asarray(b, float))
    bag = get_typestore().deserialize_cdr(raw, msgtype)
    assert list(bag.name) == list(msg.name)  # type: ignore[attr-defined]
    np.testing.assert_array_equal(bag.position, msg.position)  # type: ignore[attr-defined]

NAMES = ("pelvis_x", "pelvis_z", "pelvis_tilt", "hip_r", "knee_r", "ankle_r", "hip", "k", "a")


@pytest.mark.parametrize("frame_id", ["", "world", "abc"])
@pytest.mark.parametrize("n", [1, 2, 9])
def test_joint_state_bytes_equal_rclpy(frame_id, n):
    rng = np.random.default_rng(n)
    arrays = rng.normal(size=(3, n))
    arrays[2, 0] = math.nan
    msg = JointState(
        name=list(NAMES[:n]),
        position=arrays[0].tolist(),
        velocity=arrays[1].tolist(),
        effort=arrays[2].tolist(),
    )
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_123, 456_789_012
    msg.header.frame_id = frame_id
    raw = NamedArraysCdr(NAMES[:n], 3, frame_id).encode(1_700_000_123, 456_789_012, *arrays)
    _same(raw, msg, "sensor_msgs/msg/JointState")
    sec, nsec, names, position = decode_joint_state(raw)
    assert (sec, nsec, names) == (1_700_000_123, 456_789_012, NAMES[:n])
    assert np.array_equal(position, arrays[0])


def test_estimate_bytes_equal_rclpy():
    arrays = np.arange(54, dtype=float).reshape(6, 9) / 7
    fields = ("position", "velocity", "acceleration")
    fields += tuple(f + "_variance" for f in fields)
    msg = JointStateEstimate(name=list(NAMES), **dict(zip(fields, map(list, arrays), strict=True)))
    msg.header.stamp.sec = 3
    raw = NamedArraysCdr(NAMES, 6).encode(3, 0, *arrays)
    _same(raw, msg, "exo_msgs/msg/JointStateEstimate")


def test_encode_with_an_index_equals_reordered_arrays():
    arrays = np.arange(27, dtype=float).reshape(3, 9) / 3
    perm = np.array([8, 0, 7, 1, 6, 2, 5, 3, 4])
    enc = NamedArraysCdr(NAMES, 3)
    want = enc.encode(5, 6, *(a[perm] for a in arrays))
    assert enc.encode(5, 6, *arrays, index=perm) == want
    assert enc.encode(5, 6, *arrays) != want
    with pytest.raises(IndexError):
        enc.encode(5, 6, *(a[:5] for a in arrays), index=perm)
    with pytest.raises(ValueError, match="shape"):
        enc.encode(5, 6, arrays, *arrays[1:], index=perm)


def test_decode_reads_any_joint_state():
    """Other lengths than the names, empty arrays and long names decode as rclpy does."""
    for msg in (
        JointState(name=["a", "bb", "ccc"], position=[1.0, 2.0]),
        JointState(name=["hip_r"], position=[0.5], velocity=[1.0, 2.0, 3.0]),
        JointState(),
        JointState(name=["x" * 37], position=[math.inf]),
    ):
        msg.header.frame_id = "lab"
        _, _, names, position = decode_joint_state(bytes(serialize_message(msg)))
        assert names == tuple(msg.name)
        assert position.tolist() == list(msg.position)


def test_bad_bytes_raise():
    raw = bytes(serialize_message(JointState(name=["a"], position=[1.0])))
    with pytest.raises(CdrError):
        decode_joint_state(raw[:30])
    with pytest.raises(CdrError):
        decode_joint_state(b"\x00\x00" + raw[2:])  # big endian
    with pytest.raises(ValueError, match="arrays"):
        NamedArraysCdr(["a"], 3).encode(0, 0, np.zeros(1))


@pytest.mark.parametrize(
    ("activity", "a_phase", "subs", "fracs"),
    [
        ("walking", "walking", ("I", "initial_swing"), (0.25, math.nan)),
        ("unknown", "", ("unknown", "unknown"), (math.nan, math.nan)),
        ("sit_to_stand", "II", ("III", "mid_swing"), (0.0, 0.999)),
    ],
)
def test_gait_phase_bytes_decode_as_rclpy_and_rosbags(activity, a_phase, subs, fracs):
    """Every string length mod 4 and NaN floats, encoded into a cached layout: the fields
    come back through rclpy's and rosbags' deserializers exactly.
    """
    from exo_msgs.msg import GaitPhase

    from exo_msgs_py.cdr import GaitPhaseCdr

    legs, phases, strides = ("right", "left"), ("stance", "swing"), (1.1, math.nan)
    cdr = GaitPhaseCdr()
    cdr.encode(1, 2, activity, a_phase, 0.1, legs, phases, subs, (0.3, 0.4), (2.0, 3.0), 1.0)
    raw = cdr.encode(  # the cached layout, new values
        1_700_000_001, 999, activity, a_phase, 0.5, legs, phases, subs, fracs, strides, 107.5
    )
    assert len(cdr._layouts) == 1
    msg = GaitPhase(
        activity=activity, activity_phase=a_phase, activity_fraction=0.5, leg=list(legs),
        phase=list(phases), sub_phase=list(subs), cycle_fraction=list(fracs),
        stride_time=list(strides), cadence=107.5,
    )  # fmt: skip
    assert len(raw) == len(bytes(serialize_message(msg)))
    for back in (deserialize_message(raw, GaitPhase),
                 get_typestore().deserialize_cdr(raw, "exo_msgs/msg/GaitPhase")):  # fmt: skip
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (1_700_000_001, 999)
        assert (back.activity, back.activity_phase) == (activity, a_phase)
        assert [list(back.leg), list(back.phase), list(back.sub_phase)] == [
            list(legs), list(phases), list(subs)]  # fmt: skip
        np.testing.assert_array_equal(back.cycle_fraction, fracs)
        np.testing.assert_array_equal(back.stride_time, strides)
        assert (back.activity_fraction, back.cadence) == (0.5, 107.5)


def test_decode_wrench_reads_what_rclpy_writes_and_refuses_the_rest():
    from geometry_msgs.msg import WrenchStamped

    from exo_msgs_py.cdr import decode_wrench

    for frame in ("", "plate", "x" * 13):
        m = WrenchStamped()
        m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 12, 345_000_000, frame
        f, tq = m.wrench.force, m.wrench.torque
        f.x, f.y, f.z, tq.x, tq.y, tq.z = 1.5, -2.0, 700.25, 0.125, -3.0, math.pi
        raw = bytes(serialize_message(m))
        t, w = decode_wrench(raw)
        assert t == (12 * 1_000_000_000 + 345_000_000) * 1e-9
        assert w == (1.5, -2.0, 700.25, 0.125, -3.0, math.pi)
        with pytest.raises(CdrError):
            decode_wrench(raw[:20])
        with pytest.raises(CdrError):
            decode_wrench(b"\x00\x00" + raw[2:])  # big endian
