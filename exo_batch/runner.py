"""Running a batch on Dask: plan (skip what is up to date), submit one task per trial,
follow progress, isolate failures, and write the cohort tables.

By default a ``LocalCluster`` of worker processes on 127.0.0.1 (one thread each, dashboard
off unless asked for, on loopback); with ``scheduler`` an existing cluster is used. The
client and the workers must see the same paths (bags, configs and ``out``).
"""

from __future__ import annotations

import fcntl
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from exo_batch import table
from exo_batch.manifest import TrialSpec, fingerprint
from exo_batch.trial_job import read_result, record_failure, run_trial
from exo_core.errors import ExoError

LOOPBACK = "127.0.0.1"
LOCK = ".exo-batch.lock"


class BatchError(ExoError, RuntimeError):
    """The batch cannot start (the message says why)."""


@dataclass
class BatchReport:
    """What a batch run did."""

    done: list[str] = field(default_factory=list)  # processed in this run
    skipped: list[str] = field(default_factory=list)  # up to date from an earlier run
    failed: dict[str, str] = field(default_factory=dict)  # id -> one-line reason
    not_run: list[str] = field(default_factory=list)  # left when interrupted
    seconds: float = 0.0
    written: list[Path] = field(default_factory=list)

    def line(self) -> str:
        """One summary line."""
        text = (f"{len(self.done)} processed, {len(self.skipped)} up to date, "
                f"{len(self.failed)} failed")
        if self.not_run:
            text += f", {len(self.not_run)} not run (interrupted)"
        return f"{text} in {self.seconds:.1f} s"


def _exo_version() -> str:
    try:
        return version("exo")
    except PackageNotFoundError:
        return "unknown"


def clean_stale(out: Path) -> int:
    """Remove temporary folders and files left by an interrupted run; returns how many."""
    n = 0
    for sub in ("trials", "failed", "."):
        d = out / sub
        if not d.is_dir():
            continue
        for p in d.iterdir():
            if p.name.startswith((".tmp-", ".old-")):
                shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
                n += 1
    return n


def plan(specs: Sequence[TrialSpec], out: Path, write_bag: bool
         ) -> tuple[list[tuple[TrialSpec, str]], list[tuple[TrialSpec, dict[str, Any]]]]:
    """Split trials into those to run (with their fingerprint) and those up to date."""
    extra = f"exo {_exo_version()} bag={write_bag}"
    todo, fresh = [], []
    for spec in specs:
        fp = fingerprint(spec, extra)
        prev = read_result(out, spec.id)
        if prev is not None and prev.get("fingerprint") == fp:
            fresh.append((spec, prev))
        else:
            todo.append((spec, fp))
    return todo, fresh


