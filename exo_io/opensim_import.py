"""OpenSim files into a contract bag plus a starter config (``exo import opensim``): IK
coordinates (``.mot``), ground reactions (``.mot`` with an ExternalLoads ``.xml``), the model
(``.osim``, optional) and markers (``.trc``, optional).

Conversions. OpenSim ground (X forward, Y up, Z right) to REP-103 ``world``: x = X, y = -Z,
z = Y. Coordinates go through :func:`exo_io.osim_subject.project_coordinates` (pelvis
translation at the hip-centre midpoint, the HAT, thigh and shank frame offsets of the model);
degrees to radians when the header says ``inDegrees=yes``. Each enabled ExternalForce becomes
a plate ``<name>`` at the world origin with world axes, fixed to the foot its body belongs to
(calcn/talus/toes of a side), and ``/forceplate/<name>/wrench`` carries the force on the body
and its moment about the world origin (``point x force + torque``) in world axes. Markers:
TRC units (mm or m) to m, lab axes as the ground's, NaN where a marker is missing.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exo_core.names import COORDINATES
from exo_dynamics.anthropometry import AnthropometryError, make_subject
from exo_io.bag_out import InputError, Series, write_series
from exo_io.opensim_tables import OpenSimError, Table, read_table
from exo_io.osim_subject import OsimError, OsimSubject, osim_subject, read_osim, subject_config

OSIM_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""OpenSim ground axes to REP-103 world axes (a proper rotation)."""
GENERIC_HIP = np.array([-0.0707, -0.0661])
"""Gait2354's unscaled hip centre in the pelvis frame (X, Y; m), for a 1.80 m subject: the
pelvis-to-hip-midpoint offset used (scaled by height) when no model is given."""
FOOT_BODIES = ("calcn", "talus", "toes")
MAX_BYTES = 200_000_000


@dataclass(frozen=True)
class ExternalForce:
    """One ExternalForce of an ExternalLoads file: plate name, foot, column prefixes."""

    name: str
    foot: str
    force: str
    point: str
    torque: str


def _read_xml(path: Path) -> ET.Element:
    try:
        if path.stat().st_size > MAX_BYTES:
            raise InputError(f"{path}: larger than {MAX_BYTES} bytes")
        return ET.parse(path).getroot()
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror}") from None
    except ET.ParseError as exc:
        raise InputError(f"{path}: not XML ({exc})") from None


def read_loads(path: str | Path) -> list[ExternalForce]:
    """The enabled ExternalForces of an ExternalLoads ``.xml``, each on a foot body, with
    force and point expressed in ground.
    """
    path = Path(path)
    root = _read_xml(path)
    out: list[Any] = []
    for ef in root.iter("ExternalForce"):
        name = ef.get("name", "")
        if (ef.findtext("isDisabled") or "false").strip().lower() == "true":
            continue
        body = (ef.findtext("applied_to_body") or "").strip()
        side = body.rsplit("_", 1)[-1] if "_" in body else ""
        if body.rsplit("_", 1)[0] not in FOOT_BODIES or side not in ("r", "l"):
            raise InputError(f"{path}: ExternalForce {name!r} acts on {body!r}; only foot "
                             f"bodies ({'/'.join(FOOT_BODIES)}_r or _l) map onto the model")
        for key in ("force_expressed_in_body", "point_expressed_in_body"):
            frame = (ef.findtext(key) or "ground").strip()
            if frame != "ground":
                raise InputError(f"{path}: ExternalForce {name!r}: {key} is {frame!r}; only "
                                 "'ground' is read")
        ids = [(ef.findtext(k) or "").strip() for k in
               ("force_identifier", "point_identifier", "torque_identifier")]
        if not ids[0] or not ids[1]:
            raise InputError(f"{path}: ExternalForce {name!r} lacks force_identifier or "
                             "point_identifier")
        plate = "".join(c if c.isalnum() or c == "_" else "_" for c in name) or f"plate{len(out)}"
        out.append(ExternalForce(plate, f"foot_{side}", *ids))
    if not out:
        raise InputError(f"{path}: no enabled ExternalForce (not an ExternalLoads file?)")
    if len({f.name for f in out}) != len(out):
        raise InputError(f"{path}: two ExternalForces have the same name")
    return out


