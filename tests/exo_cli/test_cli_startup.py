"""``exo --help`` and every sub-command's parser load no heavy module: each command imports
what it needs when it runs (issue 21, start-up). Checked in a fresh interpreter, on the set of
modules actually imported, not on a time.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from exo_cli import seeds_cmd
from validation.seeds import SEEDS

HEAVY = ("numpy", "scipy", "matplotlib", "rclpy", "filterpy", "pinocchio", "rosbags",
         "pydantic", "mcap", "tqdm")
PROBE = """
import sys
from exo_cli.main import build_parser
p = build_parser()
for argv in ({argvs}):
    try:
        p.parse_args(argv)
    except SystemExit:
        pass
loaded = sorted({{m.split(".")[0] for m in sys.modules}} & set({heavy!r}))
print("loaded:" + ",".join(loaded))
"""


@pytest.mark.parametrize(
    "argvs",
    [
        [["--help"]],
        [["process", "--help"]],
        [[cmd, "--help"] for cmd in ("demo", "synth", "urdf", "run", "play", "record", "size",
                                     "seeds", "bag", "import", "calibrate")],
    ],
)
def test_parsers_import_no_heavy_module(argvs: list[list[str]]) -> None:
    code = PROBE.format(argvs=", ".join(repr(a) for a in argvs) + ",", heavy=HEAVY)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.splitlines()[-1] == "loaded:"


@pytest.mark.slow
def test_lazy_command_runs_its_module() -> None:
    """A lazily named command is the real one once run (``exo seeds 000`` end to end)."""
    out = subprocess.run([sys.executable, "-m", "exo_cli.main", "seeds", "000"],
                         capture_output=True, text=True, check=True, timeout=120)
    assert "seed 000" in out.stdout


def test_seed_names_match_the_seeds() -> None:
    assert tuple(SEEDS) == seeds_cmd.SEED_NAMES
