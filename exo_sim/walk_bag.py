"""``exo synth``: write a synthetic treadmill walk with ground truth to a bag."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exo_core.names import COORDINATES
from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_io.bagio import BagWriter, open_writer, set_floats
from exo_io.progress import StageBar
from exo_msgs_py import topics
from exo_pipeline.offline import ESTIMATE, JOINT_STATE, TORQUE_NAMES, WRENCH
from exo_pipeline.sensor_inputs import SynthSensors, synth_sensor_events
from exo_sim.gait_reference import normal_gait
from exo_sim.walk import TrialSample, sample_trial, treadmill_kinematics

TRUTH_ESTIMATE = topics.TRUTH_ESTIMATE
PLATES = {"right": (0.0, -0.1, 0.0), "left": (0.0, 0.1, 0.0)}  # split-belt treadmill


@dataclass(frozen=True)
class SynthSettings:
    """What ``exo synth`` generates."""

    speed_kmh: float = 5.0
    duration: float = 10.0
    mass: float = 65.0
    height: float = 1.78
    rate: float = 100.0  # kinematics, Hz
    plate_rate: float = 1000.0  # Hz; a multiple of ``rate`` keeps the stamps aligned
    noise_deg: float = 0.5  # joint-angle noise, std
    noise_mm: float = 1.0  # pelvis position noise, std
    plate_noise_n: float = 0.0  # force noise, std (moment noise: 0.05 m times it)
    seed: int = 0
    storage: str = "mcap"
    sensors: SynthSensors = field(default_factory=SynthSensors)  # IMUs and markers
    joint_states: bool = True  # write /joint_states/measured


def plate_config(threshold: float = 20.0) -> dict[str, Any]:
    """The ``forceplates`` config section matching the synthetic plates."""
    return {
        name: {"position": list(pos), "foot": "auto", "threshold": threshold}
        for name, pos in PLATES.items()
    }


def synth_config(s: SynthSettings, **kinematics: Any) -> dict[str, Any]:
    """A full pipeline config for a synthetic bag."""
    return {
        "subject": {"mass": s.mass, "height": s.height},
        "forceplates": plate_config(),
        "kinematics": kinematics,
    }


def _plate_wrench(sample: TrialSample, name: str, foot: str) -> tuple[np.ndarray, np.ndarray]:
    load = sample.loads.get(foot)
    if load is None:
        return np.zeros(3), np.zeros(3)
    origin = np.asarray(PLATES[name])
    return load.force, np.cross(load.cop - origin, load.force)


def write_synthetic(
    out: str | Path, s: SynthSettings, progress: StageBar | None = None
) -> dict[str, float]:
    """Write the trial; returns a few facts about it (frames, samples, stride time).
    ``progress`` shows the simulation and the writing, frame by frame.
    """
    bar = progress or StageBar(enabled=False)
    bar.stage("simulating")
    rng = np.random.default_rng(s.seed)
    subject = make_subject(s.mass, s.height)
    biped = build_biped(subject)
    pattern = normal_gait(s.speed_kmh, s.height)
    kin = treadmill_kinematics(biped, pattern)
    n_kin = round(s.duration * s.rate)
    t_kin = np.arange(n_kin) / s.rate
    t_plate = np.arange(round(s.duration * s.plate_rate)) / s.plate_rate
    truth = sample_trial(biped, kin, t_kin)
    plates = sample_trial(biped, kin, t_plate)
    scale = np.array([s.noise_mm * 1e-3] * 2 + [np.deg2rad(s.noise_deg)] * 7)
    with open_writer(out, s.storage) as w:
        extra = list(synth_sensor_events(w, s.sensors, subject, biped, kin, s.duration, s.seed))
        bar.stage("writing bag", len(truth), "frame")
        e = 0  # next IMU / marker message, merged in time order too
        j = 0  # next plate sample; plates and kinematics are written in time order
        for smp in truth:
            while j < len(plates) and plates[j].t <= smp.t:
                _write_plates(w, plates[j], s, rng)
                j += 1
            while e < len(extra) and extra[e][0] <= smp.t:
                extra[e][1]()
                e += 1
            _write_kinematics(w, smp, s, rng, scale)
            bar.update()
        for smp in plates[j:]:
            _write_plates(w, smp, s, rng)
        for _, write in extra[e:]:
            write()
    return {"frames": n_kin, "plate_samples": len(t_plate), "stride_time": pattern.stride_time}


def _write_kinematics(
    w: BagWriter, smp: TrialSample, s: SynthSettings, rng: np.random.Generator, scale: np.ndarray
) -> None:
    z = smp.q + rng.normal(0.0, 1.0, smp.q.size) * scale
    if s.joint_states:
        write_measured(w, smp.t, z)
    write_truth(w, smp.t, smp.q, smp.qd, smp.qdd, smp.tau)


def write_measured(w: BagWriter, t: float, z: np.ndarray) -> None:
    """``/joint_states/measured``: positions ``z`` of every coordinate (velocity, effort NaN)."""
    meas = w.new(JOINT_STATE)
    meas.name = list(COORDINATES)
    nan = np.full(z.size, np.nan)
    set_floats(meas, position=z, velocity=nan, effort=nan)
    w.write(topics.JOINT_STATES_MEASURED, JOINT_STATE, t, meas)


def write_truth(
    w: BagWriter, t: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tau: np.ndarray
) -> None:
    """The truth topics of one frame (``COORDINATES`` order in, as the pipeline writes out)."""
    reorder = [COORDINATES.index(c) for c in TORQUE_NAMES]
    js = w.new(JOINT_STATE)
    js.name = list(COORDINATES)
    set_floats(js, position=q, velocity=qd, effort=tau)
    w.write(topics.TRUTH_JOINT_STATES, JOINT_STATE, t, js)
    jt = w.new(JOINT_STATE)
    jt.name = list(TORQUE_NAMES)
    set_floats(jt, position=q[reorder], velocity=qd[reorder], effort=tau[reorder])
    w.write(topics.TRUTH_JOINT_TORQUES, JOINT_STATE, t, jt)
    je = w.new(ESTIMATE)
    je.name = list(COORDINATES)
    zero = np.zeros(q.size)
    set_floats(
        je,
        position=q,
        velocity=qd,
        acceleration=qdd,
        position_variance=zero,
        velocity_variance=zero,
        acceleration_variance=zero,
    )
    w.write(TRUTH_ESTIMATE, ESTIMATE, t, je)


def _write_plates(
    w: BagWriter, smp: TrialSample, s: SynthSettings, rng: np.random.Generator
) -> None:
    for name, foot in (("right", "foot_r"), ("left", "foot_l")):
        force, moment = _plate_wrench(smp, name, foot)
        write_wrench(w, name, smp.t, force, moment, s.plate_noise_n, rng)


def write_wrench(
    w: BagWriter,
    name: str,
    t: float,
    force: np.ndarray,
    moment: np.ndarray,
    noise_n: float,
    rng: np.random.Generator,
    log_t: float | None = None,
) -> None:
    """One plate sample, with force noise ``noise_n`` (N; moment noise 0.05 m times it);
    ``log_t``: when it arrived (bag time; default its stamp).
    """
    if noise_n > 0:
        force = force + rng.normal(0.0, noise_n, 3)
        moment = moment + rng.normal(0.0, 0.05 * noise_n, 3)
    msg = w.new(WRENCH)
    msg.header.frame_id = f"forceplate_{name}"
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = (float(v) for v in force)
    m.x, m.y, m.z = (float(v) for v in moment)
    w.write(topics.forceplate_wrench(name), WRENCH, t, msg, log_t)
