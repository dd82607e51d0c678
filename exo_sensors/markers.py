"""Markers -> joint centres -> sagittal coordinates (seed 002's Helen Hayes set-up).

Hip joint centres by Bell, Brand and Pedersen (1989) from the pelvis markers, knee and ankle
centres from the lateral marker and half the measured joint width (seed 002 eq. 4), sagittal
angles from the x-z projection of the segment lines. An occluded (NaN) marker blanks only
the coordinates that need it; offline, short gaps are bridged per marker by a cubic spline.
The marker map, the frames and the formulas: ``docs/pipeline.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from exo_core.errors import ExoError
from exo_dynamics.model import Biped
from exo_sensors.imu_model import SEGMENT_JOINT

BELL_1989 = {"posterior": 0.22, "distal": 0.30, "medial": 0.14}
"""HJC offsets from each ASIS as fractions of the inter-ASIS distance (Bell et al. 1989)."""

ROLES = ("THI", "KNE", "TIB", "ANK", "HEE", "TOE")
HELEN_HAYES = (
    "RASI", "LASI", "SACR", "OFFSET",
    *(f"{s}{r}" for s in "RL" for r in ROLES),
)  # fmt: skip
"""The 16 markers of seed 002's Helen Hayes set."""


class MarkerError(ExoError, ValueError):
    """Raised for an invalid marker map."""


@dataclass(frozen=True)
class MarkerMap:
    """Which marker plays which role, and the joint widths (m)."""

    pelvis: tuple[str, str, str] = ("RASI", "LASI", "SACR")
    legs: dict[str, dict[str, str]] = field(
        default_factory=lambda: {s: {r: f"{s.upper()}{r}" for r in ROLES} for s in "rl"}
    )
    knee_width: float = 0.10
    ankle_width: float = 0.07
    max_gap: float = 0.2

    @classmethod
    def from_config(cls, cfg: Mapping[str, object] | None) -> MarkerMap:
        """From the ``markers:`` section: ``pelvis: [RASI, LASI, SACR]``, ``right:``/
        ``left:`` role -> name maps (missing roles keep the default), ``knee_width``,
        ``ankle_width``, ``max_gap``.
        """
        cfg = dict(cfg or {})
        extra = set(cfg) - {"pelvis", "right", "left", "knee_width", "ankle_width", "max_gap"}
        if extra:
            raise MarkerError(f"markers: unknown keys {sorted(extra)}")
        base = cls()
        legs = {s: dict(v) for s, v in base.legs.items()}
        for key, side in (("right", "r"), ("left", "l")):
            over = dict(cfg.get(key) or {})  # type: ignore[call-overload]
            if set(over) - set(ROLES):
                raise MarkerError(f"markers.{key}: unknown roles {sorted(set(over) - set(ROLES))}")
            legs[side].update({str(k): str(v) for k, v in over.items()})
        names: Any = cfg.get("pelvis", base.pelvis)
        pelvis = tuple(str(n) for n in names)
        if len(pelvis) != 3:
            raise MarkerError("markers.pelvis: give [right ASIS, left ASIS, sacrum]")
        keys = ("knee_width", "ankle_width", "max_gap")
        vals = {k: float(cfg.get(k, getattr(base, k))) for k in keys}  # type: ignore[arg-type]
        if not all(np.isfinite(v) and v > 0 for v in vals.values()):
            raise MarkerError("markers: knee_width, ankle_width and max_gap must be positive")
        return cls(pelvis, legs, **vals)

    @property
    def names(self) -> list[str]:
        """Every marker the map uses."""
        return [*self.pelvis, *(n for s in "rl" for n in self.legs[s].values())]


def _angle_down(top: np.ndarray, bottom: np.ndarray) -> float:
    """Absolute angle (about -y) of a segment from its proximal to its distal point."""
    d = top - bottom
    return float(np.arctan2(-d[0], d[2]))


def _medial(a: np.ndarray, b: np.ndarray, c: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """Unit normal of triangle a-b-c, signed to point toward ``toward``."""
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n)
    return n if np.dot(toward - b, n) >= 0 else -n


