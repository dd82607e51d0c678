"""What a newcomer meets on the command line: ``exo size ... | head`` ends quietly, the
progress bars cover every stage of ``exo process`` and ``exo synth``, the OpenSim example runs
from the shipped files only.
"""

import io
import subprocess
import sys
from pathlib import Path

import pytest

from exo_io.config import load_config
from exo_io.progress import StageBar
from exo_pipeline.offline import process_bag
from exo_sim.walk_bag import SynthSettings, write_synthetic

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "walk_5kmh"
CONFIG = ROOT / "config" / "demo.yaml"
EXO = [sys.executable, "-m", "exo_cli.main"]
SIZE = [*EXO, "size", str(BAG), "--config", str(CONFIG), "--truth"]


def _clean(stderr: str) -> None:
    for word in ("Traceback", "BrokenPipeError", "Exception ignored"):
        assert word not in stderr, stderr


@pytest.mark.slow  # a whole exo size / exo process run
def test_size_into_head_ends_quietly():
    run = subprocess.run(
        ["bash", "-c", 'set -o pipefail; "$@" 2>err.txt | head -1; echo "status ${PIPESTATUS[0]}"',
         "sh", *SIZE],
        check=False, capture_output=True, text=True, cwd=ROOT / "bags", timeout=120,
    )
    err = (ROOT / "bags" / "err.txt").read_text()
    (ROOT / "bags" / "err.txt").unlink()
    lines = run.stdout.splitlines()
    assert len(lines) == 2, run.stdout
    assert lines[0].strip()  # the table's first line
    assert lines[1] in ("status 0", "status 141"), lines  # 141: stopped by the closed pipe
    _clean(err)


@pytest.mark.slow  # a whole exo size / exo process run
def test_reader_gone_before_output_is_status_141_without_traceback():
    # the reader closes before exo writes a byte: every write fails with EPIPE
    proc = subprocess.Popen(SIZE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 141, err
    _clean(err)


@pytest.mark.slow  # a whole exo size / exo process run
def test_process_progress_covers_reading_and_writing(tmp_path):
    buf = io.StringIO()
    bar = StageBar(file=buf, force=True)
    res = process_bag(BAG, load_config(CONFIG), tmp_path / "out", tmp_path / "csv",
                      show_progress=bar)
    bar.close()
    assert bar.stages == ["reading bag", "joint states", "torques", "gait events and phase",
                          "writing bag", "writing CSV"]
    shown = buf.getvalue()
    for stage in bar.stages:
        assert stage in shown, stage
    n = res.frames
    assert "torques: 100%" in shown
    assert f"{n}/{n}" in shown


@pytest.mark.slow
def test_synth_progress_shows_simulation_and_writing(tmp_path):
    buf = io.StringIO()
    bar = StageBar(file=buf, force=True)
    facts = write_synthetic(tmp_path / "walk", SynthSettings(duration=2.0), bar)
    bar.close()
    assert bar.stages == ["simulating", "writing bag"]
    n = facts["frames"]
    assert "writing bag: 100%" in buf.getvalue()
    assert f"{n}/{n}" in buf.getvalue()


@pytest.mark.slow
def test_quiet_and_piped_runs_show_no_bar(tmp_path):
    run = subprocess.run([*EXO, "synth", "--out", str(tmp_path / "w"), "--duration", "1"],
                         check=True, capture_output=True, text=True, timeout=120)
    assert run.stderr == ""  # stderr is not a terminal: no bar
    assert "wrote" in run.stdout


@pytest.mark.slow
def test_opensim_example_reads_nothing_outside_the_repository():
    """Run examples/opensim_subject01.py with an audit hook that fails any file opened outside
    the checkout, the venv and the interpreter (``../shared`` in particular).
    """
    allowed = [ROOT, Path(sys.prefix).resolve(), Path(sys.base_prefix).resolve(),
               Path("/tmp"), Path("/dev"), Path("/proc"), Path("/etc"), Path("/usr"),
               Path("/sys"), Path.home()]
    code = f"""
import runpy, sys
from pathlib import Path
allowed = [Path(p) for p in {[str(p) for p in allowed]!r}]
shared = Path({str(ROOT.parent / "shared")!r})  # refused wherever the checkout is (even in /tmp)
def hook(event, args):
    if event == "open" and isinstance(args[0], (str, bytes)):
        p = Path(args[0] if isinstance(args[0], str) else args[0].decode()).resolve()
        if p.is_relative_to(shared) or not any(p.is_relative_to(a) for a in allowed):
            raise RuntimeError(f"opened outside the repository: {{p}}")
sys.addaudithook(hook)
try:  # the hook works: a file beside the checkout is refused
    open({str(ROOT.parent / "shared" / "DESIGN.md")!r})
    sys.exit(3)
except RuntimeError:
    pass
sys.argv = ["opensim_subject01.py"]
runpy.run_path({str(ROOT / "examples" / "opensim_subject01.py")!r}, run_name="__main__")
"""
    run = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True,
                         text=True, cwd=ROOT, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "hip" in run.stdout
    assert "RMS N m" in run.stdout


def test_make_install_puts_exo_on_path(tmp_path):
    venv = Path(sys.prefix)
    stamp = venv / ".exo-stamp"
    subprocess.run(
        ["make", "-s", "-o", str(stamp), "install", f"PREFIX={tmp_path}", f"VENV={venv}"],
        check=True, cwd=ROOT, capture_output=True, text=True, timeout=60,
    )
    env = {"PATH": f"{tmp_path / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path)}
    run = subprocess.run(["exo", "--help"], check=True, capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=60)
    assert "commands:" in run.stdout
