"""Actuator sizing from joint torque and speed streams: statistics, cycles, motor and gear.

Pure numerics (numpy only, no rclpy, no bag I/O). Conventions:

* Mechanical power ``P = tau * qd`` (W); positive when the joint does work (concentric),
  negative when it absorbs work. Work integrals use the trapezoid rule on the clipped power.
* Motor demand for gear ratio ``N`` (motor speed / joint speed), efficiency ``eta``, rotor
  inertia ``J``, safety factor ``sf``: ``tau_m(t) = sf * tau(t) / (N * eta) + J * N * qdd(t)``
  (the rotor's own acceleration torque, i.e. the reflected inertia ``J N^2`` times ``qdd``,
  referred to the motor; no efficiency on it). ``w_m(t) = speed_factor * N * qd(t)``.
  Dividing by ``eta`` in both power directions is the conservative choice.
* A (motor, ratio) pair is feasible when ``rms(tau_m) <= rated``, ``max|tau_m| <= peak``,
  ``max|w_m| <= no-load speed`` and every operating point lies inside the peak envelope
  ``min(peak, stall * (1 - |w| / w0))``. Among feasible pairs the lightest motor wins, then
  the smaller ratio (less reflected inertia), then catalogue order.
"""

from __future__ import annotations

import itertools
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exo_core.errors import ExoError

Arr = NDArray[np.float64]
RPM = 2.0 * np.pi / 60.0  # rad/s per rpm
LIMITS = ("continuous_torque", "peak_torque", "speed", "envelope")
NONE_REQUIRED = "none_required"


class SizingError(ExoError, ValueError):
    """Raised for an unusable actuator catalogue or input; the message says what to fix."""


# --------------------------------------------------------------------------- catalogue


@dataclass(frozen=True)
class Motor:
    """One motor of the catalogue, in SI units (N m, rad/s, N m/A, kg m^2, kg)."""

    name: str
    rated_torque: float  # continuous (thermal) torque
    peak_torque: float  # short-time torque
    rated_speed: float
    no_load_speed: float
    torque_constant: float
    rotor_inertia: float
    mass: float
    stall_torque: float | None = None  # voltage-line intercept; None: peak_torque
    ratios: tuple[float, ...] | None = None  # fixed (integrated gearbox); None: catalogue's
    efficiency: float | None = None  # of its integrated gearbox; None: catalogue's
    source: str = ""

    def peak_envelope(self, speed: ArrayLike) -> Arr:
        """Peak torque available at motor speed ``|speed|`` (rad/s): current and voltage limits."""
        w = np.abs(np.asarray(speed, dtype=float))
        stall = self.stall_torque if self.stall_torque is not None else self.peak_torque
        line = stall * np.clip(1.0 - w / self.no_load_speed, 0.0, None)
        return np.minimum(self.peak_torque, line)

    def continuous_envelope(self, speed: ArrayLike) -> Arr:
        """Continuous torque at motor speed ``|speed|``: rated torque under the voltage line."""
        return np.minimum(self.rated_torque, self.peak_envelope(speed))


@dataclass(frozen=True)
class SizingSettings:
    """Safety factors, transmission and catalogue (see ``config/actuators.yaml``)."""

    safety_factor: float = 1.5
    speed_factor: float = 1.2
    efficiency: float = 0.8
    ratios: tuple[float, ...] = (1, 3, 5, 6, 9, 10, 15, 20, 30, 50, 80, 100, 120, 160)
    motors: tuple[Motor, ...] = ()
    window: float | None = None  # s; fallback cycle length when no gait events are known
    strike_threshold: float = 20.0  # N; heel strike = foot vertical force rising through it
    zero_torque: float = 1e-6  # N m; a joint whose peak |tau| is below needs no actuator
    source: str = "<defaults>"


_MOTOR_KEYS = {
    "name": ("name", 1.0),
    "rated_torque_nm": ("rated_torque", 1.0),
    "peak_torque_nm": ("peak_torque", 1.0),
    "stall_torque_nm": ("stall_torque", 1.0),
    "rated_speed_rpm": ("rated_speed", RPM),
    "no_load_speed_rpm": ("no_load_speed", RPM),
    "torque_constant_nm_per_a": ("torque_constant", 1.0),
    "rotor_inertia_gcm2": ("rotor_inertia", 1e-7),
    "mass_g": ("mass", 1e-3),
    "ratios": ("ratios", 1.0),
    "efficiency": ("efficiency", 1.0),
    "source": ("source", 1.0),
}
_REQUIRED = ("name", "rated_torque_nm", "peak_torque_nm", "rated_speed_rpm",
             "no_load_speed_rpm", "torque_constant_nm_per_a", "rotor_inertia_gcm2", "mass_g")
