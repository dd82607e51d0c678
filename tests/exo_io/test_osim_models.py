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

import pytest

from exo_cli import main as cli
from exo_io.config import load_config
from exo_io.osim_subject import OsimError, osim_subject, read_osim

REL = 1e-8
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
    # A knee whose flexion is not the coordinate itself about Z.
    refused(_model(False).replace(
        '<TransformAxis name="rotation1"><coordinates>knee_angle_r</coordinates><axis>0 0 1'
        f'</axis>{LIN}', '<TransformAxis name="rotation1"><coordinates>knee_angle_r'
        '</coordinates><axis>0 0 1</axis><LinearFunction name="function"><coefficients> 0.5 0'
        '</coefficients></LinearFunction>'), "flexion 'knee_angle_r' is not a rotation")
    # Rajagopal's walker knee: both knee offset frames turned alike (the chain is aligned at
    # zero), flexion about the turned frame's X (orientation as in Rajagopal2015 4.x).
    text = _model(False)
    i = text.index('<CustomJoint name="knee_r">')
    j = text.index('<CustomJoint name="ankle_r">')
    knee = text[i:j].replace("<orientation>0 0 0</orientation>",
                             "<orientation>-1.64157 1.44618 1.5708</orientation>")
    refused(text[:i] + knee + text[j:], "knee_r: its frames are rotated against the femur's")
