"""Session-wide test set-up comes from exo's own pytest plugin (``exo_ros.pytest_plugin``,
entry point ``exo``): loopback-only DDS and a random ROS domain, configured before any test
module can import rclpy. This file only keeps the fixture names the tests use.
"""

from collections.abc import Callable
from typing import Any

import pytest

from exo_ros import pytest_plugin


@pytest.fixture
def rclpy_context(exo_ros_context: Any) -> Any:
    """The plugin's ``exo_ros_context``: an initialised rclpy Context of its own."""
    return exo_ros_context


def spin_until(executor: Any, done: Callable[[], bool], timeout: float = 5.0) -> bool:
    """:func:`exo_ros.pytest_plugin.spin_until` with this suite's 5 s default."""
    return pytest_plugin.spin_until(executor, done, timeout, poll=0.02)


@pytest.fixture
def spin() -> Callable[..., bool]:
    """The :func:`spin_until` helper, as a fixture."""
    return spin_until
