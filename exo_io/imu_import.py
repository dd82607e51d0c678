"""Wearable IMU files into a contract bag plus a starter config (``exo import imu``): one CSV
per sensor (columns in ``docs/import.md``) or OpenSense's ``*_Accel.trc``, ``*_Gyro.trc``
and ``*_Orientations.sto`` (one column per sensor, :mod:`exo_io.opensense`).

Each sensor becomes ``/imu/<segment>`` (sensor_msgs/Imu, sensor axes as recorded: the mounting
in the config says how the sensor sits on its segment). A CSV's segment is its file name
(``shank_r.csv``) or given as ``FILE:SEGMENT``; an OpenSense column's is its OpenSim body
(``tibia_r_imu`` -> ``shank_r``). A sensor without rates or orientation has those fields
flagged not-given (covariance[0] = -1).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exo_io import opensense
from exo_io.bag_out import InputError, Series
from exo_msgs_py import topics

ACCEL = ("ax", "ay", "az")
GYRO = ("gx", "gy", "gz")
QUAT = ("qw", "qx", "qy", "qz")
MAX_BYTES = 500_000_000


@dataclass(frozen=True)
class ImuSource:
    """One file and its segment (``segment`` None: OpenSense, per column)."""

    path: Path
    segment: str | None


def parse_sources(items: list[str]) -> list[ImuSource]:
    """``FILE`` or ``FILE:SEGMENT`` arguments."""
    out = []
    for item in items:
        path, _, seg = item.rpartition(":") if ":" in item else (item, "", "")
        p = Path(path)
        if p.suffix.lower() in (".trc", ".sto"):
            out.append(ImuSource(p, None))
            continue
        seg = seg or p.stem
        if seg not in topics.IMU_SEGMENTS:
            raise InputError(f"{item}: segment {seg!r} is not one of {topics.IMU_SEGMENTS} "
                             "(name the file <segment>.csv or give FILE:SEGMENT)")
        out.append(ImuSource(p, seg))
    segs = [s.segment for s in out if s.segment]
    if len(set(segs)) != len(segs):
        raise InputError(f"two files for the same segment: {sorted(segs)}")
    return out


def _num(cell: str, where: str) -> float:
    try:
        return float(cell) if cell.strip() else np.nan
    except ValueError:
        raise InputError(f"{where}: {cell!r} is not a number") from None


def read_csv(src: ImuSource) -> Series:
    """One sensor's CSV: ``time`` (s) and ``ax ay az`` (m/s^2), optional ``gx gy gz``
    (rad/s) and ``qw qx qy qz`` (unit quaternion, sensor to a z-up global frame).
    """
    path = src.path
    try:
        if path.stat().st_size > MAX_BYTES:
            raise InputError(f"{path}: larger than {MAX_BYTES} bytes")
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text CSV file") from None
    if len(rows) < 3:
        raise InputError(f"{path}: needs a header row and at least 2 samples")
    head = [h.strip().lower() for h in rows[0]]
    missing = [c for c in ("time", *ACCEL) if c not in head]
    if missing:
        raise InputError(f"{path}: no column(s) {missing}; the header needs time, ax, ay, az "
                         "(optional gx gy gz, qw qx qy qz)")
    idx = {c: head.index(c) for c in head}
    data = np.array([[_num(r[i] if i < len(r) else "", f"{path}:{n}") for i in range(len(head))]
                     for n, r in enumerate(rows[1:], start=2) if any(x.strip() for x in r)])
    t = data[:, idx["time"]]
    if not np.isfinite(t).all() or np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: time must be finite and increasing")
    vals = {"accel": data[:, [idx[c] for c in ACCEL]]}
    if not np.isfinite(vals["accel"]).all():
        raise InputError(f"{path}: empty or non-finite acceleration cells")
    if all(c in idx for c in GYRO):
        vals["gyro"] = data[:, [idx[c] for c in GYRO]]
    if all(c in idx for c in QUAT):
        q = data[:, [idx[c] for c in QUAT]]
        norm = np.linalg.norm(q, axis=1)
        if np.any(np.isfinite(norm) & (np.abs(norm - 1.0) > 1e-3)):
            raise InputError(f"{path}: quaternions (qw qx qy qz) must have unit norm")
        vals["quat"] = q[:, [1, 2, 3, 0]]
    elif any(c in idx for c in QUAT):
        raise InputError(f"{path}: give all of qw qx qy qz or none")
    return Series("imu", str(src.segment), t, vals)


def read_opensense(sources: list[ImuSource]) -> list[Series]:
    """OpenSense ``*_Accel.trc`` and ``*_Gyro.trc`` (both needed) and ``*_Orientations.sto``."""
    by = {}
    for s in sources:
        name = s.path.name.lower()
        kind = next((k for k in ("accel", "gyro", "orientations") if f"_{k}." in name), None)
        if kind is None:
            raise InputError(f"{s.path}: an OpenSense file is *_Accel.trc, *_Gyro.trc or "
                             "*_Orientations.sto")
        by[kind] = s.path
    if "accel" not in by:
        raise InputError("OpenSense input needs a *_Accel.trc file")
    try:
        accel = opensense.read_trc(by["accel"])
        gyro = opensense.read_trc(by["gyro"]) if "gyro" in by else None
        ori = opensense.read_quaternions(by["orientations"]) if "orientations" in by else None
    except opensense.OpenSenseError as exc:
        raise InputError(str(exc)) from None
    out = []
    for i, lab in enumerate(accel.labels):
        seg = opensense.segment_of(lab)
        if seg is None:
            continue
        vals = {"accel": accel.values[:, i]}
        for table, key in ((gyro, "gyro"), (ori, "quat")):
            if table is None or lab not in table.labels:
                continue
            if table.t.shape != accel.t.shape or not np.allclose(table.t, accel.t):
                raise InputError(f"{key} file has different times from the accelerations")
            v = table.values[:, table.labels.index(lab)]
            vals[key] = v[:, [1, 2, 3, 0]] if key == "quat" else v
        out.append(Series("imu", seg, accel.t, vals))
    if not out:
        raise InputError(f"{by['accel']}: no column names an OpenSim body of a contract "
                         f"segment ({sorted(opensense.SENSOR_SEGMENTS)})")
    return out


def read_imus(items: list[str]) -> list[Series]:
    """Every sensor of the given files."""
    sources = parse_sources(items)
    series = [read_csv(s) for s in sources if s.segment]
    osense = [s for s in sources if s.segment is None]
    if osense:
        series += read_opensense(osense)
    series = [s for s in series if s.name in topics.IMU_SEGMENTS]  # OpenSense's torso: none
    segs = [s.name for s in series]
    if not series:
        raise InputError("no sensor on a contract segment " + str(topics.IMU_SEGMENTS))
    if len(set(segs)) != len(segs):
        raise InputError(f"two sensors on the same segment: {sorted(segs)}")
    return series
