"""The pipeline YAML as ROS 2 parameters and back (no rclpy here).

A config mapping (``config/demo.yaml``, or the ``ros__parameters`` of a parameter file) is
flattened into dotted parameter names (``subject.mass``, ``forceplates.right.position``), as
ROS 2 itself names nested parameters; the node declares each one and rebuilds the mapping from
the declared values for :func:`exo_io.config.parse_config`. Offline and live therefore
read one file with one validator; descriptions and integer types come from the schema
(:mod:`exo_io.config_schema`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from exo_io import config_schema
from exo_io.config import _TOP_KEYS, read_yaml_mapping, unwrap_ros_parameters

TOP_KEYS = tuple(sorted(_TOP_KEYS))  # the config's own sections, whatever they grow to
def unwrap(raw: Mapping[str, Any] | None) -> dict[str, Any]:
    """The pipeline mapping of a config: its top level, or the first ``ros__parameters``."""
    return dict(unwrap_ros_parameters(raw or {}))


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a config file into its pipeline mapping (raises ConfigError)."""
    path = Path(path)
    out = unwrap(read_yaml_mapping(path))
    urdf = (out.get("subject") or {}).get("urdf")
    if urdf and not Path(urdf).is_absolute():
        out["subject"] = {**out["subject"], "urdf": str(path.parent / urdf)}
    return out


def _coerce(name: str, value: Any) -> Any:
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int | float):
        return int(value) if config_schema.is_integer(name) else float(value)
    if isinstance(value, list | tuple):
        if value and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            return [float(v) for v in value]
        return list(value)
    return value


def flatten(raw: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted name -> value for every leaf (numbers as float, ``kinematics.order`` as int;
    None and empty lists, which ROS parameters cannot hold, are left out).
    """
    out: dict[str, Any] = {}
    for key, val in raw.items():
        name = f"{prefix}{key}"
        if isinstance(val, Mapping):
            out.update(flatten(val, f"{name}."))
        elif val is not None and val != []:
            out[name] = _coerce(name, val)
    return out


def unflatten(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`flatten` (array values as lists)."""
    out: dict[str, Any] = {}
    for name, val in flat.items():
        *parents, leaf = name.split(".")
        d = out
        for p in parents:
            d = d.setdefault(p, {})
        d[leaf] = list(val) if not isinstance(val, str | bool | int | float) else val
    return out


def is_config_name(name: str) -> bool:
    """True for a dotted parameter name that belongs to the pipeline config."""
    return name.split(".", 1)[0] in TOP_KEYS and "." in name
