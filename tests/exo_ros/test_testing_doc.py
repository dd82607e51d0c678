"""docs/testing.md's example runs as a user's package would run it: the code block copied
into a fresh folder (no project conftest, no pyproject) and pytest run there in a subprocess,
so every fixture must come from the installed plugin (entry point ``exo`` in ``pytest11``).
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

DOC = Path(__file__).resolve().parents[2] / "docs" / "testing.md"


def _example() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    assert len(blocks) == 1, "docs/testing.md should hold one python example"
    return blocks[0]


def test_docs_example_passes_in_a_package_of_its_own(tmp_path):
    (tmp_path / "test_hip_assist.py").write_text(_example(), encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "ROS_DOMAIN_ID")}
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "test_hip_assist.py"],
        check=False, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert "1 passed" in run.stdout
    assert "exo: ROS_DOMAIN_ID=" in run.stdout  # the plugin's header: loopback, own domain


def test_plugin_can_be_turned_off(tmp_path):
    (tmp_path / "test_off.py").write_text(
        "def test_no_fixture(request):\n"
        "    assert 'exo_suite' not in request.fixturenames\n"
        "    assert request.config.pluginmanager.get_plugin('exo') is None\n",
        encoding="utf-8",
    )
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:exo", "-p", "no:cacheprovider",
         "test_off.py"],
        check=False, cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "exo: ROS_DOMAIN_ID=" not in run.stdout
