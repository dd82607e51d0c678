"""Inputs that cannot be right are flagged with their likely cause (issue 19's table)."""

from __future__ import annotations

from pathlib import Path

import pytest

from exo_io.bagio import open_writer, read_bag
from exo_io.config import load_config, parse_config, read_yaml_mapping
from exo_msgs_py import topics
from exo_pipeline.offline import process_bag

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "bags" / "walk_5kmh"
CONFIG = ROOT / "config" / "demo.yaml"


def _scaled_plates(out: Path, factor: float) -> None:
    with open_writer(out) as w:
        for m in read_bag(DEMO):
            if topics.forceplate_of_topic(m.topic):
                f, t = m.msg.wrench.force, m.msg.wrench.torque
                for v in (f, t):
                    v.x, v.y, v.z = v.x * factor, v.y * factor, v.z * factor
            w.write(m.topic, m.msgtype, m.stamp, m.msg, log_t=m.log_ns * 1e-9)


def _warnings(res: object) -> list[str]:
    return [n for n in res.notes if n.startswith("warning:")]  # type: ignore[attr-defined]


def test_clean_demo_bag_has_no_warning() -> None:
    assert _warnings(process_bag(DEMO, load_config(CONFIG), None)) == []


@pytest.mark.slow
def test_plate_forces_in_the_wrong_units_are_named(tmp_path: Path) -> None:
    _scaled_plates(tmp_path / "kN", 1000.0)  # issue 19: knee 45,000 N m and no warning
    notes = _warnings(process_bag(tmp_path / "kN", load_config(CONFIG), None))
    assert len(notes) == 2  # one per plate
    assert all("body weights" in n and "wrong units" in n for n in notes)


def test_wrong_subject_mass_is_named() -> None:
    raw = dict(read_yaml_mapping(CONFIG) or {})
    raw["subject"] = {**raw["subject"], "mass": 130.0}  # the bag's subject weighs 65 kg
    notes = _warnings(process_bag(DEMO, parse_config(raw), None))
    assert any("averages 0.50 body weights" in n and "subject.mass" in n for n in notes)


def test_angles_outside_anatomy_are_named() -> None:
    import numpy as np

    from exo_core.names import COORDINATES
    from exo_pipeline.plausibility import angle_warnings

    q = np.zeros((10, len(COORDINATES)))
    assert angle_warnings(q) == []
    q[:, COORDINATES.index("knee_r")] = np.deg2rad(1000.0)  # degrees read as radians
    (note,) = angle_warnings(q)
    assert note.startswith("knee_r: 10 frames outside -20..160 deg")


@pytest.mark.slow
def test_implausible_plate_samples_counted_or_rejected(tmp_path: Path) -> None:
    """Per sample, offline and live alike (``PlateBuffer``): a vertical force above 5 body
    weights is counted as a note and used (``grf.implausible: warn``) or rejected.
    """
    from exo_sensors.imu_model import GRAVITY

    _scaled_plates(tmp_path / "kN", 1000.0)
    limit = 5.0 * 65.0 * GRAVITY
    # the samples above the limit, counted from the bag itself
    over = {
        m.topic: 0 for m in read_bag(tmp_path / "kN") if topics.forceplate_of_topic(m.topic)
    }
    for m in read_bag(tmp_path / "kN"):
        if topics.forceplate_of_topic(m.topic) and abs(m.msg.wrench.force.z) > limit:
            over[m.topic] += 1
    assert all(n > 0 for n in over.values())
    warned = process_bag(tmp_path / "kN", load_config(CONFIG), None)
    for topic, n in over.items():
        notes = [c for k, c in warned.stats.notes.items() if k.startswith(topic)]
        assert notes == [n]
        assert warned.stats.n_rejected(topic) == 0
    raw = dict(read_yaml_mapping(CONFIG) or {})
    raw["grf"] = {**raw.get("grf", {}), "implausible": "reject"}
    rejected = process_bag(tmp_path / "kN", parse_config(raw), None)
    for topic, n in over.items():
        assert rejected.stats.n_rejected(topic) == n
        assert rejected.stats.used[topic] + n == rejected.stats.received[topic]


def _knee_in_degrees(out: Path, t0: float, t1: float) -> int:
    """The demo bag with ``knee_r`` written in degrees from ``t0`` to ``t1`` s; returns how
    many of those samples then read (as radians) outside -20..160 deg.
    """
    import math

    import numpy as np

    outside = 0
    with open_writer(out) as w:
        for m in read_bag(DEMO):
            if m.topic == topics.JOINT_STATES_MEASURED and t0 <= m.stamp < t1:
                pos = list(m.msg.position)
                k = list(m.msg.name).index("knee_r")
                pos[k] = math.degrees(pos[k])
                outside += not -20.0 <= math.degrees(pos[k]) <= 160.0
                m.msg.position = np.asarray(pos, np.float64)
            w.write(m.topic, m.msgtype, m.stamp, m.msg, log_t=m.log_ns * 1e-9)
    return outside


