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


@pytest.fixture(scope="session")
def worst_truth_error() -> Callable[[Any, Any], float]:
    """``worst(bag, result)``: the largest |torque - truth| (N m) over a processed bag's frames,
    against the bag's ``/truth/joint_torques``.
    """
    import numpy as np

    from exo_core.names import COORDINATES
    from exo_io.bagio import read_bag
    from exo_msgs_py import topics
    from exo_pipeline.offline import TORQUE_NAMES

    def worst(bag: Any, res: Any) -> float:
        truth = {round(m.stamp, 6): np.asarray(m.msg.effort)
                 for m in read_bag(bag, [topics.TRUTH_JOINT_TORQUES])}
        order = [COORDINATES.index(c) for c in TORQUE_NAMES]
        return max(float(np.max(np.abs(res.tau[k, order] - truth[round(e.t, 6)])))
                   for k, e in enumerate(res.estimates))

    return worst

