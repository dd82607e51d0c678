"""``exo process``: a bag in, joint states and torques out (mcap), with a summary."""

from __future__ import annotations

import itertools
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exo_core.errors import ProcessError, UsageError
from exo_core.names import BASE, COORDINATES, JOINTS
from exo_dynamics.contact import GroundLoad
from exo_dynamics.inverse_dynamics import InverseDynamics
from exo_io.bagio import (
    BagError,
    BagWriter,
    RawTopic,
    bag_topics,
    open_writer,
    read_bag,
    read_topics,
    set_floats,
    stamp_fields,
)
from exo_io.config import PipelineConfig
from exo_io.progress import StageBar
from exo_msgs_py import topics
from exo_msgs_py.convert import ESTIMATE_FIELDS
from exo_pipeline import plausibility, wearable_torques
from exo_pipeline.gait_outputs import gait_outputs, write_gait
from exo_pipeline.sensor_inputs import ImuTrial, SensorInputs
from exo_pipeline.sizing_outputs import write_result_sizing
from exo_pipeline.steps import (
    InputStats,
    JointStateStep,
    PlateBuffer,
    StampGuard,
    TorqueGate,
    TorqueStep,
    gate_applies,
    joint_input,
    plate_buffers,
    upstream_estimate,
)
from exo_pipeline.tf_outputs import write_ros_tools
from exo_report.accounting import write_accounting
from exo_sensors.joint_filter import Estimate, butterworth_states

JOINT_STATE = topics.JOINT_STATE_MSG
ESTIMATE = topics.ESTIMATE_MSG
WRENCH = topics.WRENCH_MSG
IMU = topics.IMU_MSG
TORQUE_NAMES = JOINTS + BASE  # joints first; pelvis entries are the residual forces/moment


@dataclass
class Trial:
    """The inputs of one bag, validated: kinematic frames and plate buffers."""

    t: np.ndarray  # (T,) kinematic stamps, s
    z: np.ndarray  # (T, 9) measured coordinates, NaN = missing
    upstream: list[Estimate] | None  # when the config names an upstream estimate topic
    plates: dict[str, PlateBuffer]
    stats: InputStats
    ignored_topics: dict[str, int] = field(default_factory=dict)
    sensors: ImuTrial | None = None  # IMU input (kinematics.source: imu)
    restarts: dict[int, str] = field(default_factory=dict)  # frame -> clock jump before it


@dataclass
class Result:
    """Per-frame outputs of ``process``."""

    estimates: list[Estimate]
    tau: np.ndarray  # (T, 9) COORDINATES order
    stats: InputStats
    missing_plate: dict[str, int]
    seconds: float
    notes: list[str] = field(default_factory=list)
    loads: list[dict[str, GroundLoad]] = field(default_factory=list)  # per frame, foot -> load
    read_seconds: float = 0.0  # reading and validating the bag (process_bag)
    gait: object | None = None  # exo_pipeline.gait_outputs.GaitOutputs (process_bag)
    wearable: object | None = None  # exo_pipeline.wearable_torques (grf.source: estimated)
    sizing: object | None = None  # the final SizingResult written to the output bag
    ignored_topics: dict[str, int] = field(default_factory=dict)  # read, not an input here

    @property
    def frames(self) -> int:
        """Number of kinematic frames processed."""
        return len(self.estimates)


