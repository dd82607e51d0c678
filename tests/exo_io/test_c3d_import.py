"""``exo import c3d``: small C3D files written here with ezc3d (the reader's own library),
with plate signals made from a known load on the body, read back through the importer, the
bag and the config's plate pose (``exo_dynamics.contact.plate_load``).

The signals are built from the load by statics written out here (type 2: force and moment
about the transducer origin; type 4: the calibration matrix solved for the volts; type 3:
the eight Kistler sensor forces from a least-squares split of the load between the four
sensors), not by the importer's formulas, and the hand-worked case is checked against
numbers computed on paper. The tolerances (1e-6 N, 1e-9 m) are float32 storage in the C3D
file: ezc3d stores analogs as 32-bit floats (7 significant digits on loads of ~1000 N).
"""

from __future__ import annotations

from pathlib import Path

import ezc3d
import numpy as np
import pytest
import yaml

from exo_cli import main as cli
from exo_dynamics.contact import Plate, plate_load
from exo_io.bag_out import InputError
from exo_io.bagio import read_bag
from exo_io.c3d_import import axis_map, import_c3d
from exo_io.config import load_config

MM = 1e-3


def _int_param(c: ezc3d.c3d, group: str, name: str, values: np.ndarray) -> None:
    arr = np.asarray(values)
    p = ezc3d.ezc3d.Parameter(name, "")
    p.set([int(v) for v in arr.reshape(-1, order="F")], [int(d) for d in arr.shape])
    c._storage["parameters"].add_parameter(group, p)  # ezc3d's route for int parameters


def write_c3d(path: Path, plates: list[dict], analogs: np.ndarray, units: list[str],
              markers: np.ndarray | None = None, point_units: str = "mm") -> None:
    """A C3D file at 100 Hz points, 1000 Hz analogs, with the given plates and channels."""
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["UNITS"]["value"] = [point_units]
    n_frames = analogs.shape[1] // 10
    if markers is None:
        markers = np.zeros((n_frames, 1, 3))
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(f"M{i}" for i in range(markers.shape[1]))
    pts = np.ones((4, markers.shape[1], n_frames))
    pts[:3] = markers.transpose(2, 1, 0)
    c["data"]["points"] = pts
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(f"A{i}" for i in range(len(analogs)))
    c["data"]["analogs"] = analogs[None]
    c.add_parameter("ANALOG", "UNITS", units)
    _int_param(c, "FORCE_PLATFORM", "USED", np.array([len(plates)]))
    _int_param(c, "FORCE_PLATFORM", "TYPE", np.array([p["type"] for p in plates]))
    c.add_parameter("FORCE_PLATFORM", "CORNERS", np.stack([p["corners"] for p in plates], -1))
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.stack([p["origin"] for p in plates], -1))
    width = max(len(p["channel"]) for p in plates)
    ch = np.zeros((width, len(plates)), int)
    for k, p in enumerate(plates):
        ch[: len(p["channel"]), k] = p["channel"]
    _int_param(c, "FORCE_PLATFORM", "CHANNEL", ch)
    if any("cal" in p for p in plates):
        c.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", np.stack(
            [p.get("cal", np.eye(6)) for p in plates], -1))
    c.write(str(path))


# A 600 x 400 mm plate centred at (300, 200, 0) mm in a z-up lab, plate x along lab x,
# plate y along -lab y, plate z down (C3D's convention): corners in quadrants +x+y, -x+y,
# -x-y, +x-y of the plate.
CENTRE = np.array([300.0, 200.0, 0.0])
CORNERS = (CENTRE[:, None] + np.array([[300, -300, -300, 300], [-200, -200, 200, 200],
                                       [0, 0, 0, 0]], float))
R_LAB_PLATE = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # plate axes (columns)


