"""Wearable path on real treadmill walks (CapacitiveSensingDataset subset): IMUs alone
against the split belts.

For one bag written by ``exo import opensense`` (eight Xsens IMUs, two belts) and its
config: the chain EKF's joint states, the ground reaction estimated without the belts, and
the torques; measured against the belts (per-foot vertical and fore-aft force, centre of
pressure in single support, heel strike and toe off from the belt force) and against the
plate-based torques with the same IMU kinematics.

The belts are in the lab while the model's pelvis stays near x = 0, and the subject drifts
fore-aft on the treadmill. The reference therefore moves the belts' centre of pressure by
``drift(t)``: the two-stride moving average of the total centre of pressure minus that of
the model's centre of mass (over a stride the mean COP lies under the mean COM). Only this
slow term is taken from the belts; the COP's course under each foot is left as measured.
The IMU-belt sync offset is the lag that best aligns the total vertical force from the IMU
kinematics with the belts' (cross-correlation, whole trial).

Run: ``python -m validation.capacitive_walk BAG [BAG ...]`` (each with ``BAG.yaml``).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from exo_core.names import COORDINATES, JOINTS
from exo_dynamics.contact import FootLoad, plate_load
from exo_dynamics.ground_reaction import frame_kinematics
from exo_dynamics.inverse_dynamics import rnea_with_loads
from exo_dynamics.model import Biped, center_of_mass
from exo_io.config import PipelineConfig, load_config
from exo_pipeline import wearable_torques
from exo_pipeline.offline import estimate_states, load_trial
from exo_sensors import gait_events as ge
from exo_sensors.imu_model import GRAVITY
from exo_sensors.joint_filter import Estimate

BELTS = {"foot_r": "belt_r", "foot_l": "belt_l"}
CONTACT_N = 20.0  # belt force onset / offset level, N (as the plate detector)
HIP_KNEE = ("hip_r", "knee_r", "hip_l", "knee_l")


@dataclass
class BeltSeries:
    """Measured load per foot at the kinematic stamps: force (T, 3), COP (T, 3), world."""

    force: dict[str, np.ndarray]
    cop: dict[str, np.ndarray]


@dataclass
class TrialReport:
    """Figures of one trial (forces in % body weight, COP in cm, times in ms)."""

    name: str
    sync_lag_ms: float
    figures: dict[str, float] = field(default_factory=dict)


def belt_series(trial: object, t: np.ndarray, cfg: PipelineConfig) -> BeltSeries:
    """Belt force and COP per foot at stamps ``t`` (belts sampled with the IMUs; COP zero
    where the belt carries no more than its threshold).
    """
    force, cop = {}, {}
    for foot, name in BELTS.items():
        buf = trial.plates[name]  # type: ignore[attr-defined]
        tb, w = np.asarray(buf.t), np.array(buf.w)
        wi = np.column_stack([np.interp(t, tb, w[:, i]) for i in range(6)])
        loads = [plate_load(cfg.plates[name], row[:3], row[3:]) for row in wi]
        force[foot] = np.array([wi[k, :3] if ld is None else ld.force
                                for k, ld in enumerate(loads)])
        cop[foot] = np.array([np.zeros(3) if ld is None else ld.cop for ld in loads])
    return BeltSeries(force, cop)


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples (edges use the samples there are)."""
    k = np.ones(n)
    return np.convolve(x, k, "same") / np.convolve(np.ones_like(x), k, "same")


def drift(belts: BeltSeries, com_x: np.ndarray, window: int) -> np.ndarray:
    """Fore-aft offset of the model in the lab (see the module docstring)."""
    fz = sum(belts.force[f][:, 2] for f in BELTS)
    mx = sum(belts.force[f][:, 2] * belts.cop[f][:, 0] for f in BELTS)
    cop_avg = moving_average(mx, window) / np.maximum(moving_average(fz, window), 1.0)
    return cop_avg - moving_average(com_x, window)


