"""``exo report OUT_BAG --out DIR``: PNG figures of a processed trial and ``report.html``.

The page: the trial in numbers (frames, duration, cycles per leg, stride time, which gait
events cut the cycles), joint angle, torque and power over the gait cycle (mean +/- 1 SD,
right and left, the reference dashed when there is one, stance/swing strips), the reference
error per joint, the actuator-sizing torque-speed plot with the chosen motors' envelopes and
its table, the events timeline, and the input accounting (samples received, used and
rejected per input topic, with the run's notes).
"""

from __future__ import annotations

import argparse
import html
from pathlib import Path

import numpy as np

from exo_core.names import JOINTS
from exo_report import plots
from exo_report.accounting import Accounting, read_accounting
from exo_report.cycles import cycles_of
from exo_report.data import LEGS, Events, JointSeries, ReportError, read_events, read_joint_series
from exo_report.data import read_reference as _read_reference

PAGE = "report.html"
CSS = """body{font-family:system-ui,sans-serif;max-width:1400px;margin:1.5em auto;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.5em}td,th{border:1px solid #ccc;padding:3px 8px;
text-align:right}th{background:#f2f2f2}td:first-child,th:first-child{text-align:left}
img{max-width:100%;border:1px solid #ddd;margin:.3em 0}figcaption{font-size:.9em;color:#555}
.warn{color:#a04000}pre{background:#f7f7f7;padding:.6em;overflow-x:auto;font-size:.85em}"""


