"""The ``exo`` sub-command parsers whose commands live in heavy modules, built without
importing those modules: each command is named by ``"module:function"`` and loaded when it
runs (:func:`exo_cli.args.lazy`), so ``exo --help`` loads neither Pinocchio nor
SciPy, rosbags, filterpy, Matplotlib or rclpy.
"""

from __future__ import annotations

from typing import Any

from exo_cli import args as cli_args
from exo_msgs_py import topics


def add_synth_sensor_arguments(p: Any) -> None:
    """``exo synth`` options for IMUs and markers (an argparse parser)."""
    g = p.add_argument_group("wearable sensors and markers")
    g.add_argument(
        "--imu",
        default="",
        metavar="SEGMENTS",
        help=f"comma-separated IMU segments or 'all' ({','.join(topics.IMU_SEGMENTS)})",
    )
    g.add_argument("--imu-rate", type=cli_args.positive, default=200.0, help="IMU Hz (100-1000)")
    g.add_argument("--accel-only", action="store_true", help="gyro and orientation flagged -1")
    g.add_argument("--imu-orientation", action="store_true", help="also fill orientation")
    g.add_argument("--gyro-noise", type=cli_args.non_negative, default=0.01,
                   help="rad/s white, per sample")
    g.add_argument("--gyro-bias", type=cli_args.non_negative, default=0.005,
                   help="rad/s bias std per axis")
    g.add_argument("--accel-noise", type=cli_args.non_negative, default=0.05, help="m/s^2 white")
    g.add_argument("--accel-bias", type=cli_args.non_negative, default=0.05,
                   help="m/s^2 bias std per axis")
    g.add_argument("--markers", action="store_true", help="Helen Hayes markers (16)")
    g.add_argument("--marker-rate", type=cli_args.positive, default=100.0, help="markers Hz")
    g.add_argument("--marker-noise", type=cli_args.non_negative, default=1.0,
                   help="marker noise std, mm")
    g.add_argument("--occlusions", type=int, default=0, help="occlusion gaps (0.03-0.3 s)")
    g.add_argument("--marker-placement", type=cli_args.non_negative, default=0.0,
                   help="each marker's constant placement error, std per axis, mm")
    g.add_argument("--marker-skin", type=cli_args.non_negative, default=0.0,
                   help="soft-tissue motion of a thigh marker, mm per rad of knee motion "
                   "(shank 0.5, pelvis and foot 0.3 of it)")
    g.add_argument("--no-joint-states", action="store_true", help="omit /joint_states/measured")


def add_size_parser(subparsers: Any) -> Any:
    """Register ``exo size`` (:mod:`exo_cli.size_cmd`)."""
    p = subparsers.add_parser("size", help="actuator sizing table (motor and gear per joint)")
    p.add_argument("bag", help="input bag, output bag of exo process, or synthetic bag")
    p.add_argument("--config", required=True, help="pipeline config (subject mass, plates)")
    p.add_argument("--actuators",
                   help="actuator catalogue YAML (default: config/actuators.yaml)")
    p.add_argument("--report", help="write sizing.md and CSV files to this directory")
    p.add_argument("--plots", help="write PNG plots to this directory")
    p.add_argument("--truth", action="store_true",
                   help="size from the bag's /truth/joint_torques (synthetic bags)")
    p.add_argument("--safety-factor", type=float, help="override the catalogue's")
    p.add_argument("--window", type=float, help="cycle length (s) when no heel strike is known")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cli_args.lazy("exo_cli.size_cmd:cmd_size"))
    return p


