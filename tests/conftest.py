"""Session-wide test set-up: loopback-only DDS and a random ROS domain.

This runs at import, before any test module can import rclpy: Fast DDS reads its profile once,
when the first participant of the process is created.
"""

import os
import random
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from exo_msgs_py.dds import configure_loopback

PROFILE = configure_loopback()
# A random domain per session keeps concurrent test runs on one machine apart.
# EXO_TEST_DOMAIN_ID pins it (e.g. to reproduce a run).
DOMAIN_ID = int(os.environ.get("EXO_TEST_DOMAIN_ID") or random.SystemRandom().randint(0, 100))
os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)


def pytest_report_header() -> list[str]:
    return [f"ROS_DOMAIN_ID={DOMAIN_ID}, Fast DDS profile {PROFILE}"]


@pytest.fixture
def rclpy_context() -> Iterator[Any]:
    """An initialised rclpy Context of its own, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


def spin_until(executor: Any, done: Callable[[], bool], timeout: float = 5.0) -> bool:
    """Spin ``executor`` with ``spin_once`` until ``done()`` or ``timeout`` s; return ``done()``."""
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    return done()


@pytest.fixture
def spin() -> Callable[..., bool]:
    """The :func:`spin_until` helper, as a fixture."""
    return spin_until


@pytest.fixture(scope="session")
def process_synthetic() -> Callable[..., tuple[Any, Any]]:
    """A synthetic walk with two plates written to ``d / "in"`` and processed into
    ``d / "out"`` (and ``csv``, if given): ``run(d, duration, seed, csv=None)`` returns the
    config and the result.
    """
    from exo_io.config import parse_config
    from exo_pipeline.offline import process_bag
    from exo_sim.walk_bag import SynthSettings, plate_config, synth_config, write_synthetic

    def run(d: Any, duration: float, seed: int, csv: Any = None) -> tuple[Any, Any]:
        s = SynthSettings(duration=duration, seed=seed)
        write_synthetic(d / "in", s)
        raw = synth_config(s)
        raw["forceplates"] = plate_config()
        cfg = parse_config(raw)
        return cfg, process_bag(d / "in", cfg, d / "out", csv, show_progress=False)

    return run

