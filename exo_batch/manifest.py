"""Batch manifests: which trials, with which configuration and tags.

Three forms:

- YAML: ``config:`` (shared, optional), ``subject:`` (shared overrides, optional) and
  ``trials:``, a list of ``{bag, config?, subject?, tags?, id?}``;
- CSV: one row per trial with a ``bag`` column, optional ``config`` and ``id`` columns,
  subject overrides in ``mass`` / ``height`` / ``table`` columns, every other column a tag;
- a folder or a glob of bag folders, with one ``--config``.

Relative paths are taken from the manifest's folder (from the working directory for a glob).
"""

from __future__ import annotations

import csv
import glob
import hashlib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exo_core.errors import ConfigError

SUBJECT_COLUMNS = ("mass", "height", "table")  # CSV columns read as subject overrides
_RESERVED = {"bag", "config", "id", *SUBJECT_COLUMNS}


class ManifestError(ConfigError):
    """The manifest cannot be read; the message says what to fix."""


@dataclass(frozen=True)
class TrialSpec:
    """One trial: its bag, its configuration file and subject overrides, and its tags."""

    id: str
    bag: str
    config: str
    subject: dict[str, Any] = field(default_factory=dict)
    tags: dict[str, str] = field(default_factory=dict)


def load_manifest(source: str, config: str | None = None) -> list[TrialSpec]:
    """The trials of a YAML/CSV manifest, or of a folder/glob of bags with ``config``."""
    path = Path(source)
    if path.suffix.lower() in (".yaml", ".yml", ".csv") and not path.exists():
        raise ManifestError(f"manifest {source} does not exist")
    if path.suffix.lower() in (".yaml", ".yml") and path.is_file():
        specs = _from_yaml(path, config)
    elif path.suffix.lower() == ".csv" and path.is_file():
        specs = _from_csv(path, config)
    else:
        specs = _from_glob(source, config)
    if not specs:
        raise ManifestError(f"{source}: no trials listed")
    seen: dict[str, str] = {}
    for s in specs:
        if s.id in seen:
            raise ManifestError(
                f"{source}: trial id {s.id!r} is used twice ({seen[s.id]} and {s.bag}); "
                "give each trial an 'id'"
            )
        seen[s.id] = s.bag
    return specs


def trial_id(bag: str | Path, base: Path) -> str:
    """A file-name-safe id from the bag's path relative to ``base``."""
    p = Path(bag)
    try:
        rel = p.resolve().relative_to(base.resolve())
    except ValueError:
        rel = Path(p.name)
    text = "__".join(part for part in rel.parts if part not in ("", "."))
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", text) or "trial"


