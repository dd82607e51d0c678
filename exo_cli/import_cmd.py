"""``exo import opensense`` (OpenSense / Xsens files to a contract bag and starter config)
and ``exo calibrate`` (sensor mountings from a bag's standing start and walking).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from exo_dynamics.anthropometry import make_subject, with_trunk
from exo_dynamics.model import build_biped
from exo_io import opensense
from exo_io.bagio import read_bag
from exo_io.config import ConfigError, load_config, read_yaml_mapping
from exo_msgs_py import topics
from exo_sensors.calibration import Calibration, CalibrationError, SensorSeries, calibrate
from exo_sensors.imu_model import MOUNT_JOINT, Mount, default_mounts

IMU = topics.IMU_MSG
REAL_IMU_TIMING = {"heel_strike_delay": 0.028, "toe_off_lead": 0.034}
"""Contact timing of the foot-kinematics events on real IMU walks: the mean event errors
against the belts of CapacitiveSensingDataset subjects 01-03 (the development set)."""
REAL_IMU_LOAD_ERROR = {"cop_std": 0.02}
"""Model error of the estimated loads on real IMU walks, added to the published torque std:
the smallest centre-of-pressure std (1-cm steps) for which at least 68 % of the hip and knee
torque errors on subjects 01-03 fall within 1 std (docs/wearable_real_data.md)."""


def mounts_from_calibration(biped: Any, cal: Calibration) -> dict[str, Mount]:
    """Calibrated rotations at the default strap-on positions of the model's segments (a
    torso sensor only when the model has a lumbar joint).
    """
    segs = [s for s in cal.rotations
            if s in MOUNT_JOINT and biped.model.existJointName(MOUNT_JOINT[s])]
    pos = default_mounts(biped, segs)
    return {s: Mount(s, cal.rotations[s], pos[s].position) for s in segs}


def series_from_bag(bag: str | Path) -> tuple[dict[str, SensorSeries], float]:
    """Every ``/imu/<segment>`` of a bag as arrays, and the sample rate (Hz)."""
    acc: dict[str, list[np.ndarray]] = {}
    gyr: dict[str, list[np.ndarray]] = {}
    qua: dict[str, list[np.ndarray | None]] = {}
    stamps: dict[str, list[float]] = {}
    for m in read_bag(bag):
        seg = topics.segment_of_imu_topic(m.topic)
        if seg is None or m.msgtype != IMU:
            continue
        a, g, o = m.msg.linear_acceleration, m.msg.angular_velocity, m.msg.orientation
        acc.setdefault(seg, []).append(np.array([a.x, a.y, a.z]))
        gyr.setdefault(seg, []).append(np.array([g.x, g.y, g.z]))
        given = m.msg.orientation_covariance[0] != -1.0
        qua.setdefault(seg, []).append(np.array([o.x, o.y, o.z, o.w]) if given else None)
        stamps.setdefault(seg, []).append(m.stamp)
    if not acc:
        raise CalibrationError(f"{bag}: no /imu/<segment> topic")
    n = min(len(v) for v in acc.values())
    out = {}
    for seg in acc:
        q = qua[seg][:n]
        quat = None if any(v is None for v in q) else np.array(q)
        out[seg] = SensorSeries(np.array(acc[seg][:n]), np.array(gyr[seg][:n]), quat)
    t = np.array(next(iter(stamps.values()))[:n])
    rate = 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 100.0
    return out, rate


def series_from_tables(
    accel: opensense.Table, gyro: opensense.Table, orientation: opensense.Table | None,
    window: tuple[float, float] | None = None,
) -> tuple[dict[str, SensorSeries], float]:
    """What :func:`series_from_bag` reads back, straight from the imported files (the
    samples :func:`opensense.write_bag` keeps), and the sample rate (Hz).
    """
    lo, hi = window if window is not None else (-np.inf, np.inf)
    keep = (accel.t >= lo) & (accel.t < hi)
    cols = {} if orientation is None else {lab: i for i, lab in enumerate(orientation.labels)}
    out = {}
    for i, lab in enumerate(accel.labels):
        seg = opensense.segment_of(lab)
        if seg is None:
            continue
        quat = None
        if lab in cols and orientation is not None:
            quat = orientation.values[keep, cols[lab]][:, [1, 2, 3, 0]]  # w x y z -> x y z w
        out[seg] = SensorSeries(accel.values[keep, i], gyro.values[keep, i], quat)
    t = accel.t[keep]
    rate = 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 100.0
    return out, rate


def _mount_yaml(mounts: Mapping[str, Mount]) -> dict[str, Any]:
    return {
        s: {k: [round(v, 6) for v in vals] for k, vals in m.to_config().items()}
        for s, m in mounts.items()
    }


def starter_config(mass: float, height: float, mounts: Mapping[str, Mount],
                   belts: list[str], lumbar: bool = False) -> dict[str, Any]:
    """A config for an imported IMU bag: IMU kinematics, belts as plates (one foot each);
    ``lumbar``: the trunk on a lumbar joint (the torso sensor drives it).
    """
    plates = {
        b: {"position": [0.0, 0.0, 0.0], "foot": "foot_r" if b.endswith("_r") else "foot_l",
            "threshold": 20.0}
        for b in belts
    }
    return {
        "subject": {"mass": mass, "height": height, **({"lumbar": True} if lumbar else {})},
        "forceplates": plates,
        "kinematics": {"source": "imu"},
        "sensors": {"estimator": "ekf", "imu": _mount_yaml(mounts)},
        # Without plates (source: estimated) these settings hold on real IMU walks; see
        # docs/wearable_real_data.md.
        "grf": {"source": "plates" if belts else "estimated", "cop": "rolling",
                "lowpass_hz": 6.0, "fore_aft": "toward_com", **REAL_IMU_TIMING,
                **REAL_IMU_LOAD_ERROR},
    }


def _align_belts(
    belts: list[opensense.BeltForces], t: np.ndarray, align: bool
) -> tuple[list[opensense.BeltForces], str | None]:
    """Check (and with ``align``, correct) two belts out of step with each other: the later
    one is brought forward (their common offset to the IMUs is not seen here).
    """
    rate = 1.0 / float(np.median(np.diff(t)))
    right, left = belts
    lag = opensense.belt_lag(left, right)  # samples the right belt lags the left
    ms = 1000.0 * lag / rate
    if abs(ms) < 20.0:
        return belts, None
    late = "right" if lag > 0 else "left"
    if not align:
        return belts, (f"the {late} belt is {abs(ms):.0f} ms behind the other (their total "
                       "vertical force dips towards zero): --align-belts brings it forward")
    fixed = [right.advanced(lag), left] if lag > 0 else [right, left.advanced(-lag)]
    return fixed, f"the {late} belt was {abs(ms):.0f} ms behind the other: brought forward"


def cmd_import_opensense(args: argparse.Namespace) -> int:
    """OpenSense files into a bag plus ``<bag>.yaml`` with calibrated mountings."""
    accel = opensense.read_trc(args.accel)
    gyro = opensense.read_trc(args.gyro)
    ori = opensense.read_quaternions(args.orientations) if args.orientations else None
    belts, bt = [], None
    notes: list[str] = []
    if args.grf:
        table = opensense.read_mot(args.grf)
        belts = opensense.belts_from_mot(table, {"belt_r": "r", "belt_l": "l"})
        bt = table["time"]
        belts, note = _align_belts(belts, bt, args.align_belts)
        if note:
            notes.append(note)
    if args.window and not args.window[1] > args.window[0]:
        raise ConfigError("--window: END must be after START (s)")
    window = tuple(args.window) if args.window else None
    facts = opensense.write_bag(args.out, accel, gyro, ori, belts, bt, window)
    cal = calibrate(*series_from_tables(accel, gyro, ori, window))
    cal.notes[:0] = notes
    lumbar = bool(getattr(args, "lumbar", False))
    subject = make_subject(args.mass, args.height)
    biped = build_biped(with_trunk(subject) if lumbar else subject)
    cfg = starter_config(args.mass, args.height, mounts_from_calibration(biped, cal), facts.belts,
                         lumbar)
    cfg_path = Path(str(args.out).rstrip("/") + ".yaml")
    _write_config(cfg_path, cfg, cal, f"exo import opensense ({Path(args.accel).name})")
    print(f"wrote {args.out}: {facts.samples} samples of {len(facts.segments)} sensors "
          f"({', '.join(facts.segments)}) over {facts.duration:.2f} s; belts {facts.belts}")
    print(f"wrote {cfg_path} (mountings from the still window {cal.still[0]}-{cal.still[1]})")
    for n in cal.notes:
        print(f"  note: {n}")
    return 0


def _write_config(path: Path, cfg: Mapping[str, Any], cal: Calibration, origin: str) -> None:
    head = (f"# written by {origin}: mountings calibrated from the standing start (samples "
            f"{cal.still[0]}-{cal.still[1]}) and the walking gyro axes\n")
    notes = "".join(f"#   {n}\n" for n in cal.notes)
    text = yaml.safe_dump(dict(cfg), sort_keys=False, default_flow_style=None, width=100)
    path.write_text(head + notes + text, encoding="utf-8")


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Calibrate the mountings of a bag's IMUs and write them into the config."""
    cfg = load_config(args.config)  # valid before we touch it
    raw = dict(read_yaml_mapping(args.config) or {})
    series, rate = series_from_bag(args.bag)
    cal = calibrate(series, rate)
    mounts = mounts_from_calibration(cfg.biped(), cal)
    sensors = dict(raw.get("sensors") or {})
    sensors["imu"] = _mount_yaml(mounts)
    raw["sensors"] = sensors
    out = Path(args.out or args.config)
    _write_config(out, raw, cal, f"exo calibrate {args.bag}")
    load_config(out)
    print(f"wrote the mountings of {', '.join(sorted(mounts))} into {out}")
    for n in cal.notes:
        print(f"  note: {n}")
    return 0
