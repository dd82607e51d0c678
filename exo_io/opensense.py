"""OpenSense / Xsens files into a contract bag: ``*_Accel.trc``, ``*_Gyro.trc``,
``*_Orientations.sto`` (one column per sensor) and a treadmill or plate ``*_GRF.mot``.

Lab axes are OpenSim's (X forward, Y up, Z right); the bag is in REP-103 ``world`` (x forward,
y left, z up): ``world = LAB_TO_WORLD @ lab``. IMU readings stay in sensor axes; orientations
(Xsens: sensor to a z-up global frame with its own heading) are written as they are, which is
what the chain EKF needs (it uses only the up direction). Each belt or plate of the ``.mot``
becomes ``/forceplate/<name>/wrench``: the force on the body and its moment about the
``world`` origin (``cop x F`` plus the free moment about the vertical), frame ``world``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exo_core.errors import ExoError
from exo_io.bagio import open_writer
from exo_msgs_py import topics

LAB_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""OpenSim lab axes (X forward, Y up, Z right) to REP-103 world axes."""

SENSOR_SEGMENTS = {
    "torso": "torso",
    "pelvis": "pelvis",
    "femur_r": "thigh_r",
    "tibia_r": "shank_r",
    "toes_r": "foot_r",
    "calcn_r": "foot_r",
    "femur_l": "thigh_l",
    "tibia_l": "shank_l",
    "toes_l": "foot_l",
    "calcn_l": "foot_l",
}
"""OpenSim body of a sensor column (``<body>_imu...``) -> contract segment."""

IMU = topics.IMU_MSG
WRENCH = topics.WRENCH_MSG
_NOT_GIVEN = np.array([-1.0] + [0.0] * 8)


class OpenSenseError(ExoError, ValueError):
    """Raised for a file that cannot be read as OpenSense / OpenSim data."""


@dataclass(frozen=True)
class Table:
    """A time series file: ``t`` (T,), column labels, values (T, C, k)."""

    t: np.ndarray
    labels: list[str]
    values: np.ndarray


def segment_of(label: str) -> str | None:
    """Contract segment of a sensor column such as ``femur_r_imu_offset_imu``."""
    body = label.split("_imu", maxsplit=1)[0]
    return SENSOR_SEGMENTS.get(body)


def read_trc(path: str | Path) -> Table:
    """A TRC file of 3-vectors (markers, or OpenSense accelerations / rates)."""
    lines = _lines(path)
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise OpenSenseError(f"{path}: not a TRC file (no PathFileType header)")
    labels = [s for s in lines[3].split("\t")[2:] if s.strip()]
    rows = _numbers(path, lines[5:])
    if rows.shape[1] < 2 + 3 * len(labels):
        raise OpenSenseError(f"{path}: {rows.shape[1]} columns for {len(labels)} labels")
    vals = rows[:, 2 : 2 + 3 * len(labels)].reshape(len(rows), len(labels), 3)
    return Table(rows[:, 1], labels, vals)


def read_quaternions(path: str | Path) -> Table:
    """An OpenSense ``*_Orientations.sto``: one ``w,x,y,z`` quaternion per sensor column."""
    lines = _lines(path)
    head = _end_of_header(path, lines)
    labels = lines[head + 1].split("\t")[1:]
    t, vals = [], []
    for n, line in enumerate(lines[head + 2 :], start=head + 3):
        cells = line.split("\t")
        if len(cells) != len(labels) + 1:
            raise OpenSenseError(f"{path}:{n}: {len(cells)} cells for {len(labels) + 1} columns")
        try:
            t.append(float(cells[0]))
            vals.append([[float(v) for v in c.split(",")] for c in cells[1:]])
        except ValueError as exc:
            raise OpenSenseError(f"{path}:{n}: {exc}") from exc
    arr = np.array(vals, dtype=float)
    if arr.ndim != 3 or arr.shape[2] != 4:
        raise OpenSenseError(f"{path}: quaternion cells must hold 4 numbers")
    return Table(np.array(t), labels, arr)


