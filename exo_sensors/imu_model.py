"""IMU measurement model from the Pinocchio biped: gyro rate and specific force per sensor.

A sensor is a frame fixed on a segment (``Mount``: rotation and position in the segment's
frame, the frame of the link of the same name in the URDF). Its gyro reads the frame's
angular velocity and its accelerometer the specific force ``a - g`` (classical
acceleration of the sensor point minus gravity), both in the sensor axes. For the chain
Kalman filter, :meth:`ImuModel.evaluate` also returns the exact Jacobians with respect to
q, qd and qdd from Pinocchio's kinematic derivatives.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exo_core import names
from exo_core.errors import ExoError
from exo_dynamics.model import Biped

GRAVITY = names.GRAVITY
SEGMENT_JOINT = {
    "pelvis": "pelvis_tilt",
    "thigh_r": "hip_r",
    "shank_r": "knee_r",
    "foot_r": "ankle_r",
    "thigh_l": "hip_l",
    "shank_l": "knee_l",
    "foot_l": "ankle_l",
}
"""Segment -> the joint that moves it (its link is that joint's child)."""
TRUNK_SEGMENT_JOINT = {"torso": "lumbar"}
"""Segments only on a model with a lumbar joint (:func:`exo_dynamics.anthropometry.with_trunk`)."""
MOUNT_JOINT = {**SEGMENT_JOINT, **TRUNK_SEGMENT_JOINT}
"""Every segment a sensor can be mounted on -> the joint that moves it."""

_LOCAL = pin.ReferenceFrame.LOCAL


class ImuModelError(ExoError, ValueError):
    """Raised for an unknown segment or an invalid mounting."""


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Rotation matrix of roll-pitch-yaw angles (rad), ``Rz(y) Ry(p) Rx(r)`` as in URDF."""
    return pin.rpy.rpyToMatrix(*(float(a) for a in rpy))


@dataclass(frozen=True)
class Mount:
    """Where a sensor sits: ``rotation`` (3x3, sensor axes in the segment frame) and
    ``position`` (m, segment frame), on ``segment``.
    """

    segment: str
    rotation: np.ndarray
    position: np.ndarray

    @classmethod
    def from_config(cls, segment: str, cfg: Mapping[str, object]) -> Mount:
        """From ``{position: [x, y, z], rpy: [r, p, y]}`` (m, rad; both default to zero)."""
        if segment not in MOUNT_JOINT:
            raise ImuModelError(f"unknown IMU segment {segment!r}; known {sorted(MOUNT_JOINT)}")
        extra = set(cfg) - {"position", "rpy"}
        if extra:
            raise ImuModelError(f"sensors.imu.{segment}: unknown keys {sorted(extra)}")
        pos = np.asarray(cfg.get("position", (0.0, 0.0, 0.0)), dtype=float)
        rpy = np.asarray(cfg.get("rpy", (0.0, 0.0, 0.0)), dtype=float)
        if pos.shape != (3,) or rpy.shape != (3,) or not np.all(np.isfinite([*pos, *rpy])):
            raise ImuModelError(f"sensors.imu.{segment}: position and rpy must be 3 numbers")
        return cls(segment, rpy_matrix(rpy.tolist()), pos)

    def to_config(self) -> dict[str, list[float]]:
        """The config form of this mounting."""
        rpy = pin.rpy.matrixToRpy(self.rotation)
        return {"position": [float(v) for v in self.position], "rpy": [float(v) for v in rpy]}


def default_mounts(biped: Biped, segments: Sequence[str]) -> dict[str, Mount]:
    """Plausible strap-on mountings: lateral side, mid-segment; sensor z pointing laterally
    (outward) on the legs, sensor x forward; the pelvis sensor on the sacrum, axes as the
    pelvis. Lengths come from the model (knee and ankle offsets).
    """
    model = biped.model
    out = {}
    for seg in segments:
        if seg not in MOUNT_JOINT:
            raise ImuModelError(f"unknown IMU segment {seg!r}")
        if seg == "pelvis":
            out[seg] = Mount(seg, np.eye(3), np.array([-0.10, 0.0, 0.05]))
            continue
        if seg == "torso":  # on the upper back, about T8, axes as the torso
            out[seg] = Mount(seg, np.eye(3), np.array([-0.12, 0.0, 0.25]))
            continue
        side = seg[-1]
        lat = -1.0 if side == "r" else 1.0  # y of the lateral side
        roll = np.pi / 2 if side == "r" else -np.pi / 2  # sensor z -> lateral
        if seg.startswith("foot"):
            pos = np.array([0.06, lat * 0.04, -0.03])
        else:
            child = "knee" if seg.startswith("thigh") else "ankle"
            length = -model.jointPlacements[model.getJointId(f"{child}_{side}")].translation[2]
            width = 0.08 if seg.startswith("thigh") else 0.05
            pos = np.array([0.02, lat * width, -0.5 * length])
        out[seg] = Mount(seg, rpy_matrix((roll, 0.0, 0.0)), pos)
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class Prediction:
    """Predicted readings (S, 3) and, when asked, Jacobians (S, 3, nv) in Pinocchio order."""

    gyro: np.ndarray
    accel: np.ndarray
    up: np.ndarray  # world up (+z) in sensor axes: what an orientation reading implies
    d_gyro: tuple[np.ndarray, np.ndarray] | None = None  # d/dq, d/dqd (d/dqdd is zero)
    d_accel: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # d/dq, d/dqd, d/dqdd
    d_up: np.ndarray | None = None  # d/dq


class ImuModel:
    """Sensor frames added to a copy of the biped's model; predictions and Jacobians."""

    def __init__(self, biped: Biped, mounts: Mapping[str, Mount]) -> None:
        """Add a frame ``imu_<segment>`` per mounting to a copy of ``biped.model``."""
        self.biped = biped
        self.model = pin.Model(biped.model)
        self.segments = tuple(mounts)
        self.frames: list[int] = []
        for seg, m in mounts.items():
            if seg not in MOUNT_JOINT:
                raise ImuModelError(f"unknown IMU segment {seg!r}")
            if not self.model.existJointName(MOUNT_JOINT[seg]):
                raise ImuModelError(f"a {seg} sensor needs a model with a {MOUNT_JOINT[seg]} "
                                    "joint (subject.lumbar: true)")
            jid = self.model.getJointId(MOUNT_JOINT[seg])
            placement = pin.SE3(np.asarray(m.rotation, float), np.asarray(m.position, float))
            frame = pin.Frame(f"imu_{seg}", jid, placement, pin.FrameType.OP_FRAME)
            self.frames.append(self.model.addFrame(frame, False))
        self.data = self.model.createData()
        self._g = np.array([0.0, 0.0, GRAVITY])

    def evaluate(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, jacobians: bool = False
    ) -> Prediction:
        """Readings at Pinocchio-order ``q, v, a`` (and their Jacobians when asked)."""
        model, data = self.model, self.data
        n = len(self.frames)
        gyro, accel, up = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        nv = model.nv
        if jacobians:
            pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
            dg_q, dg_v = np.empty((n, 3, nv)), np.empty((n, 3, nv))
            df_q, df_v, df_a = np.empty((n, 3, nv)), np.empty((n, 3, nv)), np.empty((n, 3, nv))
            du_q = np.empty((n, 3, nv))
        else:
            pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        for i, fid in enumerate(self.frames):
            vel = pin.getFrameVelocity(model, data, fid, _LOCAL)
            acc = pin.getFrameAcceleration(model, data, fid, _LOCAL)
            w, vl = vel.angular, vel.linear
            gs = data.oMf[fid].rotation.T @ self._g
            gyro[i] = w
            accel[i] = acc.linear + _cross(w, vl) + gs
            up[i] = gs / GRAVITY
            if jacobians:
                dv_dq, da_dq, da_dv, jac = pin.getFrameAccelerationDerivatives(
                    model, data, fid, _LOCAL
                )
                sw, svl, sg = _skew(w), _skew(vl), _skew(gs)
                jw = jac[3:]
                dg_q[i], dg_v[i] = dv_dq[3:], jw
                df_q[i] = da_dq[:3] - svl @ dv_dq[3:] + sw @ dv_dq[:3] + sg @ jw
                df_v[i] = da_dv[:3] - svl @ jw + sw @ jac[:3]
                df_a[i] = jac[:3]
                du_q[i] = (sg / GRAVITY) @ jw
        if not jacobians:
            return Prediction(gyro, accel, up)
        return Prediction(gyro, accel, up, (dg_q, dg_v), (df_q, df_v, df_a), du_q)

    def measure(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> Prediction:
        """Readings for ``COORDINATES``-order coordinates (no Jacobians)."""
        b = self.biped
        return self.evaluate(b.to_pin(q), b.to_pin(qd), b.to_pin(qdd))

    def orientation(self, q: np.ndarray) -> np.ndarray:
        """World orientation quaternions (S, 4; x, y, z, w) of the sensors at ``COORDINATES``
        -order ``q``.
        """
        pin.framesForwardKinematics(self.model, self.data, self.biped.to_pin(q))
        return np.array([pin.Quaternion(self.data.oMf[f].rotation).coeffs() for f in self.frames])


@dataclass(frozen=True)
class ImuReading:
    """One sensor sample in sensor axes; None = field not provided (covariance[0] = -1)."""

    gyro: np.ndarray | None  # rad/s (3,)
    accel: np.ndarray | None  # specific force, m/s^2 (3,)
    orientation: np.ndarray | None = None  # quaternion x, y, z, w (sensor in world)


def sagittal_inclination(mount: Mount, accel: np.ndarray) -> float:
    """Segment angle (rad, about -y as the DESIGN's absolute angles) if ``accel`` were
    gravity only: ``atan2(f_x, f_z)`` of the specific force in the segment frame.
    """
    f = mount.rotation @ accel
    return float(np.arctan2(f[0], f[2]))


def sagittal_rate(mount: Mount, gyro: np.ndarray) -> float:
    """Segment angular rate (rad/s, about -y) from a gyro reading."""
    return float(-(mount.rotation @ gyro)[1])


def coordinates_from_segments(angles: Mapping[str, float], lumbar: bool = False) -> np.ndarray:
    """Angular ``COORDINATES`` from absolute segment angles (missing segments count as
    zero): thigh = tilt + hip, shank = thigh - knee, foot = shank + ankle; translations 0.
    ``lumbar``: a tenth entry, torso = tilt + lumbar (zero without a torso angle).
    """
    a = {s: float(angles.get(s, 0.0)) for s in MOUNT_JOINT}
    q = np.zeros(10 if lumbar else 9)
    if lumbar and "torso" in angles:
        q[9] = a["torso"] - a["pelvis"]
    q[2] = a["pelvis"]
    for k, side in ((3, "r"), (6, "l")):
        q[k] = a[f"thigh_{side}"] - a["pelvis"]
        q[k + 1] = a[f"thigh_{side}"] - a[f"shank_{side}"]
        q[k + 2] = a[f"foot_{side}"] - a[f"shank_{side}"]
    return q


def ground_height(biped: Biped, q: np.ndarray) -> float:
    """pelvis_z that puts the lowest heel or toe point on z = 0 (``q``: ``COORDINATES``
    order, its pelvis_z ignored).
    """
    qq = np.array(q, dtype=float)
    qq[1] = 0.0
    pin.framesForwardKinematics(biped.model, biped.data, biped.to_pin(qq))
    low = min(
        biped.data.oMf[biped.frame[f"{p}_{s}"]].translation[2]
        for p in ("heel", "toe")
        for s in ("r", "l")
    )
    return float(-low)