def add_import_parsers(sub: Any) -> None:
    """Register ``exo import`` and ``exo calibrate`` (:mod:`exo_cli.import_cmd`)."""
    imp = sub.add_parser("import", help="a lab's or a wearable's files into a contract bag")
    kinds = imp.add_subparsers(dest="kind", required=True)
    o = kinds.add_parser("opensense", help="OpenSense/Xsens *_Accel.trc, *_Gyro.trc files")
    o.add_argument("--accel", required=True, help="*_Accel.trc (m/s^2, sensor axes)")
    o.add_argument("--gyro", required=True, help="*_Gyro.trc (rad/s, sensor axes)")
    o.add_argument("--orientations", help="*_Orientations.sto (quaternions w,x,y,z)")
    o.add_argument("--grf", help="GRF .mot with r*/l* belt columns (force, COP, free moment)")
    o.add_argument("--mass", type=float, required=True, help="subject mass, kg")
    o.add_argument("--height", type=float, required=True, help="subject height, m")
    o.add_argument("--window", type=float, nargs=2, metavar=("START", "END"),
                   help="keep samples in [START, END) s of file time")
    o.add_argument("--align-belts", action="store_true",
                   help="bring a right belt found out of step with the left one back in step")
    o.add_argument("--lumbar", action="store_true",
                   help="model the trunk with a lumbar joint driven by the torso IMU")
    o.add_argument("--out", required=True, help="output bag (mcap); config at OUT.yaml")
    o.set_defaults(func=cli_args.lazy("exo_cli.import_cmd:cmd_import_opensense"))
    add_io_import_parsers(kinds)
    c = sub.add_parser("calibrate", help="IMU mountings from a standing start and walking")
    c.add_argument("bag", help="bag with a standing start, then walking")
    c.add_argument("--config", required=True, help="config whose IMU mountings to calibrate")
    c.add_argument("--out", help="write the calibrated config here (default: in place)")
    c.set_defaults(func=cli_args.lazy("exo_cli.import_cmd:cmd_calibrate"))


def add_io_import_parsers(kinds: Any) -> None:
    """Register ``exo import opensim``, ``c3d`` and ``imu`` (:mod:`exo_cli.import_files`)."""
    o = kinds.add_parser("opensim", help="OpenSim IK .mot, GRF .mot + ExternalLoads .xml, .osim")
    o.add_argument("--ik", required=True, help="IK .mot (coordinates; degrees or radians)")
    o.add_argument("--grf", required=True, help="ground reaction .mot (force, point, torque)")
    o.add_argument("--loads", required=True, help="ExternalLoads .xml: which columns on which body")
    o.add_argument("--model", help=".osim model (subject, knee, frame offsets); without it "
                   "--mass and --height give Winter's tables")
    o.add_argument("--trc", help="markers .trc (to /mocap/markers)")
    o.add_argument("--mass", type=cli_args.positive, help="kg (without --model)")
    o.add_argument("--height", type=cli_args.positive, help="m (without --model: required)")
    o.add_argument("--knee", choices=("osim", "hinge"), default="osim",
                   help="subject.knee in the starter config (default osim: the model's knee)")
    o.add_argument("--cutoff", type=cli_args.positive, default=6.0,
                   help="kinematics low-pass in the config, Hz (OpenSim's ID default 6)")
    o.add_argument("--out", required=True, help="output bag (mcap); config at OUT.yaml")
    o.set_defaults(func=cli_args.lazy("exo_cli.import_files:cmd_import_opensim"))
    c = kinds.add_parser("c3d", help="a C3D file: markers and force plates (types 2, 3, 4)")
    c.add_argument("file", metavar="FILE.c3d", help="C3D file (markers, analog plates)")
    c.add_argument("--mass", type=cli_args.positive, required=True, help="subject mass, kg")
    c.add_argument("--height", type=cli_args.positive, required=True, help="subject height, m")
    c.add_argument("--lab-axes", default="x,y,z", metavar="AXES",
                   help="the signed lab axis along world x, y, z (default x,y,z: z-up lab "
                   "walking along x; y-up lab: x,-z,y; walking along y: y,-x,z)")
    c.add_argument("--out", required=True, help="output bag (mcap); config at OUT.yaml")
    c.set_defaults(func=cli_args.lazy("exo_cli.import_files:cmd_import_c3d"))
    i = kinds.add_parser("imu", help="IMU CSV files (one per sensor) or OpenSense .trc/.sto")
    i.add_argument("files", nargs="+", metavar="FILE[:SEGMENT]",
                   help="<segment>.csv, FILE.csv:SEGMENT, or *_Accel.trc *_Gyro.trc "
                   "[*_Orientations.sto]")
    i.add_argument("--mass", type=cli_args.positive, required=True, help="subject mass, kg")
    i.add_argument("--height", type=cli_args.positive, required=True, help="subject height, m")
    i.add_argument("--calibrate", action="store_true",
                   help="mountings from a standing start and walking (else strap-on defaults)")
    i.add_argument("--out", required=True, help="output bag (mcap); config at OUT.yaml")
    i.set_defaults(func=cli_args.lazy("exo_cli.import_files:cmd_import_imu"))


