"""Bad command-line arguments: one line, exit 2, nothing written (run as a user runs them)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXO = str(Path(sys.executable).with_name("exo"))
BAG = str(ROOT / "bags" / "walk_5kmh")
CONFIG = str(ROOT / "config" / "demo.yaml")


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["synth", "--duration", "-1"], "argument --duration: -1 must be above 0"),
        (["synth", "--rate", "0"], "argument --rate: 0 must be above 0"),
        (["synth", "--plate-rate", "nan"], "is not a finite number"),
        (["synth", "--imu-rate", "x"], "'x' is not a number"),
        (["synth", "--noise-deg", "-0.1"], "must be 0 or more"),
        (["run", "--config", CONFIG, "--duration", "-5"], "--duration: -5 must be above 0"),
        (["play", BAG, "--rate", "-1"], "--rate: -1 must be 0 or more"),
        (["play", BAG, "--topics", "/nope"], "--topics: /nope not in"),
        (["run", "--config", CONFIG, "--nodes", "foo", "--duration", "1"],
         "--nodes: unknown foo; choose from joint_state, inverse_dynamics, gait_phase"),
    ],
)
@pytest.mark.slow
def test_bad_argument_is_one_line_and_exit_2(tmp_path: Path, args: list[str], says: str) -> None:
    if args[0] == "synth":
        args = [*args, "--out", str(tmp_path / "out")]
    done = subprocess.run([EXO, *args], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert says in last, done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


def test_a_bug_shows_its_traceback_a_user_error_does_not(monkeypatch, capsys) -> None:
    """``ExoError`` (the input's or the user's) is one line and exit 2; any other exception
    is a bug and escapes with its traceback (here a KeyError planted in ``exo urdf``).
    """
    from exo_cli import main as cli

    assert cli.main(["urdf", "--config", str(ROOT / "config" / "nope.yaml")]) == 2
    assert "exo urdf: error:" in capsys.readouterr().err

    def planted(_args: object) -> int:
        raise KeyError("planted bug")

    monkeypatch.setattr(cli, "cmd_urdf", planted)
    with pytest.raises(KeyError, match="planted bug"):
        cli.main(["urdf", "--config", CONFIG])
