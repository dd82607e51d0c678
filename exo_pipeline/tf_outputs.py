"""What ROS viewers (Foxglove, RViz) need to show a processed trial: the model, its pose at
every frame and the loads on the feet.

* ``/robot_description`` (std_msgs/String): the model's URDF, once (latched: transient-local
  QoS live, written first in a bag).
* ``/tf`` (tf2_msgs/TFMessage): one message per kinematic frame with the transform of every
  URDF joint (parent link -> child link, fixed joints included, from the URDF's origins and
  axes and the frame's coordinates, as robot_state_publisher computes them), so every link
  has a pose at every frame; plus ``world -> cop_r`` / ``cop_l``, the centre of pressure of
  each foot's load on the floor (at the sole, from Pinocchio's forward kinematics, in swing).
* ``/exo/ground_reaction/<foot>/cop`` (geometry_msgs/WrenchStamped, frame ``cop_<side>``): the
  same load about its centre of pressure, world axes (a viewer draws the arrow at the foot).
  In plate mode the contract's ``/exo/ground_reaction/<foot>`` (world origin) is written too.
* ``/exo/ground_reaction/markers`` (visualization_msgs/MarkerArray): one arrow per foot from
  its centre of pressure along the force, :data:`ARROW_M_PER_N` long per newton (Foxglove's
  3D panel draws markers, not wrenches), transparent when the foot is unloaded.

:class:`ViewerRecords` builds each frame's messages as CDR bytes (one template per message,
its numbers patched in place), the same bytes for the offline bag and the live publishers.
Plain code: no rclpy import.
"""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from exo_core.names import FEET
from exo_dynamics.model import Biped
from exo_msgs_py import topics
from exo_msgs_py.cdr_arrays import LayoutError, agrees, layout

ROBOT_DESCRIPTION = topics.ROBOT_DESCRIPTION
TF = topics.TF
STRING = topics.STRING_MSG
TF_MESSAGE = topics.TF_MSG
WRENCH = topics.WRENCH_MSG
MARKER_ARRAY = topics.MARKER_ARRAY_MSG
GRF_TOPIC = topics.GROUND_REACTION
COP_TOPIC = topics.GROUND_REACTION_COP
MARKERS = topics.GROUND_REACTION_MARKERS
COP_FRAME = {"foot_r": "cop_r", "foot_l": "cop_l"}
WORLD = "world"
ARROW_M_PER_N = 1e-3  # arrow length per newton of ground reaction (body weight: ~0.7 m)
_I32, _U32 = struct.Struct("<i"), struct.Struct("<I")
ARROW_RGB = {"foot_r": (0.75, 0.22, 0.17), "foot_l": (0.14, 0.44, 0.64)}


@dataclass(frozen=True)
class Chain:
    """The URDF joints, parent link -> child link, as arrays for :func:`link_transforms`.

    Per joint: ``kind`` 0 fixed, 1 revolute (or continuous), 2 prismatic; ``coordinate`` its
    index in Pinocchio's q (-1 when fixed); ``origin`` (K, 3) and ``origin_quat`` (K, 4,
    x, y, z, w) the URDF ``<origin>``; ``axis`` (K, 3) the unit ``<axis>`` in the joint frame;
    ``slide`` (K, 3) the prismatic axis in the parent link (origin rotation times axis).
    """

    pairs: tuple[tuple[str, str], ...]
    kind: np.ndarray
    coordinate: np.ndarray
    origin: np.ndarray
    origin_quat: np.ndarray
    axis: np.ndarray
    slide: np.ndarray


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(x) for x in (text or default).split()], float)


def _attribute(joint: ET.Element, tag: str, name: str) -> str | None:
    """``name`` of the joint's ``<tag>`` child, None when either is missing."""
    child = joint.find(tag)
    return None if child is None else child.get(name)


def _link(joint: ET.Element, tag: str) -> str:
    link = _attribute(joint, tag, "link")
    if not link:
        raise ValueError(f"URDF joint {joint.get('name')!r} has no <{tag} link=...>")
    return link


