"""A C3D file (markers and force plates) into a contract bag plus a starter config
(``exo import c3d``), read with ezc3d.

Markers go to metres in REP-103 ``world`` through a signed lab-axis map (occluded = NaN);
force plates of types 2, 3 and 4 become ``/forceplate/fp<n>/wrench`` in a plate frame at the
surface centre with z up, as the load on the body, their poses written to the config. The
conventions, the type-3 channel formulas and what is refused: ``docs/import.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exo_io.bag_out import InputError, Series, write_series

LENGTH = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
MOMENT = {"nmm": 1e-3, "n.mm": 1e-3, "n mm": 1e-3, "nm": 1.0, "n.m": 1.0, "n m": 1.0}
CHANNELS = {2: 6, 3: 8, 4: 6}
FLIP = np.diag([1.0, -1.0, -1.0])
"""C3D plate axes (z down) to the contract plate frame (z up): a half turn about x."""
MAX_BYTES = 2_000_000_000


def axis_map(text: str) -> np.ndarray:
    """``world = R @ lab`` from ``"x,y,z"``-style text: the signed lab axis of each world axis."""
    parts = [p.strip().lower() for p in text.split(",")]
    rows: list[Any] = []
    for p in parts:
        sign = -1.0 if p.startswith("-") else 1.0
        axis = p.lstrip("+-")
        if axis not in ("x", "y", "z"):
            rows = []
            break
        row = np.zeros(3)
        row["xyz".index(axis)] = sign
        rows.append(row)
    r = np.array(rows)
    if r.shape != (3, 3) or not np.isclose(np.linalg.det(r), 1.0):
        raise InputError(f"--lab-axes {text!r}: three signed lab axes (x, y, z) making a "
                         "right-handed frame, e.g. x,y,z or x,-z,y or y,-x,z")
    return r


def _param(params: dict, group: str, name: str, path: Path, required: bool = True) -> Any:
    try:
        return params[group][name]["value"]
    except KeyError:
        if required:
            raise InputError(f"{path}: no {group}:{name} parameter") from None
        return None


@dataclass(frozen=True)
class PlateSetup:
    """One plate's parameters: type, channel indices (0-based), the surface centre (m, lab),
    plate axes in lab (columns), transducer origin to surface centre (m, plate axes), and
    (type 3) the sensor offsets a, b (m) or (type 4) the calibration matrix.
    """

    number: int
    kind: int
    channels: tuple[int, ...]
    centre: np.ndarray
    axes: np.ndarray
    origin: np.ndarray
    sensors: tuple[float, float] = (0.0, 0.0)
    cal: np.ndarray | None = None


def plate_setups(params: dict, path: Path, n_analog: int, length: float) -> list[PlateSetup]:
    """The ``FORCE_PLATFORM`` group's plates (none when the group is absent or USED is 0)."""
    if "FORCE_PLATFORM" not in params:
        return []
    used = int(np.asarray(_param(params, "FORCE_PLATFORM", "USED", path)).ravel()[0])
    if used == 0:
        return []
    kinds = np.asarray(_param(params, "FORCE_PLATFORM", "TYPE", path), float).ravel()
    corners = np.asarray(_param(params, "FORCE_PLATFORM", "CORNERS", path), float)
    origins = np.asarray(_param(params, "FORCE_PLATFORM", "ORIGIN", path), float)
    chans = np.asarray(_param(params, "FORCE_PLATFORM", "CHANNEL", path), float)
    cal = _param(params, "FORCE_PLATFORM", "CAL_MATRIX", path, required=False)
    if corners.shape[:2] != (3, 4) or corners.ndim != 3 or corners.shape[2] < used:
        raise InputError(f"{path}: FORCE_PLATFORM:CORNERS is {corners.shape}, not (3, 4, "
                         f"{used})")
    if origins.shape[0] != 3 or origins.reshape(3, -1).shape[1] < used:
        raise InputError(f"{path}: FORCE_PLATFORM:ORIGIN is {origins.shape}, not (3, {used})")
    origins = origins.reshape(3, -1)
    chans = chans.reshape(chans.shape[0], -1)
    out = []
    for k in range(used):
        kind = int(kinds[k]) if k < kinds.size else 0
        if kind not in CHANNELS:
            raise InputError(f"{path}: force plate {k + 1} is of type {kind}; types 2, 3 and "
                             "4 are read")
        need = CHANNELS[kind]
        if chans.shape[0] < need or chans.shape[1] <= k:
            raise InputError(f"{path}: FORCE_PLATFORM:CHANNEL lacks {need} channels for plate "
                             f"{k + 1}")
        ch = tuple(int(c) - 1 for c in chans[:need, k])
        if min(ch) < 0 or max(ch) >= n_analog:
            raise InputError(f"{path}: plate {k + 1} names analog channels {[c + 1 for c in ch]}"
                             f" but the file has {n_analog}")
        c = corners[:, :, k] * length
        x = (c[:, 0] + c[:, 3]) - (c[:, 1] + c[:, 2])
        y = (c[:, 0] + c[:, 1]) - (c[:, 2] + c[:, 3])
        if np.linalg.norm(x) < 1e-6 or np.linalg.norm(y) < 1e-6:
            raise InputError(f"{path}: plate {k + 1}'s corners do not span a plane")
        x /= np.linalg.norm(x)
        y -= x * float(x @ y)
        y /= np.linalg.norm(y)
        o = origins[:, k] * length
        sensors = (0.0, 0.0)
        if kind == 3:
            sensors, o = (float(o[0]), float(o[1])), np.array([0.0, 0.0, o[2]])
        if o[2] > 0:  # stored with the wrong sign: flip (Visual3D's rule)
            o = -o
        m = None
        if kind == 4:
            if cal is None:
                raise InputError(f"{path}: plate {k + 1} is type 4 but there is no "
                                 "FORCE_PLATFORM:CAL_MATRIX")
            cm = np.asarray(cal, float)
            if cm.ndim != 3 or cm.shape[:2] != (6, 6) or cm.shape[2] <= k:
                raise InputError(f"{path}: FORCE_PLATFORM:CAL_MATRIX is {cm.shape}, not "
                                 f"(6, 6, {used})")
            m = cm[:, :, k]
        out.append(PlateSetup(k + 1, kind, ch, c.mean(axis=1), np.column_stack(
            [x, y, np.cross(x, y)]), o, sensors, m))
    return out