def load_trial(bag: str | Path, cfg: PipelineConfig) -> Trial:
    """Read and validate the inputs of a bag (every sample used or counted as rejected)."""
    stats = InputStats()
    joints = joint_input(cfg, stats)
    plates = plate_buffers(cfg, stats)
    restarts: dict[int, str] = {}  # frame -> the clock jump before it
    n_kept = 0  # kinematic frames so far
    upstream: list[Estimate] | None = [] if cfg.kinematics_topic else None
    ignored: dict[str, int] = {}
    sensors = SensorInputs.create(cfg, stats)  # IMU or marker input, by kinematics.source
    if sensors is not None:
        return _load_sensor_trial(bag, cfg, stats, plates, upstream, sensors)
    guard = StampGuard()
    t_parts: list[np.ndarray] = []
    z_parts: list[np.ndarray] = []
    raw_topics = read_topics(bag)
    while raw_topics:
        rt = raw_topics.pop(0)  # each topic's records freed once used
        topic, msgtype = rt.topic, rt.msgtype
        if topic == topics.JOINT_STATES_MEASURED and msgtype == JOINT_STATE:
            arrays = rt.decode()
            if not arrays.rest.size and "position" in arrays.fields and len(
                names := arrays.groups("name")
            ) == 1:
                t_k, z_k, jumps = joints.parse_many(rt.stamps(arrays), names[0][0],
                                                    arrays.fields["position"])
                restarts |= {n_kept + k: why for k, why in jumps.items()}
                n_kept += len(t_k)
                t_parts.append(t_k)
                z_parts.append(z_k)
                continue
            for m in rt.messages():
                z = joints.parse(m.stamp, list(m.msg.name), list(m.msg.position))
                if z is not None:
                    if joints.guard.resumed:
                        restarts[n_kept] = joints.guard.resumed
                    n_kept += 1
                    t_parts.append(np.array([m.stamp]))
                    z_parts.append(z[None, :])
        else:
            _read_other(rt, cfg, upstream, guard, stats, plates, ignored)
    t = np.concatenate(t_parts) if t_parts else np.zeros(0)
    z = np.concatenate(z_parts) if z_parts else np.zeros((0, len(COORDINATES)))
    return Trial(t, z, upstream, plates, stats, ignored, restarts=restarts)


def _check_decodes(rt: RawTopic) -> None:
    """Raise BagError, as reading every message would, when a record does not decode."""
    for _ in rt.messages(rt.decode().rest):
        pass


def _load_sensor_trial(
    bag: str | Path,
    cfg: PipelineConfig,
    stats: InputStats,
    plates: dict[str, PlateBuffer],
    upstream: list[Estimate] | None,
    sensors: SensorInputs,
) -> Trial:
    """:func:`load_trial` for IMU or marker kinematics: IMU and plate topics decoded at
    array speed (a topic that does not pass whole goes message by message), markers message
    by message in bag order.
    """
    guard = StampGuard()
    ignored: dict[str, int] = {}
    if sensors.imu is not None:
        return _load_imu_trial(bag, cfg, stats, plates, upstream, sensors)
    for m in read_bag(bag):
        if sensors.accept(m):
            continue
        if upstream is not None and m.topic == cfg.kinematics_topic:
            est = upstream_estimate(m.msg, m.stamp, guard, stats, m.topic)
            if est is not None:
                upstream.append(est)
        elif m.msgtype == WRENCH and (plate := topics.forceplate_of_topic(m.topic)) is not None:
            w = m.msg.wrench
            if plate not in plates:
                stats.received[m.topic] += 1
                stats.reject(
                    m.topic, f"plate {plate!r} has no pose in config (forceplates.{plate})"
                )
                continue
            plates[plate].add(
                m.stamp, (w.force.x, w.force.y, w.force.z), (w.torque.x, w.torque.y, w.torque.z)
            )
        else:
            ignored[m.topic] = ignored.get(m.topic, 0) + 1
    t_s, z_s, imu_trial = sensors.finish(cfg.biped())
    jumps = sensors.markers.restarts if sensors.markers is not None else {}
    return Trial(t_s, z_s, upstream, plates, stats, ignored, imu_trial, restarts=jumps)


def _topics_in_batches(bag: str | Path, budget: int = 300_000) -> Iterator[RawTopic]:
    """Every topic of ``bag`` as raw records, read in passes of about ``budget`` messages
    (one pass for a short bag); each topic's records freed once the caller moves on.
    """
    batches: list[list[str]] = [[]]
    count = 0
    for topic, (_, n) in bag_topics(bag).items():
        if batches[-1] and count + n > budget:
            batches.append([])
            count = 0
        batches[-1].append(topic)
        count += n
    for batch in batches:
        raw_topics = read_topics(bag, batch)
        while raw_topics:
            yield raw_topics.pop(0)


