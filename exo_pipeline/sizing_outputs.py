"""Actuator sizing output: text table, Markdown/CSV report, PNG plots, ActuatorSizing message."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from exo_core import resources
from exo_core.names import COORDINATES, FOOT_OF_LEG, JOINTS
from exo_io.bagio import BagWriter, set_floats
from exo_msgs_py import topics
from exo_sizing.catalogue import RPM, SizingError, SizingSettings, load_actuators
from exo_sizing.selection import (
    Candidate,
    JointSizing,
    SizingResult,
    leg_of,
    motor_demand,
    size_actuators,
)
from exo_sizing.statistics import cycle_curves, heel_strikes_from_force

SIZING_MSG = topics.SIZING_MSG
DEFAULT_ACTUATORS = resources.config_file("actuators.yaml")
FEET = FOOT_OF_LEG


def heel_strikes(t: np.ndarray, fz: dict[str, np.ndarray], threshold: float
                 ) -> tuple[dict[str, np.ndarray], str]:
    """Heel strikes per leg from vertical foot forces (N) at times ``t``, and how they were
    found: ``exo_sensors.gait_events``' plate detector when that module is there, else a
    plain upward crossing of ``threshold``.
    """
    try:
        from exo_sensors.gait_events import (
            HEEL_STRIKE,
            detect_plate_events,
            refine_plate_events,
        )
    except ImportError:
        ev = {leg: heel_strikes_from_force(t, f, threshold) for leg, f in fz.items()}
        return ev, f"foot Fz rising through {threshold:g} N"
    ev = {}
    for leg, f in fz.items():
        f0 = np.nan_to_num(f)
        found = detect_plate_events(t, f0, leg, on=threshold, off=threshold / 2)
        found = refine_plate_events(t, f0, found)
        ev[leg] = np.array([e.time for e in found if e.event == HEEL_STRIKE])
    return ev, (f"exo_sensors.gait_events plate detector, on at {threshold:g} N, refined "
                "back to the force noise floor")


def sizing_inputs(res: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, tau, qd, qdd) of the actuated joints (``JOINTS`` order) from an offline Result."""
    idx = [COORDINATES.index(j) for j in JOINTS]
    t = np.array([e.t for e in res.estimates])
    qd = np.array([e.qd for e in res.estimates]).reshape(-1, len(COORDINATES))[:, idx]
    qdd = np.array([e.qdd for e in res.estimates]).reshape(-1, len(COORDINATES))[:, idx]
    return t, np.asarray(res.tau)[:, idx], qd, qdd


def result_events(res: Any, settings: SizingSettings) -> tuple[dict[str, np.ndarray] | None,
                                                                str]:
    """Heel strikes per leg from an offline Result's per-frame ground loads (None when no
    foot is ever loaded above the threshold), and how they were found.
    """
    t = np.array([e.t for e in res.estimates])
    loads = getattr(res, "loads", None) or []
    if len(loads) != t.size:
        return None, ""
    fz = {leg: np.array([ld[foot].force[2] if foot in ld else 0.0 for ld in loads])
          for leg, foot in FEET.items()}
    if not any(np.any(f > settings.strike_threshold) for f in fz.values()):
        return None, ""
    return heel_strikes(t, fz, settings.strike_threshold)


def _relabel(r: SizingResult, how: str) -> SizingResult:
    if how and "heel strikes" in r.segmentation:
        from dataclasses import replace

        return replace(r, segmentation=f"{r.segmentation} ({how})")
    return r


def sizing_from_result(res: Any, settings: SizingSettings) -> SizingResult:
    """Size the actuators from an offline ``Result``; cycles from heel strikes in its ground
    loads, else ``settings.window``, else the whole recording.
    """
    t, tau, qd, qdd = sizing_inputs(res)
    events, how = result_events(res, settings)
    return _relabel(size_actuators(t, tau, qd, qdd, JOINTS, settings, events), how)


