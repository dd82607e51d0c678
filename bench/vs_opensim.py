"""``exo process`` against OpenSim's InverseDynamicsTool on the same long trial, and the
stages of ``exo process`` on a long synthetic bag (issue 21).

Usage::

    .venv/bin/python bench/vs_opensim.py [--tiles 100] [--runs 3] [--opensim-python PY]
    .venv/bin/python bench/vs_opensim.py --stages BAG [--config CFG]   # per-stage times
    .venv/bin/python bench/vs_opensim.py --synth-minutes 10             # exo synth, then stages

The trial is OpenSim's example walk (``validation/opensim_subject01_walk``: IK at
60 Hz, two force plates at 600 Hz) tiled ``--tiles`` times in time. OpenSim gets the tiled
``.mot`` files with the example's set-up (6 Hz low-pass on the coordinates); ``exo process``
gets the same coordinates (mapped onto the planar model, :mod:`validation.opensim_subject01`) and
plate wrenches as a contract bag, with a Butterworth 6 Hz config. Each is timed as a whole
process, alternating, ``--runs`` times; the median ratio is printed. OpenSim runs in the
interpreter ``--opensim-python`` (one with ``pip install opensim``; default this one) and is
skipped, with a message, when it cannot import ``opensim``.

``--stages`` times one in-process run per stage (read, estimate + inverse dynamics, gait,
outputs, sizing, gait topics) and prints the peak RSS of a separate ``exo process`` run.
"""

from __future__ import annotations

import argparse
import itertools
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "validation" / "opensim_subject01_walk"  # shipped (CC BY 3.0, see SOURCE.md)
EXO = str(Path(sys.executable).with_name("exo"))


def _mot_rows(path: Path) -> tuple[list[str], str, np.ndarray]:
    """(header lines before ``endheader``, label line, data) of a .mot/.sto file."""
    lines = path.read_text(encoding="utf-8").splitlines()
    end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    body = [ln for ln in lines[end + 1:] if ln.strip()]
    return lines[:end], body[0], np.array([[float(x) for x in ln.split()] for ln in body[1:]])


def _tile(data: np.ndarray, tiles: int) -> np.ndarray:
    """Rows repeated ``tiles`` times, each copy shifted by the trial's period in time."""
    t = data[:, 0]
    period = t[-1] - t[0] + (t[1] - t[0])
    out = np.concatenate([data] * tiles)
    out[:, 0] = np.concatenate([t + k * period for k in range(tiles)])
    return out


def _write_mot(path: Path, header: list[str], labels: str, data: np.ndarray) -> None:
    head = [f"nRows={len(data)}" if h.lower().startswith("nrows") else h for h in header]
    rows = "\n".join("\t".join(f"{v:.8f}" for v in row) for row in data)
    path.write_text("\n".join([*head, "endheader", labels, rows]) + "\n", encoding="utf-8")


