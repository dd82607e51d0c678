"""What ROS viewers (Foxglove, RViz) need to show a processed trial: the model, its pose at
every frame and the loads on the feet.

* ``/robot_description`` (std_msgs/String): the model's URDF, once (latched: transient-local
  QoS live, written first in a bag).
* ``/tf`` (tf2_msgs/TFMessage): one message per kinematic frame with the transform of every
  URDF joint (parent link -> child link, fixed joints included), from Pinocchio's forward
  kinematics, so every link has a pose at every frame; plus ``world -> cop_r`` / ``cop_l``,
  the centre of pressure of each foot's load on the floor (at the sole in swing).
* ``/exo/ground_reaction/<foot>/cop`` (geometry_msgs/WrenchStamped, frame ``cop_<side>``): the
  same load about its centre of pressure, world axes (a viewer draws the arrow at the foot).
  In plate mode the contract's ``/exo/ground_reaction/<foot>`` (world origin) is written too.
* ``/exo/ground_reaction/markers`` (visualization_msgs/MarkerArray): one arrow per foot from
  its centre of pressure along the force, :data:`ARROW_M_PER_N` long per newton (Foxglove's
  3D panel draws markers, not wrenches), transparent when the foot is unloaded.

Plain code: no rclpy import (the live node builds its messages from :func:`link_transforms`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from exo_dynamics.model import FEET, Biped

ROBOT_DESCRIPTION = "/robot_description"
TF = "/tf"
STRING = "std_msgs/msg/String"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
WRENCH = "geometry_msgs/msg/WrenchStamped"
GRF_TOPIC = "/exo/ground_reaction/{foot}"
COP_TOPIC = "/exo/ground_reaction/{foot}/cop"
COP_FRAME = {"foot_r": "cop_r", "foot_l": "cop_l"}
WORLD = "world"
MARKERS = "/exo/ground_reaction/markers"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
ARROW_M_PER_N = 1e-3  # arrow length per newton of ground reaction (body weight: ~0.7 m)
ARROW_RGB = {"foot_r": (0.75, 0.22, 0.17), "foot_l": (0.14, 0.44, 0.64)}


@dataclass(frozen=True)
class Chain:
    """The URDF joints as (parent link, child link) pairs and their Pinocchio frame ids."""

    pairs: tuple[tuple[str, str], ...]
    frame_ids: tuple[tuple[int, int], ...]


def urdf_chain(biped: Biped) -> Chain:
    """Every joint of the biped's URDF, in file order, with the frames of its two links; a
    root link other than ``world`` gets a ``world`` parent (Pinocchio's universe frame).
    """
    root = ET.fromstring(biped.urdf)
    pairs = tuple((j.find("parent").get("link"), j.find("child").get("link"))  # type: ignore[union-attr]
                  for j in root.iter("joint"))
    model = biped.model

    def fid(link: str) -> int:
        if not model.existFrame(link, pin.BODY):
            raise ValueError(f"URDF link {link!r} has no Pinocchio body frame")
        return model.getFrameId(link, pin.BODY)

    ids = [(fid(p), fid(c)) for p, c in pairs]
    children = {c for _, c in pairs}
    roots = sorted({p for p, _ in pairs} - children)
    if roots != [WORLD]:  # a user's URDF rooted elsewhere: hang its root(s) under world
        pairs = tuple((WORLD, r) for r in roots) + pairs
        ids = [(0, fid(r)) for r in roots] + ids  # frame 0: Pinocchio's universe, identity
    return Chain(pairs, tuple(ids))


def link_transforms(biped: Biped, chain: Chain, q_pin: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Per joint of ``chain``: the child link's translation (K, 3) and quaternion x, y, z, w
    (K, 4) in its parent link, at Pinocchio configuration ``q_pin``.
    """
    pin.framesForwardKinematics(biped.model, biped.data, q_pin)
    o = biped.data.oMf
    xyz = np.empty((len(chain.pairs), 3))
    quat = np.empty((len(chain.pairs), 4))
    for k, (p, c) in enumerate(chain.frame_ids):
        m = o[p].actInv(o[c])
        xyz[k] = m.translation
        quat[k] = pin.Quaternion(m.rotation).coeffs()  # x, y, z, w
    return xyz, quat


def foot_loads(res: Any) -> dict[str, np.ndarray]:
    """Per foot, (T, 6) force and moment about the world origin of every frame of an
    ``exo process`` ``Result`` (zeros when unloaded): the estimated loads with
    ``grf.source: estimated``, else the plates'.
    """
    n = len(res.estimates)
    out = {f: np.zeros((n, 6)) for f in FEET}
    wt = getattr(res, "wearable", None)
    frames = wt.loads if wt is not None else res.loads
    for k, loads in enumerate(frames[:n]):
        for foot in FEET:
            ld = loads.get(foot) if loads else None
            if ld is not None:
                out[foot][k] = np.asarray(ld.wrench, float)[:6]
    return out


def centre_of_pressure(wrench: np.ndarray, fallback: np.ndarray, floor: float = 0.0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Centre of pressure on the plane z = ``floor`` (T, 3) of world-origin wrenches (T, 6)
    and the moment about it (T, 3); ``fallback`` (T, 3) where the vertical force is not
    positive (and the moment there is the wrench's own, zero in swing).
    """
    f, m = wrench[:, :3], wrench[:, 3:]
    loaded = f[:, 2] > 1e-9
    fz = np.where(loaded, f[:, 2], 1.0)
    cop = np.column_stack([(floor * f[:, 0] - m[:, 1]) / fz, (m[:, 0] + floor * f[:, 1]) / fz,
                           np.full(len(f), floor)])
    cop = np.where(loaded[:, None], cop, fallback)
    return cop, m - np.cross(cop, f)


def write_ros_tools(w: Any, res: Any, biped: Biped) -> None:
    """Write /robot_description, /tf and the feet's wrenches of a ``Result`` with a
    ``BagWriter`` (from :mod:`exo_pipeline.bagio`).
    """
    from exo_pipeline.bagio import stamp_fields  # lazy: keeps rosbags out

    if not res.estimates:
        return
    t = np.array([e.t for e in res.estimates])
    desc = w.new(STRING)
    desc.data = biped.urdf
    w.write(ROBOT_DESCRIPTION, STRING, float(t[0]), desc)
    chain = urdf_chain(biped)
    loads = foot_loads(res)
    n, k = t.size, len(chain.pairs)
    xyz = np.empty((n, k, 3))
    quat = np.empty((n, k, 4))
    soles = {f: np.empty((n, 3)) for f in FEET}
    sole_id = {f: biped.frame[f"sole_{f[-1]}"] for f in FEET}
    for i, e in enumerate(res.estimates):
        xyz[i], quat[i] = link_transforms(biped, chain, biped.to_pin(e.q))
        for f in FEET:
            soles[f][i] = biped.data.oMf[sole_id[f]].translation
    cops = {f: centre_of_pressure(loads[f], soles[f]) for f in FEET}
    template = w.new(TF_MESSAGE)
    pairs = [*chain.pairs, *((WORLD, COP_FRAME[f]) for f in FEET)]
    for parent, child in pairs:
        tr = w.new("geometry_msgs/msg/TransformStamped")
        tr.header.frame_id, tr.child_frame_id = parent, child
        template.transforms.append(tr)
    ns, stamp = stamp_fields(t)
    values: dict[str, Any] = {}
    for j in range(len(pairs)):
        if j < k:
            pos, rot = xyz[:, j], quat[:, j]
        else:
            pos, rot = cops[FEET[j - k]][0], np.array([0.0, 0.0, 0.0, 1.0])
        pre = f"transforms[{j}]."
        values[pre + "header.stamp.sec"] = stamp["header.stamp.sec"]
        values[pre + "header.stamp.nanosec"] = stamp["header.stamp.nanosec"]
        for a, col in zip("xyz", np.atleast_2d(pos).T, strict=True):
            values[f"{pre}transform.translation.{a}"] = col
        for a, col in zip("xyzw", np.broadcast_to(rot, (n, 4)).T, strict=True):
            values[f"{pre}transform.rotation.{a}"] = col
    for log_ns, raw in zip(ns.tolist(), w.encoder(TF_MESSAGE, template).encode(n, **values),
                           strict=True):
        w.write_raw(TF, TF_MESSAGE, log_ns, raw)
    _write_wrenches(w, ns, stamp, loads, cops, world=getattr(res, "wearable", None) is None)
    _write_markers(w, ns, stamp, loads, cops)


def arrow_points(cop: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (T, 3) of the load arrows: from the centre of pressure along the force."""
    return cop, cop + ARROW_M_PER_N * force


def _write_markers(w: Any, ns: np.ndarray, stamp: dict[str, np.ndarray],
                   loads: dict[str, np.ndarray], cops: dict[str, tuple[np.ndarray, np.ndarray]]
                   ) -> None:
    """The feet's load arrows, one MarkerArray per frame."""
    template = w.new(MARKER_ARRAY)
    values: dict[str, Any] = {}
    for i, foot in enumerate(FEET):
        m = w.new("visualization_msgs/msg/Marker")
        m.header.frame_id, m.ns, m.id = WORLD, "ground_reaction", i
        m.type, m.action = 0, 0  # ARROW, ADD
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = 0.02, 0.04, 0.06  # shaft and head diameter, head
        m.color.r, m.color.g, m.color.b = ARROW_RGB[foot]
        m.points = [w.new("geometry_msgs/msg/Point"), w.new("geometry_msgs/msg/Point")]
        template.markers.append(m)
        start, end = arrow_points(cops[foot][0], loads[foot][:, :3])
        pre = f"markers[{i}]."
        values[pre + "header.stamp.sec"] = stamp["header.stamp.sec"]
        values[pre + "header.stamp.nanosec"] = stamp["header.stamp.nanosec"]
        values[pre + "color.a"] = np.where(loads[foot][:, 2] > 0.0, 0.9, 0.0).astype(np.float32)
        for j, pts in enumerate((start, end)):
            for k, a in enumerate("xyz"):
                values[f"{pre}points[{j}].{a}"] = pts[:, k]
    for log_ns, raw in zip(ns.tolist(), w.encoder(MARKER_ARRAY, template).encode(ns.size,
                                                                                   **values),
                           strict=True):
        w.write_raw(MARKERS, MARKER_ARRAY, log_ns, raw)


def _write_wrenches(w: Any, ns: np.ndarray, stamp: dict[str, np.ndarray],
                    loads: dict[str, np.ndarray], cops: dict[str, tuple[np.ndarray, np.ndarray]],
                    world: bool) -> None:
    """Each foot's load about its centre of pressure (and, with ``world``, about the world
    origin: the contract topic, which the estimated-GRF path writes itself).
    """
    for foot in FEET:
        kinds = [(COP_TOPIC, COP_FRAME[foot], loads[foot][:, :3], cops[foot][1])]
        if world:
            kinds.append((GRF_TOPIC, WORLD, loads[foot][:, :3], loads[foot][:, 3:]))
        for topic, frame, force, moment in kinds:
            msg = w.new(WRENCH)
            msg.header.frame_id = frame
            enc = w.encoder(WRENCH, msg).encode(
                ns.size, **stamp,
                **{f"wrench.force.{a}": force[:, i] for i, a in enumerate("xyz")},
                **{f"wrench.torque.{a}": moment[:, i] for i, a in enumerate("xyz")},
            )
            name = topic.format(foot=foot)
            for log_ns, raw in zip(ns.tolist(), enc, strict=True):
                w.write_raw(name, WRENCH, log_ns, raw)
