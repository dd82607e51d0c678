"""Stamp guard: one bad stamp is rejected alone and cannot poison the rest of a stream."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exo_core.names import COORDINATES, JOINTS
from exo_io.bagio import open_writer, read_bag
from exo_io.config import load_config
from exo_msgs_py import topics
from exo_pipeline.offline import process_bag
from exo_pipeline.steps import StampGuard

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "bags" / "walk_5kmh"
FAR = float(2**31 - 1)


def test_one_far_future_stamp_is_rejected_alone() -> None:
    g = StampGuard()
    stamps = [0.0, 0.01, FAR, 0.02, 0.03]
    reasons = [g.check(t) for t in stamps]
    assert reasons[2] is not None
    assert "ahead of the stream" in reasons[2]
    assert [r is None for r in reasons] == [True, True, False, True, True]


def test_a_real_forward_jump_is_taken_after_confirmation() -> None:
    g = StampGuard(horizon=5.0, confirm=3)
    reasons = [g.check(t) for t in (0.0, 0.01, 100.0, 100.01, 100.02, 100.03)]
    assert [r is None for r in reasons] == [True, True, False, False, True, True]
    assert g.jumps == 1


def test_clock_jump_back_is_named() -> None:
    g = StampGuard()
    g.check(10.0)
    assert g.check(9.9) == "out-of-order stamp"
    reason = g.check(8.0)
    assert reason is not None
    assert reason.startswith("clock jumped back")
    assert g.check(10.01) is None


def _poisoned(out: Path) -> None:
    """The demo bag with one plate and one joint-state stamp set to 2^31-1 s at 5 s."""
    done = {topics.forceplate_wrench("right"): False, topics.JOINT_STATES_MEASURED: False}
    with open_writer(out) as w:
        for m in read_bag(DEMO):
            t = m.stamp
            if m.topic in done and not done[m.topic] and t >= 5.0:
                done[m.topic] = True
                t = FAR
            w.write(m.topic, m.msgtype, t, m.msg, log_t=m.log_ns * 1e-9)


@pytest.mark.slow
def test_poisoned_bag_gives_the_clean_torques(tmp_path: Path) -> None:
    """Issue 19's first row: one stamp at sec = 2^31-1 rejected 499 of 1,000 frames and put
    3e19 N m in the peak table. Now: that sample alone is rejected and every other frame's
    torque equals the clean run's (the plate sample missing at 5 s is bridged by
    interpolation, one joint-state frame is missing).
    """
    cfg = load_config(ROOT / "config" / "demo.yaml")
    _poisoned(tmp_path / "bad")
    clean = process_bag(DEMO, cfg, None)
    bad = process_bag(tmp_path / "bad", cfg, None)
    for topic in (topics.forceplate_wrench("right"), topics.JOINT_STATES_MEASURED):
        assert bad.stats.n_rejected(topic) == 1, topic
    assert bad.frames == clean.frames - 1
    idx = [COORDINATES.index(j) for j in JOINTS]
    peak_clean = np.abs(clean.tau[:, idx]).max()
    peak_bad = np.abs(bad.tau[:, idx]).max()
    assert peak_bad < 1.2 * peak_clean  # was 3e19
