"""pytest plugin for testing ROS 2 code against the exo nodes in one process.

Installed with exo (entry point ``exo`` in ``pytest11``; ``-p no:exo`` turns it off). At start
it keeps DDS on 127.0.0.1 (:func:`exo_msgs_py.dds.configure_loopback`) and draws a random
``ROS_DOMAIN_ID`` (``EXO_TEST_DOMAIN_ID`` pins it; ini option ``exo_dds = off`` leaves DDS to
the environment). Fixtures:

* ``exo_ros_context``: an initialised rclpy ``Context`` of its own, shut down after the test.
* ``exo_config``: the shipped ``config/demo.yaml`` as a mapping, with the causal
  ``kinematics.filter: kalman`` the live nodes run (a fresh copy per test).
* ``exo_bag``: the bundled demo bag (``bags/walk_5kmh``, 10 s of walking with ground truth).
* ``exo_suite``: ``exo_suite(config=None, only=None, executor="events", direct=True)`` builds
  the exo nodes (:class:`exo_ros.suite.Suite`) on one in-process executor; closed after.
* ``exo_replay``: ``exo_replay(suite, bag=None, outputs=None, nodes=())`` feeds a bag's input
  topics into the suite in lock step (each message published once its consumer counted the
  previous one, so best-effort subscriptions lose nothing) and collects every output
  (:class:`Replay`); ``nodes`` (yours) join the suite's executor.

Helpers to import: :func:`spin_until`, :func:`spin_for`, :func:`by_name`, :func:`torques`,
:func:`assert_torques_close`, :func:`diagnostic_levels`, :func:`assert_diagnostics_ok`.
"""

from __future__ import annotations

import copy
import os
import random
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from exo_core import resources
from exo_core.names import COORDINATES, JOINTS
from exo_msgs_py import topics

DOMAIN_ENV = "EXO_TEST_DOMAIN_ID"
"""Pins the session's ROS domain (to reproduce a run); else a random one in 0-100."""
OK, WARN, ERROR, STALE = 0, 1, 2, 3
"""``diagnostic_msgs/DiagnosticStatus`` levels."""


# --------------------------------------------------------------------------- session set-up


def pytest_addoption(parser: pytest.Parser) -> None:
    """The ``exo_dds`` ini option."""
    parser.addini(
        "exo_dds",
        "loopback (default): Fast DDS on 127.0.0.1 and a random ROS_DOMAIN_ID for the session; "
        "off: leave DDS to the environment",
        default="loopback",
    )


def pytest_configure(config: pytest.Config) -> None:
    """Loopback DDS and a random domain, before any test can start rclpy."""
    mode = str(config.getini("exo_dds")).strip().lower()
    if mode == "off":
        config.stash[_HEADER] = "exo: DDS left to the environment (exo_dds = off)"
        return
    if mode != "loopback":
        raise pytest.UsageError(f"exo_dds = {mode!r}: choose loopback or off")
    from exo_msgs_py.dds import configure_loopback

    profile = configure_loopback()
    domain = int(os.environ.get(DOMAIN_ENV) or random.SystemRandom().randint(0, 100))
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    config.stash[_HEADER] = f"exo: ROS_DOMAIN_ID={domain}, Fast DDS profile {profile}"


def pytest_report_header(config: pytest.Config) -> list[str]:
    """The domain and profile in use."""
    return [config.stash.get(_HEADER, "")]


_HEADER = pytest.StashKey[str]()


# --------------------------------------------------------------------------- spinning


def spin_until(
    executor: Any, done: Callable[[], bool], timeout: float = 10.0, poll: float = 0.005
) -> bool:
    """Spin ``executor`` (``spin_once``) until ``done()`` or ``timeout`` s; return ``done()``."""
    end = time.monotonic() + timeout
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=poll)
    return done()