def _table(head: list[str], rows: list[list[object]]) -> str:
    th = "".join(f"<th>{html.escape(str(h))}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _figure(name: str, caption: str) -> str:
    return (f'<figure><img src="{html.escape(name)}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def reference_rms(s: JointSeries, ref: JointSeries) -> dict[str, tuple[float, float, int]]:
    """Per joint: RMS torque error (N m) and angle error (deg) over the frames both cover
    (the reference interpolated to the output's stamps), and the number of frames used.
    """
    lo, hi = max(s.t[0], ref.t[0]), min(s.t[-1], ref.t[-1])
    keep = (s.t >= lo) & (s.t <= hi)
    out = {}
    for i, j in enumerate(JOINTS):
        rt = np.interp(s.t[keep], ref.t, ref.tau[:, i])
        rq = np.interp(s.t[keep], ref.t, ref.q[:, i])
        dt = s.tau[keep, i] - rt
        dq = np.degrees(s.q[keep, i] - rq)
        ok = np.isfinite(dt)
        okq = np.isfinite(dq)
        out[j] = (float(np.sqrt(np.mean(dt[ok] ** 2))) if ok.any() else np.nan,
                  float(np.sqrt(np.mean(dq[okq] ** 2))) if okq.any() else np.nan, int(ok.sum()))
    return out


def _sizing(bag: Path, out: Path, actuators: str | None, mass: float | None
            ) -> tuple[list[Path], str, list[str]]:
    from exo_sizing.actuator_sizing import SizingError, load_actuators

    from exo_cli.size_cmd import size_bag
    from exo_pipeline.sizing_outputs import DEFAULT_ACTUATORS, plot_operating_points, table

    try:
        settings = load_actuators(actuators or DEFAULT_ACTUATORS)
        res, notes = size_bag(bag, "", settings)
    except (SizingError, ValueError) as exc:
        return [], "", [f"actuator sizing not possible: {exc}"]
    return ([plot_operating_points(res, out / "torque_speed.png")], table(res, mass),
            list(notes))


def _accounting_html(acc: Accounting | None) -> str:
    if acc is None:
        return "<p class=warn>The bag holds no input accounting (/diagnostics).</p>"
    rows = [[t, c.received, c.used, c.rejected,
             "; ".join(f"{r}: {n}" for r, n in c.reasons.items())]
            for t, c in sorted(acc.topics.items())]
    notes = "".join(f"<li>{html.escape(n)}</li>" for n in acc.notes)
    return (_table(["input topic", "received", "used", "rejected", "reasons"], rows)
            + (f"<ul>{notes}</ul>" if notes else ""))


def _summary(s: JointSeries, ev: Events) -> list[list[object]]:
    rows: list[list[object]] = [["frames", s.t.size],
                                ["duration (s)", f"{s.t[-1] - s.t[0]:.2f}" if s.t.size else "-"]]
    for leg in LEGS:
        cyc = cycles_of(ev.heel_strike.get(leg, []))
        d = [b - a for a, b in cyc]
        rows.append([f"{leg} cycles (heel strike to heel strike)", len(cyc)])
        rows.append([f"{leg} stride time (s), mean \u00b1 SD",
                     f"{np.mean(d):.3f} \u00b1 {np.std(d):.3f}" if d else "-"])
    rows.append(["gait events from", (ev.source or "none")
                 + (f" (also in the bag, not used: {', '.join(ev.others)})" if ev.others else "")])
    return rows


def write_report(bag: str | Path, out: str | Path, reference: list[str] | None = None,
                 mass: float | None = None, actuators: str | None = None) -> list[Path]:
    """Write the figures and ``report.html`` of an output bag into ``out``; the paths."""
    from exo_msgs_py import topics

    bag, out = Path(bag), Path(out)
    s = read_joint_series(bag, topics.JOINT_TORQUES, topics.JOINT_STATES, "exo")
    if s is None or not s.t.size:
        raise ReportError(f"{bag}: no {topics.JOINT_TORQUES} (is it an `exo process` output "
                          "bag?)")
    ev = read_events(bag)
    if not any(len(cycles_of(ev.heel_strike.get(leg, []))) for leg in LEGS):
        raise ReportError(f"{bag}: no complete gait cycle in {topics.GAIT_EVENTS} (two heel "
                          "strikes of one leg): nothing to normalise")
    ref = _read_reference(bag, reference or [])
    out.mkdir(parents=True, exist_ok=True)
    figs: list[tuple[Path, str]] = []
    for q in plots.QUANTITIES:
        p = plots.plot_quantity(out / f"{q.key}.png", q, s, ev, ref, mass)
        figs.append((p, f"{q.title} over the gait cycle ({plots.unit(q, mass)})"))
    sizing_paths, sizing_table, sizing_notes = _sizing(bag, out, actuators, mass)
    figs += [(p, "Actuator sizing: motor torque against motor speed of every sample, with the "
              "chosen (or closest) motor's peak and continuous envelopes") for p in sizing_paths]
    figs.append((plots.plot_timeline(out / "events.png", s, ev),
                 "Knee angles over the trial with the gait events that cut the cycles"))
    parts = [f"<h1>exo report: {html.escape(bag.name)}</h1>",
             "<h2>Trial</h2>", _table(["", ""], _summary(s, ev))]
    if ref is not None:
        rms = reference_rms(s, ref)
        parts += [f"<h2>Against the reference: {html.escape(ref.label)}</h2>",
                  _table(["joint", "torque RMS (N m)", "angle RMS (deg)", "frames"],
                         [[j, f"{a:.2f}", f"{b:.2f}", n] for j, (a, b, n) in rms.items()])]
    parts.append("<h2>Over the gait cycle</h2><p>Mean \u00b1 1 SD across cycles, 101 points "
                 "from heel strike (0 %) to the next heel strike of the same leg (100 %). "
                 "The strips at the bottom of each panel show stance (pale) and swing (dark) "
                 "per leg, split at the mean toe off.</p>")
    for p, cap in figs[:3]:
        parts.append(_figure(p.name, cap))
    parts.append("<h2>Actuator sizing</h2>")
    for p, cap in figs[3:3 + len(sizing_paths)]:
        parts.append(_figure(p.name, cap))
    if sizing_table:
        parts.append(f"<pre>{html.escape(sizing_table)}</pre>")
    parts += [f"<p>{html.escape(n)}</p>" for n in sizing_notes]
    parts.append("<h2>Gait events</h2>")
    parts.append(_figure(figs[-1][0].name, figs[-1][1]))
    parts += ["<h2>Input accounting</h2>", _accounting_html(read_accounting(bag))]
    page = out / PAGE
    page.write_text("<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>exo report: "
                    f"{html.escape(bag.name)}</title><style>{CSS}</style></head><body>\n"
                    + "\n".join(parts) + "\n</body></html>\n", encoding="utf-8")
    return [page, *(p for p, _ in figs)]


def cmd_report(args: argparse.Namespace) -> int:
    """``exo report``: write the page and print where."""
    paths = write_report(args.bag, args.out, args.reference, args.mass, args.actuators)
    print(f"wrote {paths[0]} with {len(paths) - 1} figures")
    return 0
