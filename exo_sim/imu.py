"""Synthetic IMU streams from trial kinematics: noise, bias, any rate, and a harder walk.

The readings come from forward kinematics alone, not from the estimator's measurement model
(:mod:`exo_sensors.imu_model`), so a test against them can catch a bug in that model: each
sensor's pose is evaluated at ``t - h``, ``t`` and ``t + h``; the specific force is the
second central difference of its origin minus gravity, the angular velocity the log map of
the relative rotation. :class:`HardWalk` adds what real body-worn sensors have: soft tissue,
mountings other than those the estimator is told, misaligned axes, pelvis sway
(:class:`SwayedKinematics`). The error bounds and the default noise: ``docs/accuracy.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import pinocchio as pin

from exo_core.errors import ExoError
from exo_dynamics.model import Biped
from exo_sensors.imu_model import GRAVITY, MOUNT_JOINT, Mount
from exo_sim.gait_reference import GaitPattern

MIN_RATE, MAX_RATE = 100.0, 1000.0
STEP = 2.5e-4  # s, the finite-difference step h


class ImuSimError(ExoError, ValueError):
    """Raised for invalid simulation settings."""


class Kinematics(Protocol):
    """What the simulator needs of a trial: coordinates at any times and the gait pattern."""

    @property
    def pattern(self) -> GaitPattern:
        """The trial's gait pattern (cycle timing)."""

    def coordinates(self, t: np.ndarray, deriv: int = 0) -> np.ndarray:
        """(n, 9) coordinates in ``COORDINATES`` order (or their time derivatives)."""
        ...


@dataclass(frozen=True)
class ImuNoise:
    """Noise and bias standard deviations (SI units; bias drawn once per sensor axis)."""

    gyro_std: float = 0.01
    gyro_bias_std: float = 0.005
    accel_std: float = 0.05
    accel_bias_std: float = 0.05
    orientation_deg: float = 1.0


@dataclass(frozen=True)
class SoftTissue:
    """Oscillation of a sensor on its segment through that leg's stance.

    ``accel``: peak linear acceleration (m/s^2) along the sensor's segment-frame x (the
    anterior direction, across the bone) and ``axial`` times it along z; ``rotation_deg``:
    peak wobble about the segment's sagittal axis; ``frequency`` Hz. The envelope rises over
    the first 6 % of the cycle after heel strike and falls to zero over the last fifth of
    stance, so swing is quiet.
    """

    accel: float
    rotation_deg: float
    frequency: float = 10.0
    axial: float = 0.3


DEFAULT_TISSUE = {"shank": SoftTissue(5.0, 0.3, 10.0), "thigh": SoftTissue(3.0, 0.3, 8.0)}
"""Segment kind -> oscillation: a few m/s^2 on the shank at ~10 Hz (real Xsens data show
+/-7 m/s^2), less on the thigh; pelvis and feet sit on bone."""


@dataclass(frozen=True)
class MountErrors:
    """How far the true mountings are from the ones the estimator is told.

    ``mount_deg``: std of each sensor's rotation about its segment's sagittal axis (how it
    sits on the limb); ``misalign_deg``: std of a further rotation about a random axis
    (sensor axes out of the sagittal plane); ``mount_mm``: std of the position error per axis.
    """

    mount_deg: float = 5.0
    misalign_deg: float = 2.0
    mount_mm: float = 10.0


@dataclass(frozen=True)
class HardWalk:
    """What makes a synthetic walk harder; see :meth:`apply`. The clean generator is
    :func:`simulate_imus` without ``tissue``, on the trial's own kinematics and mountings.
    """

    tissue: Mapping[str, SoftTissue] = field(default_factory=lambda: dict(DEFAULT_TISSUE))
    mounts: MountErrors = field(default_factory=MountErrors)
    sway_mm: tuple[float, float] = (20.0, 5.0)  # pelvis fore-aft, vertical

    def apply(self, kin: Kinematics, nominal: Mapping[str, Mount],
              rng: np.random.Generator) -> tuple[SwayedKinematics, dict[str, Mount]]:
        """The harder trial: swayed kinematics and the true (perturbed) mountings."""
        swayed = SwayedKinematics(kin, *self.sway_mm)
        return swayed, perturb_mounts(nominal, self.mounts, rng)


