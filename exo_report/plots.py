"""The report's figures (Matplotlib, Agg): joint angle, torque and power over the gait cycle."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exo_core.names import JOINTS
from exo_report.cycles import POINTS, CycleStats, normalise, toe_off_percent
from exo_report.data import LEGS, SIDE, Events, JointSeries

COLOURS = {"right": "#c0392b", "left": "#2471a3"}
REFERENCE_COLOUR = "#222222"
JOINT_TITLES = {"hip": "Hip", "knee": "Knee", "ankle": "Ankle"}


@dataclass(frozen=True)
class Quantity:
    """One figure: what is plotted, its unit and what positive means."""

    key: str  # "angle", "torque", "power"
    title: str
    unit: str
    positive: dict[str, str]  # joint -> meaning of a positive value


QUANTITIES = (
    Quantity("angle", "Joint angle", "deg",
             {"hip": "flexion +", "knee": "flexion +", "ankle": "dorsiflexion +"}),
    Quantity("torque", "Joint torque", "N m",
             {"hip": "flexor +", "knee": "flexor +", "ankle": "dorsiflexor +"}),
    Quantity("power", "Joint power", "W",
             {"hip": "generation +", "knee": "generation +", "ankle": "generation +"}),
)


def values(s: JointSeries, quantity: str, mass: float | None = None) -> np.ndarray:
    """(T, 6) of ``quantity``: degrees, N m (N m/kg with ``mass``) or W (W/kg)."""
    if quantity == "angle":
        return np.degrees(s.q)
    x = s.tau if quantity == "torque" else s.power
    return x / mass if mass else x


def unit(q: Quantity, mass: float | None) -> str:
    """Axis unit, per kg when a mass is given (not for angles)."""
    return f"{q.unit}/kg" if mass and q.key != "angle" else q.unit


def cycle_stats(s: JointSeries, ev: Events, quantity: str, mass: float | None = None
                ) -> dict[tuple[str, str], CycleStats]:
    """(joint, leg) -> the quantity over that leg's cycles (heel strike to heel strike)."""
    x = values(s, quantity, mass)
    out = {}
    for leg in LEGS:
        strikes = ev.heel_strike.get(leg, np.zeros(0))
        for joint in JOINT_TITLES:
            col = JOINTS.index(f"{joint}_{SIDE[leg]}")
            out[(joint, leg)] = normalise(s.t, x[:, col], strikes)
    return out


def _pyplot() -> Any:
    import matplotlib as mpl

    mpl.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    _pyplot().close(fig)
    return path


def toe_offs(ev: Events) -> dict[str, float]:
    """Mean toe off per leg, % of the cycle (legs without one left out)."""
    out = {}
    for leg in LEGS:
        to = toe_off_percent(ev.heel_strike.get(leg, []), ev.toe_off.get(leg, []))
        if to.size:
            out[leg] = float(np.mean(to))
    return out


def _phase_bands(ax: Any, to: dict[str, float]) -> None:
    """Per leg a strip at the bottom: stance pale, swing dark, split at the mean toe off
    (right lowest); a dotted line at each toe off.
    """
    y0, y1 = ax.get_ylim()
    ax.set_ylim(y0 - 0.13 * (y1 - y0), y1)  # room for the strips under the curves
    for i, (leg, m) in enumerate(to.items()):
        lo, hi = 0.005 + 0.045 * i, 0.04 + 0.045 * i
        ax.axvspan(0.0, m, ymin=lo, ymax=hi, color=COLOURS[leg], alpha=0.18, lw=0)
        ax.axvspan(m, 100.0, ymin=lo, ymax=hi, color=COLOURS[leg], alpha=0.75, lw=0)
        ax.text(1.0, (lo + hi) / 2, leg[0].upper(), transform=ax.get_xaxis_transform(),
                fontsize=6.5, va="center", color="k")
        ax.axvline(m, color=COLOURS[leg], lw=0.9, ls=":", alpha=0.9)


