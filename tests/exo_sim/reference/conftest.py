"""Shared fixtures: the 65 kg / 1.78 m subject of seed 000, its Biped, random leg states."""

from collections.abc import Callable

import numpy as np
import pytest

from exo_dynamics.anthropometry import Subject, make_subject
from exo_dynamics.inverse_dynamics import rnea_with_loads
from exo_dynamics.model import Biped, build_biped
from exo_sim.reference.whole_body import PlanarLoad

TOL = 1e-9  # N m
# Joint ranges (rad) for random states: hip, knee, ankle; pelvis tilt.
HIP, KNEE, ANKLE, TILT = (-0.4, 0.8), (0.0, 1.3), (-0.5, 0.4), (-0.25, 0.25)


@pytest.fixture(scope="module")
def subject() -> Subject:
    """The seed 000 subject, Winter table."""
    return make_subject(65, 1.78)


@pytest.fixture(scope="module")
def biped(subject: Subject) -> Biped:
    """The floating Pinocchio model of :func:`subject`."""
    return build_biped(subject)


def _random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = np.array([
        rng.uniform(-1.0, 1.0), rng.uniform(0.5, 1.2), rng.uniform(*TILT),
        rng.uniform(*HIP), rng.uniform(*KNEE), rng.uniform(*ANKLE),
        rng.uniform(*HIP), rng.uniform(*KNEE), rng.uniform(*ANKLE),
    ])
    return q, rng.normal(0.0, 3.0, 9), rng.normal(0.0, 30.0, 9)


@pytest.fixture
def random_state() -> Callable[[np.random.Generator], tuple[np.ndarray, ...]]:
    """q, v, a in COORDINATES order: joints within range, rates ~3 rad/s, accelerations ~30."""
    return _random_state


@pytest.fixture
def rnea(biped: Biped) -> Callable[..., np.ndarray]:
    """RNEA of the Biped in COORDINATES order; ``wrenches`` as in ``rnea_with_loads``."""

    def run(q: np.ndarray, v: np.ndarray, a: np.ndarray,
            wrenches: dict[str, np.ndarray] | None = None) -> np.ndarray:
        tau = rnea_with_loads(biped, biped.to_pin(q), biped.to_pin(v), biped.to_pin(a),
                              wrenches or {})
        return biped.from_pin(tau)

    return run


@pytest.fixture
def report() -> Callable[[str, float], None]:
    """Print the largest cross-check error (shown with ``pytest -s``) and check it."""

    def check(name: str, err: float) -> None:
        print(f"\n{name}: max |error| = {err:.2e} N m")
        assert err <= TOL

    return check


def _random_loads(rng: np.random.Generator, q: np.ndarray) -> tuple[dict, PlanarLoad]:
    feet = {
        f: PlanarLoad(np.array([rng.normal(0, 150), rng.uniform(0, 900)]),
                      np.array([rng.normal(0, 0.4), rng.normal(0, 0.05)]), rng.normal(0, 5))
        for f in ("foot_r", "foot_l")
    }
    seat = PlanarLoad(np.array([rng.normal(0, 20), rng.uniform(0, 500)]),
                      q[:2] + rng.normal(0, 0.05, 2))
    return feet, seat


@pytest.fixture
def random_loads() -> Callable[[np.random.Generator, np.ndarray], tuple[dict, PlanarLoad]]:
    """Random loads on both feet (force, point, couple) and a seat near the pelvis."""
    return _random_loads