def on_plate(force_w: np.ndarray, cop_w: np.ndarray, free_w: float, origin: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """The measured load (on the plate, plate axes, N and N m about the transducer origin)
    of a load on the body: force ``force_w`` at ``cop_w`` (m, lab) plus a free moment
    ``free_w`` (N m) about the lab vertical.
    """
    f_p = R_LAB_PLATE.T @ -force_w
    r = R_LAB_PLATE.T @ (cop_w - CENTRE * MM) + origin  # transducer origin -> point
    return f_p, np.cross(r, f_p) + R_LAB_PLATE.T @ np.array([0.0, 0.0, -free_w])


def loads(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A varying load: force (T, 3) N, COP (T, 3) m on the plate, free moment (T,) N m."""
    f = np.column_stack([60 * np.sin(3 * t), -25 * np.cos(2 * t), 700 + 150 * np.sin(5 * t)])
    cop = np.column_stack([0.3 + 0.12 * np.sin(t), 0.2 + 0.05 * np.cos(4 * t), 0 * t])
    return f, cop, 4.0 * np.sin(7 * t)


def _read(bag: Path, cfg_path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    cfg = load_config(cfg_path)
    plate = cfg.plates["fp1"]
    out = []
    for m in read_bag(bag, ["/forceplate/fp1/wrench"]):
        f, mo = m.msg.wrench.force, m.msg.wrench.torque
        out.append(plate_load(plate, np.array([f.x, f.y, f.z]), np.array([mo.x, mo.y, mo.z])))
    return (np.array([g.force for g in out]), np.array([g.cop for g in out]),
            np.array([g.moment for g in out]))


def _check(bag: Path, f: np.ndarray, cop: np.ndarray, free: np.ndarray) -> None:
    got_f, got_cop, got_m = _read(bag, Path(str(bag) + ".yaml"))
    # float32 channels: 2^-24 relative, 6e-5 N near 1000 N, 3e-5 N m near 500 N m; a COP
    # 1e-7 m (were 1e-3 N, 1e-6 m, 1e-3 N m)
    np.testing.assert_allclose(got_f, f, atol=1e-4)
    np.testing.assert_allclose(got_cop, cop, atol=1e-7)
    moment = np.cross(cop, f) + np.column_stack([0 * free, 0 * free, free])
    np.testing.assert_allclose(got_m, moment, atol=1e-4)


def _import(tmp_path: Path, name: str, **kw: object) -> Path:
    bag = tmp_path / name
    _, _, cfg = import_c3d(tmp_path / f"{name}.c3d", bag, 70.0, 1.75, **kw)  # type: ignore[arg-type]
    Path(str(bag) + ".yaml").write_text(yaml.safe_dump(cfg))
    return bag


def test_type2_hand_computed(tmp_path: Path) -> None:
    """700 N straight down onto the plate 100 mm ahead and 50 mm left of its centre, the
    transducer origin 40 mm below the surface (ORIGIN (0, 0, -40) mm). On paper: plate-axis
    force (0, 0, 700) N; lever arm from the origin (100, -50, -40) mm; moment (-50 x 700,
    -100 x 700, 0) = (-35000, -70000, 0) N mm. Back on the body: 700 N up at (0.4, 0.25, 0) m.
    """
    chans = np.array([0.0, 0.0, 700.0, -35000.0, -70000.0, 0.0])
    write_c3d(tmp_path / "hand.c3d", [{"type": 2, "corners": CORNERS, "origin": [0, 0, -40.0],
                                       "channel": [1, 2, 3, 4, 5, 6]}],
              np.repeat(chans[:, None], 20, axis=1), ["N"] * 3 + ["Nmm"] * 3)
    bag = _import(tmp_path, "hand")
    got_f, got_cop, _ = _read(bag, Path(str(bag) + ".yaml"))
    np.testing.assert_allclose(got_f, [[0, 0, 700.0]] * 20, atol=1e-4)  # float32: 4e-5 N at 700
    np.testing.assert_allclose(got_cop, [[0.4, 0.25, 0.0]] * 20, atol=1e-9)  # exact in float32
    cfg = load_config(Path(str(bag) + ".yaml"))
    np.testing.assert_allclose(cfg.plates["fp1"].position, CENTRE * MM)
    np.testing.assert_allclose(cfg.plates["fp1"].rotation, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("origin_sign", [-1.0, 1.0])  # +z: the mis-stored sign, flipped
def test_type2_varying_load(tmp_path: Path, origin_sign: float) -> None:
    t = np.arange(200) / 1000.0
    f, cop, free = loads(t)
    origin = np.array([2.0, -3.0, -41.0]) * MM
    fm = np.array([np.concatenate(on_plate(f[k], cop[k], free[k], origin)) for k in range(200)])
    fm[:, 3:] *= 1000.0  # N mm
    write_c3d(tmp_path / "t2.c3d", [{"type": 2, "corners": CORNERS, "channel": [1, 2, 3, 4, 5, 6],
                                     "origin": (origin if origin_sign < 0 else -origin) / MM}],
              fm.T, ["N"] * 3 + ["Nmm"] * 3)
    _check(_import(tmp_path, "t2"), f, cop, free)


def test_type4_calibration_matrix(tmp_path: Path) -> None:
    t = np.arange(100) / 1000.0
    f, cop, free = loads(t)
    origin = np.array([0.0, 0.0, -35.0]) * MM
    rng = np.random.default_rng(4)
    cal = np.diag([500.0, 500.0, 1000.0, 400e3, 400e3, 200e3]) + rng.normal(0, 5.0, (6, 6))
    fm = np.array([np.concatenate(on_plate(f[k], cop[k], free[k], origin)) for k in range(100)])
    fm[:, 3:] /= MM  # N mm: the matrix gives N x POINT:UNITS
    volts = np.linalg.solve(cal, fm.T)
    write_c3d(tmp_path / "t4.c3d", [{"type": 4, "corners": CORNERS, "origin": origin / MM,
                                     "channel": [3, 4, 5, 6, 7, 8], "cal": cal}],
              np.vstack([np.zeros((2, 100)), volts]), ["V"] * 8)
    _check(_import(tmp_path, "t4"), f, cop, free)


def test_type3_kistler_eight_channels(tmp_path: Path) -> None:
    a, b, az0 = 120.0 * MM, 200.0 * MM, -45.0 * MM
    sensors = np.array([[a, b], [-a, b], [-a, -b], [a, -b]])  # sensor i in quadrant i
    t = np.arange(100) / 1000.0
    f, cop, free = loads(t)
    chans = []
    for k in range(100):
        fp, mo = on_plate(f[k], cop[k], free[k], np.array([0.0, 0.0, az0]))
        # Vertical sensor forces: sum = Fz, sum y fz = Mx, -sum x fz = My (least norm).
        fz = np.linalg.lstsq(np.vstack([np.ones(4), sensors[:, 1], -sensors[:, 0]]),
                             [fp[2], mo[0], mo[1]], rcond=None)[0]
        # Shear pairs: fx12 + fx34 = Fx, fy14 + fy23 = Fy, b(fx34 - fx12) + a(fy14 - fy23) = Mz.
        sh = np.linalg.lstsq(np.array([[1, 1, 0, 0], [0, 0, 1, 1], [-b, b, a, -a]]),
                             [fp[0], fp[1], mo[2]], rcond=None)[0]
        chans.append(np.concatenate([sh, fz]))
    write_c3d(tmp_path / "t3.c3d", [{"type": 3, "corners": CORNERS,
                                     "origin": [a / MM, b / MM, az0 / MM],
                                     "channel": list(range(1, 9))}],
              np.array(chans).T, ["N"] * 8)
    _check(_import(tmp_path, "t3"), f, cop, free)


def test_markers_units_axes_and_occlusion(tmp_path: Path) -> None:
    mk = np.zeros((2, 2, 3))
    mk[:, 0] = [1000.0, 2000.0, 900.0]
    mk[1, 1] = np.nan
    chans = np.zeros((6, 20))
    write_c3d(tmp_path / "mk.c3d", [{"type": 2, "corners": CORNERS, "origin": [0, 0, -40.0],
                                     "channel": [1, 2, 3, 4, 5, 6]}], chans,
              ["N"] * 3 + ["Nmm"] * 3, markers=mk)
    bag = _import(tmp_path, "mk", lab_axes="y,-x,z")
    msgs = list(read_bag(bag, ["/mocap/markers"]))
    assert [m.stamp for m in msgs] == [0.0, 0.01]
    p = msgs[0].msg.positions[0]
    np.testing.assert_allclose([p.x, p.y, p.z], [2.0, -1.0, 0.9])  # world x = lab y
    assert np.isnan(msgs[1].msg.positions[1].x)


def test_refusals(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(InputError, match="right-handed"):
        axis_map("x,x,z")
    with pytest.raises(InputError, match="right-handed"):
        axis_map("x,y,-z")
    write_c3d(tmp_path / "t1.c3d", [{"type": 1, "corners": CORNERS, "origin": [0, 0, -40.0],
                                     "channel": [1, 2, 3, 4, 5, 6]}], np.zeros((6, 20)),
              ["N"] * 6)
    with pytest.raises(InputError, match="type 1; types 2, 3 and 4"):
        import_c3d(tmp_path / "t1.c3d", tmp_path / "o1", 70.0, 1.75)
    write_c3d(tmp_path / "ch.c3d", [{"type": 2, "corners": CORNERS, "origin": [0, 0, -40.0],
                                     "channel": [1, 2, 3, 4, 5, 9]}], np.zeros((6, 20)),
              ["N"] * 6)
    with pytest.raises(InputError, match="the file has 6"):
        import_c3d(tmp_path / "ch.c3d", tmp_path / "o2", 70.0, 1.75)
    write_c3d(tmp_path / "u.c3d", [{"type": 2, "corners": CORNERS, "origin": [0, 0, -40.0],
                                    "channel": [1, 2, 3, 4, 5, 6]}], np.zeros((6, 20)),
              ["N"] * 3 + ["kgf"] * 3)
    with pytest.raises(InputError, match="moment channel units 'kgf'"):
        import_c3d(tmp_path / "u.c3d", tmp_path / "o3", 70.0, 1.75)
    (tmp_path / "junk.c3d").write_bytes(b"not a c3d file at all" * 30)
    assert cli.main(["import", "c3d", str(tmp_path / "junk.c3d"), "--mass", "70",
                     "--height", "1.75", "--out", str(tmp_path / "o4")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "junk.c3d" in err[0]


def test_cli_writes_bag_and_config(tmp_path: Path) -> None:
    write_c3d(tmp_path / "c.c3d", [{"type": 2, "corners": CORNERS, "origin": [0, 0, -40.0],
                                    "channel": [1, 2, 3, 4, 5, 6]}], np.zeros((6, 20)),
              ["N"] * 3 + ["Nmm"] * 3)
    assert cli.main(["import", "c3d", str(tmp_path / "c.c3d"), "--mass", "70", "--height",
                     "1.75", "--out", str(tmp_path / "c")]) == 0
    cfg = load_config(tmp_path / "c.yaml")
    assert isinstance(cfg.plates["fp1"], Plate)
    assert cfg.kinematics_source == "markers"


def test_analog_scale_is_honoured(tmp_path: Path) -> None:
    """ANALOG:SCALE changed in the file's bytes after writing (0.37 -> 0.74): every channel
    reads twice as large, so the force doubles and the centre of pressure stays.
    """
    import struct

    chans = np.array([0.0, 0.0, 700.0, -35000.0, -70000.0, 0.0])
    path = tmp_path / "sc.c3d"
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("M0",)
    c["data"]["points"] = np.ones((4, 1, 2))
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(f"A{i}" for i in range(6))
    c["parameters"]["ANALOG"]["SCALE"]["value"] = [0.37] * 6
    c["data"]["analogs"] = np.repeat(chans[:, None], 20, axis=1)[None]
    c.add_parameter("ANALOG", "UNITS", ["N"] * 3 + ["Nmm"] * 3)
    _int_param(c, "FORCE_PLATFORM", "USED", np.array([1]))
    _int_param(c, "FORCE_PLATFORM", "TYPE", np.array([2]))
    c.add_parameter("FORCE_PLATFORM", "CORNERS", CORNERS[:, :, None])
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.array([[0.0], [0.0], [-40.0]]))
    _int_param(c, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 7)[:, None])
    c.write(str(path))
    raw = path.read_bytes()
    data_start = (struct.unpack("<H", raw[16:18])[0] - 1) * 512
    old, new = struct.pack("<f", 0.37), struct.pack("<f", 0.74)
    assert raw[:data_start].count(old * 6) == 1
    path.write_bytes(raw[:data_start].replace(old * 6, new * 6) + raw[data_start:])
    bag = _import(tmp_path, "sc")
    got_f, got_cop, _ = _read(bag, Path(str(bag) + ".yaml"))
    # float32 scale 0.74 (1e-8 off) times float32 channels: 4 ulp, 2.4e-7 (was 1e-6)
    np.testing.assert_allclose(got_f, [[0, 0, 1400.0]] * 20, rtol=2.4e-7)
    np.testing.assert_allclose(got_cop, [[0.4, 0.25, 0.0]] * 20, atol=1e-7)  # float32 of 0.4 m


@pytest.mark.slow
def test_synthetic_walk_through_c3d_gives_the_same_torques(tmp_path: Path) -> None:
    """A synthetic walk's markers and plates (``exo synth --markers``) written as a C3D file
    (mm, type-2 plates 40 mm deep under their surfaces, z down), imported and processed,
    against the same walk's bag processed directly: the C3D round trip (axes, units, plate
    frames, timing) must leave the torques unchanged but for the C3D's float32 storage.
    """
    from exo_io.config import parse_config
    from exo_pipeline.offline import process_bag
    from exo_sim.walk_bag import PLATES, plate_config

    syn = tmp_path / "syn"
    assert cli.main(["synth", "--out", str(syn), "--duration", "3", "--markers",
                     "--no-joint-states"]) == 0
    mk = list(read_bag(syn, ["/mocap/markers"]))
    xyz = np.array([[[p.x, p.y, p.z] for p in m.msg.positions] for m in mk])
    names = list(mk[0].msg.names)
    origin = np.array([0.0, 0.0, -40.0]) * MM
    plates, chans = [], []
    for k, (name, pos) in enumerate(PLATES.items()):
        centre = np.asarray(pos) / MM
        corners = centre[:, None] + np.array([[300, -300, -300, 300], [-200, -200, 200, 200],
                                              [0, 0, 0, 0]], float)
        plates.append({"type": 2, "corners": corners, "origin": origin / MM,
                       "channel": list(range(6 * k + 1, 6 * k + 7))})
        rows = []
        for m in read_bag(syn, [f"/forceplate/{name}/wrench"]):
            f, mo = m.msg.wrench.force, m.msg.wrench.torque
            f_p = R_LAB_PLATE.T @ -np.array([f.x, f.y, f.z])
            m_p = R_LAB_PLATE.T @ -np.array([mo.x, mo.y, mo.z]) + np.cross(origin, f_p)
            rows.append(np.concatenate([f_p, m_p / MM]))
        chans.append(np.array(rows).T)
    path = tmp_path / "walk.c3d"
    write_c3d(path, plates, np.vstack(chans), (["N"] * 3 + ["Nmm"] * 3) * 2, xyz / MM)
    c = ezc3d.c3d(str(path))
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(names)
    c.write(str(path))
    out = tmp_path / "walk"
    assert cli.main(["import", "c3d", str(path), "--mass", "65", "--height", "1.78",
                     "--out", str(out)]) == 0
    imported = process_bag(out, load_config(tmp_path / "walk.yaml"), show_progress=False)
    direct = process_bag(syn, parse_config({
        "subject": {"mass": 65.0, "height": 1.78}, "forceplates": plate_config(),
        "kinematics": {"source": "markers"}}, "direct"), show_progress=False)
    assert imported.tau.shape == direct.tau.shape
    ok = np.isfinite(direct.tau).all(axis=1)
    assert ok.sum() > 250
    # Joint torques (N m) and the pelvis residuals (N, N, N m): float32 marker positions (6e-8
    # m steps near 1 m) and plate channels (6e-5 N near 1000 N) move them by at most 3e-5 N m
    # and 2e-3 N (the residuals carry the whole-body mass times the acceleration noise).
    np.testing.assert_allclose(imported.tau[ok, 3:], direct.tau[ok, 3:], rtol=0, atol=1e-4)
    np.testing.assert_allclose(imported.tau[ok, :3], direct.tau[ok, :3], rtol=0, atol=5e-3)
