"""The long fuzz run: the property tests of ``tests/fuzz`` with many random examples.

    .venv/bin/python bench/fuzz.py --examples 1700     # per test: about 10,000 in all

The test suite runs the same tests with 40 derandomized examples each; this run draws
fresh random examples (``EXO_FUZZ_RANDOM=1``) and prints pytest's summary and timings.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    """Run tests/fuzz with ``--examples`` random examples per test."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--examples", type=int, default=1700, help="examples per property test")
    args = ap.parse_args()
    env = {**os.environ, "EXO_FUZZ_EXAMPLES": str(args.examples), "EXO_FUZZ_RANDOM": "1"}
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--durations=0",
           str(ROOT / "tests" / "fuzz")]
    return subprocess.call(cmd, env=env, cwd=ROOT)


if __name__ == "__main__":
    raise SystemExit(main())
