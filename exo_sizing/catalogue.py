"""The actuator catalogue: motors, gear ratios, efficiency and safety factor, read from
YAML (``config/actuators.yaml``) and checked.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exo_core.errors import ExoError

Arr = NDArray[np.float64]


RPM = 2.0 * np.pi / 60.0  # rad/s per rpm


class SizingError(ExoError, ValueError):
    """Raised for an unusable actuator catalogue or input; the message says what to fix."""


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


def with_settings(settings: SizingSettings, **changes: Any) -> SizingSettings:
    """A copy of ``settings`` with some fields changed (e.g. ``safety_factor``)."""
    return replace(settings, **changes)
