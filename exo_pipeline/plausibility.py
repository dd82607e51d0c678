"""Plausibility of inputs and estimates against physics and anatomy: warnings that name the
likely cause (units, subject mass), so a number that cannot be right is flagged, not
published silently.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from exo_core.names import COORDINATES
from exo_sensors.imu_model import GRAVITY

PEAK_BW = 5.0
"""A plate's vertical force above this many body weights is not walking, rising or a jump
landing of a healthy adult (walking peaks at about 1.2, running at 2.5-3)."""
MEAN_BW = (0.6, 1.4)
"""While a body stands or walks on the plates, their summed vertical force averages one body
weight (the centre of mass neither rises nor falls over the trial); outside this band the
units or the subject's mass are wrong."""
RANGES_DEG = {
    "pelvis_tilt": (-60.0, 60.0),
    "hip_r": (-50.0, 140.0), "hip_l": (-50.0, 140.0),
    "knee_r": (-20.0, 160.0), "knee_l": (-20.0, 160.0),
    "ankle_r": (-70.0, 60.0), "ankle_l": (-70.0, 60.0),
}
"""Anatomical ranges of motion (flexion / dorsiflexion positive) with about 10 deg margin."""
MAX_RATE = 30.0
"""rad/s: no hip, knee or ankle moves faster (a kick's knee extension peaks near 20-25 rad/s,
walking below 8); a faster estimate is a unit (deg/s as rad/s) or stamp error."""


MAX_GYRO = 40.0
"""rad/s: above the largest common MEMS range (2000 deg/s = 34.9 rad/s, where a sensor
saturates); no body segment turns that fast (a shank swings at 6-8 rad/s walking, near 20 in
a kick): a faster reading is deg/s given as rad/s."""
MAX_ACCEL = 20.0 * GRAVITY
"""m/s^2: above the largest common accelerometer range (16 g, where a sensor saturates);
heel-strike transients on the shank reach 5-10 g. A larger reading is a unit or scale error."""
MIN_MEAN_ACCEL = 0.5 * GRAVITY
"""m/s^2: a body-worn accelerometer's readings average about 1 g (gravity) over a trial; a
mean below half of it is a reading in g, not m/s^2."""


def imu_outside(gyro: np.ndarray | None, accel: np.ndarray | None) -> str | None:
    """Why one IMU sample cannot be right (``MAX_GYRO``, ``MAX_ACCEL``), or None."""
    if gyro is not None and float(gyro @ gyro) > MAX_GYRO**2:
        return (f"angular velocity above {MAX_GYRO:g} rad/s: deg/s given as rad/s "
                "(kinematics.implausible)")
    if accel is not None and float(accel @ accel) > MAX_ACCEL**2:
        return (f"acceleration above {MAX_ACCEL:.0f} m/s^2 (20 g): wrong units or scale "
                "(kinematics.implausible)")
    return None


def accel_unit_warning(topic: str, mean_norm: float) -> str | None:
    """A warning when a sensor's accelerations average (``mean_norm``, m/s^2) below
    ``MIN_MEAN_ACCEL``, or None.
    """
    if mean_norm < MIN_MEAN_ACCEL:
        return (f"{topic}: accelerations average {mean_norm:.2f} m/s^2, not about "
                f"{GRAVITY:.2f}: given in g instead of m/s^2?")
    return None


def plate_warnings(plates: Mapping[str, object], mass: float) -> list[str]:
    """Warnings for plate buffers (``t``, ``w`` rows of force and moment) of a trial."""
    weight = mass * GRAVITY
    out = []
    total: list[np.ndarray] = []
    for name, buf in plates.items():
        w = np.asarray(getattr(buf, "w", []), float)
        if w.size == 0:
            continue
        fz = w[:, 2]
        total.append(np.column_stack([np.asarray(buf.t), fz]))  # type: ignore[attr-defined]
        peak = float(np.max(np.abs(fz)))
        if peak > PEAK_BW * weight:
            out.append(
                f"plate {name}: vertical force up to {peak / weight:.0f} body weights "
                f"({peak:.0f} N): wrong units (N expected) or wrong subject.mass ({mass} kg)?"
            )
    if total and not out:
        t0 = max(float(a[0, 0]) for a in total)
        t1 = min(float(a[-1, 0]) for a in total)
        if t1 > t0:
            grid = np.linspace(t0, t1, 500)
            summed = sum(np.interp(grid, a[:, 0], a[:, 1]) for a in total)
            ratio = float(np.mean(summed)) / weight
            loaded = np.mean(summed > 0.2 * weight)
            if loaded > 0.9 and not MEAN_BW[0] <= ratio <= MEAN_BW[1]:
                out.append(
                    f"plates: summed vertical force averages {ratio:.2f} body weights while "
                    f"loaded: wrong subject.mass ({mass} kg) or force units?"
                )
    return out


