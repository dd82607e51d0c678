"""The cohort's outputs: one row per trial and leg (Parquet and CSV), the failures, and the
mean +/- SD torque curves over the gait cycle per condition (CSV, Parquet and a PNG).
"""

from __future__ import annotations

import csv
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from exo_batch.manifest import TrialSpec
from exo_batch.metrics import CURVE_POINTS, JOINT_KINDS

DATASET = "dataset"
CURVES = "curves"
FAILURES = "failures.csv"


def dataset_rows(done: Sequence[tuple[TrialSpec, dict[str, Any]]]) -> list[dict[str, Any]]:
    """Rows of the dataset table: id, tags, bag, config, then the per-leg figures."""
    tag_keys = sorted({k for spec, _ in done for k in spec.tags})
    rows = []
    for spec, result in done:
        for leg_row in result["rows"]:
            row: dict[str, Any] = {"trial": spec.id}
            row |= {k: spec.tags.get(k, "") for k in tag_keys}
            row |= {"bag": spec.bag, "config": spec.config}
            row |= {k: _cell(v) for k, v in leg_row.items()}
            rows.append(row)
    return rows


def _cell(v: Any) -> Any:
    return None if isinstance(v, float) and not np.isfinite(v) else v


def cohort_curves(done: Sequence[tuple[TrialSpec, dict[str, Any]]], by: str = "condition"
                  ) -> list[dict[str, Any]]:
    """Mean and SD over trial-legs of each trial's mean stride curve, per ``by`` tag value
    and joint kind (long form: one row per percent of the cycle).
    """
    groups: dict[tuple[str, str], list[list[float]]] = {}
    for spec, result in done:
        cond = spec.tags.get(by, "") or "all"
        for curves in result["curves"].values():
            for kind, c in curves.items():
                groups.setdefault((cond, kind), []).append(c)
    rows = []
    pct = np.linspace(0.0, 100.0, CURVE_POINTS)
    for (cond, kind), cs in sorted(groups.items()):
        a = np.array(cs)
        mean = a.mean(axis=0)
        sd = a.std(axis=0, ddof=1) if a.shape[0] > 1 else np.full(CURVE_POINTS, np.nan)
        rows += [
            {by: cond, "joint": kind, "cycle_pct": float(p), "mean_nm_per_kg": float(m),
             "sd_nm_per_kg": _cell(float(s)), "n_trial_legs": a.shape[0]}
            for p, m, s in zip(pct, mean, sd, strict=True)
        ]
    return rows


def _tmp(path: Path) -> Path:
    return path.with_name(f".tmp-{path.name}-{uuid.uuid4().hex}")


def _columns(rows: Sequence[dict[str, Any]], first: Sequence[str] = ()) -> list[str]:
    """``first``, then every other key of ``rows`` in first-seen order."""
    cols: dict[str, None] = dict.fromkeys(first)
    for r in rows:
        cols |= dict.fromkeys(r)
    return list(cols)


def write_csv(path: Path, rows: Sequence[dict[str, Any]],
              columns: Sequence[str] = ()) -> Path:
    """Rows to CSV (``columns``, then others in first-seen order), atomically."""
    cols = _columns(rows, columns)
    tmp = _tmp(path)
    with tmp.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)
    return path


def write_parquet(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """Rows to Parquet (pyarrow), atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = _columns(rows)
    table = pa.Table.from_pylist([{c: r.get(c) for c in cols} for r in rows])
    tmp = _tmp(path)
    pq.write_table(table, tmp)
    tmp.replace(path)
    return path


def plot_curves(path: Path, rows: Sequence[dict[str, Any]], by: str = "condition") -> Path:
    """Mean +/- SD torque over the gait cycle, one panel per joint, one colour per group."""
    import matplotlib as mpl

    mpl.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(JOINT_KINDS), figsize=(12, 3.6), sharex=True)
    groups = sorted({r[by] for r in rows})
    for ax, kind in zip(axes, JOINT_KINDS, strict=True):
        for i, g in enumerate(groups):
            sel = [r for r in rows if r[by] == g and r["joint"] == kind]
            if not sel:
                continue
            x = np.array([r["cycle_pct"] for r in sel])
            m = np.array([r["mean_nm_per_kg"] for r in sel])
            s = np.array([np.nan if r["sd_nm_per_kg"] is None else r["sd_nm_per_kg"]
                          for r in sel])
            colour = f"C{i}"
            ax.plot(x, m, color=colour, label=f"{g} (n={sel[0]['n_trial_legs']})")
            ax.fill_between(x, m - s, m + s, color=colour, alpha=0.2, linewidth=0)
        ax.axhline(0.0, color="0.6", linewidth=0.8)
        ax.set_title(f"{kind} moment")
        ax.set_xlabel("gait cycle (%), heel strike to heel strike")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("N m/kg (flexion / dorsiflexion +)")
    axes[-1].legend(fontsize=8, loc="best")
    fig.suptitle("cohort torque curves: mean +/- SD over trial-legs")
    fig.tight_layout()
    tmp = _tmp(path)
    fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    tmp.replace(path)
    return path


def write_tables(out: Path, done: Sequence[tuple[TrialSpec, dict[str, Any]]],
                 failed: Sequence[dict[str, Any]]) -> list[Path]:
    """Every cohort file under ``out``; returns the paths written."""
    written = []
    rows = dataset_rows(done)
    if rows:
        written += [write_parquet(out / f"{DATASET}.parquet", rows),
                    write_csv(out / f"{DATASET}.csv", rows)]
    written.append(write_csv(out / FAILURES, [
        {"trial": f["id"], "bag": f["bag"], "config": f["config"], "reason": f["reason"]}
        for f in failed
    ], columns=("trial", "bag", "config", "reason")))
    curves = cohort_curves(done)
    if curves:
        written += [write_csv(out / f"{CURVES}.csv", curves),
                    write_parquet(out / f"{CURVES}.parquet", curves),
                    plot_curves(out / f"{CURVES}.png", curves)]
    return written
