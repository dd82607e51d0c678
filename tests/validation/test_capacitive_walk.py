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
import pinocchio as pin
import pytest

from exo_core.names import COORDINATES
from exo_io.config import load_config
from exo_pipeline.offline import estimate_states, load_trial, process_trial
from exo_sensors.imu_model import ImuReading, Mount
from validation import capacitive_walk as cw

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "validation" / "capacitive_walk_subset"
SUBJECTS = {"01": (66.7, 1.81), "08": (54.7, 1.71)}
LEGS = ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")


def _import(tmp: Path, sub: str, *extra: str) -> Path:
    mass, height = SUBJECTS[sub]
    base = DATA / f"Sub{sub}" / f"OpenSim_Sub{sub}_CSBaseline"
    out = tmp / f"sub{sub}"
    exo = Path(sys.executable).with_name("exo")
    cmd = [str(exo), "import", "opensense", "--accel", f"{base}_Accel.trc", "--gyro",
           f"{base}_Gyro.trc", "--orientations", f"{base}_Orientations.sto", "--grf",
           f"{base}_GRF.mot", "--mass", str(mass), "--height", str(height), "--out", str(out),
           "--align-belts", *extra]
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


@pytest.fixture(scope="module")
def lumbar_reports(tmp_path_factory: pytest.TempPathFactory,
                   reports: dict) -> dict[str, tuple[cw.TrialReport, cw.TrialReport, Path]]:
    """(with the lumbar joint, welded, the lumbar bag) per subject; ``--lumbar`` imports."""
    tmp = tmp_path_factory.mktemp("capacitive_lumbar")
    out = {}
    for sub in SUBJECTS:
        bag = _import(tmp, sub, "--lumbar")
        rep = cw.evaluate(bag, load_config(str(bag) + ".yaml"))
        print(cw.table_row(rep))
        out[sub] = (rep, reports[sub][0], bag)
    return out


@pytest.mark.parametrize("sub", sorted(SUBJECTS))
def test_torso_imu_drives_the_lumbar_joint(lumbar_reports: dict, sub: str) -> None:
    """With ``--lumbar`` every torso sample is used and the lumbar angle stays anatomical."""
    bag = lumbar_reports[sub][2]
    cfg = load_config(str(bag) + ".yaml")
    assert cfg.biped().has_lumbar
    assert "torso" in cfg.sensors["imu"]
    trial = load_trial(bag, cfg)
    assert trial.stats.used["/imu/torso"] == 1200
    assert not trial.stats.rejected.get("/imu/torso")
    ests, _ = estimate_states(trial, cfg)
    lumbar = np.rad2deg([e.q[9] for e in ests])
    # Lumbar flexion-extension in walking stays within about +/-15 deg of standing
    # (OpenSim's subject01: -13.5 to -1.9 deg); its stride oscillation is a few degrees.
    assert np.abs(lumbar).max() < 20.0
    assert 0.3 < np.std(lumbar[200:]) < 6.0
    # exo process: the lumbar joint is in the dynamics; the nine contract coordinates are
    # published.
    est_cfg = replace(cfg, grf=replace(cfg.grf, source="estimated"))
    res = process_trial(load_trial(bag, est_cfg), est_cfg)
    assert {len(e.q) for e in res.estimates} == {len(COORDINATES)}
    assert res.tau.shape == (len(ests), len(COORDINATES))
    assert np.isfinite(res.tau[200:]).all()


