"""Manifests: YAML, CSV and folder forms, and the errors a user sees."""

from __future__ import annotations

from pathlib import Path

import pytest

from exo_batch.manifest import ManifestError, TrialSpec, fingerprint, load_manifest


def _bag(path: Path) -> Path:
    path.mkdir(parents=True)
    (path / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (path / "x.mcap").write_bytes(b"\0" * 10)
    return path


def test_yaml_shared_config_overrides_and_tags(tmp_path: Path) -> None:
    _bag(tmp_path / "a")
    (tmp_path / "m.yaml").write_text(
        "config: c.yaml\nsubject: {height: 1.7}\ntrials:\n"
        "  - {bag: a, subject: {mass: 61}, tags: {condition: slow, speed: 1.1}}\n"
        "  - {bag: b/c, config: other.yaml, id: second}\n"
    )
    a, b = load_manifest(str(tmp_path / "m.yaml"))
    assert a == TrialSpec("a", str(tmp_path / "a"), str(tmp_path / "c.yaml"),
                          {"height": 1.7, "mass": 61}, {"condition": "slow", "speed": "1.1"})
    assert b.id == "second"
    assert b.config == str(tmp_path / "other.yaml")


def test_csv_columns(tmp_path: Path) -> None:
    (tmp_path / "m.csv").write_text(
        "bag,mass,height,subject,condition\nsub1/walk,70,1.8,S1,normal\nsub2/walk,,,S2,stiff\n"
    )
    a, b = load_manifest(str(tmp_path / "m.csv"), config="shared.yaml")
    assert a.id == "sub1__walk"
    assert a.subject == {"mass": 70.0, "height": 1.8}
    assert a.tags == {"subject": "S1", "condition": "normal"}
    assert b.subject == {}
    assert b.config == "shared.yaml"


def test_folder_of_bags(tmp_path: Path) -> None:
    for name in ("t2", "t1"):
        _bag(tmp_path / "bags" / name)
    (tmp_path / "bags" / "notes").mkdir()  # not a bag: no metadata.yaml
    specs = load_manifest(str(tmp_path / "bags"), config="c.yaml")
    assert [s.id for s in specs] == ["t1", "t2"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("trials:\n  - {bag: a}\n", "no 'config'"),
        ("config: c.yaml\ntrials:\n  - {bag: a}\n  - {bag: a}\n", "used twice"),
        ("config: c.yaml\ntrials:\n  - {bag: a, tag: {x: 1}}\n", "unknown keys ['tag']"),
        ("config: c.yaml\ntrial: []\n", "unknown keys ['trial']"),
        ("config: c.yaml\ntrials: []\n", "no trials"),
        ("config: c.yaml\ntrials:\n  - {bag: 3}\n", "'bag' must be a path"),
    ],
)
def test_yaml_errors(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "m.yaml").write_text(text)
    with pytest.raises(ManifestError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_manifest(str(tmp_path / "m.yaml"))


def test_csv_errors(tmp_path: Path) -> None:
    (tmp_path / "m.csv").write_text("bag,mass\na,heavy\n")
    with pytest.raises(ManifestError, match="line 2: 'mass' must be a number"):
        load_manifest(str(tmp_path / "m.csv"), config="c.yaml")
    (tmp_path / "n.csv").write_text("path\na\n")
    with pytest.raises(ManifestError, match="'bag' column"):
        load_manifest(str(tmp_path / "n.csv"), config="c.yaml")


def test_glob_needs_config(tmp_path: Path) -> None:
    with pytest.raises(ManifestError, match="needs --config"):
        load_manifest(str(tmp_path / "*"))
    with pytest.raises(ManifestError, match="no such file"):
        load_manifest(str(tmp_path / "absent"), config="c.yaml")


def test_fingerprint_follows_inputs(tmp_path: Path) -> None:
    bag = _bag(tmp_path / "a")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("subject: {mass: 60, height: 1.7}\n")
    spec = TrialSpec("a", str(bag), str(cfg))
    fp = fingerprint(spec)
    assert fingerprint(spec) == fp
    (bag / "x.mcap").write_bytes(b"\0" * 11)
    fp2 = fingerprint(spec)
    assert fp2 != fp
    cfg.write_text("subject: {mass: 61, height: 1.7}\n")
    assert fingerprint(spec) != fp2
    assert fingerprint(TrialSpec("a", str(bag), str(cfg), {"mass": 70})) != fingerprint(spec)


@pytest.mark.slow
def test_cli_bad_manifest_is_one_line_and_exit_2(tmp_path: Path) -> None:
    import subprocess
    import sys

    exo = Path(sys.executable).with_name("exo")
    (tmp_path / "m.yaml").write_text("trials:\n  - {bag: a}\n")
    proc = subprocess.run([str(exo), "batch", str(tmp_path / "m.yaml"), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stderr.startswith("exo batch: error: ")
    assert "no 'config'" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()
