"""Whole-body Newton-Euler (the synthetic trials' oracle) against the floating Biped's RNEA.

Tolerances are round-off: two formulations in double precision agree to about 1e-13
relative; 1e-14-1e-12 for angles, positions and unit-size matrices, 1e-9 for
accelerations, torques and forces of 1e1-1e3 (TOL, conftest.py).
"""

from collections.abc import Callable

import numpy as np

from exo_dynamics.anthropometry import Subject
from exo_dynamics.model import Biped
from exo_sim.reference.chain import leg_bodies
from exo_sim.reference.whole_body import (
    PlanarLoad,
    WholeBody,
    balancing_wrench,
    generalized_forces,
)
from exo_sim.walk import whole_body


def _wrench(load: PlanarLoad) -> np.ndarray:
    """The load as a spatial force about the world origin in world axes (world +y moment)."""
    f3 = np.array([load.force[0], 0.0, load.force[1]])
    moment = np.cross([load.point[0], 0.0, load.point[1]], f3) + np.array([0, -load.couple, 0])
    return np.concatenate([f3, moment])


def test_generalized_forces_match_rnea(
    subject: Subject, rnea: Callable, random_state: Callable, random_loads: Callable,
    report: Callable,
) -> None:
    """Random states, a load with a couple on each foot and a seat load on the pelvis: all
    nine generalized forces (pelvis residuals included) agree with RNEA to round-off.
    """
    wb = WholeBody.from_subject(subject)
    rng = np.random.default_rng(40)
    err = 0.0
    for _ in range(40):
        q, v, a = random_state(rng)
        feet, seat = random_loads(rng, q)
        tau = rnea(q, v, a, {**{f: _wrench(ld) for f, ld in feet.items()}, "seat": _wrench(seat)})
        err = max(err, np.abs(generalized_forces(wb, q, v, a, feet, seat) - tau).max())
    report("whole-body Newton-Euler vs RNEA (9 generalized forces)", err)


def test_balancing_wrench_zeroes_the_pelvis_residuals(
    subject: Subject, random_state: Callable, report: Callable,
) -> None:
    """The ground wrench from the momentum balance, put on one foot, leaves no residual."""
    wb = WholeBody.from_subject(subject)
    rng = np.random.default_rng(41)
    err = 0.0
    for _ in range(20):
        q, v, a = random_state(rng)
        fx, fz, m = balancing_wrench(wb, q, v, a)
        load = PlanarLoad(np.array([fx, fz]), np.zeros(2), m)
        err = max(err, np.abs(generalized_forces(wb, q, v, a, {"foot_l": load})[:3]).max())
    report("balancing wrench: pelvis residual", err)


def test_bodies_read_from_the_model_are_the_subjects(subject: Subject, biped: Biped) -> None:
    """The synthetic trials read the parameters from the Pinocchio model: the same bodies
    as the subject's table (so the oracle and the estimator share data, not algorithms).
    """
    got, want = whole_body(biped), WholeBody.from_subject(subject)
    assert got.leg.keys() == leg_bodies(subject).keys()
    for seg in got.leg:
        np.testing.assert_allclose(
            [getattr(got.leg[seg], k) for k in ("mass", "com", "inertia", "length", "com_angle")],
            [getattr(want.leg[seg], k) for k in ("mass", "com", "inertia", "length", "com_angle")],
            rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got.hat.com_vec, want.hat.com_vec, atol=1e-12)
    assert got.hat.mass == want.hat.mass
    assert got.hat.inertia == want.hat.inertia
