"""/robot_description, /tf and the feet's wrenches in an exo process bag, checked against the
planar chain computed here by hand from the subject's segment lengths (no Pinocchio).
"""

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from exo_core.names import COORDINATES
from exo_dynamics.model import build_from_urdf
from exo_io.bagio import read_bag

pytestmark = pytest.mark.slow  # each test needs a processed synthetic walk


def _ry(angle: float) -> np.ndarray:
    """Rotation about the right-pointing axis (-y) by ``angle``: x toward +z for angle > 0."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]).T


def hand_poses(subject, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World (position, rotation) of each link from the planar chain's geometry: thigh =
    pelvis_tilt + hip, shank = thigh - knee, foot = shank + ankle (DESIGN.md), segments along
    -z of their frames at zero angle.
    """
    c = dict(zip(COORDINATES, q, strict=True))
    seg, geo = subject.segments, subject.foot
    pelvis = np.array([c["pelvis_x"], 0.0, c["pelvis_z"]])
    out = {"world": (np.zeros(3), np.eye(3)), "pelvis_x_link": (np.array([c["pelvis_x"], 0, 0]),
           np.eye(3)), "pelvis_z_link": (pelvis, np.eye(3)),
           "pelvis": (pelvis, _ry(c["pelvis_tilt"]))}
    for side, sign in (("r", -1.0), ("l", 1.0)):
        th = c["pelvis_tilt"] + c[f"hip_{side}"]
        sh = th - c[f"knee_{side}"]
        ft = sh + c[f"ankle_{side}"]
        hip = pelvis + _ry(c["pelvis_tilt"]) @ np.array([0.0, sign * subject.hip_separation / 2,
                                                          0.0])
        knee = hip + _ry(th) @ np.array([0.0, 0.0, -seg["thigh"].length])
        ankle = knee + _ry(sh) @ np.array([0.0, 0.0, -seg["shank"].length])
        out[f"thigh_{side}"] = (hip, _ry(th))
        out[f"shank_{side}"] = (knee, _ry(sh))
        out[f"foot_{side}"] = (ankle, _ry(ft))
        for name, x in (("heel", geo.heel_x), ("toe", geo.toe_x),
                        ("sole", (geo.heel_x + geo.toe_x) / 2)):
            out[f"{name}_{side}"] = (ankle + _ry(ft) @ np.array([x, 0.0, geo.sole_z]), _ry(ft))
    return out


@pytest.fixture(scope="module")
def processed(tmp_path_factory, process_synthetic):
    d = tmp_path_factory.mktemp("tf")
    cfg, res = process_synthetic(d, 2.5, 7)
    return d, cfg, res


def test_robot_description_is_the_models_urdf(processed):
    d, cfg, _ = processed
    msgs = list(read_bag(d / "out", ["/robot_description"]))
    assert len(msgs) == 1
    text = msgs[0].msg.data
    biped = build_from_urdf(text)  # parses as URDF into the planar biped
    assert biped.model.nq == len(COORDINATES)
    assert text == cfg.biped().urdf
    links = {link.get("name") for link in ET.fromstring(text).iter("link")}
    assert len(links) == 16