def urdf_chain(biped: Biped) -> Chain:
    """Every joint of the biped's URDF, in file order; a root link other than ``world`` gets
    a fixed ``world`` parent (where Pinocchio puts the root).
    """
    kinds = {"fixed": 0, "revolute": 1, "continuous": 1, "prismatic": 2}
    rows: list[tuple[tuple[str, str], int, int, np.ndarray, np.ndarray, np.ndarray]] = []
    for j in ET.fromstring(biped.urdf).iter("joint"):
        kind = j.get("type", "")
        if kind not in kinds:
            raise ValueError(f"URDF joint {j.get('name')!r}: type {kind!r} not supported")
        axis = _floats(_attribute(j, "axis", "xyz"), "1 0 0")
        coord = -1
        if kinds[kind]:
            coord = biped.model.joints[biped.model.getJointId(j.get("name", ""))].idx_q
        rows.append(((_link(j, "parent"), _link(j, "child")), kinds[kind], coord,
                     _floats(_attribute(j, "origin", "xyz"), "0 0 0"),
                     _floats(_attribute(j, "origin", "rpy"), "0 0 0"),
                     axis / np.linalg.norm(axis)))
    children = {r[0][1] for r in rows}
    roots = sorted({r[0][0] for r in rows} - children)
    if roots != [WORLD]:  # a user's URDF rooted elsewhere: hang its root(s) under world
        rows = [((WORLD, r), 0, -1, np.zeros(3), np.zeros(3), np.array([1.0, 0, 0]))
                for r in roots] + rows
    quat = rpy_quaternions(np.array([r[4] for r in rows]))
    axes = np.array([r[5] for r in rows])
    return Chain(tuple(r[0] for r in rows), np.array([r[1] for r in rows]),
                 np.array([r[2] for r in rows]), np.array([r[3] for r in rows]), quat,
                 axes, _rotate(quat, axes))


def rpy_quaternions(rpy: np.ndarray) -> np.ndarray:
    """Unit quaternions x, y, z, w (K, 4) of URDF roll-pitch-yaw angles (K, 3): rotations
    about the fixed x, then y, then z axes (``Rz(yaw) Ry(pitch) Rx(roll)``).
    """
    half = 0.5 * np.asarray(rpy, float)
    c, s = np.cos(half), np.sin(half)
    zero = np.zeros(len(half))
    qx = np.stack([s[:, 0], zero, zero, c[:, 0]], axis=-1)
    qy = np.stack([zero, s[:, 1], zero, c[:, 1]], axis=-1)
    qz = np.stack([zero, zero, s[:, 2], c[:, 2]], axis=-1)
    return _multiply(qz, _multiply(qy, qx))