def plate_torques(biped: Biped, ests: list[Estimate], belts: BeltSeries,
                  shift: np.ndarray) -> np.ndarray:
    """Torques (T, 9) with the belts' loads, COP moved by ``-shift`` (the drift)."""
    out = np.empty((len(ests), len(COORDINATES)))
    for k, e in enumerate(ests):
        w = {}
        for foot in BELTS:
            f = belts.force[foot][k]
            if f[2] > CONTACT_N:
                c = belts.cop[foot][k].copy()
                c[0] -= shift[k]
                w[foot] = FootLoad(f, c).wrench
        tau = rnea_with_loads(biped, biped.to_pin(e.q), biped.to_pin(e.qd), biped.to_pin(e.qdd), w)
        out[k] = biped.from_pin(tau)
    return out


def total_vertical(biped: Biped, ests: list[Estimate]) -> np.ndarray:
    """Total vertical ground force implied by the kinematics alone, unfiltered:
    m (a_com,z + g).
    """
    model, data = biped.model, biped.data
    m = pin.computeTotalMass(model)
    out = np.empty(len(ests))
    for k, e in enumerate(ests):
        pin.centerOfMass(model, data, biped.to_pin(e.q), biped.to_pin(e.qd), biped.to_pin(e.qdd))
        out[k] = m * (data.acom[0][2] + GRAVITY)
    return out


def sync_lag(est: np.ndarray, meas: np.ndarray, rate: float, max_lag: int = 30) -> float:
    """Lag (s, positive: the IMUs late) maximising the correlation of two force series."""
    a, b = est - est.mean(), meas - meas.mean()
    best, lag = -np.inf, 0
    for s in range(-max_lag, max_lag + 1):
        x, y = (a[s:], b[: len(b) - s]) if s >= 0 else (a[:s], b[-s:])
        c = float(np.dot(x, y) / (np.linalg.norm(x) * np.linalg.norm(y)))
        if c > best:
            best, lag = c, s
    return lag / rate


def belt_events(t: np.ndarray, fz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heel strikes and toe offs: the belt force crossing ``CONTACT_N`` up and down."""
    on = fz > CONTACT_N
    up = np.flatnonzero(~on[:-1] & on[1:])
    down = np.flatnonzero(on[:-1] & ~on[1:])

    def cross(i: np.ndarray) -> np.ndarray:
        return t[i] + (CONTACT_N - fz[i]) / (fz[i + 1] - fz[i]) * (t[i + 1] - t[i])

    return cross(up), cross(down)


def event_errors(kin: np.ndarray, ref: np.ndarray, tol: float = 0.15) -> np.ndarray:
    """Signed time errors (s) of each reference event's nearest detected one within ``tol``."""
    if kin.size == 0:
        return np.empty(0)
    out = []
    for r in ref:
        d = kin - r
        i = int(np.argmin(np.abs(d)))
        if abs(d[i]) <= tol:
            out.append(d[i])
    return np.array(out)


def cop_advance(mask: np.ndarray, cop_heel: np.ndarray) -> np.ndarray:
    """Forward travel (m, last minus first frame) of the centre of pressure relative to the
    foot's heel over each run of ``mask`` (single support) that ends inside the trial: a run
    touching the first or last frame is cut off and left out.
    """
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return np.empty(0)
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    inner = [r for r in runs if r[0] > 0 and r[-1] < mask.size - 1 and r.size > 1]
    return np.array([cop_heel[r[-1]] - cop_heel[r[0]] for r in inner])


def _r(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a, b)[0, 1])


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2)))