def read_mot(path: str | Path) -> dict[str, np.ndarray]:
    """An OpenSim ``.mot`` / ``.sto`` table: column name -> values (``time`` included)."""
    lines = _lines(path)
    head = _end_of_header(path, lines)
    names = lines[head + 1].split()
    rows = _numbers(path, lines[head + 2 :])
    if rows.shape[1] != len(names):
        raise OpenSenseError(f"{path}: {rows.shape[1]} columns for {len(names)} names")
    return {n: rows[:, i] for i, n in enumerate(names)}


def _end_of_header(path: str | Path, lines: Sequence[str]) -> int:
    """Index of the ``endheader`` line of an OpenSim table."""
    try:
        return next(i for i, s in enumerate(lines) if s.strip() == "endheader")
    except StopIteration as exc:
        raise OpenSenseError(f"{path}: no 'endheader' line") from exc


def _lines(path: str | Path) -> list[str]:
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise OpenSenseError(f"cannot read {path}: {exc.strerror}") from exc
    return [s.rstrip("\r\n") for s in text.splitlines() if s.strip()]


def _numbers(path: str | Path, lines: Sequence[str]) -> np.ndarray:
    try:
        rows = [[float(v) for v in s.split()] for s in lines]
    except ValueError as exc:
        raise OpenSenseError(f"{path}: {exc}") from exc
    width = {len(r) for r in rows}
    if not rows or len(width) != 1:
        raise OpenSenseError(f"{path}: empty or ragged numeric rows")
    return np.array(rows, dtype=float)


@dataclass(frozen=True)
class BeltForces:
    """One belt or plate of a GRF ``.mot`` in world axes: force (T, 3, N, on the body),
    centre of pressure (T, 3, m) and free moment about the vertical (T,, N m).
    """

    name: str
    force: np.ndarray
    cop: np.ndarray
    free: np.ndarray

    def moment(self) -> np.ndarray:
        """Moment about the world origin (T, 3): ``cop x F`` plus the free moment."""
        m = np.cross(self.cop, self.force)
        m[:, 2] += self.free
        return m

    def advanced(self, samples: int) -> BeltForces:
        """The same belt with sample ``k + samples`` at ``k`` (a late channel brought
        forward), the last sample repeated at the end.
        """
        if samples <= 0:
            return self
        idx = np.minimum(np.arange(len(self.force)) + samples, len(self.force) - 1)
        return BeltForces(self.name, self.force[idx], self.cop[idx], self.free[idx])


def belt_lag(a: BeltForces, b: BeltForces, max_samples: int = 50) -> int:
    """How many samples belt ``b`` lags belt ``a`` (negative: leads), from the belts alone:
    the shift that makes their total vertical force steadiest (smallest std). Walking has no
    flight phase, so a channel out of step shows as the total dipping towards zero.
    """
    fa, fb = a.force[:, 2], b.force[:, 2]
    n = len(fa)

    def spread(d: int) -> float:
        if d >= 0:
            return float(np.std(fa[: n - d] + fb[d:]))
        return float(np.std(fa[-d:] + fb[: n + d]))

    return min(range(-max_samples, max_samples + 1), key=lambda d: (spread(d), abs(d)))


def belts_from_mot(
    table: Mapping[str, np.ndarray], prefixes: Mapping[str, str]
) -> list[BeltForces]:
    """Belts named by ``prefixes`` (name -> column prefix, e.g. ``{"belt_r": "r"}``) with
    columns ``<p>Fx Fy Fz``, ``<p>COPx y z`` and ``<p>My`` (free moment about lab Y).
    """
    out = []
    for name, p in prefixes.items():
        try:
            f = np.column_stack([table[f"{p}F{a}"] for a in "xyz"])
            c = np.column_stack([table[f"{p}COP{a}"] for a in "xyz"])
            free = table.get(f"{p}My", np.zeros(len(f)))
        except KeyError as exc:
            raise OpenSenseError(f"GRF file has no column {exc} for {name}") from exc
        cop = c @ LAB_TO_WORLD.T
        unloaded = ~np.isfinite(cop).all(axis=1)
        cop[unloaded] = 0.0
        out.append(BeltForces(name, f @ LAB_TO_WORLD.T, cop, np.nan_to_num(free)))
    return out