@pytest.mark.parametrize("sub", sorted(SUBJECTS))
def test_lumbar_joint_brings_torques_closer(lumbar_reports: dict, sub: str) -> None:
    """The torso's motion is in the ground reaction: the hip/knee torques without plates
    come closer to the plate-based ones (mean RMSE over the four joints) on the development
    subject and the held-out one.
    """
    new, old = (r.figures for r in lumbar_reports[sub][:2])
    mean_new = np.mean([new[f"tau_rmse_nmkg_{j}"] for j in cw.HIP_KNEE])
    mean_old = np.mean([old[f"tau_rmse_nmkg_{j}"] for j in cw.HIP_KNEE])
    print(f"\nsub{sub}: hip/knee torque RMSE {mean_old:.3f} welded -> {mean_new:.3f} N m/kg")
    assert mean_new < mean_old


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
    from exo_io import opensense

    def total_min(belts: list) -> float:
        fz = belts[0].force[300:, 2] + belts[1].force[300:, 2]  # walking: after 3 s
        return float(fz.min() / np.median(fz))

    for sub, expect in (("01", 0), ("08", 10)):
        table = opensense.read_mot(DATA / f"Sub{sub}" / f"OpenSim_Sub{sub}_CSBaseline_GRF.mot")
        right, left = opensense.belts_from_mot(table, {"belt_r": "r", "belt_l": "l"})
        lag = opensense.belt_lag(left, right)
        assert lag == expect
        if lag:
            # a threshold for "rises" (0.2 of the median total), not derived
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
def test_rolling_cop_advances_along_the_foot(reports: dict, sub: str) -> None:
    """Through each single support the belts' COP moves forward relative to the estimated
    heel (the oracle: measured, not modelled); the rolling COP must move with it. A COP fixed
    on the foot moves relative to the heel only as the foot pitches: 0.3 x 27 cm x
    (1 - cos 10 deg) = 0.1 cm. Bound: at least half the belts' mean advance (the template is
    a median over subjects 01-03's stances, flatter than one stance), and the belts' advance
    itself at least 2 cm (a few cm is the midfoot's length, rolled over in single support).
    """
    f = reports[sub][0].figures
    for s in "rl":
        est, belts = f[f"cop_advance_cm_{s}"], f[f"cop_advance_belts_cm_{s}"]
        print(f"subject {sub} {s}: COP advance over {f[f'cop_advance_n_{s}']:.0f} single "
              f"supports: estimated {est:.1f} cm, belts {belts:.1f} cm")
        assert belts >= 2.0
        assert est >= 0.5 * belts


@pytest.mark.parametrize("sub", sorted(SUBJECTS))
def test_torques_closer_to_plate_based_than_before(reports: dict, sub: str) -> None:
    new, old = (r.figures for r in reports[sub])
    mean_new = np.mean([new[f"tau_rmse_nmkg_{j}"] for j in cw.HIP_KNEE])
    mean_old = np.mean([old[f"tau_rmse_nmkg_{j}"] for j in cw.HIP_KNEE])
    assert mean_new < mean_old


@pytest.mark.parametrize("sub", [
    pytest.param("01", marks=pytest.mark.xfail(
        strict=True, reason="issue 18 open: with the load-error term the knee_r std covers 63 % "
        "of subject 01's errors on the shipped 12 s (70 % pooled over 01-03, 20 s)")),
    "08",
])
def test_published_torque_std_is_of_the_right_size(reports: dict, sub: str) -> None:
    """The std must cover most real errors without being vacuous: within 1 std for at least
    68 % of the frames (a Gaussian's share), and an RMS std below 2 N m/kg (a healthy walk's
    whole hip/knee moment range). The std includes the loads' model error the importer
    writes (``grf.cop_std``, fitted on subjects 01-03): held-out subject 08 is the test.
    """
    f = reports[sub][0].figures
    for j in cw.HIP_KNEE:
        assert f[f"tau_cover1sd_{j}"] >= 0.68, j
        assert f[f"tau_std_rms_nmkg_{j}"] < 2.0, j


def _angles(bag: Path, start: float | None = None, rotate: np.ndarray | None = None,
            recalibrate: bool = False) -> tuple[np.ndarray, np.ndarray]:
    from exo_cli import import_cmd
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


STRIDE = 1.2  # s: subject 08's stride on the belts (about 0.75 m/s)
LOCKED = 5.0  # deg RMSE: a locked configuration shows as tens of degrees (issue 18: 24-61)


def _flip(mount: Mount, r: ImuReading) -> ImuReading:
    """``r`` as read by the same sensor turned half a turn about its segment's sagittal axis:
    a start sample that puts the segment upside down (the issue's foot 180 deg off).
    """
    turn = pin.exp3(np.pi * mount.rotation.T[:, 1])
    quat = None
    if r.orientation is not None:
        quat = pin.Quaternion(pin.Quaternion(r.orientation).matrix() @ turn).coeffs()
    return ImuReading(turn.T @ r.gyro, turn.T @ r.accel, quat)


