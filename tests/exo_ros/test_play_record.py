"""``exo play`` and ``exo record``: raw CDR replay with timing, loops, /clock; recording."""

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from exo_io.bagio import read_bag  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_msgs_py.typestore import get_typestore  # noqa: E402
from exo_ros.play import Player, play, read_raw, shift_stamp  # noqa: E402
from exo_ros.record import Recorder  # noqa: E402


def test_shift_stamp(live):
    m = next(read_raw(live.BAG, [topics.JOINT_STATES_MEASURED]))
    ts = get_typestore()
    before = ts.deserialize_cdr(m.raw, m.msgtype)
    after = ts.deserialize_cdr(shift_stamp(m, 1_500_000_000), m.msgtype)
    assert (after.header.stamp.sec, after.header.stamp.nanosec) == (
        before.header.stamp.sec + 1,
        before.header.stamp.nanosec + 500_000_000,
    )
    assert np.array_equal(after.position, before.position)
    assert shift_stamp(m, 0) == m.raw


class _FakePlayer:
    def __init__(self):
        self.sent = []

    def publish(self, m, offset=0):
        self.sent.append((m.log_ns + offset, m))


def test_play_timing_and_loop(live):
    fake, sleeps = _FakePlayer(), []
    n = play(fake, live.BAG, rate=4.0, topics=[topics.JOINT_STATES_MEASURED], sleep=sleeps.append)
    assert n == 1000
    # sleep() is a no-op here, so the last wait is the whole bag span over the rate.
    assert abs(max(sleeps) - 9.99 / 4) < 0.1
    fake = _FakePlayer()
    n = play(
        fake,
        live.BAG,
        rate=0,
        loop=True,
        topics=[topics.JOINT_STATES_MEASURED],
        should_stop=lambda: len(fake.sent) >= 1500,
    )
    assert n == 1500
    times = np.array([t for t, _ in fake.sent])
    assert np.all(np.diff(times) > 0)  # the second lap continues the first
    assert times[1000] - times[999] == 10_000_000


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_record_what_play_publishes(rclpy_context, live, tmp_path, storage):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import ReliabilityPolicy

    executor = SingleThreadedExecutor(context=rclpy_context)
    src = rclpy.create_node("exo_test_play", context=rclpy_context)
    dst = rclpy.create_node("exo_test_record", context=rclpy_context)
    executor.add_node(src)
    executor.add_node(dst)
    wanted = [topics.JOINT_STATES_MEASURED, topics.forceplate_wrench("left")]
    messages = list(read_raw(live.BAG, wanted))[:300]
    player = Player(src, clock=True)
    pubs = [player.publisher(m.topic, m.msgtype) for m in messages[:20]]
    out = tmp_path / "rec"
    rec = Recorder(dst, wanted, out, storage)
    try:
        assert live.spin_until(executor, lambda: len(rec.counts) == 2)
        assert live.wait_matched(executor, set(pubs))
        # Reliable both ways (the recorder matches the player's reliable publishers) with
        # queues of 1000 on both sides for these 300 messages: nothing can be dropped or
        # overwritten, so no pacing; the wait below is for an exact count.
        reliable = ReliabilityPolicy.RELIABLE
        assert all(p.qos_profile.reliability == reliable for p in pubs)
        assert all(s.qos_profile.reliability == reliable for s in dst.subscriptions)
        assert min(player.depth, 1000) >= len(messages)
        for m in messages:
            player.publish(m)
        assert live.spin_until(executor, lambda: sum(rec.counts.values()) == len(messages), 30.0)
    finally:
        rec.close()
        executor.shutdown()
        src.destroy_node()
        dst.destroy_node()
    back = list(read_bag(out))
    # Per topic in publication order; across topics the bag has the receive order, which the
    # executor's turn between the two subscriptions may swap under load.
    back = sorted(back, key=lambda b: wanted.index(b.topic))
    messages = sorted(messages, key=lambda m: wanted.index(m.topic))
    assert [b.topic for b in back] == [m.topic for m in messages]
    ts = get_typestore()
    for b, m in zip(back, messages, strict=True):
        orig = ts.deserialize_cdr(m.raw, m.msgtype)
        h, o = b.msg.header, orig.header
        assert (h.stamp.sec, h.stamp.nanosec, h.frame_id) == (
            o.stamp.sec,
            o.stamp.nanosec,
            o.frame_id,
        )
    assert player.sent[topics.JOINT_STATES_MEASURED] + player.sent[
        topics.forceplate_wrench("left")
    ] == len(messages)
