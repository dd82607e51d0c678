"""The streaming gait and sizing stages over a processed trial (the frames the live nodes get)
against the same quantities computed from the detectors and the batch sizing directly.

``replay_gait`` and ``replay_sizing`` are the product's offline-causal path, which the
offline-equals-live tests compare the live nodes with; here they are checked against an
independent composition of the shared functions: ``detect_plate_events`` (no refinement),
``kinematic_events``, ``run_phases(..., live=True)`` and ``write_sizing`` fed the unrefined
heel strikes. Tolerance 1e-9: the same arithmetic in another order (exact up to rounding).
``gait_outputs`` (the hindsight pass over the streaming events) is checked against the
refinement applied to the batch detector's events.
"""

import copy
import types
from pathlib import Path

import numpy as np
import pytest

from exo_io.config import parse_config
from exo_pipeline import sizing_outputs as sr
from exo_pipeline.gait_outputs import gait_outputs, kinematic_events
from exo_pipeline.gait_step import foot_fz, replay_gait
from exo_pipeline.live_steps import replay_sizing, sizing_fields
from exo_pipeline.offline import load_trial, process_trial
from exo_sensors import gait_events as ge
from exo_sensors import gait_phase as gp
from exo_sizing.catalogue import load_actuators

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "walk_5kmh"
TOL = 1e-9


@pytest.fixture(scope="module")
def trial():
    from exo_ros import params  # reads YAML only (no rclpy)

    raw = copy.deepcopy(params.read_yaml(ROOT / "config" / "demo.yaml"))
    raw["kinematics"]["filter"] = "kalman"
    cfg = parse_config(raw)
    res = process_trial(load_trial(BAG, cfg), cfg)
    t = np.array([e.t for e in res.estimates])
    fz = {leg: np.array([foot_fz(ld, leg) for ld in res.loads]) for leg in ge.LEGS}
    return types.SimpleNamespace(cfg=cfg, res=res, t=t, fz=fz, biped=cfg.biped())


def _plate(trial, **kw):
    return [e for leg in ge.LEGS for e in ge.detect_plate_events(trial.t, trial.fz[leg], leg, **kw)]


def test_replay_gait_is_the_detectors_causal_composition(trial):
    frames = replay_gait(trial.res, trial.biped, use_plates=True)
    assert len(frames) == trial.t.size
    q = np.array([e.q for e in trial.res.estimates])
    plate = _plate(trial)
    causal = sorted(plate + kinematic_events(trial.biped, trial.t, q), key=lambda e: e.detected)
    assert [e for f in frames for e in f.events] == causal
    phases = gp.run_phases(plate, trial.t, live=True)
    for k, f in enumerate(frames):
        for leg in ge.LEGS:
            a, b = f.phases[leg], phases[leg][k]
            assert (a.phase, a.sub_phase) == (b.phase, b.sub_phase)
            for field in ("cycle_fraction", "stride_time"):
                x, y = getattr(a, field), getattr(b, field)
                assert (np.isnan(x) and np.isnan(y)) or abs(x - y) <= TOL, (k, leg, field)


def test_hindsight_pass_refines_the_streaming_events(trial):
    hind = gait_outputs(trial.res, trial.biped)
    plate = []
    for leg in ge.LEGS:
        f = trial.fz[leg]
        plate += ge.refine_plate_events(trial.t, f, ge.detect_plate_events(trial.t, f, leg))
    q = np.array([e.q for e in trial.res.estimates])
    expect = sorted(plate + kinematic_events(trial.biped, trial.t, q), key=lambda e: e.detected)
    assert hind.events == expect
    assert hind.phase_source == ge.SOURCE_FORCEPLATE
    assert hind.activity == "walking"


def test_replay_sizing_is_the_batch_sizing_with_causal_strikes(trial):
    settings = load_actuators(sr.DEFAULT_ACTUATORS)
    thr = settings.strike_threshold
    t, tau, qd, qdd = sr.sizing_inputs(trial.res)
    events = {
        leg: np.array([e.time for e in ge.detect_plate_events(
            t, np.nan_to_num(trial.fz[leg]), leg, on=thr, off=thr / 2)
            if e.event == ge.HEEL_STRIKE])
        for leg in ge.LEGS
    }  # fmt: skip

    out: list = []  # (stamp, message) of write_sizing, through a BagWriter's two calls
    w = types.SimpleNamespace(
        new=lambda _msgtype: types.SimpleNamespace(),
        write=lambda _topic, _msgtype, stamp, msg: out.append((stamp, msg)),
        out=out,
    )
    sr.write_sizing(w, t, tau, qd, qdd, settings, events)
    stream = replay_sizing(trial.res, settings)
    # one sizing per completed right stride (the batch folds the last into its final
    # message), then the final one over every frame
    assert len(stream) == len(w.out) + 1
    pairs = [*zip(stream[: len(w.out) - 1], w.out[:-1], strict=True), (stream[-1], w.out[-1])]
    worst = 0.0
    for (end, res), (stamp, o) in pairs:
        if end is not None:
            assert abs(end - stamp) <= TOL
        m = sizing_fields(res)
        assert m["cycles"] == o.cycles
        assert list(m["motor"]) == list(o.motor)
        for f in ("peak_torque", "rms_torque", "peak_speed", "peak_power",
                  "positive_work_per_cycle", "negative_work_per_cycle",
                  "required_continuous_torque", "required_peak_torque", "gear_ratio"):
            v, ref = np.asarray(m[f], float), np.asarray(getattr(o, f), float)
            assert np.array_equal(np.isinf(v), np.isinf(ref)), f
            fin = np.isfinite(ref)
            worst = max(worst, float(np.max(np.abs(v[fin] - ref[fin]), initial=0.0)))
    assert worst <= TOL, worst