_TOP = {"safety_factor", "speed_factor", "efficiency", "ratios", "motors", "window",
        "strike_threshold", "zero_torque"}


def _positive(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise SizingError(f"{what} must be a positive number, got {value!r}")
    return float(value)


def _ratios(value: Any, what: str) -> tuple[float, ...]:
    if not isinstance(value, Sequence) or isinstance(value, str) or not value:
        raise SizingError(f"{what} must be a non-empty list of gear ratios")
    return tuple(_positive(v, f"{what} entry") for v in value)


def _efficiency(value: Any, what: str) -> float:
    eta = _positive(value, what)
    if eta > 1.0:
        raise SizingError(f"{what} is a fraction (0, 1], got {eta}")
    return eta


def parse_motor(raw: Mapping[str, Any], where: str = "motors") -> Motor:
    """A catalogue entry (datasheet units: N m, rpm, N m/A, g cm^2, g) as a :class:`Motor`."""
    if not isinstance(raw, Mapping):
        raise SizingError(f"{where}: each motor must be a mapping")
    name = str(raw.get("name", "?"))
    unknown = set(raw) - set(_MOTOR_KEYS)
    if unknown:
        raise SizingError(f"{where}: motor {name}: unknown keys {sorted(unknown)}")
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise SizingError(f"{where}: motor {name}: missing {missing}")
    kw: dict[str, Any] = {"name": name, "source": str(raw.get("source", ""))}
    for key, (attr, scale) in _MOTOR_KEYS.items():
        if key in ("name", "source") or key not in raw or raw[key] is None:
            continue
        if key == "ratios":
            kw[attr] = _ratios(raw[key], f"{where}: motor {name}: ratios")
        elif key == "efficiency":
            kw[attr] = _efficiency(raw[key], f"{where}: motor {name}: efficiency")
        else:
            kw[attr] = _positive(raw[key], f"{where}: motor {name}: {key}") * scale
    motor = Motor(**kw)
    if motor.peak_torque < motor.rated_torque:
        raise SizingError(f"{where}: motor {name}: peak torque below rated torque")
    if motor.no_load_speed < motor.rated_speed:
        raise SizingError(f"{where}: motor {name}: no-load speed below rated speed")
    return motor


def parse_actuators(raw: Mapping[str, Any] | None, source: str = "<dict>") -> SizingSettings:
    """Validate an actuator configuration mapping (the content of ``actuators.yaml``)."""
    raw = dict(raw or {})
    if "actuators" in raw and isinstance(raw["actuators"], Mapping):
        raw = dict(raw["actuators"])
    unknown = set(raw) - _TOP
    if unknown:
        raise SizingError(f"{source}: unknown keys {sorted(unknown)}; known: {sorted(_TOP)}")
    d = SizingSettings()
    motors = raw.get("motors") or []
    if not isinstance(motors, Sequence) or not motors:
        raise SizingError(f"{source}: 'motors' must be a non-empty list")
    parsed = tuple(parse_motor(m, f"{source}: motors[{i}]") for i, m in enumerate(motors))
    names = [m.name for m in parsed]
    if len(set(names)) != len(names):
        raise SizingError(f"{source}: motor names must be unique, got {names}")
    window = raw.get("window")
    return SizingSettings(
        safety_factor=_positive(raw.get("safety_factor", d.safety_factor), "safety_factor"),
        speed_factor=_positive(raw.get("speed_factor", d.speed_factor), "speed_factor"),
        efficiency=_efficiency(raw.get("efficiency", d.efficiency), "efficiency"),
        ratios=_ratios(raw.get("ratios", d.ratios), "ratios"),
        motors=parsed,
        window=None if window is None else _positive(window, "window"),
        strike_threshold=_positive(
            raw.get("strike_threshold", d.strike_threshold), "strike_threshold"
        ),
        zero_torque=float(raw.get("zero_torque", d.zero_torque)),
        source=source,
    )


def load_actuators(path: str | Path) -> SizingSettings:
    """Read and validate an actuator YAML file."""
    import yaml

    p = Path(path)
    try:
        raw = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise SizingError(f"cannot read actuator config {p}: {exc}") from exc
    return parse_actuators(raw, str(p))


# --------------------------------------------------------------------------- statistics


@dataclass(frozen=True)
class JointStats:
    """Statistics of one joint over one stretch of time (a cycle or the whole recording)."""

    peak_torque: float  # max |tau|, N m
    rms_torque: float  # N m
    peak_speed: float  # max |qd|, rad/s
    peak_power: float  # max |P|, W
    peak_positive_power: float  # max(P, 0), W
    peak_negative_power: float  # min(P, 0), W (<= 0)
    mean_positive_power: float  # time mean of max(P, 0), W
    mean_negative_power: float  # time mean of min(P, 0), W (<= 0)
    positive_work: float  # integral of max(P, 0), J
    negative_work: float  # integral of min(P, 0), J (<= 0)
    p95_torque: float  # of |tau|
    p99_torque: float
    p95_speed: float  # of |qd|
    p99_speed: float
    duration: float  # s


_stat_values = operator.attrgetter(*(f.name for f in fields(JointStats)))  # JointStats -> tuple


def _trapz(y: Arr, t: Arr) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t))) if y.size > 1 else 0.0


