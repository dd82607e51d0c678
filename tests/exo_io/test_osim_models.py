"""``exo config --from-osim`` on small OpenSim 4.x models written here: a Gait2392-like one
(pelvis, torso on a ``back`` joint, femur/tibia/talus/calcn/toes, fixed knee centre) and a
Rajagopal-like one (arms on the torso, patella bodies on their own joints, a knee with
translations and out-of-plane rotations coupled to flexion by splines, a tibia whose ankle
is off its Y axis). Masses and offsets are hand-chosen; the expected subject is worked out
below from them by hand (lumping by the parallel-axis theorem, the foot toe point on the
line through the foot COM), not by the reader's code.

Tolerance: the YAML holds 9 significant digits (``subject_config``), so values are compared
at rel 1e-8.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from exo_cli import main as cli
from exo_core.names import COORDINATES
from exo_dynamics.inverse_dynamics import rnea_with_loads
from exo_dynamics.model import build_biped
from exo_io import sto_export
from exo_io.bagio import read_bag
from exo_io.config import load_config
from exo_io.opensim_import import import_opensim
from exo_io.osim_subject import OsimError, osim_subject, read_osim

ROOT = Path(__file__).resolve().parents[2]

REL = 1e-8  # the config keeps 9 decimals: 5e-10, about 1e-9 of a 0.4 m length
ZERO = '<Constant name="function"><value>0</value></Constant>'
LIN = '<LinearFunction name="function"><coefficients> 1 0</coefficients></LinearFunction>'


def _spline(x: tuple[float, ...], y: tuple[float, ...]) -> str:
    return (f'<SimmSpline name="function"><x>{" ".join(map(str, x))}</x>'
            f'<y>{" ".join(map(str, y))}</y></SimmSpline>')


def _body(name: str, mass: float, com: str, izz: float) -> str:
    return (f'<Body name="{name}"><mass>{mass}</mass><mass_center>{com}</mass_center>'
            f'<inertia>0.01 0.01 {izz} 0 0 0</inertia></Body>')


def _joint(name: str, parent: str, at: str, child: str, coords: list[str],
           axes: list[tuple[str, str, str, str]], child_at: str = "0 0 0") -> str:
    """A CustomJoint; ``axes`` holds (name, coordinate, axis, function XML)."""
    cs = "".join(f'<Coordinate name="{c}"><default_value>0</default_value></Coordinate>'
                 for c in coords)
    ta = "".join(f'<TransformAxis name="{n}"><coordinates>{c}</coordinates><axis>{a}</axis>'
                 f'{f}</TransformAxis>' for n, c, a, f in axes)
    return (f'<CustomJoint name="{name}"><socket_parent_frame>{parent}_offset'
            f'</socket_parent_frame><socket_child_frame>{child}_offset</socket_child_frame>'
            f'<coordinates>{cs}</coordinates><frames>'
            f'<PhysicalOffsetFrame name="{parent}_offset"><socket_parent>/bodyset/{parent}'
            f'</socket_parent><translation>{at}</translation><orientation>0 0 0</orientation>'
            f'</PhysicalOffsetFrame><PhysicalOffsetFrame name="{child}_offset"><socket_parent>'
            f'/bodyset/{child}</socket_parent><translation>{child_at}</translation>'
            f'<orientation>0 0 0</orientation></PhysicalOffsetFrame></frames>'
            f'<SpatialTransform>{ta}</SpatialTransform></CustomJoint>')


def _pin(name: str, parent: str, at: str, child: str, coord: str) -> str:
    return _joint(name, parent, at, child, [coord], [("rotation1", coord, "0 0 1", LIN)])


def _leg(s: str, rajagopal: bool) -> tuple[list[str], list[str]]:
    z = 0.08 if s == "r" else -0.08
    bodies = [_body(f"femur_{s}", 8.0, "0 -0.17 0", 0.12),
              _body(f"tibia_{s}", 3.5, "0 -0.18 0", 0.05),
              _body(f"talus_{s}", 0.1, "0 0 0", 0.001),
              _body(f"calcn_{s}", 1.2, "0.1 0.03 0", 0.004),
              _body(f"toes_{s}", 0.2, "0.03 0.006 0", 0.0001)]
    k = f"knee_angle_{s}"
    if rajagopal:
        knee = [("rotation1", k, "0 0 1", LIN),
                ("rotation2", k, "0 1 0", _spline((-2, -1, 0, 1), (0.05, 0.02, 0, -0.01))),
                ("rotation3", k, "1 0 0", _spline((-2, -1, 0, 1), (-0.03, -0.01, 0, 0.01))),
                ("translation1", k, "1 0 0", _spline((-2, -1, 0, 1), (0.002, 0.0, -0.004,
                                                                    -0.006))),
                ("translation2", k, "0 1 0", _spline((-2, -1, 0, 1), (-0.42, -0.41, -0.40,
                                                                    -0.399))),
                ("translation3", "", "0 0 1", ZERO)]
        ankle = "-0.01 -0.4 0"
        bodies.append(_body(f"patella_{s}", 0.08, "0.0018 0.0264 0", 0.00002))
    else:
        knee = [("rotation1", k, "0 0 1", LIN), ("translation1", "", "1 0 0", ZERO),
                ("translation2", "", "0 1 0",
                 '<Constant name="function"><value>-0.4</value></Constant>')]
        ankle = "0 -0.42 0"
    joints = [_joint(f"hip_{s}", "pelvis", f"-0.07 -0.07 {z}", f"femur_{s}",
                     [f"hip_flexion_{s}"], [("rotation1", f"hip_flexion_{s}", "0 0 1", LIN)]),
              _joint(f"knee_{s}", f"femur_{s}", "0 0 0", f"tibia_{s}", [k], knee),
              _pin(f"ankle_{s}", f"tibia_{s}", ankle, f"talus_{s}", f"ankle_angle_{s}"),
              _pin(f"subtalar_{s}", f"talus_{s}", "-0.05 -0.04 0", f"calcn_{s}",
                   f"subtalar_angle_{s}"),
              _pin(f"mtp_{s}", f"calcn_{s}", "0.18 -0.002 0", f"toes_{s}", f"mtp_angle_{s}")]
    if rajagopal:
        beta = f"knee_angle_{s}_beta"
        joints.append(_joint(
            f"patellofemoral_{s}", f"femur_{s}", "0 0 0", f"patella_{s}", [beta],
            [("rotation1", beta, "0 0 1", _spline((-2, -1, 0, 1), (-0.3, -0.1, 0, 0.05))),
             ("translation1", beta, "1 0 0", _spline((-2, -1, 0, 1), (0.01, 0.03, 0.05,
                                                                    0.055))),
             ("translation2", beta, "0 1 0", _spline((-2, -1, 0, 1), (-0.44, -0.42, -0.40,
                                                                    -0.39)))]))
    return bodies, joints


def _model(rajagopal: bool, extra_bodies: str = "", extra_joints: str = "") -> str:
    bodies = [_body("pelvis", 10.0, "-0.07 0 0", 0.06), _body("torso", 30.0, "-0.03 0.3 0", 1.3)]
    joints = [_joint("back", "pelvis", "-0.1 0.08 0", "torso", ["lumbar_extension"],
                     [("rotation1", "lumbar_extension", "0 0 1", LIN)])]
    z_arm = {"r": 0.17, "l": -0.17}
    for s in ("r", "l"):
        b, j = _leg(s, rajagopal)
        bodies += b
        joints += j
        if rajagopal:  # an arm hanging from the torso
            bodies.append(_body(f"humerus_{s}", 2.0, "0 -0.16 0", 0.01))
            joints.append(_pin(f"acromial_{s}", "torso", f"0.003 0.37 {z_arm[s]}",
                               f"humerus_{s}", f"arm_flex_{s}"))
    return (f'<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">'
            f'<Model name="test"><BodySet name="bodyset"><objects>{"".join(bodies)}'
            f'{extra_bodies}</objects></BodySet><JointSet name="jointset"><objects>'
            f'{"".join(joints)}{extra_joints}</objects></JointSet></Model></OpenSimDocument>\n')


def _lump(parts: list[tuple[float, tuple[float, float], float]]) -> tuple[float, tuple, float]:
    """(mass, 2-D COM, Izz about the COM): parallel-axis theorem, by hand."""
    m = sum(p[0] for p in parts)
    cx = sum(p[0] * p[1][0] for p in parts) / m
    cy = sum(p[0] * p[1][1] for p in parts) / m
    izz = sum(i + mi * ((x - cx) ** 2 + (y - cy) ** 2) for mi, (x, y), i in parts)
    return m, (cx, cy), izz


def _config(tmp_path: Path, text: str, name: str) -> object:
    path = tmp_path / f"{name}.osim"
    path.write_text(text)
    out = tmp_path / f"{name}.yaml"
    assert cli.main(["config", "--from-osim", str(path), "--out", str(out)]) == 0
    return load_config(out).subject


@pytest.mark.parametrize("rajagopal", [False, True], ids=["gait2392_like", "rajagopal_like"])
def test_config_from_osim_matches_hand_values(tmp_path: Path, rajagopal: bool) -> None:
    sub = _config(tmp_path, _model(rajagopal), "m")
    seg = sub.segments
    # HAT: pelvis + torso (torso origin at the back joint, -0.1 0.08) [+ two arms, their
    # origins at the torso's shoulder points, each hanging straight down].
    hat_parts = [(10.0, (-0.07, 0.0), 0.06), (30.0, (-0.13, 0.38), 1.3)]
    if rajagopal:
        hat_parts += [(2.0, (-0.097, 0.29), 0.01)] * 2  # -0.1 + 0.003, 0.08 + 0.37 - 0.16
    hat_m, (hx, hy), hat_i = _lump(hat_parts)
    hip = (-0.07, -0.07)
    assert seg["hat"].mass == pytest.approx(hat_m, rel=REL)
    assert seg["hat"].length == pytest.approx(2 * math.hypot(hx - hip[0], hy - hip[1]), rel=REL)
    assert seg["hat"].com == pytest.approx(0.5 * seg["hat"].length, rel=REL)
    assert seg["hat"].inertia == pytest.approx(hat_i, rel=REL)
    # Thigh: hip (femur origin) to the knee centre at knee angle 0 (spline knot at 0).
    knee = (-0.004, -0.40) if rajagopal else (0.0, -0.40)
    thigh = math.hypot(*knee)
    assert seg["thigh"].length == pytest.approx(thigh, rel=REL)
    assert seg["thigh"].mass == pytest.approx(8.0, rel=REL)
    along = 0.17 * -knee[1] / thigh  # femur COM (0, -0.17) projected on the hip-knee line
    assert seg["thigh"].com == pytest.approx(along, rel=REL)
    assert math.hypot(seg["thigh"].com, seg["thigh"].com_x) == pytest.approx(0.17, rel=REL)
    # Shank: knee to ankle in the tibia; the patella (0.08 kg) rides with it.
    ankle = (-0.01, -0.40) if rajagopal else (0.0, -0.42)
    shank = math.hypot(*ankle)
    assert seg["shank"].length == pytest.approx(shank, rel=REL)
    assert seg["shank"].mass == pytest.approx(3.5 + (0.08 if rajagopal else 0.0), rel=REL)
    assert seg["shank"].com == pytest.approx(0.18 * -ankle[1] / shank, rel=REL)
    # Foot: talus at the ankle, calcn at (-0.05, -0.04), toes 0.18 m ahead of the calcn.
    foot_m, (fx, fy), _ = _lump([(0.1, (0.0, 0.0), 0.001), (1.2, (0.05, -0.01), 0.004),
                                 (0.2, (0.16, -0.036), 0.0001)])
    assert foot_m == pytest.approx(1.5)
    assert seg["foot"].mass == pytest.approx(foot_m, rel=REL)
    assert sub.foot.heel_x == pytest.approx(-0.05, rel=REL)
    assert sub.foot.sole_z == pytest.approx(-0.04, rel=REL)
    toe_x = -0.04 * fx / fy
    assert sub.foot.toe_x == pytest.approx(toe_x, rel=REL)
    assert seg["foot"].com == pytest.approx(math.hypot(fx, fy), rel=REL)
    assert sub.hip_separation == pytest.approx(0.16, rel=REL)
    # Mass: every body once, and the segments add up to it.
    total = 40.0 + 2 * (8.0 + 3.5 + 1.5) + (2 * (2.0 + 0.08) if rajagopal else 0.0)
    assert sub.total_mass == pytest.approx(total, rel=REL)
    legs = sum(seg[n].mass for n in ("thigh", "shank", "foot"))
    assert seg["hat"].mass + 2 * legs == pytest.approx(total, rel=REL)
    # The spline knee is carried (knee: osim); the fixed one is a hinge.
    assert (sub.knee_path is not None) == rajagopal


def test_refusals(tmp_path: Path) -> None:
    def refused(text: str, match: str) -> None:
        path = tmp_path / "bad.osim"
        path.write_text(text)
        with pytest.raises(OsimError, match=match):
            osim_subject(read_osim(path))

    # A body hung on a leg (an exo cuff on the tibia) is neither HAT nor a leg segment.
    cuff = _body("cuff_r", 0.5, "0 0 0", 0.001)
    refused(_model(False, cuff, _pin("cuff_r", "tibia_r", "0 -0.2 0", "cuff_r", "c")),
            r"bodies \['cuff_r'\] are neither legs")
    # Legs of different mass cannot map onto the planar model's two equal legs.
    refused(_model(False).replace('<Body name="femur_l"><mass>8.0', '<Body name="femur_l">'
                                  '<mass>8.5'), "right leg weighs 13 kg and the left 13.5 kg")
    # A knee whose flexion about the femur's Z axis goes back and forth with the coordinate.
    refused(_model(False).replace(
        '<TransformAxis name="rotation1"><coordinates>knee_angle_r</coordinates><axis>0 0 1'
        f'</axis>{LIN}', '<TransformAxis name="rotation1"><coordinates>knee_angle_r'
        f'</coordinates><axis>0 0 1</axis>{_spline((-2, -1, 0, 1), (-1, -1.5, 0, 1))}'),
        "flexion about the femur's Z axis is not monotonic in 'knee_angle_r'")
    # A tibia turning far out of the sagittal plane with flexion (0.6 rad about X).
    refused(_model(True).replace(_spline((-2, -1, 0, 1), (-0.03, -0.01, 0, 0.01)),
                                 _spline((-2, -1, 0, 1), (-0.6, -0.3, 0, 0.01))),
            r"the tibia turns 0\.6\d* rad out of the femur's sagittal plane, more than 0\.35")
    # A knee axis tilted 0.15 rad in the frontal plane swings the ankle sideways and, seen in
    # the sagittal plane, shortens the shank by more than 5 mm at 120 deg of flexion.
    text = _model(False)
    i, j = text.index('<CustomJoint name="knee_r">'), text.index('<CustomJoint name="ankle_r">')
    knee = text[i:j].replace("<orientation>0 0 0</orientation>",
                             "<orientation>0.15 0 0</orientation>").replace(
        "<Constant name=\"function\"><value>-0.4</value></Constant>",
        _spline((-2.0944, -1, 0), (-0.4, -0.4, -0.4)))
    refused(text[:i] + knee + text[j:], r"puts the ankle \d+(\.\d+)? mm from the model's in")


@pytest.mark.parametrize(("axis", "sign"), [("0 0 1", 1.0), ("0 0 -1", -1.0)])
def test_non_unit_flexion_is_mapped(tmp_path: Path, axis: str, sign: float) -> None:
    """A Gait2392-like knee turning by half its coordinate about +Z (theta = q / 2) or -Z
    (theta = -q / 2, flexion positive as in Rajagopal's models).
    """
    text = _model(False).replace(
        '<TransformAxis name="rotation1"><coordinates>knee_angle_r</coordinates><axis>0 0 1'
        f'</axis>{LIN}', '<TransformAxis name="rotation1"><coordinates>knee_angle_r'
        f'</coordinates><axis>{axis}</axis><LinearFunction name="function"><coefficients> 0.5 0'
        '</coefficients></LinearFunction>')
    path = tmp_path / "half.osim"
    path.write_text(text)
    os_ = osim_subject(read_osim(path))
    q = np.array([-1.2, -0.3, 0.0, 0.2])
    # The knee centre is on the femur's Y axis (thigh and shank offsets 0): k = -theta.
    assert os_.thigh_offset == os_.shank_offset == 0.0
    np.testing.assert_array_equal(os_.project_knee(q), -sign * 0.5 * q)
    np.testing.assert_array_equal(os_.dknee_dq(q), np.full(4, -sign * 0.5))
    np.testing.assert_allclose(os_.knee_coordinate_of(-sign * 0.5 * q), q, rtol=0, atol=1e-15)


# --------------------------------------------------------------------------- walker knee
# Rajagopal2015's walker_knee_r (OpenSim 4.x) in structure: both offset frames turned by
# its orientation (body-fixed X-Y-Z), flexion = rotation1 about the turned X, positive in
# flexion; rotation2 (turned Z, ~femur X: ab/adduction) and rotation3 (turned Y, ~the tibia's
# long axis) and the two translations (turned Y, turned Z, through a MultiplierFunction)
# are splines of the knee angle. Knot values: every other knot of Rajagopal2015's.
WALKER_ORIENTATION = (-1.64157, 1.44618, 1.5708)
WALKER_AT = np.array([-0.008, -0.405, -0.0027])  # in the femur
WALKER_CHILD_AT = np.array([-0.0083, -0.0039, -0.0015])  # in the tibia
WALKER_ANKLE = np.array([-0.0103, -0.4385, 0.0])  # ankle joint centre in the tibia
KX = (0.0, 0.349066, 0.698132, 1.0472, 1.39626, 1.74533, 2.0944)
R2 = (0.0, 0.0226969, 0.0332049, 0.0308779, 0.0189295, 0.00443314, -0.0016782)
R3 = (0.0, 0.109399, 0.18392, 0.229983, 0.254012, 0.262428, 0.261654)
T1 = (0.0, 0.000835, 0.001251, 0.001391, 0.0014, 0.001421, 0.001599)
T2 = (0.0, 0.001899, 0.003492, 0.004777, 0.005756, 0.006427, 0.006792)
T_SCALE = 0.99


def _multiplied(x: tuple[float, ...], y: tuple[float, ...]) -> str:
    return (f'<MultiplierFunction name="function"><function>{_spline(x, y)}</function>'
            f'<scale>{T_SCALE}</scale></MultiplierFunction>')


def _walker_model() -> str:
    text = _model(False)
    o = " ".join(map(str, WALKER_ORIENTATION))
    for s in ("r", "l"):
        k = f"knee_angle_{s}"
        axes = [("rotation1", k, "1 0 0", LIN), ("rotation2", k, "0 0 1", _spline(KX, R2)),
                ("rotation3", k, "0 1 0", _spline(KX, R3)),
                ("translation1", k, "0 1 0", _multiplied(KX, T1)),
                ("translation2", k, "0 0 1", _multiplied(KX, T2)),
                ("translation3", "", "1 0 0", ZERO)]
        joint = _joint(f"walker_knee_{s}", f"femur_{s}", " ".join(map(str, WALKER_AT)),
                       f"tibia_{s}", [k], axes, " ".join(map(str, WALKER_CHILD_AT)))
        joint = joint.replace("<orientation>0 0 0</orientation>", f"<orientation>{o}"
                              "</orientation>")
        i = text.index(f'<CustomJoint name="knee_{s}">')
        j = text.index(f'<CustomJoint name="ankle_{s}">')
        text = text[:i] + joint + text[j:]
    ankle = " ".join(map(str, WALKER_ANKLE))
    return text.replace('"tibia_r_offset</socket_parent_frame><socket_child_frame>talus_r',
                        '"tibia_r_offset</socket_parent_frame><socket_child_frame>talus_r'
                        ).replace("<translation>0 -0.42 0</translation>",
                                  f"<translation>{ankle}</translation>")


def _walker_truth(q: float) -> tuple[float, np.ndarray, np.ndarray]:
    """By hand, with SciPy's rotations: the tibia's rotation about the femur's Z nearest the
    knee's (least squares, found by a scalar search), the knee centre (the child frame's
    origin) and the ankle in the femur frame.
    """
    def f(y: tuple[float, ...]) -> float:
        return float(CubicSpline(KX, y, bc_type="natural")(q))

    o = Rotation.from_euler("XYZ", WALKER_ORIENTATION)  # intrinsic = body-fixed X-Y-Z
    motion = (Rotation.from_rotvec([q, 0, 0]) * Rotation.from_rotvec([0, 0, f(R2)])
              * Rotation.from_rotvec([0, f(R3), 0]))
    r = (o * motion * o.inv()).as_matrix()
    theta = minimize_scalar(
        lambda a: float(np.sum((r - Rotation.from_rotvec([0, 0, a]).as_matrix()) ** 2)),
        bounds=(-q - 0.5, -q + 0.5), method="bounded", options={"xatol": 1e-12}).x
    centre = WALKER_AT + o.apply([0.0, T_SCALE * f(T1), T_SCALE * f(T2)])
    return float(theta), centre, centre + r @ (WALKER_ANKLE - WALKER_CHILD_AT)


def _walker(tmp_path: Path) -> tuple[Path, object]:
    path = tmp_path / "walker.osim"
    path.write_text(_walker_model())
    return path, osim_subject(read_osim(path))


def test_walker_knee_matches_hand_kinematics(tmp_path: Path) -> None:
    path, os_ = _walker(tmp_path)
    sub = _config(tmp_path, path.read_text(), "w")
    # Thigh: hip (femur origin) to the knee centre at q = 0; shank: knee centre to ankle.
    knee0 = WALKER_AT[:2]
    assert sub.segments["thigh"].length == pytest.approx(math.hypot(*knee0), rel=REL)
    shank = WALKER_ANKLE[:2] - WALKER_CHILD_AT[:2]
    assert sub.segments["shank"].length == pytest.approx(math.hypot(*shank), rel=REL)
    b = math.atan2(knee0[0], -knee0[1])  # thigh offset: the femur turned onto hip-knee
    c = math.atan2(shank[0], -shank[1])
    assert os_.thigh_offset == pytest.approx(b, abs=1e-12)
    assert os_.shank_offset == pytest.approx(c, abs=1e-12)
    kp = sub.knee_path
    assert kp is not None  # knee: osim
    rot = np.array([[math.cos(b), -math.sin(b)], [math.sin(b), math.cos(b)]])  # thigh->femur
    _, centre0, _ = _walker_truth(0.0)
    for q in np.linspace(0.0, 2.0944, 23):
        theta, centre, _ = _walker_truth(q)
        k = b - c - theta  # the project's knee angle: flexion positive
        # The knee map: theta(q) is sampled on 8 points per knot interval and splined; that
        # resampling is 4e-8 rad off the hand search (which is to 1e-12): 2e-7 rad allowed.
        assert os_.project_knee(q) == pytest.approx(k, abs=2e-7)
        assert os_.knee_coordinate_of(k) == pytest.approx(q, abs=2e-7)
        # The knee path (femur axes) against the hand-composed centre: the same resampling,
        # 1.2e-8 m off; 1e-7 m allowed (the path itself spans 7 mm).
        off = rot @ np.array(kp.offset(os_.project_knee(q)))
        np.testing.assert_allclose(off, centre[:2] - centre0[:2], rtol=0, atol=1e-7)
    # Rajagopal's sign: the coordinate grows with flexion, at a slope that is not 1.
    h = 1e-5
    slope = (b - c - _walker_truth(0.3 + h)[0] - (b - c - _walker_truth(0.3 - h)[0])) / (2 * h)
    assert 0.98 < slope < 1.02
    assert abs(slope - 1.0) > 1e-3
    assert os_.dknee_dq(0.3) == pytest.approx(slope, abs=1e-4)
    # What is dropped, measured by hand: the ankle's sideways travel over 0-120 deg.
    side = [_walker_truth(q)[2][2] for q in np.linspace(0.0, 2.0944, 23)]
    assert os_.knee_geometry.ankle_out_of_plane == pytest.approx(np.ptp(side), abs=1e-3)


def _ik_mot(path: Path, t: np.ndarray, knee_deg: np.ndarray) -> Path:
    labels = ["time", "pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r",
              "knee_angle_r", "ankle_angle_r", "hip_flexion_l", "knee_angle_l",
              "ankle_angle_l"]
    rows = [[ti, 2.0, 0.1 * ti, 0.95, 10.0, k, -5.0, -10.0, k / 2, 3.0]
            for ti, k in zip(t, knee_deg, strict=True)]
    head = (f"Coordinates\nversion=1\nnRows={len(rows)}\nnColumns={len(labels)}\n"
            "inDegrees=yes\nendheader\n")
    path.write_text(head + "\t".join(labels) + "\n"
                    + "\n".join("\t".join(f"{v:.10f}" for v in r) for r in rows) + "\n")
    return path


def test_import_with_walker_knee_gives_project_knee(tmp_path: Path) -> None:
    path, os_ = _walker(tmp_path)
    t = np.linspace(0.5, 1.0, 11)
    knee_deg = np.linspace(2.0, 70.0, 11)  # Rajagopal: positive = flexion
    ik = _ik_mot(tmp_path / "ik.mot", t, knee_deg)
    data = ROOT / "validation" / "opensim_subject01_walk"
    res = import_opensim(ik, data / "subject01_walk_grf.mot", data / "subject01_walk_grf.xml",
                         tmp_path / "bag", model_path=path)
    assert res.config["subject"]["knee"] == "osim"
    q = np.array([np.asarray(m.msg.position, float)
                  for m in read_bag(tmp_path / "bag", ["/joint_states/measured"])])
    b, c = os_.thigh_offset, os_.shank_offset
    for side, col, scale in (("r", COORDINATES.index("knee_r"), 1.0),
                             ("l", COORDINATES.index("knee_l"), 0.5)):
        want = [b - c - _walker_truth(math.radians(scale * d))[0] for d in knee_deg]
        # The knee map's resampling (4e-8 rad, above) and 10 decimals of degrees in the .mot.
        np.testing.assert_allclose(q[:, col], want, rtol=0, atol=2e-7, err_msg=side)
    # Flexed: the project knee angle is positive and close to the coordinate.
    assert q[-1, COORDINATES.index("knee_r")] == pytest.approx(math.radians(70.0), abs=0.02)


def test_export_gives_the_walker_coordinate_and_its_generalized_force(tmp_path: Path) -> None:
    _, os_ = _walker(tmp_path)
    b, c = os_.thigh_offset, os_.shank_offset
    q_osim = np.linspace(0.05, 1.4, 9)
    k = np.array([b - c - _walker_truth(v)[0] for v in q_osim])
    q = np.zeros((q_osim.size, len(COORDINATES)))
    q[:, COORDINATES.index("knee_r")] = k
    q[:, COORDINATES.index("knee_l")] = k
    tau = np.zeros_like(q)
    tau_k = np.linspace(-40.0, 60.0, q_osim.size)  # project knee torque, N m
    tau[:, COORDINATES.index("knee_r")] = tau_k
    t = np.arange(q_osim.size) * 0.01
    mot = sto_export.write_coordinates_mot(tmp_path / "q.mot", t, q, os_)
    sto = sto_export.write_id_sto(tmp_path / "id.sto", t, tau, os_, q)
    labels, data = _read_storage(mot)
    np.testing.assert_allclose(data[:, labels.index("knee_angle_r")], np.degrees(q_osim),
                               rtol=0, atol=1e-4)
    # Virtual work: tau_q dq = tau_k dk, dk/dq by central differences of the hand kinematics.
    h = 1e-5
    dk = np.array([(_walker_truth(v - h)[0] - _walker_truth(v + h)[0]) / (2 * h)
                   for v in q_osim])
    labels, data = _read_storage(sto)
    np.testing.assert_allclose(data[:, labels.index("knee_angle_r_moment")], tau_k * dk,
                               rtol=1e-4, atol=1e-7)
    # The walker knee is positive in flexion: its moment has the project's sign (Gait2392's
    # knee_angle is negative in flexion and its moment is the project's negated).
    assert np.all(np.sign(data[:, labels.index("knee_angle_r_moment")]) == np.sign(tau_k))


def _planar_ankle(q: float) -> np.ndarray:
    """By hand: the ankle of the planar knee in the femur's (X, Y): the knee centre, then the
    tibia's knee-to-ankle vector turned by the projected flexion.
    """
    theta, centre, _ = _walker_truth(q)
    c, s = math.cos(theta), math.sin(theta)
    return centre[:2] + np.array([[c, -s], [s, c]]) @ (WALKER_ANKLE - WALKER_CHILD_AT)[:2]


@pytest.mark.parametrize("q0", [0.1, 0.5, 1.0])
def test_walker_knee_in_the_dynamics_by_virtual_work(tmp_path: Path, q0: float) -> None:
    """The project's own model (knee path, prismatic knee offsets, RNEA) with the walker
    subject: the ankle lands where the hand projection puts it, and a force on the foot
    gives, once exported, the walker coordinate's generalized force -F . dp/dq (virtual
    work with the hand kinematics, gravity off, at rest).
    """
    _, os_ = _walker(tmp_path)
    biped = build_biped(os_.subject)
    biped.model.gravity.setZero()
    b, c = os_.thigh_offset, os_.shank_offset
    q = np.zeros(len(COORDINATES))
    q[COORDINATES.index("hip_r")] = b  # the femur frame along world x (fwd), z (up)
    q[COORDINATES.index("knee_r")] = b - c - _walker_truth(q0)[0]
    qp, vp, ap = biped.pin_states(q, np.zeros_like(q), np.zeros_like(q))
    pin.forwardKinematics(biped.model, biped.data, qp)
    hip, ankle = (biped.data.oMi[biped.model.getJointId(n)].translation.copy()
                  for n in ("hip_r", "ankle_r"))
    # The knee path's resampling: 1e-8 m (above); 1e-7 m allowed.
    np.testing.assert_allclose((ankle - hip)[[0, 2]], _planar_ankle(q0), rtol=0, atol=1e-7)
    force = np.array([120.0, 0.0, -700.0])  # N, world, on the right foot at the ankle
    wrench = np.concatenate([force, np.cross(ankle, force)])
    tau = biped.generalized(rnea_with_loads(biped, qp, vp, ap, {"foot_r": wrench}), qp)
    tau_q = sto_export.model_forces(tau[None, :], q[None, :], os_)[0, COORDINATES.index("knee_r")]
    h = 1e-5
    dp = (_planar_ankle(q0 + h) - _planar_ankle(q0 - h)) / (2 * h)
    # Central differences (h^2 ~ 1e-10) and the spline derivatives of the resampled path and
    # map: within 1e-7 relative here; 1e-6 allowed.
    assert tau_q == pytest.approx(-(force[0] * dp[0] + force[2] * dp[1]), rel=1e-6)


def _read_storage(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    return lines[end + 1].split("\t"), np.loadtxt(lines[end + 2:], ndmin=2)