def _resolve(base: Path, value: object, what: str, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ManifestError(f"{where}: '{what}' must be a path")
    p = Path(value).expanduser()
    return str(p if p.is_absolute() else base / p)


def _subject(value: object, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ManifestError(f"{where}: 'subject' must be a mapping (mass, height, segments)")
    return dict(value)


def _from_yaml(path: Path, config: str | None) -> list[TrialSpec]:
    from exo_io.config import ConfigError, read_yaml_mapping

    try:
        raw = read_yaml_mapping(path) or {}
    except ConfigError as exc:
        raise ManifestError(str(exc)) from None
    unknown = set(raw) - {"config", "subject", "trials"}
    if unknown:
        raise ManifestError(
            f"{path}: unknown keys {sorted(unknown)}; known: config, subject, trials"
        )
    base = path.parent
    shared_cfg = _resolve(base, raw["config"], "config", str(path)) if "config" in raw else None
    shared_cfg = config or shared_cfg
    shared_subject = _subject(raw.get("subject"), str(path))
    trials = raw.get("trials")
    if not isinstance(trials, list):
        raise ManifestError(f"{path}: 'trials' must be a list of {{bag: ..., tags: ...}}")
    specs = []
    for i, t in enumerate(trials):
        where = f"{path}: trials[{i}]"
        if not isinstance(t, Mapping):
            raise ManifestError(f"{where}: must be a mapping with a 'bag'")
        extra = set(t) - {"bag", "config", "subject", "tags", "id"}
        if extra:
            raise ManifestError(
                f"{where}: unknown keys {sorted(extra)}; known: bag, config, subject, tags, id"
            )
        bag = _resolve(base, t.get("bag"), "bag", where)
        cfg = _resolve(base, t["config"], "config", where) if t.get("config") else shared_cfg
        if cfg is None:
            raise ManifestError(f"{where}: no 'config' (give one per trial or at the top)")
        tags = t.get("tags") or {}
        if not isinstance(tags, Mapping):
            raise ManifestError(f"{where}: 'tags' must be a mapping")
        subject = {**shared_subject, **_subject(t.get("subject"), where)}
        tid = str(t["id"]) if t.get("id") is not None else trial_id(bag, base)
        specs.append(TrialSpec(tid, bag, cfg, subject, {str(k): str(v) for k, v in tags.items()}))
    return specs


def _from_csv(path: Path, config: str | None) -> list[TrialSpec]:
    base = path.parent
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows or "bag" not in rows[0]:
        raise ManifestError(f"{path}: needs a header row with a 'bag' column")
    specs = []
    for i, row in enumerate(rows, start=2):
        where = f"{path}: line {i}"
        bag = _resolve(base, row.get("bag"), "bag", where)
        cfg_text = (row.get("config") or "").strip()
        cfg = _resolve(base, cfg_text, "config", where) if cfg_text else config
        if cfg is None:
            raise ManifestError(f"{where}: no config (a 'config' column or --config)")
        subject: dict[str, Any] = {}
        for key in SUBJECT_COLUMNS:
            text = (row.get(key) or "").strip()
            if not text:
                continue
            if key == "table":
                subject[key] = text
                continue
            try:
                subject[key] = float(text)
            except ValueError:
                raise ManifestError(f"{where}: '{key}' must be a number, got {text!r}") from None
        tags = {k: (v or "") for k, v in row.items() if k not in _RESERVED and k}
        tid = (row.get("id") or "").strip() or trial_id(bag, base)
        specs.append(TrialSpec(tid, bag, cfg, subject, tags))
    return specs


def _from_glob(pattern: str, config: str | None) -> list[TrialSpec]:
    if config is None:
        raise ManifestError(
            f"{pattern}: not a .yaml or .csv manifest; a folder or glob of bags needs --config"
        )
    p = Path(pattern)
    if p.is_dir() and not (p / "metadata.yaml").exists():
        base = p
        found = sorted(str(d) for d in p.iterdir() if (d / "metadata.yaml").exists())
    else:
        base = Path.cwd()
        found = sorted(str(Path(d)) for d in glob.glob(pattern) if Path(d).is_dir())  # noqa: PTH207
    if not found and not p.exists() and not glob.has_magic(pattern):
        raise ManifestError(f"{pattern}: no such file or folder")
    return [TrialSpec(trial_id(b, base), b, str(Path(config))) for b in found]


def fingerprint(spec: TrialSpec, extra: str = "") -> str:
    """A digest of everything a trial's result depends on: the bag's files (size and
    modification time), the configuration file's bytes, the overrides and ``extra``.
    """
    h = hashlib.sha256()
    h.update(repr((spec.bag, spec.config, sorted(spec.subject.items()), extra)).encode())
    bag = Path(spec.bag)
    files = sorted(bag.rglob("*")) if bag.is_dir() else [bag]
    for f in files:
        try:
            st = f.stat()
        except OSError:
            h.update(f"{f}:missing".encode())
            continue
        if f.is_file():
            h.update(f"{f.relative_to(bag) if bag.is_dir() else f.name}:{st.st_size}:"
                     f"{st.st_mtime_ns}".encode())
    try:
        h.update(Path(spec.config).read_bytes())
    except OSError:
        h.update(b"config:missing")
    return h.hexdigest()