@dataclass(frozen=True)
class ImportedTrial:
    """What :func:`write_bag` wrote."""

    segments: list[str]
    samples: int
    duration: float
    belts: list[str]


def write_bag(
    out: str | Path,
    accel: Table,
    gyro: Table,
    orientation: Table | None = None,
    belts: Sequence[BeltForces] = (),
    belt_time: np.ndarray | None = None,
    window: tuple[float, float] | None = None,
) -> ImportedTrial:
    """Write ``/imu/<segment>`` (and the belts' wrenches) to a new mcap bag at ``out``.

    ``window`` keeps only samples with ``start <= t < end`` (s, file time); stamps are the
    files' times. Sensors whose body maps to no segment are skipped.
    """
    if accel.labels != gyro.labels or accel.t.shape != gyro.t.shape:
        raise OpenSenseError("accelerometer and gyro files list different sensors or rows")
    if not np.allclose(accel.t, gyro.t):
        raise OpenSenseError("accelerometer and gyro files have different times")
    quats = None
    if orientation is not None:
        if orientation.t.shape != accel.t.shape or not np.allclose(orientation.t, accel.t):
            raise OpenSenseError("orientation file has different times from the IMU files")
        idx = {lab: i for i, lab in enumerate(orientation.labels)}
        quats = [idx.get(lab) for lab in accel.labels]
    segs = [segment_of(lab) for lab in accel.labels]
    lo, hi = window if window is not None else (-np.inf, np.inf)
    keep = np.flatnonzero((accel.t >= lo) & (accel.t < hi))
    bt = accel.t if belt_time is None else belt_time
    bkeep = np.flatnonzero((bt >= lo) & (bt < hi))
    with open_writer(out) as w:
        for k in keep:
            t = float(accel.t[k])
            for i, seg in enumerate(segs):
                if seg is None:
                    continue
                msg = w.new(IMU)
                msg.header.frame_id = f"imu_{seg}"
                la, av, ori = msg.linear_acceleration, msg.angular_velocity, msg.orientation
                la.x, la.y, la.z = (float(v) for v in accel.values[k, i])
                av.x, av.y, av.z = (float(v) for v in gyro.values[k, i])
                msg.linear_acceleration_covariance = np.zeros(9)
                msg.angular_velocity_covariance = np.zeros(9)
                j = None if quats is None else quats[i]
                if j is not None and orientation is not None:
                    qw, qx, qy, qz = (float(v) for v in orientation.values[k, j])
                    ori.x, ori.y, ori.z, ori.w = qx, qy, qz, qw
                    msg.orientation_covariance = np.zeros(9)
                else:
                    ori.w = 1.0
                    msg.orientation_covariance = _NOT_GIVEN.copy()
                w.write(topics.imu(seg), IMU, t, msg)
        for b in belts:
            mom = b.moment()
            for k in bkeep:
                msg = w.new(WRENCH)
                msg.header.frame_id = "world"
                f, m = msg.wrench.force, msg.wrench.torque
                f.x, f.y, f.z = (float(v) for v in b.force[k])
                m.x, m.y, m.z = (float(v) for v in mom[k])
                w.write(topics.forceplate_wrench(b.name), WRENCH, float(bt[k]), msg)
    used = sorted({s for s in segs if s is not None})
    span = float(accel.t[keep[-1]] - accel.t[keep[0]]) if keep.size else 0.0
    return ImportedTrial(used, int(keep.size), span, [b.name for b in belts])