def _track(bag: Path, start: float = 0.0, flip: str | None = None,
           drop: tuple[str, float, float] | None = None, reinit: bool = True,
           rts: bool = False
           ) -> tuple[np.ndarray, np.ndarray, list[tuple[float, str]], np.ndarray | None]:
    """(stamps, leg angles, re-initialisations, the RTS-smoothed leg angles with ``rts``)
    of the chain EKF from ``start`` s, the first sample of sensor ``flip`` turned over,
    sensor ``drop[0]`` silent over [drop[1], drop[2]).
    """
    cfg = load_config(str(bag) + ".yaml")
    trial = load_trial(bag, cfg)
    assert trial.sensors is not None
    ekf = trial.sensors.estimator(cfg.biped())
    ekf.settings = replace(ekf.settings, reinit=reinit)
    ekf.keep_history = rts
    idx = [COORDINATES.index(j) for j in LEGS]
    t_out, q_out = [], []
    for k, (t, given) in enumerate(s for s in trial.sensors.steps if s[0] >= start):
        rs = dict(given)
        if k == 0 and flip is not None:
            rs[flip] = _flip(ekf.mounts[flip], rs[flip])
        if drop is not None and drop[1] <= t < drop[2]:
            rs.pop(drop[0], None)
        t_out.append(t)
        q_out.append(ekf.step(t, rs).q[idx])
    q_rts = np.array([e.q[idx] for e in ekf.smooth()]) if rts else None
    return np.array(t_out), np.array(q_out), list(ekf.reset_times), q_rts


@pytest.fixture(scope="module")
def good_start(bags: dict[str, Path]) -> tuple:
    """The standing start of held-out subject 08: the reference run (causal and smoothed)."""
    return _track(bags["08"], rts=True)


def _rms_against(good: tuple, t: np.ndarray, q: np.ndarray, lo: float,
                 hi: float = np.inf) -> np.ndarray:
    """Per-joint angle RMSE (deg) against the good start over ``lo <= t < hi``."""
    t_ref, q_ref = good[0], good[1]
    k = int(np.searchsorted(t_ref, t[0]))
    err = np.rad2deg(q - q_ref[k : k + len(t)])
    m = (t >= lo) & (t < hi)
    return np.sqrt(np.mean(err[m] ** 2, axis=0))


@pytest.fixture(scope="module")
def start_errors(bags: dict[str, Path], good_start: tuple) -> dict[float, tuple]:
    """Per phase (every 10 % of a stride into the walk): (RMSE from 1 s after the start,
    re-initialisations, the same RMSE for the RTS-smoothed runs).
    """
    t_ref, _, _, q_ref_rts = good_start
    out = {}
    for phase in np.round(np.arange(0.0, 1.0, 0.1), 1):
        t0 = 5.0 + phase * STRIDE
        t, q, resets, q_rts = _track(bags["08"], start=t0, rts=True)
        smooth = _rms_against((t_ref, q_ref_rts), t, q_rts, t0 + 1.0)
        out[phase] = (_rms_against(good_start, t, q, t0 + 1.0), resets, smooth)
        print(f"start at {t0:.2f} s: angle RMSE against the standing start "
              f"{np.round(out[phase][0], 2)} deg, smoothed {np.round(smooth, 2)} deg, "
              f"re-initialisations {resets}")
    return out


def test_standing_start_raises_no_alarm(good_start: tuple) -> None:
    """Held-out real walking never trips the innovation test (no false re-initialisation)."""
    assert good_start[2] == []


def test_start_mid_walk_does_not_lock(start_errors: dict[float, tuple]) -> None:
    """From every tenth of the cycle (held-out subject 08) each joint stays within
    ``LOCKED`` deg of the good start, with no re-initialisation needed.
    """
    assert max(float(r.max()) for r, _, _ in start_errors.values()) <= LOCKED
    assert all(resets == [] for _, resets, _ in start_errors.values())


def test_start_mid_walk_within_one_degree_offline(start_errors: dict[float, tuple]) -> None:
    """Offline (``sensors.smoother: rts``, both runs smoothed) a start at every tenth of the
    cycle is within the goal's 1 deg RMSE per joint of the standing start from 1 s after it:
    the backward pass carries the later samples to the start, so the first sample's error
    and the filter's settling are corrected. The causal runs of the same starts are up to
    1.8 deg off (the next test), so the bound tests the smoother.
    """
    assert max(float(s.max()) for _, _, s in start_errors.values()) <= 1.0


