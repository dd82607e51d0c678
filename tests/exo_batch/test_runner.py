"""The batch runner's bookkeeping without a cluster: lock, stale files, plan, missing bags."""

from __future__ import annotations

import fcntl
from pathlib import Path

import pytest

from exo_batch.manifest import TrialSpec, fingerprint
from exo_batch.runner import LOCK, BatchError, clean_stale, plan, run_batch
from exo_batch.trial_job import RESULT, trial_dir, write_json_atomic


def test_one_batch_per_output_folder(tmp_path: Path) -> None:
    with (tmp_path / LOCK).open("a") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(BatchError, match="another exo batch"):
            run_batch([TrialSpec("a", "nope", "c.yaml")], tmp_path, mode="quiet")


def test_stale_temporaries_are_removed_and_never_done(tmp_path: Path) -> None:
    half = tmp_path / "trials" / ".tmp-a-0123"
    half.mkdir(parents=True)
    (half / RESULT).write_text("{}")  # even a complete-looking temporary folder
    (tmp_path / "failed").mkdir()
    (tmp_path / "failed" / ".tmp-a.json-99").write_text("{")
    assert clean_stale(tmp_path) == 2
    assert not any((tmp_path / "trials").iterdir())


def test_plan_skips_only_matching_fingerprints(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("x")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("subject: {mass: 60, height: 1.7}\n")
    a, b = TrialSpec("a", str(bag), str(cfg)), TrialSpec("b", str(bag), str(cfg), {"mass": 1})
    todo, fresh = plan([a, b], tmp_path, True)
    assert [s.id for s, _ in todo] == ["a", "b"]
    fp_a = {s.id: fp for s, fp in todo}["a"]
    write_json_atomic(trial_dir(tmp_path, "a") / RESULT, {"fingerprint": fp_a, "rows": []})
    write_json_atomic(trial_dir(tmp_path, "b") / RESULT, {"fingerprint": fingerprint(a)})
    todo, fresh = plan([a, b], tmp_path, True)
    assert [s.id for s, _ in fresh] == ["a"]
    assert [s.id for s, _ in todo] == ["b"]
    assert [s.id for s, _ in plan([a], tmp_path, False)[0]] == ["a"]  # --no-bag differs


def test_missing_bags_fail_without_a_cluster(tmp_path: Path) -> None:
    report = run_batch([TrialSpec("a", str(tmp_path / "none"), "c.yaml")], tmp_path / "o",
                       mode="quiet")
    assert report.failed == {"a": f"no such bag: {tmp_path / 'none'}"}
    assert (tmp_path / "o" / "failures.csv").read_text().splitlines()[1].startswith("a,")