def build_trial(folder: Path, tiles: int, out: Path) -> dict[str, Any]:
    """Tiled OpenSim files, the contract bag and its config in ``out``."""
    from exo_io.bagio import open_writer, set_floats, stamp_fields
    from exo_msgs_py import topics
    from validation import opensim_subject01 as osm

    out.mkdir(parents=True, exist_ok=True)
    ik_h, ik_l, ik = _mot_rows(folder / "subject01_walk_IK.mot")
    grf_h, grf_l, grf = _mot_rows(folder / "subject01_walk_grf.mot")
    ik, grf = _tile(ik, tiles), _tile(grf, tiles)
    _write_mot(out / "ik.mot", ik_h, ik_l, ik)
    _write_mot(out / "grf.mot", grf_h, grf_l, grf)
    loads = (folder / "subject01_walk_grf.xml").read_text(encoding="utf-8")
    loads = loads.replace("subject01_walk_grf.mot", str(out / "grf.mot"))
    (out / "grf.xml").write_text(loads, encoding="utf-8")
    setup = (folder / "walk_Setup_ID.xml").read_text(encoding="utf-8")
    for old, new in (("subject01_walk_IK.mot", str(out / "ik.mot")),
                     ("subject01_walk_grf.xml", str(out / "grf.xml")),
                     ("subject01.osim", str(folder / "subject01.osim")),
                     ("<results_directory>results", f"<results_directory>{out / 'results'}"),
                     (" 0 2.5", f" {ik[0, 0]} {ik[-1, 0]}")):
        setup = setup.replace(old, new)
    (out / "setup_id.xml").write_text(setup, encoding="utf-8")

    ik_t = osm.read_table(out / "ik.mot")
    mapping = osm.planar_mapping(osm.read_osim(folder / "subject01.osim"),
                                 float(np.mean(ik_t["lumbar_extension"])) * np.pi / 180)
    q = osm.ik_coordinates(ik_t, mapping)
    foot_loads = osm.read_grf(out / "grf.mot")
    t_grf = next(iter(foot_loads.values())).time
    per_plate = {}
    for foot, load in foot_loads.items():
        f, m = load.force, np.cross(load.point, load.force) + load.torque
        per_plate[osm.PLATE_OF_FOOT[foot]] = np.hstack([f @ osm.OSIM_TO_WORLD.T,
                                                        m @ osm.OSIM_TO_WORLD.T])
    from exo_core.names import COORDINATES

    bag = out / "trial_bag"
    shutil.rmtree(bag, ignore_errors=True)
    with open_writer(bag) as w:
        js = w.new("sensor_msgs/msg/JointState")
        js.name = list(COORDINATES)
        set_floats(js, position=np.zeros(9), velocity=np.zeros(0), effort=np.zeros(0))
        ns, stamp = stamp_fields(ik_t.time)
        for k, raw in enumerate(w.encoder("sensor_msgs/msg/JointState", js).encode(
                ns.size, **stamp, position=q)):
            w.write_raw(topics.JOINT_STATES_MEASURED, "sensor_msgs/msg/JointState",
                        int(ns[k]), raw)
        ns, stamp = stamp_fields(t_grf)
        for plate, wr in per_plate.items():
            tmpl = w.new("geometry_msgs/msg/WrenchStamped")
            tmpl.header.frame_id = plate
            fields = {f"wrench.{v}.{a}": wr[:, 3 * i + j]
                      for i, v in enumerate(("force", "torque")) for j, a in enumerate("xyz")}
            raws = w.encoder("geometry_msgs/msg/WrenchStamped", tmpl).encode(
                ns.size, **stamp, **fields)
            for k, raw in enumerate(raws):
                w.write_raw(topics.forceplate_wrench(plate), "geometry_msgs/msg/WrenchStamped",
                            int(ns[k]), raw)
    s = mapping.subject
    plates = "\n".join(
        f"  {plate}:\n    position: [0.0, 0.0, 0.0]\n    foot: {foot}\n    threshold: 1.0e-6"
        for foot, plate in osm.PLATE_OF_FOOT.items()
    )
    cfg = out / "trial.yaml"
    cfg.write_text(f"subject:\n  mass: {s.mass}\n  height: {s.height}\nforceplates:\n{plates}\n"
                   "kinematics:\n  filter: butterworth\n  cutoff_hz: 6.0\n", encoding="utf-8")
    return {"bag": bag, "config": cfg, "setup": out / "setup_id.xml", "frames": ik.shape[0],
            "plate_messages": 2 * t_grf.size}


GNU_TIME = "/usr/bin/time"


def _timed(cmd: list[str]) -> tuple[float, float, float]:
    """Wall seconds, peak RSS (MB) and CPU seconds (user + system) of one child process.

    A child's peak RSS counts the memory of the process it was forked from (its copy before
    ``exec``): the child is started through GNU ``time`` (a small process) so that its peak
    is its own; without ``/usr/bin/time`` the bench's own size leaks into the figure.
    """
    with tempfile.NamedTemporaryFile("r") as rep:
        wrap = [GNU_TIME, "-f", "%M %U %S", "-o", rep.name] if Path(GNU_TIME).exists() else []
        start = time.perf_counter()
        child = subprocess.Popen([*wrap, *cmd], stdout=subprocess.DEVNULL)
        _, status, usage = os.wait4(child.pid, 0)
        took = time.perf_counter() - start
        code = os.waitstatus_to_exitcode(status)
        if code:
            raise subprocess.CalledProcessError(code, cmd)
        if wrap:
            kb, user, system = rep.read().split()[-3:]
            return took, float(kb) / 1024, float(user) + float(system)
    return took, usage.ru_maxrss / 1024, usage.ru_utime + usage.ru_stime


