"""A knee whose centre moves with the knee angle (the tibia origin of OpenSim's Gait2354,
Gait2392 and Rajagopal knees, a Yamaguchi-Zajac CustomJoint): the knee centre's offset from
its hinge position as natural cubic splines of the project's knee angle.

The offset's two components are splines in a path frame turned by ``tilt`` (rad, in the
sense of hip flexion) against the thigh frame (x forward, z up at zero), which is how an
OpenSim femur frame sits against the project's thigh (whose -z axis is the hip-knee line).
A model with this knee and one with a plain hinge read the same coordinates. In the model the
offset is two prismatic joints (thigh x, then z) between the thigh and the knee rotation,
prescribed by the knee angle; their generalized forces are added to the knee's through the
path's derivative (``tau_knee + tau_x dx/dk + tau_z dz/dk``: the generalized force of the
coupled coordinate, which is what OpenSim reports).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from exo_core.errors import ConfigError


class KneePathError(ConfigError):
    """Raised for a knee path that is not a function of the knee angle."""


def _check(name: str, angle: np.ndarray, value: np.ndarray) -> None:
    if angle.size != value.size or angle.size < 3:
        raise KneePathError(f"knee_path: angle_{name} and {name} need the same length, >= 3")
    if not (np.isfinite(angle).all() and np.isfinite(value).all()):
        raise KneePathError(f"knee_path: every {name} knot must be a finite number")
    if np.any(np.diff(angle) <= 0):
        raise KneePathError(f"knee_path: angle_{name} must increase")
    if np.max(np.abs(value)) > 0.1:
        raise KneePathError(f"knee_path: {name} offsets above 0.1 m: check the units (m)")


@dataclass(frozen=True)
class KneePath:
    """Knots of the knee centre's offset (m) in the path frame versus the knee angle (rad,
    flexion positive): ``x`` forward at ``angle_x``, ``z`` up at ``angle_z``; ``tilt`` (rad):
    the path frame turned against the thigh frame.
    """

    angle_x: tuple[float, ...]
    x: tuple[float, ...]
    angle_z: tuple[float, ...]
    z: tuple[float, ...]
    tilt: float = 0.0

    def __post_init__(self) -> None:
        """Check the knots: at least 3 per axis, increasing angles, finite values."""
        _check("x", np.asarray(self.angle_x, float), np.asarray(self.x, float))
        _check("z", np.asarray(self.angle_z, float), np.asarray(self.z, float))
        if not (np.isfinite(self.tilt) and abs(self.tilt) < 0.5):
            raise KneePathError("knee_path: tilt must be a finite angle within 0.5 rad")

    @cached_property
    def _splines(self) -> tuple[Any, Any, np.ndarray]:
        from scipy.interpolate import CubicSpline  # lazy: `exo --help` loads no SciPy

        c, s = np.cos(self.tilt), np.sin(self.tilt)
        return (CubicSpline(np.asarray(self.angle_x, float), np.asarray(self.x, float),
                            bc_type="natural"),
                CubicSpline(np.asarray(self.angle_z, float), np.asarray(self.z, float),
                            bc_type="natural"),
                np.array([[c, -s], [s, c]]))

    def offset(self, knee: float, nu: int = 0) -> tuple[float, float]:
        """Thigh-frame (x, z) offset (m) at ``knee`` (rad), or its ``nu``-th derivative."""
        sx, sz, rot = self._splines
        x, z = rot @ np.array([float(sx(knee, nu)), float(sz(knee, nu))])
        return float(x), float(z)

    def states(self, k: float, kd: float, kdd: float) -> tuple[np.ndarray, ...]:
        """Offset positions, velocities, accelerations (each thigh-frame (x, z)) and
        d(offset)/dk at knee angle ``k``, rate ``kd`` and acceleration ``kdd``.
        """
        p, d1, d2 = (np.array(self.offset(k, nu)) for nu in (0, 1, 2))
        return p, d1 * kd, d2 * kd**2 + d1 * kdd, d1

    def to_config(self) -> dict[str, Any]:
        """The config form (``subject.knee_path``)."""
        return {"tilt": float(self.tilt),
                "angle_x": [float(v) for v in self.angle_x], "x": [float(v) for v in self.x],
                "angle_z": [float(v) for v in self.angle_z], "z": [float(v) for v in self.z]}
