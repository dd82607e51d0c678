"""``exo batch`` on a real Dask cluster on loopback: isolation, table, resume, crashes,
Ctrl-C and an existing scheduler.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pyarrow.parquet as pq
import pytest
from rosbags.highlevel import AnyReader

from exo_batch.manifest import TrialSpec, load_manifest
from exo_batch.runner import run_batch, start_client
from exo_batch.trial_job import trial_dir
from exo_io.config import load_config
from exo_pipeline.offline import process_bag

pytestmark = pytest.mark.slow
EXO = Path(sys.executable).with_name("exo")
DASK = Path(sys.executable).with_name("dask")
INPUT_TOPICS = ("/joint_states/measured", "/forceplate/left/wrench", "/forceplate/right/wrench")


def _input_messages(bag: Path) -> int:
    """Messages on the input topics, counted by rosbags itself (not by exo)."""
    with AnyReader([bag]) as r:
        return sum(c.msgcount for c in r.connections if c.topic in INPUT_TOPICS)


@pytest.fixture(scope="module")
def first_run(cohort, tmp_path_factory):
    out = tmp_path_factory.mktemp("batch")
    specs = load_manifest(str(cohort.manifest_copy(out / "m.yaml",
                                                   [*cohort.ids, "corrupt", "missing"])))
    report = run_batch(specs, out / "out", workers=2, mode="quiet")
    return out / "out", specs, report


def test_bad_trials_are_isolated(first_run, cohort) -> None:
    out, _, report = first_run
    assert sorted(report.done) == sorted(cohort.ids)
    assert set(report.failed) == {"corrupt", "missing"}
    assert "truncated" in report.failed["corrupt"]
    assert "no such bag" in report.failed["missing"]
    rows = {r["trial"]: r["reason"] for r in _csv(out / "failures.csv")}
    assert rows == report.failed
    assert not trial_dir(out, "corrupt").exists()


def _csv(path: Path) -> list[dict[str, str]]:
    import csv

    with path.open() as f:
        return list(csv.DictReader(f))


def test_table_rows_and_figures(first_run, cohort) -> None:
    out, specs, _ = first_run
    table = pq.read_table(out / "dataset.parquet").to_pylist()
    assert len(table) == 2 * len(cohort.ids)  # one row per trial and leg
    assert {(r["trial"], r["leg"]) for r in table} == {
        (t, leg) for t in cohort.ids for leg in ("right", "left")
    }
    by_id = {s.id: s for s in specs}
    for r in table:
        spec = by_id[r["trial"]]
        assert r["condition"] == spec.tags["condition"]
        assert r["subject"] == spec.tags["subject"]
        assert r["mass_kg"] == spec.subject["mass"]
        # every input sample counted: rosbags' own count of the input topics
        assert r["samples_received"] == _input_messages(Path(spec.bag))
        assert r["samples_used"] == r["samples_received"]
        assert r["samples_rejected"] == 0
        # The generator's stride: heel strikes come from plate threshold crossings,
        # interpolated between samples; two events per stride, each within one plate sample
        # (2 ms at 500 Hz), bound the mean stride error.
        stride = cohort.facts[r["trial"]]["stride_time"]
        assert r["gait_cycles"] >= 2
        assert r["stride_time_s"] == pytest.approx(stride, abs=2 / 500.0)
        # 120 / stride: the stride's relative error carries over (was rel=0.01)
        rel = 2 / 500.0 / (stride - 2 / 500.0)
        assert r["cadence_steps_min"] == pytest.approx(120.0 / stride, rel=rel)
        assert 55.0 < r["stance_pct"] < 70.0  # walking: stance 58-64 % of the stride


def test_rows_equal_exo_process(first_run, cohort) -> None:
    """The batch's figures are the single-trial pipeline's, with the manifest's subject."""
    out, specs, _ = first_run
    spec = next(s for s in specs if s.id == cohort.ids[3])
    res = process_bag(spec.bag, load_config(spec.config, spec.subject), show_progress=False)
    rows = {r["leg"]: r for r in pq.read_table(out / "dataset.parquet").to_pylist()
            if r["trial"] == spec.id}
    from exo_core.names import COORDINATES

    for leg, sfx in (("right", "r"), ("left", "l")):
        for kind in ("hip", "knee", "ankle"):
            col = res.tau[:, COORDINATES.index(f"{kind}_{sfx}")]
            assert rows[leg][f"{kind}_peak_pos_nm"] == pytest.approx(np.nanmax(col), abs=1e-9)
            assert rows[leg][f"{kind}_peak_abs_nm_per_kg"] == pytest.approx(
                np.nanmax(np.abs(col)) / spec.subject["mass"], abs=1e-12)


def test_curves_per_condition(first_run, cohort) -> None:
    out, specs, _ = first_run
    rows = pq.read_table(out / "curves.parquet").to_pylist()
    conditions = {s.tags["condition"] for s in specs if s.id in cohort.ids}
    assert {r["condition"] for r in rows} == conditions
    for cond in conditions:
        n = 2 * sum(1 for s in specs if s.id in cohort.ids and s.tags["condition"] == cond)
        sel = [r for r in rows if r["condition"] == cond and r["joint"] == "knee"]
        assert len(sel) == 101
        assert {r["n_trial_legs"] for r in sel} == {n}
        # the cohort mean is the mean of the trials' own curves (result.json of each)
        curves = [json.loads((trial_dir(out, s.id) / "result.json").read_text())["curves"]
                  for s in specs if s.id in cohort.ids and s.tags["condition"] == cond]
        mean = np.mean([c[leg]["knee"] for c in curves for leg in ("right", "left")], axis=0)
        np.testing.assert_allclose([r["mean_nm_per_kg"] for r in sel], mean, atol=1e-12)
    assert (out / "curves.png").stat().st_size > 10_000


