"""Segment parameters of the planar lower-limb model from body mass and height.

Two published tables are shipped:

* ``winter``: Dempster's cadaver data as adapted by Winter (2009), *Biomechanics and Motor
  Control of Human Movement*, 4th ed., Table 4.1 (mass fraction, centre of mass from the
  proximal end, radius of gyration about the centre of mass, all as fractions of segment
  length), with segment lengths from the body-height fractions of Drillis and Contini (1966)
  reproduced in Winter's Fig. 4.1.
* ``seed004``: the table of seed 004 (Dempster-Winter / Zatsiorsky-Seluyanov as adjusted by
  de Leva, its Table 02): head-neck, trunk and arms lumped into HAT, radius of gyration about
  the medio-lateral axis (its ``Kzz`` column), the same segment lengths.

Every segment value can be overridden (``length``, ``mass``, ``com`` as a fraction of length
from the proximal joint, ``com_x`` the COM's distance forward of the segment axis in m,
``inertia`` about the COM for the sagittal axis in kg m^2).

Optionally (:func:`with_trunk`) the HAT is split into a pelvis and a torso on a lumbar joint.
The pelvis takes its parameters from OpenSim's gait models (gait2392 / Gait10dof18musc,
Anderson and Pandy 1999, scaled to the subject's height and mass: ``subject01.osim`` in
``validation/opensim_subject01_walk``); the torso is the rest of the HAT, so that with the
lumbar joint at zero pelvis and torso are the HAT exactly (same mass, COM and inertia).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from exo_core.errors import ExoError
from exo_dynamics.knee_path import KneePath

SEGMENTS = ("hat", "thigh", "shank", "foot")


class AnthropometryError(ExoError, ValueError):
    """Raised for an unknown table, segment or an invalid override."""


@dataclass(frozen=True)
class SegmentFractions:
    """Tabulated fractions for one segment."""

    mass: float  # fraction of body mass
    com: float  # COM distance from the proximal joint / segment length
    gyration: float  # sagittal radius of gyration about the COM / segment length
    length: float  # segment length / body height


_FOOT = math.hypot(0.152 * 0.75, 0.039)  # ankle to toe on the sole, / height

# Winter (2009) Table 4.1 and Fig. 4.1. HAT: greater trochanter to glenohumeral joint
# (0.818 H - 0.530 H); thigh: 0.530 H - 0.285 H; shank: 0.285 H - 0.039 H; foot: ankle to the
# head of metatarsal II, taken here as the ankle-to-toe-on-the-sole distance: 0.75 of the
# 0.152 H foot length forward and the 0.039 H ankle height down.
_WINTER = {
    "hat": SegmentFractions(mass=0.678, com=0.626, gyration=0.496, length=0.288),
    "thigh": SegmentFractions(mass=0.100, com=0.433, gyration=0.323, length=0.245),
    "shank": SegmentFractions(mass=0.0465, com=0.433, gyration=0.302, length=0.246),
    "foot": SegmentFractions(mass=0.0145, com=0.50, gyration=0.475, length=_FOOT),
}

# Seed 004 Table 02. HAT mass = head-neck 0.0694 + trunk 0.4346 + 2 x (arm 0.0271 + forearm
# 0.0162 + hand 0.0061); HAT COM and gyration (not tabulated for the lumped body) from Winter.
_SEED004 = {
    "hat": SegmentFractions(
        mass=0.0694 + 0.4346 + 2 * (0.0271 + 0.0162 + 0.0061),
        com=0.626,
        gyration=0.496,
        length=0.288,
    ),
    "thigh": SegmentFractions(mass=0.1416, com=0.433, gyration=0.329, length=0.245),
    "shank": SegmentFractions(mass=0.0433, com=0.433, gyration=0.246, length=0.246),
    "foot": SegmentFractions(mass=0.0137, com=0.429, gyration=0.245, length=_FOOT),
}

TABLES: dict[str, dict[str, SegmentFractions]] = {"winter": _WINTER, "seed004": _SEED004}

# Geometry that is not a segment parameter (fractions of body height, Winter Fig. 4.1).
FOOT_LENGTH = 0.152  # heel to toe
ANKLE_HEIGHT = 0.039  # ankle joint above the sole
HEEL_BEHIND_ANKLE = 0.25  # heel lies this fraction of foot length behind the ankle
HIP_SEPARATION = 0.10  # distance between the hip joint centres (display only in the plane)

# Pelvis of the split HAT, from subject01.osim (1.803 m, 72.6 kg): pelvis 11.375 kg, COM
# 0.0677 m above the hip-centre midpoint, Izz 0.0587 kg m^2 (gyration 0.0718 m); back joint
# 0.1512 m above and 0.0307 m behind that midpoint. Fractions of body mass / height.
PELVIS_MASS = 0.157
PELVIS_COM = 0.0375  # above the hip-centre midpoint
PELVIS_GYRATION = 0.040
LUMBAR_AT = (-0.0170, 0.0839)  # lumbar joint (x, z) from the hip-centre midpoint


@dataclass(frozen=True)
class Segment:
    """Physical parameters of one segment (SI units)."""

    name: str
    length: float  # m, proximal joint to distal joint (HAT: hip to shoulder; foot: ankle-toe)
    mass: float  # kg
    com: float  # m from the proximal joint along the segment
    inertia: float  # kg m^2 about the COM, sagittal (medio-lateral) axis
    com_x: float = 0.0  # m forward of the segment axis (thigh, shank; 0 in the tables)


@dataclass(frozen=True)
class FootGeometry:
    """Heel, toe and ankle placement of the foot (m, in the foot frame at the ankle)."""

    heel_x: float
    toe_x: float
    sole_z: float  # negative: the sole lies below the ankle


@dataclass(frozen=True)
class PlanarBody:
    """Mass (kg), COM (x, z) in its frame (m) and sagittal inertia about the COM (kg m^2)."""

    mass: float
    com: tuple[float, float]
    inertia: float


@dataclass(frozen=True)
class Trunk:
    """The HAT as a pelvis and a torso on a lumbar joint (axis -y, as pelvis_tilt).

    Pelvis frame: origin at the hip-centre midpoint, x forward and z up when upright. The
    lumbar joint sits at ``lumbar`` (x, z) in it; the torso frame has its origin there and is
    the pelvis frame turned by the lumbar angle (torso angle = pelvis_tilt + lumbar, positive
    leaning back: OpenSim's lumbar_extension).
    """

    pelvis: PlanarBody
    torso: PlanarBody
    lumbar: tuple[float, float]


@dataclass(frozen=True)
class Subject:
    """A subject's segments, the same for the right and left leg."""

    mass: float
    height: float
    table: str
    segments: dict[str, Segment]
    foot: FootGeometry
    hip_separation: float
    extra: dict[str, Any] = field(default_factory=dict)
    knee_path: KneePath | None = None  # None: a hinge knee; else the moving knee centre
    trunk: Trunk | None = None  # None: pelvis and torso welded into the HAT

    @property
    def total_mass(self) -> float:
        """Mass of the model: HAT plus two legs."""
        s = self.segments
        return s["hat"].mass + 2 * (s["thigh"].mass + s["shank"].mass + s["foot"].mass)


def _segment(name: str, frac: SegmentFractions, mass: float, height: float) -> Segment:
    length = frac.length * height
    seg_mass = frac.mass * mass
    return Segment(
        name=name,
        length=length,
        mass=seg_mass,
        com=frac.com * length,
        inertia=seg_mass * (frac.gyration * length) ** 2,
    )


def make_subject(
    mass: float,
    height: float,
    table: str = "winter",
    overrides: dict[str, dict[str, float]] | None = None,
) -> Subject:
    """Build a subject's segments from body mass (kg) and height (m) and optional overrides.

    ``overrides`` maps a segment name to any of ``length`` (m), ``mass`` (kg), ``com``
    (fraction of length from the proximal joint) and ``inertia`` (kg m^2 about the COM).
    A new length rescales the COM and, unless given, the inertia by the table's gyration.
    """
    if not (20.0 <= mass <= 250.0):
        raise AnthropometryError(f"body mass {mass} kg is outside 20-250 kg: check the units")
    if not (0.8 <= height <= 2.5):
        raise AnthropometryError(f"height {height} m is outside 0.8-2.5 m: check the units")
    try:
        fractions = TABLES[table]
    except KeyError:
        raise AnthropometryError(
            f"unknown table {table!r}; choose one of {sorted(TABLES)}"
        ) from None
    segments = {name: _segment(name, fractions[name], mass, height) for name in SEGMENTS}
    for name, values in (overrides or {}).items():
        if name not in segments:
            raise AnthropometryError(f"override for unknown segment {name!r}; known: {SEGMENTS}")
        segments[name] = _override(segments[name], fractions[name], values)
    foot_len = FOOT_LENGTH * height
    foot = FootGeometry(
        heel_x=-HEEL_BEHIND_ANKLE * foot_len,
        toe_x=(1.0 - HEEL_BEHIND_ANKLE) * foot_len,
        sole_z=-ANKLE_HEIGHT * height,
    )
    return Subject(
        mass=mass,
        height=height,
        table=table,
        segments=segments,
        foot=foot,
        hip_separation=HIP_SEPARATION * height,
    )


def _override(seg: Segment, frac: SegmentFractions, values: dict[str, float]) -> Segment:
    unknown = set(values) - {"length", "mass", "com", "inertia", "com_x"}
    if unknown:
        raise AnthropometryError(f"segment {seg.name}: unknown override keys {sorted(unknown)}")
    com_x = values.get("com_x", seg.com_x)
    if not isinstance(com_x, int | float) or not abs(com_x) <= 0.1:
        raise AnthropometryError(f"segment {seg.name}: com_x must be a number within 0.1 m")
    for key, val in values.items():
        if key == "com_x":
            continue
        if not isinstance(val, int | float) or val < 0 or (key != "inertia" and val == 0):
            raise AnthropometryError(f"segment {seg.name}: {key} must be a positive number")
    length = float(values.get("length", seg.length))
    mass = float(values.get("mass", seg.mass))
    com_frac = float(values.get("com", seg.com / seg.length))
    if not 0.0 <= com_frac <= 1.5:
        raise AnthropometryError(f"segment {seg.name}: com is a fraction of length, got {com_frac}")
    inertia = float(values.get("inertia", mass * (frac.gyration * length) ** 2))
    return replace(seg, length=length, mass=mass, com=com_frac * length, inertia=inertia,
                   com_x=float(com_x))


def _parallel_axis(parts: list[tuple[float, tuple[float, float], float]],
                   about: tuple[float, float]) -> float:
    return sum(i + m * ((c[0] - about[0]) ** 2 + (c[1] - about[1]) ** 2) for m, c, i in parts)


def with_trunk(subject: Subject, pelvis: PlanarBody | None = None,
               lumbar: tuple[float, float] | None = None) -> Subject:
    """``subject`` with its HAT split into pelvis and torso on a lumbar joint.

    ``pelvis`` (default: :data:`PELVIS_MASS`, :data:`PELVIS_COM`, :data:`PELVIS_GYRATION`
    scaled to the subject) and ``lumbar`` (default :data:`LUMBAR_AT` times height) in the
    pelvis frame; the torso is the HAT less the pelvis, so that at lumbar = 0 the two bodies
    have the HAT's mass, COM and inertia (the welded model's dynamics exactly).
    """
    hat, h = subject.segments["hat"], subject.height
    if pelvis is None:
        m = PELVIS_MASS * subject.mass
        pelvis = PlanarBody(m, (0.0, PELVIS_COM * h), m * (PELVIS_GYRATION * h) ** 2)
    if lumbar is None:
        lumbar = (LUMBAR_AT[0] * h, LUMBAR_AT[1] * h)
    mt = hat.mass - pelvis.mass
    if not 0.0 < pelvis.mass < hat.mass:
        raise AnthropometryError(f"pelvis mass {pelvis.mass:.3g} kg must be below the HAT's "
                                 f"{hat.mass:.3g} kg")
    ct = (-pelvis.mass * pelvis.com[0] / mt,
          (hat.mass * hat.com - pelvis.mass * pelvis.com[1]) / mt)
    hat_c = (0.0, hat.com)
    it = hat.inertia - _parallel_axis([(pelvis.mass, pelvis.com, pelvis.inertia),
                                       (mt, ct, 0.0)], hat_c)
    if it <= 0.0:
        raise AnthropometryError(
            f"the pelvis ({pelvis}) leaves the torso no inertia: the HAT's is {hat.inertia:.3g}"
        )
    torso = PlanarBody(mt, (ct[0] - lumbar[0], ct[1] - lumbar[1]), it)
    return replace(subject, trunk=Trunk(pelvis, torso, (float(lumbar[0]), float(lumbar[1]))))
