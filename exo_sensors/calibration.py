"""Sensor-to-segment calibration a wearer can do: a static standing pose, then walking.

Standing defines the model's zero pose (every segment upright, feet flat), so each sensor's
mean specific force over the still window is its segment's z axis in sensor axes. The
sagittal axis (segment y, pointing left) of a leg sensor is the principal axis of its gyro
while walking, made orthogonal to z; its sign is the one for which the fastest rotations
are forward (a segment's distal end swings forward faster than it moves back in stance),
and, where orientations are given, every sensor's y axis is made to agree in the global
frame with the legs' mean (this also gives the pelvis, whose gyro carries obliquity and yaw
as much as tilt). Segment x = y x z. The result is each sensor's rotation in its segment.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exo_core.errors import ExoError
from exo_sensors.imu_model import GRAVITY

LEG_SEGMENTS = ("thigh_r", "shank_r", "thigh_l", "shank_l")
"""Segments whose gyro sign rule (fast forward swing) holds."""


class CalibrationError(ExoError, ValueError):
    """Raised when the data cannot calibrate a sensor (no still window, no movement)."""


@dataclass(frozen=True)
class SensorSeries:
    """One sensor's samples: accel and gyro (T, 3) in sensor axes; quaternions (T, 4,
    x y z w, sensor in a z-up global frame) or None.
    """

    accel: np.ndarray
    gyro: np.ndarray
    quat: np.ndarray | None = None


@dataclass(frozen=True)
class Calibration:
    """Per segment: rotation (3x3, sensor axes in the segment frame), the still window
    (first and last sample index), the accelerometer's norm at rest, and notes.
    """

    rotations: dict[str, np.ndarray]
    still: tuple[int, int]
    rest_norm: dict[str, float]
    notes: list[str]


def still_window(series: Mapping[str, SensorSeries], rate: float, gyro_max: float = 0.25,
                 min_s: float = 0.5, search_s: float = 3.0,
                 notes: list[str] | None = None) -> tuple[int, int]:
    """The standing pose a trial starts with: the first run of at least ``min_s`` in which
    every gyro reads below ``gyro_max`` rad/s; failing that, the quietest ``min_s`` of the
    first ``search_s`` s (noted) while its peak rate stays under four times ``gyro_max``.
    """
    g = np.max([np.linalg.norm(s.gyro, axis=1) for s in series.values()], axis=0)
    need = max(int(min_s * rate), 2)
    quiet = g < gyro_max
    start = None
    for k, ok in enumerate(quiet):
        if ok and start is None:
            start = k
        if not ok and start is not None:
            if k - start >= need:
                return start, k - 1
            start = None
    if start is not None and len(quiet) - start >= need:
        return start, len(quiet) - 1
    span = min(len(g), int(search_s * rate))
    if span >= need:
        peaks = np.array([g[k : k + need].max() for k in range(span - need + 1)])
        k = int(np.argmin(peaks))
        if peaks[k] < 4 * gyro_max:
            if notes is not None:
                notes.append(
                    f"no {min_s} s still under {gyro_max} rad/s: the quietest {min_s} s "
                    f"(samples {k}-{k + need - 1}, peak {peaks[k]:.2f} rad/s) taken as standing"
                )
            return k, k + need - 1
    raise CalibrationError(
        f"no still window of {min_s} s (every gyro under {gyro_max} rad/s): stand still at "
        "the start of the recording"
    )


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of an x, y, z, w quaternion (normalised)."""
    return pin.Quaternion(np.asarray(q, float) / np.linalg.norm(q)).matrix()


def _principal_axis(gyro: np.ndarray, z: np.ndarray) -> np.ndarray:
    g = gyro - np.outer(gyro @ z, z)  # rotation about the long axis removed
    _, _, vt = np.linalg.svd(g - g.mean(axis=0), full_matrices=False)
    return _unit(vt[0] - (vt[0] @ z) * z)