def start_client(workers: int | None, scheduler: str | None, dashboard: int | None,
                 retries: int) -> tuple[Any, Any]:
    """A Dask client on ``scheduler``, or on a new loopback ``LocalCluster``."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise BatchError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from exc
    n = workers or max(1, os.cpu_count() or 1)
    # One task per worker thread at a time (no queue on the worker): a worker that dies
    # takes only the trial it was running with it.
    with dask.config.set({"distributed.scheduler.allowed-failures": retries,
                          "distributed.scheduler.worker-saturation": 1.0}):
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host=LOOPBACK,
            scheduler_port=0,
            dashboard_address=f"{LOOPBACK}:{dashboard}" if dashboard is not None else None,
            worker_dashboard_address=None, silence_logs=40,
            # with the dashboard off the scheduler still serves /health on HTTP: loopback,
            # any free port
            scheduler_kwargs=None if dashboard is not None else {
                "dashboard_address": f"{LOOPBACK}:0"},
            preload=["exo_batch.worker_setup"],
        )
    return Client(cluster), cluster


class _Progress:
    """A tqdm bar on a terminal, a line per trial otherwise; ``quiet``: failures only."""

    def __init__(self, total: int, initial: int, mode: str) -> None:
        self.total, self.count, self.mode = total, initial, mode
        self.failed = 0
        self.bar = None
        if mode == "bar" and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="trial", file=sys.stderr)
        elif mode == "bar":
            self.mode = "lines"

    def update(self, tid: str, outcome: dict[str, Any], running: int) -> None:
        self.count += 1
        failed = outcome["status"] != "done"
        self.failed += failed
        if self.bar is not None:
            self.bar.set_postfix(failed=self.failed, running=running, refresh=False)
            self.bar.update()
            if failed:
                self.bar.write(f"failed {tid}: {outcome['reason']}", file=sys.stderr)
            return
        if failed:
            print(f"[{self.count}/{self.total}] failed {tid}: {outcome['reason']}",
                  file=sys.stderr, flush=True)
        elif self.mode == "lines":
            print(f"[{self.count}/{self.total}] done {tid} ({outcome['seconds']:.1f} s; "
                  f"{running} running)", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _crash_reason(exc: BaseException | None) -> str:
    from distributed import KilledWorker

    if isinstance(exc, KilledWorker):
        return ("worker crashed while running this trial (KilledWorker: the worker process "
                "died or was killed)")
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def run_batch(specs: Sequence[TrialSpec], out: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, write_bag: bool = True, mode: str = "bar",
              dashboard: int | None = None, retries: int = 1) -> BatchReport:
    """Run every trial not up to date; write the tables; never stop at one bad trial."""
    start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with _exclusive(out):
        return _run_locked(specs, out, workers, scheduler, write_bag, mode, dashboard,
                           retries, start)


@contextmanager
def _exclusive(out: Path) -> Iterator[None]:
    """One batch at a time per output folder (the lock goes with the process)."""
    with (out / LOCK).open("a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BatchError(f"another exo batch is writing to {out}") from None
        yield


def _run_locked(specs: Sequence[TrialSpec], out: Path, workers: int | None,
                scheduler: str | None, write_bag: bool, mode: str, dashboard: int | None,
                retries: int, start: float) -> BatchReport:
    clean_stale(out)
    todo, fresh = plan(specs, out, write_bag)
    report = BatchReport(skipped=[s.id for s, _ in fresh])
    for spec, fp in [(s, fp) for s, fp in todo if not Path(s.bag).exists()]:
        report.failed[spec.id] = record_failure(out, spec, fp, f"no such bag: {spec.bag}")["reason"]
        todo.remove((spec, fp))
    results: dict[str, dict[str, Any]] = {s.id: r for s, r in fresh}
    progress = _Progress(len(specs), len(fresh), mode)
    try:
        if todo:
            _run(todo, out, write_bag, report, results, progress,
                 start_client(workers, scheduler, dashboard, retries))
    finally:
        progress.close()
        done = [(s, results[s.id]) for s in specs if s.id in results]
        failed = [{"id": s.id, "bag": s.bag, "config": s.config, "reason": report.failed[s.id]}
                  for s in specs if s.id in report.failed]
        report.written = table.write_tables(out, done, failed)
        report.seconds = time.perf_counter() - start
    return report


def _threads(client: Any) -> int:
    return max(1, sum(client.nthreads().values()))


@contextmanager
def _ctrl_c() -> Iterator[threading.Event]:
    """Ctrl-C sets an event the batch loop polls (the client's blocking calls must not eat
    the KeyboardInterrupt); the previous handler comes back after.
    """
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    old = signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, old)


def _run(todo: list[tuple[TrialSpec, str]], out: Path, write_bag: bool, report: BatchReport,
         results: dict[str, dict[str, Any]], progress: _Progress, client_cluster: tuple[Any, Any]
         ) -> None:
    from distributed import wait

    client, cluster = client_cluster
    by_key: dict[str, tuple[TrialSpec, str]] = {}
    futures: list[Any] = []
    queue = list(todo)
    in_flight: list[Any] = []

    def submit_up_to(window: int) -> None:
        # As many tasks in flight as worker threads, no more: a worker then holds only the
        # trial it runs, and one that dies takes no queued trial with it.
        while queue and len(in_flight) < window:
            spec, fp = queue.pop(0)
            key = f"exo-trial-{spec.id}-{fp[:12]}"
            by_key[key] = (spec, fp)
            fut = client.submit(run_trial, spec, str(out), fp, write_bag, key=key,
                                pure=False, retries=0)
            futures.append(fut)
            in_flight.append(fut)

    try:
        with _ctrl_c() as stop:
            submit_up_to(_threads(client))
            while in_flight:
                if stop.is_set():
                    raise KeyboardInterrupt
                try:
                    wait(in_flight, timeout=0.25, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    continue
                for fut in [f for f in in_flight if f.done()]:
                    in_flight.remove(fut)
                    _collect(fut, by_key[fut.key], out, report, results)
                    submit_up_to(_threads(client))
                    spec = by_key[fut.key][0]
                    outcome = results.get(spec.id) or {"status": "failed",
                                                        "reason": report.failed[spec.id]}
                    progress.update(spec.id, outcome, len(in_flight))
    except KeyboardInterrupt:
        report.not_run = [s.id for s, _ in todo
                          if s.id not in results and s.id not in report.failed]
        client.cancel(futures)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _collect(fut: Any, job: tuple[TrialSpec, str], out: Path, report: BatchReport,
             results: dict[str, dict[str, Any]]) -> None:
    """A finished task's outcome into the report (a dead worker's task: failed)."""
    spec, fp = job
    if fut.status == "finished":
        outcome = fut.result()
    else:
        outcome = record_failure(out, spec, fp, _crash_reason(fut.exception()))
    fut.release()
    if outcome["status"] == "done":
        report.done.append(spec.id)
        results[spec.id] = outcome
    else:
        report.failed[spec.id] = outcome["reason"]
