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



def _state_variance(e: Any, f: Callable[..., Any], h: float = 1e-6) -> Any:
    """Variance of ``f(q, qd, qdd)`` that an estimate's posterior variances of q, qd, qdd
    predict: central differences per coordinate, the coordinates taken as independent.
    """
    import numpy as np

    from exo_core.names import COORDINATES

    x0 = [e.q, e.qd, e.qdd]
    var: Any = 0.0
    for which, v in enumerate((e.var_q, e.var_qd, e.var_qdd)):
        for c in range(len(COORDINATES)):
            up, dn = [a.copy() for a in x0], [a.copy() for a in x0]
            up[which][c] += h
            dn[which][c] -= h
            d = (np.asarray(f(*up)) - np.asarray(f(*dn))) / (2 * h)
            var = var + d * d * v[c]
    return var


@pytest.fixture(scope="session")
def state_variance() -> Callable[..., Any]:
    """:func:`_state_variance`, for tests that propagate the posterior themselves."""
    return _state_variance


@pytest.fixture(scope="session")
def predicted_torque_std() -> Callable[..., dict[str, float]]:
    """``predicted(bag, cfg, result, plate_force_std=1.0, plate_moment_std=0.05)``: per
    coordinate, the RMS over frames of the torque std the estimate claims (see below): a
    reasoned accuracy bound for a noisy synthetic trial, from its noise, not a past run.
    """
    import numpy as np

    from exo_core.names import COORDINATES
    from exo_dynamics.inverse_dynamics import InverseDynamics
    from exo_pipeline.offline import load_trial

    def predicted(bag: Any, cfg: Any, res: Any, plate_force_std: float = 1.0,
                  plate_moment_std: float = 0.05) -> dict[str, float]:
        """RMS over frames of the torque std that the smoother's own posterior variances
        (``var_q``, ``var_qd``, ``var_qdd`` of each coordinate) and the plates' noise predict,
        linearised by central differences of the inverse dynamics. The bank's coordinates are
        independent filters; within one the q/qd/qdd covariances are not published, so they
        are taken as independent (correlated to +-1 they would add 2-15 % here).
        """
        dyn = InverseDynamics(cfg.biped(), cfg.plates)
        plates = load_trial(bag, cfg).plates
        h, var = 1e-6, np.zeros((res.frames, len(COORDINATES)))
        for k, e in enumerate(res.estimates):
            w = {n: tuple(np.array(x, float) for x in buf.at(e.t)) for n, buf in plates.items()
                 if buf.at(e.t) is not None}
            x0 = [e.q, e.qd, e.qdd]
            var[k] += _state_variance(e, lambda q, qd, qdd, w=w: dyn.step(q, qd, qdd, w).tau, h)
            for name in w:
                for i, std in enumerate([plate_force_std] * 3 + [plate_moment_std] * 3):
                    up = {n: (f.copy(), m.copy()) for n, (f, m) in w.items()}
                    dn = {n: (f.copy(), m.copy()) for n, (f, m) in w.items()}
                    up[name][i // 3][i % 3] += h
                    dn[name][i // 3][i % 3] -= h
                    d = (dyn.step(*x0, up).tau - dyn.step(*x0, dn).tau) / (2 * h)
                    var[k] += (d * std) ** 2
        rms = np.sqrt(var.mean(axis=0))
        return {c: float(rms[i]) for i, c in enumerate(COORDINATES)}

    return predicted
