"""Helpers for the node tests: the demo config as a pipeline mapping, a lock-step bag replay."""

import copy
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from exo_ros import params

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "walk_5kmh"
CONFIG = ROOT / "config" / "demo.yaml"


def demo_raw() -> dict:
    """config/demo.yaml with the causal filter the live nodes run."""
    raw = copy.deepcopy(params.read_yaml(CONFIG))
    raw["kinematics"]["filter"] = "kalman"
    return raw


@pytest.fixture
def demo_config() -> dict:
    """:func:`demo_raw` as a fixture."""
    return demo_raw()


def collect(node, outputs: dict) -> dict:
    """Subscribe ``node`` to every ``topic: type`` of ``outputs`` (reliable, deep queue);
    returns ``topic -> list`` of the messages received.
    """
    from exo_ros.base import output_qos

    got: dict = {topic: [] for topic in outputs}
    for topic, cls in outputs.items():
        node.create_subscription(cls, topic, got[topic].append, output_qos(5000))
    return got


def by_name(msg, field: str):
    """A JointState-like message's ``field`` in ``COORDINATES`` order."""
    import numpy as np

    from exo_core.names import COORDINATES

    names = list(msg.name)
    return np.array([getattr(msg, field)[names.index(c)] for c in COORDINATES])


def spin_for(executor, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)


def spin_until(executor, done, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)
    return done()


def wait_matched(executor, publishers, timeout: float = 10.0) -> bool:
    """Spin until every publisher has a matched subscription (DDS discovery done)."""
    return spin_until(
        executor, lambda: all(p.get_subscription_count() > 0 for p in publishers), timeout
    )


def lockstep(executor, player, messages, consumers, timeout: float = 5.0) -> int:
    """Publish each message and spin until its consuming node counted it, so best-effort
    sensor subscriptions lose nothing. Returns the number of messages published.
    """
    n = 0
    for m in messages:
        node = consumers.get(m.topic)
        if node is None:
            continue
        before = node.stats.received[m.topic]
        player.publish(m)
        n += 1
        if not spin_until(
            executor, lambda node=node, m=m, b=before: node.stats.received[m.topic] > b, timeout
        ):
            raise AssertionError(f"{m.topic} message {n} never arrived")
    return n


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
