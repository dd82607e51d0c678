"""``exo import opensim | c3d | imu`` and ``exo config --from-osim``: the command functions
(their parsers are in :mod:`exo_cli.parsers`). Each writes a bag and ``<bag>.yaml``
(a starter config that ``exo process`` reads as is), or the config alone.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from exo_io.config import parse_config


def _config_path(out: str | Path) -> Path:
    return Path(str(out).rstrip("/") + ".yaml")


def write_config(path: Path, cfg: Mapping[str, Any], origin: str, notes: list[str]) -> None:
    """Write ``cfg`` with a header naming its origin, after checking it loads."""
    parse_config(dict(cfg), str(path))
    head = f"# written by {origin}\n" + "".join(f"#   {n}\n" for n in notes)
    text = yaml.safe_dump(dict(cfg), sort_keys=False, default_flow_style=None, width=100)
    path.write_text(head + text, encoding="utf-8")


def cmd_import_opensim(args: argparse.Namespace) -> int:
    """``exo import opensim``."""
    from exo_io.opensim_import import import_opensim

    res = import_opensim(args.ik, args.grf, args.loads, args.out, args.model, args.trc,
                         args.mass, args.height, args.knee, args.cutoff)
    cfg_path = _config_path(args.out)
    notes = [f"IK {Path(args.ik).name}, GRF {Path(args.grf).name}, loads "
             f"{Path(args.loads).name}" + (f", model {Path(args.model).name}" if args.model
                                          else " (no model: Winter's tables)")]
    write_config(cfg_path, res.config, "exo import opensim", notes)
    print(f"wrote {args.out}: {res.messages} messages, {res.frames} IK frames over "
          f"{res.duration:.2f} s, plates {', '.join(res.plates)}")
    print(f"wrote {cfg_path}")
    return 0


def cmd_import_c3d(args: argparse.Namespace) -> int:
    """``exo import c3d``."""
    from exo_io.c3d_import import import_c3d

    trial, n, cfg = import_c3d(args.file, args.out, args.mass, args.height, args.lab_axes)
    cfg_path = _config_path(args.out)
    notes = [f"{Path(args.file).name}: lab axes {args.lab_axes} (world = R lab); plates at "
             "their surface centres, z up, foot auto"]
    if trial.markers:
        notes.append("kinematics from markers: map the marker names in a markers: section "
                     "(docs/pipeline.md) if they are not the Helen Hayes defaults")
    write_config(cfg_path, cfg, "exo import c3d", notes)
    print(f"wrote {args.out}: {n} messages; {trial.markers} markers at {trial.point_rate:g} "
          f"Hz, plates {', '.join(trial.plates) or 'none'} at {trial.analog_rate:g} Hz")
    print(f"wrote {cfg_path}")
    return 0


def cmd_import_imu(args: argparse.Namespace) -> int:
    """``exo import imu``: IMU files to a bag and a config with each sensor's mounting
    (the default strap-on positions, or with ``--calibrate`` from the standing start).
    """
    import numpy as np

    from exo_cli.import_cmd import mounts_from_calibration, starter_config
    from exo_dynamics.anthropometry import make_subject
    from exo_dynamics.model import build_biped
    from exo_io.bag_out import InputError, write_series
    from exo_io.imu_import import parse_sources, read_imus
    from exo_sensors.calibration import CalibrationError, SensorSeries, calibrate
    from exo_sensors.imu_model import default_mounts

    series = read_imus(args.files)
    sources = parse_sources(args.files)
    mapping = [f"{Path(x.path).name} -> {x.segment}" for x in sources if x.segment]
    if any(x.segment is None for x in sources):
        mapping.append("OpenSense columns by OpenSim body (femur -> thigh, tibia -> shank, "
                       "calcn/toes -> foot)")
    n = write_series(args.out, series)
    biped = build_biped(make_subject(args.mass, args.height))
    segs = [s.name for s in series]
    notes = ["sensor to segment: " + "; ".join(mapping),
             f"sensors {', '.join(segs)}: " + ("mountings calibrated from the standing start"
                                              if args.calibrate else
                                              "default strap-on mountings (run exo calibrate)")]
    if args.calibrate:
        size = min(len(s.t) for s in series)
        try:
            data = {s.name: SensorSeries(s.values["accel"][:size], s.values["gyro"][:size],
                                         s.values["quat"][:size] if "quat" in s.values else None)
                    for s in series}
        except KeyError:
            raise InputError("--calibrate needs angular rates (gx gy gz) of every sensor"
                             ) from None
        rate = 1.0 / float(np.median(np.diff(series[0].t)))
        try:
            cal = calibrate(data, rate)
        except CalibrationError as exc:
            raise InputError(f"--calibrate: {exc}") from None
        mounts = mounts_from_calibration(biped, cal)
        notes += cal.notes
    else:
        mounts = default_mounts(biped, segs)
    cfg = starter_config(args.mass, args.height, mounts, [])
    cfg_path = _config_path(args.out)
    write_config(cfg_path, cfg, "exo import imu", notes)
    span = max(float(s.t[-1]) for s in series) - min(float(s.t[0]) for s in series)
    print(f"wrote {args.out}: {n} messages from {len(series)} sensors over {span:.2f} s")
    print(f"wrote {cfg_path}")
    return 0


def cmd_config_from_osim(args: argparse.Namespace) -> int:
    """``exo config --from-osim MODEL.osim``: the subject section (YAML) to stdout or --out."""
    import math

    from exo_io.osim_subject import osim_subject, read_osim, subject_config

    os_ = osim_subject(read_osim(args.from_osim), math.radians(args.lumbar), args.height)
    cfg = {"subject": subject_config(os_, args.knee)}
    origin = (f"exo config --from-osim {Path(args.from_osim).name} (torso welded at "
              f"{args.lumbar:g} deg lumbar extension)")
    notes = [f"OpenSim frames: HAT turned {math.degrees(os_.tilt_offset):.3f} deg, thigh "
             f"{math.degrees(os_.thigh_offset):.3f} deg, shank "
             f"{math.degrees(os_.shank_offset):.3f} deg (exo import opensim applies them)",
             f"Knee {os_.knee_coordinate[0]}: d(knee)/dq {float(os_.dknee_dq(0.0)):.4f} at 0; "
             f"dropped out of plane: tibia turns up to "
             f"{os_.knee_geometry.residual_rotation:.3f} rad, ankle "
             f"{1e3 * os_.knee_geometry.ankle_in_plane:.1f} mm off in plane and "
             f"{1e3 * os_.knee_geometry.ankle_out_of_plane:.0f} mm sideways"]
    if args.out:
        write_config(Path(args.out), cfg, origin, notes)
        print(f"wrote {args.out}")
    else:
        parse_config(cfg, "<from-osim>")
        print(f"# written by {origin}")
        print(yaml.safe_dump(cfg, sort_keys=False, default_flow_style=None, width=100), end="")
    return 0