def _load_imu_trial(
    bag: str | Path,
    cfg: PipelineConfig,
    stats: InputStats,
    plates: dict[str, PlateBuffer],
    upstream: list[Estimate] | None,
    sensors: SensorInputs,
) -> Trial:
    """:func:`_load_sensor_trial` for IMU kinematics, topic by topic (read a few topics at a
    time, so that a long bag's records are not all in memory at once).
    """
    imu = sensors.imu
    assert imu is not None
    guard = StampGuard()
    ignored: dict[str, int] = {}
    for rt in _topics_in_batches(bag):
        topic, msgtype = rt.topic, rt.msgtype
        if msgtype == IMU and topic.startswith(topics.IMU_PREFIX):
            arrays = rt.decode()
            if not arrays.rest.size and imu.add_many(topic, rt.stamps(arrays),
                                                     rt.log_ns[arrays.index], arrays.fields):
                continue
            for m in rt.messages():
                imu.add(m.topic, m.stamp, m.msg, m.log_ns)
        else:
            _read_other(rt, cfg, upstream, guard, stats, plates, ignored)
    t_s, z_s, imu_trial = sensors.finish(cfg.biped())
    return Trial(t_s, z_s, upstream, plates, stats, ignored, imu_trial)


def _read_other(
    rt: RawTopic,
    cfg: PipelineConfig,
    upstream: list[Estimate] | None,
    guard: StampGuard,
    stats: InputStats,
    plates: dict[str, PlateBuffer],
    ignored: dict[str, int],
) -> None:
    """A topic that is not the kinematics source: upstream estimates, a plate's wrenches
    (whole at array speed, else message by message), or counted as ignored.
    """
    topic, msgtype = rt.topic, rt.msgtype
    if upstream is not None and topic == cfg.kinematics_topic:
        for m in rt.messages():
            est = upstream_estimate(m.msg, m.stamp, guard, stats, topic)
            if est is not None:
                upstream.append(est)
    elif msgtype == WRENCH and (plate := topics.forceplate_of_topic(topic)) is not None:
        if plate not in plates:
            stats.received[topic] += len(rt)
            stats.reject(
                topic, f"plate {plate!r} has no pose in config (forceplates.{plate})", len(rt),
            )
            _check_decodes(rt)
            return
        arrays = rt.decode()
        if not arrays.rest.size:
            f = arrays.fields
            wrench = np.column_stack([f[f"wrench.{v}.{a}"] for v in ("force", "torque")
                                      for a in "xyz"])
            plates[plate].add_many(rt.stamps(arrays), wrench)
            return
        for m in rt.messages():
            w = m.msg.wrench
            plates[plate].add(
                m.stamp, (w.force.x, w.force.y, w.force.z), (w.torque.x, w.torque.y, w.torque.z),
            )
    else:
        ignored[topic] = ignored.get(topic, 0) + len(rt)
        _check_decodes(rt)


