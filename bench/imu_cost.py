"""Cost of the IMU path: the chain EKF per step, and ``exo process`` on long IMU bags.

Usage::

    .venv/bin/python bench/imu_cost.py --before 3086b96 --runs 3 --keep /tmp/imu_bags
    .venv/bin/python bench/imu_cost.py --minutes 1 10 --smoother rts --runs 3

For each version (the working tree, and with ``--before REV`` that git revision checked out
in a temporary worktree and run with it first on ``PYTHONPATH``), alternating, ``--runs``
times each:

- per-step cost: a child process loads ``bags/imu_walk_5kmh`` with ``config/imu_walk.yaml``
  (7 IMUs at 200 Hz) and times every ``ChainEKF.step`` (median wall microseconds, and the
  process CPU time over all steps);
- whole process: ``exo process`` on a ``--minutes`` long synthetic 7-IMU bag (``exo synth
  --imu all --plate-rate 600 --no-joint-states``, written once into ``--keep`` and reused),
  wall seconds and peak RSS from ``os.wait4``; ``--smoother`` none or rts (the RTS pass
  keeps every step's covariance).

Each run also records the 1-minute load average before it (the machine is shared). Prints
one line per run and the medians. Not a test: the numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXO = str(Path(sys.executable).with_name("exo"))

STEP_PROBE = """
import json, sys, time
import numpy as np
from exo_io.config import load_config
from exo_pipeline.offline import load_trial
cfg = load_config(sys.argv[1])
trial = load_trial(sys.argv[2], cfg)
it = trial.sensors
est = it.estimator(cfg.biped())
steps = list(it.steps)
ts = []
cpu = time.process_time()
for t, r in steps:
    a = time.perf_counter()
    est.step(t, r)
    ts.append(time.perf_counter() - a)
cpu = time.process_time() - cpu
print(json.dumps({"median_us": float(np.median(ts) * 1e6), "cpu_us": cpu / len(ts) * 1e6,
                  "steps": len(ts)}))
"""


def _env(src: Path | None) -> dict[str, str]:
    env = dict(os.environ)
    if src is not None:  # the old tree's packages first
        env["PYTHONPATH"] = str(src) + (os.pathsep + env["PYTHONPATH"]
                                         if env.get("PYTHONPATH") else "")
    return env


def step_cost(src: Path | None) -> dict[str, float]:
    """Per-step cost of the chain EKF on the bundled IMU bag, in a child process."""
    import json

    out = subprocess.run(
        [sys.executable, "-c", STEP_PROBE, str(ROOT / "config/imu_walk.yaml"),
         str(ROOT / "bags/imu_walk_5kmh")],
        env=_env(src), cwd=tempfile.gettempdir(), check=True, capture_output=True, text=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def timed(cmd: list[str], src: Path | None) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB) of one child process."""
    start = time.perf_counter()
    child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, env=_env(src),
                             cwd=tempfile.gettempdir())
    _, status, usage = os.wait4(child.pid, 0)
    took = time.perf_counter() - start
    code = os.waitstatus_to_exitcode(status)
    if code:
        raise subprocess.CalledProcessError(code, cmd)
    return took, usage.ru_maxrss / 1024


def imu_bag(keep: Path, minutes: float) -> Path:
    """A ``minutes`` long 7-IMU walk, written once."""
    bag = keep / f"imu_walk_{minutes:g}min"
    if not bag.exists():
        start = time.perf_counter()
        subprocess.run([EXO, "synth", "--out", str(bag), "--duration", str(60 * minutes),
                        "--imu", "all", "--plate-rate", "600", "--no-joint-states", "--quiet"],
                       check=True, stdout=subprocess.DEVNULL)
        print(f"wrote {bag} in {time.perf_counter() - start:.0f} s", flush=True)
    return bag


def config(tmp: Path, smoother: str) -> Path:
    """``config/imu_walk.yaml`` with ``sensors.smoother`` set."""
    text = (ROOT / "config/imu_walk.yaml").read_text(encoding="utf-8")
    text = text.replace("  smoother: none ", f"  smoother: {smoother} ")
    if f"smoother: {smoother}" not in text:
        raise SystemExit("config/imu_walk.yaml: cannot set sensors.smoother")
    path = tmp / f"imu_walk_{smoother}.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def main() -> None:
    """Run the benchmark and print a table."""
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", help="git revision to compare with (checked out in a worktree)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--minutes", type=float, nargs="*", default=[1.0, 10.0])
    ap.add_argument("--smoother", choices=("none", "rts"), default="rts")
    ap.add_argument("--keep", type=Path, help="folder to keep (and reuse) the long bags in")
    ap.add_argument("--no-steps", action="store_true", help="skip the per-step probe")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        keep = args.keep or tmp
        keep.mkdir(parents=True, exist_ok=True)
        versions: list[tuple[str, Path | None]] = [("after", None)]
        if args.before:
            tree = tmp / "before"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q",
                            str(tree), args.before], check=True)
            versions.insert(0, ("before", tree))
        bags = [imu_bag(keep, m) for m in args.minutes]
        cfg = config(tmp, args.smoother)
        rows: dict[tuple[str, str], list[tuple[float, ...]]] = {}
        try:
            for run in range(args.runs):
                for name, src in versions:
                    if not args.no_steps:
                        load = os.getloadavg()[0]
                        s = step_cost(src)
                        rows.setdefault((name, "step"), []).append(
                            (s["median_us"], s["cpu_us"], load))
                        print(f"run {run} {name:<6} chain EKF step: median {s['median_us']:.0f} "
                              f"us, CPU {s['cpu_us']:.0f} us/step ({s['steps']:.0f} steps; "
                              f"load {load:.1f})", flush=True)
                    for bag in bags:
                        load = os.getloadavg()[0]
                        out = tmp / f"out_{name}_{bag.name}_{run}"
                        took, rss = timed([EXO, "process", str(bag), "--config", str(cfg),
                                           "--out", str(out), "--quiet"], src)
                        subprocess.run(["rm", "-rf", str(out)], check=True)
                        rows.setdefault((name, bag.name), []).append((took, rss, load))
                        print(f"run {run} {name:<6} exo process {bag.name}: {took:.1f} s, "
                              f"peak {rss:.0f} MB (load {load:.1f})", flush=True)
        finally:
            if args.before:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(tmp / "before")], check=False)
        print(f"\nmedians of {args.runs} runs (smoother {args.smoother}):")
        for (name, what), vals in rows.items():
            med = [statistics.median(v[i] for v in vals) for i in range(3)]
            if what == "step":
                print(f"  {name:<6} chain EKF step      {med[0]:8.0f} us wall  {med[1]:6.0f} us "
                      f"CPU   load {med[2]:.1f}")
            else:
                print(f"  {name:<6} {what:<20}{med[0]:8.1f} s       {med[1]:6.0f} MB     "
                      f"load {med[2]:.1f}")


if __name__ == "__main__":
    main()
