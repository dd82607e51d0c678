"""Helpers for the node tests: exo's pytest plugin (``exo_ros.pytest_plugin``) under the names
these tests use.
"""

from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from exo_ros.pytest_plugin import (
    by_name,
    collect,
    demo_config,
    lockstep,
    spin_for,
    spin_until,
    wait_matched,
)

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "walk_5kmh"
CONFIG = ROOT / "config" / "demo.yaml"
demo_raw = demo_config
"""config/demo.yaml with the causal filter the live nodes run."""

__all__ = ["BAG", "CONFIG", "by_name", "collect", "demo_raw", "feed_in_lockstep", "lockstep",
           "spin_for", "spin_until", "torque_suite", "wait_matched"]


def torque_suite(raw: dict, driver_name: str):
    """A fresh context with the joint-state and inverse-dynamics nodes composed on one executor
    (the plate timeout long enough for a slow machine) and a driver node on it:
    ``(context, suite, driver)``; the caller closes them.
    """
    import rclpy
    from rclpy.context import Context

    from exo_ros.suite import Suite

    ctx = Context()
    rclpy.init(context=ctx)
    suite = Suite(raw, ctx, "events", only=("joint_state", "inverse_dynamics"))
    suite.nodes[1].plate_timeout = 30.0  # wait for data, however slow the machine
    driver = rclpy.create_node(driver_name, context=ctx)
    suite.executor.add_node(driver)
    return ctx, suite, driver


def feed_in_lockstep(suite, driver, bag, cfg) -> None:
    """Publish a bag's measured joint states and plate wrenches into the suite's joint-state
    and inverse-dynamics nodes (``suite.nodes``), each message once its node counted the last.
    """
    from exo_msgs_py import topics
    from exo_ros.play import Player, read_raw

    joint, dyn = suite.nodes
    consumers = {topics.JOINT_STATES_MEASURED: joint}
    consumers.update({topics.forceplate_wrench(p): dyn for p in cfg.plates})
    messages = [m for m in read_raw(bag) if m.topic in consumers]
    player = Player(driver)
    first = {m.topic: m for m in messages}
    pubs = [player.publisher(m.topic, m.msgtype) for m in first.values()]
    assert wait_matched(suite.executor, [*set(pubs), dyn.pub])
    lockstep(suite.executor, player, messages, consumers)


@pytest.fixture(name="demo_config")
def demo_config_fixture(exo_config: dict) -> dict:
    """The plugin's ``exo_config``: :func:`demo_raw` as a fixture."""
    return exo_config


@pytest.fixture
def live():
    """The helpers above, as a fixture (test modules cannot import conftest)."""
    import types

    return types.SimpleNamespace(
        BAG=BAG,
        CONFIG=CONFIG,
        spin_for=spin_for,
        spin_until=spin_until,
        wait_matched=wait_matched,
        lockstep=lockstep,
    )
