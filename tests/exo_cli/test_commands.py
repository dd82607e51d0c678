"""Every ``exo`` command as a user runs it: a subprocess on the installed entry point
(``.venv/bin/exo``), one success and the error paths a user meets (exit 2, one line
``exo COMMAND: error: ...`` on stderr, no traceback, nothing written).

Small inputs throughout: a 3 s synthetic walk (two strides per leg, enough for the gait
report), its ``exo process`` output, the OpenSim subject01 files and one subject of the
capacitive-walk subset shipped in ``validation/``. Each run starts a Python process that
imports the pipeline (about 2-4 s on the shared 2-core machine), so all are marked slow.
``test_every_command_has_a_test_here`` keeps the list in step with ``exo --help``.
"""

from __future__ import annotations

import importlib.util
import os
import random
import shutil
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from exo_io.bagio import read_bag

ROOT = Path(__file__).resolve().parents[2]
EXO = str(Path(sys.executable).with_name("exo"))
DEMO_CONFIG = ROOT / "config" / "demo.yaml"
OSIM = ROOT / "validation" / "opensim_subject01_walk"
SENSE = ROOT / "validation" / "capacitive_walk_subset" / "Sub01" / "OpenSim_Sub01_CSBaseline"
JS = "/joint_states/measured"

pytestmark = pytest.mark.slow


