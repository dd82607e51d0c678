"""The live process's garbage-collector timing and start-up freeze."""

from __future__ import annotations

import gc

from exo_ros import gc_pauses
from exo_ros.gc_pauses import GcPauses, freeze_startup
from exo_ros.joint_state_node import JointStateNode


def test_collections_are_counted_and_timed_per_generation():
    pauses = GcPauses().install()
    try:
        gc.collect(0)
        gc.collect(2)
        gc.collect(2)
    finally:
        pauses.remove()
    assert pauses.count[0] >= 1
    assert pauses.count[2] >= 2
    assert pauses.longest_s[2] > 0.0
    assert pauses.total_s >= pauses.longest_s[2]
    counted = list(pauses.count)
    gc.collect(2)  # removed: no longer counted
    assert pauses.count == counted
    assert not pauses.installed


def test_freeze_startup_reported_in_node_health(rclpy_context, demo_config):
    node = JointStateNode(demo_config, context=rclpy_context)
    try:
        frozen = freeze_startup()
        assert frozen == gc.get_freeze_count() > 10_000  # the imports and the node
        arr = node.publish_diagnostics()
    finally:
        gc.unfreeze()
        gc_pauses.PROCESS.remove()
        node.destroy_node()
    health = {kv.key: kv.value for kv in arr.status[1].values}
    assert health["gc frozen objects"] == str(frozen)
    assert health["gc collections (gen 0/1/2)"].count("/") == 2
