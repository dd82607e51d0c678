"""exo export: OpenSim storage files read back by a reader written here from OpenSim's header
rules (title, key=value lines, ``endheader``, labels, rows), not by the writer's module.
"""

from pathlib import Path

import numpy as np
import pytest

from exo_cli.main import main
from exo_core.names import COORDINATES, FEET
from exo_io import sto_export
from validation.opensim_subject01 import WINDOW, run_trial

pytestmark = pytest.mark.slow  # each test needs a processed synthetic walk

ROOT = Path(__file__).resolve().parents[2]
SUBJECT01 = ROOT / "validation" / "opensim_subject01_walk"
ID_STO = SUBJECT01 / "subject01_walk_ID.sto"
IK_MOT = SUBJECT01 / "subject01_walk_IK.mot"
# OpenSim's sign of each coordinate against the project's (SOURCE.md "Conventions"): the
# knee angle is negative in flexion, hip flexion and ankle dorsiflexion are positive.
KNEE_FLIPPED = {"knee_angle_r", "knee_angle_l"}


def read_storage(path: Path) -> tuple[list[str], dict[str, str], list[str], np.ndarray]:
    """(header lines, key=value pairs, labels, data) by OpenSim's storage rules."""
    lines = path.read_text(encoding="utf-8").splitlines()
    end = next(i for i, ln in enumerate(lines) if ln.strip() == "endheader")
    header = lines[:end]
    keys = dict(ln.split("=", 1) for ln in header if "=" in ln)
    labels = lines[end + 1].split("\t")
    data = np.loadtxt(lines[end + 2:], ndmin=2)
    assert data.shape == (int(keys["nRows"]), int(keys["nColumns"]))
    assert len(labels) == data.shape[1]
    return header, keys, labels, data


def _project(labels: list[str], data: np.ndarray, suffix: str, deg: float) -> np.ndarray:
    """OpenSim columns -> (T, 9) in the project's COORDINATES order and signs."""
    names = {"pelvis_tilt": "pelvis_tilt", "pelvis_x": "pelvis_tx", "pelvis_z": "pelvis_ty",
             "hip_r": "hip_flexion_r", "knee_r": "knee_angle_r", "ankle_r": "ankle_angle_r",
             "hip_l": "hip_flexion_l", "knee_l": "knee_angle_l", "ankle_l": "ankle_angle_l"}
    out = np.empty((data.shape[0], len(COORDINATES)))
    for i, c in enumerate(COORDINATES):
        name = names[c]
        translation = c in ("pelvis_x", "pelvis_z")
        label = name + ("_force" if translation and suffix else suffix)
        sign = -1.0 if name in KNEE_FLIPPED else 1.0
        out[:, i] = sign * data[:, labels.index(label)] * (1.0 if translation else deg)
    return out


def test_id_file_has_opensims_header_and_round_trips(tmp_path):
    head, keys, labels, data = read_storage(ID_STO)
    tau = _project(labels, data, "_moment", 1.0)
    out = sto_export.write_id_sto(tmp_path / "id.sto", data[:, 0], tau)
    head2, keys2, labels2, data2 = read_storage(out)
    assert head2[0] == head[0] == "Inverse Dynamics Generalized Forces"
    assert {k: v for k, v in keys2.items() if k != "nColumns"} == {
        k: v for k, v in keys.items() if k != "nColumns"}
    # OpenSim's columns in OpenSim's order; only the lumbar joint (not in the planar model) is
    # missing.
    assert labels2 == [x for x in labels if x != "lumbar_extension_moment"]
    idx = [labels.index(x) for x in labels2]
    # 8 decimals are written, OpenSim's file has 8: the values come back to half a digit.
    np.testing.assert_allclose(data2, data[:, idx], rtol=0, atol=5.1e-9)


def test_coordinates_round_trip_in_degrees(tmp_path):
    head, keys, labels, data = read_storage(IK_MOT)
    assert keys["inDegrees"] == "yes"
    q = _project(labels, data, "", np.pi / 180.0)
    out = sto_export.write_coordinates_mot(tmp_path / "q.mot", data[:, 0], q)
    head2, keys2, labels2, data2 = read_storage(out)
    assert head2[0] == head[0] == "Coordinates"
    assert keys2["inDegrees"] == "yes"
    assert labels2 == [x for x in labels if x != "lumbar_extension"]
    idx = [labels.index(x) for x in labels2]
    np.testing.assert_allclose(data2, data[:, idx], rtol=0, atol=5.1e-9)