@dataclass(frozen=True)
class ImuStreams:
    """Samples of every sensor at ``t``: gyro/accel (T, S, 3), quaternion (T, S, 4; xyzw)."""

    t: np.ndarray
    segments: tuple[str, ...]
    gyro: np.ndarray
    accel: np.ndarray
    orientation: np.ndarray
    gyro_bias: np.ndarray  # (S, 3) drawn biases, for reference
    accel_bias: np.ndarray


@dataclass(frozen=True)
class SwayedKinematics:
    """A trial whose pelvis translation carries extra sway the legs do not follow.

    ``x_mm``/``z_mm``: amplitudes of sinusoids at ``x_hz``/``z_hz`` (not harmonics of the
    stride) added to pelvis_x and pelvis_z; the joint angles are unchanged, so the stance
    foot slides and lifts by as much: pelvis and leg kinematics that do not agree with a
    foot fixed on the belt, as in real recordings.
    """

    base: Kinematics
    x_mm: float = 20.0
    z_mm: float = 5.0
    x_hz: float = 0.31
    z_hz: float = 1.37

    @property
    def pattern(self) -> GaitPattern:
        """The gait pattern of the underlying trial."""
        return self.base.pattern

    def coordinates(self, t: np.ndarray, deriv: int = 0) -> np.ndarray:
        """The base coordinates with the sway added to pelvis_x and pelvis_z."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = self.base.coordinates(t, deriv).copy()
        for col, amp, hz in ((0, self.x_mm, self.x_hz), (1, self.z_mm, self.z_hz)):
            if amp == 0.0:
                continue
            w = 2 * np.pi * hz
            out[:, col] += 1e-3 * amp * w**deriv * np.sin(w * t + deriv * np.pi / 2)
        return out


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def stance_envelope(pattern: GaitPattern, t: np.ndarray, leg: str) -> np.ndarray:
    """0 in swing, 1 through most of stance: rises over the first 6 % of the cycle after
    heel strike, falls over the last fifth of stance.
    """
    frac = pattern.cycle_fraction(t, leg)
    st = pattern.stance_fraction
    return _smoothstep(frac / 0.06) * (1.0 - _smoothstep((frac - 0.8 * st) / (0.2 * st))) * (
        frac < st
    )


def _kind(segment: str) -> str:
    return segment.split("_", 1)[0]


def _tissue_motion(tissue: SoftTissue, env: np.ndarray, t: np.ndarray,
                   phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Displacement (n, 3; segment frame) and sagittal wobble angle (n,) of a sensor."""
    w = 2 * np.pi * tissue.frequency
    s = env * np.sin(w * t + phase)
    disp = np.zeros((t.size, 3))
    disp[:, 0] = tissue.accel / w**2 * s
    disp[:, 2] = tissue.axial * tissue.accel / w**2 * env * np.sin(w * t + 2.0 * phase)
    return disp, np.deg2rad(tissue.rotation_deg) * s


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def perturb_mounts(mounts: Mapping[str, Mount], errors: MountErrors,
                   rng: np.random.Generator) -> dict[str, Mount]:
    """The true mountings: each nominal one turned about its segment's y axis by a draw of
    ``mount_deg``, then about a random axis by ``misalign_deg``, and moved by ``mount_mm``.
    """
    out = {}
    for seg, m in mounts.items():
        turn = _rot_y(rng.normal(0.0, np.deg2rad(errors.mount_deg)))
        mis = pin.exp3(rng.normal(0.0, np.deg2rad(errors.misalign_deg) / np.sqrt(3.0), 3))
        pos = np.asarray(m.position, float) + rng.normal(0.0, 1e-3 * errors.mount_mm, 3)
        out[seg] = Mount(seg, turn @ mis @ np.asarray(m.rotation, float), pos)
    return out


