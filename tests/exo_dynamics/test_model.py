"""Subject model: anthropometric tables, URDF/Pinocchio model, zero pose and signs."""

import numpy as np
import pinocchio as pin
import pytest

from exo_core.names import COORDINATES
from exo_dynamics.anthropometry import TABLES, AnthropometryError, make_subject
from exo_dynamics.model import (
    ModelError,
    build_biped,
    build_from_urdf,
    center_of_mass,
    foot_points,
    load_biped,
)
from exo_dynamics.urdf import subject_urdf

MASS, HEIGHT = 65.0, 1.78


@pytest.mark.parametrize("table", sorted(TABLES))
def test_segment_parameters_follow_the_table(table):
    s = make_subject(MASS, HEIGHT, table)
    fr = TABLES[table]
    for name, seg in s.segments.items():
        f = fr[name]  # the table's products, computed another way: round-off (1e-12)
        assert seg.mass == pytest.approx(f.mass * MASS, rel=1e-12)
        assert seg.length == pytest.approx(f.length * HEIGHT, rel=1e-12)
        assert seg.com == pytest.approx(f.com * seg.length, rel=1e-12)
        assert seg.inertia == pytest.approx(seg.mass * (f.gyration * seg.length) ** 2, rel=1e-12)
    # Both tables partition the whole body (HAT + two legs).
    # the fractions sum to 1: round-off (was 1e-9)
    assert s.total_mass == pytest.approx(MASS, rel=1e-12)


@pytest.mark.parametrize("table", sorted(TABLES))
def test_model_mass_com_and_inertias_match_the_table(table):
    s = make_subject(MASS, HEIGHT, table)
    b = build_biped(s)
    m = b.model
    assert sum(i.mass for i in m.inertias) == pytest.approx(MASS, rel=1e-12)  # round-off
    # Whole-body COM height at the zero pose from the table by hand: hip at 0, legs down.
    seg = s.segments
    th, sh, ft = seg["thigh"], seg["shank"], seg["foot"]
    foot_com_z = ft.com / ft.length * s.foot.sole_z
    foot_com_x = ft.com / ft.length * s.foot.toe_x
    z = (
        seg["hat"].mass * seg["hat"].com
        - 2 * th.mass * th.com
        - 2 * sh.mass * (th.length + sh.com)
        + 2 * ft.mass * (-th.length - sh.length + foot_com_z)
    ) / MASS
    x = 2 * ft.mass * foot_com_x / MASS
    com = center_of_mass(b, np.zeros(m.nq))  # by hand vs pinocchio: round-off
    assert com[2] == pytest.approx(z, abs=1e-12)
    assert com[0] == pytest.approx(x, abs=1e-12)
    # Each body's sagittal (about y) inertia at its COM is the table's m (k L)^2.
    for body, name in (
        ("pelvis", "hat"),
        ("thigh_r", "thigh"),
        ("shank_r", "shank"),
        ("foot_l", "foot"),
    ):
        jid = m.frames[m.getFrameId(body)].parentJoint  # the values copied: round-off
        assert m.inertias[jid].inertia[1, 1] == pytest.approx(seg[name].inertia, rel=1e-12)
        assert m.inertias[jid].mass == pytest.approx(seg[name].mass, rel=1e-12)


def test_overrides_and_their_validation():
    s = make_subject(MASS, HEIGHT, overrides={"thigh": {"length": 0.40, "mass": 7.0}})
    th = s.segments["thigh"]
    assert (th.length, th.mass) == (0.40, 7.0)
    assert th.com == pytest.approx(0.433 * 0.40)
    assert th.inertia == pytest.approx(7.0 * (0.323 * 0.40) ** 2)
    s2 = make_subject(MASS, HEIGHT, overrides={"shank": {"inertia": 0.05, "com": 0.4}})
    assert s2.segments["shank"].inertia == 0.05
    with pytest.raises(AnthropometryError, match="unknown segment"):
        make_subject(MASS, HEIGHT, overrides={"arm": {"mass": 1.0}})
    with pytest.raises(AnthropometryError, match="unknown override keys"):
        make_subject(MASS, HEIGHT, overrides={"thigh": {"weight": 1.0}})
    with pytest.raises(AnthropometryError, match="check the units"):
        make_subject(65000.0, HEIGHT)  # grams
    with pytest.raises(AnthropometryError, match="check the units"):
        make_subject(MASS, 178.0)  # centimetres
    with pytest.raises(AnthropometryError, match="unknown table"):
        make_subject(MASS, HEIGHT, "nope")


def test_zero_pose_stands_upright_with_feet_flat():
    s = make_subject(MASS, HEIGHT)
    b = build_biped(s)
    pts = foot_points(b, np.zeros(b.model.nq))
    leg = s.segments["thigh"].length + s.segments["shank"].length
    for side in "rl":
        heel, toe = pts[f"heel_{side}"], pts[f"toe_{side}"]
        assert heel[2] == pytest.approx(toe[2], abs=1e-15)  # flat
        assert heel[2] == pytest.approx(-leg + s.foot.sole_z, abs=1e-12)
        assert toe[0] > 0 > heel[0]  # toes forward (+x)
    assert pts["heel_r"][1] < 0 < pts["heel_l"][1]  # right leg on -y (y points left)


def _point(b, name, **coords):
    q = np.zeros(len(COORDINATES))
    for k, v in coords.items():
        q[COORDINATES.index(k)] = v
    return foot_points(b, b.to_pin(q))[name]


def test_sign_conventions():
    b = build_biped(make_subject(MASS, HEIGHT))
    zero_toe = _point(b, "toe_r")
    assert _point(b, "toe_r", hip_r=0.3)[0] > zero_toe[0]  # hip flexion swings the leg forward
    assert _point(b, "heel_r", knee_r=0.3)[0] < _point(b, "heel_r")[0]  # knee flexion: foot back
    assert _point(b, "toe_r", ankle_r=0.3)[2] > zero_toe[2]  # dorsiflexion lifts the toes
    # Posterior pelvis tilt rotates the whole body about the right-pointing axis: the legs
    # swing forward as with hip flexion, and thigh = pelvis_tilt + hip.
    a = _point(b, "toe_l", pelvis_tilt=0.2, hip_l=0.1)
    c = _point(b, "toe_l", hip_l=0.3)
    np.testing.assert_allclose(a[[0, 2]], c[[0, 2]], atol=1e-12)  # same rotation: round-off
    # shank = thigh - knee, foot = shank + ankle: these cancel to the zero pose's feet.
    d = _point(b, "toe_r", hip_r=0.4, knee_r=0.4, ankle_r=0.0)
    assert d[0] > zero_toe[0]  # shank vertical again, thigh still flexed: foot ahead


def test_user_urdf_file_loads_the_same_model(tmp_path):
    s = make_subject(MASS, HEIGHT)
    path = tmp_path / "mine.urdf"
    path.write_text(subject_urdf(s))
    a, b = build_biped(s), load_biped(path)
    rng = np.random.default_rng(1)
    q, v, acc = (rng.normal(size=9) for _ in range(3))
    np.testing.assert_allclose(  # the URDF writes floats in full (repr): round-off
        pin.rnea(a.model, a.data, q, v, acc), pin.rnea(b.model, b.data, q, v, acc), atol=1e-12
    )


def test_urdf_without_the_expected_joints_is_refused():
    text = subject_urdf(make_subject(MASS, HEIGHT)).replace('"knee_l"', '"kneeL"')
    with pytest.raises(ModelError, match="knee_l"):
        build_from_urdf(text)
