"""What the report reads from an output bag (and its reference): series, events, accounting."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exo_core.names import JOINTS
from exo_io.bagio import bag_topics, read_bag
from exo_msgs_py import topics

LEGS = ("right", "left")
SIDE = {"right": "r", "left": "l"}


class ReportError(ValueError):
    """Raised for a bag or reference the report cannot use."""


@dataclass
class JointSeries:
    """Per joint (``JOINTS`` order) angle (rad), speed (rad/s) and torque (N m) over time."""

    t: np.ndarray
    q: np.ndarray  # (T, 6)
    qd: np.ndarray
    tau: np.ndarray
    label: str = ""

    @property
    def power(self) -> np.ndarray:
        """Joint power tau * qd (W), positive when the joint generates energy."""
        return self.tau * self.qd


@dataclass
class Events:
    """Heel strikes and toe offs per leg (event times, s) and the detector they came from."""

    heel_strike: dict[str, np.ndarray] = field(default_factory=dict)
    toe_off: dict[str, np.ndarray] = field(default_factory=dict)
    source: str = ""
    others: list[str] = field(default_factory=list)


def _joint_arrays(msg: object) -> tuple[np.ndarray, ...]:
    names = list(msg.name)  # type: ignore[attr-defined]

    def col(attr: str) -> np.ndarray:
        v = np.asarray(getattr(msg, attr), float)
        if v.size != len(names):
            return np.full(len(JOINTS), np.nan)
        return np.array([v[names.index(j)] if j in names else np.nan for j in JOINTS])

    return col("position"), col("velocity"), col("effort")


def read_joint_series(bag: str | Path, torque_topic: str, state_topic: str | None = None,
                      label: str = "") -> JointSeries | None:
    """Angles, speeds and torques of a bag's ``torque_topic`` (sensor_msgs/JointState); the
    angles and speeds from ``state_topic`` where the torque messages lack them.
    """
    tops = bag_topics(bag)
    if torque_topic not in tops:
        return None
    rows = {round(m.stamp, 9): _joint_arrays(m.msg) for m in read_bag(bag, [torque_topic])}
    if state_topic and state_topic in tops:
        for m in read_bag(bag, [state_topic]):
            key = round(m.stamp, 9)
            if key in rows:
                q, qd, _ = _joint_arrays(m.msg)
                rows[key] = (q, qd, rows[key][2])
    t = np.array(sorted(rows))
    q, qd, tau = (np.array([rows[x][i] for x in t]).reshape(-1, len(JOINTS)) for i in range(3))
    return JointSeries(t, q, qd, tau, label)


def read_events(bag: str | Path) -> Events:
    """Heel strikes and toe offs from ``/exo/gait_events``: the force plates' when there are
    any, else the detector with the most events.
    """
    ev = Events()
    if topics.GAIT_EVENTS not in bag_topics(bag):
        return ev
    found: dict[str, dict[tuple[str, str], list[float]]] = {}
    for m in read_bag(bag, [topics.GAIT_EVENTS]):
        s = m.msg.event_time
        found.setdefault(m.msg.source, {}).setdefault((m.msg.leg, m.msg.event), []).append(
            s.sec + s.nanosec * 1e-9)
    if not found:
        return ev
    source = "forceplate" if "forceplate" in found else max(
        found, key=lambda k: sum(map(len, found[k].values())))
    ev.source, ev.others = source, sorted(set(found) - {source})
    for leg in LEGS:
        ev.heel_strike[leg] = np.unique(found[source].get((leg, "heel_strike"), []))
        ev.toe_off[leg] = np.unique(found[source].get((leg, "toe_off"), []))
    return ev


def read_opensim_reference(paths: list[Path]) -> JointSeries:
    """OpenSim results as a reference: an ID ``.sto`` (``*_moment`` columns) and/or an IK
    ``.mot`` (coordinates), in the project's signs (knee = -knee_angle).
    """
    from exo_io.sto_export import OPENSIM_COORDINATES
    from validation.opensim_subject01 import read_table

    t = None
    cols: dict[str, np.ndarray] = {}
    for p in paths:
        tab = read_table(p)
        deg = np.pi / 180.0 if tab.in_degrees else 1.0
        t = tab.time if t is None else t
        if tab.time.shape != t.shape or not np.allclose(tab.time, t, atol=1e-5):
            raise ReportError(f"{p}: its times differ from the other reference file's")
        for j in JOINTS:
            name, sign = OPENSIM_COORDINATES[j]
            if f"{name}_moment" in tab.labels:
                cols[f"tau_{j}"] = sign * tab[f"{name}_moment"]
            if name in tab.labels:
                cols[f"q_{j}"] = sign * deg * tab[name]
    if t is None or not cols:
        raise ReportError(f"no OpenSim joint columns in {', '.join(map(str, paths))}")
    nan = np.full(t.size, np.nan)
    q = np.column_stack([cols.get(f"q_{j}", nan) for j in JOINTS])
    tau = np.column_stack([cols.get(f"tau_{j}", nan) for j in JOINTS])
    qd = np.gradient(q, t, axis=0) if t.size > 1 else q * np.nan
    return JointSeries(t, q, qd, tau, "OpenSim (" + ", ".join(p.name for p in paths) + ")")


def read_reference(bag: str | Path, extra: list[str]) -> JointSeries | None:
    """The reference to overlay: ``/truth/joint_torques`` of the output bag or of a bag in
    ``extra``, else OpenSim files in ``extra``; None when there is none.
    """
    bags = [Path(bag), *(Path(p) for p in extra if Path(p).is_dir())]
    for b in bags:
        ref = read_joint_series(b, topics.TRUTH_JOINT_TORQUES, topics.TRUTH_JOINT_STATES,
                                f"ground truth ({b.name})")
        if ref is not None:
            return ref
    files = [Path(p) for p in extra if not Path(p).is_dir()]
    for f in files:
        if not f.exists():
            raise ReportError(f"reference {f} does not exist")
    if files:
        return read_opensim_reference(files)
    if len(bags) > 1:
        raise ReportError(f"no {topics.TRUTH_JOINT_TORQUES} in {', '.join(map(str, bags[1:]))}")
    return None