def evaluate(bag: str | Path, cfg: PipelineConfig, skip: float = 2.0,
             start: float | None = None) -> TrialReport:
    """Every figure of one trial; ``skip`` s after the first estimate are left out (the
    standing start); ``start`` s: run the estimator from there only.
    """
    trial = load_trial(bag, cfg)
    if start is not None and trial.sensors is not None:
        trial.sensors.steps = [s for s in trial.sensors.steps if s[0] >= start]
    ests, _ = estimate_states(trial, cfg)
    biped = cfg.biped()
    t = np.array([e.t for e in ests])
    rate = 1.0 / float(np.median(np.diff(t)))
    belts = belt_series(trial, t, cfg)
    q = np.array([e.q for e in ests])
    com_x = np.array([center_of_mass(biped, biped.to_pin(qq))[0] for qq in q])
    d = drift(belts, com_x, round(2 * 1.2 * rate))
    ref_tau = plate_torques(biped, ests, belts, d)
    force = wearable_torques.total_force_of(cfg.grf, biped, trial.sensors, ests)
    wt = wearable_torques.estimate_torques(
        biped, ests, hs_delay=cfg.grf.heel_strike_delay, cop=cfg.grf.cop,
        lowpass_hz=cfg.grf.lowpass_hz, rule=cfg.grf.split, fore_aft=cfg.grf.fore_aft,
        to_lead=cfg.grf.toe_off_lead, load_error=wearable_torques.load_error(cfg.grf),
        cop_offset=cfg.grf.cop_offset, cop_offset_bias=cfg.grf.cop_offset_bias,
        total_force=force,
    )
    keep = t >= t[0] + skip
    mass = cfg.subject.mass
    bw = mass * GRAVITY
    fz_meas = sum(belts.force[f][:, 2] for f in BELTS)
    lag = sync_lag(total_vertical(biped, ests)[keep], fz_meas[keep], rate)
    rep = TrialReport(Path(bag).name, 1000 * lag)
    fig = rep.figures
    for axis, name in ((0, "fore_aft"), (1, "vertical")):  # the total wrench that is split
        meas_t = np.interp(t - lag, t, sum(belts.force[f][:, 2 * axis] for f in BELTS))
        fig[f"total_{name}_r"] = _r(wt.wrench[keep, axis], meas_t[keep])
        fig[f"total_{name}_rmse_bw"] = 100 * _rms(wt.wrench[keep, axis] - meas_t[keep]) / bw
    heel = {f: np.array([frame_kinematics(biped, biped.to_pin(qq)).heel_x[f] for qq in q])
            for f in BELTS}
    for foot in BELTS:
        est_f = np.array([ld[foot].force if foot in ld else np.zeros(3) for ld in wt.loads])
        est_c = np.array([ld[foot].cop[0] if foot in ld else np.nan for ld in wt.loads])
        meas_f = belts.force[foot]
        s = foot[-1]
        for axis, name in ((2, "vertical"), (0, "fore_aft")):
            a, b = est_f[keep, axis], meas_f[keep, axis]
            fig[f"{name}_r_{s}"] = _r(a, b)
            fig[f"{name}_rmse_bw_{s}"] = 100 * _rms(a - b) / bw
        other = next(f for f in BELTS if f != foot)
        ss = keep & (meas_f[:, 2] > 0.2 * bw) & (belts.force[other][:, 2] < CONTACT_N)
        ss &= np.isfinite(est_c)
        fig[f"cop_rmse_cm_{s}"] = 100 * _rms(est_c[ss] - (belts.cop[foot][ss, 0] - d[ss]))
        window = ss[keep]  # single supports cut by the skipped start or the end left out
        adv_est = cop_advance(window, (est_c - heel[foot])[keep])
        adv_belt = cop_advance(window, (belts.cop[foot][:, 0] - d - heel[foot])[keep])
        fig[f"cop_advance_cm_{s}"] = 100 * float(np.mean(adv_est)) if adv_est.size else np.nan
        fig[f"cop_advance_belts_cm_{s}"] = (100 * float(np.mean(adv_belt)) if adv_belt.size
                                            else np.nan)
        fig[f"cop_advance_n_{s}"] = float(adv_est.size)
        loaded = keep & np.array([foot in ld for ld in wt.loads])  # estimated stance
        for axis, name in ((0, "fore_aft"), (2, "vertical")):
            err = est_f[loaded, axis] - meas_f[loaded, axis]
            fig[f"stance_{name}_rmse_bw_{s}"] = 100 * _rms(err) / bw
        hs_ref, to_ref = belt_events(t, meas_f[:, 2])
        leg = "right" if s == "r" else "left"
        def times(kind: str, leg: str = leg) -> np.ndarray:
            return np.array([
                wearable_torques.contact_time(e, cfg.grf.heel_strike_delay, cfg.grf.toe_off_lead)
                for e in wt.events if e.leg == leg and e.event == kind
            ])

        hs, to = times(ge.HEEL_STRIKE), times(ge.TOE_OFF)
        lo = t[0] + skip
        for kind, det, ref in (("hs", hs, hs_ref), ("to", to, to_ref)):
            err = event_errors(det, ref[ref > lo]) - lag
            fig[f"{kind}_mean_ms_{s}"] = 1000 * float(np.mean(err)) if err.size else np.nan
            fig[f"{kind}_mae_ms_{s}"] = 1000 * float(np.mean(np.abs(err))) if err.size else np.nan
            fig[f"{kind}_found_{s}"] = float(err.size) / max(int(np.sum(ref > lo)), 1)
    flags = wearable_torques.trust_flags(t, wt.wrench, wt.support, mass, wt.events)
    flagged = np.any(list(flags.values()), axis=0)
    for reason, m in flags.items():
        fig[f"flagged_share: {reason}"] = float(np.mean(m[keep]))
    fig["flagged_share"] = float(np.mean(flagged[keep]))
    err = (wt.tau - ref_tau)[:, [COORDINATES.index(j) for j in HIP_KNEE]] / mass
    for name, m in (("flagged", keep & flagged), ("trusted", keep & ~flagged)):
        fig[f"tau_rmse_nmkg_{name}"] = _rms(err[m]) if m.any() else np.nan
    for j in HIP_KNEE:
        i = COORDINATES.index(j)
        a, b = wt.tau[keep, i], ref_tau[keep, i]
        ok = np.isfinite(a) & np.isfinite(b)
        fig[f"tau_r_{j}"] = _r(a[ok], b[ok])
        fig[f"tau_rmse_nmkg_{j}"] = _rms(a[ok] - b[ok]) / mass
        std = wt.tau_std[keep, i][ok]
        fig[f"tau_cover1sd_{j}"] = float(np.mean(np.abs(a[ok] - b[ok]) <= std))
        fig[f"tau_std_rms_nmkg_{j}"] = _rms(std) / mass
    return rep