def test_rerun_does_nothing_then_redoes_touched(first_run, cohort) -> None:
    out, specs, _ = first_run
    good = [s for s in specs if s.id in cohort.ids]
    stamps = {s.id: (trial_dir(out, s.id) / "result.json").stat().st_mtime_ns for s in good}
    again = run_batch(good, out, workers=2, mode="quiet")
    assert again.done == []
    assert sorted(again.skipped) == sorted(cohort.ids)
    assert stamps == {s.id: (trial_dir(out, s.id) / "result.json").stat().st_mtime_ns
                      for s in good}
    touched = good[5]
    meta = Path(touched.bag) / "metadata.yaml"
    os.utime(meta, ns=(time.time_ns(), time.time_ns()))
    third = run_batch(good, out, workers=2, mode="quiet")
    assert third.done == [touched.id]
    assert len(third.skipped) == len(good) - 1


def test_crashed_worker_fails_its_trial_only(cohort, tmp_path) -> None:
    """A worker killed (SIGKILL) in the middle of a trial: that trial is failed with the
    reason, the others finish; a rerun (one retry allowed) completes it.
    """
    raw_specs = load_manifest(str(cohort.manifest_copy(tmp_path / "m.yaml", cohort.ids[:3])))
    long = TrialSpec("long", str(cohort.root / "long"), str(cohort.config))
    specs = [long, *raw_specs]
    out = tmp_path / "out"
    killed: list[int] = []

    def killer() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            for pidfile in (out / "trials").glob(".tmp-long-*/worker.pid"):
                try:
                    pid = int(pidfile.read_text())
                except (OSError, ValueError):
                    continue
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            time.sleep(0.01)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    report = run_batch(specs, out, workers=2, mode="quiet", retries=0)
    th.join(5)
    assert killed, "the long trial never started"
    assert set(report.failed) == {"long"}
    assert "KilledWorker" in report.failed["long"]
    assert sorted(report.done) == sorted(s.id for s in raw_specs)
    assert not trial_dir(out, "long").exists()
    retry = run_batch(specs, out, workers=2, mode="quiet")
    assert retry.done == ["long"]
    assert not retry.failed


def test_ctrl_c_leaves_nothing_half_written(cohort, tmp_path) -> None:
    """SIGINT to the whole process group (a terminal's Ctrl-C) while trials run: exit 130,
    every trial folder complete; the rerun finishes the rest and redoes none of them.
    """
    manifest = cohort.manifest_copy(tmp_path / "m.yaml", cohort.ids[:6])
    out = tmp_path / "out"
    raw = manifest.read_text()
    longs = "".join(f"\n- {{id: long{k}, bag: {cohort.root / 'long'}}}" for k in range(3))
    manifest.write_text(raw.replace("trials:", "trials:" + longs, 1))  # 20 s trials first
    proc = subprocess.Popen(
        [str(EXO), "batch", str(manifest), "--out", str(out), "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    lines = []
    assert proc.stderr is not None
    for line in proc.stderr:
        lines.append(line)
        if line.startswith("[1/"):
            break
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, "".join(lines) + err
    assert "interrupted" in err
    assert "Traceback" not in err
    kept = sorted(p.name for p in (out / "trials").iterdir() if not p.name.startswith("."))
    for tid in kept:
        assert (trial_dir(out, tid) / "result.json").is_file()
    assert len(kept) < 9
    specs = load_manifest(str(manifest))
    rerun = run_batch(specs, out, workers=2, mode="quiet")
    assert sorted(rerun.skipped) == kept
    assert sorted(rerun.done + rerun.skipped) == sorted(s.id for s in specs)
    assert not [p for p in (out / "trials").iterdir() if p.name.startswith(".")]


def test_local_cluster_is_loopback_only() -> None:
    client, cluster = start_client(2, None, None, 1)
    try:
        info = client.scheduler_info()
        addrs = [info["address"], *info["workers"]]
        addrs += [w["nanny"] for w in info["workers"].values()]
        assert len(info["workers"]) == 2
        assert all(a.startswith("tcp://127.0.0.1:") for a in addrs), addrs
        me = psutil.Process()
        listening = [
            (p.pid, c.laddr) for p in [me, *me.children(recursive=True)]
            for c in p.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN
        ]
        assert len(listening) >= 5  # scheduler, its HTTP, 2 nannies, 2 workers
        assert all(addr.ip == "127.0.0.1" for _, addr in listening), listening
    finally:
        client.close()
        cluster.close()


def test_existing_scheduler(cohort, tmp_path) -> None:
    """``--scheduler``: a cluster started as the docs say (dask scheduler / dask worker)."""
    sched_file = tmp_path / "scheduler.json"
    sched = subprocess.Popen(
        [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(sched_file)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        worker = subprocess.Popen(
            [str(DASK), "worker", address, "--host", "127.0.0.1", "--nworkers", "1",
             "--nthreads", "1", "--no-dashboard"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        specs = load_manifest(str(cohort.manifest_copy(tmp_path / "m.yaml", cohort.ids[:2])))
        proc = subprocess.run(
            [str(EXO), "batch", str(tmp_path / "m.yaml"), "--out", str(tmp_path / "out"),
             "--scheduler", address, "--quiet"],
            capture_output=True, text=True, timeout=180, check=False,
        )
        assert proc.returncode == 0, proc.stderr
        assert "2 processed" in proc.stdout
        assert all((trial_dir(tmp_path / "out", s.id) / "result.json").exists() for s in specs)
    finally:
        for p in (worker, sched):
            if p is not None:
                p.terminate()
                p.wait(30)