def _peak_mb() -> float:
    """This process's peak RSS so far (MB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _opensim_cmd(python: str, setup: Path) -> list[str] | None:
    probe = subprocess.run([python, "-c", "import opensim"], check=False, capture_output=True)
    if probe.returncode:
        return None
    return [python, "-c", f"import opensim; opensim.InverseDynamicsTool({str(setup)!r}).run()"]


def versus(args: argparse.Namespace) -> None:
    """OpenSim and ``exo process``, alternating, and the median ratio."""
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = args.keep or Path(tmp_dir)
        trial = build_trial(args.data, args.tiles, tmp)
        print(f"tiled trial: {args.tiles} x subject01 walk, {trial['frames']} frames at 60 Hz, "
              f"{trial['plate_messages']} plate messages")
        osim = _opensim_cmd(args.opensim_python, trial["setup"])
        if osim is None:
            print(f"OpenSim: skipped ({args.opensim_python} cannot import opensim; "
                  "`pip install opensim` in some Python 3.12 and pass --opensim-python)")
        exo_runs: list[tuple[float, float, float]] = []
        osim_runs: list[tuple[float, float, float]] = []
        for run in range(args.runs):
            if osim is not None:
                osim_runs.append(_timed(osim))
            out = tmp / f"out_{run}"
            exo_runs.append(_timed([EXO, "process", str(trial["bag"]), "--config",
                                    str(trial["config"]), "--out", str(out), "--quiet"]))
            shutil.rmtree(out)
        _report("exo process", exo_runs, trial["frames"])
        if osim_runs:
            _report("OpenSim ID ", osim_runs, trial["frames"])
            for k, what in ((0, "wall"), (2, "CPU")):
                ratio = (statistics.median(r[k] for r in osim_runs)
                         / statistics.median(r[k] for r in exo_runs))
                print(f"median ratio OpenSim / exo, {what} time: {ratio:.1f}x")


def _report(name: str, runs: list[tuple[float, float, float]], frames: int) -> None:
    wall = statistics.median(r[0] for r in runs)
    print(f"{name}: wall {', '.join(f'{r[0]:.2f}' for r in runs)} s (median {wall:.2f} s, "
          f"{frames / wall:.0f} frames/s); CPU {', '.join(f'{r[2]:.2f}' for r in runs)} s; "
          f"peak RSS {max(r[1] for r in runs):.0f} MB")


def stages(bag: Path, config: Path) -> None:
    """Per-stage seconds of one in-process run, and a whole ``exo process`` run's peak RSS."""
    from exo_io.bagio import open_writer
    from exo_io.config import load_config
    from exo_pipeline import wearable_torques
    from exo_pipeline.gait_outputs import gait_outputs, write_gait
    from exo_pipeline.offline import load_trial, process_trial, write_outputs
    from exo_pipeline.sizing_outputs import write_result_sizing

    cfg = load_config(config)
    marks = [("start", time.perf_counter(), _peak_mb())]

    def mark(name: str) -> None:
        marks.append((name, time.perf_counter(), _peak_mb()))

    trial = load_trial(bag, cfg)
    mark("read the bag")
    res = process_trial(trial, cfg)
    mark("filter + inverse dynamics")
    res.gait = gait_outputs(res, cfg.biped())
    mark("gait events and phase")
    with tempfile.TemporaryDirectory() as tmp:
        with open_writer(Path(tmp) / "out") as w:
            write_outputs(w, res)
            wearable_torques.write_uncertainty(w, res)
            mark("write joint states, estimates, torques")
            write_result_sizing(w, res)
            mark("actuator sizing (+ write)")
            write_gait(w, res.gait)
            mark("write gait topics")
        mark("close the bag")
        messages = sum(trial.stats.received.values()) + sum(trial.ignored_topics.values())
        print(f"{bag.name}: {res.frames} frames, {messages} input messages")
        for (_, a, _), (name, b, peak) in itertools.pairwise(marks):
            print(f"  {name:<40}{b - a:8.2f} s   peak RSS so far {peak:6.0f} MB")
        print(f"  {'total in process':<40}{marks[-1][1] - marks[0][1]:8.2f} s")
        took, peak, _ = _timed([EXO, "process", str(bag), "--config", str(config), "--out",
                             str(Path(tmp) / "whole"), "--quiet"])
        print(f"  whole `exo process`: {took:.2f} s, peak RSS {peak:.0f} MB")


def main() -> None:
    """Parse the options and run."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DATA, help="the subject01 walk folder")
    ap.add_argument("--tiles", type=int, default=100)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--keep", type=Path, help="build the tiled trial here and keep it")
    ap.add_argument("--opensim-python", default=os.environ.get("OPENSIM_PYTHON", sys.executable))
    ap.add_argument("--stages", type=Path, help="time the stages of exo process on this bag")
    ap.add_argument("--config", type=Path, default=ROOT / "config" / "demo.yaml")
    ap.add_argument("--synth-minutes", type=float, help="write exo synth --duration and time it")
    args = ap.parse_args()
    if args.synth_minutes:
        with tempfile.TemporaryDirectory() as tmp:
            bag = Path(tmp) / f"walk_{args.synth_minutes:g}min"
            subprocess.run([EXO, "synth", "--duration", str(60 * args.synth_minutes), "--out",
                            str(bag)], check=True, stdout=subprocess.DEVNULL)
            stages(bag, args.config)
        return
    if args.stages:
        stages(args.stages, args.config)
        return
    versus(args)


if __name__ == "__main__":
    main()
