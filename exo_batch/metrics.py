"""Per-leg figures and gait-normalised torque curves of one processed trial."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from exo_core.names import COORDINATES
from exo_sensors import gait_events as ge

LEG_SUFFIX = {"right": "r", "left": "l"}
JOINT_KINDS = ("hip", "knee", "ankle")
CURVE_POINTS = 101  # 0, 1, ..., 100 % of the gait cycle
_SIZING_STATS = ("peak_power_w", "positive_work_per_cycle_j", "negative_work_per_cycle_j",
                 "peak_speed_rad_s")
_SIZING_SELECTION = ("motor", "ratio", "fits", "limiting_factor")


def heel_strikes(res: Any, leg: str) -> np.ndarray:
    """Heel-strike times of ``leg`` from the trial's phase source (plates, else kinematics)."""
    g = res.gait
    if g is None:
        return np.empty(0)
    return np.array(sorted(
        e.time for e in g.events
        if e.leg == leg and e.event == ge.HEEL_STRIKE and e.source == g.phase_source
    ))


def _toe_offs(res: Any, leg: str) -> np.ndarray:
    g = res.gait
    return np.array(sorted(
        e.time for e in g.events
        if e.leg == leg and e.event == ge.TOE_OFF and e.source == g.phase_source
    ))


def stance_fractions(hs: np.ndarray, to: np.ndarray) -> np.ndarray:
    """Stance share of each stride: the first toe off inside it, over the stride time."""
    out = []
    for a, b in itertools.pairwise(hs):
        inside = to[(to > a) & (to < b)]
        if inside.size:
            out.append((inside[0] - a) / (b - a))
    return np.array(out)


def cycle_curves(t: np.ndarray, y: np.ndarray, hs: np.ndarray) -> np.ndarray:
    """``y`` over each complete stride, resampled to ``CURVE_POINTS`` (strides x points);
    strides with a non-finite sample are left out.
    """
    pct = np.linspace(0.0, 1.0, CURVE_POINTS)
    ok = np.isfinite(y)
    rows = []
    for a, b in itertools.pairwise(hs):
        inside = (t >= a) & (t <= b)
        if inside.sum() < 3 or not ok[inside].all():
            continue
        rows.append(np.interp(a + pct * (b - a), t[inside], y[inside]))
    return np.array(rows).reshape(-1, CURVE_POINTS)


def _finite(x: np.ndarray) -> np.ndarray:
    return x[np.isfinite(x)]


def leg_rows(res: Any, mass: float, sizing: Any | None) -> list[dict[str, Any]]:
    """One row per leg: samples, torque peaks and RMS per joint, gait figures, sizing."""
    st = res.stats
    received = sum(st.received.values())
    used = sum(st.used.values())
    rejected = sum(st.n_rejected(topic) for topic in st.topics())
    t = np.array([e.t for e in res.estimates])
    warnings = [n for n in res.notes if n.startswith("warning:")]
    sizing_rows = _sizing_by_joint(sizing, mass)
    rows = []
    for leg, sfx in LEG_SUFFIX.items():
        hs = heel_strikes(res, leg)
        strides = np.diff(hs)
        stance: Any = stance_fractions(hs, _toe_offs(res, leg)) if res.gait is not None else []
        row: dict[str, Any] = {
            "leg": leg,
            "frames": res.frames,
            "duration_s": float(t[-1] - t[0]) if t.size > 1 else 0.0,
            "samples_received": received,
            "samples_used": used,
            "samples_rejected": rejected,
            "warnings": len(warnings),
            "warning_text": " | ".join(w.removeprefix("warning: ") for w in warnings),
            "gait_source": res.gait.phase_source if res.gait is not None else "",
            "gait_cycles": int(strides.size),
            "cadence_steps_min": float(res.gait.cadence) if res.gait is not None else np.nan,
            "stride_time_s": float(strides.mean()) if strides.size else np.nan,
            "stride_time_sd_s": float(strides.std(ddof=1)) if strides.size > 1 else np.nan,
            "stance_pct": float(100 * np.mean(stance)) if len(stance) else np.nan,
            "mass_kg": mass,
        }
        for kind in JOINT_KINDS:
            joint = f"{kind}_{sfx}"
            col = _finite(res.tau[:, COORDINATES.index(joint)])
            peak_pos = float(col.max()) if col.size else np.nan
            peak_neg = float(col.min()) if col.size else np.nan
            peak_abs = float(np.abs(col).max()) if col.size else np.nan
            rms = float(np.sqrt(np.mean(col**2))) if col.size else np.nan
            row |= {
                f"{kind}_peak_pos_nm": peak_pos,
                f"{kind}_peak_neg_nm": peak_neg,
                f"{kind}_peak_abs_nm": peak_abs,
                f"{kind}_peak_abs_nm_per_kg": peak_abs / mass,
                f"{kind}_rms_nm": rms,
                f"{kind}_rms_nm_per_kg": rms / mass,
            }
            for key, val in sizing_rows.get(joint, {}).items():
                row[f"{kind}_sizing_{key}"] = val
        rows.append(row)
    return rows


def _sizing_by_joint(sizing: Any | None, mass: float) -> dict[str, dict[str, Any]]:
    if sizing is None:
        return {}
    from exo_pipeline.sizing_outputs import selection_rows, stats_rows

    out: dict[str, dict[str, Any]] = {}
    for r in stats_rows(sizing, mass):
        out.setdefault(r["joint"], {}).update({k: r[k] for k in _SIZING_STATS})
    for r in selection_rows(sizing):
        out.setdefault(r["joint"], {}).update({k: r[k] for k in _SIZING_SELECTION})
    return out


def leg_curves(res: Any, mass: float) -> dict[str, dict[str, list[float]]]:
    """Per leg and joint kind: the mean torque curve over the trial's strides, N m/kg
    (``CURVE_POINTS`` values from heel strike to the next), for legs with a stride.
    """
    t = np.array([e.t for e in res.estimates])
    out: dict[str, dict[str, list[float]]] = {}
    for leg, sfx in LEG_SUFFIX.items():
        hs = heel_strikes(res, leg)
        curves = {}
        for kind in JOINT_KINDS:
            y = res.tau[:, COORDINATES.index(f"{kind}_{sfx}")] / mass
            c = cycle_curves(t, y, hs)
            if c.shape[0]:
                curves[kind] = c.mean(axis=0).tolist()
        if curves:
            out[leg] = curves
    return out
