"""Force plates: plate wrench to world, centre of pressure, and which foot stands on a plate."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from exo_core.errors import ConfigError

FOOT_CHOICES = ("auto", "foot_r", "foot_l", "seat")


class PlateConfigError(ConfigError):
    """Raised for a force plate whose configuration is missing or invalid."""


@dataclass(frozen=True)
class Plate:
    """A force plate's pose in ``world`` and how its load is applied.

    ``position``: the plate frame origin in ``world`` (m); ``rotation``: plate axes in world;
    ``surface``: height of the plate surface above the plate origin along the plate z axis
    (m, 0 when the origin lies on the surface); ``foot``: ``auto`` (nearest foot to the centre
    of pressure), a fixed foot, or ``seat`` (a seat plate: its load acts on the pelvis);
    ``threshold``: vertical force (N) under which the plate
    applies nothing.
    """

    name: str
    position: np.ndarray
    rotation: np.ndarray
    surface: float = 0.0
    foot: str = "auto"
    threshold: float = 20.0

    @classmethod
    def from_config(cls, name: str, cfg: Mapping[str, object]) -> Plate:
        """Build from a config mapping with ``position``, optional ``rpy`` (rad), ``surface``,
        ``foot`` and ``threshold``.
        """
        try:
            position = np.asarray(cfg["position"], dtype=float)
        except KeyError:
            raise PlateConfigError(f"plate {name!r}: no 'position' in config") from None
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise PlateConfigError(f"plate {name!r}: position must be 3 finite numbers (m)")
        rpy = np.asarray(cfg.get("rpy", (0.0, 0.0, 0.0)), dtype=float)
        if rpy.shape != (3,):
            raise PlateConfigError(f"plate {name!r}: rpy must be 3 angles (rad)")
        foot = str(cfg.get("foot", "auto"))
        if foot not in FOOT_CHOICES:
            raise PlateConfigError(f"plate {name!r}: foot must be one of {FOOT_CHOICES}")
        threshold = float(cfg.get("threshold", 20.0))  # type: ignore[arg-type]
        if threshold < 0:
            raise PlateConfigError(f"plate {name!r}: threshold must be >= 0 N")
        rot = pin.rpy.rpyToMatrix(*rpy)  # URDF rpy: Rz(yaw) Ry(pitch) Rx(roll)
        return cls(name, position, rot, float(cfg.get("surface", 0.0)), foot, threshold)  # type: ignore[arg-type]

    @cached_property
    def axis_aligned(self) -> bool:
        """Plate axes are the world axes (the rotation is exactly the identity)."""
        return bool(np.array_equal(self.rotation, np.eye(3)))


@dataclass(frozen=True)
class FootLoad:
    """Ground load on one foot, world frame: force (3,), centre of pressure (3,) on z = 0."""

    force: np.ndarray
    cop: np.ndarray

    @property
    def wrench(self) -> np.ndarray:
        """Spatial force at the world origin (as :func:`rnea_with_loads` takes it): the force
        and ``cop x force`` (written out: ``np.cross`` costs about 25 us a call).
        """
        (x, y, z), (fx, fy, fz) = self.cop, self.force
        return np.array([fx, fy, fz, y * fz - z * fy, z * fx - x * fz, x * fy - y * fx])


@dataclass(frozen=True)
class GroundLoad:
    """A plate's load on the body in ``world``: force, moment about the world origin, COP."""

    plate: str
    force: np.ndarray
    moment: np.ndarray
    cop: np.ndarray

    @property
    def wrench(self) -> np.ndarray:
        """Spatial force (linear, angular) at the world origin, world axes."""
        return np.concatenate([self.force, self.moment])


def plate_load(plate: Plate, force: np.ndarray, moment: np.ndarray) -> GroundLoad | None:
    """Express a plate's wrench (on the body, about the plate origin, plate frame) in world.

    Returns None when the force normal to the plate is not positive or under the threshold.
    An axis-aligned plate (the usual case) is computed on floats, the same arithmetic without
    the rotation (multiplying by an exact identity changes no finite value).
    """
    fx, fy, fz = np.asarray(force[:3], float).tolist()
    mx, my, mz = np.asarray(moment[:3], float).tolist()
    if fz <= 0.0 or fz < plate.threshold:
        return None
    d = plate.surface
    cx, cy = (d * fx - my) / fz, (mx + d * fy) / fz
    if plate.axis_aligned:
        px, py, pz = plate.position.tolist()
        return GroundLoad(
            plate.name,
            np.array((fx, fy, fz)),
            np.array(
                (mx + (py * fz - pz * fy), my + (pz * fx - px * fz), mz + (px * fy - py * fx))
            ),
            np.array((px + cx, py + cy, pz + d)),
        )
    # force, moment and COP (rows) rotated to world in one product
    f_w, m_w, cop_w = np.array(((fx, fy, fz), (mx, my, mz), (cx, cy, d))) @ plate.rotation.T
    m_w += _cross(plate.position, f_w)
    return GroundLoad(plate.name, f_w, m_w, plate.position + cop_w)


def assign_foot(
    plate: Plate, cop: np.ndarray, feet: Mapping[str, tuple[Sequence[float], Sequence[float]]]
) -> str:
    """Foot standing on the plate: fixed by config, else the foot whose heel-toe segment is
    nearest the centre of pressure (horizontal distance). ``feet``: name -> (heel, toe),
    arrays or float sequences. ``""`` when no distance is finite (a non-finite centre of
    pressure or foot position): the load cannot be placed.
    """
    if plate.foot != "auto":
        return plate.foot
    best, best_d = "", math.inf
    p = (float(cop[0]), float(cop[1]))
    for name, (heel, toe) in feet.items():
        d = _segment_distance(p, (float(heel[0]), float(heel[1])), (float(toe[0]), float(toe[1])))
        if d < best_d:
            best, best_d = name, d
    return best


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors, the same arithmetic without its axis handling (25 us
    a call, a live hot spot).
    """
    (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _segment_distance(
    p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]
) -> float:
    """Distance of the 2-D point ``p`` from the segment ``a``-``b`` (plain floats: this runs
    twice per plate and frame live).
    """
    (px, py), (ax, ay), (bx, by) = p, a, b
    abx, aby = bx - ax, by - ay
    t = ((px - ax) * abx + (py - ay) * aby) / max(abx * abx + aby * aby, 1e-12)
    t = min(max(t, 0.0), 1.0)
    dx, dy = px - (ax + t * abx), py - (ay + t * aby)
    return math.sqrt(dx * dx + dy * dy)
