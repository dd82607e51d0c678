"""``exo export OUT_BAG --sto DIR``: OpenSim storage files of an ``exo process`` output bag.

Files (OpenSim 4.x's ``.sto``/``.mot`` layout: a title line, ``key=value`` lines, ``endheader``,
a tab-separated label line, then one row per frame):

* ``inverse_dynamics.sto``: generalized forces as OpenSim's InverseDynamicsTool names them
  (``hip_flexion_r_moment``, ``knee_angle_r_moment``, ``ankle_angle_r_moment``, ...,
  ``pelvis_tilt_moment``, ``pelvis_tx_force``, ``pelvis_ty_force``), N m and N.
* ``coordinates.mot``: joint angles in degrees (``inDegrees=yes``), pelvis translations in m.
* ``ground_reactions.mot`` with ``external_loads.xml``: each foot's ground reaction as
  OpenSim's GRF files hold it (``ground_force_v*``, ``ground_force_p*``, ``ground_torque_*``
  for the right foot, ``1_``-prefixed for the left), when the bag has
  ``/exo/ground_reaction/<foot>``.

Conventions (OpenSim ground: X forward, Y up, Z right; REP-103 ``world``: x = X, y = -Z,
z = Y). ``hip_flexion`` and ``ankle_angle`` equal the project's hip and ankle, and
``knee_angle = -knee`` (OpenSim's knee angle is negative in flexion), so the knee moment
changes sign too. ``pelvis_tx``/``pelvis_ty`` are the project's base point (the hip-centre
midpoint), not an OpenSim model's pelvis origin, and the pelvis residuals are about it.

With a model (``--model M.osim``, :mod:`exo_io.osim_subject`), the angles are the model's own
coordinates (the HAT, thigh and shank offsets undone, the knee coordinate through the model's
knee map) and its knee column is that coordinate's generalized force: the project's knee
torque times d(knee)/dq (virtual work), named after the model's knee coordinate.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any
from xml.sax.saxutils import escape

import numpy as np

from exo_core.errors import ExoError, InputError
from exo_core.names import COORDINATES, FEET
from exo_io.bagio import bag_topics, read_bag
from exo_msgs_py import topics
from exo_sensors.joint_filter import Estimate

GRF_TOPIC = topics.GROUND_REACTION
# project coordinate -> (OpenSim coordinate, sign from the project's convention to OpenSim's)
OPENSIM_COORDINATES: dict[str, tuple[str, float]] = {
    "pelvis_tilt": ("pelvis_tilt", 1.0),
    "pelvis_x": ("pelvis_tx", 1.0),
    "pelvis_z": ("pelvis_ty", 1.0),
    "hip_r": ("hip_flexion_r", 1.0),
    "knee_r": ("knee_angle_r", -1.0),
    "ankle_r": ("ankle_angle_r", 1.0),
    "hip_l": ("hip_flexion_l", 1.0),
    "knee_l": ("knee_angle_l", -1.0),
    "ankle_l": ("ankle_angle_l", 1.0),
}
ORDER = ("pelvis_tilt", "pelvis_x", "pelvis_z", "hip_r", "knee_r", "ankle_r", "hip_l",
         "knee_l", "ankle_l")  # OpenSim's column order (subject01_walk_ID.sto)
TRANSLATIONS = ("pelvis_x", "pelvis_z")
GRF_PREFIX = {"foot_r": "ground_", "foot_l": "1_ground_"}  # OpenSim's GRF column prefixes
CALCANEUS = {"foot_r": "calcn_r", "foot_l": "calcn_l"}  # OpenSim foot bodies
# REP-103 world -> OpenSim ground: X = x, Y = z, Z = -y.
WORLD_TO_OSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


class ExportError(InputError):
    """Raised for a bag that lacks what an export needs."""


def generalized_force_label(coordinate: str, model: Any = None) -> str:
    """OpenSim's ID column of a project coordinate: ``<coord>_moment`` or ``<coord>_force``."""
    name = _names(model)[coordinate]
    return f"{name}_force" if coordinate in TRANSLATIONS else f"{name}_moment"


def _names(model: Any) -> dict[str, str]:
    """Project coordinate -> OpenSim coordinate name (the model's knee coordinate if given)."""
    names = {c: n for c, (n, _) in OPENSIM_COORDINATES.items()}
    if model is not None:
        names["knee_r"], names["knee_l"] = model.knee_coordinate
    return names