def interval_work(p0: Arr, p1: Arr, dt: Arr) -> tuple[Arr, Arr]:
    """Positive and negative work of each interval from power ``p0`` to ``p1`` over ``dt``
    (elementwise), split at the zero crossing so that a sign change between samples is
    integrated exactly (piecewise linear power).
    """
    same = p0 * p1 >= 0
    area = 0.5 * (p0 + p1) * dt
    pos = np.where(same & (p0 + p1 > 0), area, 0.0)
    neg = np.where(same & (p0 + p1 < 0), area, 0.0)
    cross = ~same
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(cross, p0 / (p0 - p1), 0.0)  # share of dt before the zero
    a0 = 0.5 * p0 * frac * dt
    a1 = 0.5 * p1 * (1.0 - frac) * dt
    pos += np.where(cross, np.maximum(a0, 0) + np.maximum(a1, 0), 0.0)
    neg += np.where(cross, np.minimum(a0, 0) + np.minimum(a1, 0), 0.0)
    return pos, neg


def _clipped_work(t: Arr, p: Arr) -> tuple[float, float]:
    """Positive and negative work of power samples ``p`` (:func:`interval_work`, summed)."""
    if p.size < 2:
        return 0.0, 0.0
    pos, neg = interval_work(p[:-1], p[1:], np.diff(t))
    return float(pos.sum()), float(neg.sum())


def joint_stats(t: ArrayLike, tau: ArrayLike, qd: ArrayLike) -> JointStats:
    """Statistics of torque ``tau`` (N m) and speed ``qd`` (rad/s) sampled at times ``t``.

    Time means weight samples by the trapezoid rule (uneven sampling is fine).
    """
    t, tau, qd = (np.asarray(x, dtype=float) for x in (t, tau, qd))
    ok = np.isfinite(t) & np.isfinite(tau) & np.isfinite(qd)
    t, tau, qd = t[ok], tau[ok], qd[ok]
    if t.size == 0:
        nan = float("nan")
        return JointStats(*([nan] * 14), duration=0.0)
    p = tau * qd
    span = float(t[-1] - t[0])
    pos_w, neg_w = _clipped_work(t, p)
    abs_tau, abs_qd = np.abs(tau), np.abs(qd)
    rms = np.sqrt(_trapz(tau**2, t) / span) if span > 0 else float(abs_tau[0])
    return _stats(float(abs_tau.max()), float(rms), float(abs_qd.max()), float(np.abs(p).max()),
                  float(p.max()), float(p.min()), pos_w, neg_w, span, abs_tau, abs_qd)


def _stats(peak_tau: float, rms: float, peak_qd: float, peak_p: float, p_max: float,
           p_min: float, pos_w: float, neg_w: float, span: float, abs_tau: Arr, abs_qd: Arr
           ) -> JointStats:
    """A JointStats from its extremes and sums; percentiles of ``abs_tau`` and ``abs_qd``."""
    (p95_tau, p99_tau), (p95_qd, p99_qd) = (np.percentile(x, (95, 99)).tolist()
                                            for x in (abs_tau, abs_qd))
    return JointStats(
        peak_torque=peak_tau,
        rms_torque=rms,
        peak_speed=peak_qd,
        peak_power=peak_p,
        peak_positive_power=max(p_max, 0.0),
        peak_negative_power=min(p_min, 0.0),
        mean_positive_power=pos_w / span if span > 0 else 0.0,
        mean_negative_power=neg_w / span if span > 0 else 0.0,
        positive_work=pos_w,
        negative_work=neg_w,
        p95_torque=p95_tau,
        p99_torque=p99_tau,
        p95_speed=p95_qd,
        p99_speed=p99_qd,
        duration=span,
    )


