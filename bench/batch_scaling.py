"""``exo batch`` scaling: 1 vs N workers on the same trials, batch overhead per trial, and
worker memory over the run.

    .venv/bin/python bench/batch_scaling.py --trials 100 --distinct 10 --duration 60

Writes ``--distinct`` synthetic walks (cached in ``--data``) and lists each several times
(different ids) to make ``--trials``. The single-trial baseline is ``process_bag`` on one of
them in this process (what ``exo process`` does, without its start-up). Overhead per trial is
(wall time x workers / trials) minus the mean in-worker trial time; it includes cluster
start-up and shutdown, spread over the trials.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from exo_batch.manifest import TrialSpec  # noqa: E402
from exo_batch.runner import run_batch  # noqa: E402
from exo_batch.trial_job import read_result  # noqa: E402
from exo_io.config import load_config  # noqa: E402
from exo_pipeline.offline import process_bag  # noqa: E402
from exo_sim.walk_bag import SynthSettings, plate_config, write_synthetic  # noqa: E402


def make_data(data: Path, distinct: int, duration: float) -> tuple[list[Path], Path]:
    """The synthetic bags (kept between runs) and a config for them."""
    data.mkdir(parents=True, exist_ok=True)
    bags = []
    for i in range(distinct):
        bag = data / f"walk_{duration:g}s_{i:02d}"
        if not (bag / "metadata.yaml").exists():
            shutil.rmtree(bag, ignore_errors=True)
            write_synthetic(bag, SynthSettings(duration=duration, speed_kmh=4.0 + 0.2 * i,
                                               mass=60.0 + 2 * i, seed=i))
        bags.append(bag)
    cfg = data / "walk.yaml"
    cfg.write_text(yaml.safe_dump({"subject": {"mass": 65.0, "height": 1.78},
                                   "forceplates": plate_config()}))
    return bags, cfg


def baseline(bag: Path, cfg: Path, runs: int = 3) -> float:
    """Median seconds of ``process_bag`` with an output bag, as ``exo process`` runs it."""
    times = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            process_bag(bag, load_config(cfg), Path(tmp) / "out", show_progress=False)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> int:
    """Run the benchmark and print its table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--distinct", type=int, default=10)
    ap.add_argument("--duration", type=float, default=60.0, help="s per trial")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--data", default="/tmp/exo_batch_bench/data")
    ap.add_argument("--out", default="/tmp/exo_batch_bench/out")
    args = ap.parse_args()
    bags, cfg = make_data(Path(args.data), args.distinct, args.duration)
    specs = [TrialSpec(f"t{k:03d}", str(bags[k % len(bags)]), str(cfg))
             for k in range(args.trials)]
    base = baseline(bags[0], cfg)
    print(f"{args.trials} trials of {args.duration:g} s ({args.distinct} distinct bags); "
          f"process_bag alone: {base:.2f} s per trial")
    print(f"{'workers':>7} {'wall s':>8} {'trials/min':>10} {'speed-up':>8} "
          f"{'in-worker s':>11} {'overhead s':>10} {'RSS first->last MB (per worker)':>32}")
    first_wall = None
    for w in args.workers:
        out = Path(args.out) / f"w{w}"
        shutil.rmtree(out, ignore_errors=True)
        t0 = time.perf_counter()
        report = run_batch(specs, out, workers=w, mode="quiet")
        wall = time.perf_counter() - t0
        if report.failed:
            print(f"failed: {report.failed}")
        results = [read_result(out, s.id) for s in specs]
        inside = statistics.mean(r["seconds"] for r in results if r)
        rss: dict[int, list[float]] = defaultdict(list)
        for r in sorted((r for r in results if r), key=lambda r: r["finished_unix"]):
            rss[r["worker_pid"]].append(r["worker_rss_mb"])
        first_wall = first_wall or wall
        mem = ", ".join(f"{v[0]:.0f}->{v[-1]:.0f} ({len(v)})" for v in rss.values())
        print(f"{w:>7} {wall:>8.1f} {60 * args.trials / wall:>10.1f} "
              f"{first_wall / wall:>8.2f} {inside:>11.2f} "
              f"{wall * w / args.trials - inside:>10.3f} {mem:>32}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
