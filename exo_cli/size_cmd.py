"""``exo size BAG --config CFG.yaml``: the actuator sizing table of a bag.

The bag may be an input bag (the pipeline runs first), an output bag of ``exo process``
(``/exo/joint_torques``, with accelerations from ``/exo/joint_state_estimate``), or, with
``--truth``, a synthetic bag's ground truth (``/truth/joint_torques``).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from exo_core.errors import BagError
from exo_core.names import JOINTS
from exo_io.bagio import bag_topics, read_bag
from exo_io.config import load_config
from exo_msgs_py import topics
from exo_pipeline.offline import process_bag
from exo_pipeline.sizing_outputs import (
    DEFAULT_ACTUATORS,
    heel_strikes,
    sizing_from_result,
    table,
    write_plots,
    write_report,
)
from exo_sizing.catalogue import SizingSettings, load_actuators
from exo_sizing.selection import SizingResult, size_actuators

TRUTH_ESTIMATE = topics.TRUTH_ESTIMATE


def _joint_series(bag: Path, topic: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(stamps, torques, speeds, frames dropped): frames whose stamp was never set (0 s in a
    stream of clock times, as a live recording's first frame) are dropped.
    """
    t, tau, qd = [], [], []
    for m in read_bag(bag, [topic]):
        names = list(m.msg.name)
        idx = [names.index(j) for j in JOINTS]
        t.append(m.msg.header.stamp.sec + m.msg.header.stamp.nanosec * 1e-9)
        tau.append(np.asarray(m.msg.effort, dtype=float)[idx])
        qd.append(np.asarray(m.msg.velocity, dtype=float)[idx])
    ta = np.array(t)
    unset = (ta == 0.0) & (np.median(ta) > 1.0e6) if ta.size else np.zeros(0, bool)
    keep = ~unset
    tau_a = np.array(tau).reshape(-1, len(JOINTS))[keep]
    return ta[keep], tau_a, np.array(qd).reshape(-1, len(JOINTS))[keep], int(unset.sum())


def _accelerations(bag: Path, topic: str, t: np.ndarray, qd: np.ndarray
                   ) -> tuple[np.ndarray, str]:
    acc: dict[float, np.ndarray] = {}
    if topic in bag_topics(bag):
        for m in read_bag(bag, [topic]):
            names = list(m.msg.name)
            acc[round(m.stamp, 6)] = np.asarray(m.msg.acceleration, dtype=float)[
                [names.index(j) for j in JOINTS]
            ]
    if acc and all(round(x, 6) in acc for x in t):
        return np.array([acc[round(x, 6)] for x in t]), f"accelerations from {topic}"
    return np.gradient(qd, t, axis=0), "accelerations by differentiating the joint speeds"


def _bag_events(bag: Path, threshold: float, tops: dict[str, Any]
                ) -> tuple[dict[str, np.ndarray] | None, str]:
    """Heel strikes from /exo/gait_events (one detector: the plates' when they gave any,
    else the one with the most), else from plates named right/left in the bag.
    """
    if topics.GAIT_EVENTS in tops:
        by_source: dict[str, dict[str, list[float]]] = {}
        for m in read_bag(bag, [topics.GAIT_EVENTS]):
            if m.msg.event == "heel_strike" and m.msg.leg in ("right", "left"):
                s = m.msg.event_time
                legs = by_source.setdefault(m.msg.source, {"right": [], "left": []})
                legs[m.msg.leg].append(s.sec + s.nanosec * 1e-9)
        if by_source:
            source = "forceplate" if "forceplate" in by_source else max(
                by_source, key=lambda k: sum(map(len, by_source[k].values()))
            )
            others = sorted(set(by_source) - {source})
            also = f"; {', '.join(others)} heel strikes not used" if others else ""
            ev = {k: np.unique(v) for k, v in by_source[source].items()}
            return ev, f"heel strikes: {topics.GAIT_EVENTS}, source {source}{also}"
    plates = {leg: topics.forceplate_wrench(leg) for leg in ("right", "left")}
    if all(p in tops for p in plates.values()):
        fz = {}
        for leg, p in plates.items():
            data = [(m.stamp, m.msg.wrench.force.z) for m in read_bag(bag, [p])]
            fz[leg] = np.array(data)
        t = fz["right"][:, 0]
        forces = {leg: np.interp(t, d[:, 0], d[:, 1]) for leg, d in fz.items()}
        ev2, how = heel_strikes(t, forces, threshold)
        return ev2, f"{how}; plates 'right'/'left' taken as the right/left foot"
    return None, ""


def size_bag(bag: str | Path, config: str | Path, settings: SizingSettings,
             truth: bool = False, quiet: bool = True) -> tuple[SizingResult, list[str]]:
    """Sizing of a bag (input, output or, with ``truth``, its ground truth) and notes."""
    bag = Path(bag)
    tops = bag_topics(bag)
    topic = topics.TRUTH_JOINT_TORQUES if truth else topics.JOINT_TORQUES
    if truth or topic in tops:
        if topic not in tops:
            raise BagError(f"{bag} has no {topic}")
        t, tau, qd, unset = _joint_series(bag, topic)
        acc_topic = TRUTH_ESTIMATE if truth else topics.JOINT_STATE_ESTIMATE
        qdd, acc_note = _accelerations(bag, acc_topic, t, qd)
        events, how = _bag_events(bag, settings.strike_threshold, tops)
        res = size_actuators(t, tau, qd, qdd, JOINTS, settings, events)
        if how:
            res = replace(res, segmentation=f"{res.segmentation} ({how})")
        notes = [f"torques from {topic} of {bag.name}", acc_note]
        if unset:
            notes.append(f"{unset} frames with an unset stamp (0 s) left out")
        return res, notes
    cfg = load_config(config)
    out = process_bag(bag, cfg, show_progress=not quiet)
    return sizing_from_result(out, settings), [
        f"torques estimated by the pipeline from {bag.name} with {Path(config).name}"
    ]


def cmd_size(args: argparse.Namespace) -> int:
    """Print the sizing table; optionally write the report and plots."""
    settings = load_actuators(args.actuators or DEFAULT_ACTUATORS)
    if args.safety_factor is not None:
        settings = replace(settings, safety_factor=args.safety_factor)
    if args.window is not None:
        settings = replace(settings, window=args.window)
    mass = load_config(args.config).subject.mass
    res, notes = size_bag(args.bag, args.config, settings, args.truth, args.quiet)
    print(table(res, mass))
    for n in notes:
        print(f"note: {n}")
    if args.report:
        paths = write_report(args.report, res, mass, f"Actuator sizing: {Path(args.bag).name}",
                             notes)
        print(f"wrote {', '.join(str(p) for p in paths)}")
    if args.plots:
        print(f"wrote {', '.join(str(p) for p in write_plots(args.plots, res))}")
    return 0
