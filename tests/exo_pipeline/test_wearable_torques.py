"""Torques without plates on synthetic treadmill walks at 3, 5 and 7 km/h (issue 8).

Trials are sampled in memory (``exo_sim.walk``): 8 s at 100 Hz, 65 kg, 1.78 m.
Kinematic paths: (a) the exact coordinates; (b) measured angles with 0.5 deg / 1 mm white
noise (``exo synth``'s defaults) through the pipeline's RTS smoother; (c) seven IMUs at
200 Hz with white noise and a constant bias per axis (``ImuNoise()``, as ``exo synth``)
through the chain EKF, offline and with the live causal contact plan. Contact is detected from
the estimated kinematics (foot-kinematics events), never from the synthetic's timing; the
double-support split is the default ``vpp`` (the synthetic's own assumption, see below) and
Ren et al. (2008)'s STA. "Plate-based" is
the same kinematics with the synthetic's true foot loads (exact plates). Phases for the
tables come from the true contact timing. ``pytest -s`` prints the report tables.
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exo_core.names import COORDINATES
from exo_dynamics.anthropometry import make_subject
from exo_dynamics.inverse_dynamics import rnea_with_loads
from exo_dynamics.model import Biped, build_biped
from exo_io.config import ConfigError, parse_config
from exo_pipeline import wearable_torques as wt
from exo_pipeline.offline import Trial, estimate_states
from exo_pipeline.steps import InputStats
from exo_sensors.joint_filter import Estimate
from exo_sim.gait_reference import normal_gait
from exo_sim.walk import sample_trial, treadmill_kinematics
from exo_sim.walk_bag import SynthSettings, synth_config

MASS = 65.0
DURATION, RATE = 8.0, 100.0
SPEEDS = (3.0, 5.0, 7.0)
HIP_KNEE = [COORDINATES.index(j) for j in ("hip_r", "knee_r", "hip_l", "knee_l")]
SKIP = 0.6  # s at each end: filter and event start-up


@cache
def _biped() -> Biped:
    return build_biped(make_subject(MASS, 1.78))


@cache
def walk(speed: float) -> dict:
    """Truth of one trial: samples, pattern, true phases per frame."""
    b = _biped()
    pattern = normal_gait(speed, 1.78)
    kin = treadmill_kinematics(b, pattern)
    t = np.arange(round(DURATION * RATE)) / RATE
    samples = sample_trial(b, kin, t)
    stance = {f: pattern.in_stance(t, s) for f, s in (("foot_r", "r"), ("foot_l", "l"))}
    return {"t": t, "samples": samples, "pattern": pattern, "stance": stance, "kin": kin}


def imu_estimates(speed: float, smoother: str = "none") -> list[Estimate]:
    """Seven IMUs (gyro + accelerometer, 200 Hz, exo synth's noise and per-axis bias:
    ``ImuNoise()``) through the chain EKF with config/imu_walk.yaml's settings (and
    ``sensors.smoother``), at the trial's 100 Hz frames.
    """
    from exo_io.config import load_config
    from exo_msgs_py import topics
    from exo_pipeline.sensor_inputs import ImuTrial, parse_sensors
    from exo_sensors.imu_model import ImuReading, default_mounts
    from exo_sim.imu import ImuNoise, simulate_imus

    b, w = _biped(), walk(speed)
    mounts = default_mounts(b, topics.IMU_SEGMENTS)
    rng = np.random.default_rng(10 + int(speed))
    imu = simulate_imus(b, w["kin"], mounts, DURATION, 2 * RATE, ImuNoise(), rng)
    segs = list(enumerate(imu.segments))
    steps = [
        (float(tk), {seg: ImuReading(imu.gyro[k, i], imu.accel[k, i]) for i, seg in segs})
        for k, tk in enumerate(imu.t)
    ]
    root = Path(__file__).resolve().parents[2]
    raw = {**load_config(root / "config" / "imu_walk.yaml").sensors, "smoother": smoother}
    sensors = parse_sensors(raw)
    ests, _ = ImuTrial(steps, sensors, mounts).estimate(b)
    out = ests[::2]
    assert np.allclose([e.t for e in out], w["t"])
    return out


@cache
def run(speed: float, path: str, rule: str = "vpp", live: bool = False) -> dict:
    """Estimated, plate-based and true torques for one speed, kinematic path and rule;
    ``live``: the causal step the live nodes run (else the offline hindsight plan).
    """
    b = _biped()
    w = walk(speed)
    smp, t = w["samples"], w["t"]
    if path == "true":
        zero = np.zeros(9)
        ests = [Estimate(s.t, s.q, s.qd, s.qdd, zero, zero, zero) for s in smp]
    elif path == "imu":
        ests = imu_estimates(speed)
    elif path == "imu_rts":  # offline: the EKF plus its RTS pass (sensors.smoother: rts)
        ests = imu_estimates(speed, "rts")
    else:
        rng = np.random.default_rng(int(speed))
        scale = np.array([1e-3] * 2 + [np.deg2rad(0.5)] * 7)
        z = np.array([s.q for s in smp]) + rng.normal(size=(t.size, 9)) * scale
        cfg = parse_config(synth_config(SynthSettings(), filter=path))
        ests, _ = estimate_states(Trial(t, z, None, {}, InputStats()), cfg)
    plate = np.array(
        [
            b.from_pin(
                rnea_with_loads(
                    b, b.to_pin(e.q), b.to_pin(e.qd), b.to_pin(e.qdd),
                    {f: ld.wrench for f, ld in s.loads.items()},
                )
            )
            for e, s in zip(ests, smp, strict=True)
        ]
    )
    if live:
        res = wt.estimate_torques_causal(b, ests, rule)
    else:
        res = wt.estimate_torques(b, ests, plate, rule)
    truth = np.array([s.tau for s in smp])
    keep = (t > SKIP) & (t < DURATION - SKIP)
    st = w["stance"]
    ds = st["foot_r"] & st["foot_l"]
    both = np.ones((t.size, 4), bool)
    own = np.column_stack([st["foot_r"], st["foot_r"], st["foot_l"], st["foot_l"]])
    phases = {  # (frames, 4) masks over hip_r, knee_r, hip_l, knee_l
        "all": keep[:, None] & both,
        "stance": keep[:, None] & own,  # a leg's joints while its foot is in stance
        "swing": keep[:, None] & ~own,
        "single": (keep & ~ds)[:, None] & both,
        "double": (keep & ds)[:, None] & both,
    }
    return {
        "res": res, "truth": truth, "plate": plate, "phases": phases, "keep": keep, "ds": ds,
        "ests": ests,
    }


def rmse_per_kg(err: np.ndarray, mask: np.ndarray) -> float:
    """RMS of hip/knee errors (both legs) over ``mask`` (frames, 4), per kg."""
    return float(np.sqrt(np.mean(err[:, HIP_KNEE][mask] ** 2)) / MASS)


@pytest.mark.slow
def test_single_support_exact_with_true_kinematics() -> None:
    """Single support needs no assumption: exact to round-off with exact kinematics."""
    r = run(5.0, "true")
    # frames in single support both truly and by the detected contact plan
    plan_ss = np.array([not s.double for s in r["res"].support])
    err = r["res"].tau - r["truth"]
    assert rmse_per_kg(err, r["phases"]["single"] & plan_ss[:, None]) < 1e-9
    assert np.abs(r["res"].tau[:, :3]).max() < 1e-6  # no pelvis residual by construction


@pytest.mark.slow
@pytest.mark.parametrize("speed", SPEEDS)
def test_rmse_table(speed: float) -> None:
    """Hip/knee torque RMSE per phase against truth (N m/kg), printed; bounds below."""
    phases = run(speed, "true")["phases"]
    print(f"\n{speed:.0f} km/h  path rule        " + "  ".join(f"{p:>9}" for p in phases))
    out = {}
    variants = [(path, rule, live) for rule in ("vpp", "ren")
                for path, live in (("true", False), ("rts", False), ("imu", False), ("imu", True),
                                   ("imu_rts", False))]
    variants += [("true", "ren_vertical", False)] * (speed == 5.0)
    if not os.environ.get("EXO_WEARABLE_TABLE"):  # the asserted rows only; =1 prints them all
        variants = [v for v in variants if (v[0], v[1] + " live" * v[2]) in CLAIMS]
    for path, rule, live in variants:
        r = run(speed, path, rule, live)
        err = r["res"].tau - r["truth"]
        row = {p: rmse_per_kg(err, m) for p, m in r["phases"].items()}
        name = rule + " live" * live
        out[path, name] = row
        pe = r["plate"] - r["truth"]
        plate = {p: rmse_per_kg(pe, m) for p, m in r["phases"].items()}
        print(f"{'':9}{path:>5} {name:<12}" + "  ".join(f"{v:9.3f}" for v in row.values()))
        if rule == "ren" and not live:
            cells = "  ".join(f"{v:9.3f}" for v in plate.values())
            print(f"{'':9}{path:>5} {'plates':<12}" + cells)
    for (path, name), bounds in CLAIMS.items():
        for phase, bound in bounds.items():
            assert out[path, name][phase] < bound, (path, name, phase, out[path, name][phase])


# Only bounds with a reason are asserted; every other row is printed for the report.
# * Exact kinematics ("true"): single support needs no assumption and swing no ground
#   reaction, so both are exact where the detected contact plan agrees with the truth
#   (test_single_support_exact_with_true_kinematics); frames next to a contact change are
#   off by the plan's timing. In double support the truth is a smoothstep vertical share
#   with each foot's force directed from its centre of pressure to the centre of mass: the
#   default "vpp" makes the same assumption (chosen because it fits OpenSim's real
#   subject01 best, see tests/validation), so its error there is only the contact timing
#   and the COP placement, and the synthetic does not validate the rule itself. Ren's STA
#   rows measure the disagreement between the two rules: reported, not bounded. Exact
#   kinematics with the rule the truth shares must meet the goal below in every phase, or
#   the sensor paths would have no room left.
# * Seven IMUs through the chain EKF and its RTS pass ("imu_rts", the offline path): the
#   goal of issue 8, 0.08 N m/kg at hip and knee, in every phase and at every speed.
# * The causal IMU path and the noisy-angle path ("rts": 0.5 deg / 1 mm through the RTS
#   smoother, twice differentiated) have no stated requirement here: printed only (the
#   per-joint goal check below states which of them meets the goal at 5 km/h).
GOAL = 0.08  # N m/kg, issue 8
_ALL_PHASES = ("all", "stance", "swing", "single", "double")
CLAIMS = {
    ("true", "vpp"): dict.fromkeys(_ALL_PHASES, GOAL),
    ("imu_rts", "vpp"): dict.fromkeys(_ALL_PHASES, GOAL),
}


@pytest.mark.slow
def test_goal_per_joint_at_5kmh() -> None:
    """The issue's goal, 0.08 N m/kg at hip and at knee at 5 km/h over the whole cycle, per
    joint (both legs): met offline with the IMU EKF and its RTS pass (measured hip 0.029,
    knee 0.058); the causal EKF (live, or offline without the smoother) misses it at the knee
    (0.095: its kinematic error, 0.065 even with exact plates). Printed for all three.
    """
    cols = {j: [COORDINATES.index(f"{j}_{s}") for s in "rl"] for j in ("hip", "knee")}
    out = {}
    for path, live in (("imu_rts", False), ("imu", False), ("imu", True)):
        r = run(5.0, path, "vpp", live)
        err, m = r["res"].tau - r["truth"], r["phases"]["all"][:, 0]
        out[path, live] = {
            j: float(np.sqrt(np.mean(err[m][:, c] ** 2)) / MASS) for j, c in cols.items()
        }
        print(f"\n5 km/h {path}{' live' * live}: " + ", ".join(
            f"{j} {v:.3f}" for j, v in out[path, live].items()) + " N m/kg")
    assert out["imu_rts", False]["hip"] <= 0.08
    assert out["imu_rts", False]["knee"] <= 0.08


def foot_force(samples: list, foot: str) -> np.ndarray:
    """True (Fx, Fz) on a foot per frame (zero in swing)."""
    return np.array(
        [s.loads[foot].force[[0, 2]] if foot in s.loads else np.zeros(2) for s in samples]
    )


def predicted_wrench_std(ests: list[Estimate], state_variance: Any) -> np.ndarray:
    """Per frame, the std (Fx, Fz, single-support COP -My/Fz) that the smoother's posterior
    variances of q, qd, qdd predict for the total ground wrench of the kinematics, linearised
    by central differences of ``frame_wrench`` (independent of its analytic variance), the
    coordinates taken as independent (``state_variance`` of tests/conftest.py).
    """
    from exo_dynamics.ground_reaction import frame_wrench

    b = _biped()

    def wrench(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        w = frame_wrench(b, q, qd, qdd)[1]
        return np.array([w[0], w[1], -w[2] / w[1]])

    return np.sqrt(np.array([state_variance(e, wrench) for e in ests]).reshape(len(ests), 3))


def sampling_allowance(err: np.ndarray) -> float:
    """1 + 2 sd of an RMS estimated from ``err``: relative sd 1 / sqrt(2 N_eff), N_eff the
    number of independent squared errors (N / (1 + 2 sum rho_k^2) over the lags until the
    error's autocorrelation first falls to zero).
    """
    e = err - err.mean()
    n = e.size
    rho = np.correlate(e, e, "full")[n - 1:] / np.dot(e, e)
    lags = int(np.argmax(rho <= 0.0)) or n
    n_eff = n / (1.0 + 2.0 * float(np.sum(rho[1:lags] ** 2)))
    return 1.0 + 2.0 / np.sqrt(2.0 * n_eff)


@pytest.mark.slow
@pytest.mark.parametrize("speed", SPEEDS)
def test_ground_reaction_accuracy(speed: float, state_variance: Any) -> None:
    """Estimated vs true ground reaction (measured-angle path): total Fx, Fz; per-foot Fz
    in single and double support; COP in single support (N, m), printed and bounded.
    """
    r = run(speed, "rts")
    res, smp, keep, ds = r["res"], walk(speed)["samples"], r["keep"], r["ds"]
    true_total = foot_force(smp, "foot_r") + foot_force(smp, "foot_l")
    err_total = res.wrench[keep, :2] - true_total[keep]
    tot = np.sqrt(np.mean(err_total**2, axis=0))
    est = {f: np.array([ld[f].force[[0, 2]] if f in ld else np.zeros(2) for ld in res.loads])
           for f in ("foot_r", "foot_l")}
    foot_err = np.concatenate([est[f] - foot_force(smp, f) for f in est])
    both = np.concatenate([keep & ~ds, keep & ~ds]), np.concatenate([keep & ds, keep & ds])
    fz_ss, fz_ds = (float(np.sqrt(np.mean(foot_err[m, 1] ** 2))) for m in both)
    fx_ds = float(np.sqrt(np.mean(foot_err[both[1], 0] ** 2)))
    cop_err, cop_k = [], []
    for k in np.flatnonzero(keep & ~ds):
        ((foot, true_ld),) = smp[k].loads.items()
        if foot in res.loads[k] and true_ld.force[2] > 0.2 * MASS * 9.81:
            cop_err.append(res.loads[k][foot].cop[0] - true_ld.cop[0])
            cop_k.append(k)
    cop = float(np.sqrt(np.mean(np.square(cop_err))))
    # Reasoned bounds: total and single support carry no split assumption, so their error is
    # the kinematic error alone: the RMS of the std the smoother's posterior predicts (0.5 deg
    # / 1 mm through RTS), times the 2-sigma sampling allowance of an RMS over this trial
    # (x1.10-1.12; needed at 7 km/h, where the error is 7-11 % above the predicted std: the
    # constant-acceleration model's lag, which the posterior does not carry).
    std = predicted_wrench_std(r["ests"], state_variance)
    pred = np.sqrt(np.mean(std[keep, :2] ** 2, axis=0))
    allow = [sampling_allowance(err_total[:, i]) for i in range(2)]
    # fz_ss pools both feet: the unloaded foot's half of the rows carries zero force and error
    pred_ss = float(np.sqrt(np.mean(std[keep & ~ds, 1] ** 2) / 2))
    pred_cop = float(np.sqrt(np.mean(std[cop_k, 2] ** 2)))  # the COP is clipped to the foot
    print(f"\n{speed:.0f} km/h GRF RMSE: total Fx {tot[0]:.1f} N (predicted {pred[0]:.1f} x "
          f"{allow[0]:.2f}), Fz {tot[1]:.1f} N ({pred[1]:.1f} x {allow[1]:.2f}); per foot "
          f"Fz single {fz_ss:.1f} N ({pred_ss:.1f}), double {fz_ds:.1f} N, Fx double "
          f"{fx_ds:.1f} N; COP single {cop * 1000:.0f} mm ({pred_cop * 1000:.0f})")
    assert tot[0] <= pred[0] * allow[0]
    assert tot[1] <= pred[1] * allow[1]
    assert fz_ss <= pred_ss * allow[1]
    assert cop <= pred_cop
    # Regression guards (not derived; see docs/testing.md): measured on 3086b96 (2026-12-17)
    # total 25-33 N, Fz single 10-15 N, COP 65-83 mm (kept where tighter than the above);
    # double support with the default split Fz 19-42 N, Fx 15-29 N: bounds about 25 % above
    # the largest, a margin chosen, not a noise level (the run is seeded; Ren's STA gave
    # 91-163 N and 51-122 N before the heel-strike delay). The split's own error has no
    # derivation here: the synthetic shares its assumption (see CLAIMS).
    assert max(tot) < 45
    assert fz_ss < 30
    assert fz_ds < 55
    assert fx_ds < 37
    assert cop < 0.1


@pytest.mark.slow
@pytest.mark.parametrize("speed", SPEEDS)
def test_plates_agree_and_uncertainty_covers(speed: float) -> None:
    """Estimated vs plate-based torques on the same kinematics (printed), and the published
    std covers the single-support error (>= 90 % within 2 sigma).
    """
    r = run(speed, "rts")
    res = r["res"]
    d = res.tau - r["plate"]
    agree = {p: rmse_per_kg(d, m) for p, m in r["phases"].items()}
    err = (res.tau - r["truth"])[:, HIP_KNEE]
    std = res.tau_std[:, HIP_KNEE]
    cover = {p: float(np.mean(np.abs(err[m]) < 2 * std[m])) for p, m in r["phases"].items()}
    print(f"\n{speed:.0f} km/h est - plates N m/kg: "
          + ", ".join(f"{p} {v:.3f}" for p, v in agree.items())
          + "\n       2-sigma coverage: " + ", ".join(f"{p} {v:.2f}" for p, v in cover.items())
          + f"\n       mean std N m: single {std[r['phases']['single']].mean():.1f}, "
          f"double {std[r['phases']['double']].mean():.1f}")
    # a calibrated std's 2-sigma band covers 95.4 % of a Gaussian error, less only if the std
    # is overconfident (were > 0.9)
    assert cover["single"] >= 0.95
    assert cover["double"] >= 0.95
    # a swing leg's torques need no ground reaction: only frames with a wrong contact plan
    # differ (measured below 0.0005 N m/kg; a load on the swinging foot gives > 0.1)
    assert agree["swing"] < 0.01


@pytest.mark.slow
def test_exo_process_estimated_bag(tmp_path: object) -> None:
    """``exo process`` with ``grf: {source: estimated}`` on a 4 s bag that also has plates:
    torques close to truth in single support, std topic and foot loads in the output bag.
    """
    from pathlib import Path

    from exo_cli.main import truth_rmse
    from exo_io.bagio import read_bag
    from exo_pipeline.offline import process_bag
    from exo_sim.walk_bag import write_synthetic

    tmp = Path(str(tmp_path))
    s = SynthSettings(duration=4.0)
    write_synthetic(tmp / "in", s)
    raw = synth_config(s, filter="rts")
    raw["grf"] = {"source": "estimated"}
    res = process_bag(tmp / "in", parse_config(raw), tmp / "out", show_progress=False)
    assert res.wearable is not None
    rmse = truth_rmse(tmp / "in", res)
    assert rmse is not None
    worst = max(rmse[j] for j in ("hip_r", "knee_r", "hip_l", "knee_l")) / MASS
    std = res.wearable.tau_std
    claimed = {j: float(np.sqrt(np.nanmean(std[:, COORDINATES.index(j)] ** 2)))
               for j in ("hip_r", "knee_r", "hip_l", "knee_l")}
    print(f"\nexo process, estimated GRF, 4 s bag: worst hip/knee RMSE {worst:.3f} N m/kg; "
          "RMSE / RMS of the published std N m: "
          + ", ".join(f"{j} {rmse[j]:.2f} / {claimed[j]:.2f}" for j in claimed))
    # Reasoned bound: no worse than the torque std the estimate publishes with it (its
    # kinematic and ground-reaction-model parts). Regression guard (docs/testing.md): the
    # older 0.45 N m/kg, measured 0.356 + 25 % (a chosen margin; the bag is seeded), kept
    # where it is tighter.
    assert all(rmse[j] <= claimed[j] for j in claimed), (rmse, claimed)
    assert worst < 0.45
    assert any("estimated vs plate-based" in n for n in res.notes)
    counts: dict[str, int] = {}
    for m in read_bag(tmp / "out", [wt.UNCERTAINTY_TOPIC, "/exo/ground_reaction/foot_r"]):
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if m.topic == wt.UNCERTAINTY_TOPIC:
            assert np.all(np.isfinite(m.msg.effort))
    assert counts[wt.UNCERTAINTY_TOPIC] == res.frames
    assert counts["/exo/ground_reaction/foot_r"] == res.frames


@pytest.mark.slow
def test_imu_bag_source_agnostic(state_variance: Any) -> None:
    """The colleague's IMU path (bags/imu_walk_5kmh, chain EKF) feeds the same estimator:
    ground reaction and single-support torques against the bag's truth.
    """
    from dataclasses import replace
    from pathlib import Path

    from exo_io.bagio import read_bag
    from exo_io.config import GrfSettings, load_config
    from exo_msgs_py import topics
    from exo_pipeline.offline import process_bag

    root = Path(__file__).resolve().parents[2]
    bag, cfg_path = root / "bags" / "imu_walk_5kmh", root / "config" / "imu_walk.yaml"
    if not bag.exists():
        pytest.skip("bags/imu_walk_5kmh missing")
    cfg = load_config(cfg_path)
    res = process_bag(bag, replace(cfg, grf=GrfSettings(source="estimated")), show_progress=False)
    truth = {}
    for m in read_bag(bag, [topics.TRUTH_JOINT_TORQUES]):
        names = list(m.msg.name)
        truth[round(m.stamp, 6)] = np.array([m.msg.effort[names.index(c)] for c in COORDINATES])
    t = np.array([e.t for e in res.estimates])
    have = np.array([round(x, 6) in truth for x in t]) & (t > SKIP) & (t < t[-1] - SKIP)
    err = res.tau[have] - np.array([truth[round(x, 6)] for x in t[have]])
    fz = np.array([[ld[f].force[2] if f in ld else 0.0 for f in ("foot_r", "foot_l")]
                   for ld in res.loads])[have]  # the bag's plates, for the phases only
    single = (fz > 20).sum(axis=1) == 1
    m_all, m_ss = np.ones((have.sum(), 4), bool), np.repeat(single[:, None], 4, axis=1)
    total = fz.sum(axis=1)
    fz_err = float(np.sqrt(np.mean((res.wearable.wrench[have, 1] - total) ** 2)))
    row = (rmse_per_kg(err, m_all), rmse_per_kg(err, m_ss))
    print(f"\nIMU 5 km/h: hip/knee RMSE all {row[0]:.3f}, single {row[1]:.3f} N m/kg; "
          f"total Fz RMSE {fz_err:.1f} N")
    std = predicted_wrench_std([res.estimates[k] for k in np.flatnonzero(have)],
                               state_variance)
    fz_err_series = res.wearable.wrench[have, 1] - total
    pred = float(np.sqrt(np.mean(std[:, 1] ** 2))) * sampling_allowance(fz_err_series)
    print(f"  total Fz predicted by the chain EKF's posterior: {pred:.1f} N (with allowance)")
    # hip/knee: issue 8's goal (GOAL); the synthetic shares the vpp assumption (see CLAIMS),
    # so this is the kinematic and timing error, not a validation of the split. Total Fz:
    # no more than the EKF's posterior predicts (as test_ground_reaction_accuracy).
    # Regression guard (docs/testing.md): 5 N, set above a previous run's 3.2 N, kept.
    assert row[0] < GOAL
    assert row[1] < GOAL
    assert fz_err <= pred
    assert fz_err < 5.0


def test_config_grf_source() -> None:
    """grf.source, grf.split and grf.heel_strike_delay are validated."""
    base = synth_config(SynthSettings())
    assert parse_config({**base, "grf": {"source": "estimated"}}).grf.source == "estimated"
    with pytest.raises(ConfigError):
        parse_config({**base, "grf": {"source": "guess"}})
    with pytest.raises(ConfigError, match="heel_strike_delay"):
        parse_config({**base, "grf": {"source": "estimated", "heel_strike_delay": -0.01}})
    assert parse_config({**base, "grf": {"heel_strike_delay": 0.0}}).grf.heel_strike_delay == 0


def test_heel_strike_delay_moves_kinematic_strikes_only() -> None:
    """The contact starts ``HS_DELAY`` after a foot-kinematics heel strike; plate and gyro
    events and toe offs are taken at their time.
    """
    from exo_sensors import gait_events as ge

    def ev(kind: str, source: str) -> ge.GaitEvent:
        return ge.GaitEvent("right", kind, 1.0, 1.02, source)

    assert wt.contact_time(ev(ge.HEEL_STRIKE, ge.SOURCE_KINEMATICS)) == 1.0 + wt.HS_DELAY
    assert wt.contact_time(ev(ge.HEEL_STRIKE, ge.SOURCE_KINEMATICS), 0.0) == 1.0
    for kind, source in ((ge.TOE_OFF, ge.SOURCE_KINEMATICS), (ge.HEEL_STRIKE, ge.SOURCE_IMU),
                         (ge.HEEL_STRIKE, ge.SOURCE_FORCEPLATE)):  # fmt: skip
        assert wt.contact_time(ev(kind, source)) == 1.0


def test_model_error_levers_are_the_inverse_dynamics_sensitivities() -> None:
    """The load-error std of each leg joint equals the torque change, through the inverse
    dynamics (an independent formulation), of moving that foot's COP by ``cop_m``, or of
    adding ``fore_aft_bw`` or ``vertical_bw`` of body weight to its force.
    """
    from exo_dynamics.contact import FootLoad

    biped = build_biped(make_subject(70.0, 1.75))
    q = np.zeros(len(COORDINATES))
    q[COORDINATES.index("hip_r")], q[COORDINATES.index("knee_r")] = 0.3, 0.5
    q[COORDINATES.index("ankle_r")], q[COORDINATES.index("pelvis_z")] = -0.1, 0.9
    load = FootLoad(np.array([60.0, 0.0, 650.0]), np.array([0.15, -0.1, 0.0]))
    bw = float(np.sum([i.mass for i in biped.model.inertias])) * 9.81
    zero = np.zeros(len(COORDINATES))

    def tau(ld: FootLoad) -> np.ndarray:
        pq = biped.to_pin(q)
        return biped.from_pin(rnea_with_loads(biped, pq, pq * 0, pq * 0, {"foot_r": ld.wrench}))

    base = tau(load)
    shifts = {
        "cop": FootLoad(load.force, load.cop + np.array([0.03, 0.0, 0.0])),
        "fore_aft": FootLoad(load.force + np.array([0.05 * bw, 0.0, 0.0]), load.cop),
        "vertical": FootLoad(load.force + np.array([0.0, 0.0, 0.08 * bw]), load.cop),
    }
    errors = {"cop": wt.LoadError(cop_m=0.03), "fore_aft": wt.LoadError(fore_aft_bw=0.05),
              "vertical": wt.LoadError(vertical_bw=0.08)}
    for name, moved in shifts.items():
        std = wt.model_error_std(biped, q[None], [{"foot_r": load}], errors[name])[0]
        for j in ("hip_r", "knee_r", "ankle_r"):
            i = COORDINATES.index(j)
            # the torques are linear in the load: round-off
            assert std[i] == pytest.approx(abs(tau(moved)[i] - base[i]), rel=1e-6, abs=1e-9), (
                name, j)
        assert np.all(std[[COORDINATES.index(j) for j in ("hip_l", "knee_l", "ankle_l")]]
                      == zero[:3])


def test_trust_flags_name_implausible_ground_reactions() -> None:
    """Each flag fires on the fault it names and on nothing else: a stride-mean vertical
    force 30 % below body weight (the physical oracle: over a stride it must average one
    body weight), a pulling frame, a double support held for 0.5 s.
    """
    from exo_dynamics.ground_reaction import Support
    from exo_sensors.imu_model import GRAVITY

    mass, rate = 70.0, 100.0
    t = np.arange(0.0, 6.0, 1.0 / rate)
    bw = mass * GRAVITY
    fz = bw * (1.0 + 0.3 * np.sin(2 * np.pi * t / 0.6))  # two bumps a 1.2-s stride
    fz[t >= 4.0] *= 0.7  # the last 2 s: kinematics that lose 30 % of the weight
    fz[150] = -5.0
    wrench = np.column_stack([np.zeros_like(t), fz, np.zeros_like(t)])
    double = (t >= 1.0) & (t < 1.5)
    support = [Support(("foot_r", "foot_l") if d else ("foot_r",)) for d in double]
    flags = wt.trust_flags(t, wrench, support, mass)
    vertical, pulling, long_ds = (flags[r] for r in wt.TRUST_REASONS)
    assert not vertical[t < 3.0].any()
    assert vertical[t >= 4.7].all()
    assert np.flatnonzero(pulling).tolist() == [150]
    assert not long_ds[t < 1.395].any()  # the frame at 0.4 s is the boundary
    assert long_ds[(t > 1.41) & (t < 1.5)].all()
    assert not long_ds[t >= 1.5].any()
