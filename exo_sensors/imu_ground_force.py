"""Total ground force from the body-worn accelerometers (``grf.total_force: accelerometers``).

The ground force on the whole body is ``sum_i m_i (a_i - g)`` over its segments, ``a_i`` the
acceleration of segment i's centre of mass. Where a segment carries a sensor with an
accelerometer sample, ``a_i`` comes from that sample: the specific force ``f`` rotated into
the world by the estimator's segment orientation, plus gravity, gives the sensor point's
acceleration ``a_s = R f + g``, and the rigid-body lever arm from the sensor to the COM
(``r``) adds ``alpha x r + omega x (omega x r)`` with the estimated angular velocity and
acceleration. A segment without a sensor (or without a sample at that instant) takes its COM
acceleration from the model kinematics (q, qd, qdd). With the welded trunk the pelvis sensor
carries the HAT; with the lumbar joint the pelvis sensor carries the pelvis and the torso
sensor the torso.

Unlike the whole-body dynamics this does not differentiate estimated positions twice: the
accelerometers measure the acceleration, and the estimated kinematics enter only through the
orientation and the lever-arm terms.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exo_core.errors import ExoError
from exo_dynamics.model import Biped
from exo_sensors.imu_model import GRAVITY, MOUNT_JOINT, ImuModel, ImuReading, Mount

_UP = np.array([0.0, 0.0, GRAVITY])  # -g: the specific force of a body at rest


class ImuForceError(ExoError, ValueError):
    """Raised when the accelerometer ground force cannot be formed from the inputs."""


@dataclass(frozen=True)
class ImuForce:
    """Total ground force (T, 3; world, N) and, per segment, the share of frames whose COM
    acceleration came from its accelerometer (the rest from the model kinematics).
    """

    force: np.ndarray
    measured: dict[str, float]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def total_force(
    biped: Biped,
    mounts: Mapping[str, Mount],
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    readings: Sequence[Mapping[str, ImuReading]],
) -> ImuForce:
    """The ground force of every frame (see the module docstring).

    ``q, qd, qdd`` (T, n): the estimator's coordinates (``COORDINATES`` order, a tenth
    ``lumbar`` with the trunk); ``readings``: each frame's samples by segment, as the
    estimator was given them; ``mounts``: the sensors' placements on their segments.
    """
    q, qd, qdd = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd))
    if not (len(q) == len(qd) == len(qdd) == len(readings)):
        raise ImuForceError(
            f"total_force: {len(q)} frames of coordinates but {len(readings)} of readings"
        )
    imu = ImuModel(biped, mounts)
    model, data = imu.model, imu.data
    frame_of = dict(zip(imu.segments, imu.frames, strict=True))
    seg_of_joint = {model.getJointId(MOUNT_JOINT[s]): s for s in imu.segments}
    bodies = [j for j in range(1, model.njoints) if model.inertias[j].mass > 0.0]
    used = dict.fromkeys(imu.segments, 0)
    out = np.zeros((len(q), 3))
    for k in range(len(q)):
        pin.forwardKinematics(model, data, biped.to_pin(q[k]), biped.to_pin(qd[k]),
                              biped.to_pin(qdd[k]))
        pin.updateFramePlacements(model, data)
        total = np.zeros(3)
        for j in bodies:
            inertia = model.inertias[j]
            o_m = data.oMi[j]
            rot = o_m.rotation
            lever = inertia.lever
            w = rot @ data.v[j].angular
            alpha = rot @ data.a[j].angular  # angular part of the spatial acceleration
            seg = seg_of_joint.get(j)
            rd = readings[k].get(seg) if seg is not None else None
            if seg is not None and rd is not None and rd.accel is not None:
                s_m = data.oMf[frame_of[seg]]
                a_s = s_m.rotation @ np.asarray(rd.accel, float) - _UP
                r = o_m.act(lever) - s_m.translation
                a_c = a_s + _cross(alpha, r) + _cross(w, _cross(w, r))
                used[seg] += 1
            else:  # the model's COM acceleration: spatial at the COM plus omega x v
                v_l, a_l = data.v[j], data.a[j]
                v_c = v_l.linear + _cross(v_l.angular, lever)
                a_c = rot @ (a_l.linear + _cross(a_l.angular, lever) + _cross(v_l.angular, v_c))
            total += inertia.mass * (a_c + _UP)
        out[k] = total
    n = max(len(q), 1)
    return ImuForce(out, {s: c / n for s, c in used.items()})