def estimate_states(
    trial: Trial, cfg: PipelineConfig, progress: Callable | None = None
) -> tuple[list[Estimate], list[str]]:
    """Joint states for every kinematic frame with the configured method."""
    notes: list[str] = []
    if trial.upstream is not None:
        return trial.upstream, [f"kinematics taken as is from {cfg.kinematics_topic}"]
    if trial.sensors is not None:
        return trial.sensors.estimate(cfg.biped(), progress)
    z = trial.z.copy()
    never = [c for i, c in enumerate(COORDINATES) if not np.isfinite(z[:, i]).any()]
    for c in never:
        z[:, COORDINATES.index(c)] = 0.0
        notes.append(f"{c} never measured: held at 0 (base motion then ignored)")
    method = cfg.filter.method
    step = JointStateStep(cfg.filter, keep_history=method == "rts")
    iterator = progress(range(len(trial.t))) if progress else range(len(trial.t))
    ests = [step.step(float(trial.t[k]), z[k], trial.restarts.get(k)) for k in iterator]
    bounds = [seg.index for seg in step.segments] + [len(ests)]
    if method == "rts" and ests:
        smoothed = []
        for bank, a, b in zip(step.banks, bounds[:-1], bounds[1:], strict=True):
            xs, vs = bank.smooth()
            smoothed += [
                Estimate(ests[a + k].t, xs[k, :, 0], xs[k, :, 1], xs[k, :, 2], vs[k, :, 0],
                         vs[k, :, 1], vs[k, :, 2])
                for k in range(b - a)
            ]
        ests = smoothed
    elif method == "butterworth" and len(ests) > 5:
        nan = np.full(len(COORDINATES), np.nan)
        out = []
        for a, b in itertools.pairwise(bounds):
            if b - a <= 5:  # too short to filter: the Kalman estimates stay
                out += ests[a:b]
                continue
            q, qd, qdd = butterworth_states(trial.t[a:b], z[a:b], cfg.filter.cutoff_hz,
                                            cfg.filter.order)
            out += [Estimate(e.t, q[k], qd[k], qdd[k], nan, nan, nan)
                    for k, e in enumerate(ests[a:b])]
        ests = out
        notes.append("Butterworth: variances not estimated (NaN)")
    notes += step.summary()
    return ests, notes


def published(ests: list[Estimate]) -> list[Estimate]:
    """The :data:`COORDINATES` part of each estimate: a lumbar joint's state enters the
    dynamics but is not published (the contract's joint states have nine coordinates).
    """
    n = len(COORDINATES)
    fields = ("q", "qd", "qdd", "var_q", "var_qd", "var_qdd")
    return [e if len(e.q) == n else Estimate(e.t, *(getattr(e, f)[:n] for f in fields))
            for e in ests]


def process_trial(
    trial: Trial, cfg: PipelineConfig, show_progress: bool | StageBar = False
) -> Result:
    """Estimate joint states and torques for every kinematic frame of a loaded trial
    (``show_progress``: a bar of its own, or the stages of the caller's).
    """
    start = time.perf_counter()
    n = len(trial.upstream) if trial.upstream is not None else len(trial.t)
    if n == 0:
        raise ProcessError(
            f"no usable kinematics: {topics.JOINT_STATES_MEASURED} is missing or every sample "
            f"was rejected ({dict(trial.stats.rejected.get(topics.JOINT_STATES_MEASURED, {}))})"
        )
    bar = show_progress if isinstance(show_progress, StageBar) else StageBar(show_progress)
    own = bar is not show_progress
    bar.stage("joint states", n, "frame")

    def progress(it: range) -> object:
        for k in it:
            bar.update()
            yield k

    ests, notes = estimate_states(trial, cfg, progress)
    shown = published(ests)
    mass = cfg.subject.mass
    notes += [f"warning: {w}" for w in plausibility.plate_warnings(trial.plates, mass)]
    if ests:
        q = np.array([e.q for e in shown])
        notes += [f"warning: {w}" for w in plausibility.angle_warnings(q)]
        qd = np.array([e.qd for e in shown])
        notes += [f"warning: {w}" for w in plausibility.rate_warnings(qd)]
    biped = cfg.biped()
    step = TorqueStep(biped, InverseDynamics(biped, cfg.plates), trial.plates)
    gate = (TorqueGate(cfg.filter, settling=cfg.filter.method == "kalman")
            if gate_applies(cfg.kinematics_source, cfg.kinematics_topic)
            and cfg.filter.method != "butterworth" else None)
    tau = np.empty((len(ests), len(COORDINATES)))
    gated = np.zeros(len(ests), bool)
    loads = []
    bar.stage("torques", len(ests), "frame")
    for k, est in enumerate(ests):
        out = step(est)
        tau[k] = out.tau
        gated[k] = gate is not None and not gate(est)
        loads.append(out.loads)
        bar.update()
    if own:
        bar.close()
    notes += gate.summary() if gate is not None else []
    for plate, n in step.dynamics.unplaced.items():
        notes.append(f"warning: plate {plate}: {n} frames with a load no foot could take "
                     "(non-finite centre of pressure or foot position): not applied")
    if not trial.plates or all(not b.t for b in trial.plates.values()):
        notes.append("no force-plate data: torques include no ground reaction")
    has_plates = any(b.t for b in trial.plates.values())
    tau, wearable = wearable_torques.apply(cfg, biped, ests, tau, notes, has_plates,
                                             trial.sensors)
    tau[gated] = np.nan  # extrapolated angles: no torque, counted in the notes
    return Result(
        shown, tau, trial.stats, dict(step.missing_plate), time.perf_counter() - start, notes,
        loads, wearable=wearable, ignored_topics=dict(trial.ignored_topics),
    )


