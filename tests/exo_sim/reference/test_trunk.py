"""The optional lumbar joint: pelvis and torso on it against the whole-body Newton-Euler with
an extra body, and the joint locked at zero against the welded HAT.

Tolerances are round-off: two formulations in double precision agree to about 1e-13
relative; 1e-14-1e-12 for angles, positions and unit-size matrices, 1e-9 for
accelerations, torques and forces of 1e1-1e3 (TOL, conftest.py).
"""

from collections.abc import Callable

import numpy as np
import pytest

from exo_core.names import COORDINATES, LUMBAR
from exo_dynamics.anthropometry import AnthropometryError, PlanarBody, Subject, with_trunk
from exo_dynamics.ground_reaction import frame_wrench
from exo_dynamics.inverse_dynamics import rnea_with_loads
from exo_dynamics.model import Biped, build_biped
from exo_dynamics.urdf import subject_urdf
from exo_sim.reference.whole_body import (
    PlanarLoad,
    WholeBody,
    balancing_wrench,
    generalized_forces,
)

LUMBAR_RANGE = (-0.3, 0.3)  # rad


def _wrench(load: PlanarLoad) -> np.ndarray:
    """The load as a spatial force about the world origin in world axes (world +y moment)."""
    f3 = np.array([load.force[0], 0.0, load.force[1]])
    moment = np.cross([load.point[0], 0.0, load.point[1]], f3) + np.array([0, -load.couple, 0])
    return np.concatenate([f3, moment])


@pytest.fixture(scope="module")
def trunk_biped(subject: Subject) -> Biped:
    return build_biped(with_trunk(subject))


def test_trunk_model_has_the_lumbar_coordinate_last(trunk_biped: Biped, biped: Biped) -> None:
    assert trunk_biped.coordinates == (*COORDINATES, LUMBAR)
    assert trunk_biped.model.nq == 10
    assert not biped.has_lumbar
    assert biped.coordinates == COORDINATES


def test_welded_urdf_has_no_trunk(subject: Subject) -> None:
    text = subject_urdf(subject)
    assert "lumbar" not in text
    assert "torso" not in text


def test_pelvis_and_torso_are_the_hat(subject: Subject) -> None:
    """At lumbar = 0 the two bodies have the HAT's mass, COM and inertia (parallel axes)."""
    tr = with_trunk(subject).trunk
    assert tr is not None
    hat = subject.segments["hat"]
    parts = [(tr.pelvis.mass, np.array(tr.pelvis.com), tr.pelvis.inertia),
             (tr.torso.mass, np.array(tr.lumbar) + tr.torso.com, tr.torso.inertia)]
    mass = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = sum(i + m * float(np.sum((c - com) ** 2)) for m, c, i in parts)
    assert mass == pytest.approx(hat.mass, rel=1e-12)
    np.testing.assert_allclose(com, [0.0, hat.com], atol=1e-12)
    assert inertia == pytest.approx(hat.inertia, rel=1e-12)
    assert tr.torso.inertia > 0
    assert tr.lumbar[1] > tr.pelvis.com[1] > 0


def test_trunk_rejects_a_pelvis_heavier_than_the_hat(subject: Subject) -> None:
    hat = subject.segments["hat"]
    with pytest.raises(AnthropometryError, match="below the HAT"):
        with_trunk(subject, PlanarBody(hat.mass * 1.1, (0.0, 0.05), 0.1))
    with pytest.raises(AnthropometryError, match="no inertia"):
        with_trunk(subject, PlanarBody(hat.mass * 0.5, (0.0, 0.05), hat.inertia))


def test_locked_lumbar_equals_welded_model(
    biped: Biped, trunk_biped: Biped, random_state: Callable, random_loads: Callable,
    report: Callable,
) -> None:
    """Random states and loads, the lumbar joint held at zero (a nine-coordinate vector):
    every generalized force and the ground wrench of the base rows equal the welded model's.
    """
    rng = np.random.default_rng(70)
    err = 0.0
    for _ in range(30):
        q, v, a = random_state(rng)
        feet, seat = random_loads(rng, q)
        wr = {**{f: _wrench(ld) for f, ld in feet.items()}, "seat": _wrench(seat)}
        taus = [b.from_pin(rnea_with_loads(b, b.to_pin(q), b.to_pin(v), b.to_pin(a), wr))
                for b in (biped, trunk_biped)]
        wrenches = [frame_wrench(b, q, v, a)[1] for b in (biped, trunk_biped)]
        err = max(err, np.abs(taus[0] - taus[1]).max(), np.abs(wrenches[0] - wrenches[1]).max())
    report("lumbar locked at zero vs welded HAT (9 generalized forces, ground wrench)", err)


def _trunk_state(rng: np.random.Generator, random_state: Callable):
    q, v, a = random_state(rng)
    return (np.append(q, rng.uniform(*LUMBAR_RANGE)), np.append(v, rng.normal(0.0, 3.0)),
            np.append(a, rng.normal(0.0, 30.0)))


def test_lumbar_model_matches_whole_body_newton_euler(
    subject: Subject, trunk_biped: Biped, random_state: Callable, random_loads: Callable,
    report: Callable,
) -> None:
    """Random states with the lumbar joint moving, loads on both feet and a seat: all ten
    generalized forces (lumbar torque included) agree with the Newton-Euler oracle.
    """
    wb = WholeBody.from_subject(with_trunk(subject))
    b = trunk_biped
    rng = np.random.default_rng(71)
    err = 0.0
    for _ in range(40):
        q, v, a = _trunk_state(rng, random_state)
        feet, seat = random_loads(rng, q)
        wr = {**{f: _wrench(ld) for f, ld in feet.items()}, "seat": _wrench(seat)}
        tau = b.from_pin_full(rnea_with_loads(b, b.to_pin(q), b.to_pin(v), b.to_pin(a), wr))
        err = max(err, np.abs(generalized_forces(wb, q, v, a, feet, seat) - tau).max())
    report("whole-body Newton-Euler with a torso vs RNEA (10 generalized forces)", err)


def test_lumbar_ground_wrench_matches_momentum_balance(
    subject: Subject, trunk_biped: Biped, random_state: Callable, report: Callable,
) -> None:
    """The base rows' ground wrench (what the no-plate estimate splits) with the torso moving
    equals the oracle's momentum balance, and differs from the locked trunk's.
    """
    wb = WholeBody.from_subject(with_trunk(subject))
    rng = np.random.default_rng(72)
    err, moved = 0.0, 0.0
    for _ in range(20):
        q, v, a = _trunk_state(rng, random_state)
        w = frame_wrench(trunk_biped, q, v, a)[1]
        fx, fz, m = balancing_wrench(wb, q, v, a)  # moment about -y; frame_wrench's about +y
        err = max(err, np.abs(w - [fx, fz, -m]).max())
        moved = max(moved, np.abs(w - frame_wrench(trunk_biped, q[:9], v[:9], a[:9])[1]).max())
    report("ground wrench with a moving torso vs momentum balance", err)
    # N or N m: the torso's motion is in the wrench; a discrimination threshold (10 N against
    # agreement to round-off), not an accuracy bound
    assert moved > 10.0