def write_result_sizing(w: BagWriter, res: Any, settings: SizingSettings | None = None
                        ) -> SizingResult | None:
    """``/exo/actuator_sizing`` for an offline Result (catalogue ``config/actuators.yaml`` by
    default), with a line in ``res.notes``; returns the final sizing, None when there is
    nothing to size.

    The streaming sizing stage (:class:`exo_pipeline.live_steps.SizingStep`, every frame
    kept) writes a message after each completed right stride, as the live node publishes
    them; the hindsight pass (:func:`sizing_from_result`: heel strikes refined over the whole
    record) writes the final message at the last sample.
    """
    from exo_pipeline.live_steps import replay_sizing

    try:
        settings = settings or load_actuators(DEFAULT_ACTUATORS)
        stream = replay_sizing(res, settings, history=np.inf, final=False)
        final = sizing_from_result(res, settings)
    except SizingError as exc:
        res.notes.append(f"actuator sizing skipped: {exc}")
        return None
    for end, sz in stream:  # every stride end is a time (final=False)
        w.write(topics.ACTUATOR_SIZING, SIZING_MSG, float(end or 0.0),
                fill_message(w.new(SIZING_MSG), sz))
    w.write(topics.ACTUATOR_SIZING, SIZING_MSG, float(res.estimates[-1].t),
            fill_message(w.new(SIZING_MSG), final))
    fits = sum(js.selection.chosen is not None for js in final.joints)
    res.notes.append(
        f"actuator sizing: {final.cycles} cycles ({final.segmentation}); a motor fits "
        f"{fits}/{len(final.joints)} joints; {topics.ACTUATOR_SIZING} written (`exo size` "
        "prints the table)"
    )
    return final


def _shown(js: JointSizing) -> Candidate | None:
    return js.selection.chosen or js.selection.closest


def stats_rows(res: SizingResult, mass: float | None = None) -> list[dict[str, Any]]:
    """One dict per joint: statistics (whole recording, per-cycle mean and SD)."""
    rows = []
    for js in res.joints:
        w, m, s = js.whole, js.cycle_mean, js.cycle_sd
        rows.append({
            "joint": js.joint,
            "cycles": len(js.cycles),
            "peak_torque_nm": w.peak_torque,
            "peak_torque_nm_per_kg": w.peak_torque / mass if mass else float("nan"),
            "cycle_peak_torque_mean": m.peak_torque,
            "cycle_peak_torque_sd": s.peak_torque,
            "rms_torque_nm": w.rms_torque,
            "p95_torque_nm": w.p95_torque,
            "p99_torque_nm": w.p99_torque,
            "peak_speed_rad_s": w.peak_speed,
            "p95_speed_rad_s": w.p95_speed,
            "p99_speed_rad_s": w.p99_speed,
            "peak_power_w": w.peak_power,
            "peak_positive_power_w": w.peak_positive_power,
            "peak_negative_power_w": w.peak_negative_power,
            "mean_positive_power_w": w.mean_positive_power,
            "mean_negative_power_w": w.mean_negative_power,
            "positive_work_per_cycle_j": m.positive_work,
            "positive_work_per_cycle_sd_j": s.positive_work,
            "negative_work_per_cycle_j": m.negative_work,
            "negative_work_per_cycle_sd_j": s.negative_work,
        })
    return rows


def selection_rows(res: SizingResult) -> list[dict[str, Any]]:
    """One dict per joint: the chosen (or closest) motor, ratio, requirements and margins."""
    rows = []
    for js in res.joints:
        sel, c = js.selection, _shown(js)
        row: dict[str, Any] = {
            "joint": js.joint,
            "fits": sel.chosen is not None,
            "motor": c.motor.name if c else "",
            "ratio": c.ratio if c else float("nan"),
            "motor_mass_kg": c.motor.mass if c else float("nan"),
            "required_continuous_torque_nm": c.required_continuous_torque if c else 0.0,
            "required_peak_torque_nm": c.required_peak_torque if c else 0.0,
            "required_motor_speed_rpm": c.required_motor_speed / RPM if c else 0.0,
            "limiting_factor": sel.limiting_factor,
        }
        for k in ("continuous_torque", "peak_torque", "speed", "envelope"):
            row[f"margin_{k}"] = c.margins[k] if c else float("inf")
        rows.append(row)
    return rows