def test_exported_subject01_moments_match_opensims_own_file(tmp_path):
    """The project's inverse dynamics of subject01, exported, against OpenSim's ID file
    column by column: same names and signs. The hinge knee is known to leave 1.9-2.4 N m RMS
    (the tibia translates with knee angle in OpenSim's model); a flipped sign would leave tens
    of N m.
    """
    res, _ = run_trial(SUBJECT01)
    out = sto_export.write_id_sto(tmp_path / "id.sto", res.t, res.tau)
    _, _, labels, mine = read_storage(out)
    _, _, ref_labels, ref = read_storage(ID_STO)
    win = (mine[:, 0] >= WINDOW[0]) & (mine[:, 0] <= WINDOW[1])
    for col in ("hip_flexion_r_moment", "knee_angle_r_moment", "ankle_angle_r_moment",
                "hip_flexion_l_moment", "knee_angle_l_moment", "ankle_angle_l_moment"):
        a = mine[win, labels.index(col)]
        b = ref[win, ref_labels.index(col)]
        rms = float(np.sqrt(np.mean((a - b) ** 2)))
        assert rms < 3.0, (col, rms)  # under SOURCE.md's 3.5 N m planar-vs-3D (not derived)


@pytest.fixture(scope="module")
def processed(tmp_path_factory, process_synthetic):
    d = tmp_path_factory.mktemp("export")
    _, res = process_synthetic(d, 3.0, 3, d / "csv_process")
    return d, res


def test_ground_reactions_are_the_plate_loads_in_opensim_axes(processed, tmp_path):
    d, res = processed
    assert main(["export", str(d / "out"), "--sto", str(tmp_path)]) == 0
    _, _keys, labels, data = read_storage(tmp_path / "ground_reactions.mot")
    t = np.array([e.t for e in res.estimates])
    np.testing.assert_allclose(data[:, 0], t, atol=5e-9)  # written to 8 decimals
    for foot, pre in (("foot_r", "ground_"), ("foot_l", "1_ground_")):
        loaded = np.array([foot in ld for ld in res.loads])
        assert loaded.any()
        assert (~loaded).any()
        force = np.array([ld[foot].force if foot in ld else np.zeros(3) for ld in res.loads])
        cop = np.array([ld[foot].cop for ld in res.loads if foot in ld])
        col = {k: data[:, labels.index(pre + k)] for k in (
            "force_vx", "force_vy", "force_vz", "force_px", "force_py", "force_pz")}
        # OpenSim ground: X forward, Y up, Z right (= -y of REP-103); 8 decimals (5e-9).
        np.testing.assert_allclose(col["force_vx"], force[:, 0], atol=5.1e-9)
        np.testing.assert_allclose(col["force_vy"], force[:, 2], atol=5.1e-9)
        np.testing.assert_allclose(col["force_vz"], -force[:, 1], atol=5.1e-9)
        # The plates' centre of pressure (exo_dynamics.contact, from the plate frame) on the
        # floor: the export recomputes it from the world-origin wrench, written to 8 decimals
        # (5e-9; the recomputation adds round-off only); were 1e-7
        np.testing.assert_allclose(col["force_px"][loaded], cop[:, 0], atol=5.1e-9)
        np.testing.assert_allclose(col["force_py"][loaded], cop[:, 2], atol=5.1e-9)
        np.testing.assert_allclose(col["force_pz"][loaded], -cop[:, 1], atol=5.1e-9)
    xml = (tmp_path / "external_loads.xml").read_text()
    assert xml.count("<ExternalForce") == len(FEET)
    assert "ground_reactions.mot" in xml


def test_csv_export_matches_process_csv(processed, tmp_path):
    d, _ = processed
    assert main(["export", str(d / "out"), "--csv", str(tmp_path)]) == 0
    for name in ("joint_states.csv", "joint_torques.csv"):
        a = (d / "csv_process" / name).read_text().splitlines()
        b = (tmp_path / name).read_text().splitlines()
        assert a[0] == b[0]
        x, y = (np.loadtxt(v[1:], delimiter=",") for v in (a, b))
        # the bag keeps stamps in whole nanoseconds; every other value is the float64 itself
        np.testing.assert_allclose(y[:, 0], x[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(y[:, 1:], x[:, 1:])


def test_export_refuses_a_bag_without_torques(processed, tmp_path, capsys):
    d, _ = processed
    assert main(["export", str(d / "in"), "--sto", str(tmp_path)]) == 2
    assert "no /exo/joint_torques" in capsys.readouterr().err
    assert main(["export", str(d / "out")]) == 2


def test_rows_with_nan_are_left_out(tmp_path):
    """OpenSim's legacy Storage reader reads NaN as 0 and shifts the row: such rows go."""
    t = np.array([0.0, 0.01, 0.02])
    tau = np.ones((3, len(COORDINATES)))
    tau[1, COORDINATES.index("knee_r")] = np.nan
    _, keys, _, data = read_storage(sto_export.write_id_sto(tmp_path / "id.sto", t, tau))
    assert keys["nRows"] == "2"
    np.testing.assert_array_equal(data[:, 0], [0.0, 0.02])