def model_coordinates(q: np.ndarray, model: Any) -> np.ndarray:
    """Project coordinates (T, 9; rad, m) -> the model's OpenSim coordinates in
    :data:`COORDINATES` order (rad; the pelvis translations stay the base point).
    """
    q = np.asarray(q, float).reshape(-1, len(COORDINATES))
    out, i = q.copy(), COORDINATES.index
    out[:, i("pelvis_tilt")] = q[:, i("pelvis_tilt")] - model.tilt_offset
    for s in ("r", "l"):
        out[:, i(f"hip_{s}")] = q[:, i(f"hip_{s}")] + model.tilt_offset - model.thigh_offset
        out[:, i(f"knee_{s}")] = model.knee_coordinate_of(q[:, i(f"knee_{s}")])
        out[:, i(f"ankle_{s}")] = q[:, i(f"ankle_{s}")] + model.shank_offset
    return out


def model_forces(tau: np.ndarray, q: np.ndarray, model: Any) -> np.ndarray:
    """Project generalized forces (T, 9) -> the model's coordinates' (COORDINATES order):
    the knee's times d(project knee)/dq at the frame's knee coordinate; the others are
    unchanged by the constant offsets.
    """
    tau = np.asarray(tau, float).reshape(-1, len(COORDINATES))
    qm = model_coordinates(q, model)
    out = tau.copy()
    for s in ("r", "l"):
        k = COORDINATES.index(f"knee_{s}")
        out[:, k] = tau[:, k] * model.dknee_dq(qm[:, k])
    return out


def write_table(path: str | Path, title: str, labels: Sequence[str], data: np.ndarray,
                in_degrees: bool, comments: Sequence[str] = ()) -> Path:
    """Write an OpenSim storage file: ``data`` (rows, len(labels)), first column time.

    Rows holding a non-finite value are left out: OpenSim's legacy ``Storage`` reader (the
    one its tools and GUI plots use) reads ``NaN`` as 0 and shifts the rest of the row.
    """
    data = np.asarray(data, float)
    if data.ndim != 2 or data.shape[1] != len(labels):
        raise ExportError(f"{path}: {data.shape} data for {len(labels)} labels")
    data = data[np.all(np.isfinite(data), axis=1)]
    head = [title, "version=1", f"nRows={data.shape[0]}", f"nColumns={data.shape[1]}",
            f"inDegrees={'yes' if in_degrees else 'no'}"]
    if comments:
        head += ["", *comments, ""]
    lines = [*head, "endheader", "\t".join(labels)]
    lines += ["\t".join(f"{v:16.8f}" for v in row) for row in data]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def _columns(values: np.ndarray, scale_angles: float = 1.0, signs: bool = True) -> np.ndarray:
    """(T, 9) in COORDINATES order -> OpenSim's order and (``signs``) signs, angles times
    ``scale``.
    """
    out = []
    for c in ORDER:
        sign = OPENSIM_COORDINATES[c][1] if signs else 1.0
        scale = 1.0 if c in TRANSLATIONS else scale_angles
        out.append(sign * scale * values[:, COORDINATES.index(c)])
    return np.column_stack(out)


def write_id_sto(path: str | Path, t: np.ndarray, tau: np.ndarray, model: Any = None,
                 q: np.ndarray | None = None) -> Path:
    """Inverse-dynamics generalized forces (``tau``: (T, 9), COORDINATES order, N m / N);
    with ``model`` (an :class:`exo_io.osim_subject.OsimSubject`) the model's, which needs
    the frames' coordinates ``q``.
    """
    labels = ["time", *(generalized_force_label(c, model) for c in ORDER)]
    tau = np.asarray(tau, float).reshape(-1, len(COORDINATES))
    if model is not None:
        if q is None:
            raise ExportError(f"{path}: the model's knee moment needs the joint states")
        tau = model_forces(tau, q, model)
    data = np.column_stack([t, _columns(tau, signs=model is None)])
    return write_table(path, "Inverse Dynamics Generalized Forces", labels, data, False)


def write_coordinates_mot(path: str | Path, t: np.ndarray, q: np.ndarray,
                          model: Any = None) -> Path:
    """Joint angles in degrees and pelvis translations in m (``q``: (T, 9), rad / m); with
    ``model`` the model's coordinates (:func:`model_coordinates`).
    """
    names = _names(model)
    labels = ["time", *(names[c] for c in ORDER)]
    q = np.asarray(q, float).reshape(-1, len(COORDINATES))
    if model is not None:
        q = model_coordinates(q, model)
    data = np.column_stack([t, _columns(q, 180.0 / np.pi, signs=model is None)])
    return write_table(path, "Coordinates", labels, data, True,
                       ("Units are S.I. units (second, meters, Newtons, ...)",
                        "Angles are in degrees."))