def add_config_parser(sub: Any) -> None:
    """Register ``exo config --from-osim`` (:mod:`exo_cli.import_files`)."""
    c = sub.add_parser("config", help="the subject section of a config from an OpenSim model")
    c.add_argument("--from-osim", required=True, metavar="MODEL.osim", help="OpenSim 4.x model")
    c.add_argument("--knee", choices=("osim", "hinge"), default="osim",
                   help="subject.knee (default osim: the model's moving knee centre)")
    c.add_argument("--lumbar", type=float, default=0.0,
                   help="lumbar extension (deg) at which the torso is welded into the HAT")
    c.add_argument("--height", type=cli_args.positive,
                   help="subject height, m (default: hip height / 0.530)")
    c.add_argument("--out", help="write the YAML here (default: stdout)")
    c.set_defaults(func=cli_args.lazy("exo_cli.import_files:cmd_config_from_osim"))


def add_bag_parser(sub: Any) -> None:
    """Register ``exo bag recover`` (:mod:`exo_io.bag_recover`)."""
    b = sub.add_parser("bag", help="bag maintenance: recover a killed recording")
    bsub = b.add_subparsers(dest="bag_command", required=True)
    r = bsub.add_parser(
        "recover",
        help="make a truncated or unindexed bag readable",
        description="Salvage a bag whose mcap file was cut short (a killed recorder) up to its "
        "last whole chunk, or write the metadata.yaml of a folder that lacks it (as 'ros2 "
        "bag reindex' does). Without --out a truncated bag is replaced by the recovered one and "
        "the original folder is kept as BAG.orig.",
    )
    r.add_argument("bag", metavar="BAG", help="bag folder to recover")
    r.add_argument("--out", help="write the recovered bag here and leave BAG unchanged")
    r.set_defaults(func=cli_args.lazy("exo_io.bag_recover:cmd_recover"))


def add_export_report_parsers(sub: Any) -> None:
    """Register ``exo export`` (:mod:`exo_io.sto_export`) and ``exo report``
    (:mod:`exo_report.html`).
    """
    e = sub.add_parser("export", help="OpenSim .sto/.mot or CSV files of an output bag")
    e.add_argument("bag", help="output bag of exo process")
    e.add_argument("--sto", metavar="DIR",
                   help="write inverse_dynamics.sto, coordinates.mot, ground_reactions.mot")
    e.add_argument("--csv", metavar="DIR", help="write joint_states.csv, joint_torques.csv")
    e.add_argument("--model", metavar="M.osim",
                   help="OpenSim model: --sto writes its coordinates (offsets undone, its knee "
                   "coordinate) and its knee coordinate's generalized force")
    e.add_argument("--lumbar", type=float, default=0.0, metavar="DEG",
                   help="with --model: the torso's lumbar extension the subject was built "
                   "at, degrees (default 0; exo import opensim used the trial's mean)")
    e.set_defaults(func=cli_args.lazy("exo_io.sto_export:cmd_export"))
    r = sub.add_parser("report", help="gait-cycle plots and an HTML page of an output bag")
    r.add_argument("bag", help="output bag of exo process")
    r.add_argument("--out", required=True, help="directory for report.html and the PNGs")
    r.add_argument("--reference", action="append", default=[], metavar="PATH",
                   help="reference to overlay: a bag with /truth/joint_torques and "
                   "/truth/joint_states (a synthetic input bag), or OpenSim ID .sto / IK "
                   ".mot files (repeatable); the output bag's own /truth topics are used too")
    r.add_argument("--mass", type=cli_args.positive, help="subject mass, kg (torques per kg)")
    r.add_argument("--actuators",
                   help="actuator catalogue YAML (default: config/actuators.yaml)")
    r.set_defaults(func=cli_args.lazy("exo_report.html:cmd_report"))