@pytest.mark.xfail(strict=True, reason="issue 18 open for the causal (live) filter: a late "
                   "start settles with the filter's own time constant (1.5-2 s); from 1 s after "
                   "it one joint is up to 1.8 deg RMSE from the standing start on subject 08 "
                   "(goal: 1 deg); only the offline smoother meets it")
def test_start_mid_walk_within_one_degree(start_errors: dict[float, tuple]) -> None:
    assert max(float(r.max()) for r, _, _ in start_errors.values()) <= 1.0


@pytest.mark.parametrize("seg", ["foot_r", "shank_l"])
def test_upside_down_start_is_detected_and_recovered(bags: dict[str, Path], good_start: tuple,
                                                     seg: str) -> None:
    """A start sample that puts a segment upside down locks the filter (the oracle that the
    test can fail: tens of degrees without re-initialisation); with it, the orientation
    innovations exceed the bound within one window, the filter restarts from the readings
    of that moment, and tracks as a late start does (within ``LOCKED``).
    """
    t0 = 5.0 + 0.5 * STRIDE
    t, q, resets, _ = _track(bags["08"], start=t0, flip=seg, reinit=False)
    locked = _rms_against(good_start, t, q, t0 + 1.0)
    t, q, resets, _ = _track(bags["08"], start=t0, flip=seg)
    fixed = _rms_against(good_start, t, q, t0 + 1.0)
    print(f"{seg} upside down at {t0:.2f} s: RMSE {np.round(locked, 1)} deg without, "
          f"{np.round(fixed, 2)} deg with re-initialisation {resets}")
    assert locked.max() > 2 * LOCKED
    assert [s for _, s in resets] == [seg]
    # one nis_window (0.5 s) to fill the mean, + 0.1 s: the next step's check (not derived)
    assert resets[0][0] - t0 <= 0.6
    assert fixed.max() <= LOCKED


@pytest.mark.parametrize("seg", ["pelvis", "thigh_r", "shank_r", "foot_r", "thigh_l",
                                 "shank_l", "foot_l"])
def test_half_second_dropout_of_one_sensor(bags: dict[str, Path], good_start: tuple,
                                           seg: str) -> None:
    """Each sensor silent for 0.5 s mid-walk: from 1 s after it returns every joint is
    within 1 deg RMSE of the undisturbed run (the goal's bound), with no re-initialisation.
    """
    t, q, resets, _ = _track(bags["08"], drop=(seg, 8.0, 8.5))
    after = _rms_against(good_start, t, q, 9.5)
    during = _rms_against(good_start, t, q, 8.0, 8.5)
    print(f"{seg} silent 8.0-8.5 s: RMSE {np.round(during, 1)} deg during, "
          f"{np.round(after, 2)} deg from 1 s after; re-initialisations {resets}")
    assert after.max() <= 1.0
    assert resets == []


def _imu_message(t: float, r: ImuReading) -> object:
    from sensor_msgs.msg import Imu

    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(round(t * 1e9), 1_000_000_000)
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = map(float, r.gyro)
    m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = map(
        float, r.accel)
    if r.orientation is None:
        m.orientation_covariance[0] = -1.0
    else:
        o = m.orientation
        o.x, o.y, o.z, o.w = map(float, r.orientation)
    return m


def test_live_node_publishes_the_reinitialisation(bags: dict[str, Path],
                                                  rclpy_context: object) -> None:
    """The joint-state node fed the upside-down start (real rclpy messages, its own
    callbacks) says so in ``/diagnostics``: WARN, one re-initialisation, which sensor.
    """
    pytest.importorskip("rclpy")
    from exo_ros import params
    from exo_ros.diagnostics import WARN
    from exo_ros.joint_state_node import JointStateNode

    bag = bags["08"]
    raw = params.read_yaml(str(bag) + ".yaml")
    cfg = load_config(str(bag) + ".yaml")
    trial = load_trial(bag, cfg)
    assert trial.sensors is not None
    node = JointStateNode(raw, context=rclpy_context)
    try:
        steps = [s for s in trial.sensors.steps if 5.6 <= s[0] < 6.8]
        for k, (t, rs) in enumerate(steps):
            for seg, r in rs.items():
                reading = _flip(trial.sensors.mounts[seg], r) if k == 0 and seg == "foot_r" else r
                node.on_imu(seg, _imu_message(t, reading))
        node._fuse(node.imu_steps.flush())  # the last, still pending step
        health = node.publish_diagnostics().status[1]
        values = {kv.key: kv.value for kv in health.values}
        print(health.message, values)
        assert health.level == bytes([WARN])
        assert values["re-initialisations"] == "1"
        assert values["last re-initialisation sensor"] == "foot_r"
        assert "re-initialisation" in health.message
        assert float(values["innovation NIS/dof foot_r"]) < node.estimator.settings.nis_bound
    finally:
        node.destroy_node()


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
    # 0.5 deg: half the 1 deg goal, a threshold, not derived (regression guard,
    # docs/testing.md)
    assert rms[1] <= 0.5 < rms[0]



