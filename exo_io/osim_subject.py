"""The project's subject from an OpenSim model (``.osim``, format 4.x): segment lengths,
masses, COMs and inertias, foot geometry, hip separation, the HAT lumped from every body above
the hips, the knee's moving centre, and the offsets that map OpenSim's coordinates onto the
project's (``exo config --from-osim``, ``exo import opensim``).

Gait2354, Gait2392, Gait10dof18musc and Rajagopal-style models; joints are found by their
child body. The segment frames are OpenSim's turned onto the joint-centre lines, so the
coordinate map is a set of constant offsets, plus the knee's (:class:`KneeMap`): its joint
transform projected onto the femur's sagittal plane, the flexion a function of the knee
coordinate (Rajagopal's walker knee included). The formulas and what is refused:
``docs/import.md``.
"""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from exo_core.errors import InputError
from exo_dynamics.anthropometry import FootGeometry, Subject, make_subject
from exo_dynamics.knee_path import KneePath

LEG_BODIES = ("femur", "tibia", "talus", "calcn", "toes", "patella")
NEEDED = ("pelvis", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r")
HIP_HEIGHT_FRACTION = 0.530  # greater trochanter height / body height (Winter Fig. 4.1)
MAX_BYTES = 20_000_000


class OsimError(InputError):
    """Raised for a ``.osim`` file that cannot be read or mapped; the message says why."""


@dataclass(frozen=True)
class Body:
    """Mass (kg), COM (m, body frame), inertia about the COM (3x3, body axes)."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class Axis:
    """A CustomJoint TransformAxis: kind (rotation/translation), coordinate, axis and the
    function of the coordinate: ``("linear", (a, b))``, ``("constant", (v,))`` or
    ``("spline", (x knots, y knots))``, all already scaled by any MultiplierFunction.
    """

    kind: str
    coordinate: str
    axis: np.ndarray
    function: tuple[str, tuple[Any, ...]]

    def value(self, x: float) -> float:
        """The function at coordinate value ``x``."""
        kind, p = self.function
        if kind == "linear":
            return p[0] * x + p[1]
        if kind == "constant":
            return p[0]
        return float(CubicSpline(p[0], p[1], bc_type="natural")(x))


@dataclass(frozen=True)
class Joint:
    """A joint: type, parent and child body, the offset frames' (translation, orientation)
    in each body, its coordinates and (CustomJoint) its transform axes.
    """

    name: str
    kind: str
    parent: str
    child: str
    parent_offset: tuple[np.ndarray, np.ndarray]
    child_offset: tuple[np.ndarray, np.ndarray]
    coordinates: tuple[str, ...]
    axes: tuple[Axis, ...]


@dataclass(frozen=True)
class OsimModel:
    """Bodies and joints of a ``.osim`` file (joints keyed by their child body)."""

    name: str
    bodies: dict[str, Body]
    joints: dict[str, Joint]

    def joint_to(self, child: str) -> Joint:
        """The joint whose child is body ``child``."""
        try:
            return self.joints[child]
        except KeyError:
            raise OsimError(f"{self.name}: no joint has body {child!r} as its child") from None


def _vec(text: str | None, n: int, what: str) -> np.ndarray:
    try:
        v = np.array([float(x) for x in (text or "").split()], dtype=float)
    except ValueError:
        raise OsimError(f"{what}: not a list of numbers: {text!r}") from None
    if v.size != n or not np.isfinite(v).all():
        raise OsimError(f"{what}: expected {n} finite numbers, got {text!r}")
    return v


def _inertia(v: np.ndarray) -> np.ndarray:
    xx, yy, zz, xy, xz, yz = v
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _function(ax: ET.Element, where: str) -> tuple[str, tuple[Any, ...]]:
    scale = 1.0
    node = next((c for c in ax if c.tag.endswith("Function") or c.tag.endswith("Spline")
                 or c.tag == "Constant"), None)
    if node is not None and node.tag == "MultiplierFunction":
        scale = float(node.findtext("scale") or 1.0)
        inner = node.find("function")
        node = next(iter(inner), None) if inner is not None else None
    if node is None:
        return ("constant", (0.0,))
    if node.tag == "LinearFunction":
        a, b = _vec(node.findtext("coefficients"), 2, f"{where}: LinearFunction")
        return ("linear", (scale * a, scale * b))
    if node.tag == "Constant":
        return ("constant", (scale * float(node.findtext("value") or 0.0),))
    if node.tag in ("SimmSpline", "NaturalCubicSpline", "GCVSpline"):
        x = np.array((node.findtext("x") or "").split(), float)
        y = np.array((node.findtext("y") or "").split(), float)
        if x.size < 3 or x.size != y.size or np.any(np.diff(x) <= 0):
            raise OsimError(f"{where}: {node.tag} needs >= 3 increasing x knots, one y each")
        return ("spline", (tuple(x), tuple(scale * y)))
    raise OsimError(f"{where}: function {node.tag} is not supported "
                    "(LinearFunction, Constant, SimmSpline, NaturalCubicSpline)")


def _offset(joint: ET.Element, socket: str, where: str) -> tuple[str, np.ndarray, np.ndarray]:
    ref = (joint.findtext(socket) or "").strip()
    for f in joint.iter("PhysicalOffsetFrame"):
        if f.get("name") == ref:
            body = (f.findtext("socket_parent") or "").strip().rsplit("/", 1)[-1]
            return (body, _vec(f.findtext("translation") or "0 0 0", 3, f"{where} translation"),
                    _vec(f.findtext("orientation") or "0 0 0", 3, f"{where} orientation"))
    # A socket straight to a body (no offset frame).
    return ref.rsplit("/", 1)[-1], np.zeros(3), np.zeros(3)


def read_osim(path: str | Path) -> OsimModel:
    """Parse an OpenSim 4.x model's bodies and joints."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise OsimError(f"{path}: {size} bytes, more than {MAX_BYTES} for a model")
        root = ET.parse(path).getroot()
    except OSError as exc:
        raise OsimError(f"cannot read {path}: {exc.strerror}") from None
    except ET.ParseError as exc:
        raise OsimError(f"{path}: not XML ({exc})") from None
    if root.tag != "OpenSimDocument" or root.find("Model") is None:
        raise OsimError(f"{path}: not an OpenSim model (no OpenSimDocument/Model)")
    version = int(root.get("Version", "0") or 0)
    if version < 40000:
        raise OsimError(f"{path}: OpenSim format {version}; open and save it in OpenSim 4.x "
                        "first (format 40000 or later is read)")
    bodies: dict[str, Body] = {}
    for b in root.iter("Body"):
        name = b.get("name", "")
        where = f"{path.name}: body {name}"
        bodies[name] = Body(float(b.findtext("mass") or 0.0),
                            _vec(b.findtext("mass_center") or "0 0 0", 3, f"{where} mass_center"),
                            _inertia(_vec(b.findtext("inertia") or "0 0 0 0 0 0", 6,
                                          f"{where} inertia")))
    joints: dict[str, Joint] = {}
    for j in root.iter():
        if not j.tag.endswith("Joint") or j.find("socket_child_frame") is None:
            continue
        where = f"{path.name}: joint {j.get('name')}"
        parent, pt, po = _offset(j, "socket_parent_frame", f"{where} parent frame")
        child, ct, co = _offset(j, "socket_child_frame", f"{where} child frame")
        coords = tuple(c.get("name", "") for c in j.iter("Coordinate"))
        axes = tuple(
            Axis("rotation" if (ax.get("name") or "").startswith("rotation") else "translation",
                 (ax.findtext("coordinates") or "").strip(),
                 _vec(ax.findtext("axis"), 3, f"{where} {ax.get('name')} axis"),
                 _function(ax, f"{where} {ax.get('name')}"))
            for ax in j.iter("TransformAxis"))
        joints[child] = Joint(j.get("name", ""), j.tag, parent, child, (pt, po), (ct, co),
                              coords, axes)
    missing = [n for n in NEEDED if n not in bodies]
    if missing:
        raise OsimError(f"{path.name}: missing bodies {missing} (a Gait2354/Gait2392/"
                        "Rajagopal-style model has pelvis, femur, tibia, talus, calcn, toes)")
    return OsimModel(path.name, bodies, joints)


# --------------------------------------------------------------------------- geometry


def _euler(xyz: np.ndarray) -> np.ndarray:
    """OpenSim's body-fixed X-Y-Z orientation as a rotation matrix."""
    def rot(axis: int, a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        i, k = [(1, 2), (2, 0), (0, 1)][axis]
        r = np.eye(3)
        r[i, i], r[i, k], r[k, i], r[k, k] = c, -s, s, c
        return r
    return rot(0, xyz[0]) @ rot(1, xyz[1]) @ rot(2, xyz[2])


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _motion(joint: Joint, values: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """The joint's (rotation, translation) of its child frame in its parent frame."""
    rot, trans = np.eye(3), np.zeros(3)
    if joint.kind == "PinJoint" and joint.coordinates:
        rot = _rot_z(values.get(joint.coordinates[0], 0.0))
    for ax in joint.axes:
        v = ax.value(values.get(ax.coordinate, 0.0)) if ax.coordinate else ax.value(0.0)
        if ax.kind == "translation":
            trans = trans + v * ax.axis
        elif abs(v) > 0.0:
            n = ax.axis / np.linalg.norm(ax.axis)
            k = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
            rot = rot @ (np.eye(3) + np.sin(v) * k + (1 - np.cos(v)) * k @ k)
    return rot, trans


def _child_in_parent(joint: Joint, values: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of the child body's frame in the parent body's frame."""
    (pt, po), (ct, co) = joint.parent_offset, joint.child_offset
    rm, tm = _motion(joint, values)
    rp, rc = _euler(po), _euler(co)
    r = rp @ rm @ rc.T
    return r, pt + rp @ tm - r @ ct


def _leg(name: str) -> bool:
    return name.rsplit("_", 1)[0] in LEG_BODIES


def _poses_from_pelvis(model: OsimModel, values: dict[str, float]) -> dict[str, tuple]:
    """(R, p) in the pelvis frame of every non-leg body reachable from the pelvis."""
    poses = {"pelvis": (np.eye(3), np.zeros(3))}
    pending = [j for j in model.joints.values() if not _leg(j.child) and j.child != "pelvis"]
    while pending:
        done = [j for j in pending if j.parent in poses]
        if not done:
            break
        for j in done:
            rp, pp = poses[j.parent]
            r, p = _child_in_parent(j, values)
            poses[j.child] = (rp @ r, pp + rp @ p)
            pending.remove(j)
    return poses


def _lump(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> tuple[float, np.ndarray,
                                                                      np.ndarray]:
    """(mass, COM, inertia about the COM) of rigidly joined parts given in one frame."""
    mass = float(sum(m for m, _, _ in parts))
    com = np.sum([m * c for m, c, _ in parts], axis=0) / mass
    inertia = np.sum([i + m * (float(np.dot(c - com, c - com)) * np.eye(3)
                               - np.outer(c - com, c - com)) for m, c, i in parts], axis=0)
    return mass, com, inertia


def _check_masses(model: OsimModel, hat: set[str]) -> float:
    """The model's total mass, once every body with mass is in the HAT or a leg and the
    legs weigh the same (the planar model has two equal legs); refused otherwise.
    """
    lost = sorted(n for n, x in model.bodies.items()
                  if x.mass > 0 and n not in hat and not _leg(n))
    if lost:
        raise OsimError(f"{model.name}: bodies {lost} are neither legs nor joined to the "
                        "pelvis through non-leg bodies; their mass would be lost")
    side = {s: sum(x.mass for n, x in model.bodies.items() if _leg(n) and n.endswith(s))
            for s in ("_r", "_l")}
    if not np.isclose(side["_r"], side["_l"], rtol=1e-6, atol=1e-9):
        raise OsimError(f"{model.name}: the right leg weighs {side['_r']:.6g} kg and the "
                        f"left {side['_l']:.6g} kg; the planar model has two equal legs")
    return float(sum(x.mass for x in model.bodies.values()))


def _no_tilt(joint: Joint) -> None:
    """The child body's frame must be aligned with the parent's at the zero pose (offset
    frames turned alike, as for Gait2392's oblique ankle axis, are fine).
    """
    r = _euler(joint.parent_offset[1]) @ _euler(joint.child_offset[1]).T
    if not np.allclose(r, np.eye(3), atol=1e-6):
        raise OsimError(f"joint {joint.name}: at the zero pose its child body is turned "
                        "against its parent (offset frame orientations differ); only "
                        "sagittal chains aligned at zero map onto the planar model")


@dataclass(frozen=True)
class OsimSubject:
    """The subject and the offsets that map OpenSim's coordinates onto it (rad; m).

    ``hip_in_pelvis``: OpenSim pelvis-frame (X, Y) of the hip-centre midpoint;
    ``knee_tilt``: the femur frame against the thigh frame (= -thigh_offset).
    """

    subject: Subject
    model: OsimModel
    lumbar: float
    tilt_offset: float
    thigh_offset: float
    shank_offset: float
    hip_in_pelvis: np.ndarray
    knee_coordinate: tuple[str, str]
    knee_map: KneeMap
    knee_geometry: KneeGeometry

    def project_knee(self, q: Any) -> Any:
        """The project's knee angle at OpenSim knee coordinate ``q`` (rad)."""
        return -self.knee_map.theta(q) + self.thigh_offset - self.shank_offset

    def knee_coordinate_of(self, knee: Any) -> np.ndarray:
        """OpenSim's knee coordinate (rad) at the project's knee angle ``knee``."""
        return self.knee_map.coordinate(self.thigh_offset - self.shank_offset
                                        - np.asarray(knee, float))

    def dknee_dq(self, q: Any) -> Any:
        """d(project knee angle)/d(OpenSim knee coordinate) at ``q``."""
        return -self.knee_map.dtheta(q)


def _rot2(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


KNEE_GRID_REFINE = 8  # grid points per knot interval where the knee is sampled
MAX_ANKLE_ERROR = 0.005  # m: in-plane ankle position, planar knee against the model's
MAX_RESIDUAL_ROTATION = 0.35  # rad: tibia rotation left once the flexion is taken out
DEFAULT_KNEE_RANGE = (-2.0944, 2.0944)  # rad, where a knee without splines is sampled


@dataclass(frozen=True)
class KneeMap:
    """OpenSim's knee coordinate ``q`` (rad) against ``theta``, the tibia's rotation about
    the femur's Z axis (rad, OpenSim's sense: negative in flexion) projected onto the femur's
    sagittal plane: ``theta = slope q + intercept``, or a (not-a-knot) cubic spline through
    ``(q_knots, theta_knots)`` for a knee whose projected flexion is not affine.
    """

    slope: float = 1.0
    intercept: float = 0.0
    q_knots: tuple[float, ...] = ()
    theta_knots: tuple[float, ...] = ()

    @cached_property
    def _spline(self) -> Any:
        return CubicSpline(np.asarray(self.q_knots, float), np.asarray(self.theta_knots, float))

    def theta(self, q: Any) -> Any:
        """The projected flexion at coordinate ``q`` (array or scalar, rad)."""
        if not self.q_knots:
            return self.slope * q + self.intercept
        return self._spline(q)

    def dtheta(self, q: Any) -> Any:
        """d(theta)/dq at ``q``."""
        if not self.q_knots:
            return self.slope + 0.0 * np.asarray(q, float)
        return self._spline(q, 1)

    def coordinate(self, theta: Any) -> np.ndarray:
        """The coordinate ``q`` at which the projected flexion is ``theta`` (the inverse)."""
        th = np.asarray(theta, float)
        if not self.q_knots:
            return (th - self.intercept) / self.slope
        qk, tk = np.asarray(self.q_knots), np.asarray(self.theta_knots)
        order = np.argsort(tk)
        q = np.interp(th, tk[order], qk[order])
        for _ in range(6):  # Newton on the spline from the piecewise-linear inverse
            q = q - (self._spline(q) - th) / self._spline(q, 1)
        return np.asarray(q)


def _closest_z_angle(r: np.ndarray) -> float:
    """The rotation about Z nearest ``r`` (least squares over the matrix entries)."""
    return float(np.arctan2(r[1, 0] - r[0, 1], r[0, 0] + r[1, 1]))


def _knee_grid(knee: Joint, coord: str) -> np.ndarray:
    """Where the knee is sampled: the union of its spline knots, each interval refined, or
    :data:`DEFAULT_KNEE_RANGE`.
    """
    knots = {ax.function[1][0] for ax in knee.axes
             if ax.coordinate == coord and ax.function[0] == "spline"}
    if not knots:
        return np.linspace(*DEFAULT_KNEE_RANGE, 25)
    allk = np.unique(np.concatenate([np.asarray(k, float) for k in knots]))
    grid = np.unique(np.concatenate([np.linspace(a, b, KNEE_GRID_REFINE + 1)
                                     for a, b in itertools.pairwise(allk)]))
    return grid


def _component_knots(knee: Joint, coord: str, rp: np.ndarray, i: int) -> np.ndarray:
    """Knots on which femur-frame component ``i`` of the knee centre is exactly a natural
    cubic spline of an affine flexion: the knots of the one spline moving it, the grid when
    several splines with different knots do, and three knots when it is linear or fixed.
    """
    sets = {ax.function[1][0] for ax in knee.axes
            if ax.kind == "translation" and ax.coordinate == coord
            and ax.function[0] == "spline" and abs((rp @ ax.axis)[i]) > 0.0}
    if len(sets) == 1:
        return np.asarray(next(iter(sets)), float)
    return _knee_grid(knee, coord) if sets else np.array([-3.0, 0.0, 3.0])


def _affine_flexion(knee: Joint, coord: str) -> tuple[float, float] | None:
    """(slope, intercept) of theta(q) when the knee is one rotation, a LinearFunction of
    the coordinate, about an axis along the femur's Z (offset frames turned alike); else None.
    """
    if knee.kind == "PinJoint":
        n, (a, b) = np.array([0.0, 0.0, 1.0]), (1.0, 0.0)
    else:
        rots = [ax for ax in knee.axes if ax.kind == "rotation"
                and not (ax.function[0] == "constant" and ax.function[1][0] == 0.0)]
        if len(rots) != 1 or rots[0].coordinate != coord or rots[0].function[0] != "linear":
            return None
        n, (a, b) = rots[0].axis / np.linalg.norm(rots[0].axis), rots[0].function[1]
    rp, rc = _euler(knee.parent_offset[1]), _euler(knee.child_offset[1])
    z = (rp @ n)[2]
    if not (np.array_equal(rp, rc) and abs(z) > 1.0 - 1e-12):
        return None
    sign = float(np.sign(z))
    return sign * a, sign * b


@dataclass(frozen=True)
class KneeGeometry:
    """The knee mapped onto the femur's sagittal plane: the flexion map, the knee centre's
    translation ``t(q)`` from the parent offset (femur frame, X and Y) on the knots
    ``q_x``/``q_y``, and the out-of-plane parts measured over the grid (rad, m).
    """

    coordinate: str
    flexion: KneeMap
    translation: Any  # q -> femur-frame (X, Y) of the knee centre from the parent offset
    q_x: np.ndarray
    q_y: np.ndarray
    moves: bool
    residual_rotation: float
    ankle_in_plane: float
    ankle_out_of_plane: float


def _knee_geometry(knee: Joint, ankle_in_tibia: np.ndarray) -> KneeGeometry:
    """Sample the knee's child-in-parent transform over its coordinate and project it onto
    the femur's sagittal plane; refused when the projected flexion is not monotonic or the
    out-of-plane part is large (:data:`MAX_ANKLE_ERROR`, :data:`MAX_RESIDUAL_ROTATION`).
    """
    coord = knee.coordinates[0] if knee.coordinates else ""
    if knee.kind not in ("CustomJoint", "PinJoint") or not coord:
        raise OsimError(f"joint {knee.name}: a knee must be a CustomJoint or PinJoint with a "
                        "flexion coordinate")
    grid = _knee_grid(knee, coord)
    rp = _euler(knee.parent_offset[1])
    ct = knee.child_offset[0]

    def translation(q: float) -> np.ndarray:
        return (rp @ _motion(knee, {coord: q})[1])[:2]

    theta = np.empty(grid.size)
    res, err, out = np.empty(grid.size), np.empty(grid.size), np.empty(grid.size)
    for i, q in enumerate(grid):
        r, p = _child_in_parent(knee, {coord: q})
        theta[i] = _closest_z_angle(r)
        resid = _rot_z(-theta[i]) @ r
        res[i] = np.arccos(np.clip((np.trace(resid) - 1.0) / 2.0, -1.0, 1.0))
        ankle3 = p + r @ ankle_in_tibia
        centre = p + r @ ct
        planar = centre[:2] + _rot2(theta[i]) @ (ankle_in_tibia - ct)[:2]
        err[i] = float(np.hypot(*(ankle3[:2] - planar)))
        out[i] = ankle3[2]
    theta = np.unwrap(theta)
    step = np.diff(theta)
    if not (np.all(step > 0) or np.all(step < 0)):
        raise OsimError(f"joint {knee.name}: its flexion about the femur's Z axis is not "
                        f"monotonic in {coord!r} over [{grid[0]:.4g}, {grid[-1]:.4g}] rad; "
                        "the planar knee needs one flexion angle per coordinate value")
    where = f"joint {knee.name} over {coord!r} in [{grid[0]:.4g}, {grid[-1]:.4g}] rad"
    if res.max() > MAX_RESIDUAL_ROTATION:
        raise OsimError(f"{where}: the tibia turns {res.max():.3g} rad out of the femur's "
                        f"sagittal plane, more than {MAX_RESIDUAL_ROTATION} rad")
    if err.max() > MAX_ANKLE_ERROR:
        raise OsimError(f"{where}: the planar knee puts the ankle {1e3 * err.max():.3g} mm "
                        f"from the model's in the sagittal plane, more than "
                        f"{1e3 * MAX_ANKLE_ERROR:g} mm")
    affine = _affine_flexion(knee, coord)
    flexion = (KneeMap(*affine) if affine is not None
               else KneeMap(q_knots=tuple(grid), theta_knots=tuple(theta)))
    t = np.array([translation(q) for q in grid])
    moves = bool(np.max(np.abs(t - translation(0.0))) > 1e-12)
    q_x, q_y = (_component_knots(knee, coord, rp, i) if affine is not None else grid
                for i in (0, 1))
    return KneeGeometry(coord, flexion, translation, q_x, q_y, moves, float(res.max()),
                        float(err.max()), float(np.ptp(out)))


def osim_subject(model: OsimModel, lumbar: float = 0.0, height: float | None = None,
                 ) -> OsimSubject:
    """Map ``model`` (right leg; OpenSim models are symmetric) onto the project's subject,
    the torso welded at ``lumbar`` (rad, lumbar extension). ``height`` (m) only sets
    :attr:`Subject.height`; by default the hip height over :data:`HIP_HEIGHT_FRACTION`.
    """
    b = model.bodies
    hip_j, knee_j = model.joint_to("femur_r"), model.joint_to("tibia_r")
    ankle_j, sub_j, mtp_j = (model.joint_to(n) for n in ("talus_r", "calcn_r", "toes_r"))
    for j in (hip_j, knee_j, ankle_j, sub_j, mtp_j):
        _no_tilt(j)
    if hip_j.parent != "pelvis":
        raise OsimError(f"joint {hip_j.name}: the femur's parent is {hip_j.parent!r}, not pelvis")
    # HAT: every non-leg body at the zero pose, torso at the given lumbar extension.
    lumbar_coord = next((c for j in model.joints.values() for c in j.coordinates
                         if c.startswith("lumbar_ext")), "lumbar_extension")
    poses = _poses_from_pelvis(model, {lumbar_coord: lumbar})
    parts = [(b[n].mass, p + r @ b[n].com, r @ b[n].inertia @ r.T)
             for n, (r, p) in poses.items() if b[n].mass > 0]
    hat_m, hat_c3, hat_i3 = _lump(parts)
    hip = hip_j.parent_offset[0][:2]
    hat_c = hat_c3[:2] - hip
    tilt_offset = float(np.arctan2(-hat_c[0], hat_c[1]))  # turns the COM onto the z axis
    # Thigh: femur frame turned onto the hip-knee line at knee angle 0.
    geo = _knee_geometry(knee_j, ankle_j.parent_offset[0])
    knee_coord = geo.coordinate
    fem_shift = hip_j.child_offset[0][:2]  # femur origin relative to the hip centre: -shift
    knee_p = knee_j.parent_offset[0][:2] - fem_shift

    def knee_at(q: float) -> np.ndarray:
        return knee_p + geo.translation(q)

    knee0 = knee_at(0.0)
    thigh_len = float(np.hypot(*knee0))
    thigh_offset = float(np.arctan2(knee0[0], -knee0[1]))
    fem_com = _rot2(-thigh_offset) @ (b["femur_r"].com[:2] - fem_shift)
    # Shank: tibia frame (origin at the knee joint's child frame) turned onto knee-ankle.
    tib_shift = knee_j.child_offset[0][:2]
    ankle = ankle_j.parent_offset[0][:2] - tib_shift
    shank_len = float(np.hypot(*ankle))
    shank_offset = float(np.arctan2(ankle[0], -ankle[1]))
    tib_com = _rot2(-shank_offset) @ (b["tibia_r"].com[:2] - tib_shift)
    # Foot: talus + calcn + toes in the talus frame at the ankle.
    tal_shift = ankle_j.child_offset[0][:2]
    calcn = sub_j.parent_offset[0][:2] - sub_j.child_offset[0][:2] - tal_shift
    toes = calcn + mtp_j.parent_offset[0][:2] - mtp_j.child_offset[0][:2]
    foot_parts = [(b[n].mass, np.append(o + b[n].com[:2], 0.0), b[n].inertia)
                  for n, o in (("talus_r", -tal_shift), ("calcn_r", calcn), ("toes_r", toes))]
    foot_m, foot_c3, foot_i3 = _lump(foot_parts)
    foot_c = foot_c3[:2]
    sole_z = float(calcn[1])
    if not sole_z < 0 < foot_c[0] or foot_c[1] >= 0:
        raise OsimError(f"{model.name}: the foot's COM {foot_c.tolist()} or calcaneus "
                        f"{calcn.tolist()} is not ahead of and below the ankle")
    # Toe point on the line through the foot COM, so that the COM is exact.
    toe_x = float(sole_z * foot_c[0] / foot_c[1])
    foot_len = float(np.hypot(toe_x, sole_z))
    overrides = {
        "hat": {"length": 2.0 * float(np.hypot(*hat_c)), "mass": hat_m, "com": 0.5,
                "inertia": float(hat_i3[2, 2])},
        "thigh": {"length": thigh_len, "mass": b["femur_r"].mass,
                  "com": float(-fem_com[1]) / thigh_len, "com_x": float(fem_com[0]),
                  "inertia": float(b["femur_r"].inertia[2, 2])},
        "shank": {"length": shank_len, "mass": b["tibia_r"].mass,
                  "com": float(-tib_com[1]) / shank_len, "com_x": float(tib_com[0]),
                  "inertia": float(b["tibia_r"].inertia[2, 2])},
        "foot": {"length": foot_len, "mass": foot_m,
                 "com": float(np.hypot(*foot_c)) / foot_len, "inertia": float(foot_i3[2, 2])},
    }
    patella = b.get("patella_r")
    if patella is not None and patella.mass > 0:  # carried by the shank (Rajagopal)
        overrides["shank"]["mass"] += patella.mass
    total = _check_masses(model, set(poses))
    if height is None:
        height = float(np.clip((thigh_len + shank_len - sole_z) / HIP_HEIGHT_FRACTION, 0.8, 2.5))
    subject = make_subject(total, height, "winter", overrides)
    hip_sep = float(2 * abs(hip_j.parent_offset[0][2]))
    subject = replace(subject, foot=FootGeometry(heel_x=float(calcn[0]), toe_x=toe_x,
                                                 sole_z=sole_z),
                      hip_separation=hip_sep,
                      knee_path=_knee_path(geo, knee_p, knee0, thigh_offset, shank_offset))
    return OsimSubject(subject, model, lumbar, tilt_offset, thigh_offset, shank_offset,
                       hip, (knee_coord, knee_coord.replace("_r", "_l")), geo.flexion, geo)


def _knee_path(geo: KneeGeometry, knee_p: np.ndarray, knee0: np.ndarray,
               thigh_offset: float, shank_offset: float) -> KneePath | None:
    """The knee centre's offset from its position at coordinate 0 in the femur frame, as a
    function of the project's knee angle k = thigh_offset - shank_offset - theta(q); None
    for a fixed knee centre.
    """
    if not geo.moves:
        return None

    def knots(q: np.ndarray, i: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        k = thigh_offset - shank_offset - geo.flexion.theta(q)
        y = knee_p[i] + np.array([geo.translation(v)[i] for v in q]) - knee0[i]
        order = np.argsort(k)
        return tuple(k[order]), tuple(y[order])

    (ax_, x), (az, z) = knots(geo.q_x, 0), knots(geo.q_y, 1)
    return KneePath(ax_, x, az, z, tilt=-thigh_offset)


def subject_config(os_: OsimSubject, knee: str = "osim") -> dict[str, Any]:
    """The config's ``subject`` section (plain YAML types)."""
    s = os_.subject

    def r(v: float) -> float:
        return float(f"{v:.9g}")

    segs = {}
    for name, seg in s.segments.items():
        segs[name] = {"length": r(seg.length), "mass": r(seg.mass),
                      "com": r(seg.com / seg.length), "inertia": r(seg.inertia)}
        if seg.com_x:
            segs[name]["com_x"] = r(seg.com_x)
    out: dict[str, Any] = {
        "mass": r(s.total_mass), "height": r(s.height), "segments": segs,
        "foot": {"heel_x": r(s.foot.heel_x), "toe_x": r(s.foot.toe_x),
                 "sole_z": r(s.foot.sole_z)},
        "hip_separation": r(s.hip_separation),
        "knee": knee if s.knee_path is not None else "hinge",
    }
    if s.knee_path is not None:
        out["knee_path"] = {k: ([r(x) for x in v] if isinstance(v, list) else r(v))
                            for k, v in s.knee_path.to_config().items()}
    return out