def _table(path: str | Path, what: str) -> Table:
    try:
        t = read_table(path)
    except OSError as exc:
        raise InputError(f"cannot read {what} {path}: {exc.strerror}") from None
    except OpenSimError as exc:
        raise InputError(f"{what}: {exc}") from None
    if "time" not in t.labels or t.data.shape[0] < 2:
        raise InputError(f"{what} {path}: needs a 'time' column and at least 2 rows")
    if np.any(np.diff(t.time) <= 0):
        raise InputError(f"{what} {path}: times must increase")
    return t


def _col(t: Table, label: str, what: str) -> np.ndarray:
    if label not in t.labels:
        raise InputError(f"{what}: no column {label!r}")
    return t[label]


def plate_series(grf: Table, forces: list[ExternalForce]) -> list[Series]:
    """Each ExternalForce's wrench in world axes, about the world origin."""
    out = []
    for ef in forces:
        f = np.column_stack([_col(grf, f"{ef.force}{a}", "GRF") for a in "xyz"])
        p = np.column_stack([_col(grf, f"{ef.point}{a}", "GRF") for a in "xyz"])
        tq = (np.column_stack([_col(grf, f"{ef.torque}{a}", "GRF") for a in "xyz"])
              if ef.torque else np.zeros_like(f))
        if not np.isfinite(f).all():
            raise InputError(f"GRF: non-finite force in {ef.force}x/y/z")
        loaded = np.linalg.norm(f, axis=1) > 1.0
        bad = loaded & ~np.isfinite(p).all(axis=1)
        if bad.any():
            raise InputError(f"GRF: {ef.point}x/y/z missing at t = {grf.time[bad][0]:.4f} s "
                             "under load")
        p, tq = np.nan_to_num(p), np.nan_to_num(tq)
        m = np.cross(p, f) + tq
        out.append(Series("wrench", ef.name, grf.time,
                          {"force": f @ OSIM_TO_WORLD.T, "moment": m @ OSIM_TO_WORLD.T}))
    return out


def project_coordinates(ik: Table, os_: OsimSubject | None, hip: np.ndarray) -> np.ndarray:
    """IK coordinates -> the project's (T, 9) in :data:`COORDINATES` order (m, rad).

    ``os_``: the model's offsets (None: all zero); ``hip``: pelvis-frame (X, Y) of the
    hip-centre midpoint.
    """
    deg = np.pi / 180.0 if ik.in_degrees else 1.0
    tilt_off = os_.tilt_offset if os_ else 0.0
    thigh_off = os_.thigh_offset if os_ else 0.0
    shank_off = os_.shank_offset if os_ else 0.0
    knee = os_.knee_coordinate if os_ else ("knee_angle_r", "knee_angle_l")

    def c(label: str) -> np.ndarray:
        return _col(ik, label, "IK")

    tilt = c("pelvis_tilt") * deg
    cs, sn = np.cos(tilt), np.sin(tilt)
    q = {
        "pelvis_x": c("pelvis_tx") + cs * hip[0] - sn * hip[1],
        "pelvis_z": c("pelvis_ty") + sn * hip[0] + cs * hip[1],
        "pelvis_tilt": tilt + tilt_off,
    }
    for i, side in enumerate(("r", "l")):
        q[f"hip_{side}"] = c(f"hip_flexion_{side}") * deg - tilt_off + thigh_off
        q[f"knee_{side}"] = (os_.project_knee(c(knee[i]) * deg) if os_
                             else -c(knee[i]) * deg + thigh_off - shank_off)
        q[f"ankle_{side}"] = c(f"ankle_angle_{side}") * deg - shank_off
    out = np.column_stack([q[name] for name in COORDINATES])
    if not np.isfinite(out).all():
        raise InputError("IK: non-finite coordinate values")
    return out


