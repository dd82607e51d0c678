"""Offline throughput of ``exo process``: frames per second on the demo bag and a long walk.

Usage: ``.venv/bin/python bench/process_throughput.py [--minutes 10] [--keep DIR]``.
Writes the long synthetic bag once (reused from ``--keep`` when present), then times the
pipeline (bag read, filter, inverse dynamics, bag write) for each kinematic filter.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import tempfile
import time
from pathlib import Path

from exo_cli.main import DEMO_BAG, DEMO_CONFIG
from exo_io.config import load_config
from exo_pipeline.offline import process_bag
from exo_sim.walk_bag import SynthSettings, write_synthetic


def _size_mb(path: Path) -> float:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 1e6


def bench(bag: Path, method: str, tmp: Path) -> tuple[int, float]:
    """Frames and wall seconds of one ``process_bag`` run with output bag."""
    cfg = load_config(DEMO_CONFIG)
    cfg = dataclasses.replace(cfg, filter=dataclasses.replace(cfg.filter, method=method))
    out = tmp / f"out_{bag.name}_{method}"
    start = time.perf_counter()
    res = process_bag(bag, cfg, out, show_progress=False)
    return res.frames, time.perf_counter() - start


def main() -> None:
    """Run the benchmark and print a table."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--keep", type=Path, help="folder to keep (and reuse) the long bag in")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        long_bag = (args.keep or tmp) / f"walk_{args.minutes:g}min"
        if not long_bag.exists():
            t0 = time.perf_counter()
            write_synthetic(long_bag, SynthSettings(duration=60 * args.minutes, plate_noise_n=1.0))
            took = time.perf_counter() - t0
            print(f"wrote {long_bag} ({_size_mb(long_bag):.0f} MB) in {took:.0f} s")
        print(f"{'bag':<22}{'MB':>8}{'filter':>13}{'frames':>9}{'s':>8}{'frames/s':>10}")
        for bag in (DEMO_BAG, long_bag):
            for method in ("kalman", "rts", "butterworth"):
                frames, sec = bench(bag, method, tmp)
                print(f"{bag.name:<22}{_size_mb(bag):>8.1f}{method:>13}{frames:>9}{sec:>8.2f}"
                      f"{frames / sec:>10.0f}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {peak:.0f} MB")


if __name__ == "__main__":
    main()