def test_measured_angles_outside_anatomy_warned_or_rejected(tmp_path: Path) -> None:
    """A joint-state sample with an angle outside the anatomical range is used and warned
    about (``kinematics.implausible: warn``, the default) or rejected whole (``reject``).
    """
    n = _knee_in_degrees(tmp_path / "deg", 3.0, 4.0)
    assert 50 <= n <= 100  # most of the second's knee angles, read as radians, leave the range
    topic = topics.JOINT_STATES_MEASURED
    warned = process_bag(tmp_path / "deg", load_config(CONFIG), None)
    assert warned.stats.n_rejected(topic) == 0
    assert any(w.startswith("warning: knee_r: ") for w in _warnings(warned))
    raw = dict(read_yaml_mapping(CONFIG) or {})
    raw["kinematics"] = {**raw.get("kinematics", {}), "implausible": "reject"}
    rejected = process_bag(tmp_path / "deg", parse_config(raw), None)
    st = rejected.stats
    assert st.n_rejected(topic) == n
    assert st.used[topic] + n == st.received[topic] == warned.stats.received[topic]
    reasons = [k for k in st.rejected[topic] if "knee_r outside -20..160 deg" in k]
    assert reasons


def test_joint_input_bulk_and_per_sample_reject_alike() -> None:
    """``parse_many`` (the offline bulk path) rejects the same samples as ``parse``."""
    import numpy as np

    from exo_core.names import COORDINATES
    from exo_pipeline.steps import InputStats, JointInput

    rng = np.random.default_rng(3)
    pos = rng.uniform(-0.3, 0.3, (200, len(COORDINATES)))
    pos[50:60, COORDINATES.index("hip_l")] = 3.0  # 172 deg
    pos[120, COORDINATES.index("ankle_r")] = -1.3  # -74.5 deg
    t = np.arange(200) * 0.01
    one, bulk = InputStats(), InputStats()
    a = JointInput("/j", one, reject_implausible=True)
    kept = [a.parse(tk, COORDINATES, p) is not None for tk, p in zip(t, pos, strict=True)]
    ts, z, _ = JointInput("/j", bulk, reject_implausible=True).parse_many(t, COORDINATES, pos)
    assert sum(kept) == ts.size == z.shape[0] == 189
    assert one.n_rejected("/j") == bulk.n_rejected("/j") == 11
    assert dict(one.rejected["/j"]) == dict(bulk.rejected["/j"])
    clean = InputStats()
    ts, _, _ = JointInput("/j", clean).parse_many(t, COORDINATES, pos)  # warn: all used
    assert ts.size == 200
    assert clean.n_rejected("/j") == 0


def _imu_variant(out: Path, seg: str, gyro: float = 1.0, accel: float = 1.0,
                 t0: float = 0.0, t1: float = 1e9) -> list:
    """The IMU demo bag with one sensor's gyro and accelerations scaled from ``t0`` to
    ``t1`` s; returns those samples' scaled (gyro, accel) norms.
    """
    import numpy as np

    norms = []
    with open_writer(out) as w:
        for m in read_bag(ROOT / "bags" / "imu_walk_5kmh"):
            if m.topic == topics.imu(seg) and t0 <= m.stamp < t1:
                g, a = m.msg.angular_velocity, m.msg.linear_acceleration
                g.x, g.y, g.z = g.x * gyro, g.y * gyro, g.z * gyro
                a.x, a.y, a.z = a.x * accel, a.y * accel, a.z * accel
                norms.append((float(np.linalg.norm([g.x, g.y, g.z])),
                              float(np.linalg.norm([a.x, a.y, a.z]))))
            w.write(m.topic, m.msgtype, m.stamp, m.msg, log_t=m.log_ns * 1e-9)
    return norms


@pytest.mark.slow
def test_imu_samples_outside_their_ranges_warned_or_rejected(tmp_path: Path) -> None:
    """A gyro in deg/s (x 57.3) for 1 s: each sample above 40 rad/s is noted and used, or
    rejected with ``kinematics.implausible: reject``; a sensor reading in g is named.
    """
    import math

    from exo_pipeline.plausibility import MAX_GYRO
    from exo_sensors.imu_model import GRAVITY

    norms = _imu_variant(tmp_path / "degs", "shank_r", gyro=math.degrees(1.0), t0=2.0, t1=3.0)
    fast = sum(g > MAX_GYRO for g, _ in norms)  # counted from the bag itself
    assert 0 < fast < len(norms)
    cfg_path = ROOT / "config" / "imu_walk.yaml"
    topic = topics.imu("shank_r")
    warned = process_bag(tmp_path / "degs", load_config(cfg_path), None)
    noted = [c for k, c in warned.stats.notes.items() if k.startswith(f"{topic}: angular")]
    assert noted == [fast]
    assert warned.stats.n_rejected(topic) == 0
    raw = dict(read_yaml_mapping(cfg_path) or {})
    raw["kinematics"] = {**raw.get("kinematics", {}), "implausible": "reject"}
    rejected = process_bag(tmp_path / "degs", parse_config(raw), None)
    assert rejected.stats.n_rejected(topic) == fast
    assert rejected.stats.used[topic] + fast == rejected.stats.received[topic]
    _imu_variant(tmp_path / "g", "foot_l", accel=1.0 / GRAVITY)
    res = process_bag(tmp_path / "g", load_config(cfg_path), None)
    named = [k for k in res.stats.notes if "given in g instead of m/s^2" in k]
    assert len(named) == 1
    assert topics.imu("foot_l") in named[0]
