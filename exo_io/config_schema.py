"""The schema of the pipeline's YAML configuration (pydantic): every section, key, type and
range in one place, unknown keys rejected everywhere, and a YAML loader that bounds a file's
size and its aliases. Defaults are not repeated here: a key left out (or null) takes the
default of the settings object it configures.

Numbers may be written as YAML numbers or as strings that read as numbers (``5e-2``, which
YAML 1.1 reads as a string, is 0.05 everywhere); non-finite numbers are refused everywhere.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from pydantic.fields import FieldInfo

from exo_core.errors import ConfigError

MAX_BYTES = 1_000_000
"""A config file larger than this is refused (the commented examples are about 5 kB)."""
MAX_ALIASES = 100
"""A config file with more YAML aliases than this is refused (none of the examples has one;
a few hundred bytes of nested aliases can otherwise stand for gigabytes)."""

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
PositiveOrInf = Annotated[float, Field(gt=0)]  # .inf: never reached
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
LabCoordinate = Annotated[float, Field(ge=-1000.0, le=1000.0, allow_inf_nan=False)]
Angle = Annotated[float, Field(ge=-10.0, le=10.0, allow_inf_nan=False)]
Vec3 = tuple[LabCoordinate, LabCoordinate, LabCoordinate]
Rpy = tuple[Angle, Angle, Angle]


class ConfigSchemaError(ConfigError):
    """A config that does not fit the schema; one line per problem, ``key.path: what``."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SegmentOverride(_Section):
    """``subject.segments.<segment>``: overrides of the anthropometric table."""

    length: Positive | None = None
    mass: Positive | None = None
    com: Annotated[float, Field(ge=0.0, le=1.5)] | None = None
    inertia: NonNegative | None = None
    com_x: Annotated[float, Field(ge=-0.1, le=0.1, allow_inf_nan=False, description=(
        "COM forward of the segment axis (m); thigh and shank"))] | None = None


class FootGeometry(_Section):
    """``subject.foot``: heel, toe and sole in the foot frame at the ankle (m)."""

    heel_x: Annotated[float, Field(ge=-0.5, le=0.0, allow_inf_nan=False)]
    toe_x: Annotated[float, Field(gt=0.0, le=0.5, allow_inf_nan=False)]
    sole_z: Annotated[float, Field(ge=-0.3, lt=0.0, allow_inf_nan=False)]


class KneePath(_Section):
    """``subject.knee_path``: the knee centre's offset (m) at knee angles (rad), see
    :class:`exo_dynamics.knee_path.KneePath`.
    """

    tilt: Annotated[float, Field(ge=-0.5, le=0.5, allow_inf_nan=False)] | None = None
    angle_x: list[Annotated[float, Field(ge=-4.0, le=4.0, allow_inf_nan=False)]]
    x: list[Finite]
    angle_z: list[Annotated[float, Field(ge=-4.0, le=4.0, allow_inf_nan=False)]]
    z: list[Finite]


class Subject(_Section):
    """``subject``: body mass (kg) and height (m) are required."""

    mass: Annotated[Positive, Field(description="subject body mass (kg)")]
    height: Annotated[Positive, Field(description="subject standing height (m)")]
    table: Annotated[Literal["winter", "seed004"] | None,
                     Field(description="anthropometric table")] = None
    segments: dict[Literal["hat", "thigh", "shank", "foot"], SegmentOverride] | None = None
    urdf: Annotated[str | None, Field(
        description="URDF of the subject's model (replaces the anthropometric model)")] = None
    foot: FootGeometry | None = None
    hip_separation: Annotated[float, Field(gt=0.0, le=0.6, allow_inf_nan=False)] | None = None
    knee: Annotated[Literal["hinge", "osim"] | None, Field(
        description="hinge, or osim: the knee centre moves along knee_path")] = None
    knee_path: KneePath | None = None
    lumbar: Annotated[bool | None, Field(
        description="split the HAT into pelvis and torso on a lumbar joint (a torso IMU "
                    "drives it)")] = None


class Forceplate(_Section):
    """``forceplates.<name>``: pose in ``world`` (m, rad) and how its load is applied."""

    position: Vec3
    rpy: Rpy | None = None
    surface: Annotated[float, Field(ge=-1.0, le=1.0)] | None = None
    foot: Literal["auto", "foot_r", "foot_l", "seat"] | None = None
    threshold: NonNegative | None = None


