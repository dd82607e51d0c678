"""FrameJoin: the parts of an inverse-dynamics frame joined by stamp."""

from exo_pipeline.frames import MAX_PENDING, FrameJoin


def test_frames_complete_in_order_and_incomplete_ones_are_dropped():
    j = FrameJoin(("torques", "foot_r", "foot_l"))
    assert j.add("torques", 10, "t10") is None
    assert j.add("foot_r", 10, "r10") is None
    assert j.add("torques", 20, "t20") is None  # a later stamp on one topic: 10 still open
    assert j.add("foot_l", 10, "l10") == {"torques": "t10", "foot_r": "r10", "foot_l": "l10"}
    assert j.add("torques", 30, "t30") is None  # 20's plate parts never come (rejected)
    j.add("foot_r", 30, "r30")
    assert j.add("foot_l", 30, "l30") == {"torques": "t30", "foot_r": "r30", "foot_l": "l30"}
    assert (j.joined, j.dropped) == (2, 1)
    assert not j.pending


def test_a_silent_part_bounds_the_pending_frames():
    j = FrameJoin(("torques", "estimate"))
    for k in range(MAX_PENDING + 5):
        assert j.add("torques", k, k) is None
    assert len(j.pending) == MAX_PENDING
    assert j.dropped == 5
    assert min(j.pending) == 5  # the oldest went first