def prefix_stats(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, ks: Sequence[int]
                 ) -> list[JointStats]:
    """``joint_stats(t[:k], tau[:k], qd[:k])`` for every ``k`` of ``ks``, from running
    maxima and cumulative sums computed once over the trial (the sums differ from
    :func:`joint_stats`' by rounding only); the percentiles are taken per prefix.
    """
    t, tau, qd = (np.asarray(x, dtype=float) for x in (t, tau, qd))
    ok = np.isfinite(t) & np.isfinite(tau) & np.isfinite(qd)
    count = np.concatenate([[0], np.cumsum(ok)])  # usable samples among the first k
    t, tau, qd = t[ok], tau[ok], qd[ok]
    p = tau * qd
    abs_tau, abs_qd = np.abs(tau), np.abs(qd)
    run = {name: f.accumulate(x) if x.size else x for name, f, x in (
        ("tau", np.maximum, abs_tau), ("qd", np.maximum, abs_qd), ("p", np.maximum, np.abs(p)),
        ("p_max", np.maximum, p), ("p_min", np.minimum, p))}
    dt = np.diff(t)
    pos, neg = interval_work(p[:-1], p[1:], dt)
    sums = {name: np.concatenate([[0.0], np.cumsum(x)]) for name, x in (
        ("sq", 0.5 * (tau[1:] ** 2 + tau[:-1] ** 2) * dt), ("pos", pos), ("neg", neg))}
    out = []
    for k in ks:
        m = int(count[min(max(int(k), 0), count.size - 1)])
        if m == 0:
            out.append(JointStats(*([float("nan")] * 14), duration=0.0))
            continue
        span = float(t[m - 1] - t[0])
        pos_w, neg_w = float(sums["pos"][m - 1]), float(sums["neg"][m - 1])
        rms = np.sqrt(float(sums["sq"][m - 1]) / span) if span > 0 else float(abs_tau[0])
        top = {n: float(x[m - 1]) for n, x in run.items()}
        out.append(_stats(top["tau"], float(rms), top["qd"], top["p"], top["p_max"],
                          top["p_min"], pos_w, neg_w, span, abs_tau[:m], abs_qd[:m]))
    return out


def stats_mean_sd(items: Sequence[JointStats]) -> tuple[JointStats, JointStats]:
    """Field-wise mean and (sample, ddof=1; 0 for one item) standard deviation."""
    if not items:
        nan = [float("nan")] * len(fields(JointStats))
        return JointStats(*nan), JointStats(*nan)
    a = np.array([_stat_values(s) for s in items])
    sd = a.std(axis=0, ddof=1) if len(items) > 1 else np.zeros(a.shape[1])
    return JointStats(*a.mean(axis=0).tolist()), JointStats(*sd.tolist())


# --------------------------------------------------------------------------- cycles


def heel_strikes_from_force(t: ArrayLike, fz: ArrayLike, threshold: float = 20.0) -> Arr:
    """Times where the vertical foot force rises through ``threshold`` (linear interpolation
    between samples; NaN counts as unloaded).
    """
    t = np.asarray(t, dtype=float)
    f = np.nan_to_num(np.asarray(fz, dtype=float), nan=0.0)
    k = np.flatnonzero((f[:-1] < threshold) & (f[1:] >= threshold))
    frac = (threshold - f[k]) / (f[k + 1] - f[k])
    return t[k] + frac * (t[k + 1] - t[k])


def cycles_from_events(events: ArrayLike) -> list[tuple[float, float]]:
    """Complete cycles ``[e_k, e_k+1)`` between consecutive events (sorted, deduplicated)."""
    e = np.unique(np.asarray(events, dtype=float))
    return [(float(a), float(b)) for a, b in itertools.pairwise(e)]


def cycles_from_window(t: ArrayLike, window: float) -> list[tuple[float, float]]:
    """Complete windows of ``window`` s from the first sample (a trailing partial one dropped)."""
    t = np.asarray(t, dtype=float)
    if t.size < 2 or window <= 0:
        return []
    n = int(np.floor((t[-1] - t[0]) / window + 1e-9))
    return [(t[0] + k * window, t[0] + (k + 1) * window) for k in range(n)]