def opensim_grf(wrench: np.ndarray, floor: float = 0.0) -> tuple[np.ndarray, ...]:
    """A foot's load as OpenSim's GRF columns hold it.

    ``wrench``: (T, 6) force and moment about the world origin, world axes (the
    ``/exo/ground_reaction`` convention). Returns force, centre of pressure on the floor
    plane z = ``floor`` and free moment (vertical only), each (T, 3) in OpenSim ground axes.
    Frames with no vertical force (swing) get zeros.
    """
    w = np.asarray(wrench, float).reshape(-1, 6)
    f, m = w[:, :3], w[:, 3:]
    loaded = f[:, 2] > 0.0
    fz = np.where(loaded, f[:, 2], 1.0)
    px = np.where(loaded, (floor * f[:, 0] - m[:, 1]) / fz, 0.0)
    py = np.where(loaded, (m[:, 0] + floor * f[:, 1]) / fz, 0.0)
    p = np.column_stack([px, py, np.where(loaded, floor, 0.0)])
    free = np.zeros_like(f)
    free[:, 2] = np.where(loaded, m[:, 2] - (p[:, 0] * f[:, 1] - p[:, 1] * f[:, 0]), 0.0)
    f = np.where(loaded[:, None], f, 0.0)
    return tuple(x @ WORLD_TO_OSIM.T for x in (f, p, free))


def write_grf_mot(path: str | Path, t: np.ndarray, wrenches: Mapping[str, np.ndarray],
                  floor: float = 0.0) -> Path:
    """The feet's ground reactions (``wrenches``: foot -> (T, 6) world-origin wrench)."""
    labels, cols = ["time"], [np.asarray(t, float)]
    parts = {foot: opensim_grf(w, floor) for foot, w in wrenches.items()}
    for kind, i in (("force_v", 0), ("force_p", 1)):
        for foot in FEET:
            if foot in parts:
                labels += [f"{GRF_PREFIX[foot]}{kind}{a}" for a in "xyz"]
                cols += list(parts[foot][i].T)
    for foot in FEET:
        if foot in parts:
            labels += [f"{GRF_PREFIX[foot]}torque_{a}" for a in "xyz"]
            cols += list(parts[foot][2].T)
    return write_table(path, Path(path).name, labels, np.column_stack(cols), True)


def write_external_loads(path: str | Path, grf_file: str, feet: Sequence[str] = FEET) -> Path:
    """OpenSim ExternalLoads XML applying each foot's GRF columns to its calcaneus."""
    forces = "".join(
        f'\n\t\t\t<ExternalForce name="{"right" if foot == "foot_r" else "left"}">'
        f"\n\t\t\t\t<applied_to_body>{CALCANEUS[foot]}</applied_to_body>"
        "\n\t\t\t\t<force_expressed_in_body>ground</force_expressed_in_body>"
        "\n\t\t\t\t<point_expressed_in_body>ground</point_expressed_in_body>"
        f"\n\t\t\t\t<force_identifier>{GRF_PREFIX[foot]}force_v</force_identifier>"
        f"\n\t\t\t\t<point_identifier>{GRF_PREFIX[foot]}force_p</point_identifier>"
        f"\n\t\t\t\t<torque_identifier>{GRF_PREFIX[foot]}torque_</torque_identifier>"
        "\n\t\t\t</ExternalForce>"
        for foot in feet
    )
    text = (
        '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
        '\t<ExternalLoads name="exo_ground_reactions">\n\t\t<objects>'
        f"{forces}\n\t\t</objects>\n\t\t<groups />\n"
        f"\t\t<datafile>{escape(grf_file)}</datafile>\n\t</ExternalLoads>\n</OpenSimDocument>\n"
    )
    p = Path(path)
    p.write_text(text, encoding="utf-8")
    return p


