"""The project's inverse dynamics against OpenSim's on the real walking trial ``subject01``.

Data: OpenSim example Gait10dof18musc (CC BY 3.0; J. Higginson and C. John, University of
Delaware, John et al. 2012; OpenSim: Delp et al. 2007, Seth et al. 2018), shipped in
``validation/opensim_subject01_walk/`` (``opensim.data_dir()``), so these tests run in every
checkout.

Two comparisons on 0.5-2.0 s (clear of the filter edges), both with OpenSim's filter (IK
low-passed at 6 Hz by a 3rd-order Butterworth run forward and backward, ``order=6``).

1. OpenSim's moving knee emulated (``knee="moving"``: the tibia origin follows the .osim
   splines, as two prescribed prismatic joints). The model is then OpenSim's own, so the
   torques must agree to numerical precision: RMS < 0.1 N m and peaks within 0.1 N m
   (measured 0.00-0.02 N m RMS, 0.1 N m at most; what is left is spline interpolation).
   This pins the readers, the signs, the pelvis and segment mapping and the GRF handling.
2. The project's model (fixed knee centre). Its difference is a model choice, the fixed knee
   (1: the moving-knee emulation removes all of it). Bounds:

   * RMS: hip and knee 3.5 N m, SOURCE.md's planar-vs-3D difference of this very trial, the
     size a model choice alone makes; ankle 2.0 N m: a regression guard (measured 1.4 N m +
     40 %, docs/testing.md). The ankle sees the knee model only through the 2-7 mm shift of
     the ankle centre in stance; to first order that is the stance load (~712 N, a foot loaded
     in ~60 % of the window) times the shift, sqrt(0.6) x 712 N x 4.5 mm = 2.5 N m, looser
     than the guard, so the guard stays. Measured:
     hip 2.4/2.0, knee 1.9/2.1, ankle 1.4/0.9 N m (right/left).
   * Largest difference: 9 N m, SOURCE.md's largest planar-vs-3D difference; measured 8.8 N m
     (right hip, late swing: the 1 cm knee translation changes the swinging shank's inertial
     load).
   * Correlation > 0.99 (measured 0.9957-0.9998): a sign or timing error drops it far below.
   * Right-stance peaks (SOURCE.md's figures): OpenSim's file must give SOURCE.md's numbers
     within 0.1 N m (reader, stance window, signs); ours within 5 N m (about 0.07 N m/kg,
     8-12 % of the peaks). Measured differences 1.2, 3.0, 0.0, 3.9 N m; the hip and knee
     flexor peaks come in late stance at 30-40 deg knee flexion, where OpenSim's knee centre
     has moved most.
   * Mean vertical pelvis residual within 2 N of OpenSim's: total mass (0.7 kg off would be
     7 N) and GRF signs. Residuals differ sample by sample (rigid HAT against a lumbar joint
     moving 12 deg), which does not reach the joint torques: in a floating-base RNEA a joint's
     torque depends only on its distal subtree and the loads on it.
"""

import functools
import hashlib

import numpy as np
import pytest

from validation.opensim_subject01 import (
    BODY_MASS,
    compare_subject01,
    compare_subject01_estimated_grf,
    data_dir,
    double_support_share,
    planar_mapping,
    read_grf,
    read_osim,
    read_table,
)

DATA = data_dir()

RMS_BOUND = {"hip": 3.5, "knee": 3.5, "ankle": 2.0}  # N m, see the module docstring
MAX_BOUND = 9.0  # N m
CORR_BOUND = 0.99
PEAK_TOL = 5.0  # N m
SOURCE_PEAKS = {"hip_extensor": -58.6, "hip_flexor": 43.3, "knee_extensor": 32.5,
                "knee_flexor": -64.8}  # SOURCE.md, right stance, OpenSim signs


@pytest.fixture(scope="module")
def result() -> dict:
    return compare_subject01(cutoff_hz=6.0, folder=DATA, order=6)


@pytest.fixture(scope="module")
def moving() -> dict:
    return compare_subject01(cutoff_hz=6.0, folder=DATA, order=6, knee="moving")


# The shipped copy must stay byte-identical to upstream (validation/.../SOURCE.md): an edit or
# a line-ending conversion would move every figure below.
SHA256 = {
    "subject01_walk_IK.mot": "10a3877abacf8c35049532d018b2bdfac7623234c8f1ce9f7a68f007f2c7c976",
    "subject01_walk_grf.mot": "c3b5b46c64e958832f402687c328ca0f6fe132ebd8ccdf613600c5422d4a2a81",
    "subject01_walk_ID.sto": "4cf120373352a471b6c67de69c7c631ede488ab71a0bc595008e441add9019df",
    "subject01.osim": "e85ef0d31577f2d027b579a64f3455eb8b9887a024835ef6b9108bf023ecc468",
}