def write_outputs(w: BagWriter, res: Result) -> None:
    """Write /exo/joint_states, /exo/joint_state_estimate and /exo/joint_torques, each topic
    encoded from arrays at once, the messages in frame order.
    """
    if not res.estimates:
        return
    names = list(COORDINATES)
    reorder = [COORDINATES.index(c) for c in TORQUE_NAMES]
    cols = {f: np.array([getattr(e, f) for e in res.estimates], np.float64)
            for f in ("q", "qd", "qdd", "var_q", "var_qd", "var_qdd")}
    ns, stamp = stamp_fields(np.array([e.t for e in res.estimates]))
    n = ns.size
    zeros = np.zeros(len(names))

    def template(msgtype: str, names: list[str], fields: Sequence[str]) -> Any:
        msg = set_floats(w.new(msgtype), **dict.fromkeys(fields, zeros))
        msg.name = names
        return msg

    arrays3 = ("position", "velocity", "effort")
    js = w.encoder(JOINT_STATE, template(JOINT_STATE, names, arrays3)).encode(
        n, **stamp, position=cols["q"], velocity=cols["qd"], effort=np.full(len(names), np.nan)
    )
    je = w.encoder(ESTIMATE, template(ESTIMATE, names, ESTIMATE_FIELDS)).encode(
        n, **stamp, **{f: cols[k] for f, k in zip(
            ESTIMATE_FIELDS, ("q", "qd", "qdd", "var_q", "var_qd", "var_qdd"), strict=True)}
    )
    jt = w.encoder(JOINT_STATE, template(JOINT_STATE, list(TORQUE_NAMES), arrays3)).encode(
        n, **stamp, position=cols["q"][:, reorder], velocity=cols["qd"][:, reorder],
        effort=np.asarray(res.tau, np.float64)[:, reorder],
    )
    w.write_rows([(topics.JOINT_STATES, JOINT_STATE, js),
                  (topics.JOINT_STATE_ESTIMATE, ESTIMATE, je),
                  (topics.JOINT_TORQUES, JOINT_STATE, jt)], ns)