def table(res: SizingResult, mass: float | None = None) -> str:
    """Plain-text sizing table (statistics, then selection) for a terminal."""
    st = res.settings
    lines = [
        f"actuator sizing: {res.cycles} cycles ({res.segmentation}); safety factor "
        f"{st.safety_factor:g}, speed factor {st.speed_factor:g}, efficiency {st.efficiency:g}",
        "",
        f"{'joint':<8}{'peak':>7}{'/kg':>6}{'rms':>7}{'p99':>7}{'speed':>7}{'P peak':>8}"
        f"{'P+ mean':>8}{'P- mean':>8}{'W+/cycle':>14}{'W-/cycle':>14}",
    ]
    lines.extend(
        f"{r['joint']:<8}{r['peak_torque_nm']:>7.1f}{r['peak_torque_nm_per_kg']:>6.2f}"
        f"{r['rms_torque_nm']:>7.1f}{r['p99_torque_nm']:>7.1f}{r['peak_speed_rad_s']:>7.2f}"
        f"{r['peak_power_w']:>8.0f}{r['mean_positive_power_w']:>8.1f}"
        f"{r['mean_negative_power_w']:>8.1f}"
        f"{r['positive_work_per_cycle_j']:>8.1f}±{r['positive_work_per_cycle_sd_j']:<5.1f}"
        f"{r['negative_work_per_cycle_j']:>8.1f}±{r['negative_work_per_cycle_sd_j']:<5.1f}"
        for r in stats_rows(res, mass)
    )
    lines += [
        "torque N m (N m/kg), speed rad/s, power W, work J per cycle (mean ± SD)",
        "",
        f"{'joint':<8}{'fits':<5}{'motor (closest when NO)':<42}{'ratio':>6}"
        f"{'T rms':>7}{'T pk':>7}{'rpm':>7}"
        f"{'m cont':>7}{'m pk':>6}{'m spd':>6}{'m env':>6}  limit",
    ]
    for r in selection_rows(res):
        fits = "yes" if r["fits"] else "NO" if r["motor"] else "-"
        name = r["motor"] or "none needed"
        lines.append(
            f"{r['joint']:<8}{fits:<5}{name[:41]:<42}{r['ratio']:>6.0f}"
            f"{r['required_continuous_torque_nm']:>7.2f}{r['required_peak_torque_nm']:>7.2f}"
            f"{r['required_motor_speed_rpm']:>7.0f}{r['margin_continuous_torque']:>7.2f}"
            f"{r['margin_peak_torque']:>6.2f}{r['margin_speed']:>6.2f}{r['margin_envelope']:>6.2f}"
            f"  {r['limiting_factor']}"
        )
    lines.append(
        "motor-side torques N m (rms, peak) and speed rpm after ratio, efficiency, safety and "
        "speed factors and rotor inertia; margins available/required (< 1 fails)"
    )
    return "\n".join(lines)


def _md_table(rows: list[dict[str, Any]]) -> list[str]:
    keys = list(rows[0])

    def fmt(v: Any) -> str:
        return f"{v:.3g}" if isinstance(v, float) else str(v)

    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    out += ["| " + " | ".join(fmt(r[k]) for k in keys) + " |" for r in rows]
    return out


def write_report(directory: str | Path, res: SizingResult, mass: float | None = None,
                 title: str = "Actuator sizing", notes: list[str] | None = None) -> list[Path]:
    """``sizing.md``, ``sizing_stats.csv`` and ``sizing_selection.csv`` in ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    stats, sel = stats_rows(res, mass), selection_rows(res)
    paths = []
    for name, rows in (("sizing_stats.csv", stats), ("sizing_selection.csv", sel)):
        p = d / name
        with p.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        paths.append(p)
    st = res.settings
    md = [
        f"# {title}", "",
        f"- cycles: {res.cycles}; segmentation: {res.segmentation}",
        f"- safety factor {st.safety_factor:g}, speed factor {st.speed_factor:g}, "
        f"transmission efficiency {st.efficiency:g}, catalogue {st.source}",
        *(f"- {n}" for n in notes or []),
        "", "## Statistics", "", *_md_table(stats),
        "", "## Motor and gear", "", *_md_table(sel), "",
        "Margins are available / required (below 1 fails); `limiting_factor` is the smallest "
        "(the failing limit when nothing fits; then the closest pair is shown).", "",
        "## Motor data sources", "",
        *(f"- **{m.name}**: {m.source}" for m in st.motors), "",
        "```", table(res, mass), "```", "",
    ]
    p = d / "sizing.md"
    p.write_text("\n".join(md))
    return [p, *paths]


def _grid(n: int) -> tuple[Any, Any]:
    import matplotlib as mpl

    mpl.use("Agg")
    import matplotlib.pyplot as plt

    cols = 3 if n > 3 else n
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    return fig, axes.ravel()


def _save(fig: Any, path: str | Path) -> Path:
    """Lay out, write (creating the folder) and close a figure."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def plot_operating_points(res: SizingResult, path: str | Path) -> Path:
    """Motor torque vs motor speed of every sample per joint with the chosen (or closest)
    motor's continuous and peak envelopes.
    """
    fig, axes = _grid(len(res.joints))
    for i, (js, ax) in enumerate(zip(res.joints, axes, strict=False)):
        c = _shown(js)
        if c is None:
            ax.set_title(f"{js.joint}: no actuator needed")
            continue
        tau_m, w_m = motor_demand(res.tau[:, i], res.qd[:, i], res.qdd[:, i], c.motor, c.ratio,
                                  c.efficiency, res.settings)
        ax.plot(np.abs(w_m) / RPM, np.abs(tau_m), ".", ms=2, alpha=0.5, label="operating points")
        w = np.linspace(0.0, c.motor.no_load_speed, 200)
        ax.plot(w / RPM, c.motor.peak_envelope(w), "r-", label="peak envelope")
        ax.plot(w / RPM, c.motor.continuous_envelope(w), "g--", label="continuous envelope")
        ax.axhline(c.required_continuous_torque, color="k", lw=0.8, ls=":", label="rms demand")
        fits = "" if js.selection.chosen else " (does NOT fit)"
        ax.set_title(f"{js.joint}: {c.motor.name[:26]} x{c.ratio:g}{fits}", fontsize=8)
        ax.set_xlabel("|motor speed| (rpm)")
        ax.set_ylabel("|motor torque| (N m)")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=6)
    return _save(fig, path)