def _cut(t: Arr, x: Arr, a: float, b: float) -> tuple[Arr, Arr]:
    """Samples of ``x`` on ``[a, b]`` with interpolated end points (exact cycle bounds)."""
    inner = (t > a) & (t < b)
    ts = np.concatenate([[a], t[inner], [b]])
    return ts, np.interp(ts, t, x)


def cycle_curves(t: ArrayLike, x: ArrayLike, cycles: Sequence[tuple[float, float]],
                 n: int = 101) -> Arr:
    """``x`` on each cycle resampled at ``n`` points of 0..100 % (rows = cycles)."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    pct = np.linspace(0.0, 1.0, n)
    return np.array([np.interp(a + pct * (b - a), t, x) for a, b in cycles]).reshape(-1, n)


# --------------------------------------------------------------------------- selection


@dataclass(frozen=True)
class Candidate:
    """One (motor, ratio) pair evaluated against a joint's demand."""

    motor: Motor
    ratio: float
    efficiency: float
    required_continuous_torque: float  # rms motor torque, N m
    required_peak_torque: float  # max |motor torque|, N m
    required_motor_speed: float  # max |motor speed|, rad/s
    margins: dict[str, float]  # LIMITS -> available / required (> 1 is ok)

    @property
    def feasible(self) -> bool:
        """Every margin at least 1."""
        return all(m >= 1.0 for m in self.margins.values())

    @property
    def limiting_factor(self) -> str:
        """The binding limit: the smallest margin; when infeasible, the failing one with the
        smallest margin among continuous torque, peak torque and speed, and ``envelope`` only
        when those three pass (a peak or speed failure implies an envelope failure).
        """
        primary = [k for k in LIMITS[:3] if self.margins[k] < 1.0]
        keys = primary or list(self.margins)
        return min(keys, key=lambda k: self.margins[k])

    @property
    def worst_margin(self) -> float:
        """Smallest margin."""
        return min(self.margins.values())


@dataclass(frozen=True)
class Selection:
    """The chosen pair (None when nothing fits), the closest pair and the limiting factor."""

    chosen: Candidate | None
    closest: Candidate | None
    limiting_factor: str
    candidates: int


