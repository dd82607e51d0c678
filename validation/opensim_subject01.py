"""OpenSim files (.mot/.sto, GRF, .osim) read into the project's model, and the comparison of
the project's inverse dynamics with OpenSim's on the example walking trial ``subject01``:
an external, published reference for the torques on real data.

Data: OpenSim's Gait10dof18musc example (opensim-org/opensim-models, CC BY 3.0; data by
J. Higginson and C. John, University of Delaware, John et al. 2012, CMBBE; OpenSim: Delp et al.
2007, Seth et al. 2018), shipped in ``validation/opensim_subject01_walk/`` (its ``SOURCE.md``:
provenance, licence, checksums). OpenSim's axes become REP-103 ``world`` (x = X, y = -Z,
z = Y) and its segments are mapped onto the planar model by constant frame offsets, exact for
the rigid HAT; what remains different is OpenSim's translating knee, which
``compare_subject01(knee="moving")`` emulates. The mapping and the results:
``docs/accuracy.md`` (Validation against OpenSim).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from exo_core import names
from exo_core.names import COORDINATES, FEET
from exo_dynamics import ground_reaction as gr
from exo_dynamics.anthropometry import FootGeometry, PlanarBody, Subject, Trunk, make_subject
from exo_dynamics.contact import Plate
from exo_dynamics.inverse_dynamics import InverseDynamics, rnea_with_loads
from exo_dynamics.model import FOOT_FRAMES, Biped, build_biped
from exo_dynamics.urdf import subject_urdf
from exo_io.opensim_tables import OpenSimError, Table, read_table
from exo_io.sto_export import OPENSIM_COORDINATES
from exo_pipeline import wearable_torques
from exo_sensors.joint_filter import butterworth_states

# Path of the trial relative to the repository root (shipped with the repository).
DATA_SUBDIR = Path("validation") / "opensim_subject01_walk"
BODY_MASS = 72.6  # kg (SOURCE.md)
BODY_HEIGHT = 1.803  # m
# OpenSim ground -> REP-103 world: x = X, y = -Z, z = Y.
OSIM_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
GRF_PREFIX = {"foot_r": "ground_", "foot_l": "1_ground_"}  # subject01_walk_grf.xml
PLATE_OF_FOOT = {"foot_r": "opensim_r", "foot_l": "opensim_l"}
# project joint -> (OpenSim ID column, sign to the project's convention), from the export's map
JOINT_COLUMNS = {j: (f"{OPENSIM_COORDINATES[j][0]}_moment", OPENSIM_COORDINATES[j][1])
                 for j in names.JOINTS}
RIGHT_STANCE = (0.618, 1.410)  # s, SOURCE.md gait events (vertical force > 20 N)
WINDOW = (0.5, 2.0)  # s, comparison window clear of the filter edges


@dataclass(frozen=True)
class OpenSimGrf:
    """One foot's ground reaction in OpenSim ground axes: force on the body (N), centre of
    pressure (m) and free torque (N m), each (T, 3).
    """

    time: np.ndarray
    force: np.ndarray
    point: np.ndarray
    torque: np.ndarray


def read_grf(path: str | Path) -> dict[str, OpenSimGrf]:
    """Read the GRF .mot; ``ground_*`` columns are the right foot, ``1_ground_*`` the left."""
    table = read_table(path)
    out = {}
    for foot, pre in GRF_PREFIX.items():
        cols = {k: np.column_stack([table[f"{pre}{k}{a}"] for a in "xyz"])
                for k in ("force_v", "force_p", "torque_")}
        out[foot] = OpenSimGrf(table.time, cols["force_v"], cols["force_p"], cols["torque_"])
    return out


# --------------------------------------------------------------------------- .osim


@dataclass(frozen=True)
class OsimBody:
    """Mass (kg), COM (m, body frame) and inertia (xx yy zz xy xz yz, kg m^2, about COM)."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class OsimModel:
    """The parts of ``subject01.osim`` the planar mapping needs (right side; the model is
    symmetric). Offsets are in the parent body's frame (m).
    """

    bodies: dict[str, OsimBody]
    hip_in_pelvis: np.ndarray
    back_in_pelvis: np.ndarray
    ankle_in_tibia: np.ndarray
    calcn_in_talus: np.ndarray
    toes_in_calcn: np.ndarray
    knee_x: CubicSpline  # femur-frame X of the tibia origin versus knee_angle (rad), scaled
    knee_y: CubicSpline  # femur-frame Y of the tibia origin versus knee_angle (rad), scaled

    def knee_position(self, knee_angle: np.ndarray | float) -> np.ndarray:
        """Tibia origin in the femur frame (X, Y) at OpenSim ``knee_angle`` (rad)."""
        return np.stack([self.knee_x(knee_angle), self.knee_y(knee_angle)], axis=-1)


def _vec(text: str | None) -> np.ndarray:
    return np.array([float(x) for x in (text or "").split()], dtype=float)


