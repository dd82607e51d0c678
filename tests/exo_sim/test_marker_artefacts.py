"""Markers that do not sit where the reconstruction assumes (issue 20): placement error and
soft-tissue motion in the synthetic trial, checked against the segment frames of the plain
model (not the marker model that applies them), and seen by the marker pipeline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from exo_core.names import COORDINATES
from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_io.bagio import read_bag
from exo_io.config import load_config
from exo_msgs_py import topics
from exo_pipeline.offline import process_bag
from exo_pipeline.sensor_inputs import SynthSensors
from exo_sensors.imu_model import SEGMENT_JOINT
from exo_sensors.markers import MarkerMap, MarkerModel, helen_hayes_layout
from exo_sim import marker_artefacts as ma
from exo_sim.gait_reference import normal_gait
from exo_sim.walk import treadmill_kinematics
from exo_sim.walk_bag import SynthSettings, write_synthetic

ROOT = Path(__file__).resolve().parents[2]
PLACEMENT_MM, SKIN_MM = 5.0, 10.0


def test_artefacts_sit_in_the_segment_frames() -> None:
    subject = make_subject(65.0, 1.78)
    biped = build_biped(subject)
    q = treadmill_kinematics(biped, normal_gait(5.0, 1.78)).coordinates(np.arange(200) / 100)
    nominal = helen_hayes_layout(biped, MarkerMap(), subject.hip_separation)
    rng = np.random.default_rng(5)
    layout = ma.misplaced(nominal, PLACEMENT_MM, rng)
    skin = ma.skin_offsets(layout, q, SKIN_MM, rng)
    model = MarkerModel(biped, layout)
    # Each marker in its segment's frame, from the plain model's joint placements.
    data = biped.model.createData()
    local = np.empty((q.shape[0], len(layout), 3))
    for k, qk in enumerate(q):
        xyz = model.positions(qk, skin[k])
        pin.forwardKinematics(biped.model, data, biped.to_pin(qk))
        for j, p in enumerate(layout.values()):
            oMi = data.oMi[biped.model.getJointId(SEGMENT_JOINT[p.segment])]
            local[k, j] = oMi.actInv(xyz[j])
    names = list(layout)
    offset = local - np.array([nominal[n].position for n in names])
    # placement: constant per marker, normal with the given std (48 draws: within the
    # chi-square 0.1-99.9 % band of the sample std, 0.69-1.35 x)
    place = np.array([layout[n].position - nominal[n].position for n in names])
    assert 0.69 * PLACEMENT_MM < 1e3 * place.std() < 1.35 * PLACEMENT_MM
    moving = offset - place  # the soft tissue, in the segment frame
    for j, p in enumerate(layout.values()):
        kind, side = p.segment.split("_")[0], p.segment.split("_")[-1]
        joint = ma.SKIN_DRIVER[kind]
        cols = ([COORDINATES.index(f"{joint}_{side}")] if "_" in p.segment else
                [COORDINATES.index(f"{joint}_r"), COORDINATES.index(f"{joint}_l")])
        angle = q[:, cols].mean(axis=1)
        amp = np.linalg.norm(moving[:, j], axis=1)
        # magnitude: gain x mm per rad of the driver's departure from its mean
        np.testing.assert_allclose(
            amp, 1e-3 * SKIN_MM * ma.SKIN_GAIN[kind] * np.abs(angle - angle.mean()), atol=1e-9)
        # one fixed direction in the segment frame (a world-frame offset would turn with it)
        big = amp > 0.2 * amp.max()
        u = moving[big, j] / amp[big, None]
        assert np.all(np.abs(np.abs(u @ u[0]) - 1.0) < 1e-9), p.segment


def _angle_rmse(bag: Path) -> np.ndarray:
    res = process_bag(bag, load_config(ROOT / "config" / "lab_walk.yaml"), None)
    truth = {round(m.stamp, 6): [m.msg.position[list(m.msg.name).index(c)] for c in COORDINATES]
             for m in read_bag(bag, [topics.TRUTH_ESTIMATE])}  # fmt: skip
    rows = [(e.q, truth[round(e.t, 6)]) for e in res.estimates
            if e.t >= 0.5 and round(e.t, 6) in truth]
    err = np.rad2deg(np.array([a for a, _ in rows]) - np.array([b for _, b in rows]))
    return np.sqrt(np.mean(err**2, axis=0))[COORDINATES.index("hip_r"):]


@pytest.mark.slow
def test_marker_pipeline_sees_the_artefacts(tmp_path: Path) -> None:
    rmse = {}
    for name, sensors in (
        ("clean", SynthSensors(markers=True)),
        ("placed", SynthSensors(markers=True, marker_placement_mm=PLACEMENT_MM)),
        ("skin", SynthSensors(markers=True, marker_skin_mm=SKIN_MM)),
    ):
        write_synthetic(tmp_path / name, SynthSettings(duration=4.0, sensors=sensors,
                                                       joint_states=False))
        rmse[name] = _angle_rmse(tmp_path / name)
    print({k: np.round(v, 2).tolist() for k, v in rmse.items()})
    hips_knees = [0, 1, 3, 4]  # hip_r, knee_r, hip_l, knee_l
    # The artefacts reach the estimate: several times the clean error (0.2-0.4 deg, from
    # the 1 mm marker noise) ...
    assert np.all(rmse["placed"][hips_knees] > 4 * rmse["clean"][hips_knees])
    assert np.mean(rmse["skin"][hips_knees]) > 2 * np.mean(rmse["clean"][hips_knees])
    # ... and stay within first-order geometry: a joint angle is the difference of two
    # segment angles, each from two joint centres about 0.4 m apart; a centre off by the
    # 3-sigma marker offset (15 mm placement; 10 mm per rad skin over < 1.2 rad) turns a
    # segment by at most 2 x atan(15 mm / 0.4 m) = 4.3 deg, a joint by 8.6 deg.
    bound = 2 * 2 * np.rad2deg(np.arctan(3 * PLACEMENT_MM / 400))
    assert np.all(rmse["placed"][hips_knees] < bound)
    assert np.all(rmse["skin"][hips_knees] < bound)