def _margin(avail: float | Arr, req: float | Arr) -> float:
    a, r = np.broadcast_arrays(np.asarray(avail, float), np.asarray(req, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.where(r > 0, a / np.where(r > 0, r, 1.0), np.inf)
    return float(np.min(m)) if m.size else float("inf")


def motor_demand(tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike, motor: Motor, ratio: float,
                 efficiency: float, settings: SizingSettings) -> tuple[Arr, Arr]:
    """Motor torque and speed time series for a pair (see the module docstring)."""
    tau, qd, qdd = (np.nan_to_num(np.asarray(x, dtype=float)) for x in (tau, qd, qdd))
    tau_m = settings.safety_factor * tau / (ratio * efficiency) + motor.rotor_inertia * ratio * qdd
    return tau_m, settings.speed_factor * ratio * qd


def evaluate(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike, motor: Motor,
             ratio: float, settings: SizingSettings) -> Candidate:
    """Requirements and margins of one (motor, ratio) pair for one joint."""
    t = np.asarray(t, dtype=float)
    eta = motor.efficiency if motor.efficiency is not None else settings.efficiency
    tau_m, w_m = motor_demand(tau, qd, qdd, motor, ratio, eta, settings)
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    rms = np.sqrt(_trapz(tau_m**2, t) / span) if span > 0 else float(np.abs(tau_m).max())
    peak, speed = float(np.abs(tau_m).max()), float(np.abs(w_m).max())
    envelope = _margin(motor.peak_envelope(w_m), np.abs(tau_m))
    return candidate(motor, float(ratio), eta, float(rms), peak, speed, envelope)


def evaluate_ratios(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike, motor: Motor,
                    ratios: Sequence[float], settings: SizingSettings) -> list[Candidate]:
    """:func:`evaluate` for every ratio of one motor in one numpy pass (same numbers)."""
    n = np.asarray(t).size
    return _prefix_candidates(t, tau, qd, qdd, motor, ratios, settings, [n])[0]


def _prefix_candidates(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                       motor: Motor, ratios: Sequence[float], settings: SizingSettings,
                       ends: Sequence[int]) -> list[list[Candidate]]:
    """Candidates of one motor's ratios over each prefix ``[:end]`` of the samples, from
    running sums, maxima and minima (one pass however many prefixes).
    """
    t = np.asarray(t, dtype=float)
    tau, qd, qdd = (np.nan_to_num(np.asarray(x, dtype=float)) for x in (tau, qd, qdd))
    eta = motor.efficiency if motor.efficiency is not None else settings.efficiency
    r = np.asarray(ratios, dtype=float)[:, None]
    tau_m = settings.safety_factor * tau / (r * eta) + motor.rotor_inertia * r * qdd
    w_m = settings.speed_factor * r * qd
    abs_tau = np.abs(tau_m)
    sq = tau_m**2
    energy = np.concatenate(
        [np.zeros((r.size, 1)), np.cumsum(0.5 * (sq[:, 1:] + sq[:, :-1]) * np.diff(t), axis=1)],
        axis=1)
    peak = np.maximum.accumulate(abs_tau, axis=1)
    speed = np.maximum.accumulate(np.abs(w_m), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        env = motor.peak_envelope(w_m)
        env_m = np.minimum.accumulate(
            np.where(abs_tau > 0, env / np.where(abs_tau > 0, abs_tau, 1.0), np.inf), axis=1)
    out = []
    for end in ends:
        k = end - 1
        span = float(t[k] - t[0])
        rms = np.sqrt(energy[:, k] / span) if span > 0 else peak[:, k]
        out.append([candidate(motor, float(ratio), eta, float(rms[i]), float(peak[i, k]),
                              float(speed[i, k]), float(env_m[i, k]))
                    for i, ratio in enumerate(r[:, 0])])
    return out


def _share(avail: float, req: float) -> float:
    return avail / req if req > 0 else float("inf")


def candidate(motor: Motor, ratio: float, eta: float, rms: float, peak: float, speed: float,
              envelope: float) -> Candidate:
    """A pair's candidate from its requirements (rms and peak motor torque, peak motor speed)
    and its envelope margin (the smallest available / required torque over the samples).
    """
    margins = {
        "continuous_torque": _share(motor.rated_torque, rms),
        "peak_torque": _share(motor.peak_torque, peak),
        "speed": _share(motor.no_load_speed, speed),
        "envelope": envelope,
    }
    return Candidate(motor, ratio, eta, rms, peak, speed, margins)


def choose(cands: Sequence[Candidate], peak_torque: float, settings: SizingSettings) -> Selection:
    """The selection among ``cands`` (catalogue order) of a joint whose peak ``|tau|`` is
    ``peak_torque`` (see :func:`select_motor`).
    """
    if peak_torque <= settings.zero_torque:
        return Selection(None, None, NONE_REQUIRED, 0)
    order = {m.name: i for i, m in enumerate(settings.motors)}
    ok = [c for c in cands if c.feasible]
    if ok:
        best = min(ok, key=lambda c: (c.motor.mass, c.ratio, order[c.motor.name]))
        return Selection(best, best, best.limiting_factor, len(cands))
    closest = max(cands, key=lambda c: (c.worst_margin, -c.motor.mass, -c.ratio))
    return Selection(None, closest, closest.limiting_factor, len(cands))


def select_motor(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                 settings: SizingSettings) -> Selection:
    """The lightest feasible (motor, ratio); ties: smaller ratio, then catalogue order.

    A joint whose peak torque is below ``settings.zero_torque`` needs no actuator
    (``limiting_factor`` = ``"none_required"``). When nothing fits, ``closest`` is the pair
    with the largest worst margin and ``limiting_factor`` its failing limit.
    """
    return select_motor_prefixes(t, tau, qd, qdd, settings, [np.asarray(t).size])[0]


def select_motor_prefixes(t: ArrayLike, tau: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                          settings: SizingSettings, ends: Sequence[int]) -> list[Selection]:
    """:func:`select_motor` over each prefix ``[:end]`` of the samples, in linear time."""
    if not settings.motors:
        raise SizingError("the actuator catalogue has no motors")
    tau_a = np.nan_to_num(np.asarray(tau, dtype=float))
    if tau_a.size == 0:
        return [Selection(None, None, NONE_REQUIRED, 0) for _ in ends]
    per_motor = [
        _prefix_candidates(t, tau_a, qd, qdd, m, m.ratios or settings.ratios, settings, ends)
        for m in settings.motors
    ]
    biggest = np.maximum.accumulate(np.abs(tau_a))
    return [choose([c for rows in per_motor for c in rows[e]], float(biggest[end - 1]), settings)
            for e, end in enumerate(ends)]


# --------------------------------------------------------------------------- whole job


@dataclass(frozen=True)
class JointSizing:
    """Everything sized for one joint."""

    joint: str
    whole: JointStats  # over the whole recording
    cycle_mean: JointStats  # per-cycle statistics, mean across cycles
    cycle_sd: JointStats  # and their standard deviation
    cycles: list[tuple[float, float]]
    selection: Selection

    @property
    def positive_work_per_cycle(self) -> float:
        """Mean positive work per cycle, J."""
        return self.cycle_mean.positive_work

    @property
    def negative_work_per_cycle(self) -> float:
        """Mean negative work per cycle, J (<= 0)."""
        return self.cycle_mean.negative_work


@dataclass(frozen=True)
class SizingResult:
    """Per-joint sizing, how the cycles were found, and the settings used."""

    joints: list[JointSizing]
    segmentation: str  # e.g. "heel strikes (ground loads, foot_r/foot_l > 20 N)"
    settings: SizingSettings
    t: Arr = field(repr=False)
    tau: Arr = field(repr=False)  # (T, J) joint order of ``joints``
    qd: Arr = field(repr=False)
    qdd: Arr = field(repr=False)

    @property
    def cycles(self) -> int:
        """Number of complete cycles of the reference (first, right) joint."""
        return len(self.joints[0].cycles) if self.joints else 0

    def joint(self, name: str) -> JointSizing:
        """The sizing of joint ``name``."""
        for j in self.joints:
            if j.joint == name:
                return j
        raise KeyError(name)


def leg_of(joint: str) -> str:
    """``"right"`` for ``*_r`` joints, ``"left"`` for ``*_l``, else ``"right"``."""
    return "left" if joint.endswith("_l") else "right"


def size_actuators(
    t: ArrayLike,
    tau: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    joints: Sequence[str],
    settings: SizingSettings,
    events: Mapping[str, ArrayLike] | None = None,
    segmentation: str = "",
    selections: Mapping[str, Selection] | None = None,
    cycle_cache: dict[tuple[int, float, float], JointStats] | None = None,
    whole: Sequence[JointStats] | None = None,
) -> SizingResult:
    """Statistics, per-cycle statistics and motor selection for every joint.

    ``tau``, ``qd``, ``qdd``: (T, J) in ``joints`` order. ``events``: heel-strike times per
    leg (``"right"``/``"left"``); a leg with fewer than two uses the other leg's, then the
    ``settings.window`` fallback, then the whole recording as a single cycle.
    ``selections`` (joint -> Selection) skips the motor search when it is already known;
    ``cycle_cache`` keeps per-cycle statistics between calls on growing prefixes; ``whole``
    (``joints`` order) gives the whole-record statistics when they are already known.
    """
    t = np.asarray(t, dtype=float)
    tau, qd, qdd = (np.asarray(x, dtype=float).reshape(t.size, -1) for x in (tau, qd, qdd))
    if tau.shape[1] != len(joints):
        raise SizingError(f"{tau.shape[1]} torque columns for {len(joints)} joints")
    if t.size < 2:
        raise SizingError("need at least two samples to size actuators")
    per_leg: dict[str, list[tuple[float, float]]] = {}
    used: dict[str, str] = {}
    ev = {k: np.asarray(v, dtype=float) for k, v in (events or {}).items()}
    for leg in ("right", "left"):
        other = "left" if leg == "right" else "right"
        for name in (leg, other):
            cyc = [c for c in cycles_from_events(ev.get(name, [])) if c[1] <= t[-1] + 1e-9]
            if cyc:
                per_leg[leg], used[leg] = cyc, f"{name} heel strikes"
                break
        else:
            if settings.window:
                per_leg[leg] = cycles_from_window(t, settings.window)
                used[leg] = f"{settings.window:g} s window"
            else:
                per_leg[leg], used[leg] = [(float(t[0]), float(t[-1]))], "whole recording"
    how = segmentation or "; ".join(f"{leg} leg: {used[leg]}" for leg in ("right", "left"))
    out = []
    for i, j in enumerate(joints):
        cycles = per_leg[leg_of(j)]
        cache = {} if cycle_cache is None else cycle_cache
        per = []
        for a, b in cycles:
            if (i, a, b) not in cache:
                cache[i, a, b] = joint_stats(*_cut_many(t, tau[:, i], qd[:, i], a, b))
            per.append(cache[i, a, b])
        mean, sd = stats_mean_sd(per)
        sel = (selections or {}).get(j) or select_motor(t, tau[:, i], qd[:, i], qdd[:, i],
                                                         settings)
        w = whole[i] if whole is not None else joint_stats(t, tau[:, i], qd[:, i])
        out.append(JointSizing(j, w, mean, sd, cycles, sel))
    return SizingResult(out, how, settings, t, tau, qd, qdd)


def _cut_many(t: Arr, tau: Arr, qd: Arr, a: float, b: float) -> tuple[Arr, Arr, Arr]:
    ts, x = _cut(t, tau, a, b)
    return ts, x, np.interp(ts, t, qd)


def with_settings(settings: SizingSettings, **changes: Any) -> SizingSettings:
    """A copy of ``settings`` with some fields changed (e.g. ``safety_factor``)."""
    return replace(settings, **changes)


# --------------------------------------------------------------------------- sit-to-stand


def min_jerk(t: ArrayLike, q0: ArrayLike, q1: ArrayLike, duration: float) -> tuple[Arr, Arr, Arr]:
    """Minimum-jerk move from ``q0`` to ``q1`` in ``duration`` s: (q, qd, qdd), rows = times."""
    s = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)[:, None]
    d = np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)
    q = np.asarray(q0, dtype=float) + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    qd = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    qdd = d * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return q, qd, qdd


SEAT_OFF = (np.deg2rad(25.0), np.deg2rad(95.0), np.deg2rad(125.0))
"""Seat-off posture (ankle dorsiflexion, knee flexion, hip flexion), rad: shank 25 deg
forward of vertical, thigh 20 deg from horizontal (hip above knee), trunk 55 deg forward; the
whole-body COM then lies 27 mm in front of the ankle, inside the base of support (Winter
segments, 65 kg, 1.78 m)."""


def sit_to_stand(mass: float = 65.0, height: float = 1.78, duration: float = 1.5,
                 rate: float = 200.0, table: str = "winter") -> dict[str, Arr]:
    """Seed 004's sit-to-stand on a 3-DoF ankle-knee-hip chain (feet fixed, both legs
    lumped), from seat-off (:data:`SEAT_OFF`) to upright by a minimum-jerk move.

    Torques from the Lagrange-Euler chain (``exo_sim.reference.lagrange_euler``) with
    both legs together, halved per leg (the HAT load shared equally by the hips). Returns
    ``t``, ``q``/``qd``/``qdd``/``tau`` (T, 6) in ``hip_r, knee_r, ankle_r, hip_l, knee_l,
    ankle_l`` order, ``tau_static`` (gravity only) and ``tau_lumped`` (T, 3) ankle, knee,
    hip for both legs. Phase I (trunk flexion while seated) carries no joint load of interest
    and is left out.
    """
    from exo_dynamics.anthropometry import make_subject
    from exo_sim.reference import lagrange_euler as le

    chain = le.standing_chain(make_subject(mass, height, table), legs=2)
    t = np.arange(round(duration * rate) + 1) / rate
    q, qd, qdd = min_jerk(t, SEAT_OFF, (0.0, 0.0, 0.0), duration)
    lumped = np.empty((t.size, 3))
    static = np.empty((t.size, 3))
    for k in range(t.size):
        a, kn, h = q[k]
        qdh = le.dh_from_joints(a, kn, h)
        vdh = le.rates_dh_from_joints(*qd[k])
        adh = le.rates_dh_from_joints(*qdd[k])
        lumped[k] = le.joint_torques_from_dh(le.inverse_dynamics(chain, qdh, vdh, adh).tau)
        static[k] = le.joint_torques_from_dh(le.gravity_terms(chain, qdh))
    per_leg = lumped[:, [2, 1, 0]] / 2.0  # hip, knee, ankle
    order = np.hstack([per_leg, per_leg])
    qs = q[:, [2, 1, 0]]
    return {
        "t": t,
        "q": np.hstack([qs, qs]),
        "qd": np.hstack([qd[:, [2, 1, 0]]] * 2),
        "qdd": np.hstack([qdd[:, [2, 1, 0]]] * 2),
        "tau": order,
        "tau_static": np.hstack([static[:, [2, 1, 0]] / 2.0] * 2),
        "tau_lumped": lumped,
    }