def _rotate(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (K, 3) turned by unit quaternions ``quat`` (K, 4, x, y, z, w)."""
    u, w = quat[:, :3], quat[:, 3:]
    uv = np.cross(u, v)
    return v + 2.0 * (w * uv + np.cross(u, uv))


def _multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of quaternions (..., 4) stored x, y, z, w (broadcast)."""
    ax, ay, az, aw = (a[..., i] for i in range(4))
    bx, by, bz, bw = (b[..., i] for i in range(4))
    return np.stack([aw * bx + bw * ax + ay * bz - az * by,
                     aw * by + bw * ay + az * bx - ax * bz,
                     aw * bz + bw * az + ax * by - ay * bx,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def link_transforms(chain: Chain, q_pin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per joint of ``chain``: the child link's translation (K, 3) and unit quaternion x, y,
    z, w (K, 4) in its parent link at Pinocchio configuration ``q_pin`` (nq,), as the URDF
    defines them (robot_state_publisher's transforms): origin, then the joint's motion.
    With ``q_pin`` (T, nq), every frame at once: (T, K, 3) and (T, K, 4).
    """
    q = np.asarray(q_pin, float)
    theta = np.where(chain.kind > 0, q[..., chain.coordinate], 0.0)
    half = np.where(chain.kind == 1, theta / 2.0, 0.0)[..., None]
    motion = np.concatenate([chain.axis * np.sin(half), np.cos(half)], axis=-1)
    xyz = chain.origin + np.where(chain.kind == 2, theta, 0.0)[..., None] * chain.slide
    return xyz, _multiply(chain.origin_quat, motion)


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
    """Centres of pressure on the plane z = ``floor`` of world-origin wrenches (T, 6) and the
    moments about them (T, 3); ``fallback`` (T, 3) where the vertical force is not positive
    (the moment there is the wrench's own, zero in swing).
    """
    w = np.asarray(wrench, float).reshape(-1, 6)
    fx, fy, fz, mx, my, mz = w.T
    loaded = fz > 1e-9
    div = np.where(loaded, fz, 1.0)
    cop = np.where(loaded[:, None], np.column_stack(
        [(floor * fx - my) / div, (mx + floor * fy) / div, np.full(fz.shape, floor)]),
        np.asarray(fallback, float).reshape(-1, 3))
    px, py, pz = cop.T
    return cop, np.column_stack([mx - (py * fz - pz * fy), my - (pz * fx - px * fz),
                                 mz - (px * fy - py * fx)])


def arrow_points(cop: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end of a load arrow: from the centre of pressure along the force."""
    return cop, cop + ARROW_M_PER_N * force


class Patcher:
    """One message's CDR record with fixed strings and lengths, numbers patched per call."""

    def __init__(self, ts: Any, msgtype: str, template: Any, floats: Sequence[str],
                 stamps: Sequence[str] = (), singles: Sequence[str] = ()) -> None:
        """``floats``: float64 field paths, in the order :meth:`encode` gets them;
        ``stamps``: ``builtin_interfaces/Time`` paths, all given one stamp; ``singles``:
        float32 paths.
        """
        raw = bytes(ts.serialize_cdr(template, msgtype, little_endian=True))
        lay = layout(ts, msgtype, raw)
        if not agrees(ts, msgtype, raw, lay):
            raise LayoutError(f"{msgtype}: the template does not read back")
        self.row = np.frombuffer(raw, np.uint8)

        def index(paths: Sequence[str], dtype: str) -> np.ndarray:
            for p in paths:
                if lay.leaves[p].dtype != dtype:
                    raise LayoutError(f"{msgtype}.{p} is {lay.leaves[p].dtype}, not {dtype}")
            size = np.dtype(dtype).itemsize
            start = np.array([lay.leaves[p].offsets[0] for p in paths], int)
            return (start[:, None] + np.arange(size)).ravel()

        self.f8 = index(floats, "<f8")
        self.f4 = index(singles, "<f4")
        self.sec = index([f"{s}.sec" for s in stamps], "<i4")
        self.nsec = index([f"{s}.nanosec" for s in stamps], "<u4")
        self.n_stamps = len(stamps)

    def encode(self, floats: np.ndarray, stamp_ns: np.ndarray, singles: np.ndarray | None = None
               ) -> list[bytes]:
        """Records, one per row of ``floats`` (T, F) (and ``singles``), every stamp of row
        ``k`` set to ``stamp_ns[k]``.
        """
        floats = np.ascontiguousarray(floats, "<f8").reshape(len(stamp_ns), -1)
        block = np.tile(self.row, (floats.shape[0], 1))
        block[:, self.f8] = floats.view(np.uint8)
        if singles is not None:
            block[:, self.f4] = np.ascontiguousarray(singles, "<f4").reshape(
                floats.shape[0], -1).view(np.uint8)
        if self.n_stamps:
            sec, nsec = np.divmod(np.asarray(stamp_ns, np.int64), 1_000_000_000)
            block[:, self.sec] = np.repeat(sec.astype("<i4")[:, None], self.n_stamps,
                                           axis=1).view(np.uint8)
            block[:, self.nsec] = np.repeat(nsec.astype("<u4")[:, None], self.n_stamps,
                                            axis=1).view(np.uint8)
        buf, size = block.tobytes(), block.shape[1]
        return [buf[i * size:(i + 1) * size] for i in range(block.shape[0])]


class ViewerRecords:
    """Per frame, the viewer topics of one biped as (topic, type, CDR bytes)."""

    def __init__(self, biped: Biped, ts: Any, new: Callable[[str], Any],
                 world_wrenches: bool) -> None:
        """``ts``: a rosbags type store; ``new``: an empty rosbags message of a type;
        ``world_wrenches``: also the contract's world-origin foot loads.
        """
        self.biped = biped
        self.chain = urdf_chain(biped)
        self.sole = {f: biped.frame[f"sole_{f[-1]}"] for f in FEET}
        self.frame_pairs = [*self.chain.pairs, *((WORLD, COP_FRAME[f]) for f in FEET)]
        tf = new(TF_MESSAGE)
        for parent, child in self.frame_pairs:
            tr = new(topics.TRANSFORM_MSG)
            tr.header.frame_id, tr.child_frame_id = parent, child
            tf.transforms.append(tr)
        n = len(self.frame_pairs)
        self.tf = Patcher(ts, TF_MESSAGE, tf, [
            f"transforms[{k}].transform.{v}.{a}" for k in range(n)
            for v, axes in (("translation", "xyz"), ("rotation", "xyzw")) for a in axes],
            [f"transforms[{k}].header.stamp" for k in range(n)])
        wrench_fields = [f"wrench.{v}.{a}" for v in ("force", "torque") for a in "xyz"]
        self.wrenches: list[tuple[str, str, Patcher]] = []
        for foot in FEET:
            kinds = [(COP_TOPIC, COP_FRAME[foot])] + ([(GRF_TOPIC, WORLD)] if world_wrenches
                                                       else [])
            for topic, frame in kinds:
                w = new(WRENCH)
                w.header.frame_id = frame
                self.wrenches.append((topic.format(foot=foot), foot,
                                      Patcher(ts, WRENCH, w, wrench_fields, ["header.stamp"])))
        markers = new(MARKER_ARRAY)
        for i, foot in enumerate(FEET):
            m = new(topics.MARKER_MSG)
            m.header.frame_id, m.ns, m.id = WORLD, "ground_reaction", i
            m.type, m.action = 0, 0  # ARROW, ADD
            m.pose.orientation.w = 1.0
            m.scale.x, m.scale.y, m.scale.z = 0.02, 0.04, 0.06  # shaft, head diameter; head
            m.color.r, m.color.g, m.color.b = ARROW_RGB[foot]
            m.points = [new(topics.POINT_MSG), new(topics.POINT_MSG)]
            markers.markers.append(m)
        self.markers = Patcher(
            ts, MARKER_ARRAY, markers,
            [f"markers[{i}].points[{j}].{a}" for i in range(len(FEET)) for j in (0, 1)
             for a in "xyz"],
            [f"markers[{i}].header.stamp" for i in range(len(FEET))],
            [f"markers[{i}].color.a" for i in range(len(FEET))])

    def frames(self, stamp_ns: np.ndarray, q_pin: np.ndarray,
               wrenches: Mapping[str, np.ndarray]) -> list[tuple[str, str, list[bytes]]]:
        """Every topic's records of frames stamped ``stamp_ns`` (T,) at configurations
        ``q_pin`` (T, nq): ``wrenches`` maps a foot to its (T, 6) world-origin loads (a foot
        left out is unloaded).
        """
        ns = np.asarray(stamp_ns, np.int64).reshape(-1)
        q = np.asarray(q_pin, float).reshape(ns.size, -1)
        n = ns.size
        xyz, quat = link_transforms(self.chain, q)
        soles = {f: np.empty((n, 3)) for f in FEET}
        model, data = self.biped.model, self.biped.data
        for k in range(n):
            pin.framesForwardKinematics(model, data, q[k])
            for f in FEET:
                soles[f][k] = data.oMf[self.sole[f]].translation
        loads = {f: np.asarray(wrenches[f], float).reshape(n, 6) if f in wrenches
                 else np.zeros((n, 6)) for f in FEET}
        cop = {f: centre_of_pressure(loads[f], soles[f]) for f in FEET}
        ident = np.broadcast_to([0.0, 0.0, 0.0, 1.0], (n, 4))
        pose = np.concatenate([np.concatenate([xyz, quat], axis=2).reshape(n, -1),
                               *(np.hstack([cop[f][0], ident]) for f in FEET)], axis=1)
        out = [(TF, TF_MESSAGE, self.tf.encode(pose, ns))]
        for topic, foot, patch in self.wrenches:
            moment = cop[foot][1] if topic.endswith("/cop") else loads[foot][:, 3:]
            out.append((topic, WRENCH, patch.encode(np.hstack([loads[foot][:, :3], moment]),
                                                    ns)))
        arrows = np.hstack([np.hstack(arrow_points(cop[f][0], loads[f][:, :3])) for f in FEET])
        alpha = np.column_stack([np.where(loads[f][:, 2] > 0.0, 0.9, 0.0) for f in FEET])
        out.append((MARKERS, MARKER_ARRAY, self.markers.encode(arrows, ns, alpha)))
        return out

    def frame(self, stamp_ns: int, q_pin: np.ndarray, wrenches: Mapping[str, np.ndarray]
              ) -> list[tuple[str, str, bytes]]:
        """The records of one frame (:meth:`frames` of one): (topic, type, bytes)."""
        rows = self.frames(np.array([stamp_ns]), np.asarray(q_pin)[None, :],
                           {f: np.asarray(w)[None, :6] for f, w in wrenches.items()})
        return [(topic, msgtype, raws[0]) for topic, msgtype, raws in rows]


def write_ros_tools(w: Any, res: Any, biped: Biped) -> None:
    """Write /robot_description, /tf, the feet's wrenches and arrows of a ``Result`` with a
    ``BagWriter`` (from :mod:`exo_io.bagio`).
    """
    from exo_msgs_py.typestore import get_typestore  # lazy: keeps rosbags out of the import

    if not res.estimates:
        return
    desc = w.new(STRING)
    desc.data = biped.urdf
    w.write(ROBOT_DESCRIPTION, STRING, float(res.estimates[0].t), desc)
    records = ViewerRecords(biped, get_typestore(), w.new,
                            world_wrenches=getattr(res, "wearable", None) is None)
    ns = np.rint(np.array([e.t for e in res.estimates]) * 1e9).astype(np.int64)
    q = np.array([biped.to_pin(e.q) for e in res.estimates])
    w.write_rows(records.frames(ns, q, foot_loads(res)), ns)
