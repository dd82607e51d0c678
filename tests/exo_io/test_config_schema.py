"""The config schema: issue 19's config rows give one clear line each, never a traceback."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

from exo_io.config import ConfigError, load_config, parse_config, read_yaml_mapping
from exo_io.config_schema import MAX_ALIASES

ROOT = Path(__file__).resolve().parents[2]


def _demo() -> dict:
    return dict(yaml.safe_load((ROOT / "config" / "demo.yaml").read_text()))


@pytest.mark.parametrize("path", sorted((ROOT / "config").glob("*.yaml")))
def test_shipped_configs_fit(path: Path) -> None:
    if path.name == "actuators.yaml":  # the motor catalogue, not a pipeline config
        return
    load_config(path)


@pytest.mark.parametrize(
    ("edit", "says"),
    [
        (lambda c: c["forceplates"]["right"].update(treshold=20),
         "forceplates.right.treshold: unknown key"),
        (lambda c: c.setdefault("grf", {}).update(colour="red"), "grf.colour: unknown key"),
        (lambda c: c["forceplates"]["right"].update(position=[1e300, 0, 0]),
         "forceplates.right.position.0: input should be less than or equal to 1000"),
        (lambda c: c["subject"].update(mass="heavy"),
         "subject.mass: input should be a valid number"),
        (lambda c: c["subject"].pop("height"), "subject.height: required key missing"),
        (lambda c: c.setdefault("grf", {}).update(max_gap=-1),
         "grf.max_gap: input should be greater than 0"),
        (lambda c: c.setdefault("kinematics", {}).update(jerk_psd=float("nan")),
         "kinematics.jerk_psd: input should be a finite number"),
        (lambda c: c.update(plates={}), "plates: unknown key"),
    ],
)
def test_bad_values_name_their_key(edit, says: str) -> None:
    cfg = _demo()
    edit(cfg)
    with pytest.raises(ConfigError) as err:
        parse_config(cfg, "demo.yaml")
    assert f"demo.yaml: {says}" in str(err.value)


def test_numbers_written_as_strings_are_numbers_everywhere() -> None:
    """YAML 1.1 reads ``5e-2`` and ``1e3`` as strings; both are read as numbers, in every
    section (issue 19: one was accepted then a TypeError, the other a ufunc error).
    """
    cfg = _demo()
    cfg.setdefault("grf", {})["max_gap"] = "5e-2"
    cfg.setdefault("kinematics", {})["jerk_psd"] = "1e3"
    out = parse_config(cfg)
    assert out.grf.max_gap == pytest.approx(0.05)
    assert out.filter.jerk_psd == pytest.approx(1000.0)


MAX_CALLS = 1_000_000
"""Python calls allowed to refuse an alias bomb: below 9**7, see test_alias_bomb_is_refused_fast."""


class _TooManyCalls(Exception):
    """The parse made more than MAX_CALLS Python calls: it walks the aliased tree."""


def _bomb(path: Path, levels: int) -> Path:
    """Nested aliases, 9 per level: 9**levels strings in a few hundred bytes."""
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels + 1)]
    lines += ["subject: {mass: 65, height: 1.78}", f"kinematics: {{filter: *a{levels}}}"]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("levels", [11, 13])
def test_alias_bomb_is_refused_fast(tmp_path: Path, levels: int) -> None:
    """A few hundred bytes of nested aliases (issue 19: a 39 MB error line, then 56 s and a
    MemoryError) give one short line quickly: beyond the alias bound at parse time (13
    levels, 117 aliases), or at the schema (11 levels, 99 aliases, 9**11 strings).
    """
    path = _bomb(tmp_path / "bomb.yaml", levels)
    # "Quickly" counted in Python calls, not seconds: an expansion or a walk of the aliased
    # tree visits at least 9**levels >= 3e10 leaves, one call each; so does a walk of only
    # its innermost 7 levels (9**7 = 4.8e6). MAX_CALLS is below that, so a walk fails here
    # (at once, not after hours), whatever the machine's speed.
    calls = 0

    def count(_frame: object, event: str, _arg: object) -> None:
        nonlocal calls
        if event == "call":
            calls += 1
            if calls > MAX_CALLS:
                raise _TooManyCalls(calls)

    sys.setprofile(count)
    try:
        with pytest.raises(ConfigError) as err:
            load_config(path)
    finally:
        sys.setprofile(None)
    print(f"\n{levels} levels: {calls} Python calls (cap {MAX_CALLS})")
    lines = str(err.value).splitlines()
    assert len(lines) <= 20
    assert all(len(line) < 300 for line in lines)
    if levels * 9 > MAX_ALIASES:
        assert f"more than {MAX_ALIASES} YAML aliases" in str(err.value)
    else:
        assert "kinematics.filter" in str(err.value)


def test_python_tags_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "evil.yaml"
    path.write_text("subject: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        read_yaml_mapping(path)


def test_the_schema_knows_every_ros_parameter_of_the_shipped_configs() -> None:
    """The nodes declare one ROS parameter per config leaf, described and typed by the
    schema: every leaf of every shipped config is a schema field.
    """
    from exo_io import config_schema
    from exo_ros import params

    root = Path(__file__).resolve().parents[2] / "config"
    for path in sorted(root.glob("*.yaml")):
        if path.name == "actuators.yaml":
            continue
        for name, value in params.flatten(params.read_yaml(path)).items():
            assert config_schema.field_of(name) is not None, (path.name, name)
            is_int = isinstance(value, int) and not isinstance(value, bool)
            assert is_int == config_schema.is_integer(name), name
    assert config_schema.describe("subject.mass").startswith("subject body mass (kg)")
    assert "one of kalman | rts | butterworth" in config_schema.describe("kinematics.filter")
    assert config_schema.field_of("kinematics.nope") is None