def plot_cycles(res: SizingResult, path: str | Path, n: int = 101) -> Path:
    """Joint torque vs gait-cycle % per joint: mean with a ±1 SD band across cycles."""
    fig, axes = _grid(len(res.joints))
    pct = np.linspace(0.0, 100.0, n)
    for i, (js, ax) in enumerate(zip(res.joints, axes, strict=False)):
        curves = cycle_curves(res.t, res.tau[:, i], js.cycles, n)
        if curves.shape[0] == 0:
            continue
        mean = curves.mean(axis=0)
        sd = curves.std(axis=0, ddof=1) if curves.shape[0] > 1 else np.zeros(n)
        ax.fill_between(pct, mean - sd, mean + sd, alpha=0.3, label="±1 SD")
        ax.plot(pct, mean, lw=1.5, label="mean")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_title(f"{js.joint} ({len(js.cycles)} cycles, {leg_of(js.joint)} leg)", fontsize=9)
        ax.set_xlabel("cycle (%)")
        ax.set_ylabel("torque (N m), flexion +")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    fig.suptitle(res.segmentation, fontsize=8)
    return _save(fig, path)


def write_plots(directory: str | Path, res: SizingResult) -> list[Path]:
    """``sizing_torque_speed.png`` and ``sizing_cycles.png`` in ``directory``."""
    d = Path(directory)
    return [plot_operating_points(res, d / "sizing_torque_speed.png"),
            plot_cycles(res, d / "sizing_cycles.png")]


def fill_message(msg: Any, res: SizingResult) -> Any:
    """Fill a rosbags ``exo_msgs/msg/ActuatorSizing`` from a sizing result; returns ``msg``.

    ``torque_margin`` is the smaller of the continuous and peak torque margins, and
    ``speed_margin`` the smaller of the speed and torque-speed envelope margins.
    """
    msg.cycles = int(res.cycles)
    msg.safety_factor = float(res.settings.safety_factor)
    msg.joint = [js.joint for js in res.joints]
    shown = [_shown(js) for js in res.joints]
    msg.motor = [js.selection.chosen.motor.name if js.selection.chosen else ""
                 for js in res.joints]
    msg.limiting_factor = [js.selection.limiting_factor for js in res.joints]

    def col(f: Any) -> np.ndarray:
        return np.array([f(js, c) for js, c in zip(res.joints, shown, strict=True)], dtype=float)

    inf = float("inf")
    return set_floats(
        msg,
        peak_torque=col(lambda js, c: js.whole.peak_torque),
        rms_torque=col(lambda js, c: js.whole.rms_torque),
        peak_speed=col(lambda js, c: js.whole.peak_speed),
        peak_power=col(lambda js, c: js.whole.peak_power),
        positive_work_per_cycle=col(lambda js, c: js.positive_work_per_cycle),
        negative_work_per_cycle=col(lambda js, c: js.negative_work_per_cycle),
        required_continuous_torque=col(lambda js, c: c.required_continuous_torque if c else 0.0),
        required_peak_torque=col(lambda js, c: c.required_peak_torque if c else 0.0),
        required_motor_speed=col(lambda js, c: c.required_motor_speed if c else 0.0),
        gear_ratio=col(lambda js, c: c.ratio if c else 0.0),
        torque_margin=col(lambda js, c: min(c.margins["continuous_torque"],
                                            c.margins["peak_torque"]) if c else inf),
        speed_margin=col(lambda js, c: min(c.margins["speed"], c.margins["envelope"])
                         if c else inf),
    )
