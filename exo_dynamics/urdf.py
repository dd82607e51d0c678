"""URDF of the planar floating-base lower-limb model, generated from a :class:`Subject`.

Chain: ``world`` -pelvis_x (prismatic x)- ``pelvis_x_link`` -pelvis_z (prismatic z)-
``pelvis_z_link`` -pelvis_tilt (revolute, axis -y)- ``pelvis`` (HAT), then per leg
``pelvis`` -hip (axis -y)- ``thigh`` -knee (axis +y)- ``shank`` -ankle (axis -y)- ``foot``
with fixed ``heel``, ``toe`` and ``sole`` frames. With every coordinate zero the model stands
upright, so ``thigh = pelvis_tilt + hip``, ``shank = thigh - knee``, ``foot = shank + ankle``
(DESIGN.md). The pelvis frame origin is the midpoint of the hip joint centres. With a
:class:`~exo_dynamics.anthropometry.Trunk` the ``pelvis`` link carries the pelvis alone and a
``torso`` link hangs on it by the ``lumbar`` joint (axis -y: torso = pelvis_tilt + lumbar).
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from exo_dynamics.anthropometry import Subject

LEGS = {"r": -1.0, "l": 1.0}  # sign of the hip's y offset (y points left)
_AXIS = {"hip": "0 -1 0", "knee": "0 1 0", "ankle": "0 -1 0"}


def _inertial(mass: float, com: tuple[float, float, float], iyy: float, ixx: float) -> str:
    x, y, z = com
    return (
        f'<inertial><origin xyz="{x:.17g} {y:.17g} {z:.17g}" rpy="0 0 0"/>'
        f'<mass value="{mass:.17g}"/>'
        f'<inertia ixx="{ixx:.17g}" ixy="0" ixz="0" iyy="{iyy:.17g}" iyz="0" izz="{ixx:.17g}"/>'
        "</inertial>"
    )


def _link(name: str, inertial: str = "", visual: str = "") -> str:
    return f"<link name={quoteattr(name)}>{inertial}{visual}</link>"


def _visual_rod(length: float, direction: float = -1.0, radius: float = 0.03) -> str:
    z = direction * length / 2
    return (
        f'<visual><origin xyz="0 0 {z:.6g}" rpy="0 0 0"/>'
        f'<geometry><cylinder radius="{radius}" length="{length:.6g}"/></geometry></visual>'
    )


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    axis: str | None = None,
) -> str:
    x, y, z = xyz
    limits = ""
    if kind in ("revolute", "prismatic"):
        lo, hi = (-np.pi, np.pi) if kind == "revolute" else (-1e3, 1e3)
        limits = f'<limit lower="{lo:.6g}" upper="{hi:.6g}" effort="1e4" velocity="1e3"/>'
    ax = f'<axis xyz="{axis}"/>' if axis else ""
    return (
        f'<joint name={quoteattr(name)} type="{kind}"><parent link={quoteattr(parent)}/>'
        f'<child link={quoteattr(child)}/><origin xyz="{x:.17g} {y:.17g} {z:.17g}" rpy="0 0 0"/>'
        f"{ax}{limits}</joint>"
    )


def _knee(side: str, thigh_length: float, moving: bool) -> list[str]:
    """The knee rotation at the thigh's distal end; with ``moving``, after two prismatic
    joints ``knee_tx_<side>`` (thigh x) and ``knee_tz_<side>`` (thigh z) at the hip that
    carry the knee centre's offset (:mod:`exo_dynamics.knee_path`); the knee joint's own
    placement is the hinge's either way.
    """
    parent = f"thigh_{side}"
    parts = []
    if moving:
        for axis, xyz in (("x", "1 0 0"), ("z", "0 0 1")):
            child = f"knee_{axis}_{side}"
            parts += [_link(child),
                      _joint(f"knee_t{axis}_{side}", "prismatic", parent, child, (0, 0, 0), xyz)]
            parent = child
    return [*parts, _joint(f"knee_{side}", "revolute", parent, f"shank_{side}",
                           (0.0, 0.0, -thigh_length), _AXIS["knee"])]


def subject_urdf(subject: Subject, name: str = "exo_planar_biped") -> str:
    """Return the URDF text of the planar model of ``subject``."""
    seg = subject.segments
    hat, thigh, shank, foot = seg["hat"], seg["thigh"], seg["shank"], seg["foot"]
    geo = subject.foot
    trunk = subject.trunk
    if trunk is None:
        pelvis = _inertial(hat.mass, (0.0, 0.0, hat.com), hat.inertia, hat.inertia)
    else:
        p = trunk.pelvis
        pelvis = _inertial(p.mass, (p.com[0], 0.0, p.com[1]), p.inertia, p.inertia)
    parts = [
        _link("world"),
        _link("pelvis_x_link"),
        _link("pelvis_z_link"),
        _link("pelvis", pelvis, _visual_rod(hat.length, direction=1.0, radius=0.12)),
        _joint("pelvis_x", "prismatic", "world", "pelvis_x_link", (0, 0, 0), "1 0 0"),
        _joint("pelvis_z", "prismatic", "pelvis_x_link", "pelvis_z_link", (0, 0, 0), "0 0 1"),
        _joint("pelvis_tilt", "revolute", "pelvis_z_link", "pelvis", (0, 0, 0), _AXIS["hip"]),
    ]
    if trunk is not None:
        t, (lx, lz) = trunk.torso, trunk.lumbar
        parts += [
            _link("torso", _inertial(t.mass, (t.com[0], 0.0, t.com[1]), t.inertia, t.inertia)),
            _joint("lumbar", "revolute", "pelvis", "torso", (lx, 0, lz), _AXIS["hip"]),
        ]
    foot_dir = np.array([geo.toe_x, geo.sole_z])
    foot_com = foot.com * foot_dir / np.linalg.norm(foot_dir)  # on the ankle-toe line
    for side, sign in LEGS.items():
        y = sign * subject.hip_separation / 2
        parts += [
            _link(
                f"thigh_{side}",
                _inertial(thigh.mass, (thigh.com_x, 0, -thigh.com), thigh.inertia,
                          thigh.inertia),
                _visual_rod(thigh.length),
            ),
            _link(
                f"shank_{side}",
                _inertial(shank.mass, (shank.com_x, 0, -shank.com), shank.inertia,
                          shank.inertia),
                _visual_rod(shank.length),
            ),
            _link(
                f"foot_{side}",
                _inertial(foot.mass, (foot_com[0], 0, foot_com[1]), foot.inertia, foot.inertia),
            ),
            _link(f"heel_{side}"),
            _link(f"toe_{side}"),
            _link(f"sole_{side}"),
            _joint(f"hip_{side}", "revolute", "pelvis", f"thigh_{side}", (0, y, 0), _AXIS["hip"]),
            *_knee(side, thigh.length, moving=subject.knee_path is not None),
            _joint(
                f"ankle_{side}",
                "revolute",
                f"shank_{side}",
                f"foot_{side}",
                (0, 0, -shank.length),
                _AXIS["ankle"],
            ),
            _joint(
                f"heel_{side}_fixed",
                "fixed",
                f"foot_{side}",
                f"heel_{side}",
                (geo.heel_x, 0, geo.sole_z),
            ),
            _joint(
                f"toe_{side}_fixed",
                "fixed",
                f"foot_{side}",
                f"toe_{side}",
                (geo.toe_x, 0, geo.sole_z),
            ),
            _joint(
                f"sole_{side}_fixed",
                "fixed",
                f"foot_{side}",
                f"sole_{side}",
                ((geo.heel_x + geo.toe_x) / 2, 0, geo.sole_z),
            ),
        ]
    body = "\n  ".join(parts)
    return f'<?xml version="1.0"?>\n<robot name={quoteattr(name)}>\n  {body}\n</robot>\n'
