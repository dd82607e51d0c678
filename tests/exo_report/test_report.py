"""exo report on a processed synthetic walk: the files, the page, the reference and the
input accounting it shows.
"""

import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from exo_cli.main import main, truth_rmse
from exo_core.names import JOINTS
from exo_report.accounting import read_accounting
from exo_report.data import read_opensim_reference
from exo_report.html import reference_rms, write_report

pytestmark = pytest.mark.slow  # each test needs a processed synthetic walk

ROOT = Path(__file__).resolve().parents[2]
ID_STO = ROOT / "validation" / "opensim_subject01_walk" / "subject01_walk_ID.sto"


@pytest.fixture(scope="module")
def processed(tmp_path_factory, process_synthetic):
    d = tmp_path_factory.mktemp("report")
    _, res = process_synthetic(d, 4.0, 5)
    return d, res


def test_report_files_and_page(processed, tmp_path):
    d, _ = processed
    out = tmp_path / "rep"
    assert main(["report", str(d / "out"), "--out", str(out), "--reference", str(d / "in"),
                 "--mass", "65"]) == 0
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["angle.png", "events.png", "power.png", "torque.png", "torque_speed.png"]
    page = (out / "report.html").read_text()
    assert sorted(re.findall(r'<img src="([^"]+)"', page)) == pngs
    for name in pngs:
        img = imread(out / name)
        assert img.shape[0] > 300
        assert img.shape[1] > 1000
    for text in ("Against the reference: ground truth", "Input accounting",
                 "/forceplate/right/wrench", "/joint_states/measured", "Actuator sizing"):
        assert text in page


def test_reference_error_is_the_demos_truth_rmse(processed):
    """The page's torque RMS against /truth equals exo demo's (cli.truth_rmse: matched by
    stamp, no interpolation), to float rounding.
    """
    from exo_msgs_py import topics
    from exo_report.data import read_joint_series, read_reference

    d, res = processed
    s = read_joint_series(d / "out", topics.JOINT_TORQUES, topics.JOINT_STATES)
    ref = read_reference(d / "out", [str(d / "in")])
    assert ref is not None
    assert "ground truth" in ref.label
    mine = reference_rms(s, ref)
    demo = truth_rmse(d / "in", res)
    for j in JOINTS:
        assert mine[j][0] == pytest.approx(demo[j], rel=1e-9)


def test_accounting_in_the_bag_is_the_runs(processed):
    d, res = processed
    acc = read_accounting(d / "out")
    assert acc is not None
    st = res.stats
    assert set(acc.topics) == set(st.topics())
    for topic, c in acc.topics.items():
        assert (c.received, c.used, c.rejected) == st.counts(topic)
    assert any("/truth/joint_torques" in n for n in acc.notes)  # ignored topics listed


def test_opensim_reference_in_the_projects_signs():
    ref = read_opensim_reference([ID_STO])
    raw = np.loadtxt(ID_STO, skiprows=7)
    labels = ID_STO.read_text().splitlines()[6].split("\t")
    np.testing.assert_allclose(ref.tau[:, JOINTS.index("knee_r")],
                               -raw[:, labels.index("knee_angle_r_moment")])
    np.testing.assert_allclose(ref.tau[:, JOINTS.index("hip_l")],
                               raw[:, labels.index("hip_flexion_l_moment")])


def test_report_refuses_bags_it_cannot_use(processed, tmp_path, capsys):
    d, _ = processed
    assert main(["report", str(d / "in"), "--out", str(tmp_path)]) == 2
    assert "no /exo/joint_torques" in capsys.readouterr().err
    with pytest.raises(ValueError, match="does not exist"):
        write_report(d / "out", tmp_path, [str(tmp_path / "missing.sto")])
