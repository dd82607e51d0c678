"""The moving-knee model (``subject.knee: osim``): generalized forces of the coupled knee.

Independent check: at rest the generalized forces are the gradient of the potential energy
over the 9 coordinates, ``tau = dV/dq`` (Lagrange), with V from Pinocchio's potential energy
of the 13-DoF model at the prescribed knee offsets. Central differences (h = 1e-6 rad) are
exact to about 1e-7 N m here; the bound 1e-5 N m leaves room for rounding and fails by
orders of magnitude if the knee offsets' virtual work is left out (up to about 0.5 N m at
the flexed knee).
"""

import numpy as np
import pinocchio as pin
import pytest

from exo_core.names import COORDINATES
from exo_dynamics.inverse_dynamics import InverseDynamics
from exo_dynamics.knee_path import KneePath, KneePathError
from exo_io.osim_subject import osim_subject, read_osim
from validation.opensim_subject01 import data_dir

SUBJECT = osim_subject(read_osim(data_dir() / "subject01.osim")).subject


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_static_torques_are_the_potential_gradient(seed: int) -> None:
    from exo_dynamics.model import build_biped

    biped = build_biped(SUBJECT)
    rng = np.random.default_rng(seed)
    q = np.concatenate([[0.1, 0.9, 0.1], rng.uniform([-0.3, 0.0, -0.3] * 2,
                                                     [0.8, 1.4, 0.3] * 2)])
    zero = np.zeros(len(COORDINATES))
    tau = InverseDynamics(biped, {}).step(q, zero, zero, {}).tau
    without = biped.from_pin(pin.rnea(biped.model, biped.data, *biped.pin_states(q, zero, zero)))

    def energy(x: np.ndarray) -> float:
        qp = biped.pin_states(x, zero, zero)[0]
        return float(pin.computePotentialEnergy(biped.model, biped.data, qp))

    h = 1e-6
    grad = np.array([(energy(q + h * e) - energy(q - h * e)) / (2 * h)
                     for e in np.eye(len(q))])
    np.testing.assert_allclose(tau, grad, atol=1e-5)
    knees = [COORDINATES.index("knee_r"), COORDINATES.index("knee_l")]
    assert np.max(np.abs(without[knees] - grad[knees])) > 1e-3  # the offsets' share matters


def test_knee_path_refuses_bad_knots() -> None:
    with pytest.raises(KneePathError, match="increase"):
        KneePath((0.0, 0.0, 1.0), (0, 0, 0), (0.0, 1.0, 2.0), (0, 0, 0))
    with pytest.raises(KneePathError, match="units"):
        KneePath((0.0, 1.0, 2.0), (0, 0.5, 0), (0.0, 1.0, 2.0), (0, 0, 0))
    with pytest.raises(KneePathError, match="same length"):
        KneePath((0.0, 1.0), (0, 0), (0.0, 1.0, 2.0), (0, 0, 0))
