"""Publication-sequence gap counting (no DDS: the numbers a take would carry)."""

from exo_pipeline.steps import InputStats
from exo_ros.sequence import GAP, RESTARTED, SEVERAL_WRITERS, SequenceGaps

TOPIC = "/imu/pelvis"


def _gaps(seqs, writers=lambda: 1):
    stats = InputStats()
    gaps = SequenceGaps(stats, TOPIC, writers)
    for s in seqs:
        gaps.observe(s)
    return stats


def test_one_writer_gaps_counted_from_the_first_sample_seen():
    st = _gaps([40, 41, 45, 46, 50])  # 1-39 predate the match: not counted
    assert st.rejected[TOPIC] == {GAP: 3 + 3}
    assert not st.notes


def test_missing_numbers_and_restart():
    st = _gaps([1, 2, None, 3, 1, 2, 4])  # None: no number given; 1 after 3: a new writer
    assert st.rejected[TOPIC] == {GAP: 1}
    assert st.notes == {f"{TOPIC}: {RESTARTED}": 1}


def test_several_writers_are_noted_not_counted_and_one_again_is_a_new_baseline():
    n = {"writers": 2}
    stats = InputStats()
    gaps = SequenceGaps(stats, TOPIC, lambda: n["writers"])
    for s in (1, 1, 2, 2, 3):  # two writers interleaved: breaks at the 2nd and 4th
        gaps.observe(s)
    assert not stats.rejected[TOPIC]
    assert stats.notes == {f"{TOPIC}: {SEVERAL_WRITERS}": 2}
    n["writers"] = 1
    for s in (10, 11, 13):  # the first break after is the baseline, the next one counts
        gaps.observe(s)
    assert stats.rejected[TOPIC] == {GAP: 1}
