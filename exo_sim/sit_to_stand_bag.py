"""``exo synth --activity sit_to_stand``: seed 004's rise from a seat, with ground truth.

Plates: ``right`` and ``left`` under the fixed feet and ``seat`` under the hips (its load acts
on the pelvis, ``foot: seat``). Truth: ``/truth/joint_states``, ``/truth/joint_torques``,
``/truth/joint_state_estimate`` and ``/truth/gait_phase`` (activity ``sit_to_stand`` with
the true phase: sitting, I, II, III, standing).
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from exo_core.names import COORDINATES
from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_io.bagio import BagWriter, open_writer, set_floats
from exo_msgs_py import topics
from exo_sim.sit_to_stand import StsProfile, StsTrial, sample
from exo_sim.walk_bag import (
    PLATES,
    SynthSettings,
    write_measured,
    write_truth,
    write_wrench,
)

GAIT_PHASE = topics.GAIT_PHASE_MSG
TRUTH_GAIT_PHASE = topics.TRUTH_GAIT_PHASE
STS_PLATES = {**PLATES, "seat": (0.0, 0.0, 0.0)}
FOOT_OF = {"right": "foot_r", "left": "foot_l", "seat": "seat"}


def sts_config(s: SynthSettings, **kinematics: Any) -> dict[str, Any]:
    """A pipeline config matching the sit-to-stand bag."""
    plates = {
        name: {"position": list(pos), "foot": FOOT_OF[name], "threshold": 20.0}
        for name, pos in STS_PLATES.items()
    }
    return {
        "subject": {"mass": s.mass, "height": s.height},
        "forceplates": plates,
        "kinematics": kinematics,
    }


def true_phase(phases: dict[str, float], t: float) -> tuple[str, float]:
    """Seed 004 phase label at ``t`` and the progress through that phase (0-1; sitting 0,
    standing 1), as ``/exo/gait_phase`` reports it.
    """
    edges = [
        ("sitting", -np.inf),
        ("I", phases["start"]),
        ("II", phases["I_end"]),
        ("III", phases["II_end"]),
        ("standing", phases["end"]),
        ("", np.inf),
    ]
    for (label, a), (_, b) in itertools.pairwise(edges):
        if a <= t < b:
            if label == "sitting":
                return label, 0.0
            return label, 1.0 if label == "standing" else float((t - a) / (b - a))
    return "standing", 1.0


def _plate_wrenches(trial: StsTrial, i: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Force and moment about each plate origin (plate frames are world-aligned)."""
    out = {}
    for name in ("right", "left"):
        force = trial.foot_force[i]
        cop = np.array([trial.foot_cop[i, 0], STS_PLATES[name][1], 0.0])
        out[name] = (force, np.cross(cop - np.asarray(STS_PLATES[name]), force))
    seat = np.array([0.0, 0.0, trial.seat[i]])
    hip_x = trial.q[i, COORDINATES.index("pelvis_x")]
    out["seat"] = (seat, np.cross(np.array([hip_x, 0.0, 0.0]), seat))
    return out


def write_sit_to_stand(out: str | Path, s: SynthSettings) -> dict[str, float]:
    """Write the rise (``s.duration`` is ignored: the profile sets it)."""
    rng = np.random.default_rng(s.seed)
    biped = build_biped(make_subject(s.mass, s.height))
    profile = StsProfile()
    kin = sample(biped, profile, s.rate)
    plates = sample(biped, profile, s.plate_rate)
    scale = np.array([s.noise_mm * 1e-3] * 2 + [np.deg2rad(s.noise_deg)] * 7)
    with open_writer(out, s.storage) as w:
        j = 0
        for i, t in enumerate(kin.t):
            while j < plates.t.size and plates.t[j] <= t:
                _write_plates(w, plates, j, s, rng)
                j += 1
            _write_frame(w, kin, i, float(t), rng.normal(0.0, 1.0, 9) * scale)
        for jj in range(j, plates.t.size):
            _write_plates(w, plates, jj, s, rng)
    return {"frames": kin.t.size, "plate_samples": plates.t.size, **kin.phases}


def _write_frame(w: BagWriter, kin: StsTrial, i: int, t: float, noise: np.ndarray) -> None:
    write_measured(w, t, kin.q[i] + noise)
    write_truth(w, t, kin.q[i], kin.qd[i], kin.qdd[i], kin.tau[i])
    gp = w.new(GAIT_PHASE)
    gp.activity = "sit_to_stand"
    gp.activity_phase, gp.activity_fraction = true_phase(kin.phases, t)
    gp.leg = list(topics.LEGS)
    gp.phase = ["stance", "stance"]
    gp.sub_phase = ["", ""]
    set_floats(gp, cycle_fraction=np.zeros(2), stride_time=np.full(2, np.nan))
    w.write(TRUTH_GAIT_PHASE, GAIT_PHASE, t, gp)


def _write_plates(
    w: BagWriter, trial: StsTrial, i: int, s: SynthSettings, rng: np.random.Generator
) -> None:
    t = float(trial.t[i])
    for name, (force, moment) in _plate_wrenches(trial, i).items():
        write_wrench(w, name, t, force, moment, s.plate_noise_n, rng)