GOAL_ROW = (
    ("vertical r", "vertical_r"), ("vertical RMSE %BW", "vertical_rmse_bw"),
    ("fore-aft r", "fore_aft_r"), ("fore-aft RMSE %BW", "fore_aft_rmse_bw"),
    ("COP RMSE cm (single)", "cop_rmse_cm"), ("HS MAE ms", "hs_mae_ms"),
    ("TO MAE ms", "to_mae_ms"),
)


def table_row(rep: TrialReport) -> str:
    """One markdown row: right/left per GRF and event figure, hip/knee torque r and RMSE."""
    f = rep.figures
    cells = [rep.name, f"{rep.sync_lag_ms:+.0f}"]
    for _, key in GOAL_ROW:
        cells.append(f"{f[key + '_r']:.2f}/{f[key + '_l']:.2f}")
    kinds = ("tau_r", "tau_rmse_nmkg", "tau_cover1sd", "tau_std_rms_nmkg")
    cells.extend("/".join(f"{f[f'{k}_{j}']:.2f}" for j in HIP_KNEE) for k in kinds)
    return "| " + " | ".join(cells) + " |"


def table_header() -> str:
    """Header of :func:`table_row`."""
    names = ["trial", "sync ms", *(n + " r/l" for n, _ in GOAL_ROW),
             "torque r hip_r/knee_r/hip_l/knee_l", "torque RMSE N m/kg", "within 1 std",
             "RMS of std N m/kg"]
    return "| " + " | ".join(names) + " |\n|" + "---|" * len(names)


