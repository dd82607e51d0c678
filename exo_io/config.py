"""The pipeline's YAML configuration: subject, force plates, kinematic filter.

A file may hold the settings at its top level or under ``<node>: ros__parameters:`` (a ROS 2
parameter file); see ``config/demo.yaml`` for a commented example.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from exo_core.errors import ConfigError
from exo_dynamics.anthropometry import (
    AnthropometryError,
    FootGeometry,
    Subject,
    make_subject,
    with_trunk,
)
from exo_dynamics.contact import Plate, PlateConfigError
from exo_dynamics.knee_path import KneePath, KneePathError
from exo_dynamics.model import Biped, ModelError, build_biped, load_biped
from exo_sensors.joint_filter import FilterConfigError, FilterSettings

_TOP_KEYS = {"subject", "forceplates", "kinematics", "grf", "sensors", "markers"}


@dataclass(frozen=True)
class GrfSettings:
    """How plate samples are brought to kinematic times.

    ``max_gap``: a kinematic frame farther than this (s) from the nearest plate sample on
    either side gets no load from that plate (and is counted).
    ``source``: ``plates`` (measured) or ``estimated`` (floating-base dynamics, no plates
    needed; ``split``: ``ren`` | ``ren_vertical`` | ``vpp``, see
    ``exo_dynamics.ground_reaction``; ``heel_strike_delay``: s from a foot-kinematics heel
    strike to the contact it starts, see ``exo_pipeline.wearable_torques.HS_DELAY``;
    ``toe_off_lead``: s from the end of a contact to the foot-kinematics toe off; ``cop``:
    ``moment`` or ``rolling``, ``fore_aft``: ``dynamics`` or ``toward_com``, and
    ``lowpass_hz`` on the total wrench, offline, see
    ``exo_pipeline.wearable_torques.estimate_torques``; ``cop_std`` (m), ``fore_aft_std`` and
    ``vertical_std`` (fractions of body weight): the estimated loads' model error, added to
    the published torque std offline, see ``exo_pipeline.wearable_torques.LoadError``;
    ``cop_offset`` ``none`` | ``moment`` and ``cop_offset_bias`` (m): each foot's rolling COP
    moved by its mean moment-row offset, see ``estimate_torques``); ``total_force``:
    ``dynamics`` (the whole-body dynamics of the estimated kinematics) or
    ``accelerometers_vertical`` (the vertical force from the segments' IMUs, see
    ``exo_sensors.imu_ground_force``; IMU kinematics, offline only).
    ``implausible``: a plate sample above ``plausibility.PEAK_BW`` body weights is used with
    a warning (``warn``) or rejected (``reject``).
    """

    max_gap: float = 0.05
    source: str = "plates"
    split: str = "vpp"
    heel_strike_delay: float = 0.023
    toe_off_lead: float = 0.0
    cop: str = "moment"
    lowpass_hz: float = 0.0
    fore_aft: str = "dynamics"
    implausible: str = "warn"
    cop_std: float = 0.0
    fore_aft_std: float = 0.0
    vertical_std: float = 0.0
    cop_offset: str = "none"
    cop_offset_bias: float = 0.0
    total_force: str = "dynamics"

    def __post_init__(self) -> None:
        """Validate ``source``, ``split``, ``cop`` and ``lowpass_hz``."""
        if self.implausible not in ("warn", "reject"):
            raise ConfigError(f"grf: implausible {self.implausible!r} (warn | reject)")
        if self.cop not in ("moment", "rolling"):
            raise ConfigError(f"grf: cop {self.cop!r} (moment | rolling)")
        if self.cop_offset not in ("none", "moment"):
            raise ConfigError(f"grf: cop_offset {self.cop_offset!r} (none | moment)")
        if not isinstance(self.cop_offset_bias, int | float) or abs(self.cop_offset_bias) > 0.2:
            raise ConfigError(f"grf: cop_offset_bias {self.cop_offset_bias!r}: m, within 0.2")
        if self.total_force not in ("dynamics", "accelerometers_vertical"):
            raise ConfigError(
                f"grf: total_force {self.total_force!r} (dynamics | accelerometers_vertical)"
            )
        if self.fore_aft not in ("dynamics", "toward_com"):
            raise ConfigError(f"grf: fore_aft {self.fore_aft!r} (dynamics | toward_com)")
        if not isinstance(self.lowpass_hz, int | float) or not 0.0 <= self.lowpass_hz <= 100.0:
            raise ConfigError(
                f"grf: lowpass_hz {self.lowpass_hz!r}: a number in 0-100 Hz (0 = off)"
            )
        splits = ("ren", "ren_vertical", "vpp")
        if self.source not in ("plates", "estimated") or self.split not in splits:
            raise ConfigError(
                f"grf: source {self.source!r} (plates | estimated), "
                f"split {self.split!r} (ren | ren_vertical | vpp)"
            )
        if not 0.0 <= self.heel_strike_delay <= 0.1:
            raise ConfigError(f"grf: heel_strike_delay {self.heel_strike_delay} s not in 0-0.1")
        if not 0.0 <= self.toe_off_lead <= 0.1:
            raise ConfigError(f"grf: toe_off_lead {self.toe_off_lead} s not in 0-0.1")
        for name in ("cop_std", "fore_aft_std", "vertical_std"):
            val = getattr(self, name)
            if not isinstance(val, int | float) or not 0.0 <= val <= 1.0:
                raise ConfigError(f"grf: {name} {val!r}: a number in 0-1 (0 = off)")


@dataclass(frozen=True)
class PipelineConfig:
    """Everything ``exo process`` needs, validated."""

    subject: Subject
    plates: dict[str, Plate]
    filter: FilterSettings
    grf: GrfSettings = field(default_factory=GrfSettings)
    urdf: Path | None = None
    kinematics_topic: str | None = None  # an upstream JointStateEstimate used as is
    source: str = "<defaults>"
    kinematics_source: str = "joint_states"  # joint_states | imu | markers
    sensors: dict[str, Any] = field(default_factory=dict)  # IMU mountings, estimator
    markers: dict[str, Any] = field(default_factory=dict)  # marker map
    # a measured joint angle outside plausibility.RANGES_DEG: "warn" (used) or "reject"
    kinematics_implausible: str = "warn"

    def biped(self) -> Biped:
        """Build the Pinocchio model (from the user's URDF when given)."""
        try:
            return load_biped(self.urdf) if self.urdf else build_biped(self.subject)
        except (ModelError, OSError) as exc:
            raise ConfigError(f"{self.source}: subject.urdf: {exc}") from exc


def _section(raw: Mapping[str, Any], key: str) -> dict[str, Any]:
    val = raw.get(key) or {}
    if not isinstance(val, Mapping):
        raise ConfigError(f"'{key}' must be a mapping")
    return dict(val)


def unwrap_ros_parameters(raw: Mapping[str, Any]) -> Mapping[str, Any]:
    """The pipeline mapping: the top level, or the first ``<node>: ros__parameters:``."""
    if _TOP_KEYS & set(raw):
        return raw
    for val in raw.values():
        if isinstance(val, Mapping) and "ros__parameters" in val:
            return val["ros__parameters"]
    return raw


def parse_config(raw: Mapping[str, Any] | None, source: str = "<dict>") -> PipelineConfig:
    """Validate a configuration mapping: against the schema
    (:mod:`exo_io.config_schema`) first, then into the settings objects.
    """
    from exo_io import config_schema  # lazy: pydantic is not needed for `exo --help`

    raw = unwrap_ros_parameters(raw or {})
    try:
        raw = config_schema.validate(raw, source)
    except config_schema.ConfigSchemaError as exc:
        raise ConfigError(str(exc)) from None
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        raise ConfigError(
            f"{source}: unknown top-level keys {sorted(unknown)}; known {sorted(_TOP_KEYS)}"
        )
    try:
        subj = _section(raw, "subject")
        extra = set(subj) - set(_SUBJECT_KEYS)
        if extra:
            raise ConfigError(f"subject: unknown keys {sorted(extra)}")
        if "mass" not in subj or "height" not in subj:
            raise ConfigError("subject: 'mass' (kg) and 'height' (m) are required")
        subject = _subject(subj)
        plates = {
            str(name): Plate.from_config(str(name), cfg or {})
            for name, cfg in _section(raw, "forceplates").items()
        }
        kin = _section(raw, "kinematics")
        topic = kin.pop("input", None)
        kin_source = str(kin.pop("source", "joint_states"))
        implausible = str(kin.pop("implausible", "warn"))
        if implausible not in ("warn", "reject"):
            raise ConfigError(f"kinematics: implausible {implausible!r} (warn | reject)")
        _check_sensor_sections(raw, kin_source)
        if "filter" in kin:
            kin["method"] = kin.pop("filter")
        allowed = set(FilterSettings.__dataclass_fields__)
        if set(kin) - allowed:
            raise ConfigError(f"kinematics: unknown keys {sorted(set(kin) - allowed)}")
        settings = FilterSettings(**kin)
        grf = GrfSettings(**_section(raw, "grf"))
    except (AnthropometryError, PlateConfigError, FilterConfigError, TypeError) as exc:
        raise ConfigError(f"{source}: {exc}") from exc
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from exc
    urdf = Path(subj["urdf"]) if subj.get("urdf") else None
    return PipelineConfig(
        subject,
        plates,
        settings,
        grf,
        urdf,
        topic,
        source,
        kin_source,
        _section(raw, "sensors"),
        _section(raw, "markers"),
        implausible,
    )


_SUBJECT_KEYS = ("mass", "height", "table", "segments", "urdf", "foot", "hip_separation",
                 "knee", "knee_path", "lumbar")


def _subject(subj: Mapping[str, Any]) -> Subject:
    """The subject section (schema-checked) as a :class:`Subject`: the table, its overrides,
    the foot geometry, hip separation and knee.
    """
    subject = make_subject(float(subj["mass"]), float(subj["height"]),
                           str(subj.get("table", "winter")), subj.get("segments") or None)
    if subj.get("foot"):
        subject = replace(subject, foot=FootGeometry(**{k: float(v) for k, v in
                                                        subj["foot"].items()}))
    if subj.get("hip_separation") is not None:
        subject = replace(subject, hip_separation=float(subj["hip_separation"]))
    knee, path = subj.get("knee", "hinge"), subj.get("knee_path")
    if knee == "osim":
        if not path:
            raise ConfigError("subject.knee: osim needs subject.knee_path (angle_x, x, angle_z, z; "
                              "exo config --from-osim writes them)")
        if subj.get("urdf"):
            raise ConfigError("subject.knee: osim builds the model itself; drop subject.urdf")
        try:
            kp = KneePath(tuple(path["angle_x"]), tuple(path["x"]), tuple(path["angle_z"]),
                          tuple(path["z"]), float(path.get("tilt", 0.0)))
        except KneePathError as exc:
            raise ConfigError(f"subject.{exc}") from None
        subject = replace(subject, knee_path=kp)
    if subj.get("lumbar"):
        subject = with_trunk(subject)
    return subject


def _check_sensor_sections(raw: Mapping[str, Any], kin_source: str) -> None:
    """Validate ``kinematics.source`` and the ``sensors``/``markers`` sections."""
    from exo_pipeline import sensor_inputs  # lazy: it imports the estimators

    if kin_source not in sensor_inputs.SOURCES:
        raise ConfigError(
            f"kinematics.source {kin_source!r}: choose one of {sensor_inputs.SOURCES}"
        )
    try:
        sensor_inputs.validate_sections(
            {"sensors": _section(raw, "sensors"), "markers": _section(raw, "markers")}
        )
    except sensor_inputs.SensorConfigError as exc:
        raise ConfigError(str(exc)) from exc


def read_yaml_mapping(path: str | Path) -> Mapping[str, Any] | None:
    """A YAML file's top-level mapping (None when empty); ConfigError says what is wrong."""
    from exo_io import config_schema

    path = Path(path)
    try:
        raw = config_schema.load_yaml(path)
    except config_schema.ConfigSchemaError as exc:
        raise ConfigError(str(exc)) from None
    except OSError as exc:
        raise ConfigError(f"cannot read config {path}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {_yaml_problem(exc)}") from None
    if raw is not None and not isinstance(raw, Mapping):
        raise ConfigError(f"{path}: the top level must be a mapping")
    return raw


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """One line for a YAML error: the problem and where (PyYAML's own text spans several,
    with a quoted snippet of the file).
    """
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None)
    if problem and mark is not None:
        return f"{problem} at line {mark.line + 1}, column {mark.column + 1}"
    return " ".join(str(exc).split())


def load_config(path: str | Path, subject: Mapping[str, Any] | None = None) -> PipelineConfig:
    """Read and validate a YAML configuration file; ``subject`` overrides keys of its
    subject section (mass, height, table, segments), as ``exo batch`` manifests do.
    """
    path = Path(path)
    raw = read_yaml_mapping(path)
    source = str(path)
    if subject:
        raw = dict(unwrap_ros_parameters(raw or {}))
        if not isinstance(raw.get("subject") or {}, Mapping):
            raise ConfigError(f"{path}: 'subject' must be a mapping")
        raw["subject"] = {**(raw.get("subject") or {}), **subject}
        source = f"{path} (subject overrides {dict(subject)})"
    cfg = parse_config(raw, source)
    if cfg.urdf and not cfg.urdf.is_absolute():
        cfg = replace(cfg, urdf=path.parent / cfg.urdf)
    return cfg
