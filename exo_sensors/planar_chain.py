"""Closed-form sagittal kinematics of the IMU chain: the readings of :class:`ImuModel` and
their exact Jacobians for all sensors at once, in numpy, without Pinocchio per frame.

The biped is planar: every joint rotates about the world y axis or (at the root) translates
along x or z, and no joint placement is rotated. A point fixed on a body then sits at
``p = B q + sum_m Ry(a_m . q) c_m`` (x, z components): ``B`` the root translations, ``c_m``
the constant offsets along the chain (joint placements, then the point's own offset) and
``a_m`` the coefficients of the coordinates in the angle of the frame each is expressed in.
Velocities, accelerations and their derivatives follow by hand (``Ry' = Ry J``, ``Ry'' =
-Ry``). :meth:`PlanarChain.build` returns None for a model it cannot express this way (the
filter then uses Pinocchio). Coordinates of the model that are not filter coordinates (a
knee path's offsets) are held at zero, as :meth:`exo_dynamics.model.Biped.to_pin` holds them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exo_sensors.imu_model import GRAVITY, ImuModel

_ROOT_AXES = {"JointModelPX": (1.0, 0.0), "JointModelPZ": (0.0, 1.0)}


def _axis_sign(jm: object) -> float | None:
    """+1/-1 for a revolute joint about +y/-y, None for any other joint."""
    name = jm.shortname()  # type: ignore[attr-defined]
    if name == "JointModelRY":
        return 1.0
    if name == "JointModelRevoluteUnaligned":
        ax = np.array(jm.extract().axis, dtype=float)  # type: ignore[attr-defined,type-var]
        if ax[0] == 0.0 and ax[2] == 0.0 and abs(ax[1]) == 1.0:
            return float(ax[1])
    return None


@dataclass(frozen=True)
class _Point:
    """One point: its angle rows ``a`` (K, N), offsets ``c`` (K, 2), body angle row ``s``."""

    a: np.ndarray
    c: np.ndarray
    s: np.ndarray
    rot: np.ndarray  # (3, 3): point frame axes in the body frame


def _point(model: pin.Model, fid: int, col: dict[int, int], n: int,
           base: np.ndarray) -> _Point | None:
    """The chain terms of frame ``fid`` (None when the model is not planar)."""
    frame = model.frames[fid]
    chain = []
    j = frame.parentJoint
    while j > 0:
        chain.append(j)
        j = model.parents[j]
    phi = np.zeros(n)
    rows, offs = [], []
    for j in reversed(chain):
        place = model.jointPlacements[j]
        if not np.array_equal(place.rotation, np.eye(3)):
            return None
        t = place.translation
        if t[0] != 0.0 or t[2] != 0.0:
            rows.append(phi.copy())
            offs.append((t[0], t[2]))
        jm = model.joints[j]
        k = col.get(jm.idx_v)
        if jm.nv != 1:
            return None
        if k is None:  # not a filter coordinate: held at zero, an identity motion
            continue
        sign = _axis_sign(jm)
        if sign is not None:
            phi[k] += sign
        elif jm.shortname() in _ROOT_AXES and not phi.any():
            base[:, k] = _ROOT_AXES[jm.shortname()]
        else:
            return None
    r = frame.placement.translation
    rows.append(phi.copy())
    offs.append((r[0], r[2]))
    return _Point(np.array(rows), np.array(offs, float), phi, frame.placement.rotation.copy())


@dataclass
class BodyReadings:
    """Predicted readings in each sensor's body (segment) frame and their Jacobians.

    Vectors (x, z) are complex ``x + iz``; Jacobian columns in filter-coordinate order.

    - ``rate`` (S,): sagittal rate (body y; the gyro reads ``gyro_axis * rate``), d/dqd
      is :attr:`PlanarChain.s`;
    - ``accel`` (S,): specific force; ``d_accel`` (S, 3, N): d/dq, d/dqd, d/dqdd;
    - ``up`` (S,): world up; ``d_up`` (S, N): d/dq;
    - ``foot_z`` (F,): heights of the foot points; :meth:`PlanarChain.foot_row` their
      d/dq rows.
    """

    rate: np.ndarray
    accel: np.ndarray
    d_accel: np.ndarray
    up: np.ndarray
    d_up: np.ndarray
    foot_z: np.ndarray
    foot_e: np.ndarray  # exp(-i angle) of each foot term (flat)


@dataclass
class ChainReadings:
    """Predicted readings (S, 3) and Jacobians (S, 3, N) in sensor axes, filter-coordinate
    order; the foot points' heights (F,) and d/dq rows (F, N).
    """

    gyro: np.ndarray
    dg_v: np.ndarray  # d gyro / d qd (d/dq and d/dqdd are zero on a planar chain)
    accel: np.ndarray
    df_q: np.ndarray
    df_v: np.ndarray
    df_a: np.ndarray
    up: np.ndarray
    du_q: np.ndarray
    foot_z: np.ndarray
    foot_jz: np.ndarray


class PlanarChain:
    """The sensors of an :class:`ImuModel` and some foot frames as planar chain terms.

    A planar rotation ``Ry(angle)`` of an (x, z) vector is the product of ``x + iz`` with
    ``exp(-i angle)``, and ``J`` (its derivative at zero) the product with ``-i``.
    """

    def __init__(self, sensors: Sequence[_Point], feet: Sequence[_Point], base: np.ndarray,
                 n: int) -> None:
        """Use :meth:`build`."""
        self.n = n
        ns = len(sensors)
        rows = np.concatenate([p.a for p in sensors])  # (T, N): every sensor term, flat
        self.c = np.concatenate([p.c[:, 0] + 1j * p.c[:, 1] for p in sensors])  # (T,) offsets
        self.jc = -1j * self.c
        owner = np.repeat(np.arange(ns), [len(p.c) for p in sensors])
        self.group = (owner[None, :] == np.arange(ns)[:, None]).astype(complex)  # (S, T)
        self.s = np.array([p.s for p in sensors])  # (S, N) body angle rows
        self.base = base[0] + 1j * base[1]  # (N,) root translations
        frows = np.concatenate([p.a for p in feet])
        self.fc = np.concatenate([p.c[:, 0] + 1j * p.c[:, 1] for p in feet])
        fowner = np.repeat(np.arange(len(feet)), [len(p.c) for p in feet])
        self.fgroup = (fowner[None, :] == np.arange(len(feet))[:, None]).astype(float)
        self._fslices = [np.flatnonzero(fowner == i) for i in range(len(feet))]
        self.frows = frows
        self._t = t = len(rows)
        # Phases: term angles relative to their body, minus the body angles, foot terms;
        # rates: the terms' and the bodies'.
        self._phase_rows = np.concatenate([rows - self.s[owner], -self.s, frows])
        self._rate_rows = np.concatenate([rows, self.s])
        # d[s, k, :] = sum_t group[s, t] coef[k, t] rows[t, :] for all s at once, then the
        # per-sensor sums of coef: one matmul of coef (3, T) with this (T, S N + S).
        spread = self.group.real[:, :, None] * rows[None]  # (S, T, N)
        self._spread = np.concatenate(
            [spread.transpose(1, 0, 2).reshape(t, ns * n), self.group.real.T], axis=1
        ).astype(complex)
        self._coef = np.empty((3, t), complex)
        rt = np.array([p.rot.T for p in sensors])  # body -> sensor axes
        self.rot = np.swapaxes(rt, 1, 2)  # sensor -> body axes
        self.m2 = rt[:, :, [0, 2]]  # (S, 3, 2): (x, z) in the body -> sensor axes
        self.gyro_axis = rt[:, :, 1]  # (S, 3): sensor-axes direction of body y

    @classmethod
    def build(cls, imu: ImuModel, coordinates_index: Sequence[int] | np.ndarray,
              feet: Sequence[int]) -> PlanarChain | None:
        """From ``imu``'s model: ``coordinates_index`` the velocity index of each filter
        coordinate, ``feet`` frame ids. None when the model is not a planar chain.
        """
        model = imu.model
        n = len(coordinates_index)
        col = {int(iv): k for k, iv in enumerate(coordinates_index)}
        if model.nq != model.nv:
            return None
        base = np.zeros((2, n))
        sensors = [_point(model, f, col, n, base) for f in imu.frames]
        foot = [_point(model, f, col, n, base) for f in feet]
        if any(p is None for p in (*sensors, *foot)) or not sensors or not foot:
            return None
        return cls(sensors, foot, base, n)  # type: ignore[arg-type]

    def body(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> BodyReadings:
        """Readings and Jacobians in body axes at filter-order ``q, v, a``."""
        return self.body_x(np.concatenate([q, v, a]))

    def body_x(self, x: np.ndarray) -> BodyReadings:
        """:meth:`body` of a state whose first entries are ``q, v, a``."""
        n, t, ns = self.n, self._t, len(self.s)
        e_all = np.exp(-1j * (self._phase_rows @ x[:n]))
        e, eb, fe = e_all[:t], e_all[t : t + ns], e_all[t + ns :]  # eb: exp(+i body angle)
        rates = self._rate_rows @ x[n : 3 * n].reshape(2, n).T  # (T + S, 2): rate, accel
        w, al, ws = rates[:t, 0], rates[:t, 1], rates[t:, 0]
        # Classical acceleration in body axes: terms Ry(rel) (J c phi'' - c phi'^2), plus
        # the root's B q'' and gravity rotated into the body (Ry(-body angle)).
        term = self.jc * al - self.c * (w * w)
        coef = self._coef  # per term: d/dq (before the body part), d/dqd, d/dqdd
        coef[0] = -1j * term
        coef[1] = -2.0 * self.c * w
        coef[2] = self.jc
        coef *= e
        body = eb * (self.base @ x[2 * n : 3 * n] + 1j * GRAVITY)
        m = coef @ self._spread
        d = m[:, : ns * n].reshape(3, ns, n).transpose(1, 0, 2)  # (S, 3, N)
        gq = m[0, ns * n :]
        accel = 1j * gq + body
        d[:, 2] += eb[:, None] * self.base
        # d/dq: terms' angles are relative to the body angle; gravity turns with the body.
        d[:, 0] -= (gq - 1j * body)[:, None] * self.s
        foot_z = (self.fgroup @ (fe * self.fc)).imag + self.base.imag @ x[:n]
        return BodyReadings(ws, accel, d, 1j * eb, -eb[:, None] * self.s, foot_z, fe)

    def foot_row(self, r: BodyReadings, i: int) -> np.ndarray:
        """d/dq of foot point ``i``'s height."""
        sl = self._fslices[i]
        return ((r.foot_e[sl] * -1j * self.fc[sl]) @ self.frows[sl]).imag + self.base.imag

    def evaluate(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> ChainReadings:
        """The readings of :class:`ImuModel` (sensor axes) and Jacobians, from :meth:`body`."""
        r = self.body(q, v, a)
        m2 = self.m2

        def axes(z: np.ndarray) -> np.ndarray:  # (S, ...) complex -> (S, 3, ...) sensor axes
            return np.einsum("sij,sj...->si...", m2, np.stack([z.real, z.imag], axis=1))

        dq, dv, da = (axes(r.d_accel[:, k]) for k in range(3))
        feet = np.array([self.foot_row(r, i) for i in range(len(r.foot_z))])
        return ChainReadings(
            self.gyro_axis * r.rate[:, None], self.gyro_axis[:, :, None] * self.s[:, None, :],
            axes(r.accel), dq, dv, da, axes(r.up), axes(r.d_up), r.foot_z, feet,
        )