def exo(*args: object, timeout: float = 300, **kw: object) -> subprocess.CompletedProcess:
    """``exo ARGS`` as a user's shell runs it (a generous timeout, never a threshold)."""
    return subprocess.run([EXO, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, check=False, **kw)


def _ok(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    return done.stdout


def _user_error(done: subprocess.CompletedProcess, command: str, says: str) -> None:
    """Exit 2 and one line naming the command and the problem, no traceback."""
    assert done.returncode == 2, (done.returncode, done.stderr[-3000:])
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert lines[-1].startswith(f"exo {command}: error: "), done.stderr
    assert says in lines[-1], done.stderr
    usage = [ln for ln in lines[:-1] if not ln.startswith(("usage:", " "))]
    assert not usage, done.stderr  # only argparse's usage lines may come before it


@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``exo synth``'s success: a 3 s walk with ground truth."""
    path = tmp_path_factory.mktemp("cli") / "walk"
    out = _ok(exo("synth", "--out", path, "--duration", 3))
    assert f"wrote {path}: 300 kinematic frames" in out
    return path


@pytest.fixture(scope="module")
def processed(walk: Path) -> Path:
    """``exo process``'s success on it, with CSV files."""
    out, csv = walk.parent / "out", walk.parent / "csv"
    text = _ok(exo("process", walk, "--config", DEMO_CONFIG, "--out", out, "--csv", csv,
                   "--quiet"))
    assert f"wrote {out}" in text
    assert "gait cycles found (forceplate): right 2, left 2" in text
    return out


# ----------------------------------------------------------------------------- successes


def test_synth_and_process(walk: Path, processed: Path) -> None:
    counts: dict[str, int] = {}
    for m in read_bag(processed):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts["/exo/joint_torques"] == counts["/exo/joint_states"] == 300
    rows = (walk.parent / "csv" / "joint_torques.csv").read_text().splitlines()
    assert len(rows) == 1 + 300


def test_demo(tmp_path: Path) -> None:
    """``exo demo``; its RMSE table is the one the README's accuracy table and
    docs/accuracy.md quote (printed here with ``pytest -s``), to the 0.1 N m they give.
    """
    import re

    text = _ok(exo("demo", "--out", tmp_path / "demo", "--quiet"))
    assert "walk_5kmh" in text
    assert (tmp_path / "demo" / "metadata.yaml").is_file()
    from decimal import ROUND_HALF_UP, Decimal

    rmse = dict(re.findall(r"^  ([a-z]+_[rl]) +([0-9.]+) +[0-9.]+$",
                           text.split("torque RMSE")[1], flags=re.M))
    print("\nexo demo: torque RMSE N m", rmse)
    assert len(rmse) == 6

    def tenth(printed: str) -> str:  # the printed 2 decimals, rounded as a reader does
        return str(Decimal(printed).quantize(Decimal("0.1"), ROUND_HALF_UP))

    quoted = ", ".join(f"{j} {tenth(rmse[j + '_r'])}/{tenth(rmse[j + '_l'])}"
                       for j in ("hip", "knee", "ankle")) + " N m"
    for doc in (ROOT / "README.md", ROOT / "docs" / "accuracy.md"):
        assert quoted in doc.read_text(), (doc.name, quoted)


def test_urdf(tmp_path: Path) -> None:
    _ok(exo("urdf", "--config", DEMO_CONFIG, "--out", tmp_path / "m.urdf"))
    robot = ET.parse(tmp_path / "m.urdf").getroot()
    assert robot.tag == "robot"
    joints = {j.get("name") for j in robot.iter("joint")}
    assert {"hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"} <= joints


def test_export(processed: Path, tmp_path: Path) -> None:
    text = _ok(exo("export", processed, "--sto", tmp_path / "sto", "--csv", tmp_path / "csv"))
    assert "wrote" in text
    assert {p.name for p in (tmp_path / "sto").iterdir()} >= {
        "inverse_dynamics.sto", "coordinates.mot", "ground_reactions.mot", "external_loads.xml"}
    assert len((tmp_path / "csv" / "joint_torques.csv").read_text().splitlines()) == 301


def test_report(processed: Path, tmp_path: Path) -> None:
    text = _ok(exo("report", processed, "--out", tmp_path / "rep"))
    assert "report.html" in text
    assert (tmp_path / "rep" / "report.html").stat().st_size > 0
    assert {p.suffix for p in (tmp_path / "rep").iterdir()} == {".html", ".png"}


def test_size(walk: Path) -> None:
    text = _ok(exo("size", walk, "--config", DEMO_CONFIG, "--truth"))
    for joint in ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"):
        assert joint in text
    assert "note: torques from /truth/joint_torques" in text


def test_seeds() -> None:
    assert "seed 000" in _ok(exo("seeds", "000"))


def test_bag_recover_writes_missing_metadata(walk: Path, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    shutil.copytree(walk, bag)
    (bag / "metadata.yaml").unlink()
    _ok(exo("bag", "recover", bag))
    assert (bag / "metadata.yaml").is_file()
    assert [m.log_ns for m in read_bag(bag)] == [m.log_ns for m in read_bag(walk)]


def test_config_from_osim(tmp_path: Path) -> None:
    _ok(exo("config", "--from-osim", OSIM / "subject01.osim", "--out", tmp_path / "c.yaml"))
    subject = yaml.safe_load((tmp_path / "c.yaml").read_text())["subject"]
    assert subject["mass"] == pytest.approx(72.6, abs=0.05)  # the model's body masses


def test_import_opensim(tmp_path: Path) -> None:
    text = _ok(exo("import", "opensim", "--ik", OSIM / "subject01_walk_IK.mot",
                   "--grf", OSIM / "subject01_walk_grf.mot",
                   "--loads", OSIM / "subject01_walk_grf.xml",
                   "--model", OSIM / "subject01.osim", "--out", tmp_path / "b"))
    assert "151 IK frames" in text  # the .mot file's rows
    assert (tmp_path / "b.yaml").is_file()
    assert sum(m.topic == JS for m in read_bag(tmp_path / "b")) == 151


def _trc_size() -> tuple[int, int]:
    """(NumFrames, NumMarkers) of the shipped Accel.trc, from its header."""
    head = Path(f"{SENSE}_Accel.trc").read_text().splitlines()[:3]
    row = dict(zip(head[1].split("\t"), head[2].split("\t"), strict=True))
    return int(row["NumFrames"]), int(row["NumMarkers"])


def test_import_opensense_then_calibrate(tmp_path: Path) -> None:
    bag = tmp_path / "sense"
    _ok(exo("import", "opensense", "--accel", f"{SENSE}_Accel.trc", "--gyro",
            f"{SENSE}_Gyro.trc", "--mass", 70, "--height", 1.75, "--out", bag))
    assert (tmp_path / "sense.yaml").is_file()
    frames, sensors = _trc_size()  # 1200 samples of 8 sensors, torso included
    imu = [m for m in read_bag(bag) if m.topic.startswith("/imu/")]
    assert len({m.topic for m in imu}) == sensors
    assert len(imu) == sensors * frames
    text = _ok(exo("calibrate", bag, "--config", tmp_path / "sense.yaml",
                   "--out", tmp_path / "cal.yaml"))
    assert "standing start" in (tmp_path / "cal.yaml").read_text()
    assert "error" not in text


def test_import_imu(tmp_path: Path) -> None:
    text = _ok(exo("import", "imu", f"{SENSE}_Accel.trc", f"{SENSE}_Gyro.trc", "--mass", 70,
                   "--height", 1.75, "--out", tmp_path / "imu"))
    frames, sensors = _trc_size()
    kept = sensors - 1  # the torso has no contract topic here (docs/import.md)
    assert f"wrote {tmp_path / 'imu'}: {kept * frames} messages from {kept} sensors" in text


def _c3d_writer():
    spec = importlib.util.spec_from_file_location(
        "c3d_import_helpers", ROOT / "tests" / "exo_io" / "test_c3d_import.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_import_c3d(tmp_path: Path) -> None:
    import numpy as np

    helpers = _c3d_writer()
    helpers.write_c3d(tmp_path / "c.c3d",
                      [{"type": 2, "corners": helpers.CORNERS, "origin": [0, 0, -40.0],
                        "channel": [1, 2, 3, 4, 5, 6]}], np.zeros((6, 20)),
                      ["N"] * 3 + ["Nmm"] * 3)
    _ok(exo("import", "c3d", tmp_path / "c.c3d", "--mass", 70, "--height", 1.75,
            "--out", tmp_path / "c"))
    cfg = yaml.safe_load((tmp_path / "c.yaml").read_text())
    assert list(cfg["forceplates"]) == ["fp1"]
    assert sum(m.topic == "/forceplate/fp1/wrench" for m in read_bag(tmp_path / "c")) == 20


def _env() -> dict[str, str]:
    """A ROS domain of the test's own (the suite's random one, or a fresh one)."""
    domain = os.environ.get("ROS_DOMAIN_ID") or str(random.SystemRandom().randint(0, 100))
    return {**os.environ, "ROS_DOMAIN_ID": domain}


def test_run_and_node() -> None:
    for args in (["run", "--config", DEMO_CONFIG, "--duration", 1],
                 ["node", "gait_phase", "--config", DEMO_CONFIG, "--duration", 1]):
        done = exo(*args, env=_env())
        _ok(done)
        assert "running" in done.stdout + done.stderr, done.stdout + done.stderr


def test_play_into_record(walk: Path, tmp_path: Path) -> None:
    """``exo record`` of what ``exo play`` publishes, message for message: play waits for the
    recorder's subscription and for its acknowledgements (reliable both ways, 300 messages
    in queues of 1000); the recorder's --duration is only the generous end of the window.
    """
    env = _env()
    rec = subprocess.Popen([EXO, "record", "--out", str(tmp_path / "rec"), "--duration", "20",
                            JS], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    try:
        played = _ok(exo("play", walk, "--rate", 0, "--topics", JS, "--wait", 20, env=env))
        out, err = rec.communicate(timeout=120)
    finally:
        if rec.poll() is None:
            rec.send_signal(signal.SIGINT)
            rec.wait(30)
    assert rec.returncode == 0, err
    assert "exo play: published 300 messages on 1 topics" in played
    assert f"({JS}: 300)" in out
    back = [m.msg.header.stamp for m in read_bag(tmp_path / "rec")]
    sent = [m.msg.header.stamp for m in read_bag(walk, [JS])]
    assert [(s.sec, s.nanosec) for s in back] == [(s.sec, s.nanosec) for s in sent]


# ----------------------------------------------------------------------------- errors


ERRORS = [
    # (command line, the one line's command, what it says); {walk}, {out}, {tmp}, {file}
    (["demo", "--out", "{file}/x", "--quiet"], "demo", "cannot create bag"),
    (["process", "{tmp}/nope", "--config", "{demo}", "--out", "{out}"], "process",
     "does not exist"),
    (["process", "{truncated}", "--config", "{demo}", "--out", "{out}"], "process",
     "is truncated"),
    (["process", "{empty}", "--config", "{demo}", "--out", "{out}"], "process",
     "no .mcap or .db3 file"),
    (["process", "{walk}", "--config", "{file}", "--out", "{out}"], "process",
     "not valid YAML"),
    (["process", "{walk}", "--config", "{tmp}/nope.yaml", "--out", "{out}"], "process",
     "cannot read config"),
    (["process", "{walk}", "--config", "{demo}", "--out", "{file}/x"], "process",
     "cannot create bag"),
    (["process", "{walk}", "--config", "{demo}", "--out", "{out}", "--csv", "{file}/c"],
     "process", "cannot write CSV files"),
    (["synth", "--out", "{file}"], "synth", "already exists"),
    (["urdf", "--config", "{tmp}/nope.yaml"], "urdf", "cannot read config"),
    (["run", "--config", "{tmp}/nope.yaml", "--duration", "1"], "run", "cannot read config"),
    (["node", "gait_phase", "--config", "{tmp}/nope.yaml", "--duration", "1"], "node",
     "cannot read config"),
    (["play", "{tmp}/nope", "--wait", "0"], "play", "does not exist"),
    (["play", "{truncated}", "--wait", "0"], "play", "is truncated"),
    (["record", "--out", "{file}", "--duration", "1", JS], "record", "already exists"),
    (["size", "{tmp}/nope", "--config", "{demo}"], "size", "does not exist"),
    (["size", "{walk}", "--config", "{demo}", "--actuators", "{tmp}/nope.yaml"], "size",
     "cannot read actuator config"),
    (["seeds", "009"], "seeds", "invalid choice"),
    (["bag", "recover", "{empty}"], "bag", "no .mcap or .db3 file"),
    (["bag", "recover", "{file}"], "bag", "not a folder"),
    (["import", "opensim", "--ik", "{tmp}/n.mot", "--grf", "{tmp}/n.mot", "--loads",
      "{tmp}/n.xml", "--out", "{out}"], "import", "cannot read"),
    (["import", "opensense", "--accel", "{tmp}/n_Accel.trc", "--gyro", "{tmp}/n_Gyro.trc",
      "--mass", "70", "--height", "1.75", "--out", "{out}"], "import", "cannot read"),
    (["import", "c3d", "{file}", "--mass", "70", "--height", "1.75", "--out", "{out}"],
     "import", "valid c3d"),
    (["import", "imu", "{tmp}/n.csv:pelvis", "--mass", "70", "--height", "1.75", "--out",
      "{out}"], "import", "cannot read"),
    (["calibrate", "{walk}", "--config", "{demo}", "--out", "{out}.yaml"], "calibrate",
     "no /imu/<segment> topic"),
    (["config", "--from-osim", "{file}", "--out", "{out}.yaml"], "config", "not XML"),
    (["export", "{walk}", "--csv", "{out}"], "export", "is it an `exo process` output bag?"),
    (["report", "{walk}", "--out", "{out}"], "report", "is it an `exo process` output bag?"),
    (["batch", "{tmp}/nope.yaml", "--out", "{out}"], "batch", "does not exist"),
]


@pytest.fixture(scope="module")
def broken(walk: Path) -> dict[str, Path]:
    """A bag cut short (the mcap file's second half gone, as a killed recorder leaves it),
    an empty folder, and a text file where a bag, a config or a model is expected.
    """
    root = walk.parent / "broken"
    root.mkdir()
    truncated = root / "truncated"
    shutil.copytree(walk, truncated)
    mcap = next(truncated.glob("*.mcap"))
    os.truncate(mcap, mcap.stat().st_size // 2)
    (root / "empty").mkdir()
    (root / "notes.txt").write_text("```bash\nnot a bag, a config nor a model\n```\n")
    return {"truncated": truncated, "empty": root / "empty", "file": root / "notes.txt"}


@pytest.mark.parametrize(("args", "command", "says"), ERRORS,
                         ids=[" ".join(a[:2]) + f" {i}" for i, (a, _, _) in enumerate(ERRORS)])
def test_user_errors(walk: Path, broken: dict[str, Path], tmp_path: Path,
                     args: list[str], command: str, says: str) -> None:
    out = tmp_path / "out"
    fill = {"walk": walk, "out": out, "tmp": tmp_path, "demo": DEMO_CONFIG, **broken}
    before = sorted(p.name for p in tmp_path.iterdir())
    done = exo(*[a.format(**fill) for a in args], env=_env())
    _user_error(done, command, says)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
    assert not broken["file"].with_name("notes.txt.orig").exists()


SUCCESS = {
    "demo": "test_demo", "process": "test_synth_and_process", "synth": "test_synth_and_process",
    "urdf": "test_urdf", "run": "test_run_and_node", "node": "test_run_and_node",
    "play": "test_play_into_record", "record": "test_play_into_record", "size": "test_size",
    "seeds": "test_seeds", "bag": "test_bag_recover_writes_missing_metadata",
    "import": "test_import_opensim", "calibrate": "test_import_opensense_then_calibrate",
    "config": "test_config_from_osim", "export": "test_export", "report": "test_report",
    "batch": "tests/exo_batch/test_batch_cluster.py::test_existing_scheduler",
}
"""Each command's success test (``exo batch`` runs a Dask cluster: tested in its own module)."""


def test_every_command_has_a_test_here() -> None:
    """The commands of ``exo --help`` (and the kinds of ``exo import --help``) each have a
    success test and an error case here: a new command fails this until it has both.
    """
    import re

    listed = set(re.findall(r"^    ([a-z]+)\b", _ok(exo("--help")), flags=re.M))
    assert len(listed) >= 17
    assert listed == set(SUCCESS), sorted(listed ^ set(SUCCESS))
    for name in SUCCESS.values():
        if "::" in name:
            path, func = name.split("::")
            assert f"def {func}(" in (ROOT / path).read_text()
        else:
            assert callable(globals()[name]), name
    assert listed <= {a[0] for a, _, _ in ERRORS}
    kinds = re.findall(r"\{([a-z0-9,]+)\}", _ok(exo("import", "--help")))[0]
    assert set(kinds.split(",")) <= {a[1] for a, _, _ in ERRORS if a[0] == "import"}
    assert set(kinds.split(",")) <= {n.split("_")[2] for n in globals()
                                     if n.startswith("test_import_")}
