"""``exo import imu``: per-sensor CSV files and OpenSense .trc/.sto into ``/imu/<segment>``.

Round trip: the IMU samples of a synthetic walk (``exo synth --imu``) written out as CSV,
imported, and read back must be the same numbers (CSV keeps 17 significant digits here, so
equality is exact); the starter config must load and carry one mounting per sensor.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exo_cli import main as cli
from exo_io.bag_out import InputError
from exo_io.bagio import read_bag
from exo_io.config import load_config
from exo_io.imu_import import parse_sources, read_imus


def _imu_arrays(bag: Path) -> dict[str, np.ndarray]:
    out: dict[str, list] = {}
    for m in read_bag(bag):
        if not m.topic.startswith("/imu/"):
            continue
        a, g, o = m.msg.linear_acceleration, m.msg.angular_velocity, m.msg.orientation
        out.setdefault(m.topic, []).append(
            [m.stamp, a.x, a.y, a.z, g.x, g.y, g.z, o.x, o.y, o.z, o.w,
             m.msg.angular_velocity_covariance[0], m.msg.orientation_covariance[0]])
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def synth_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("imu") / "walk"
    assert cli.main(["synth", "--out", str(bag), "--duration", "2", "--imu",
                     "shank_r,thigh_r", "--imu-orientation"]) == 0
    return bag


@pytest.mark.slow
def test_csv_round_trip(synth_bag: Path, tmp_path: Path) -> None:
    ref = _imu_arrays(synth_bag)
    files = []
    for topic, arr in ref.items():
        seg = topic.rsplit("/", 1)[-1]
        path = tmp_path / f"{seg}.csv"
        rows = ["time,ax,ay,az,gx,gy,gz,qw,qx,qy,qz"]
        rows += [",".join(repr(float(v)) for v in (r[0], *r[1:7], r[10], r[7], r[8], r[9]))
                 for r in arr]
        path.write_text("\n".join(rows) + "\n")
        files.append(str(path))
    out = tmp_path / "imported"
    assert cli.main(["import", "imu", *files, "--mass", "75", "--height", "1.78",
                     "--out", str(out)]) == 0
    got = _imu_arrays(out)
    assert set(got) == set(ref)
    for topic in ref:
        np.testing.assert_array_equal(got[topic][:, :11], ref[topic][:, :11])
        assert (got[topic][:, 11:] == 0).all()  # rates and orientation given
    cfg = load_config(tmp_path / "imported.yaml")
    assert cfg.kinematics_source == "imu"
    assert set(cfg.sensors["imu"]) == {"shank_r", "thigh_r"}


def test_accelerometer_only_csv_flags_the_rest(tmp_path: Path) -> None:
    p = tmp_path / "foot_l.csv"
    p.write_text("time,ax,ay,az\n0.0,0,0,9.81\n0.01,0.1,0,9.8\n")
    (s,) = read_imus([str(p)])
    assert s.name == "foot_l"
    assert "gyro" not in s.values
    assert "quat" not in s.values
    out = tmp_path / "o"
    assert cli.main(["import", "imu", str(p), "--mass", "70", "--height", "1.7", "--out",
                     str(out)]) == 0
    arr = _imu_arrays(out)["/imu/foot_l"]
    assert (arr[:, 11:] == -1).all()


def test_opensense_files(tmp_path: Path) -> None:
    def trc(name: str, vals: np.ndarray) -> Path:
        p = tmp_path / name
        lines = ["PathFileType\t4\t(X/Y/Z)\t" + name, "DataRate\tCameraRate\tNumFrames",
                 "100\t100\t3", "Frame#\tTime\ttibia_r_imu\t\t\ttorso_imu\t\t",
                 "\t\tX1\tY1\tZ1\tX2\tY2\tZ2"]
        lines += ["\t".join([str(k + 1), f"{k / 100:.2f}", *map(str, vals[k])])
                  for k in range(3)]
        p.write_text("\n".join(lines) + "\n")
        return p

    acc = trc("walk_Accel.trc", np.arange(18.0).reshape(3, 6))
    gyr = trc("walk_Gyro.trc", -np.arange(18.0).reshape(3, 6))
    series = read_imus([str(acc), str(gyr)])
    assert [s.name for s in series] == ["shank_r"]  # the torso has no contract topic
    np.testing.assert_array_equal(series[0].values["accel"][1], [6.0, 7.0, 8.0])
    np.testing.assert_array_equal(series[0].values["gyro"][1], [-6.0, -7.0, -8.0])


def test_refusals(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(InputError, match="segment 'knee'"):
        parse_sources(["knee.csv"])
    with pytest.raises(InputError, match="same segment"):
        parse_sources(["a.csv:shank_r", "shank_r.csv"])
    cases = {
        "time,ax,ay\n0,1,2\n1,1,2\n": "no column",
        "time,ax,ay,az\n0,1,2,3\n0,1,2,3\n": "increasing",
        "time,ax,ay,az\n0,1,x,3\n1,1,2,3\n": "not a number",
        "time,ax,ay,az,qw,qx,qy,qz\n0,1,2,3,1,1,0,0\n1,1,2,3,1,0,0,0\n": "unit norm",
        "time,ax,ay,az,qw\n0,1,2,3,1\n1,1,2,3,1\n": "all of qw qx qy qz",
    }
    for text, msg in cases.items():
        p = tmp_path / "pelvis.csv"
        p.write_text(text)
        with pytest.raises(InputError, match=msg):
            read_imus([str(p)])
    with pytest.raises(InputError, match=r"needs a \*_Accel\.trc"):
        read_imus([str(tmp_path / "x_Gyro.trc")])
    assert cli.main(["import", "imu", str(tmp_path / "missing.csv:pelvis"), "--mass", "70",
                     "--height", "1.7", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "cannot read" in err[0]
