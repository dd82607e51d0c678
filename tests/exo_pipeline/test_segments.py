"""Filter segments: a clock jump or a stamp gap restarts the joint-state filter, and a
segment's first frames are withheld until the filter has settled.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from exo_core.names import COORDINATES, JOINTS
from exo_io.bagio import open_writer, read_bag
from exo_io.config import load_config
from exo_msgs_py import topics
from exo_pipeline.offline import process_bag
from exo_pipeline.steps import SETTLE_FACTOR, JointStateStep, TorqueGate
from exo_sensors.joint_filter import FilterSettings

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "bags" / "walk_5kmh"
JOINT_IDX = [COORDINATES.index(j) for j in JOINTS]


def _filterpy_settle_frames(s: FilterSettings, dt: float) -> int:
    """Frames before a filterpy KalmanFilter (the same model, started as the bank starts a
    coordinate) has var(qdd) within SETTLE_FACTOR of its own steady state.
    """

    def new() -> KalmanFilter:
        kf = KalmanFilter(dim_x=3, dim_z=1)
        kf.F = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        kf.H = np.array([[1.0, 0.0, 0.0]])
        kf.R = np.array([[s.noise_std**2]])
        kf.Q = Q_continuous_white_noise(3, dt, s.jerk_psd)
        kf.P = np.diag([s.noise_std**2, 1e2, 1e4])
        return kf

    kf = new()
    for _ in range(20000):
        kf.predict()
        kf.update(np.array([0.0]))
    steady = kf.P[2, 2]
    kf = new()
    for k in range(1, 10000):
        kf.predict()
        kf.update(np.array([0.0]))
        if kf.P[2, 2] <= SETTLE_FACTOR * steady:
            return k
    raise AssertionError("never settled")


@pytest.mark.slow
@pytest.mark.parametrize("rate", [100.0, 1000.0])
def test_settling_matches_an_independent_filter(rate: float) -> None:
    s = FilterSettings(method="kalman")
    step, gate = JointStateStep(s), TorqueGate(s)
    flags = [gate(step.step(k / rate, np.zeros(len(COORDINATES)))) for k in range(400)]
    expected = _filterpy_settle_frames(s, 1.0 / rate)
    assert flags.index(True) == expected
    assert all(flags[expected:])
    assert gate.unsettled == gate.frames == expected


def test_gap_and_jump_start_segments() -> None:
    step = JointStateStep(FilterSettings(method="kalman", max_gap=0.25))
    z = np.zeros(len(COORDINATES))
    for k in range(50):
        step.step(k * 0.01, z)
    step.step(0.49 + 0.2, z)  # a 0.2 s gap: bridged
    step.step(0.69 + 0.3, z)  # 0.3 s: a new segment
    step.step(1.0, z, restart="clock jumped back (9 samples rejected before)")
    assert [seg.reason.split(" ")[0] for seg in step.segments] == ["start", "stamp", "clock"]
    assert [seg.index for seg in step.segments] == [0, 51, 52]


def _shifted(src: Path, out: Path, at: float, shift: float, drop: tuple[float, float] | None
             ) -> None:
    """``src`` with every stamp from ``at`` on moved by ``shift`` s (a clock jump), or the
    kinematic frames inside ``drop`` left out (a stall).
    """
    with open_writer(out) as w:
        for m in read_bag(src):
            t = m.stamp
            if drop and m.topic == topics.JOINT_STATES_MEASURED and drop[0] <= t < drop[1]:
                continue
            if t >= at:
                t += shift
            w.write(m.topic, m.msgtype, t, m.msg, log_t=m.log_ns * 1e-9)


@pytest.mark.slow
def test_clock_jump_back_is_not_spliced(tmp_path: Path) -> None:
    """Issue 19's row "clock jumps back 2 s": the data stamped before the stream's time are
    rejected and counted, the filter restarts where the stream resumes, and no torque
    comes from differentiating across the splice (the hip_l peak was -74.6 N m, clean -33.7).
    """
    cfg = load_config(ROOT / "config" / "demo.yaml")
    _shifted(DEMO, tmp_path / "jump", at=5.0, shift=-2.0, drop=None)
    clean = process_bag(DEMO, cfg, None, show_progress=False)
    bad = process_bag(tmp_path / "jump", cfg, None, show_progress=False)
    js = topics.JOINT_STATES_MEASURED
    # the frames recorded at 5.00-6.99 s are stamped 3.00-4.99 s, before the stream's time
    # (4.99 s): 200 rejected, those more than 0.5 s back named a clock jump
    assert bad.stats.n_rejected(js) == 200
    assert bad.stats.rejected[js]["clock jumped back (stamp before the stream's time)"] == 149
    notes = "\n".join(bad.notes)
    assert "filter segment from 5.0" in notes
    assert "clock jumped back" in notes
    # Every torque after the restart is a clean frame's torque 2 s later in the recording,
    # up to the smoother's edge: peaks stay within the clean run's (no splice spike).
    peak = np.abs(bad.tau[:, JOINT_IDX]).max(axis=0)
    clean_peak = np.abs(clean.tau[:, JOINT_IDX]).max(axis=0)
    assert np.all(peak <= 1.1 * clean_peak), (peak, clean_peak)


@pytest.mark.slow
def test_stall_longer_than_max_gap_restarts(tmp_path: Path) -> None:
    cfg = load_config(ROOT / "config" / "demo.yaml")
    _shifted(DEMO, tmp_path / "stall", at=1e9, shift=0.0, drop=(4.0, 4.5))
    res = process_bag(tmp_path / "stall", cfg, None, show_progress=False)
    notes = "\n".join(res.notes)
    assert "filter segment from 4.500 s: stamp gap of 0.510 s" in notes
    clean = process_bag(DEMO, cfg, None, show_progress=False)
    peak = np.abs(res.tau[:, JOINT_IDX]).max(axis=0)
    assert np.all(peak <= 1.1 * np.abs(clean.tau[:, JOINT_IDX]).max(axis=0))


def _hip_r_missing(src: Path, out: Path, start: float, end: float) -> None:
    """``src`` with hip_r's position NaN in the measured joint states from start to end."""
    with open_writer(out) as w:
        for m in read_bag(src):
            if m.topic == topics.JOINT_STATES_MEASURED and start <= m.stamp < end:
                names = list(m.msg.name)
                pos = np.array(m.msg.position, float)
                pos[names.index("hip_r")] = np.nan
                m.msg.position = pos
            w.write(m.topic, m.msgtype, m.stamp, m.msg, log_t=m.log_ns * 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["kalman", "rts"])
