"""Markers -> joint centres -> coordinates: Bell hip, seed 002 eq. 4, gaps, map config."""

import numpy as np
import pytest

from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_sensors.markers import (
    HELEN_HAYES,
    MarkerError,
    MarkerMap,
    MarkerModel,
    fill_gaps,
    helen_hayes_layout,
    hip_centres,
    reconstruct,
    reconstruct_trial,
)
from exo_sim.gait_reference import normal_gait
from exo_sim.walk import treadmill_kinematics


@pytest.fixture(scope="module")
def lab():
    subject = make_subject(65.0, 1.78)
    biped = build_biped(subject)
    kin = treadmill_kinematics(biped, normal_gait(5.0, 1.78))
    mmap = MarkerMap()
    model = MarkerModel(biped, helen_hayes_layout(biped, mmap, subject.hip_separation))
    t = np.arange(400) / 100.0
    q = kin.coordinates(t)
    xyz = np.array([model.positions(qq) for qq in q])
    return mmap, model, t, q, xyz


def test_helen_hayes_has_sixteen_markers(lab):
    _, model, *_ = lab
    assert len(HELEN_HAYES) == 16
    assert sorted(model.names) == sorted(HELEN_HAYES)


def test_bell_hip_centre():
    """Bell et al. (1989): 22 % IAD posterior, 30 % distal, 14 % medial of each ASIS."""
    rasi, lasi, sacr = np.array([0, -0.1, 0]), np.array([0, 0.1, 0]), np.array([-0.15, 0, 0])
    hips = hip_centres(rasi, lasi, sacr)
    assert np.allclose(hips["r"], [-0.044, -0.1 + 0.028, -0.06])
    assert np.allclose(hips["l"], [-0.044, 0.1 - 0.028, -0.06])


def test_noise_free_markers_give_the_coordinates(lab):
    """Exact markers: pelvis and foot angles to round-off, hip/knee/ankle within 0.25 deg
    (the tibia wand sits on the knee-ankle marker line, so the shank triangle tilts by
    about 2 deg about the walking direction, which moves the knee centre by (w/2) sin 2 deg
    in the sagittal plane: 0.055 m x 0.035 / 0.43 m = 0.26 deg of thigh angle to first order;
    measured 0.195) and pelvis position within 0.1 mm (round-off: measured 1e-16).
    """
    mmap, model, t, q, xyz = lab
    z, filled = reconstruct_trial(mmap, t, model.names, xyz)
    assert filled == 0
    err = np.abs(z - q).max(axis=0)
    assert err[:2].max() < 1e-4
    assert np.rad2deg(err[2:]).max() < 0.25, np.rad2deg(err)


def propagated_std(mmap, model, xyz: np.ndarray, sd: float, step: int = 8) -> np.ndarray:
    """Per coordinate, the RMS over every ``step``-th frame of the std that white marker noise
    ``sd`` (m, per axis) gives the reconstructed coordinates, by central differences of
    :func:`reconstruct` in each marker coordinate (first order).
    """
    h, var = 1e-6, []
    for frame in xyz[::step]:
        v = np.zeros(9)
        for i in range(len(model.names)):
            for a in range(3):
                up, dn = frame.copy(), frame.copy()
                up[i, a] += h
                dn[i, a] -= h
                d = (reconstruct(mmap, dict(zip(model.names, up, strict=True)))
                     - reconstruct(mmap, dict(zip(model.names, dn, strict=True)))) / (2 * h)
                v += (d * sd) ** 2
        var.append(v)
    return np.sqrt(np.mean(var, axis=0))


def test_one_mm_noise(lab):
    """1 mm marker noise: per-frame angle RMSE (before any filter) within the std the noise
    propagates to (first order) times the 2-sigma sampling allowance of an RMS over the 400
    independent frames, 1 + 2 / sqrt(800); under 1 deg (the former bound, not derived).
    """
    mmap, model, t, q, xyz = lab
    noisy = xyz + np.random.default_rng(0).normal(0, 1e-3, xyz.shape)
    z, _ = reconstruct_trial(mmap, t, model.names, noisy)
    rmse = np.rad2deg(np.sqrt(np.mean((z - q)[:, 2:] ** 2, axis=0)))
    pred = np.rad2deg(propagated_std(mmap, model, xyz, 1e-3)[2:])
    print(f"\n1 mm markers: angle RMSE {np.round(rmse, 3)} deg, propagated {np.round(pred, 3)}")
    assert np.all(rmse <= pred * (1 + 2 / np.sqrt(2 * len(t)))), (rmse, pred)
    assert rmse.max() < 1.0, rmse


def test_occlusion_and_gaps(lab):
    """An occluded marker blanks only the coordinates that need it; gaps up to max_gap are
    bridged by a spline (within 2 mm over 0.1 s of a swinging knee), longer ones stay NaN.
    """
    mmap, model, t, _q, xyz = lab
    frame = dict(zip(model.names, xyz[50], strict=True))
    frame["RTOE"] = np.full(3, np.nan)
    z = reconstruct(mmap, frame)
    assert np.isnan(z[5])
    assert np.all(np.isfinite(np.delete(z, 5)))
    del frame["SACR"]
    assert np.isnan(reconstruct(mmap, frame)[:5]).all()
    traj = xyz[:, model.names.index("RKNE")].copy()
    traj[100:110] = np.nan  # 0.1 s: bridged
    traj[200:240] = np.nan  # 0.4 s: too long
    out, n = fill_gaps(t, traj, 0.2)
    assert n == 10
    # a cubic through the gap's ends with exact end slopes errs by at most g^4 / 384 x
    # max|x(4)| = 0.11^4 / 384 x 3250 m/s^4 = 1.24 mm here (measured 1.21 mm); the spline's
    # end slopes are not exact, which that leaves out, so 2 mm is kept (not tightened)
    assert np.abs(out[100:110] - xyz[100:110, model.names.index("RKNE")]).max() < 2e-3
    assert np.isnan(out[200:240]).all()


def test_marker_map_config():
    m = MarkerMap.from_config({"right": {"KNE": "R_KNEE"}, "knee_width": 0.11})
    assert m.legs["r"]["KNE"] == "R_KNEE"
    assert m.legs["l"]["KNE"] == "LKNE"
    assert m.knee_width == 0.11
    with pytest.raises(MarkerError, match="unknown keys"):
        MarkerMap.from_config({"hip": "bell"})
    with pytest.raises(MarkerError, match="unknown roles"):
        MarkerMap.from_config({"left": {"ELBOW": "x"}})
    with pytest.raises(MarkerError, match="positive"):
        MarkerMap.from_config({"ankle_width": -1})