def spin_for(executor: Any, seconds: float) -> None:
    """Spin ``executor`` for ``seconds``."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)


def wait_matched(executor: Any, publishers: Iterable[Any], timeout: float = 10.0) -> bool:
    """Spin until every publisher has a matched subscription (DDS discovery done)."""
    pubs = list(publishers)
    return spin_until(executor, lambda: all(p.get_subscription_count() > 0 for p in pubs),
                      timeout)


def collect(node: Any, outputs: Mapping[str, type]) -> dict[str, list]:
    """Subscribe ``node`` to every ``topic: message class`` of ``outputs`` (reliable, deep
    queue); returns ``topic -> list`` of the messages received.
    """
    from exo_ros.base import output_qos

    got: dict[str, list] = {topic: [] for topic in outputs}
    for topic, cls in outputs.items():
        node.create_subscription(cls, topic, got[topic].append, output_qos(5000))
    return got


def lockstep(executor: Any, player: Any, messages: Iterable[Any],
             consumers: Mapping[str, Any], timeout: float = 5.0) -> int:
    """Publish each message (``exo_ros.play.Player``) and spin until its consuming node
    counted it (``node.stats.received``); messages of other topics are skipped. Returns the
    number published.

    Raises:
        AssertionError: if a message never arrives within ``timeout`` s.
    """
    n = 0
    for m in messages:
        node = consumers.get(m.topic)
        if node is None:
            continue
        before = node.stats.received[m.topic]
        player.publish(m)
        n += 1

        def arrived(node: Any = node, topic: str = m.topic, before: int = before) -> bool:
            return bool(node.stats.received[topic] > before)

        if not spin_until(executor, arrived, timeout):
            raise AssertionError(f"{m.topic} message {n} never arrived")
    return n


# --------------------------------------------------------------------------- assertions


def by_name(msg: Any, field: str, names: Sequence[str] = COORDINATES) -> Any:
    """A JointState-like message's ``field`` (``position``, ``effort``, ...) in ``names``
    order (default every coordinate), as a numpy array.
    """
    import numpy as np

    have = list(msg.name)
    return np.array([getattr(msg, field)[have.index(c)] for c in names])


def torques(msgs: Sequence[Any], joints: Sequence[str] = JOINTS) -> tuple[Any, Any]:
    """Stamps (s) and efforts (N m, one column per joint) of ``/exo/joint_torques`` messages."""
    import numpy as np

    from exo_ros.base import stamp_seconds

    t = np.array([stamp_seconds(m.header.stamp) for m in msgs])
    tau = np.array([by_name(m, "effort", joints) for m in msgs]).reshape(len(msgs), len(joints))
    return t, tau


def assert_torques_close(msgs: Sequence[Any], t_ref: Any, tau_ref: Any, atol: float,
                         joints: Sequence[str] = JOINTS) -> None:
    """Every torque message matches the reference at its stamp within ``atol`` N m
    (NaN where the reference has NaN); the stamps must be the reference's (to 1 us).
    """
    import numpy as np

    t, tau = torques(msgs, joints)
    ref_t = np.asarray(t_ref, float)
    k = np.searchsorted(ref_t, t - 5e-7)
    assert np.all(k < ref_t.size), "torque stamps beyond the reference"
    assert np.allclose(ref_t[k], t, rtol=0.0, atol=1e-6), "torque stamps not in the reference"
    ref = np.asarray(tau_ref, float)[k]
    assert np.array_equal(np.isnan(tau), np.isnan(ref)), "NaN torques differ"
    err = np.abs(np.nan_to_num(tau - ref))
    worst = dict(zip(joints, err.max(axis=0, initial=0.0).round(6).tolist(), strict=True))
    assert err.max(initial=0.0) <= atol, f"max |torque - reference| per joint {worst} > {atol}"


def diagnostic_levels(msgs: Iterable[Any]) -> dict[str, int]:
    """The worst level (0 OK, 1 WARN, 2 ERROR, 3 STALE) each status name reached in
    ``/diagnostics`` arrays.
    """
    worst: dict[str, int] = {}
    for arr in msgs:
        for s in arr.status:
            level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
            worst[s.name] = max(worst.get(s.name, 0), level)
    return worst


def assert_diagnostics_ok(msgs: Sequence[Any], max_level: int = OK,
                          names: Iterable[str] | None = None) -> None:
    """At least one ``/diagnostics`` array arrived, and no status (or none of ``names``) went
    above ``max_level``.
    """
    assert msgs, "no /diagnostics received"
    levels = diagnostic_levels(msgs)
    wanted = set(levels) if names is None else set(names)
    assert wanted <= set(levels), f"no status for {sorted(wanted - set(levels))}"
    bad = {n: lv for n, lv in levels.items() if n in wanted and lv > max_level}
    messages = {s.name: s.message for arr in msgs for s in arr.status if s.name in bad}
    assert not bad, f"statuses above level {max_level}: {bad} ({messages})"


# --------------------------------------------------------------------------- replay


def exo_outputs() -> dict[str, type]:
    """Every output topic of the exo nodes and its message class."""
    from diagnostic_msgs.msg import DiagnosticArray
    from exo_msgs.msg import ActuatorSizing, GaitEvent, GaitPhase, JointStateEstimate
    from sensor_msgs.msg import JointState

    return {
        topics.JOINT_STATES: JointState,
        topics.JOINT_STATE_ESTIMATE: JointStateEstimate,
        topics.JOINT_TORQUES: JointState,
        topics.GAIT_EVENTS: GaitEvent,
        topics.GAIT_PHASE: GaitPhase,
        topics.ACTUATOR_SIZING: ActuatorSizing,
        topics.DIAGNOSTICS: DiagnosticArray,
    }


@dataclass
class Replay:
    """What a replay published and collected: ``got[topic]`` the messages of each output
    topic in arrival order, ``published[topic]`` the bag messages sent.
    """

    got: dict[str, list]
    published: dict[str, int] = field(default_factory=dict)

    def torques(self, joints: Sequence[str] = JOINTS) -> tuple[Any, Any]:
        """Stamps and efforts of the collected ``/exo/joint_torques``."""
        return torques(self.got[topics.JOINT_TORQUES], joints)


def _consumers(nodes: Iterable[Any]) -> dict[str, Any]:
    """Input topic -> the node subscribed to it that counts its messages (``stats``)."""
    out: dict[str, Any] = {}
    for node in nodes:
        if not hasattr(node, "stats"):
            continue
        for sub in node.subscriptions:
            out.setdefault(sub.topic_name, node)
    return out


def replay_bag(
    suite: Any,
    context: Any,
    bag: str | Path,
    outputs: Mapping[str, type] | None = None,
    nodes: Sequence[Any] = (),
    until: Callable[[dict[str, list]], bool] | None = None,
    quiet: float = 0.5,
    timeout: float = 30.0,
) -> Replay:
    """Feed ``bag`` into ``suite`` in lock step and collect ``outputs`` (default
    :func:`exo_outputs`; add your own ``topic: class``). After the last message, spin until
    ``until(got)`` or, without it, until no output arrived for ``quiet`` s (at most
    ``timeout`` s). Messages of topics no exo node subscribes to (``/truth/...``) are not sent.
    """
    import rclpy

    from exo_io.bagio import read_raw
    from exo_ros.play import Player

    driver = rclpy.create_node("exo_test_replay", context=context)
    added = [n for n in nodes if n not in suite.nodes]
    for n in [driver, *added]:
        suite.executor.add_node(n)
    try:
        got = collect(driver, {**exo_outputs(), **(outputs or {})})
        consumers = _consumers(suite.nodes)
        messages = [m for m in read_raw(bag) if m.topic in consumers]
        player = Player(driver)
        pubs = {m.topic: player.publisher(m.topic, m.msgtype) for m in messages}
        watched = set(got) - {topics.DIAGNOSTICS}
        outs = [p for n in [*suite.nodes, *added] for p in n.publishers
                if p.topic_name in watched]
        if not wait_matched(suite.executor, [*pubs.values(), *outs]):
            raise AssertionError("DDS discovery did not match the replay's publishers")
        lockstep(suite.executor, player, messages, consumers)

        def settled() -> bool:
            if until is not None:
                return until(got)
            count = sum(len(v) for k, v in got.items() if k != topics.DIAGNOSTICS)
            now = time.monotonic()
            if count != state["count"]:
                state.update(count=count, since=now)
            return now - state["since"] >= quiet

        state = {"count": -1, "since": time.monotonic()}
        if not spin_until(suite.executor, settled, timeout) and until is not None:
            raise AssertionError(f"replay: the outputs' condition not met within {timeout} s")
        return Replay(got, dict(player.sent))
    finally:
        for n in [driver, *added]:
            suite.executor.remove_node(n)
        driver.destroy_node()


# --------------------------------------------------------------------------- fixtures


@pytest.fixture
def exo_ros_context() -> Iterator[Any]:
    """An initialised rclpy Context of its own (loopback DDS, the session's domain)."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


def demo_config() -> dict[str, Any]:
    """``config/demo.yaml`` with the causal filter the live nodes run."""
    from exo_ros import params

    raw = copy.deepcopy(params.read_yaml(resources.config_file("demo.yaml")))
    raw["kinematics"]["filter"] = "kalman"
    return raw


@pytest.fixture
def exo_config() -> dict[str, Any]:
    """:func:`demo_config`, a fresh copy per test."""
    return demo_config()


@pytest.fixture
def exo_bag() -> Path:
    """The bundled demo bag (``bags/walk_5kmh``)."""
    return resources.demo_bag()


@pytest.fixture
def exo_suite(exo_ros_context: Any) -> Iterator[Callable[..., Any]]:
    """Factory of :class:`exo_ros.suite.Suite` on ``exo_ros_context`` (default config: the
    demo's, causal); every suite made is closed after the test.
    """
    from exo_ros.suite import Suite

    made: list[Any] = []

    def make(config: Mapping[str, Any] | None = None, only: tuple[str, ...] | None = None,
             executor: str = "events", direct: bool = True) -> Any:
        suite = Suite(demo_config() if config is None else config, exo_ros_context, executor,
                      direct, only)
        made.append(suite)
        return suite

    yield make
    for suite in made:
        suite.close()


@pytest.fixture
def exo_replay(exo_ros_context: Any) -> Callable[..., Replay]:
    """:func:`replay_bag` on ``exo_ros_context``; the bag defaults to the demo bag."""

    def run(suite: Any, bag: str | Path | None = None, **kwargs: Any) -> Replay:
        return replay_bag(suite, exo_ros_context, bag or resources.demo_bag(), **kwargs)

    return run