def sensor_poses(biped: Biped, kin: Kinematics, mounts: Mapping[str, Mount], t: np.ndarray,
                 tissue: Mapping[str, SoftTissue] | None = None,
                 phases: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, S, 3) and rotations (T, S, 3, 3) of the sensors at ``t`` from
    forward kinematics (segment placements only) and, with ``tissue`` (segment kind ->
    oscillation), soft-tissue motion with phases ``phases`` (one per sensor).
    """
    model, data = biped.model, biped.data
    qs = kin.coordinates(t)
    segs = list(mounts)
    jids = [model.getJointId(MOUNT_JOINT[s]) for s in segs]
    local = []
    for i, seg in enumerate(segs):
        m = mounts[seg]
        rot = np.repeat(np.asarray(m.rotation, float)[None], t.size, axis=0)
        pos = np.repeat(np.asarray(m.position, float)[None], t.size, axis=0)
        osc = tissue.get(_kind(seg)) if tissue else None
        if osc is not None and seg != "pelvis":
            env = stance_envelope(kin.pattern, t, seg[-1])
            disp, ang = _tissue_motion(osc, env, t, 0.0 if phases is None else phases[i])
            pos = pos + disp
            rot = np.array([_rot_y(a) @ r for a, r in zip(ang, rot, strict=True)])
        local.append((rot, pos))
    p = np.empty((t.size, len(segs), 3))
    r = np.empty((t.size, len(segs), 3, 3))
    for k in range(t.size):
        pin.forwardKinematics(model, data, biped.to_pin(qs[k]))
        for i, jid in enumerate(jids):
            oM = data.oMi[jid]
            rot, pos = local[i]
            r[k, i] = oM.rotation @ rot[k]
            p[k, i] = oM.rotation @ pos[k] + oM.translation
    return p, r


def simulate_imus(
    biped: Biped,
    kin: Kinematics,
    mounts: Mapping[str, Mount],
    duration: float,
    rate: float = 200.0,
    noise: ImuNoise | None = None,
    rng: np.random.Generator | None = None,
    tissue: Mapping[str, SoftTissue] | None = None,
    step: float = STEP,
) -> ImuStreams:
    """Readings of ``mounts`` over ``duration`` s at ``rate`` Hz (100-1000) from finite
    differences of the sensor poses of ``kin``, with ``noise`` (default :class:`ImuNoise`;
    ``ImuNoise(0, 0, 0, 0, 0)`` gives exact readings). ``mounts`` are where the sensors
    truly sit (for a harder walk, :meth:`HardWalk.apply`'s); ``tissue``: soft-tissue
    oscillation per segment kind (e.g. :data:`DEFAULT_TISSUE`; its phases are drawn after the
    noise, so a clean and a soft-tissue simulation with the same seed share their noise).
    ``step``: the finite-difference step h (s).
    """
    if not MIN_RATE <= rate <= MAX_RATE:
        raise ImuSimError(f"IMU rate {rate} Hz outside {MIN_RATE:.0f}-{MAX_RATE:.0f} Hz")
    noise = noise or ImuNoise()
    rng = rng or np.random.default_rng(0)
    t = np.arange(round(duration * rate)) / rate
    n_s = len(mounts)
    gb = rng.normal(0.0, noise.gyro_bias_std, (n_s, 3))
    ab = rng.normal(0.0, noise.accel_bias_std, (n_s, 3))
    gyro_noise = rng.normal(0.0, noise.gyro_std, (t.size, n_s, 3))
    accel_noise = rng.normal(0.0, noise.accel_std, (t.size, n_s, 3))
    phases = rng.uniform(0.0, 2 * np.pi, n_s) if tissue else None
    h = step
    pos, rot = (np.stack(x) for x in zip(
        *(sensor_poses(biped, kin, mounts, t + d, tissue, phases) for d in (-h, 0.0, h)),
        strict=True))
    acc_world = (pos[2] - 2.0 * pos[1] + pos[0]) / h**2 + np.array([0.0, 0.0, GRAVITY])
    accel = np.einsum("tsji,tsj->tsi", rot[1], acc_world)
    gyro = np.empty((t.size, n_s, 3))
    quat = np.empty((t.size, n_s, 4))
    for k in range(t.size):
        for i in range(n_s):
            gyro[k, i] = pin.log3(rot[0, k, i].T @ rot[2, k, i]) / (2.0 * h)
            quat[k, i] = pin.Quaternion(rot[1, k, i]).coeffs()
    gyro += gb + gyro_noise
    accel += ab + accel_noise
    if noise.orientation_deg > 0:
        quat = _perturb(quat, np.deg2rad(noise.orientation_deg), rng)
    return ImuStreams(t, tuple(mounts), gyro, accel, quat, gb, ab)


def _perturb(quat: np.ndarray, std: float, rng: np.random.Generator) -> np.ndarray:
    out = np.empty_like(quat)
    for idx in np.ndindex(quat.shape[:-1]):
        rot = pin.Quaternion(quat[idx]).matrix() @ pin.exp3(rng.normal(0.0, std, 3))
        out[idx] = pin.Quaternion(rot).coeffs()
    return out
