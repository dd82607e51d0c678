"""``exo record`` killed with SIGKILL at a random time, then ``exo bag recover``: every message
published more than 1 s before the kill is in the recovered bag (one trial of
``bench/record_kill.py``, which runs twenty).
"""

import importlib.util
import random
import sys
from pathlib import Path

import pytest

from exo_cli import main as cli
from exo_io.bagio import read_bag

pytest.importorskip("rclpy")

ROOT = Path(__file__).resolve().parents[2]


def _bench():
    spec = importlib.util.spec_from_file_location("record_kill", ROOT / "bench" / "record_kill.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # for its dataclass
    spec.loader.exec_module(mod)
    return mod


def test_kill_record_then_recover(rclpy_context, tmp_path, capsys):
    bench = _bench()
    kill_after = random.uniform(2.0, 6.0)
    seen = {}

    def killed(bag: Path) -> None:  # before recovery: no metadata.yaml, no footer
        seen["files"] = sorted(p.name for p in bag.iterdir())
        capsys.readouterr()
        config = str(ROOT / "config" / "demo.yaml")
        out = str(bag.parent / "out")
        seen["process"] = cli.main(["process", str(bag), "--config", config, "--out", out])
        seen["play"] = cli.main(["play", str(bag), "--wait", "0"])
        seen["err"] = capsys.readouterr().err

    t = bench.kill_trial(rclpy_context, tmp_path, kill_after, rate=400.0, before_recover=killed)
    print(t)
    assert seen["files"] == ["rec.mcap"]
    assert seen["process"] == 2
    assert seen["play"] == 2
    lines = seen["err"].strip().splitlines()
    assert len(lines) == 2, seen["err"]
    assert all("truncated" in x and "run `exo bag recover" in x for x in lines)
    assert t.published > 400 * 1.5
    assert t.late_missing == 0, t
    assert t.in_order
    assert t.lost_s < 1.0
    bag, orig = tmp_path / "rec", tmp_path / "rec.orig"
    assert (bag / "metadata.yaml").exists()
    assert (orig / "rec.mcap").exists()
    assert len(list(read_bag(bag))) == t.recorded