@pytest.mark.parametrize("name", list(SHA256))
def test_shipped_file_is_upstream(name: str) -> None:
    assert hashlib.sha256((DATA / name).read_bytes()).hexdigest() == SHA256[name]


def test_readers() -> None:
    ik = read_table(DATA / "subject01_walk_IK.mot")
    assert ik.in_degrees
    assert ik.data.shape == (151, 11)
    assert ik.time[1] == pytest.approx(1 / 60, abs=5e-9)  # written to 8 decimals (was 1e-6)
    grf = read_grf(DATA / "subject01_walk_grf.mot")
    assert set(grf) == {"foot_r", "foot_l"}
    assert grf["foot_r"].force.shape == (1501, 3)
    # SOURCE.md gait events: right heel strike at 0.618 s, left toe-off at 0.788 s.
    t, fy_r, fy_l = grf["foot_r"].time, grf["foot_r"].force[:, 1], grf["foot_l"].force[:, 1]
    # one GRF sample (1/600 s) + SOURCE.md's rounding to 1 ms (0.5 ms); was 0.003
    assert t[np.argmax((t > 0.5) & (fy_r > 20))] == pytest.approx(0.618, abs=0.0022)
    assert t[np.argmax((t > 0.5) & (fy_l <= 20))] == pytest.approx(0.788, abs=0.0022)


def test_osim_mapping() -> None:
    osim = read_osim(DATA / "subject01.osim")
    # the expected values rounded to 4 decimals (was 1e-4)
    np.testing.assert_allclose(osim.hip_in_pelvis[:2], [-0.0724, -0.0677], atol=5e-5)
    mapping = planar_mapping(osim)
    seg = mapping.subject.segments
    # SOURCE.md's figures and their rounding: 3-decimal lengths (5e-4), three 4-decimal body
    # masses (1.5e-4; were 0.001, 0.001, 1e-3); total: the .osim's masses sum to 72.6 kg
    assert mapping.subject.total_mass == pytest.approx(BODY_MASS, abs=1e-3)
    assert seg["thigh"].length == pytest.approx(0.454, abs=5e-4)
    assert seg["shank"].length == pytest.approx(0.425, abs=5e-4)
    assert seg["foot"].mass == pytest.approx(0.0966 + 1.2074 + 0.2092, abs=1.5e-4)