def _override(cfg: PipelineConfig, pairs: list[str]) -> PipelineConfig:
    kw: dict[str, object] = {}
    for p in pairs:
        key, _, val = p.partition("=")
        numeric = ("lowpass_hz", "heel_strike_delay", "toe_off_lead", "cop_std",
                   "fore_aft_std", "vertical_std", "cop_offset_bias")
        kw[key] = float(val) if key in numeric else val
    return replace(cfg, grf=replace(cfg.grf, **kw))


def fit_load_error(reps: list[TrialReport]) -> wearable_torques.LoadError:
    """The loads' model error from the given (development) trials: the RMS over trials and
    feet of the single-support COP error and the stance force errors.
    """
    def pooled(key: str) -> float:
        return float(np.sqrt(np.mean([r.figures[f"{key}_{s}"] ** 2 for r in reps for s in "rl"])))

    return wearable_torques.LoadError(
        pooled("cop_rmse_cm") / 100, pooled("stance_fore_aft_rmse_bw") / 100,
        pooled("stance_vertical_rmse_bw") / 100,
    )


LEGS = JOINTS


@dataclass
class StartRun:
    """Leg angles (T, 6, ``LEGS``) at stamps ``t`` of one chain-EKF run: causal (``q``) and,
    when asked for, RTS-smoothed (``q_rts``); the re-initialisations (t, sensor).
    """

    t: np.ndarray
    q: np.ndarray
    q_rts: np.ndarray | None
    resets: list[tuple[float, str]]


def without_orientations(cfg: PipelineConfig) -> PipelineConfig:
    """``cfg`` with the orientation readings ignored (``sensors.ekf.use_orientation``
    false): the start and the updates from the accelerometers and gyros alone.
    """
    sens = dict(cfg.sensors)
    sens["ekf"] = {**dict(sens.get("ekf") or {}), "use_orientation": False}
    return replace(cfg, sensors=sens)


def leg_angles(bag: str | Path, cfg: PipelineConfig, start: float = 0.0,
               until: float = np.inf, rts: bool = False) -> StartRun:
    """The configured chain EKF run over ``start <= t < until`` s: causal, and with ``rts``
    also smoothed (the pass ``sensors.smoother: rts`` adds offline).
    """
    trial = load_trial(bag, cfg)
    if trial.sensors is None:
        raise SystemExit(f"{bag}: not an IMU trial (kinematics.source: imu)")
    est = trial.sensors.estimator(cfg.biped())
    chain = getattr(est, "ekf", est)
    chain.keep_history = rts
    idx = [COORDINATES.index(j) for j in LEGS]
    steps = [s for s in trial.sensors.steps if start <= s[0] < until]
    q = np.array([est.step(t, rs).q[idx] for t, rs in steps])
    q_rts = np.array([e.q[idx] for e in chain.smooth()]) if rts else None
    return StartRun(np.array([t for t, _ in steps]), q, q_rts, list(chain.reset_times))


START_PHASES = np.arange(10) / 10


