"""One trial of a batch, as run on a Dask worker: process, then publish atomically.

A trial's outputs are built in ``trials/.tmp-<id>-<random>/`` and renamed to
``trials/<id>/`` only when complete, so an interrupted run never leaves a folder a rerun
would take for done. ``result.json`` in that folder is written last inside the temporary
folder and carries the inputs' fingerprint.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import traceback
import uuid
from dataclasses import asdict
from pathlib import Path
from typing import Any

from exo_batch.manifest import TrialSpec
from exo_core.errors import ExoError

RESULT = "result.json"
EXPECTED_ERRORS = (ExoError, OSError)  # bad bag, bad config, missing files; others are bugs


def trial_dir(out: str | Path, tid: str) -> Path:
    """The folder of a completed trial."""
    return Path(out) / "trials" / tid


def failure_path(out: str | Path, tid: str) -> Path:
    """The record of a failed trial."""
    return Path(out) / "failed" / f"{tid}.json"


def read_result(out: str | Path, tid: str) -> dict[str, Any] | None:
    """A completed trial's ``result.json``, or None."""
    try:
        return json.loads((trial_dir(out, tid) / RESULT).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write JSON to a temporary name in the same folder, then rename it into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".tmp-{path.name}-{uuid.uuid4().hex}")
    tmp.write_text(json.dumps(data, indent=1, default=_jsonable), encoding="utf-8")
    tmp.replace(path)


def _jsonable(x: object) -> object:
    try:
        return float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return str(x)


def remove_output(out: str | Path, tid: str) -> None:
    """Take a trial's completed folder away (renamed first, so it vanishes at once)."""
    final = trial_dir(out, tid)
    if final.exists():
        gone = final.with_name(f".old-{tid}-{uuid.uuid4().hex}")
        final.rename(gone)
        shutil.rmtree(gone, ignore_errors=True)


def record_failure(out: str | Path, spec: TrialSpec, fp: str, reason: str,
                   detail: str = "") -> dict[str, Any]:
    """Mark a trial failed: its reason on record, any older output of it removed."""
    remove_output(out, spec.id)
    rec = {"id": spec.id, "status": "failed", "reason": reason, "fingerprint": fp,
           "bag": spec.bag, "config": spec.config, "detail": detail}
    write_json_atomic(failure_path(out, spec.id), rec)
    return rec


def run_trial(spec: TrialSpec, out: str, fp: str, write_bag: bool = True) -> dict[str, Any]:
    """Process one trial and publish its folder; a failure is returned, not raised."""
    start = time.perf_counter()
    try:
        result = _process(spec, Path(out), fp, write_bag, start)
    except EXPECTED_ERRORS as exc:
        return record_failure(out, spec, fp, _one_line(exc), traceback.format_exc())
    except Exception as exc:
        return record_failure(out, spec, fp, f"internal error: {_one_line(exc)}",
                              traceback.format_exc())
    failure_path(out, spec.id).unlink(missing_ok=True)
    return result


def _rss_mb() -> float:
    import psutil  # a dependency of distributed

    return psutil.Process().memory_info().rss / 2**20


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return f"{type(exc).__name__}: {text}"


def _process(spec: TrialSpec, out: Path, fp: str, write_bag: bool, start: float
             ) -> dict[str, Any]:
    from exo_batch.metrics import leg_curves, leg_rows
    from exo_io.bagio import BagError
    from exo_io.config import load_config
    from exo_pipeline.offline import process_bag, summary
    from exo_pipeline.sizing_outputs import DEFAULT_ACTUATORS, sizing_from_result
    from exo_sizing.catalogue import SizingError, load_actuators

    if not Path(spec.bag).exists():
        raise BagError(f"{spec.bag}: no such bag")
    cfg = load_config(spec.config, spec.subject)
    trials = out / "trials"
    trials.mkdir(parents=True, exist_ok=True)
    tmp = trials / f".tmp-{spec.id}-{uuid.uuid4().hex}"
    tmp.mkdir()
    (tmp / "worker.pid").write_text(f"{os.getpid()}\n", encoding="utf-8")  # who is on it
    try:
        res = process_bag(spec.bag, cfg, tmp / "out" if write_bag else None,
                          show_progress=False)
        sizing = res.sizing
        if sizing is None and not write_bag:
            try:
                sizing = sizing_from_result(res, load_actuators(DEFAULT_ACTUATORS))
            except SizingError as exc:
                res.notes.append(f"actuator sizing skipped: {exc}")
        mass = cfg.subject.mass
        (tmp / "summary.txt").write_text(summary(res, mass) + "\n", encoding="utf-8")
        result = {
            "id": spec.id,
            "status": "done",
            "fingerprint": fp,
            "spec": asdict(spec),
            "seconds": time.perf_counter() - start,
            "worker_pid": os.getpid(),
            "worker_rss_mb": _rss_mb(),
            "finished_unix": time.time(),
            "rows": leg_rows(res, mass, sizing),
            "curves": leg_curves(res, mass),
            "notes": list(res.notes),
        }
        write_json_atomic(tmp / RESULT, result)
        remove_output(out, spec.id)
        tmp.rename(trial_dir(out, spec.id))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return result