@pytest.mark.parametrize("joint", ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"])
def test_rms_and_correlation(result: dict, joint: str) -> None:
    bound = RMS_BOUND[joint.split("_", maxsplit=1)[0]]
    assert result["rms"][joint] < bound, f"{joint}: RMS {result['rms'][joint]:.2f} N m"
    assert result["max_abs"][joint] < MAX_BOUND
    assert result["corr"][joint] > CORR_BOUND


def test_docs_table_is_what_this_prints(result: dict) -> None:
    """docs/accuracy.md's subject01 table is this comparison's output (``pytest -s``)."""
    from pathlib import Path

    rows = [f"| {j} | {result['rms'][j]:.2f} | {result['rms'][j] / BODY_MASS:.3f} | "
            f"{result['max_abs'][j]:.2f} | {result['corr'][j]:.4f} |"
            for j in ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")]
    print("\n" + "\n".join(rows))
    doc = (Path(__file__).resolve().parents[2] / "docs" / "accuracy.md").read_text()
    missing = [r for r in rows if r not in doc]
    assert not missing, missing


@pytest.mark.parametrize("name", list(SOURCE_PEAKS))
def test_stance_peaks(result: dict, name: str) -> None:
    ours, opensim = result["peaks"][name]
    assert opensim == pytest.approx(SOURCE_PEAKS[name], abs=0.05)  # 1-decimal rounding (was 0.1)
    assert ours == pytest.approx(opensim, abs=PEAK_TOL)


def test_vertical_residual_mean(result: dict) -> None:
    ref = read_table(DATA / "subject01_walk_ID.sto")
    t = result["t"]
    w = (t >= result["window"][0]) & (t <= result["window"][1])
    theirs = np.interp(t, ref.time, ref["pelvis_ty_force"])[w].mean()
    assert result["residual"][w, 1].mean() == pytest.approx(theirs, abs=2.0)


@pytest.mark.parametrize("joint", ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"])
def test_opensim_model_reproduced(moving: dict, joint: str) -> None:
    assert moving["rms"][joint] < 0.1
    assert moving["max_abs"][joint] < 0.3
    for ours, opensim in moving["peaks"].values():
        assert ours == pytest.approx(opensim, abs=0.1)


def test_first_order_knee_term_reduces_knee_difference(result: dict) -> None:
    first = compare_subject01(folder=DATA, order=6, knee="first-order")
    for joint in ("knee_r", "knee_l"):
        assert first["rms"][joint] < result["rms"][joint]


# ----------------------------------------------------------------- ground reaction, no plates
#
# The same kinematics, the ground reaction from the base rows (ground_reaction.estimate), on
# 0.5-2.0 s (all 91 frames: the two plates are the belts of a split-belt treadmill, so no foot
# is ever loaded off them). Phases from the plates (Fz > 20 N): 62 single-, 29 double-support
# frames. Measured (N m, right/left, rule ren | ren_vertical, plate contact):
#   whole window hip 40.4/34.8 | 29.3/27.1, knee 45.3/32.9 | 37.5/29.0,
#                ankle 53.2/38.8 | 52.5/39.2
#   single       hip 17.5/12.3, knee 27.0/18.3, ankle 37.0/25.3 (no split involved)
# Bounds:
# * Single support, per-foot GRF (tests the base-row wrench, no split): at most the trial's
#   own inconsistency (OpenSim's pelvis residual) plus the welded HAT's missing torso motion,
#   RMS over that foot's single support (derived in the test: Fz 21.9/22.0 N, Fx 59.0/35.9 N,
#   right/left); measured Fz 12.7/21.3 N, Fx 40.1/25.8 N; the base rows without the pelvis
#   accelerations give 83 N. GRF_SS (Fz < 30 N: the 19.6 N RMS residual + 50 %; Fx < 50 N)
#   kept where tighter: a regression guard, not derived.
# * Attribution: with the torso's lumbar motion added to the base-row wrench (total="lumbar")
#   single-support moments fall below 15 N m for every joint (measured 6.4-12.3 N m, from
#   12.3-37.0), the size left by the trial's own residuals (13.5 N, 19.6 N, 11.9 N m RMS;
#   their size in N m at a joint is not derived: a regression guard, docs/testing.md).
# * Split exactness: with the plates' total wrench (total="measured") single support equals
#   the plate-based torques within 2.5 N m (measured <= 1.8 N m: the < 20 N the unloaded plate
#   still carries at the phase edges; regression guard, measured + ~40 %, docs/testing.md).
# * Whole window against OpenSim (regression guards, docs/testing.md: the split rule's error
#   has no derivation; the run is deterministic, the ~10 % is a chosen margin): hip 45, knee
#   50, ankle 60 N m with plate contact (measured on 3086b96
#   maxima 40.4, 45.3, 53.2 + ~10 %); foot-kinematics contact the same bounds (measured
#   40.5, 43.7, 51.0 with wearable_torques.HS_DELAY, which was calibrated on these three heel
#   strikes; 33.5, 48.0, 60.3 without it). No double
#   support (the whole load switched to the leading foot at its heel strike) gives knee
#   63-86 and ankle 105-136 N m; kept on the trailing foot to its toe off, ankle 75-99 N m.
# * Double-support share: the measured trailing-foot curve is nearer the smoothstep than Ren's
#   STA (RMS over tau 0.04 vs 0.12; the 3 double supports agree within 0.03).

GRF_SS = {"Fz": 30.0, "Fx": 50.0}  # N
LUMBAR_SS = 15.0  # N m
EXACT_SS = 2.5  # N m
EST_BOUND = {"plates": {"hip": 45.0, "knee": 50.0, "ankle": 60.0},
             "kinematics": {"hip": 45.0, "knee": 50.0, "ankle": 60.0}}  # N m


@functools.cache
def estimated(contact: str = "plates", rule: str = "ren", total: str = "estimated"):
    return compare_subject01_estimated_grf(contact, rule, total, folder=DATA)


def test_estimated_grf_frames() -> None:
    res = estimated()
    assert res.t.size == 91
    assert res.excluded.size == 0
    assert res.body_mass == pytest.approx(BODY_MASS, abs=1e-6)


def single_support_inconsistency(res: object, foot: str) -> dict[str, float]:
    """Per component, RMS over ``foot``'s single support (plates, Fz > 20 N, the frames
    compared) of OpenSim's pelvis residual force (the trial's own kinematics-vs-plates
    inconsistency) plus that of the torso motion the welded HAT leaves out (_lumbar_wrench).
    """
    from validation.opensim_subject01 import _lumbar_wrench, _trial_inputs

    t = res.t
    ref, ik = read_table(DATA / "subject01_walk_ID.sto"), read_table(DATA / "subject01_walk_IK.mot")
    grf = read_grf(DATA / "subject01_walk_grf.mot")
    on = {f: np.interp(t, grf[f].time, grf[f].force[:, 1]) > 20 for f in grf}
    m = on[foot] & ~on["foot_l" if foot == "foot_r" else "foot_r"]
    lumbar = _lumbar_wrench(DATA, _trial_inputs(DATA, 6.0, None, 6)[3], 6.0, 6)
    rms = lambda x: float(np.sqrt(np.mean(x[m] ** 2)))  # noqa: E731
    return {comp: rms(np.interp(t, ref.time, ref[col])) + rms(np.interp(t, ik.time, lumbar[:, i]))
            for comp, col, i in (("Fx", "pelvis_tx_force", 0), ("Fz", "pelvis_ty_force", 1))}


@pytest.mark.parametrize("foot", ["foot_r", "foot_l"])
def test_single_support_grf_from_base_rows(foot: str) -> None:
    """In single support the foot carries the base rows' whole wrench, so its error is the
    trial's own inconsistency plus the welded HAT's missing torso motion: by the triangle
    inequality at most the sum of their RMS (derived; other model differences, the .osim's
    masses being used, are left out). GRF_SS is kept where tighter (regression guard).
    """
    res = estimated()
    derived = single_support_inconsistency(res, foot)
    print(f"\n{foot} single support: " + ", ".join(
        f"{c} {res.grf[foot, c, 'single']:.1f} N (<= {derived[c]:.1f})" for c in GRF_SS))
    for comp, bound in GRF_SS.items():
        assert res.grf[foot, comp, "single"] <= derived[comp], f"{foot} {comp}"
        assert res.grf[foot, comp, "single"] < bound, f"{foot} {comp}"


@pytest.mark.parametrize("joint", ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"])
def test_single_support_error_is_the_welded_lumbar(joint: str) -> None:
    base, lumbar = estimated(), estimated(total="lumbar")
    assert lumbar.moment[joint, "single"] < LUMBAR_SS
    assert lumbar.moment[joint, "single"] < base.moment[joint, "single"]


@pytest.mark.parametrize("joint", ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"])
def test_single_support_split_is_exact(joint: str) -> None:
    assert estimated(total="measured").moment_plates[joint, "single"] < EXACT_SS


@pytest.mark.parametrize("rule", ["ren", "ren_vertical"])
@pytest.mark.parametrize("contact", ["plates", "kinematics"])
def test_estimated_grf_moments_vs_opensim(contact: str, rule: str) -> None:
    res = estimated(contact, rule)
    for joint in ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"):
        bound = EST_BOUND[contact][joint.split("_", maxsplit=1)[0]]
        assert res.moment[joint, "all"] < bound, f"{joint}: {res.moment[joint, 'all']:.1f} N m"


def test_double_support_share_is_nearer_smoothstep() -> None:
    ds = double_support_share(read_grf(DATA / "subject01_walk_grf.mot"),
                              tuple(np.linspace(0.0, 1.0, 101)))
    assert ds["force"].shape == (3, 101)
    mean = ds["force"].mean(axis=0)
    rms = {k: float(np.sqrt(np.mean((mean - ds[k]) ** 2))) for k in ("ren", "smoothstep")}
    assert rms["smoothstep"] < 0.06 < 0.1 < rms["ren"]
    assert np.ptp(ds["force"], axis=0).max() < 0.06


# The default split ``vpp`` (smoothstep vertical share, each foot's force toward the centre of
# mass). Measured (N m, right/left, whole window | double support): plate contact hip
# 22.3/15.0 | 30.1/19.7, knee 31.1/20.9 | 38.6/25.8, ankle 41.2/29.7 | 49.0/37.5; foot-kinematics
# contact (heel strikes delayed by HS_DELAY, fitted on this trial) hip 22.2/15.1, knee
# 29.9/21.3, ankle 39.6/29.8; per-foot double-support Fz 44/46 N
# and Fx 35/28 N (Ren's STA: 100/102 N and 55/49 N). Bounds: below both Ren rules at every
# joint (the reason it is the default; reasoned) and, as regression guards (docs/testing.md),
# the measured maxima (3086b96) + ~10 % and the double-support Fz 50 N, Fx 40 N.
VPP_BOUND = {"plates": {"hip": 25.0, "knee": 35.0, "ankle": 45.0},
             "kinematics": {"hip": 25.0, "knee": 33.0, "ankle": 44.0}}  # N m


@pytest.mark.parametrize("contact", ["plates", "kinematics"])
def test_default_split_beats_ren_on_real_data(contact: str) -> None:
    vpp = estimated(contact, "vpp")
    rens = [estimated(contact, r) for r in ("ren", "ren_vertical")]
    for joint in ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"):
        got = vpp.moment[joint, "all"]
        assert got < VPP_BOUND[contact][joint.split("_", maxsplit=1)[0]], f"{joint} {got:.1f}"
        assert got < min(r.moment[joint, "all"] for r in rens), joint
    if contact == "plates":
        for foot in ("foot_r", "foot_l"):
            assert vpp.grf[foot, "Fz", "double"] < 50.0
            assert vpp.grf[foot, "Fx", "double"] < 40.0


# The optional lumbar joint (exo_dynamics.anthropometry.with_trunk; planar_mapping(trunk=True)):
# pelvis and torso of the .osim on a lumbar joint driven by the IK's lumbar_extension.
# * Locked at zero it is the welded HAT (at the trial's mean lumbar angle) exactly: ground
#   wrench of the base rows to round-off on every IK frame (measured 2e-13).
# * Moving, its ground wrench is the welded one plus the torso's lumbar motion of the
#   hand-written diagnostic (_lumbar_wrench, an independent formulation): forces to round-off
#   (measured 2e-10 N), moment within 0.05 N m (measured 0.010 N m of up to 180 N m: that
#   diagnostic filters OpenSim's pelvis origin, the model the hip-centre midpoint).
# * Without plates, hips and knees against OpenSim (RMS over the four joints, N m/kg; vpp):
#   welded 0.318 (plate contact) / 0.313 (kinematic contact), with the lumbar joint 0.170 /
#   0.169: the 0.17 the diagnostic promised. Bound 0.19: a regression guard (the measured
#   value plus 10 %, docs/testing.md), well below the welded 0.31 (the reasoned half: the
#   lumbar joint must beat the welded HAT); single support per joint under LUMBAR_SS.


def _base_wrenches(trunk: bool, lumbar_locked: bool = False) -> np.ndarray:
    from exo_dynamics.ground_reaction import frame_wrench
    from exo_dynamics.model import build_biped
    from validation.opensim_subject01 import _trial_inputs

    t, states, _, mapping = _trial_inputs(DATA, 6.0, None, 6, trunk=trunk)
    biped = build_biped(mapping.subject)
    n = 9 if lumbar_locked else states[0].shape[1]
    return np.array([frame_wrench(biped, *(s[k][:n] for s in states))[1] for k in range(len(t))])


def test_trunk_locked_is_the_welded_hat() -> None:
    np.testing.assert_allclose(_base_wrenches(True, lumbar_locked=True), _base_wrenches(False),
                               rtol=0, atol=1e-9)


def test_trunk_wrench_is_welded_plus_torso_motion() -> None:
    from validation.opensim_subject01 import _lumbar_wrench

    mapping = planar_mapping(read_osim(DATA / "subject01.osim"),
                             float(np.mean(read_table(DATA / "subject01_walk_IK.mot")
                                           ["lumbar_extension"]) * np.pi / 180))
    want = _base_wrenches(False) + _lumbar_wrench(DATA, mapping, 6.0, 6)
    got = _base_wrenches(True)
    np.testing.assert_allclose(got[:, :2], want[:, :2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(got[:, 2], want[:, 2], rtol=0, atol=0.05)


@pytest.mark.parametrize("contact", ["plates", "kinematics"])
def test_lumbar_joint_brings_no_plate_torques_to_opensim(contact: str) -> None:
    welded = estimated(contact, "vpp")
    trunk = compare_subject01_estimated_grf(contact, "vpp", folder=DATA, trunk=True)
    print(f"\n{contact}: hip/knee {welded.hip_knee():.3f} welded -> {trunk.hip_knee():.3f} "
          "N m/kg with the lumbar joint")
    assert trunk.hip_knee() < 0.19 < 0.3 < welded.hip_knee()
    for joint in ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"):
        assert trunk.moment[joint, "single"] < LUMBAR_SS, joint