def rate_warnings(qd: np.ndarray, names: Sequence[str] = COORDINATES) -> list[str]:
    """Warnings for estimated joint rates (T, 9) above ``MAX_RATE``."""
    out = []
    for j in RANGES_DEG:
        col = np.abs(qd[:, list(names).index(j)])
        bad = int(np.sum(col[np.isfinite(col)] > MAX_RATE))
        if bad:
            out.append(f"{j}: {bad} frames faster than {MAX_RATE:g} rad/s (up to "
                       f"{np.nanmax(col):.0f}): units (deg/s as rad/s) or stamps wrong?")
    return out


def angle_warnings(q: np.ndarray, names: Sequence[str] = COORDINATES) -> list[str]:
    """Warnings for estimated coordinates (T, 9) outside the anatomical ranges."""
    out = []
    for j, (lo, hi) in RANGES_DEG.items():
        col = np.rad2deg(q[:, list(names).index(j)])
        col = col[np.isfinite(col)]
        bad = int(np.sum((col < lo) | (col > hi)))
        if bad:
            out.append(
                f"{j}: {bad} frames outside {lo:g}..{hi:g} deg (range {col.min():.0f}.."
                f"{col.max():.0f}): degrees given as radians, a sensor mounting or sign wrong?"
            )
    return out


_RANGE_IDX = np.array([COORDINATES.index(j) for j in RANGES_DEG])
_RANGE_LO = np.deg2rad([lo for lo, _ in RANGES_DEG.values()])
_RANGE_HI = np.deg2rad([hi for _, hi in RANGES_DEG.values()])
_RANGE_NAMES = tuple(RANGES_DEG)


def outside_anatomy(q: np.ndarray, qd: np.ndarray) -> list[str]:
    """What of one frame (``COORDINATES`` order, rad, rad/s) is outside ``RANGES_DEG`` or
    faster than ``MAX_RATE`` (live: per-frame counts in ``/diagnostics``; offline
    :func:`angle_warnings` and :func:`rate_warnings` sum them).
    """
    v = np.asarray(q, float)[_RANGE_IDX]
    r = np.abs(np.asarray(qd, float)[_RANGE_IDX])
    out = [f"{_RANGE_NAMES[i]} outside {RANGES_DEG[_RANGE_NAMES[i]]} deg"
           for i in np.flatnonzero((v < _RANGE_LO) | (v > _RANGE_HI))]
    out += [f"{_RANGE_NAMES[i]} faster than {MAX_RATE:g} rad/s"
            for i in np.flatnonzero(r > MAX_RATE)]
    return out


def measured_outside(z: np.ndarray) -> str | None:
    """The first measured coordinate of one sample (``COORDINATES`` order, rad, NaN = not
    measured) outside ``RANGES_DEG``, as a rejection reason; None when all are inside.
    """
    v = np.asarray(z, float)[_RANGE_IDX]
    bad = np.flatnonzero((v < _RANGE_LO) | (v > _RANGE_HI))  # NaN compares False
    if not bad.size:
        return None
    name = _RANGE_NAMES[int(bad[0])]
    lo, hi = RANGES_DEG[name]
    return (f"{name} outside {lo:g}..{hi:g} deg (kinematics.implausible: reject): degrees "
            "given as radians, or a sign wrong?")


def any_measured_outside(z: np.ndarray) -> bool:
    """True when any row of ``z`` (N, ``COORDINATES``) has a measured angle outside range."""
    v = np.asarray(z, float)[:, _RANGE_IDX]
    return bool(np.any((v < _RANGE_LO) | (v > _RANGE_HI)))