def pelvis_frame(
    rasi: np.ndarray, lasi: np.ndarray, sacr: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(origin, rotation with columns x, y, z) of the pelvis from its three markers."""
    origin = 0.5 * (rasi + lasi)
    y = lasi - rasi
    y /= np.linalg.norm(y)
    x = origin - sacr
    x -= np.dot(x, y) * y
    x /= np.linalg.norm(x)
    return origin, np.column_stack([x, y, np.cross(x, y)])


def hip_centres(rasi: np.ndarray, lasi: np.ndarray, sacr: np.ndarray) -> dict[str, np.ndarray]:
    """Right and left hip joint centres by Bell et al. (1989)."""
    origin, rot = pelvis_frame(rasi, lasi, sacr)
    iad = float(np.linalg.norm(lasi - rasi))
    k = BELL_1989
    lateral = 0.5 - k["medial"]
    out = {}
    for side, sign in (("r", -1.0), ("l", 1.0)):
        local = iad * np.array([-k["posterior"], sign * lateral, -k["distal"]])
        out[side] = origin + rot @ local
    return out


def reconstruct(mmap: MarkerMap, pos: Mapping[str, np.ndarray]) -> np.ndarray:
    """The nine ``COORDINATES`` from one frame of marker positions (world, m; NaN or absent
    = occluded); a coordinate whose markers are missing is NaN.
    """
    out = np.full(9, np.nan)

    def get(name: str) -> np.ndarray | None:
        p = pos.get(name)
        return None if p is None or not np.all(np.isfinite(p)) else np.asarray(p, float)

    pel = [get(n) for n in mmap.pelvis]
    hips: dict[str, np.ndarray] = {}
    tilt = None
    rasi, lasi, sacr = pel
    if rasi is not None and lasi is not None and sacr is not None:
        hips = hip_centres(rasi, lasi, sacr)
        fwd = 0.5 * (rasi + lasi) - sacr
        tilt = float(np.arctan2(fwd[2], fwd[0]))
        mid = 0.5 * (hips["r"] + hips["l"])
        out[0], out[1], out[2] = mid[0], mid[2], tilt
        centre = mid
    else:
        centre = None
    for k0, side in ((3, "r"), (6, "l")):
        m = {r: get(n) for r, n in mmap.legs[side].items()}
        kne, tib, ank = m["KNE"], m["TIB"], m["ANK"]
        toward = centre if centre is not None else None
        knee = ankle = None
        if kne is not None and tib is not None and ank is not None and toward is not None:
            u = _medial(kne, tib, ank, toward)  # seed 002: u_Shank serves knee and ankle
            knee = kne + 0.5 * mmap.knee_width * u
            ankle = ank + 0.5 * mmap.ankle_width * u
        thigh = _angle_down(hips[side], knee) if knee is not None and hips else None
        shank = _angle_down(knee, ankle) if knee is not None and ankle is not None else None
        foot = None
        if m["HEE"] is not None and m["TOE"] is not None:
            d = m["TOE"] - m["HEE"]
            foot = float(np.arctan2(d[2], d[0]))
        if thigh is not None and tilt is not None:
            out[k0] = thigh - tilt
        if thigh is not None and shank is not None:
            out[k0 + 1] = thigh - shank
        if foot is not None and shank is not None:
            out[k0 + 2] = foot - shank
    return out


def fill_gaps(t: np.ndarray, xyz: np.ndarray, max_gap: float) -> tuple[np.ndarray, int]:
    """Bridge NaN runs no longer than ``max_gap`` s in one marker's (T, 3) trajectory by a
    cubic spline through its valid samples; returns (filled copy, samples filled).
    """
    ok = np.all(np.isfinite(xyz), axis=1)
    if ok.all() or ok.sum() < 4:
        return xyz.copy(), 0
    from scipy.interpolate import CubicSpline  # lazy: slow to import, only for gaps

    spline = CubicSpline(t[ok], xyz[ok], axis=0)
    out = xyz.copy()
    filled = 0
    bad = np.flatnonzero(~ok)
    runs = np.split(bad, np.flatnonzero(np.diff(bad) > 1) + 1)
    for run in runs:
        lo, hi = run[0] - 1, run[-1] + 1
        if lo < 0 or hi >= len(t) or t[hi] - t[lo] > max_gap + 1e-9:
            continue  # at an end (no bracketing samples) or too long
        out[run] = spline(t[run])
        filled += run.size
    return out, filled


@dataclass(frozen=True)
class Placement:
    """A marker fixed on a segment: ``position`` (m) in the segment's frame."""

    segment: str
    position: np.ndarray


def helen_hayes_layout(
    biped: Biped, mmap: MarkerMap, hip_separation: float
) -> dict[str, Placement]:
    """Where the synthetic Helen Hayes markers sit on the model, consistent with the map's
    widths and with Bell's regression (IAD = hip separation / (2 x 0.36)).
    """
    model = biped.model
    k = BELL_1989
    iad = hip_separation / (2 * (0.5 - k["medial"]))
    asis_x, asis_z = k["posterior"] * iad, k["distal"] * iad
    lay = {
        mmap.pelvis[0]: Placement("pelvis", np.array([asis_x, -iad / 2, asis_z])),
        mmap.pelvis[1]: Placement("pelvis", np.array([asis_x, iad / 2, asis_z])),
        mmap.pelvis[2]: Placement("pelvis", np.array([asis_x - 0.16, 0.0, asis_z])),
        "OFFSET": Placement("pelvis", np.array([asis_x - 0.12, -0.06, asis_z + 0.08])),
    }
    for side, lat in (("r", -1.0), ("l", 1.0)):
        names = mmap.legs[side]
        thigh = -model.jointPlacements[model.getJointId(f"knee_{side}")].translation[2]
        shank = -model.jointPlacements[model.getJointId(f"ankle_{side}")].translation[2]
        heel_f = model.frames[model.getFrameId(f"heel_{side}")].placement.translation
        toe_f = model.frames[model.getFrameId(f"toe_{side}")].placement.translation
        kw, aw = mmap.knee_width / 2, mmap.ankle_width / 2
        # Leg segment frames have their origin at the leg's own y (the hip offset).
        lay[names["THI"]] = Placement(f"thigh_{side}", np.array([0.03, lat * kw, -0.6 * thigh]))
        lay[names["KNE"]] = Placement(f"thigh_{side}", np.array([0.0, lat * kw, -thigh]))
        # The tibia wand in the plane of the knee and ankle markers (as labs align it).
        tib = np.array([0.03, lat * 0.5 * (kw + aw), -0.5 * shank])
        lay[names["TIB"]] = Placement(f"shank_{side}", tib)
        lay[names["ANK"]] = Placement(f"shank_{side}", np.array([0.0, lat * aw, -shank]))
        lift = np.array([0.0, 0.0, 0.03])
        lay[names["HEE"]] = Placement(f"foot_{side}", heel_f + lift - [0.01, 0, 0])
        lay[names["TOE"]] = Placement(f"foot_{side}", toe_f + lift - [0.02, 0, 0])
    return lay


class MarkerModel:
    """World positions of placed markers from the biped's coordinates (for synthesis)."""

    def __init__(self, biped: Biped, layout: Mapping[str, Placement]) -> None:
        """Add a frame per marker to a copy of the model."""
        self.biped = biped
        self.model = pin.Model(biped.model)
        self.names = list(layout)
        self.frames = []
        for name, p in layout.items():
            jid = self.model.getJointId(SEGMENT_JOINT[p.segment])
            frame = pin.Frame(
                f"marker_{name}", jid, pin.SE3(np.eye(3), p.position), pin.FrameType.OP_FRAME
            )
            self.frames.append(self.model.addFrame(frame, False))
        self.data = self.model.createData()

    def positions(self, q: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
        """(M, 3) marker positions at ``COORDINATES``-order ``q``, each moved by its row of
        ``offsets`` (M, 3; m, in its segment's frame) when given.
        """
        pin.framesForwardKinematics(self.model, self.data, self.biped.to_pin(q))
        if offsets is None:
            return np.array([self.data.oMf[f].translation for f in self.frames])
        return np.array([self.data.oMf[f].act(np.asarray(d, float))
                         for f, d in zip(self.frames, offsets, strict=True)])


def reconstruct_trial(
    mmap: MarkerMap, t: np.ndarray, names: Sequence[str], xyz: np.ndarray, fill: bool = True
) -> tuple[np.ndarray, int]:
    """(T, 9) coordinates from (T, M, 3) marker trajectories named ``names``; gaps up to
    ``mmap.max_gap`` bridged first when ``fill``. Returns (coordinates, samples filled).
    """
    xyz = np.array(xyz, dtype=float)
    filled = 0
    if fill:
        for j in range(xyz.shape[1]):
            xyz[:, j], n = fill_gaps(t, xyz[:, j], mmap.max_gap)
            filled += n
    z = np.array([reconstruct(mmap, dict(zip(names, frame, strict=True))) for frame in xyz])
    return z.reshape(-1, 9), filled