def start_errors(bag: str | Path, cfg: PipelineConfig, first: float = 5.0,
                 stride: float = 1.2, until: float = 12.0, rts: bool = False
                 ) -> tuple[StartRun, list[tuple[float, np.ndarray, np.ndarray | None, list]]]:
    """The run from the first sample and, per start every 10 % of ``stride`` from ``first``
    s: (start, causal angle RMSE per joint (deg) against the causal run from the first
    sample, the same for the smoothed runs or None, re-initialisations), over 1 s after the
    start to ``until``.
    """
    ref = leg_angles(bag, cfg, until=until, rts=rts)
    out = []
    for phase in START_PHASES:
        t0 = first + phase * stride
        run = leg_angles(bag, cfg, t0, until, rts)
        k = int(np.searchsorted(ref.t, run.t[0]))
        m = run.t >= t0 + 1.0

        def rms(a: np.ndarray, b: np.ndarray, k: int = k, m: np.ndarray = m) -> np.ndarray:
            err = np.rad2deg(a - b[k : k + len(a)])
            return np.sqrt(np.mean(err[m] ** 2, axis=0))

        smooth = None
        if run.q_rts is not None and ref.q_rts is not None:
            smooth = rms(run.q_rts, ref.q_rts)
        out.append((t0, rms(run.q, ref.q), smooth, run.resets))
    return ref, out


def start_table(bag: str | Path, cfg: PipelineConfig, first: float = 5.0, stride: float = 1.2,
                until: float = 12.0, rts: bool = False) -> list[str]:
    """Lines of :func:`start_errors`, and the worst joint over all starts (causal, and
    smoothed with ``rts``).
    """
    ref, rows = start_errors(bag, cfg, first, stride, until, rts)
    lines = [f"{Path(bag).name} from the first sample: re-initialisations {ref.resets}"]
    for t0, causal, smooth, resets in rows:
        line = f"  start {t0:.2f} s: RMSE {' '.join(f'{v:.2f}' for v in causal)} deg"
        if smooth is not None:
            line += f", smoothed {' '.join(f'{v:.2f}' for v in smooth)}"
        lines.append(f"{line} ({'/'.join(LEGS)}); re-initialisations {resets}")
    worst = f"{max(float(c.max()) for _, c, _, _ in rows):.2f}"
    if rts:
        worst += f", smoothed {max(float(s.max()) for _, _, s, _ in rows if s is not None):.2f}"
    n = sum(len(r) for *_, r in rows)
    lines.append(f"  worst joint over the starts: {worst} deg; late starts re-initialised: {n}")
    return lines


def main(argv: list[str] | None = None) -> int:
    """Print the figures of each bag given (``--table``: one markdown row each)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("bags", nargs="+")
    p.add_argument("--start", type=float, help="run the estimator from this time (s)")
    p.add_argument("--table", action="store_true", help="markdown rows of the goal figures")
    p.add_argument("--grf", nargs="*", default=[], metavar="KEY=VALUE",
                   help="override grf settings of the bag's config, e.g. cop=moment")
    p.add_argument("--starts", action="store_true",
                   help="angle RMSE of late starts every 10 %% of a stride against the first")
    p.add_argument("--rts", action="store_true",
                   help="with --starts: also compare the RTS-smoothed runs (offline)")
    p.add_argument("--no-orientations", action="store_true",
                   help="ignore the orientation readings (sensors.ekf.use_orientation false)")
    p.add_argument("--fit-load-error", action="store_true",
                   help="print the loads' model error (grf.cop_std ...) fitted on these bags")
    args = p.parse_args(argv)
    if args.table:
        print(table_header())
    reps = []
    for bag in args.bags:
        cfg = _override(load_config(str(bag).rstrip("/") + ".yaml"), args.grf)
        if args.no_orientations:
            cfg = without_orientations(cfg)
        if args.starts:
            print("\n".join(start_table(bag, cfg, rts=args.rts)), flush=True)
            continue
        rep = evaluate(bag, cfg, start=args.start)
        reps.append(rep)
        if args.table:
            print(table_row(rep), flush=True)
            continue
        print(f"{rep.name}: IMU-belt sync lag {rep.sync_lag_ms:+.0f} ms")
        for k, v in rep.figures.items():
            print(f"  {k:<24} {v:8.3f}")
    if args.fit_load_error:
        e = fit_load_error(reps)
        print(f"grf: {{cop_std: {e.cop_m:.3f}, fore_aft_std: {e.fore_aft_bw:.3f}, "
              f"vertical_std: {e.vertical_bw:.3f}}}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