@pytest.fixture(scope="module")
def accel_reports(bags: dict[str, Path], reports: dict) -> dict[str, tuple[dict, dict]]:
    """(``grf.total_force: accelerometers_vertical``, the dynamics' total) figures per
    subject, the importer's settings otherwise.
    """
    out = {}
    for sub, bag in bags.items():
        cfg = load_config(str(bag) + ".yaml")
        acc = replace(cfg, grf=replace(cfg.grf, total_force="accelerometers_vertical"))
        rep = cw.evaluate(bag, acc)
        print(cw.table_row(rep))
        out[sub] = (rep.figures, reports[sub][0].figures)
    return out


def test_accelerometer_total_force_on_real_walks(accel_reports: dict) -> None:
    """The total vertical force from the accelerometers instead of the doubly differentiated
    kinematics. Development subject 01 (12 s): the per-foot vertical RMSE, mean of both
    feet, drops by 0.24 % BW (6.52 -> 6.29); asserted at least 0.1. Held-out 08: it moves by
    +0.05 % BW (6.38 -> 6.43, no gain), asserted within 0.2 either way. On both, the fore-aft
    force (Fx stays the dynamics') and the hip/knee torques stay within 0.05 % BW and
    0.01 N m/kg of the dynamics' (measured: up to 0.04 and 0.01). All four figures are
    regression guards (docs/testing.md): measured + a chosen margin, nothing derived.
    """
    def vert(f: dict) -> float:
        return float(np.mean([f[f"vertical_rmse_bw_{s}"] for s in "rl"]))

    for sub, (acc, dyn) in sorted(accel_reports.items()):
        print(f"\nsub{sub}: vertical RMSE {vert(dyn):.3f} -> {vert(acc):.3f} % BW; total "
              f"vertical r {dyn['total_vertical_r']:.3f} -> {acc['total_vertical_r']:.3f}")
        for s in "rl":
            assert abs(acc[f"fore_aft_rmse_bw_{s}"] - dyn[f"fore_aft_rmse_bw_{s}"]) < 0.05
        for j in cw.HIP_KNEE:
            assert abs(acc[f"tau_rmse_nmkg_{j}"] - dyn[f"tau_rmse_nmkg_{j}"]) < 0.01
    acc, dyn = accel_reports["01"]
    assert vert(acc) < vert(dyn) - 0.1
    acc, dyn = accel_reports["08"]
    assert abs(vert(acc) - vert(dyn)) < 0.2


def test_process_with_the_accelerometer_total_force(bags: dict[str, Path]) -> None:
    """``exo process``'s path (``process_trial``) with ``grf.total_force:
    accelerometers_vertical``: every frame of every sensor feeds its segment, and says so.
    """
    cfg = load_config(str(bags["01"]) + ".yaml")
    cfg = replace(cfg, grf=replace(cfg.grf, source="estimated",
                                   total_force="accelerometers_vertical"))
    res = process_trial(load_trial(bags["01"], cfg), cfg)
    (note,) = [n for n in res.notes if n.startswith("grf.total_force")]
    assert "pelvis 100 %" in note
    assert "foot_l 100 %" in note
    assert np.isfinite(res.tau[200:]).all()
    fz = np.array([sum(ld.force[2] for ld in f.values()) for f in res.wearable.loads])
    # over whole strides the mean vertical force is body weight; 5 % is not derived (the
    # 12 s with the standing start are not whole strides; foot_l's accelerometer reads 12.1)
    assert abs(np.mean(fz) / (66.7 * 9.81) - 1.0) < 0.05