def _offset(root: ET.Element, joint: str, frame_parent: str) -> np.ndarray:
    for j in root.iter():
        if j.get("name") == joint and j.tag.endswith("Joint"):
            for f in j.iter("PhysicalOffsetFrame"):
                if (f.findtext("socket_parent") or "").strip() == f"/bodyset/{frame_parent}":
                    return _vec(f.findtext("translation"))
    raise OpenSimError(f"osim: no offset frame of joint {joint!r} on body {frame_parent!r}")


def _knee_spline(root: ET.Element, axis_name: str) -> CubicSpline:
    for j in root.iter("CustomJoint"):
        if j.get("name") != "knee_r":
            continue
        for ax in j.iter("TransformAxis"):
            if ax.get("name") != axis_name:
                continue
            scale = float(ax.findtext("MultiplierFunction/scale") or 1.0)
            spl = ax.find(".//SimmSpline")
            if spl is None:
                break
            x, y = _vec(spl.findtext("x")), _vec(spl.findtext("y"))
            return CubicSpline(x, scale * y, bc_type="natural")
    raise OpenSimError(f"osim: knee_r has no SimmSpline on {axis_name}")


def read_osim(path: str | Path) -> OsimModel:
    """Parse body parameters and joint offsets of the planar ``subject01.osim``."""
    root = ET.parse(path).getroot()
    bodies = {}
    for b in root.iter("Body"):
        name = b.get("name", "")
        if b.findtext("mass") is None:
            continue
        bodies[name] = OsimBody(float(b.findtext("mass") or 0.0), _vec(b.findtext("mass_center")),
                                _vec(b.findtext("inertia")))
    need = ("pelvis", "torso", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r")
    missing = [n for n in need if n not in bodies]
    if missing:
        raise OpenSimError(f"osim: missing bodies {missing}")
    return OsimModel(
        bodies=bodies,
        hip_in_pelvis=_offset(root, "hip_r", "pelvis"),
        back_in_pelvis=_offset(root, "back", "pelvis"),
        ankle_in_tibia=_offset(root, "ankle_r", "tibia_r"),
        calcn_in_talus=_offset(root, "subtalar_r", "talus_r"),
        toes_in_calcn=_offset(root, "mtp_r", "calcn_r"),
        knee_x=_knee_spline(root, "translation1"),
        knee_y=_knee_spline(root, "translation2"),
    )


def _rot2(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def _lump(parts: list[tuple[float, np.ndarray, float]]) -> tuple[float, np.ndarray, float]:
    """Combine (mass, COM (X, Y), Izz about own COM) in one plane: parallel-axis theorem."""
    mass = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / mass
    izz = sum(i + m * float(np.sum((c - com) ** 2)) for m, c, i in parts)
    return mass, com, izz


@dataclass(frozen=True)
class PlanarMapping:
    """The project's subject built from the .osim, and what maps OpenSim's coordinates onto it.

    ``hat_com`` and ``foot_com`` are (X, Y) in OpenSim's pelvis / talus frame relative to the
    hip midpoint / ankle; ``tilt_offset`` (rad) is added to pelvis_tilt and taken off the hips;
    ``thigh_offset`` (rad) turns the thigh frame from the femur frame onto the hip-knee line
    (knee centre at knee_angle = 0): it is added to the hips and the knees.
    """

    subject: Subject
    osim: OsimModel
    lumbar: float
    tilt_offset: float
    thigh_offset: float
    hat_com: np.ndarray
    foot_com: np.ndarray


def planar_mapping(osim: OsimModel, lumbar: float = 0.0, trunk: bool = False) -> PlanarMapping:
    """Build the project's :class:`Subject` from the OpenSim model, torso welded at ``lumbar``
    (rad, lumbar_extension). ``trunk``: pelvis and torso on a lumbar joint instead, the
    project's ``lumbar`` coordinate being lumbar_extension - ``lumbar`` (at zero the two
    bodies are the welded HAT exactly).
    """
    b = osim.bodies
    hip = osim.hip_in_pelvis[:2]  # the hip midpoint has the hips' X and Y, and Z = 0
    torso_com = osim.back_in_pelvis[:2] + _rot2(lumbar) @ b["torso"].com[:2]
    hat_m, hat_c, hat_i = _lump([
        (b["pelvis"].mass, b["pelvis"].com[:2] - hip, b["pelvis"].inertia[2]),
        (b["torso"].mass, torso_com - hip, b["torso"].inertia[2]),
    ])
    hat_r = float(np.hypot(*hat_c))
    tilt_offset = float(np.arctan2(-hat_c[0], hat_c[1]))  # turns the COM onto the z axis

    knee0 = osim.knee_position(0.0)
    thigh_len = float(np.hypot(*knee0))
    thigh_offset = float(np.arctan2(knee0[0], -knee0[1]))  # knee ahead of the femur Y axis > 0
    femur = b["femur_r"]
    shank_len = float(-osim.ankle_in_tibia[1])
    tibia = b["tibia_r"]

    calcn = osim.calcn_in_talus[:2]
    toes = calcn + osim.toes_in_calcn[:2]
    foot_m, foot_c, foot_i = _lump([
        (b["talus_r"].mass, b["talus_r"].com[:2], b["talus_r"].inertia[2]),
        (b["calcn_r"].mass, calcn + b["calcn_r"].com[:2], b["calcn_r"].inertia[2]),
        (b["toes_r"].mass, toes + b["toes_r"].com[:2], b["toes_r"].inertia[2]),
    ])
    # Project foot: COM at com * (toe_x, sole_z). Heel and sole at the calcaneus origin, the
    # toe point on the line through the COM so that the COM is exact.
    sole_z = float(calcn[1])
    toe_x = float(sole_z * foot_c[0] / foot_c[1])
    foot_len = float(np.hypot(toe_x, sole_z))
    overrides = {
        "hat": {"length": 2.0 * hat_r, "mass": hat_m, "com": 0.5, "inertia": hat_i},
        "thigh": {"length": thigh_len, "mass": femur.mass,
                  "com": float(-femur.com[1]) / thigh_len, "inertia": float(femur.inertia[2])},
        "shank": {"length": shank_len, "mass": tibia.mass,
                  "com": float(-tibia.com[1]) / shank_len, "inertia": float(tibia.inertia[2])},
        "foot": {"length": foot_len, "mass": foot_m,
                 "com": float(np.hypot(*foot_c)) / foot_len, "inertia": foot_i},
    }
    subject = make_subject(BODY_MASS, BODY_HEIGHT, "winter", overrides)
    subject = replace(subject, foot=FootGeometry(heel_x=float(calcn[0]), toe_x=toe_x,
                                                 sole_z=sole_z),
                      hip_separation=float(2 * abs(osim.hip_in_pelvis[2])))
    if trunk:
        to_project = _rot2(-tilt_offset)  # OpenSim pelvis frame -> the project's
        torso_c = to_project @ _rot2(lumbar) @ b["torso"].com[:2]
        pelvis_c = to_project @ (b["pelvis"].com[:2] - hip)
        subject = replace(subject, trunk=Trunk(
            PlanarBody(b["pelvis"].mass, (float(pelvis_c[0]), float(pelvis_c[1])),
                       float(b["pelvis"].inertia[2])),
            PlanarBody(b["torso"].mass, (float(torso_c[0]), float(torso_c[1])),
                       float(b["torso"].inertia[2])),
            tuple(float(x) for x in to_project @ (osim.back_in_pelvis[:2] - hip)),
        ))
    return PlanarMapping(subject, osim, lumbar, tilt_offset, thigh_offset, hat_c, foot_c)


# --------------------------------------------------------------------------- coordinates, GRF


def ik_coordinates(ik: Table, mapping: PlanarMapping) -> np.ndarray:
    """OpenSim IK coordinates -> the project's (T, 9) in :data:`COORDINATES` order (m, rad);
    (T, 10) with the ``lumbar`` coordinate last when the mapping has a trunk.
    """
    deg = np.pi / 180.0 if ik.in_degrees else 1.0
    tilt = ik["pelvis_tilt"] * deg
    hip = mapping.osim.hip_in_pelvis[:2]
    c, s = np.cos(tilt), np.sin(tilt)
    q = {
        # hip-centre midpoint in ground: pelvis origin + R(tilt) (hip X, hip Y)
        "pelvis_x": ik["pelvis_tx"] + c * hip[0] - s * hip[1],
        "pelvis_z": ik["pelvis_ty"] + s * hip[0] + c * hip[1],
        "pelvis_tilt": tilt + mapping.tilt_offset,
    }
    for side in ("r", "l"):
        q[f"hip_{side}"] = (ik[f"hip_flexion_{side}"] * deg - mapping.tilt_offset
                            + mapping.thigh_offset)
        q[f"knee_{side}"] = -ik[f"knee_angle_{side}"] * deg + mapping.thigh_offset
        q[f"ankle_{side}"] = ik[f"ankle_angle_{side}"] * deg
    names = list(COORDINATES)
    if mapping.subject.trunk is not None:
        q["lumbar"] = ik["lumbar_extension"] * deg - mapping.lumbar
        names.append("lumbar")
    return np.column_stack([q[name] for name in names])


def virtual_plates(threshold: float = 1e-6) -> dict[str, Plate]:
    """Two world-aligned plates at the world origin, one fixed to each foot.

    The threshold is tiny: OpenSim applies every non-zero load.
    """
    return {plate: Plate(plate, np.zeros(3), np.eye(3), 0.0, foot, threshold)
            for foot, plate in PLATE_OF_FOOT.items()}


def plate_wrenches(
    grf: dict[str, OpenSimGrf], t: np.ndarray,
) -> list[dict[str, tuple[np.ndarray, np.ndarray]]]:
    """GRF interpolated (linearly) to times ``t``, as each virtual plate's (force on the body,
    moment about the world origin) in REP-103 axes, one dict per time.
    """
    per_plate = {}
    for foot, load in grf.items():
        def at(x: np.ndarray, tt: np.ndarray = load.time) -> np.ndarray:
            return np.column_stack([np.interp(t, tt, x[:, k]) for k in range(3)])
        f, p, tq = at(load.force), at(load.point), at(load.torque)
        m = np.cross(p, f) + tq
        per_plate[PLATE_OF_FOOT[foot]] = (f @ OSIM_TO_WORLD.T, m @ OSIM_TO_WORLD.T)
    return [{name: (fm[0][i], fm[1][i]) for name, fm in per_plate.items()}
            for i in range(len(t))]


# --------------------------------------------------------------------------- comparison


def data_dir(repo_root: str | Path | None = None) -> Path:
    """The trial folder shipped with the repository: ``<repo>/validation/opensim_subject01_walk``
    (``repo_root`` defaults to this checkout).
    """
    root = Path(repo_root) if repo_root is not None else Path(__file__).resolve().parents[1]
    return (root / DATA_SUBDIR).resolve()


@dataclass(frozen=True)
class TrialResult:
    """Our inverse dynamics on the trial: times, coordinates, torques and the knee's
    transmitted force (world x, z; N) for the translation diagnostic.
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    knee_force: dict[str, np.ndarray]


def _trial_inputs(
    folder: Path, cutoff_hz: float, lumbar: float | None, order: int, thigh_offset: bool = True,
    trunk: bool = False,
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray], list, PlanarMapping]:
    ik = read_table(folder / "subject01_walk_IK.mot")
    osim = read_osim(folder / "subject01.osim")
    deg = np.pi / 180.0 if ik.in_degrees else 1.0
    if lumbar is None:
        lumbar = float(np.mean(ik["lumbar_extension"]) * deg)
    mapping = planar_mapping(osim, lumbar, trunk)
    if not thigh_offset:
        mapping = replace(mapping, thigh_offset=0.0)
    t = ik.time
    states = butterworth_states(t, ik_coordinates(ik, mapping), cutoff_hz, order)
    wrenches = plate_wrenches(read_grf(folder / "subject01_walk_grf.mot"), t)
    return t, states, wrenches, mapping


def run_trial(
    folder: Path, cutoff_hz: float = 6.0, lumbar: float | None = None, order: int = 4,
) -> tuple[TrialResult, PlanarMapping]:
    """Filter the IK coordinates, apply the GRF and run the project's inverse dynamics.

    ``lumbar``: welded lumbar angle (rad); None = the trial's mean lumbar_extension.
    """
    t, (q, qd, qdd), wrenches, mapping = _trial_inputs(folder, cutoff_hz, lumbar, order)
    biped = build_biped(mapping.subject)
    inv = InverseDynamics(biped, virtual_plates())
    tau = np.empty_like(q)
    knee_force = {s: np.empty((len(t), 2)) for s in ("r", "l")}
    for i in range(len(t)):
        tau[i] = inv.step(q[i], qd[i], qdd[i], wrenches[i]).tau
        for s in ("r", "l"):
            knee_force[s][i] = _knee_transmitted_force(biped, s)
    return TrialResult(t, q, tau, knee_force), mapping


def _moving_knee_biped(subject: Subject) -> tuple[Biped, dict[str, tuple[int, int]]]:
    """The project's URDF with OpenSim's knee: prismatic x then z in the thigh (= femur) frame
    before the knee rotation. Returns the model and, per side, the v indices of x and z.
    """
    root = ET.fromstring(subject_urdf(subject))
    for side in ("r", "l"):
        knee = next(j for j in root.iter("joint") if j.get("name") == f"knee_{side}")
        parent, origin = knee.find("parent"), knee.find("origin")
        if parent is None or origin is None:
            raise OpenSimError(f"generated URDF: knee_{side} has no parent or origin")
        for axis, (link_from, link_to) in {"x": (f"thigh_{side}", f"knee_x_{side}"),
                                           "z": (f"knee_x_{side}", f"knee_z_{side}")}.items():
            ET.SubElement(root, "link", name=link_to)
            j = ET.SubElement(root, "joint", name=f"knee_t{axis}_{side}", type="prismatic")
            ET.SubElement(j, "parent", link=link_from)
            ET.SubElement(j, "child", link=link_to)
            ET.SubElement(j, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(j, "axis", xyz="1 0 0" if axis == "x" else "0 0 1")
            ET.SubElement(j, "limit", lower="-1", upper="1", effort="1e4", velocity="1e3")
        parent.set("link", f"knee_z_{side}")
        origin.set("xyz", "0 0 0")
    urdf = ET.tostring(root, encoding="unicode")
    model = pin.buildModelFromXML(urdf)
    idx = {c: model.joints[model.getJointId(c)].idx_v for c in COORDINATES}
    trans = {s: (model.joints[model.getJointId(f"knee_tx_{s}")].idx_v,
                 model.joints[model.getJointId(f"knee_tz_{s}")].idx_v) for s in ("r", "l")}
    frames = {f"{f}_{s}": model.getFrameId(f"{f}_{s}") for s in ("r", "l") for f in FOOT_FRAMES}
    feet = {foot: model.getJointId(f"ankle_{foot[-1]}") for foot in FEET}
    return Biped(model, model.createData(), urdf, idx, feet, frames), trans


def run_trial_moving_knee(
    folder: Path, cutoff_hz: float = 6.0, lumbar: float | None = None, order: int = 4,
) -> np.ndarray:
    """Diagnostic: the same inverse dynamics with OpenSim's moving knee (the tibia origin
    follows the .osim splines of knee_angle, prescribed as two extra prismatic joints).

    Returns generalized forces (T, 9) in :data:`COORDINATES` order; the knee's is OpenSim's
    (rotation plus the translations' virtual work), in the project's sign.
    """
    t, (q, qd, qdd), wrenches, mapping = _trial_inputs(folder, cutoff_hz, lumbar, order,
                                                       thigh_offset=False)
    biped, trans = _moving_knee_biped(mapping.subject)
    inv = InverseDynamics(biped, virtual_plates())
    names = list(COORDINATES)
    splines = (mapping.osim.knee_x, mapping.osim.knee_y)
    out = np.empty_like(q)
    nv = biped.model.nv
    for i in range(len(t)):
        qp, vp, ap = (np.zeros(nv) for _ in range(3))
        qp[biped.order], vp[biped.order], ap[biped.order] = q[i], qd[i], qdd[i]
        jac = {}
        for side, dofs in trans.items():
            k = names.index(f"knee_{side}")
            ka, kad, kadd = -q[i, k], -qd[i, k], -qdd[i, k]  # OpenSim knee_angle
            jac[side] = []
            for dof, spl in zip(dofs, splines, strict=True):
                d1, d2 = float(spl(ka, 1)), float(spl(ka, 2))
                qp[dof], vp[dof], ap[dof] = float(spl(ka)), d1 * kad, d2 * kad**2 + d1 * kadd
                jac[side].append(-d1)  # d(translation)/d(project knee)
        loads = inv.loads(qp, wrenches[i])
        tau = rnea_with_loads(biped, qp, vp, ap, {f: ld.wrench for f, ld in loads.items()})
        out[i] = tau[biped.order]
        for side, dofs in trans.items():
            k = names.index(f"knee_{side}")
            out[i, k] += sum(tau[d] * j for d, j in zip(dofs, jac[side], strict=True))
    return out


def _knee_transmitted_force(biped: Biped, side: str) -> np.ndarray:
    """World (x, z) force the thigh exerts on the shank after the last RNEA call."""
    jid = biped.model.getJointId(f"knee_{side}")
    f = biped.data.oMi[jid].rotation @ biped.data.f[jid].linear
    return np.array([f[0], f[2]])


def knee_translation_term(result: TrialResult, mapping: PlanarMapping, side: str) -> np.ndarray:
    """First-order estimate of what OpenSim's moving knee adds to the knee generalized force
    (project sign): transmitted force . d(tibia origin)/d(knee), the virtual work of the
    Yamaguchi-Zajac translation, with our model's knee force.
    """
    names = list(COORDINATES)
    knee_angle = mapping.thigh_offset - result.q[:, names.index(f"knee_{side}")]
    femur = (result.q[:, names.index("pelvis_tilt")] + result.q[:, names.index(f"hip_{side}")]
             - mapping.thigh_offset)
    # d(position)/d(knee_angle) in the femur frame (X, Y); knee_angle = -knee.
    h = 1e-5
    pos = mapping.osim.knee_position
    dpos = -(pos(knee_angle + h) - pos(knee_angle - h)) / (2 * h)  # per project knee radian
    # Femur frame (X fwd, Y up) to world (x, z): rotation by the femur angle about +Z.
    c, s = np.cos(femur), np.sin(femur)
    dx = c * dpos[:, 0] - s * dpos[:, 1]
    dz = s * dpos[:, 0] + c * dpos[:, 1]
    f = result.knee_force[side]
    return f[:, 0] * dx + f[:, 1] * dz


def _stance_peaks(t: np.ndarray, hip: np.ndarray, knee_osim: np.ndarray) -> dict[str, float]:
    """Right-stance peaks in OpenSim signs (knee: positive = extensor)."""
    m = (t >= RIGHT_STANCE[0]) & (t <= RIGHT_STANCE[1])
    return {"hip_extensor": float(hip[m].min()), "hip_flexor": float(hip[m].max()),
            "knee_extensor": float(knee_osim[m].max()), "knee_flexor": float(knee_osim[m].min())}


def compare_subject01(
    cutoff_hz: float = 6.0, folder: str | Path | None = None, window: tuple[float, float] = WINDOW,
    lumbar: float | None = None, order: int = 6, knee: str = "fixed",
) -> dict[str, Any]:
    """Compare the project's joint torques with OpenSim's ``subject01_walk_ID.sto``.

    Returns ``{"rms": {joint: N m}, "rms_per_kg": {joint: N m/kg}, "corr": {joint: r},
    "max_abs": {joint: N m}, "peaks": {name: (ours, opensim)}, "t", "ours", "opensim",
    "residual", "tilt_offset", "lumbar"}`` on ``window`` (s). Knees are flexion-positive
    (the project's sign) everywhere but in ``peaks``, which use OpenSim's signs as SOURCE.md
    does. ``knee``: ``"fixed"`` (the project's model), or the diagnostics ``"first-order"``
    (adds the moving knee's virtual work with our knee force to our knee torques) and
    ``"moving"`` (OpenSim's moving knee emulated in the model, :func:`run_trial_moving_knee`).
    """
    if knee not in ("fixed", "first-order", "moving"):
        raise ValueError(f"knee must be 'fixed', 'first-order' or 'moving', not {knee!r}")
    folder = Path(folder) if folder is not None else data_dir()
    if not folder.is_dir():
        raise OpenSimError(f"no trial folder {folder}")
    result, mapping = run_trial(folder, cutoff_hz, lumbar, order)
    ref = read_table(folder / "subject01_walk_ID.sto")
    t = result.t
    names = list(COORDINATES)
    ours, theirs = {}, {}
    moving = run_trial_moving_knee(folder, cutoff_hz, lumbar, order) if knee == "moving" else None
    for joint, (col, sign) in JOINT_COLUMNS.items():
        ours[joint] = (result.tau if moving is None else moving)[:, names.index(joint)].copy()
        if knee == "first-order" and joint.startswith("knee"):
            ours[joint] += knee_translation_term(result, mapping, joint[-1])
        theirs[joint] = sign * np.interp(t, ref.time, ref[col])
    w = (t >= window[0]) & (t <= window[1])
    rms = {j: float(np.sqrt(np.mean((ours[j][w] - theirs[j][w]) ** 2))) for j in ours}
    mine = _stance_peaks(t, ours["hip_r"], -ours["knee_r"])
    ref_peaks = _stance_peaks(t, theirs["hip_r"], -theirs["knee_r"])
    return {
        "rms": rms,
        "rms_per_kg": {j: v / BODY_MASS for j, v in rms.items()},
        "corr": {j: float(np.corrcoef(ours[j][w], theirs[j][w])[0, 1]) for j in ours},
        "max_abs": {j: float(np.max(np.abs(ours[j][w] - theirs[j][w]))) for j in ours},
        "peaks": {k: (mine[k], ref_peaks[k]) for k in mine},
        "t": t, "ours": ours, "opensim": theirs, "window": window,
        "residual": result.tau[:, :3], "tilt_offset": mapping.tilt_offset,
        "lumbar": mapping.lumbar,
    }


# --------------------------------------------------------------------------- estimated GRF

CONTACT_THRESHOLD = 20.0  # N: plate contact (SOURCE.md's gait events)
PHASES = ("all", "single", "double")
CONTACT_SOURCES = ("plates", "kinematics")
TOTALS = ("estimated", "measured", "lumbar")
DS_TAUS = (0.0, 0.25, 0.5, 0.75, 1.0)
GRAVITY = names.GRAVITY


def plate_intervals(
    grf: dict[str, OpenSimGrf], threshold: float = CONTACT_THRESHOLD,
) -> list[gr.ContactInterval]:
    """Stance intervals from the plates: vertical force above ``threshold`` (N)."""
    events = []
    for foot, load in grf.items():
        on = load.force[:, 1] > threshold
        events += [(foot, "heel_strike" if on[k] else "toe_off", float(load.time[k]))
                   for k in np.flatnonzero(np.diff(on.astype(int))) + 1]
    return gr.intervals_from_events(events)


def double_support_share(
    grf: dict[str, OpenSimGrf], taus: tuple[float, ...] = DS_TAUS,
    threshold: float = CONTACT_THRESHOLD,
) -> dict[str, np.ndarray]:
    """The trailing foot's measured vertical force through each complete double support.

    ``tau = (t - t_hs) / (t_to - t_hs)`` (leading heel strike to trailing toe off, plate
    events). Returns ``force`` (n_ds, len(taus)): F_trail(t) / F_total(t_hs), Ren's STA
    quantity; ``share``: F_trail(t) / F_total(t); and the model curves ``ren`` (exp(-(2
    tau)^3)) and ``smoothstep`` (1 - 3 tau^2 + 2 tau^3), with ``tau``.
    """
    tt = grf["foot_r"].time
    fz = {f: load.force[:, 1] for f, load in grf.items()}
    total = fz["foot_r"] + fz["foot_l"]
    iv = plate_intervals(grf, threshold)
    force, share = [], []
    for lead in iv:
        trail = [c for c in iv if c.foot != lead.foot and c.contains(lead.start)
                 and np.isfinite(c.end) and c.end <= tt[-1]]
        if not np.isfinite(lead.start) or not trail:
            continue
        ts = lead.start + np.asarray(taus) * (trail[0].end - lead.start)
        f_trail = np.interp(ts, tt, fz[trail[0].foot])
        force.append(f_trail / np.interp(lead.start, tt, total))
        share.append(f_trail / np.interp(ts, tt, total))
    x = np.asarray(taus, float)
    return {"tau": x, "force": np.array(force), "share": np.array(share),
            "ren": gr.sta_vertical(x), "smoothstep": 1.0 - 3.0 * x**2 + 2.0 * x**3}


def _lumbar_wrench(folder: Path, mapping: PlanarMapping, cutoff_hz: float, order: int,
                   ) -> np.ndarray:
    """Diagnostic: what the torso's motion about the lumbar joint adds to the welded-HAT
    model's planar ground wrench (Fx, Fz, My at the world origin; (T, 3) at the IK times),
    with ``lumbar_extension`` filtered as the other coordinates.
    """
    ik = read_table(folder / "subject01_walk_IK.mot")
    deg = np.pi / 180.0 if ik.in_degrees else 1.0
    raw = np.column_stack([ik["pelvis_tx"], ik["pelvis_ty"], ik["pelvis_tilt"] * deg,
                           ik["lumbar_extension"] * deg])
    z, zd, zdd = butterworth_states(ik.time, raw, cutoff_hz, order)
    torso = mapping.osim.bodies["torso"]

    def rotated(th: np.ndarray, thd: np.ndarray, thdd: np.ndarray, v: np.ndarray):
        """R(th) v and its second time derivative, (T, 2) each."""
        c, s = np.cos(th), np.sin(th)
        rv = np.column_stack([c * v[0] - s * v[1], s * v[0] + c * v[1]])
        perp = np.column_stack([-rv[:, 1], rv[:, 0]])
        return rv, thdd[:, None] * perp - thd[:, None] ** 2 * rv

    def wrench(lum: np.ndarray, lumd: np.ndarray, lumdd: np.ndarray) -> np.ndarray:
        pb, ab = rotated(z[:, 2], zd[:, 2], zdd[:, 2], mapping.osim.back_in_pelvis[:2])
        phidd = zdd[:, 2] + lumdd
        pc, ac = rotated(z[:, 2] + lum, zd[:, 2] + lumd, phidd, torso.com[:2])
        p, a = z[:, :2] + pb + pc, zdd[:, :2] + ab + ac
        f = torso.mass * (a + np.array([0.0, GRAVITY]))  # ground force on the torso (X, Y)
        m_z = p[:, 0] * f[:, 1] - p[:, 1] * f[:, 0] + torso.inertia[2] * phidd
        return np.column_stack([f[:, 0], f[:, 1], -m_z])  # world y = -OpenSim Z

    zero = np.zeros(len(ik.time))
    return wrench(z[:, 3], zd[:, 3], zdd[:, 3]) - wrench(zero + mapping.lumbar, zero, zero)


def _split_torques(
    biped: Biped, t: np.ndarray, states: tuple[np.ndarray, np.ndarray, np.ndarray],
    wrench: np.ndarray, intervals: list[gr.ContactInterval], rule: str,
) -> tuple[np.ndarray, list[dict[str, gr.FootLoad]]]:
    """Torques (T, 9) and foot loads with a given total ground wrench (T, 3) split by
    :mod:`exo_dynamics.ground_reaction`'s contact plan (no uncertainty).
    """
    q, qd, qdd = states
    kins = [gr.frame_kinematics(biped, biped.to_pin(x)) for x in q]
    plan = gr.plan_support(t, wrench, kins, intervals, rule=rule)
    loads = [gr.split(w, s, k) for w, s, k in zip(wrench, plan, kins, strict=True)]
    tau = np.array([biped.from_pin(rnea_with_loads(
        biped, biped.to_pin(q[i]), biped.to_pin(qd[i]), biped.to_pin(qdd[i]),
        {f: ld.wrench for f, ld in loads[i].items()})) for i in range(len(t))])
    return tau, loads


@dataclass(frozen=True)
class EstimatedGrfComparison:
    """Kinematics-only ground reaction on subject01 against the plates and OpenSim's ID.

    RMSEs per phase (:data:`PHASES`, phases from the plates, Fz > 20 N): ``grf[(foot, "Fx" |
    "Fz" | "COPx", phase)]`` in N over the frames where the plate or the estimate loads the
    foot (COP x in m, over the plate stance);
    ``moment[(joint, phase)]`` against OpenSim, ``moment_plates[...]`` against the project's
    plate-based torques, N m. ``t``: the frames compared.
    """

    contact: str
    rule: str
    total: str
    t: np.ndarray
    intervals: tuple[gr.ContactInterval, ...]
    grf: dict[tuple[str, str, str], float]
    moment: dict[tuple[str, str], float]
    moment_plates: dict[tuple[str, str], float]
    body_mass: float
    excluded: np.ndarray  # window frames dropped: a floor load the plates miss

    @property
    def body_weight(self) -> float:
        """N."""
        return self.body_mass * GRAVITY

    def hip_knee(self, phase: str = "all") -> float:
        """RMS over hips and knees of the RMSE against OpenSim, N m/kg."""
        joints = ("hip_r", "knee_r", "hip_l", "knee_l")
        return float(np.sqrt(np.mean([self.moment[j, phase] ** 2 for j in joints]))
                     / self.body_mass)


def compare_subject01_estimated_grf(
    contact: str = "plates", rule: str = "ren", total: str = "estimated",
    folder: str | Path | None = None, window: tuple[float, float] = WINDOW,
    cutoff_hz: float = 6.0, order: int = 6, trunk: bool = False,
) -> EstimatedGrfComparison:
    """Ground reaction from the kinematics alone (:func:`exo_dynamics.ground_reaction.estimate`)
    on subject01 with the plate-based comparison's kinematics, against the measured GRF,
    OpenSim's moments and the project's plate-based moments.

    ``contact``: stance intervals from the ``"plates"`` (Fz > 20 N) or the foot
    ``"kinematics"`` (:func:`exo_pipeline.wearable_torques.contact_events`); ``rule``: the
    double-support split. ``total``: the ground wrench split: ``"estimated"`` (base rows),
    or the diagnostics ``"measured"`` (the plates' total: split error only) and ``"lumbar"``
    (base rows plus the torso's lumbar motion, :func:`_lumbar_wrench`). Frames: ``window``,
    less those where the plates' total vertical force misses that of the base rows by over a
    quarter of body weight (a foot loaded off the plates). ``trunk``: the model with a lumbar
    joint, driven by the IK's ``lumbar_extension`` (filtered as the other coordinates).
    """
    if contact not in CONTACT_SOURCES or total not in TOTALS:
        raise ValueError(f"contact in {CONTACT_SOURCES}, total in {TOTALS}")
    if trunk and total == "lumbar":
        raise ValueError("total='lumbar' adds the torso's motion to a welded trunk: not with trunk")
    folder = Path(folder) if folder is not None else data_dir()
    t, states, wrenches, mapping = _trial_inputs(folder, cutoff_hz, None, order, trunk=trunk)
    biped = build_biped(mapping.subject)
    grf = read_grf(folder / "subject01_walk_grf.mot")
    if contact == "plates":
        iv = plate_intervals(grf)
    else:
        iv = wearable_torques.intervals(wearable_torques.contact_events(biped, t, states[0]))
    est = gr.estimate(biped, t, *states, iv, rule=rule)
    meas = {f: (np.array([w[PLATE_OF_FOOT[f]][0] for w in wrenches]),
                np.interp(t, grf[f].time, grf[f].point[:, 0])) for f in FEET}
    meas_total = np.column_stack([sum(meas[f][0][:, 0] for f in FEET),
                                  sum(meas[f][0][:, 2] for f in FEET),
                                  sum(np.array([w[PLATE_OF_FOOT[f]][1][1] for w in wrenches])
                                      for f in FEET)])
    tau, loads = est.tau, est.loads
    if total != "estimated":
        w = meas_total if total == "measured" else est.wrench + _lumbar_wrench(
            folder, mapping, cutoff_hz, order)
        tau, loads = _split_torques(biped, t, states, w, iv, rule)
    on = {f: meas[f][0][:, 2] > CONTACT_THRESHOLD for f in FEET}
    in_window = (t >= window[0]) & (t <= window[1])
    covered = np.abs(est.wrench[:, 1] - meas_total[:, 1]) < 0.25 * BODY_MASS * GRAVITY
    use = in_window & covered
    double = on["foot_r"] & on["foot_l"]
    masks = {"all": use, "single": use & (on["foot_r"] ^ on["foot_l"]), "double": use & double}

    def rmse(a: np.ndarray, b: np.ndarray, m: np.ndarray) -> float:
        return float(np.sqrt(np.mean((a[m] - b[m]) ** 2))) if m.any() else float("nan")

    out: dict[tuple[str, str, str], float] = {}
    for f in FEET:
        force = np.array([ld[f].force if f in ld else np.zeros(3) for ld in loads])
        cop = np.array([ld[f].cop[0] if f in ld else np.nan for ld in loads])
        loaded = on[f] | (force[:, 2] > CONTACT_THRESHOLD)
        for ph, m in masks.items():
            out[f, "Fx", ph] = rmse(force[:, 0], meas[f][0][:, 0], m & loaded)
            out[f, "Fz", ph] = rmse(force[:, 2], meas[f][0][:, 2], m & loaded)
            out[f, "COPx", ph] = rmse(cop, meas[f][1], m & on[f] & np.isfinite(cop))
    ref = read_table(folder / "subject01_walk_ID.sto")
    plate_tau = run_trial(folder, cutoff_hz, None, order)[0].tau
    names = list(COORDINATES)
    moment, moment_plates = {}, {}
    for joint, (col, sign) in JOINT_COLUMNS.items():
        k = names.index(joint)
        theirs = sign * np.interp(t, ref.time, ref[col])
        for ph, m in masks.items():
            moment[joint, ph] = rmse(tau[:, k], theirs, m)
            moment_plates[joint, ph] = rmse(tau[:, k], plate_tau[:, k], m)
    mass = sum(b.mass for b in mapping.osim.bodies.values())
    return EstimatedGrfComparison(contact, rule, total, t[use], tuple(iv), out, moment,
                                  moment_plates, mass, t[in_window & ~covered])