def check_csv_dir(directory: str | Path) -> None:
    """Refuse, before any work, a CSV folder that cannot be made (UsageError)."""
    d = Path(directory).absolute()
    parent = next(p for p in (d, *d.parents) if p.exists())
    if not parent.is_dir():
        raise UsageError(f"cannot write CSV files to {directory}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"cannot write CSV files to {directory}: {parent} is not writable")


def write_csv(directory: str | Path, res: Result) -> list[Path]:
    """CSV files of the joint states and torques (one row per frame)."""
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # e.g. a parent that is a file, or no permission
        raise UsageError(f"cannot write CSV files to {d}: {exc.strerror or exc}") from None
    t = np.array([e.t for e in res.estimates])[:, None]
    q = np.array([e.q for e in res.estimates])
    qd = np.array([e.qd for e in res.estimates])
    qdd = np.array([e.qdd for e in res.estimates])
    states = d / "joint_states.csv"
    header = ",".join(["time"] + [f"{c}_{k}" for k in ("q", "qd", "qdd") for c in COORDINATES])
    np.savetxt(states, np.hstack([t, q, qd, qdd]), delimiter=",", header=header, comments="")
    torques = d / "joint_torques.csv"
    np.savetxt(
        torques,
        np.hstack([t, res.tau]),
        delimiter=",",
        header=",".join(["time", *COORDINATES]),
        comments="",
    )
    return [states, torques]


def process_bag(
    bag: str | Path,
    cfg: PipelineConfig,
    out: str | Path | None = None,
    csv_dir: str | Path | None = None,
    show_progress: bool | StageBar = True,
) -> Result:
    """Run the whole offline pipeline on a bag; ``show_progress``: one bar on stderr over
    every stage (reading, estimating, writing), or the caller's :class:`StageBar`.
    """
    if csv_dir is not None:
        check_csv_dir(csv_dir)
    bar = show_progress if isinstance(show_progress, StageBar) else StageBar(show_progress)
    own = bar is not show_progress
    try:
        start = time.perf_counter()
        bar.stage("reading bag")
        trial = load_trial(bag, cfg)
        read_seconds = time.perf_counter() - start
        res = process_trial(trial, cfg, bar)
        res.read_seconds = read_seconds
        bar.stage("gait events and phase")
        res.gait = gait_outputs(res, cfg.biped())
        if out is not None:
            bar.stage("writing bag")
            try:
                with open_writer(out) as w:
                    write_outputs(w, res)
                    wearable_torques.write_uncertainty(w, res)
                    res.sizing = write_result_sizing(w, res)
                    write_gait(w, res.gait)
                    write_ros_tools(w, res, cfg.biped())  # /robot_description, /tf, foot loads
                    write_accounting(w, res)  # /diagnostics: the input accounting
            except BagError:
                raise
        if csv_dir is not None:
            bar.stage("writing CSV")
            write_csv(csv_dir, res)
    finally:
        if own:
            bar.close()
    return res


def summary(res: Result, mass: float) -> str:
    """Closing table: peak torques per joint and samples used/rejected per input topic."""
    lines = [
        f"frames: {res.frames}   read: {res.read_seconds:.2f} s   processing: {res.seconds:.2f} s"
        f"   ({res.frames / max(res.seconds, 1e-9):.0f} frames/s)",
        "",
    ]
    lines.append(f"{'joint':<12}{'peak +':>10}{'peak -':>10}{'peak |tau|/kg':>15}")
    jt = res.tau[:, [COORDINATES.index(j) for j in JOINTS]]
    for i, j in enumerate(JOINTS):
        col = jt[:, i][np.isfinite(jt[:, i])]
        if col.size == 0:
            lines.append(f"{j:<12}{'-':>10}{'-':>10}{'-':>15}")
            continue
        lines.append(
            f"{j:<12}{col.max():>10.1f}{col.min():>10.1f}{np.abs(col).max() / mass:>15.3f}"
        )
    lines += ["", "torques in N m (flexion / dorsiflexion positive)", ""]
    st = res.stats
    lines += st.table()
    for note, n in st.notes.items():
        lines.append(f"note: {note} ({n}x)")
    for plate, n in res.missing_plate.items():
        lines.append(
            f"note: plate {plate} had no sample near {n} kinematic frames (no load applied)"
        )
    lines += [f"note: {n}" for n in res.notes]
    if res.ignored_topics:
        listed = ", ".join(f"{t} ({n})" for t, n in sorted(res.ignored_topics.items()))
        lines.append(f"not inputs of this configuration, ignored: {listed}")
    if res.gait is not None:
        lines.append(res.gait.summary_line())  # type: ignore[attr-defined]
    return "\n".join(lines)