def test_tf_poses_are_the_planar_chain(processed):
    d, cfg, res = processed
    tf = list(read_bag(d / "out", ["/tf"]))
    assert len(tf) == res.frames
    links = {link.get("name") for link in ET.fromstring(cfg.biped().urdf).iter("link")}
    for k in range(0, res.frames, 7):
        m = tf[k]
        assert m.stamp == pytest.approx(res.estimates[k].t, abs=1e-9)  # ns stamps
        poses = {"world": (np.zeros(3), np.eye(3))}  # poses below: round-off (1e-12, 1e-9)
        pending = list(m.msg.transforms)
        while pending:  # compose parent -> child transforms into world poses
            tr = pending.pop(0)
            if tr.header.frame_id not in poses:
                pending.append(tr)
                continue
            p0, r0 = poses[tr.header.frame_id]
            t, q = tr.transform.translation, tr.transform.rotation
            r = pin.Quaternion(q.w, q.x, q.y, q.z).toRotationMatrix()
            poses[tr.child_frame_id] = (p0 + r0 @ np.array([t.x, t.y, t.z]), r0 @ r)
        assert links | {"cop_r", "cop_l"} == set(poses)
        hand = hand_poses(cfg.subject, res.estimates[k].q)
        for name, (p, r) in hand.items():
            np.testing.assert_allclose(poses[name][0], p, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(poses[name][1], r, atol=1e-12, err_msg=name)
        for foot, cop in (("foot_r", "cop_r"), ("foot_l", "cop_l")):
            ld = res.loads[k].get(foot)
            # loaded: the plate's own centre of pressure (exo_dynamics.contact); in swing: the
            # sole frame
            want = ld.cop if ld is not None else hand[f"sole_{foot[-1]}"][0]
            np.testing.assert_allclose(poses[cop][0], want, atol=1e-9, err_msg=cop)


def test_foot_wrenches_about_the_cop_and_world_origin(processed):
    d, _, res = processed
    markers = list(read_bag(d / "out", ["/exo/ground_reaction/markers"]))
    assert len(markers) == res.frames
    for i, foot in enumerate(("foot_r", "foot_l")):
        for k in range(0, res.frames, 5):  # arrows from the COP, 1 mm per N (1e-9: round-off)
            ld = res.loads[k].get(foot)
            m = markers[k].msg.markers[i]
            assert m.header.frame_id == "world"
            assert m.color.a == (np.float32(0.9) if ld is not None else 0.0)
            if ld is not None:
                p0, p1 = ([p.x, p.y, p.z] for p in m.points)
                np.testing.assert_allclose(p0, ld.cop, atol=1e-9)
                np.testing.assert_allclose(np.subtract(p1, p0), ld.force / 1000.0, atol=1e-9)
    for foot in ("foot_r", "foot_l"):
        world = list(read_bag(d / "out", [f"/exo/ground_reaction/{foot}"]))
        at_cop = list(read_bag(d / "out", [f"/exo/ground_reaction/{foot}/cop"]))
        assert len(world) == len(at_cop) == res.frames
        for k in range(res.frames):
            ld = res.loads[k].get(foot)
            f = np.zeros(3) if ld is None else ld.force
            m = np.zeros(3) if ld is None else ld.moment
            w, c = world[k].msg, at_cop[k].msg
            assert w.header.frame_id == "world"
            assert c.header.frame_id == f"cop_{foot[-1]}"
            np.testing.assert_array_equal([w.wrench.force.x, w.wrench.force.y,
                                           w.wrench.force.z], f)
            np.testing.assert_array_equal([w.wrench.torque.x, w.wrench.torque.y,
                                           w.wrench.torque.z], m)
            np.testing.assert_array_equal([c.wrench.force.x, c.wrench.force.y,
                                           c.wrench.force.z], f)
            if ld is not None:  # about the COP only a free (vertical) moment; 1e-9: round-off
                free = m - np.cross(ld.cop, f)
                np.testing.assert_allclose([c.wrench.torque.x, c.wrench.torque.y,
                                            c.wrench.torque.z], free, atol=1e-9)
                assert abs(free[0]) < 1e-9
                assert abs(free[1]) < 1e-9


def test_foxglove_layout_names_what_the_bag_has(processed):
    """config/foxglove_layout.json: every topic it reads is in an output bag, and each
    indexed series (``effort[i]``, ``position[i]``) is the joint its label says.
    """
    import json
    import re
    from pathlib import Path

    from exo_io.bagio import bag_topics

    d, _, _ = processed
    layout = json.loads((Path(__file__).resolve().parents[2] / "config" /
                         "foxglove_layout.json").read_text())
    have = bag_topics(d / "out")
    panel = layout["configById"]["3D!exo_skeleton"]
    assert panel["layers"]["urdf"]["topic"] in have
    assert set(panel["topics"]) <= set(have)
    first = {t: next(iter(read_bag(d / "out", [t]))).msg for t in have}
    n = 0
    for cfg in layout["configById"].values():
        for path in cfg.get("paths", []):
            topic, field = re.match(r"(/[\w/]+)\.(.+)", path["value"]).groups()
            assert topic in have, path
            m = re.fullmatch(r"(effort|position)\[(\d+)\]", field)
            if m:
                assert list(first[topic].name)[int(m.group(2))] == path["label"]
                n += 1
    assert n == 12


def _compose(pairs, xyz, quat):
    """World (position, rotation) of every child link from parent -> child transforms."""
    poses = {"world": (np.zeros(3), np.eye(3))}
    pending = list(range(len(pairs)))
    while pending:
        k = pending.pop(0)
        parent, child = pairs[k]
        if parent not in poses:
            pending.append(k)
            continue
        p0, r0 = poses[parent]
        x, y, z, w = quat[k]
        r = pin.Quaternion(w, x, y, z).toRotationMatrix()
        poses[child] = (p0 + r0 @ xyz[k], r0 @ r)
    return poses


def test_transforms_compose_to_pinocchios_placements_on_a_skewed_urdf(processed):
    """A URDF with turned origins (rpy), a tilted knee axis and a root that is not ``world``:
    the transforms, composed, are Pinocchio's frame placements (its own URDF parser and
    forward kinematics), at random configurations.
    """
    from exo_pipeline.tf_outputs import link_transforms, urdf_chain

    _, cfg, _ = processed
    text = cfg.biped().urdf.replace('link name="world"', 'link name="base"').replace(
        '<parent link="world"/>', '<parent link="base"/>')
    skew = text.replace('<axis xyz="0 1 0"/>', '<axis xyz="0.2 0.9 0.1"/>', 1)
    skew = skew.replace('rpy="0 0 0"/><axis xyz="0 -1 0"/>', 'rpy="0.1 -0.3 0.7"/><axis '
                        'xyz="0 -1 0"/>')
    skew = skew.replace('rpy="0 0 0"/></joint>', 'rpy="-0.2 0.4 0.05"/></joint>')
    assert skew.count('rpy="0.1 -0.3 0.7"') >= 3
    assert skew.count('rpy="-0.2 0.4 0.05"') >= 6
    biped = build_from_urdf(skew)
    chain = urdf_chain(biped)
    assert chain.pairs[0] == ("world", "base")
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, biped.model.nq)
        poses = _compose(chain.pairs, *link_transforms(chain, q))
        pin.framesForwardKinematics(biped.model, biped.data, q)
        for link in {c for _, c in chain.pairs}:
            m = biped.data.oMf[biped.model.getFrameId(link, pin.BODY)]  # 1e-12: round-off
            np.testing.assert_allclose(poses[link][0], m.translation, atol=1e-12, err_msg=link)
            np.testing.assert_allclose(poses[link][1], m.rotation, atol=1e-12, err_msg=link)
