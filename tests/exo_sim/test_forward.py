"""Forward simulation (ABA + compliant ground) inverted by RNEA recovers the applied torques."""

import numpy as np
import pinocchio as pin
import pytest

from exo_dynamics.anthropometry import make_subject
from exo_dynamics.inverse_dynamics import rnea_with_loads
from exo_dynamics.model import Biped, build_biped
from exo_sim.forward import (
    ForwardDynamics,
    ForwardError,
    GroundContact,
    Record,
    min_jerk,
    pd_hold,
    standing_start,
)

DT = 2e-4  # s, RK4 step
CROUCH_FROM = np.array([0.1, 0.2, 0.1] * 2)  # hip, knee, ankle per leg (rad)
CROUCH_TO = np.array([0.5, 0.8, 0.3] * 2)


@pytest.fixture(scope="module")
def biped() -> Biped:
    return build_biped(make_subject(65, 1.78))


@pytest.fixture(scope="module")
def squat(biped: Biped) -> Record:
    """Settle on both feet under a PD hold, then a 0.5 s minimum-jerk PD-tracked squat."""
    fd = ForwardDynamics(biped, GroundContact())
    q0 = standing_start(biped, fd.contact, CROUCH_FROM)
    settle = fd.simulate(q0, np.zeros(9), pd_hold(q0, 800.0, 60.0), 0.2, DT)
    law = pd_hold(min_jerk(CROUCH_FROM, CROUCH_TO, 0.5), 800.0, 60.0)
    return fd.simulate(settle.q[-1], settle.v[-1], law, 0.5, DT)


def _id(biped: Biped, rec: Record, k: int, a: np.ndarray) -> np.ndarray:
    b = biped
    tau = rnea_with_loads(b, b.to_pin(rec.q[k]), b.to_pin(rec.v[k]), b.to_pin(a),
                          {foot: w[k] for foot, w in rec.wrenches.items()})
    return b.from_pin(tau)


@pytest.mark.slow
def test_simulation_is_a_supported_squat(biped: Biped, squat: Record) -> None:
    fz = np.array([f[:, 2] for f in squat.forces.values()])
    mass = pin.computeTotalMass(biped.model)  # 65 kg (was taken as 96.7 % of it: 3.3 % off)
    weight = mass * 9.81
    assert fz.min() > 20.0  # heel and toe of both feet stay loaded (the plates' 20 N onset)
    total = fz.sum(axis=0)
    # Impulse and momentum: the mean ground force is the weight plus mass x the change of the
    # centre of mass's vertical velocity over the squat (here -2.5 % of the weight: it ends
    # still sinking). The sample mean stands for the time average to O(force change / N)
    # over 2,500 steps: 1e-3 of the weight covers it (measured 5e-5).
    def vcom(k: int) -> float:
        pin.centerOfMass(biped.model, biped.data, biped.to_pin(squat.q[k]),
                         biped.to_pin(squat.v[k]))
        return float(biped.data.vcom[0][2])

    duration = squat.t[-1] - squat.t[0]
    impulse = mass * (vcom(len(squat.t) - 1) - vcom(0)) / duration
    assert abs(total.mean() - weight - impulse) < 1e-3 * weight
    assert abs(total.mean() / weight - 1.0) < 0.05  # slow squat: ground carries the weight
    assert squat.q[-1, 4] - squat.q[0, 4] > 0.4  # the knees flexed (0.6 rad commanded)
    assert np.abs(squat.tau[:, :3]).max() == 0.0  # no actuation of the floating base


def test_exact_accelerations_recover_torques(biped: Biped, squat: Record) -> None:
    """ABA's own accelerations at the samples: RNEA inverts ABA to round-off (< 1e-8 N m)."""
    err = max(np.abs(_id(biped, squat, k, squat.a[k]) - squat.tau[k]).max()
              for k in range(len(squat.t)))
    print(f"\nforward -> inverse, exact accelerations: max |tau error| = {err:.1e} N m")
    assert err < 1e-8


def _fd_error(biped: Biped, rec: Record, step: int) -> tuple[float, float]:
    """Torque error with a = central 2nd difference of q at spacing step * DT, and its bound.

    Bound: the difference quotient errs by ``h^2/12 q''''``; q'''' is the 2nd difference of
    ABA's accelerations, and the torque error is at most ``max_k ||M(q_k)||_inf`` times that.
    """
    h = step * DT
    ks = np.arange(2 * step, len(rec.t) - 2 * step, step)
    err, bound = 0.0, 0.0
    for k in ks:
        a_fd = (rec.q[k + step] - 2 * rec.q[k] + rec.q[k - step]) / h**2
        err = max(err, np.abs(_id(biped, rec, k, a_fd) - rec.tau[k])[3:].max())
        q4 = np.abs(rec.a[k + step] - 2 * rec.a[k] + rec.a[k - step]).max() / h**2
        M = pin.crba(biped.model, biped.data, biped.to_pin(rec.q[k]))
        M = np.triu(M) + np.triu(M, 1).T
        bound = max(bound, np.abs(M).sum(axis=1).max() * h**2 / 12 * q4)
    return err, bound


def test_finite_difference_accelerations_recover_torques(biped: Biped, squat: Record) -> None:
    """Accelerations from the recorded motion alone (as from motion capture).

    The error is the O(h^2) truncation of the central difference: within its a-priori bound
    (1.5x for the estimate of q''''), about 4x per doubling of h, and under 1e-3 N m at 1 kHz
    (h = 1 ms).
    """
    errs = {}
    for step in (5, 10):  # 1 kHz and 500 Hz sampling of the 5 kHz simulation
        err, bound = _fd_error(biped, squat, step)
        errs[step] = err
        print(f"\nfinite differences at {1 / (step * DT):.0f} Hz: max |tau error| = {err:.1e} "
              f"N m (a-priori bound {bound:.1e})")
        assert err <= 1.5 * bound
    assert errs[5] < 1e-3
    assert 3.0 < errs[10] / errs[5] < 5.0


def test_contact_models_and_errors(biped: Biped) -> None:
    lin = GroundContact(model="linear", stiffness=1e5, damping=500.0)
    assert lin.static_depth(100.0) == pytest.approx(1e-3)
    f = lin.force(np.array([0.0, 0.0, -1e-3]), np.array([0.2, 0.0, -0.01]))
    assert f[2] == pytest.approx(100.0 + 5.0)
    assert f[0] == pytest.approx(-0.8 * f[2] * np.tanh(0.2 / 0.05))
    hc = GroundContact()
    assert hc.force(np.array([0.0, 0.0, 1e-3]), np.zeros(3)).tolist() == [0.0, 0.0, 0.0]
    assert hc.force(np.array([0, 0, -1e-3]), np.array([0, 0, 10.0]))[2] == 0.0  # no pull
    with pytest.raises(ForwardError):
        GroundContact(model="bond")  # type: ignore[arg-type]
    with pytest.raises(ForwardError):
        ForwardDynamics(biped).simulate(np.zeros(9), np.zeros(9), pd_hold(np.zeros(9), 1, 1),
                                        0.1, dt=0.0)