class Kinematics(_Section):
    """``kinematics``: source of the joint states and the joint-state filter."""

    source: Literal["joint_states", "imu", "markers"] | None = None
    input: Annotated[str | None, Field(
        description="an upstream JointStateEstimate topic used as is")] = None
    filter: Annotated[Literal["kalman", "rts", "butterworth"] | None, Field(
        description="kinematic filter; live nodes always run the causal 'kalman'")] = None
    jerk_psd: Annotated[Positive | None, Field(
        description="white-jerk spectral density of the Kalman model (rad^2/s^5)")] = None
    noise_std: Annotated[Positive | None, Field(
        description="measurement noise std (rad; pelvis x/z use a tenth, in m)")] = None
    translation_scale: Annotated[Positive | None, Field(
        description="noise scale of translations")] = None
    cutoff_hz: Annotated[Positive | None, Field(
        description="Butterworth cut-off (Hz, offline only)")] = None
    order: Annotated[int | None, Field(ge=2, le=12, multiple_of=2,
                                       description="Butterworth order (offline only)")] = None
    max_gap: Annotated[Positive | None, Field(
        description="a longer gap between kinematic stamps starts a new filter segment (s)"
    )] = None
    implausible: Annotated[Literal["warn", "reject"] | None, Field(
        description="a measured joint angle outside the anatomical range: used and warned "
        "about, or the sample rejected"
    )] = None


class Grf(_Section):
    """``grf``: plates or the estimated ground reaction."""

    max_gap: Annotated[Positive | None, Field(
        description="no load from a plate whose nearest samples are farther than this (s)"
    )] = None
    source: Literal["plates", "estimated"] | None = None
    split: Literal["ren", "ren_vertical", "vpp"] | None = None
    heel_strike_delay: Annotated[float, Field(ge=0.0, le=0.1)] | None = None
    toe_off_lead: Annotated[float, Field(ge=0.0, le=0.1)] | None = None
    cop: Literal["moment", "rolling"] | None = None
    lowpass_hz: Annotated[float, Field(ge=0.0, le=100.0)] | None = None
    fore_aft: Literal["dynamics", "toward_com"] | None = None
    implausible: Annotated[Literal["warn", "reject"] | None, Field(
        description="a plate sample above 5 body weights: used and warned about, or rejected"
    )] = None
    cop_std: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    fore_aft_std: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    vertical_std: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    cop_offset: Annotated[Literal["none", "moment"] | None, Field(
        description="move each foot's rolling COP by its mean moment-row offset (offline)"
    )] = None
    cop_offset_bias: Annotated[float, Field(ge=-0.2, le=0.2)] | None = None
    total_force: Annotated[
        Literal["dynamics", "accelerometers_vertical"] | None, Field(
            description="total vertical ground force from the whole-body dynamics or the "
                        "segments' accelerometers (IMU kinematics, offline)")] = None


class ImuMount(_Section):
    """``sensors.imu.<segment>``: the sensor's origin (m) and axes (rpy, rad) in the segment."""

    position: tuple[Finite, Finite, Finite] | None = None
    rpy: Rpy | None = None


class ChainEkf(_Section):
    """``sensors.ekf``: the chain EKF's noise model (see ``exo_sensors.chain_ekf``)."""

    jerk_psd: Positive | None = None
    translation_scale: Positive | None = None
    gyro_std: Positive | None = None
    accel_std: Positive | None = None
    up_std: Positive | None = None
    contact_std: Positive | None = None
    pelvis_x_std: NonNegative | None = None
    prior_std: Positive | None = None
    bias_std: NonNegative | None = None
    bias_psd: NonNegative | None = None
    use_gyro: bool | None = None
    use_orientation: bool | None = None
    nis_window: Positive | None = None
    nis_bound: Positive | None = None
    accel_nis_bound: PositiveOrInf | None = None
    reinit: bool | None = None


class Complementary(_Section):
    """``sensors.complementary``: the per-segment baseline."""

    tau: Positive | None = None
    accel_cutoff_hz: Positive | None = None
    leak: Positive | None = None


Segment = Literal["pelvis", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l",
                  "torso"]


class Sensors(_Section):
    """``sensors``: IMU mountings and estimator."""

    estimator: Literal["ekf", "complementary", "accel_only"] | None = None
    imu: dict[Segment, ImuMount] | None = None
    ekf: ChainEkf | None = None
    complementary: Complementary | None = None
    sync_tolerance: NonNegative | None = None
    smoother: Literal["none", "rts"] | None = None


class LegMarkers(_Section):
    """``markers.right`` / ``markers.left``: role -> marker name."""

    THI: str | None = None
    KNE: str | None = None
    TIB: str | None = None
    ANK: str | None = None
    HEE: str | None = None
    TOE: str | None = None