def read_trc_markers(path: str | Path) -> Series:
    """A TRC marker file as ``/mocap/markers`` samples (m, world axes, NaN = missing)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror}") from None
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise InputError(f"{path}: not a TRC file (no PathFileType header)")
    keys, vals = lines[1].split("\t"), lines[2].split("\t")
    meta = dict(zip((k.strip() for k in keys), (v.strip() for v in vals), strict=False))
    scale = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}.get(meta.get("Units", "").lower())
    if scale is None:
        raise InputError(f"{path}: Units {meta.get('Units')!r}; mm, cm or m are read")
    names = [s.strip() for s in lines[3].split("\t")[2:] if s.strip()]
    rows = []
    for n, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = line.split("\t")
        try:
            vals_ = [float(x) if x.strip() else np.nan for x in cells[1:2 + 3 * len(names)]]
        except ValueError:
            raise InputError(f"{path}:{n}: not a number") from None
        vals_ += [np.nan] * (1 + 3 * len(names) - len(vals_))
        rows.append(vals_)
    if not rows or not names:
        raise InputError(f"{path}: no markers or no rows")
    arr = np.array(rows, float)
    xyz = arr[:, 1:].reshape(len(arr), len(names), 3) * scale @ OSIM_TO_WORLD.T
    return Series("markers", "", arr[:, 0], {"position": xyz}, tuple(names))


@dataclass(frozen=True)
class Imported:
    """What :func:`import_opensim` wrote."""

    messages: int
    frames: int
    plates: list[str]
    duration: float
    config: dict[str, Any]


def import_opensim(
    ik_path: str | Path, grf_path: str | Path, loads_path: str | Path, out: str | Path,
    model_path: str | Path | None = None, trc_path: str | Path | None = None,
    mass: float | None = None, height: float | None = None, knee: str = "osim",
    cutoff_hz: float = 6.0,
) -> Imported:
    """Write the contract bag at ``out`` and return the starter config (not written)."""
    forces = read_loads(loads_path)
    ik = _table(ik_path, "IK")
    grf = _table(grf_path, "GRF")
    deg = np.pi / 180.0 if ik.in_degrees else 1.0
    os_ = None
    if model_path is not None:
        try:
            lumbar = (float(np.mean(ik["lumbar_extension"])) * deg
                      if "lumbar_extension" in ik.labels else 0.0)
            os_ = osim_subject(read_osim(model_path), lumbar, height)
        except (OsimError, AnthropometryError) as exc:
            raise InputError(f"model: {exc}") from None
        hip = os_.hip_in_pelvis
        subject = subject_config(os_, knee)
    else:
        if mass is None or height is None:
            raise InputError("without --model, give --mass (kg) and --height (m)")
        try:
            make_subject(mass, height)
        except AnthropometryError as exc:
            raise InputError(str(exc)) from None
        hip = GENERIC_HIP * height / 1.80
        subject = {"mass": mass, "height": height}
    q = project_coordinates(ik, os_, hip)
    series = [Series("joint_states", "", ik.time, {"position": q}, COORDINATES),
              *plate_series(grf, forces)]
    if trc_path is not None:
        series.append(read_trc_markers(trc_path))
    n = write_series(out, series)
    cfg = {
        "subject": subject,
        # OpenSim applies every load on the body it names: a plate per ExternalForce at the
        # world origin (world axes), fixed to its foot, no threshold.
        "forceplates": {f.name: {"position": [0.0, 0.0, 0.0], "foot": f.foot,
                                 "threshold": 0.0} for f in forces},
        # OpenSim's ID tool: IK low-passed at 6 Hz, 3rd order forward and backward.
        "kinematics": {"source": "joint_states", "filter": "butterworth",
                       "cutoff_hz": cutoff_hz, "order": 6},
        "grf": {"source": "plates"},
    }
    return Imported(n, len(ik.time), [f.name for f in forces],
                    float(ik.time[-1] - ik.time[0]), cfg)
