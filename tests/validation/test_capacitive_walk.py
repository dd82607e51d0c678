"""The wearable path on real IMU walks shipped in ``validation/capacitive_walk_subset``.

Subject 01 belongs to the development set (the rolling COP template and the GRF settings of
``exo import opensense`` were chosen on subjects 01-03); subject 08 is held out. Each bag is
converted from the original OpenSense files by the real ``exo import opensense`` command.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from exo_dynamics.model import COORDINATES
from exo_pipeline.config import load_config
from exo_pipeline.offline import estimate_states, load_trial
from validation import capacitive_walk as cw

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "validation" / "capacitive_walk_subset"
SUBJECTS = {"01": (66.7, 1.81), "08": (54.7, 1.71)}
LEGS = ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")


def _import(tmp: Path, sub: str) -> Path:
    mass, height = SUBJECTS[sub]
    base = DATA / f"Sub{sub}" / f"OpenSim_Sub{sub}_CSBaseline"
    out = tmp / f"sub{sub}"
    exo = Path(sys.executable).with_name("exo")
    cmd = [str(exo), "import", "opensense", "--accel", f"{base}_Accel.trc", "--gyro",
           f"{base}_Gyro.trc", "--orientations", f"{base}_Orientations.sto", "--grf",
           f"{base}_GRF.mot", "--mass", str(mass), "--height", str(height), "--out", str(out),
           "--align-belts"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert "foot_l: accelerometer reads 12." in done.stdout  # the dataset's known fault, noted
    late = "the right belt was 100 ms behind the other" in done.stdout
    assert late == (sub == "08")  # found from the belts alone (test_belts_brought_in_step)
    return out


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("capacitive")
    return {sub: _import(tmp, sub) for sub in SUBJECTS}


@pytest.fixture(scope="module")
def reports(bags: dict[str, Path]) -> dict[str, tuple[cw.TrialReport, cw.TrialReport]]:
    """(new settings, the old moment-row settings) per subject."""
    out = {}
    for sub, bag in bags.items():
        cfg = load_config(str(bag) + ".yaml")
        old = replace(cfg, grf=replace(cfg.grf, cop="moment", lowpass_hz=0.0,
                                       fore_aft="dynamics"))
        out[sub] = (cw.evaluate(bag, cfg), cw.evaluate(bag, old))
        print(cw.table_row(out[sub][0]), cw.table_row(out[sub][1]), sep="\n")
    return out


@pytest.mark.parametrize("sub", sorted(SUBJECTS))
def test_every_imu_sample_counted(bags: dict[str, Path], sub: str) -> None:
    cfg = load_config(str(bags[sub]) + ".yaml")
    trial = load_trial(bags[sub], cfg)
    for topic, n in trial.stats.received.items():
        used = trial.stats.used.get(topic, 0)
        rejected = sum(trial.stats.rejected.get(topic, {}).values())
        assert used + rejected == n == 1200, topic
    assert trial.stats.rejected["/imu/torso"]  # the welded-trunk model has no torso sensor


def test_belts_brought_in_step() -> None:
    """Subject 08's right belt runs 100 ms late: the total vertical force of the two belts
    then dips towards zero (walking has no flight phase). Found from the belts alone, and
    the physical oracle holds once it is brought forward: the total's lowest value rises.
    """
    from exo_pipeline import opensense

    def total_min(belts: list) -> float:
        fz = belts[0].force[300:, 2] + belts[1].force[300:, 2]  # walking: after 3 s
        return float(fz.min() / np.median(fz))

    for sub, expect in (("01", 0), ("08", 10)):
        table = opensense.read_mot(DATA / f"Sub{sub}" / f"OpenSim_Sub{sub}_CSBaseline_GRF.mot")
        right, left = opensense.belts_from_mot(table, {"belt_r": "r", "belt_l": "l"})
        lag = opensense.belt_lag(left, right)
        assert lag == expect
        if lag:
            assert total_min([right.advanced(lag), left]) > total_min([right, left]) + 0.2


@pytest.mark.parametrize("sub", sorted(SUBJECTS))
def test_no_duplicate_kinematic_events(reports: dict, sub: str) -> None:
    """Every belt heel strike and toe off is matched by a kinematic one within 150 ms."""
    f = reports[sub][0].figures
    for kind in ("hs", "to"):
        for s in "rl":
            assert f[f"{kind}_found_{s}"] == 1.0


@pytest.mark.parametrize("sub", sorted(SUBJECTS))
def test_belt_sync_lag_is_small(reports: dict, sub: str) -> None:
    # SOURCE.md of the dataset: a ~20-sample offset was seen in one trial elsewhere; these
    # files share one time vector, and the IMU force shape must align within 30 ms.
    assert abs(reports[sub][0].sync_lag_ms) <= 30.0


@pytest.mark.parametrize("sub", sorted(SUBJECTS))
def test_rolling_cop_beats_the_moment_row(reports: dict, sub: str) -> None:
    """The issue's failure: the moment-row COP runs backwards in stance (8.7-14 cm RMSE).
    Rolling the COP along the foot must be closer to the belts, on the held-out subject too.
    """
    new, old = (r.figures for r in reports[sub])
    for s in "rl":
        assert new[f"cop_rmse_cm_{s}"] < old[f"cop_rmse_cm_{s}"]
        assert new[f"fore_aft_rmse_bw_{s}"] < old[f"fore_aft_rmse_bw_{s}"]


@pytest.mark.parametrize("sub", sorted(SUBJECTS))
def test_torques_closer_to_plate_based_than_before(reports: dict, sub: str) -> None:
    new, old = (r.figures for r in reports[sub])
    mean_new = np.mean([new[f"tau_rmse_nmkg_{j}"] for j in cw.HIP_KNEE])
    mean_old = np.mean([old[f"tau_rmse_nmkg_{j}"] for j in cw.HIP_KNEE])
    assert mean_new < mean_old


@pytest.mark.xfail(strict=True, reason="issue 18 open: the published std covers 53-67 % of "
                   "the hip/knee errors within 1 std on subjects 01 and 08, not 68 % "
                   "(docs/wearable_real_data.md)")
@pytest.mark.parametrize("sub", sorted(SUBJECTS))
def test_published_torque_std_is_of_the_right_size(reports: dict, sub: str) -> None:
    """The std must cover most real errors without being vacuous: within 1 std for at least
    68 % of the frames (a Gaussian's share), and an RMS std below 2 N m/kg (a healthy walk's
    whole hip/knee moment range).
    """
    f = reports[sub][0].figures
    for j in cw.HIP_KNEE:
        assert f[f"tau_cover1sd_{j}"] >= 0.68, j
        assert f[f"tau_std_rms_nmkg_{j}"] < 2.0, j


def _angles(bag: Path, start: float | None = None, rotate: np.ndarray | None = None,
            recalibrate: bool = False) -> tuple[np.ndarray, np.ndarray]:
    from exo_pipeline import import_cmd
    from exo_sensors.calibration import SensorSeries, calibrate
    from exo_sensors.imu_model import ImuReading

    cfg = load_config(str(bag) + ".yaml")
    trial = load_trial(bag, cfg)
    assert trial.sensors is not None
    steps = trial.sensors.steps
    if rotate is not None:  # every sensor turned by ``rotate`` in its segment: new axes
        def turn(r: ImuReading) -> ImuReading:
            quat = None
            if r.orientation is not None:
                import pinocchio as pin

                rot = pin.Quaternion(r.orientation).matrix() @ rotate
                quat = pin.Quaternion(rot).coeffs()
            return ImuReading(rotate.T @ r.gyro, rotate.T @ r.accel, quat)

        steps = [(t, {s: turn(r) for s, r in rs.items()}) for t, rs in steps]
    if recalibrate:
        segs = sorted(trial.sensors.mounts)
        nan = np.full(4, np.nan)  # orientations the reader dropped (the femur_l fault)

        def quats(s: str) -> np.ndarray:
            return np.array([nan if rs[s].orientation is None else rs[s].orientation
                             for _, rs in steps])

        series = {s: SensorSeries(np.array([rs[s].accel for _, rs in steps]),
                                  np.array([rs[s].gyro for _, rs in steps]), quats(s))
                  for s in segs}
        cal = calibrate(series, 100.0)
        trial.sensors.mounts = import_cmd.mounts_from_calibration(cfg.biped(), cal)
    if start is not None:
        steps = [s for s in steps if s[0] >= start]
    trial.sensors.steps = steps
    ests, _ = estimate_states(trial, cfg)
    idx = [COORDINATES.index(j) for j in LEGS]
    return np.array([e.t for e in ests]), np.array([e.q[idx] for e in ests])


def _start_errors(bag: Path, phase: float) -> np.ndarray:
    """Per-joint angle RMSE (deg) of a start ``phase`` strides into the walk against the
    standing start, from 1 s after the late start.
    """
    t_ref, q_ref = _angles(bag)
    t0 = 5.0 + phase * 1.2
    t, q = _angles(bag, start=t0)
    m = t >= t0 + 1.0
    k = np.searchsorted(t_ref, t[m][0])
    err = np.rad2deg(q[m] - q_ref[k : k + int(m.sum())])
    rms = np.sqrt(np.mean(err**2, axis=0))
    print(f"start at {t0:.2f} s: angle RMSE against the standing start {np.round(rms, 2)} deg")
    return rms


@pytest.fixture(scope="module")
def start_errors(bags: dict[str, Path]) -> dict[float, np.ndarray]:
    return {p: _start_errors(bags["08"], p) for p in (0.0, 0.3, 0.6, 0.9)}


def test_start_mid_walk_does_not_lock(start_errors: dict[float, np.ndarray]) -> None:
    """A locked configuration shows as tens of degrees (issue 18: hip 24, knee 61 deg RMSE);
    from every phase (held-out subject 08) each joint stays within 5 deg of the good start.
    """
    assert max(float(r.max()) for r in start_errors.values()) <= 5.0


@pytest.mark.xfail(strict=True, reason="issue 18 open: one joint stays up to 1.8 deg from the "
                   "standing start at some phases (goal: 1 deg)")
def test_start_mid_walk_within_one_degree(start_errors: dict[float, np.ndarray]) -> None:
    assert max(float(r.max()) for r in start_errors.values()) <= 1.0


@pytest.mark.parametrize("deg", [5.0, 10.0, 20.0])
def test_calibration_undoes_a_mounting_change(bags: dict[str, Path], deg: float) -> None:
    """Turning every sensor on its segment (new sensor axes, same motion) and calibrating
    again must give the same joint angles: the oracle is the unturned run, not the code.
    """
    import pinocchio as pin

    axis = np.array([0.3, 0.8, -0.5]) / np.linalg.norm([0.3, 0.8, -0.5])
    rot = pin.exp3(np.deg2rad(deg) * axis)
    _, q_ref = _angles(bags["01"])
    _, q_bad = _angles(bags["01"], rotate=rot)
    _, q_cal = _angles(bags["01"], rotate=rot, recalibrate=True)
    rms = [float(np.sqrt(np.mean(np.rad2deg(q - q_ref)[300:] ** 2))) for q in (q_bad, q_cal)]
    print(f"mounting turned {deg} deg: angle RMSE {rms[0]:.2f} deg uncalibrated, "
          f"{rms[1]:.2f} deg recalibrated")
    assert rms[1] <= 0.5 < rms[0]