class Markers(_Section):
    """``markers``: the Helen Hayes map."""

    pelvis: tuple[str, str, str] | None = None
    right: LegMarkers | None = None
    left: LegMarkers | None = None
    knee_width: Positive | None = None
    ankle_width: Positive | None = None
    max_gap: Positive | None = None


class PipelineFile(_Section):
    """The whole file."""

    subject: Subject
    forceplates: dict[str, Forceplate] | None = None
    kinematics: Kinematics | None = None
    grf: Grf | None = None
    sensors: Sensors | None = None
    markers: Markers | None = None


def _where(loc: tuple[int | str, ...]) -> str:
    return ".".join(str(p) for p in loc) or "(top level)"


def _expected(err: Mapping[str, Any]) -> str:
    kind, msg = err["type"], err["msg"]
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required key missing"
    return msg[0].lower() + msg[1:]


def validate(raw: Mapping[str, Any], source: str) -> dict[str, Any]:
    """The config mapping checked against :class:`PipelineFile`, with the numbers it gave as
    strings read as numbers (the sections as they were given, defaults not added).
    """
    try:
        model = PipelineFile.model_validate(dict(raw))
    except ValidationError as exc:
        lines = []
        for e in exc.errors():
            loc = tuple(p for p in e["loc"] if p != "[key]")
            what = _expected(e)
            if len(loc) < len(e["loc"]):  # a mapping key outside its choices
                what = f"unknown key ({what.replace('input should be', 'expected')})"
            lines.append(f"{source}: {_where(loc)}: {what}")
        raise ConfigSchemaError("\n".join(lines)) from None
    return model.model_dump(exclude_unset=True, exclude_none=True, mode="python")


class _BoundedLoader(yaml.SafeLoader):
    """A safe loader that counts aliases."""

    aliases = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                raise ConfigSchemaError(f"more than {MAX_ALIASES} YAML aliases")
        return super().compose_node(parent, index)


def load_yaml(path: str | Path) -> Any:
    """Read a YAML config file with a size limit and bounded aliases (safe types only)."""
    path = Path(path)
    size = path.stat().st_size
    if size > MAX_BYTES:
        raise ConfigSchemaError(f"{path}: {size} bytes, more than {MAX_BYTES} for a config")
    text = path.read_text(encoding="utf-8")
    try:
        return yaml.load(text, Loader=_BoundedLoader)
    except ConfigSchemaError as exc:
        raise ConfigSchemaError(f"{path}: {exc}") from None


def _leaf_model(annotation: Any) -> Any:
    """The annotation without ``| None``; a mapping's value type for ``dict[K, V]``."""
    args = [a for a in get_args(annotation) if a is not type(None)]
    if get_origin(annotation) in (Union, UnionType) and len(args) == 1:
        return _leaf_model(args[0])
    return annotation


def field_of(dotted: str) -> FieldInfo | None:
    """The schema's field for a dotted parameter name (``forceplates.right.threshold``), or
    None when the schema has no such key.
    """
    model: Any = PipelineFile
    info = None
    parts = dotted.split(".")
    i = 0
    while i < len(parts):
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None
        info = model.model_fields.get(parts[i])
        if info is None:
            return None
        model = _leaf_model(info.annotation)
        i += 1
        if get_origin(model) is dict:  # the next part is a key of the mapping
            model = _leaf_model(get_args(model)[1])
            i += 1
    return info


def _type_text(annotation: Any) -> str:
    ann = _leaf_model(annotation)
    limits: list[str] = []
    if get_origin(ann) is Annotated:
        ann, *meta = get_args(ann)
        for m in meta:
            for items in (getattr(m, "metadata", None) or [m]):
                for k, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
                    if getattr(items, k, None) is not None:
                        limits.append(f"{sym} {getattr(items, k)}")
    if get_origin(ann) is Literal:
        return "one of " + " | ".join(map(str, get_args(ann)))
    if get_origin(ann) is tuple:
        return f"{len(get_args(ann))} values"
    name = getattr(ann, "__name__", str(ann))
    return " ".join([name, *limits])


def describe(dotted: str) -> str:
    """A ROS parameter description for a config key, from the schema."""
    info = field_of(dotted)
    if info is None:
        return "pipeline config value"
    text = _type_text(info.annotation)
    limits = [f"{sym} {getattr(m, k)}" for m in info.metadata
              for k, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
              if getattr(m, k, None) is not None]
    text = " ".join([text, *limits])
    return f"{info.description} ({text})" if info.description else f"config value ({text})"


def is_integer(dotted: str) -> bool:
    """True for a config key the schema types as a whole number."""
    info = field_of(dotted)
    if info is None:
        return False
    ann = _leaf_model(info.annotation)
    if get_origin(ann) is Annotated:
        ann = get_args(ann)[0]
    return ann is int