def _phase_legend(fig: Any, ax: Any) -> None:
    """One legend for the figure, under the title: lines, then the strips' meaning."""
    from matplotlib.patches import Patch

    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(color="grey", alpha=0.25), Patch(color="grey", alpha=0.8)]
    labels += ["stance (bottom strips)", "swing (bottom strips)"]
    fig.legend(handles, labels, fontsize=8.5, loc="upper center", bbox_to_anchor=(0.5, 0.93),
               ncol=len(labels), frameon=False)


def plot_quantity(path: Path, q: Quantity, s: JointSeries, ev: Events,
                  ref: JointSeries | None = None, mass: float | None = None) -> Path:
    """Three panels (hip, knee, ankle): right and left mean +/- 1 SD over the cycle, the
    reference's mean as dashed lines, toe-off lines and stance/swing strips.
    """
    plt = _pyplot()
    pct = np.linspace(0.0, 100.0, POINTS)
    stats = cycle_stats(s, ev, q.key, mass)
    rstats = cycle_stats(ref, ev, q.key, mass) if ref is not None else {}
    to = toe_offs(ev)
    to_text = ("\ntoe off: " + ", ".join(f"{leg} {m:.0f} %" for leg, m in to.items())
               if to else "")
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.8))
    for ax, joint in zip(axes, JOINT_TITLES, strict=True):
        for leg in LEGS:
            cs = stats[(joint, leg)]
            if cs.n:
                ax.fill_between(pct, cs.mean - cs.sd, cs.mean + cs.sd, color=COLOURS[leg],
                                alpha=0.2, lw=0)
                ax.plot(pct, cs.mean, color=COLOURS[leg], lw=1.8,
                        label=f"{leg} (n={cs.n})")
            rc = rstats.get((joint, leg))
            if rc is not None and rc.n and np.isfinite(rc.mean).any():
                ax.plot(pct, rc.mean, color=COLOURS[leg], lw=1.2, ls="--",
                        label=f"{leg} reference")
        _phase_bands(ax, to)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlim(0, 100)
        ax.set_title(f"{JOINT_TITLES[joint]} ({q.positive[joint]})", fontsize=11)
        ax.set_xlabel("gait cycle (% from heel strike)" + to_text)
        ax.set_ylabel(f"{q.title.lower()} ({unit(q, mass)})")
        ax.grid(alpha=0.3)
    _phase_legend(fig, axes[0])
    fig.suptitle(f"{q.title} over the gait cycle: mean \u00b1 1 SD"
                 + (f"; dashed: {ref.label}" if ref is not None else ""), fontsize=11)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.9))
    return _save(fig, path)


def plot_timeline(path: Path, s: JointSeries, ev: Events, window: float = 12.0) -> Path:
    """Knee angles over the first ``window`` seconds with the heel strikes and toe offs used
    (the whole trial when shorter).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(13.5, 2.8))
    t0 = float(s.t[0])
    t1 = min(float(s.t[-1]), t0 + window)
    keep = s.t <= t1
    for leg in LEGS:
        col = JOINTS.index(f"knee_{SIDE[leg]}")
        ax.plot(s.t[keep], np.degrees(s.q[keep, col]), color=COLOURS[leg], lw=1.0,
                label=f"knee {leg}")
        for x in ev.heel_strike.get(leg, []):
            if t0 <= x <= t1:
                ax.axvline(x, color=COLOURS[leg], lw=0.8, alpha=0.7)
        for x in ev.toe_off.get(leg, []):
            if t0 <= x <= t1:
                ax.axvline(x, color=COLOURS[leg], lw=0.8, ls=":", alpha=0.7)
    ax.set_xlim(t0, t1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("knee angle (deg)")
    part = "" if t1 >= s.t[-1] else f", first {window:g} s of {s.t[-1] - t0:.0f} s"
    ax.set_title(f"Events used ({ev.source or 'none'}{part}): heel strike solid, toe off "
                 "dotted", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    return _save(fig, path)
