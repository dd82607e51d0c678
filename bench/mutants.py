"""Plant known bugs, one at a time, in a temporary copy of the repository and report which
tests catch each (a mutation check of the tests; issue 20's planted bugs and more).

Run: ``.venv/bin/python bench/mutants.py [--only NAME ...] [--tests PATHS ...]``. Each
mutant runs its own list of test paths (the tests near the code) with ``-x``, so a caught
mutant stops at its first failure; a mutant that survives runs them all. Needs the
project's venv (the copy is imported through ``PYTHONPATH``, ahead of the editable install).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    """A bug: ``old`` (exact text, once) replaced by ``new`` in ``path``; ``tests`` to run."""

    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


MUTANTS = (
    Mutant(
        "foot-load moment sign flipped (inverse dynamics)",
        "exo_dynamics/inverse_dynamics.py",
        "fext[jid] = data.oMi[jid].actInv(pin.Force(w[:3], w[3:]))",
        "fext[jid] = data.oMi[jid].actInv(pin.Force(w[:3], -w[3:]))",
        ("tests/exo_pipeline/test_offline.py", "tests/exo_sim/test_sit_to_stand_bag.py",
         "tests/exo_dynamics/test_inverse_dynamics.py",
         "tests/validation/test_opensim_subject01.py"),
    ),
    Mutant(
        "node never waits for plate samples",
        "exo_ros/inverse_dynamics_node.py",
        "if not buf.ready(t) and now - self._last_plate_rx[name] < self.plate_timeout:",
        "if False:",
        ("tests/exo_ros/test_offline_equals_live_plates.py",
         "tests/exo_ros/test_offline_equals_live.py",
         "tests/exo_ros/test_nodes.py"),
    ),
    Mutant(
        "omega x v dropped from the IMU measurement model",
        "exo_sensors/imu_model.py",
        "accel[i] = acc.linear + _cross(w, vl) + gs",
        "accel[i] = acc.linear + gs",
        ("tests/exo_sensors", "tests/validation/test_capacitive_walk.py"),
    ),
    Mutant(
        "plate events take the sample time (no interpolation)",
        "exo_sensors/gait_events.py",
        "tc = _cross(*last, t, fz, self.on)",
        "tc = t",
        ("tests/exo_sensors/test_gait_events.py", "tests/exo_ros"),
    ),
    Mutant(
        "rolling COP ignores stance progress",
        "exo_dynamics/ground_reaction.py",
        "return float(np.interp(progress, *ROLLING_KNOTS))",
        "return 0.3",
        ("tests/validation/test_capacitive_walk.py", "tests/exo_dynamics/test_ground_reaction.py"),
    ),
    Mutant(
        "stamp guard keeps a far-future stamp",
        "exo_pipeline/steps.py",
        "if t - last > self.horizon:",
        "if False:",
        ("tests/exo_pipeline/test_stamp_guard.py", "tests/exo_pipeline/test_offline.py"),
    ),
    Mutant(
        "calibration's forward-swing sign rule reversed",
        "exo_sensors/calibration.py",
        "if hi < -lo:",
        "if hi > -lo:",
        ("tests/validation/test_capacitive_walk.py",),
    ),
    Mutant(
        "belt lag sign reversed",
        "exo_io/opensense.py",
        "return float(np.std(fa[: n - d] + fb[d:]))",
        "return float(np.std(fa[d:] + fb[: n - d]))",
        ("tests/validation/test_capacitive_walk.py",),
    ),
    Mutant(
        "synthetic marker artefacts applied in the world frame",
        "exo_sensors/markers.py",
        "return np.array([self.data.oMf[f].act(np.asarray(d, float))",
        "return np.array([self.data.oMf[f].translation + np.asarray(d, float)",
        ("tests/exo_sim/test_marker_artefacts.py",),
    ),
)


def _copy(dst: Path) -> None:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split("\n")
    for f in filter(None, files):
        target = dst / f
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, target)


def run(m: Mutant, tests: tuple[str, ...] | None) -> tuple[str, float]:
    """(first failing test or 'SURVIVED', seconds) for one mutant."""
    with tempfile.TemporaryDirectory(prefix="exo-mutant-") as tmp:
        copy = Path(tmp)
        _copy(copy)
        src = copy / m.path
        text = src.read_text()
        if text.count(m.old) != 1:
            return f"NOT APPLIED ({m.old!r} found {text.count(m.old)} times)", 0.0
        src.write_text(text.replace(m.old, m.new))
        env = {**os.environ, "PYTHONPATH": str(copy)}
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
             *(tests or m.tests)],
            cwd=copy, env=env, capture_output=True, text=True, check=False,
        )
        took = time.perf_counter() - start
    if done.returncode == 0:
        return "SURVIVED", took
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", done.stdout, flags=re.M)
    return (failed[0] if failed else f"error (exit {done.returncode})"), took


def main(argv: list[str] | None = None) -> int:
    """Print a markdown table: mutant, first test that caught it, seconds."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", nargs="*", help="substrings of mutant names to run")
    p.add_argument("--tests", nargs="*", help="test paths instead of each mutant's own")
    args = p.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or any(o in m.name for o in args.only)]
    print("| planted bug | caught by (first failure) | s |\n|---|---|---|")
    survived = 0
    for m in chosen:
        verdict, took = run(m, tuple(args.tests) if args.tests else None)
        survived += verdict == "SURVIVED"
        print(f"| {m.name} | {verdict} | {took:.0f} |", flush=True)
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