def plate_loads(setup: PlateSetup, analogs: np.ndarray, units: list[str], length: float,
                ) -> tuple[np.ndarray, np.ndarray]:
    """Force (N) and moment (N m) on the plate about its transducer origin, plate axes,
    (T, 3) each, from the scaled analog channels (C, T).
    """
    sig = analogs[list(setup.channels)].T
    if setup.kind == 3:
        a, b = setup.sensors
        fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = sig.T
        f = np.column_stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4])
        m = np.column_stack([b * (fz1 + fz2 - fz3 - fz4), a * (-fz1 + fz2 + fz3 - fz4),
                             b * (fx34 - fx12) + a * (fy14 - fy23)])
        return f, m
    if setup.kind == 4:
        assert setup.cal is not None
        fm = sig @ setup.cal.T
        return fm[:, :3], fm[:, 3:] * length
    mom_units = [units[c].strip().lower() if c < len(units) else "" for c in setup.channels[3:]]
    scale = []
    for u in mom_units:
        if u not in MOMENT:
            raise InputError(f"plate {setup.number}: moment channel units {u!r}; Nmm or Nm "
                             "are read")
        scale.append(MOMENT[u])
    return sig[:, :3], sig[:, 3:] * np.array(scale)


@dataclass(frozen=True)
class C3dTrial:
    """What :func:`read_c3d` found: the series to write and the plates' config entries."""

    series: list[Series]
    plates: dict[str, dict[str, Any]]
    markers: int
    point_rate: float
    analog_rate: float