def calibrate(series: Mapping[str, SensorSeries], rate: float,
              moving: slice | None = None) -> Calibration:
    """Mountings from a recording that starts standing and then walks (``moving``: the
    walking samples; default everything after the still window).
    """
    if not series:
        raise CalibrationError("no sensors to calibrate")
    notes: list[str] = []
    a, b = still_window(series, rate, notes=notes)
    walk = moving or slice(b + 1, None)
    z_axis: dict[str, np.ndarray] = {}
    rest: dict[str, float] = {}
    y_axis: dict[str, np.ndarray] = {}
    for seg, s in series.items():
        f = s.accel[a : b + 1].mean(axis=0)
        rest[seg] = float(np.linalg.norm(f))
        if abs(rest[seg] - GRAVITY) > 0.5:
            notes.append(
                f"{seg}: accelerometer reads {rest[seg]:.2f} m/s^2 at rest (not {GRAVITY}): "
                "scale or bias fault; its direction is used"
            )
        z_axis[seg] = _unit(f)
        gw = s.gyro[walk]
        if len(gw) < int(2 * rate) or np.linalg.norm(gw.std(axis=0)) < 0.2:
            raise CalibrationError(f"{seg}: too little movement after the still window")
        y = _principal_axis(gw, z_axis[seg])
        if seg in LEG_SEGMENTS:
            rate_fwd = -(gw @ y)  # segment angle rate about -y if y is right
            hi, lo = np.percentile(rate_fwd, [99.5, 0.5])
            if hi < -lo:
                y = -y
        y_axis[seg] = y
    quats = {seg: s.quat for seg, s in series.items() if s.quat is not None}
    if len(quats) == len(series):
        y_axis = _agree_in_global(series, y_axis, z_axis, (a, b), notes)
    else:
        notes.append("no orientations: foot and pelvis y signs from their gyro alone")
        for side in "rl":
            foot, shank = f"foot_{side}", f"shank_{side}"
            if foot in y_axis and shank in series:
                c = np.corrcoef(series[foot].gyro[walk] @ y_axis[foot],
                                series[shank].gyro[walk] @ y_axis[shank])[0, 1]
                if c < 0:
                    y_axis[foot] = -y_axis[foot]
    rots = {}
    for seg in series:
        z = z_axis[seg]
        y = _unit(y_axis[seg] - (y_axis[seg] @ z) * z)
        x = np.cross(y, z)
        rots[seg] = np.vstack([x, y, z])
    return Calibration(rots, (a, b), rest, notes)


def _valid_quat_index(quat: np.ndarray, still: tuple[int, int]) -> int | None:
    """Index of the unit quaternion (norm within 1e-3) nearest the still window's middle."""
    norm = np.linalg.norm(quat, axis=1)
    ok = np.flatnonzero(np.isfinite(norm) & (np.abs(norm - 1.0) <= 1e-3))
    if not ok.size:
        return None
    mid = (still[0] + still[1]) // 2
    return int(ok[np.argmin(np.abs(ok - mid))])


def _agree_in_global(series: Mapping[str, SensorSeries], y_axis: dict[str, np.ndarray],
                     z_axis: dict[str, np.ndarray], still: tuple[int, int],
                     notes: list[str]) -> dict[str, np.ndarray]:
    """Flip each y axis to agree, in the global frame at rest, with the legs' mean; the
    pelvis takes that mean (its own gyro axis is not its tilt axis).
    """
    glob = {}
    for seg, s in series.items():
        k = _valid_quat_index(s.quat, still)  # type: ignore[arg-type]
        if k is None:
            notes.append(f"{seg}: no valid orientation near the still window; not used")
            continue
        glob[seg] = _rot(s.quat[k])  # type: ignore[index]
    legs = [glob[s] @ y_axis[s] for s in LEG_SEGMENTS if s in y_axis and s in glob]
    if not legs:
        return y_axis
    ref = _unit(np.mean(legs, axis=0))
    ref = _unit(ref - ref[2] * np.array([0.0, 0.0, 1.0]))
    out = {}
    for seg, y in y_axis.items():
        if seg not in glob:
            out[seg] = y
            continue
        if seg in ("pelvis", "torso"):
            yp = glob[seg].T @ ref
            out[seg] = _unit(yp - (yp @ z_axis[seg]) * z_axis[seg])
            notes.append(f"{seg}: sagittal axis from the legs' mean axis (orientations)")
            continue
        out[seg] = y if (glob[seg] @ y) @ ref >= 0 else -y
    return out