@dataclass
class OutputSeries:
    """The arrays of an ``exo process`` output bag an export needs (COORDINATES order)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    grf_t: np.ndarray | None = None
    grf: dict[str, np.ndarray] = field(default_factory=dict)  # foot -> (T, 6)


def _by_name(msg: object, attr: str) -> np.ndarray:
    names = list(msg.name)  # type: ignore[attr-defined]
    values = np.asarray(getattr(msg, attr), float)
    return np.array([values[names.index(c)] if c in names else np.nan for c in COORDINATES])


def read_output_series(bag: str | Path) -> OutputSeries:
    """Joint states, torques and foot loads of an output bag; ExportError when it has none."""
    tops = bag_topics(bag)
    if topics.JOINT_TORQUES not in tops:
        raise ExportError(f"{bag}: no {topics.JOINT_TORQUES} (is it an `exo process` output "
                          "bag?)")
    torques = {round(m.stamp, 9): _by_name(m.msg, "effort")
               for m in read_bag(bag, [topics.JOINT_TORQUES])}
    states: dict[float, tuple[np.ndarray, ...]] = {}
    if topics.JOINT_STATE_ESTIMATE in tops:
        for m in read_bag(bag, [topics.JOINT_STATE_ESTIMATE]):
            states[round(m.stamp, 9)] = tuple(_by_name(m.msg, a)
                                              for a in ("position", "velocity", "acceleration"))
    else:
        for m in read_bag(bag, [topics.JOINT_TORQUES]):
            nan = np.full(len(COORDINATES), np.nan)
            states[round(m.stamp, 9)] = (_by_name(m.msg, "position"),
                                         _by_name(m.msg, "velocity"), nan)
    t = np.array(sorted(torques))
    nan3 = (np.full(len(COORDINATES), np.nan),) * 3
    q, qd, qdd = (np.array([states.get(x, nan3)[i] for x in t]).reshape(-1, len(COORDINATES))
                  for i in range(3))
    tau = np.array([torques[x] for x in t]).reshape(-1, len(COORDINATES))
    out = OutputSeries(t, q, qd, qdd, tau)
    grf: dict[str, dict[float, np.ndarray]] = {}
    for foot in FEET:
        topic = GRF_TOPIC.format(foot=foot)
        if topic in tops:
            grf[foot] = {}
            for m in read_bag(bag, [topic]):
                w = m.msg.wrench
                grf[foot][round(m.stamp, 9)] = np.array(
                    [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z])
    if grf:
        gt = np.array(sorted(set().union(*(set(v) for v in grf.values()))))
        out.grf_t = gt
        out.grf = {f: np.array([v.get(x, np.zeros(6)) for x in gt]) for f, v in grf.items()}
    return out


def export_sto(bag: str | Path, directory: str | Path,
               model: Any = None) -> tuple[list[Path], list[str]]:
    """Write the OpenSim files of an output bag into ``directory``; (paths, notes).
    ``model``: an :class:`exo_io.osim_subject.OsimSubject` for the model's coordinates.
    """
    s = read_output_series(bag)
    d = Path(directory)
    paths = [write_id_sto(d / "inverse_dynamics.sto", s.t, s.tau, model, s.q),
             write_coordinates_mot(d / "coordinates.mot", s.t, s.q, model)]
    notes = []
    if s.grf and s.grf_t is not None:
        paths.append(write_grf_mot(d / "ground_reactions.mot", s.grf_t, s.grf))
        paths.append(write_external_loads(d / "external_loads.xml", "ground_reactions.mot",
                                          [f for f in FEET if f in s.grf]))
    else:
        notes.append(f"no {GRF_TOPIC.format(foot='<foot>')} in the bag: no ground_reactions.mot")
    for name, values in (("inverse_dynamics.sto", s.tau), ("coordinates.mot", s.q)):
        n_bad = int(np.sum(~np.all(np.isfinite(values), axis=1)))
        if n_bad:
            notes.append(f"{n_bad} of {s.t.size} frames left out of {name}: a value is not "
                         "finite (e.g. no torque while the filter settles); OpenSim's "
                         "Storage reader cannot read NaN")
    return paths, notes


def export_csv(bag: str | Path, directory: str | Path) -> list[Path]:
    """The CSV files ``exo process --csv`` writes, from an output bag."""
    from exo_pipeline.offline import write_csv

    s = read_output_series(bag)
    nan = np.full(len(COORDINATES), np.nan)
    ests = [Estimate(float(s.t[k]), s.q[k], s.qd[k], s.qdd[k], nan, nan, nan)
            for k in range(s.t.size)]
    return write_csv(directory, SimpleNamespace(estimates=ests, tau=s.tau))  # type: ignore[arg-type]


def cmd_export(args: argparse.Namespace) -> int:
    """``exo export``: OpenSim and/or CSV files of an output bag."""
    if not args.sto and not args.csv:
        raise ExportError("nothing to export: give --sto DIR and/or --csv DIR")
    written: list[Path] = []
    model = None
    if getattr(args, "model", None):
        import math

        from exo_io.osim_subject import osim_subject, read_osim

        try:
            model = osim_subject(read_osim(args.model), math.radians(args.lumbar))
        except ExoError as exc:
            raise ExportError(f"--model: {exc}") from None
    if args.sto:
        paths, notes = export_sto(args.bag, args.sto, model)
        written += paths
        for n in notes:
            print(f"note: {n}")
    if args.csv:
        written += export_csv(args.bag, args.csv)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