def _rpy(r: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    return [float(v) for v in Rotation.from_matrix(r).as_euler("xyz")]


def read_c3d(path: str | Path, lab_axes: str = "x,y,z") -> C3dTrial:
    """Markers and plate wrenches of a C3D file in the contract's frames."""
    import ezc3d

    path = Path(path)
    rot = axis_map(lab_axes)
    try:
        if path.stat().st_size > MAX_BYTES:
            raise InputError(f"{path}: larger than {MAX_BYTES} bytes")
        c = ezc3d.c3d(str(path))
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    except (RuntimeError, ValueError, IndexError) as exc:  # ezc3d's parse errors
        raise InputError(f"{path}: not a readable C3D file ({exc})") from None
    params = c["parameters"]
    units = str((_param(params, "POINT", "UNITS", path, False) or ["mm"])[0] or "mm").lower()
    if units not in LENGTH:
        raise InputError(f"{path}: POINT:UNITS {units!r}; mm, cm or m are read")
    length = LENGTH[units]
    head = c["header"]
    rate = float(head["points"]["frame_rate"])
    first = int(head["points"]["first_frame"])
    series: list[Series] = []
    labels = tuple(str(s).strip() for s in (_param(params, "POINT", "LABELS", path, False)
                                            or []))
    pts = np.asarray(c["data"]["points"], float)  # (4, M, T)
    n_markers = 0
    if pts.size and labels and rate > 0:
        xyz = pts[:3].transpose(2, 1, 0) * length  # (T, M, 3)
        res = c["data"]["meta_points"].get("residuals")
        if res is not None and np.size(res):
            xyz[np.asarray(res)[0].T < 0] = np.nan
        n_markers = min(len(labels), xyz.shape[1])
        t = (first + np.arange(xyz.shape[0])) / rate
        series.append(Series("markers", "", t, {"position": xyz[:, :n_markers] @ rot.T},
                             labels[:n_markers]))
    analogs = np.asarray(c["data"]["analogs"], float)  # (1, C, T)
    a_rate = float(head["analogs"]["frame_rate"] or 0.0)
    setups = plate_setups(params, path, analogs.shape[1] if analogs.ndim == 3 else 0, length)
    plates: dict[str, dict[str, Any]] = {}
    if setups and a_rate <= 0:
        raise InputError(f"{path}: force plates but no analog rate")
    a_units = [str(u) for u in (_param(params, "ANALOG", "UNITS", path, False) or [])]
    for s in setups:
        f, m = plate_loads(s, analogs[0], a_units, length)
        if not (np.isfinite(f).all() and np.isfinite(m).all()):
            raise InputError(f"{path}: plate {s.number} has non-finite analog samples")
        m_centre = m - np.cross(s.origin, f)  # about the surface centre, plate axes
        # Contract plate axes in C3D plate axes (columns): a half turn about x when the
        # plate's z points down (C3D's convention), none when its corners give z up.
        frame = FLIP if (rot @ s.axes[:, 2])[2] < 0 else np.eye(3)
        f_b, m_b = -f @ frame, -m_centre @ frame  # on the body, contract plate axes
        name = f"fp{s.number}"
        t = first / rate + np.arange(f.shape[0]) / a_rate
        series.append(Series("wrench", name, t, {"force": f_b, "moment": m_b}))
        r_world = rot @ s.axes @ frame
        plates[name] = {"position": [float(v) for v in rot @ s.centre], "rpy": _rpy(r_world),
                        "surface": 0.0, "foot": "auto", "threshold": 20.0}
    if not series:
        raise InputError(f"{path}: no markers and no force plates")
    return C3dTrial(series, plates, n_markers, rate, a_rate)


def import_c3d(path: str | Path, out: str | Path, mass: float, height: float,
               lab_axes: str = "x,y,z") -> tuple[C3dTrial, int, dict[str, Any]]:
    """Write the bag at ``out``; return the trial, the message count and the starter config."""
    trial = read_c3d(path, lab_axes)
    n = write_series(out, trial.series)
    cfg: dict[str, Any] = {"subject": {"mass": mass, "height": height},
                           "forceplates": trial.plates}
    if trial.markers:
        cfg["kinematics"] = {"source": "markers"}
    return trial, n, cfg
