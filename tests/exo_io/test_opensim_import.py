"""``exo import opensim`` and ``exo config --from-osim`` on OpenSim's subject01 walk, then
``exo process``, against OpenSim's own inverse dynamics (``subject01_walk_ID.sto``).

Data shipped in the repository (CC BY 3.0, ``validation/opensim_subject01_walk/SOURCE.md``
and ``bags/opensim_subject01/README.md``), so these run in every checkout.

Bounds (N m/kg RMS over 0.5-2.0 s, clear of the filter edges; per kg of the 72.6 kg
subject) are issue 22's goals for hip and knee, held for the ankle too: 0.005 with
``knee: osim``, where the model is OpenSim's own (measured 0.0001-0.0003 N m/kg, at most
0.025 N m: the level of interpolation differences), and 0.035 with the hinge knee, a model
choice (measured 0.026-0.033 for hip and knee, the right hip largest; ankle 0.013-0.019).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from exo_cli import main as cli
from exo_core.names import COORDINATES
from exo_io.bag_out import InputError
from exo_io.bagio import read_bag
from exo_io.config import load_config, parse_config
from exo_io.opensim_import import import_opensim, read_loads
from exo_io.osim_subject import OsimError, osim_subject, read_osim
from exo_pipeline.offline import process_bag
from validation.opensim_subject01 import JOINT_COLUMNS, data_dir, planar_mapping, read_table
from validation.opensim_subject01 import read_osim as read_osim_planar

DATA = data_dir()
REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "bags" / "opensim_subject01"
MASS = 72.6
WINDOW = (0.5, 2.0)
GOAL = {"osim": 0.005, "hinge": 0.035}  # N m/kg RMS, issue 22


def _files() -> dict[str, Path]:
    return {"ik_path": DATA / "subject01_walk_IK.mot", "grf_path": DATA / "subject01_walk_grf.mot",
            "loads_path": DATA / "subject01_walk_grf.xml", "model_path": DATA / "subject01.osim"}


def rms_per_kg(bag: Path, cfg: dict) -> dict[str, float]:
    """Process ``bag`` with ``cfg`` and the RMS (N m/kg) against OpenSim per joint."""
    res = process_bag(bag, parse_config(cfg, "test"), show_progress=False)
    t = np.array([e.t for e in res.estimates])
    ref = read_table(SHIPPED / "subject01_walk_ID.sto")
    w = (t >= WINDOW[0]) & (t <= WINDOW[1])
    out = {}
    for joint, (col, sign) in JOINT_COLUMNS.items():
        ours = res.tau[:, COORDINATES.index(joint)]
        theirs = sign * np.interp(t, ref.time, ref[col])
        out[joint] = float(np.sqrt(np.mean((ours[w] - theirs[w]) ** 2))) / MASS
    return out


@pytest.fixture(scope="module")
def imported(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    bag = tmp_path_factory.mktemp("imp") / "s01"
    res = import_opensim(out=bag, **_files())
    return bag, res.config


@pytest.mark.parametrize("knee", ["osim", "hinge"])
def test_import_then_process_matches_opensim(imported: tuple[Path, dict], knee: str) -> None:
    bag, cfg = imported
    cfg = {**cfg, "subject": {**cfg["subject"], "knee": knee}}
    rms = rms_per_kg(bag, cfg)
    for joint, v in rms.items():
        assert v < GOAL[knee], f"{knee} {joint}: {v:.4f} N m/kg"


def test_shipped_bag_is_the_importers_and_matches_opensim(imported: tuple[Path, dict]) -> None:
    bag, cfg = imported
    shipped_cfg = yaml.safe_load((SHIPPED / "subject01_walk.yaml").read_text())
    assert shipped_cfg == cfg
    fresh = [(m.topic, m.stamp, _values(m.msg)) for m in read_bag(bag)]
    ship = [(m.topic, m.stamp, _values(m.msg)) for m in read_bag(SHIPPED / "subject01_walk")]
    assert len(fresh) == len(ship) == 151 + 2 * 1501
    for a, b in zip(fresh, ship, strict=True):
        assert a[:2] == b[:2]
        np.testing.assert_array_equal(a[2], b[2])
    rms = rms_per_kg(SHIPPED / "subject01_walk", shipped_cfg)
    assert max(rms.values()) < GOAL["osim"]


def _values(msg: object) -> np.ndarray:
    if hasattr(msg, "position"):
        return np.asarray(msg.position, float)
    f, m = msg.wrench.force, msg.wrench.torque  # type: ignore[attr-defined]
    return np.array([f.x, f.y, f.z, m.x, m.y, m.z])


def test_subject_from_osim_matches_the_planar_mapping() -> None:
    """The generic reader against the subject01-specific one (opensim.planar_mapping, its
    own parser and lumping): same segments, foot and hip separation; the thigh COM's 2 mm
    off the hip-knee line is kept here (com_x) and dropped there.
    """
    lumbar = 0.1
    ours = osim_subject(read_osim(DATA / "subject01.osim"), lumbar)
    ref = planar_mapping(read_osim_planar(DATA / "subject01.osim"), lumbar)
    # two parsers of the same numbers: round-off (1e-12 / 1e-9 below)
    assert ours.tilt_offset == pytest.approx(ref.tilt_offset, abs=1e-12)
    assert ours.thigh_offset == pytest.approx(ref.thigh_offset, abs=1e-12)
    for name, seg in ref.subject.segments.items():
        mine = ours.subject.segments[name]
        for key in ("length", "mass", "inertia"):
            assert getattr(mine, key) == pytest.approx(getattr(seg, key), rel=1e-9), name
    femur_com_y = 0.195031  # subject01.osim, femur_r mass_center Y (m, negative down)
    thigh = ours.subject.segments["thigh"]
    assert math.hypot(thigh.com, thigh.com_x) == pytest.approx(femur_com_y, abs=1e-9)
    assert thigh.com_x == pytest.approx(femur_com_y * math.sin(-ref.thigh_offset), rel=1e-9)
    assert ours.subject.foot == ref.subject.foot
    assert ours.subject.hip_separation == pytest.approx(ref.subject.hip_separation)
    assert ours.subject.total_mass == pytest.approx(MASS, abs=1e-3)  # as test_opensim_subject01
    # The knee path is zero at OpenSim's knee_angle = 0 (project knee = thigh_offset).
    assert ours.subject.knee_path is not None
    assert ours.subject.knee_path.offset(ours.thigh_offset) == pytest.approx((0, 0), abs=1e-12)


def test_config_from_osim_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "subject.yaml"
    assert cli.main(["config", "--from-osim", str(DATA / "subject01.osim"), "--out",
                     str(out)]) == 0
    cfg = load_config(out)
    assert cfg.subject.knee_path is not None
    assert cfg.biped().model.nv == 9 + 4  # two prescribed knee offsets per side
    capsys.readouterr()
    assert cli.main(["config", "--from-osim", str(DATA / "subject01.osim"), "--knee",
                     "hinge"]) == 0
    text = capsys.readouterr().out
    assert "knee: hinge" in text
    assert parse_config(yaml.safe_load(text), "stdout").biped().model.nv == 9


# ----------------------------------------------------------------- what is refused


def _loads(tmp_path: Path, body: str = "calcn_r", frame: str = "ground") -> Path:
    p = tmp_path / "loads.xml"
    p.write_text(
        f"""<OpenSimDocument Version="30000"><ExternalLoads><objects>
        <ExternalForce name="right"><applied_to_body>{body}</applied_to_body>
        <force_expressed_in_body>{frame}</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>ground_force_v</force_identifier>
        <point_identifier>ground_force_p</point_identifier>
        <torque_identifier>ground_torque_</torque_identifier></ExternalForce>
        </objects></ExternalLoads></OpenSimDocument>""")
    return p


def test_loads_refusals(tmp_path: Path) -> None:
    assert [f.foot for f in read_loads(_loads(tmp_path))] == ["foot_r"]
    with pytest.raises(InputError, match="acts on 'tibia_r'"):
        read_loads(_loads(tmp_path, body="tibia_r"))
    with pytest.raises(InputError, match="force_expressed_in_body is 'calcn_r'"):
        read_loads(_loads(tmp_path, frame="calcn_r"))
    bad = tmp_path / "bad.xml"
    bad.write_text("<a>")
    with pytest.raises(InputError, match="not XML"):
        read_loads(bad)
    with pytest.raises(InputError, match="no enabled ExternalForce"):
        read_loads(DATA / "subject01.osim")


def test_import_refusals(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = _files()
    with pytest.raises(InputError, match="give --mass"):
        import_opensim(out=tmp_path / "a", **{**f, "model_path": None})
    with pytest.raises(InputError, match="IK: no column 'pelvis_tilt'"):
        import_opensim(out=tmp_path / "b", **{**f, "ik_path": f["grf_path"]})
    old = tmp_path / "old.osim"
    old.write_text('<OpenSimDocument Version="30000"><Model name="m"/></OpenSimDocument>')
    with pytest.raises(InputError, match="format 30000"):
        import_opensim(out=tmp_path / "c", **{**f, "model_path": old})
    with pytest.raises(OsimError, match="not an OpenSim model"):
        read_osim(f["loads_path"])
    # On the command line: one line, exit 2.
    args = ["import", "opensim", "--ik", str(f["ik_path"]), "--grf", str(f["grf_path"]),
            "--loads", str(tmp_path / "missing.xml"), "--out", str(tmp_path / "d")]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "cannot read" in err[0]


def test_import_without_model_uses_the_tables(tmp_path: Path) -> None:
    f = {**_files(), "model_path": None}
    res = import_opensim(out=tmp_path / "t", mass=MASS, height=1.803, **f)
    cfg = parse_config(res.config, "t")
    assert cfg.subject.knee_path is None
    assert cfg.subject.mass == MASS


def test_trc_markers(tmp_path: Path) -> None:
    from exo_io.opensim_import import read_trc_markers

    trc = tmp_path / "m.trc"
    trc.write_text(
        "PathFileType\t4\t(X/Y/Z)\tm.trc\n"
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames\n100\t100\t2\t2\tmm\t100\t1\t2\n"
        "Frame#\tTime\tA\t\t\tB\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
        "1\t0.00\t1000\t900\t100\t0\t0\t0\n2\t0.01\t1000\t900\t100\t\t\t\n")
    s = read_trc_markers(trc)
    assert s.labels == ("A", "B")
    # OpenSim (X fwd, Y up, Z right) in mm -> world (x fwd, y left, z up) in m.
    np.testing.assert_allclose(s.values["position"][0, 0], [1.0, -0.1, 0.9])
    assert np.isnan(s.values["position"][1, 1]).all()
    res = import_opensim(out=tmp_path / "bag", trc_path=trc, **_files())
    msgs = list(read_bag(tmp_path / "bag", ["/mocap/markers"]))
    assert [m.stamp for m in msgs] == [0.0, 0.01]
    assert list(msgs[0].msg.names) == ["A", "B"]
    assert res.messages == 151 + 2 * 1501 + 2


def test_shipped_folder_has_attribution() -> None:
    text = (SHIPPED / "README.md").read_text()
    assert "CC BY 3.0" in text
    assert "John" in text
    assert "Delp" in text
    assert (SHIPPED / "subject01_walk" / "metadata.yaml").is_file()
    # OpenSim's result beside the bag is upstream's file (checksummed in SOURCE.md).
    sto = "subject01_walk_ID.sto"
    assert (SHIPPED / sto).read_bytes() == (DATA / sto).read_bytes()


def test_osim_refusals(tmp_path: Path) -> None:
    text = (DATA / "subject01.osim").read_text()
    # Turn the tibia's offset frame in the knee joint: the chain is no longer aligned at zero.
    i = text.index('<PhysicalOffsetFrame name="tibia_r_offset">')
    j = text.index("<orientation>0 0 0</orientation>", i)
    bad = text[:j] + "<orientation>0.2 0 0</orientation>" + text[j + 33:]
    (tmp_path / "tilt.osim").write_text(bad)
    with pytest.raises(OsimError, match="knee_r: at the zero pose its child body is turned"):
        osim_subject(read_osim(tmp_path / "tilt.osim"))
    (tmp_path / "nofoot.osim").write_text(text.replace('<Body name="calcn_r">',
                                                       '<Body name="heel_r">'))
    with pytest.raises(OsimError, match=r"missing bodies \['calcn_r'\]"):
        read_osim(tmp_path / "nofoot.osim")


def test_import_opensim_cli(tmp_path: Path) -> None:
    f = _files()
    assert cli.main(["import", "opensim", "--ik", str(f["ik_path"]), "--grf", str(f["grf_path"]),
                     "--loads", str(f["loads_path"]), "--model", str(f["model_path"]),
                     "--knee", "hinge", "--out", str(tmp_path / "b")]) == 0
    cfg = load_config(tmp_path / "b.yaml")
    assert cfg.subject.knee_path is None  # knee: hinge
    assert set(cfg.plates) == {"right", "left"}
    assert {p.foot for p in cfg.plates.values()} == {"foot_r", "foot_l"}
    assert cfg.filter.method == "butterworth"


def test_export_with_the_model_gives_back_the_ik_coordinates() -> None:
    """subject01's IK through the import's map and back through the export's
    (``exo export --model``): OpenSim's own angles (to rounding), the knee moment
    OpenSim's sign (d(knee)/dq = -1 for the Gait10dof18musc knee).
    """
    from exo_io.opensim_import import _table, project_coordinates
    from exo_io.sto_export import model_coordinates, model_forces

    ik = _table(DATA / "subject01_walk_IK.mot", "IK")
    os_ = osim_subject(read_osim(DATA / "subject01.osim"), 0.1)
    q = project_coordinates(ik, os_, os_.hip_in_pelvis)
    back = np.degrees(model_coordinates(q, os_))
    for c, name in (("pelvis_tilt", "pelvis_tilt"), ("hip_r", "hip_flexion_r"),
                    ("knee_r", "knee_angle_r"), ("ankle_l", "ankle_angle_l"),
                    ("knee_l", "knee_angle_l")):
        np.testing.assert_allclose(back[:, COORDINATES.index(c)], ik[name], rtol=0,
                                   atol=1e-10, err_msg=c)  # a round trip: round-off
    tau = np.ones_like(q)
    np.testing.assert_array_equal(model_forces(tau, q, os_)[:, COORDINATES.index("knee_r")],
                                  -np.ones(q.shape[0]))
