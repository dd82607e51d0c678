"""The ``exo`` command: demo, process, synth.

Building the parser imports no heavy module (Pinocchio, SciPy, rosbags, filterpy, Matplotlib,
rclpy): each command imports what it needs when it runs, so ``exo --help`` is quick.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from exo_batch import cli as batch_cli
from exo_cli import args as cli_args
from exo_cli import parsers as cli_parsers
from exo_cli import seeds_cmd
from exo_core.errors import ExoError
from exo_ros import commands as live_cmd

if TYPE_CHECKING:
    from exo_pipeline.offline import Result

ROOT = Path(__file__).resolve().parents[1]
DEMO_BAG = ROOT / "bags" / "walk_5kmh"
DEMO_CONFIG = ROOT / "config" / "demo.yaml"


def truth_rmse(bag: str | Path, res: Result) -> dict[str, float] | None:
    """RMS torque error per joint against ``/truth/joint_torques`` when the bag has it."""
    import numpy as np

    from exo_core.names import COORDINATES, JOINTS
    from exo_io.bagio import read_bag
    from exo_msgs_py import topics

    truth = {}
    for m in read_bag(bag, [topics.TRUTH_JOINT_TORQUES]):
        names = list(m.msg.name)
        truth[round(m.stamp, 6)] = np.array([m.msg.effort[names.index(j)] for j in JOINTS])
    if not truth:
        return None
    idx = [COORDINATES.index(j) for j in JOINTS]
    rows = [
        (truth[round(e.t, 6)], res.tau[k, idx])
        for k, e in enumerate(res.estimates)
        if round(e.t, 6) in truth
    ]
    ref, est = (np.array(x) for x in zip(*rows, strict=True))
    ok = np.all(np.isfinite(est), axis=1)
    err = est[ok] - ref[ok]
    return {j: float(np.sqrt(np.mean(err[:, i] ** 2))) for i, j in enumerate(JOINTS)}


def _process(bag: Path, config: Path, out: Path | None, csv: Path | None, quiet: bool) -> Result:
    from exo_io.config import load_config
    from exo_pipeline.offline import process_bag, summary

    cfg = load_config(config)
    res = process_bag(bag, cfg, out, csv, show_progress=not quiet)
    print(summary(res, cfg.subject.mass))
    if out is not None:
        print(f"\nwrote {out}")
    return res


def cmd_demo(args: argparse.Namespace) -> int:
    """Process the bundled walking bag and compare with its ground truth."""
    if not DEMO_BAG.exists():
        print(
            f"exo demo: the sample bag {DEMO_BAG} is missing (re-clone the repository)",
            file=sys.stderr,
        )
        return 2
    print(
        f"exo demo: {DEMO_BAG.name} (synthetic 5 km/h treadmill walk, 65 kg, 1.78 m) "
        f"with {DEMO_CONFIG.relative_to(ROOT)}\n"
    )
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "demo_out"
        res = _process(DEMO_BAG, DEMO_CONFIG, out, None, args.quiet)
        rmse = truth_rmse(DEMO_BAG, res)
    if rmse:
        from exo_io.config import load_config

        cfg = load_config(DEMO_CONFIG)
        print("\ntorque RMSE against the bag's ground truth (N m, N m/kg):")
        for j, v in rmse.items():
            print(f"  {j:<8} {v:6.2f}  {v / cfg.subject.mass:6.3f}")
    return 0


def cmd_process(args: argparse.Namespace) -> int:
    """Offline processing of a bag."""
    _process(
        Path(args.bag),
        Path(args.config),
        Path(args.out),
        Path(args.csv) if args.csv else None,
        args.quiet,
    )
    return 0


def cmd_synth(args: argparse.Namespace) -> int:
    """Write a synthetic trial bag."""
    from exo_pipeline.sensor_inputs import synth_sensors_from_args
    from exo_sim.sit_to_stand_bag import write_sit_to_stand
    from exo_sim.walk_bag import SynthSettings, write_synthetic

    s = SynthSettings(
        speed_kmh=args.speed,
        duration=args.duration,
        mass=args.mass,
        height=args.height,
        rate=args.rate,
        plate_rate=args.plate_rate,
        noise_deg=args.noise_deg,
        noise_mm=args.noise_mm,
        plate_noise_n=args.plate_noise,
        seed=args.seed,
        storage=args.storage,
        sensors=synth_sensors_from_args(args),
        joint_states=not args.no_joint_states,
    )
    if args.activity == "sit_to_stand":
        facts = write_sit_to_stand(args.out, s)
        print(f"wrote {args.out}: {facts['frames']} kinematic frames, {facts['plate_samples']} "
              f"samples per plate; seat-off {facts['seat_off']:.2f} s, phases I-III end at "
              f"{facts['I_end']:.3f}, {facts['II_end']:.3f}, {facts['end']:.3f} s")
        return 0
    facts = write_synthetic(args.out, s)
    print(
        f"wrote {args.out}: {facts['frames']} kinematic frames, {facts['plate_samples']} "
        f"samples per plate, stride {facts['stride_time']:.3f} s"
    )
    return 0


def cmd_urdf(args: argparse.Namespace) -> int:
    """Print or write the URDF of the configured subject's model."""
    from exo_io.config import load_config

    cfg = load_config(args.config)
    text = cfg.biped().urdf
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``exo``."""
    p = argparse.ArgumentParser(prog="exo", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="process the bundled walking bag")
    d.add_argument("--out", help="keep the output bag here")
    d.add_argument("--quiet", action="store_true", help="no progress bar")
    d.set_defaults(func=cmd_demo)
    pr = sub.add_parser("process", help="offline: bag in, joint states and torques out")
    pr.add_argument("bag")
    pr.add_argument("--config", required=True)
    pr.add_argument("--out", required=True, help="output bag (mcap), must not exist")
    pr.add_argument("--csv", help="also write CSV files to this directory")
    pr.add_argument("--quiet", action="store_true", help="no progress bar")
    pr.set_defaults(func=cmd_process)
    sy = sub.add_parser("synth", help="write a synthetic walk with ground truth")
    sy.add_argument("--out", required=True)
    sy.add_argument("--activity", choices=("walk", "sit_to_stand"), default="walk",
                    help="treadmill walk, or seed 004's rise from a seat (seat plate)")
    sy.add_argument("--speed", type=float, default=5.0, help="km/h (3-7)")
    sy.add_argument("--duration", type=cli_args.positive, default=10.0, help="s")
    sy.add_argument("--mass", type=cli_args.positive, default=65.0)
    sy.add_argument("--height", type=cli_args.positive, default=1.78)
    sy.add_argument("--rate", type=cli_args.positive, default=100.0, help="kinematics Hz")
    sy.add_argument("--plate-rate", type=cli_args.positive, default=1000.0, help="plates Hz")
    sy.add_argument("--noise-deg", type=cli_args.non_negative, default=0.5,
                    help="joint-angle noise std")
    sy.add_argument("--noise-mm", type=cli_args.non_negative, default=1.0,
                    help="pelvis position noise std")
    sy.add_argument("--plate-noise", type=cli_args.non_negative, default=0.0,
                    help="plate force noise std, N")
    sy.add_argument("--seed", type=int, default=0)
    sy.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    cli_parsers.add_synth_sensor_arguments(sy)
    sy.set_defaults(func=cmd_synth)
    ur = sub.add_parser("urdf", help="the model's URDF (for robot_state_publisher / RViz)")
    ur.add_argument("--config", required=True)
    ur.add_argument("--out", help="write to this file instead of stdout")
    ur.set_defaults(func=cmd_urdf)
    live_cmd.add_parsers(sub)
    cli_parsers.add_size_parser(sub)
    seeds_cmd.add_parser(sub)
    cli_parsers.add_bag_parser(sub)
    cli_parsers.add_import_parsers(sub)
    cli_parsers.add_config_parser(sub)
    cli_parsers.add_export_report_parsers(sub)
    batch_cli.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ExoError as exc:  # the input's or the user's; anything else is a bug: traceback
        print(f"exo {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