def test_a_long_gap_gives_no_torque_not_an_extrapolated_one(tmp_path: Path, method: str) -> None:
    """Issue 19's row "hip_r NaN for 1 s": the ankle_l peak was 306 N m (clean 123), from a
    hip angle extrapolated for a second. Now the frames whose hip angle std passes 2 deg get
    no torque (NaN, warned about) and the rest keep the clean run's range.
    """
    import dataclasses

    cfg = load_config(ROOT / "config" / "demo.yaml")
    cfg = dataclasses.replace(cfg, filter=dataclasses.replace(cfg.filter, method=method))
    _hip_r_missing(DEMO, tmp_path / "gap", 4.0, 5.0)
    clean = process_bag(DEMO, cfg, None, show_progress=False)
    res = process_bag(tmp_path / "gap", cfg, None, show_progress=False)
    t = np.array([e.t for e in res.estimates])
    nan = ~np.isfinite(res.tau).all(axis=1)
    assert nan.any()
    settle = _filterpy_settle_frames(cfg.filter, 0.01) * 0.01
    start = t < t[0] + settle - 1e-9
    if method == "kalman":  # the causal filter's start-up frames get no torque either
        assert np.all(nan[start])
    # else only in the gap, and (causal filter) while hip_r settles again after it
    late = t[nan & ~start]
    assert np.all((late >= 4.0) & (late < 5.0 + settle))
    assert any("frames without torques" in n and "hip_r" in n for n in res.notes)
    peak = np.nanmax(np.abs(res.tau[:, JOINT_IDX]), axis=0)
    clean_peak = np.nanmax(np.abs(clean.tau[:, JOINT_IDX]), axis=0)
    print(method, "clean", clean_peak.round(1))
    assert np.all(peak <= 1.1 * clean_peak), peak
    print(method, int(nan.sum()), "frames without torques;", peak.round(1))
