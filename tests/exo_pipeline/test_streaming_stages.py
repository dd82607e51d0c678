"""The streaming gait and sizing stages over a processed trial (the frames the live nodes get)
against the same quantities computed from the detectors and the batch sizing directly.

``replay_gait`` and ``replay_sizing`` are the product's offline-causal path, which the
offline-equals-live tests compare the live nodes with; here they are checked against an
independent composition of the shared functions: ``detect_plate_events`` (no refinement),
``kinematic_events``, ``run_phases(..., live=True)`` and ``size_actuators`` over each prefix
with the unrefined heel strikes. Tolerance 1e-9: the same arithmetic in another order (exact
up to rounding).
``gait_outputs`` (the hindsight pass over the streaming events) is checked against the
refinement applied to the batch detector's events.
"""

import copy
import types
from pathlib import Path

import numpy as np
import pytest

from exo_core.names import JOINTS
from exo_io.config import parse_config
from exo_pipeline import sizing_outputs as sr
from exo_pipeline.gait_outputs import gait_outputs, kinematic_events
from exo_pipeline.gait_step import foot_fz, replay_gait
from exo_pipeline.live_steps import replay_sizing, sizing_fields
from exo_pipeline.offline import load_trial, process_trial
from exo_sensors import gait_events as ge
from exo_sensors import gait_phase as gp
from exo_sizing.catalogue import load_actuators
from exo_sizing.selection import size_actuators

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


@pytest.mark.parametrize("history", [120.0, np.inf])  # live's default; offline's (merged)
def test_replay_sizing_is_the_batch_sizing_with_causal_strikes(trial, history):
    settings = load_actuators(sr.DEFAULT_ACTUATORS)
    thr = settings.strike_threshold
    t, tau, qd, qdd = sr.sizing_inputs(trial.res)
    events = {
        leg: np.array([e.time for e in ge.detect_plate_events(
            t, np.nan_to_num(trial.fz[leg]), leg, on=thr, off=thr / 2)
            if e.event == ge.HEEL_STRIKE])
        for leg in ge.LEGS
    }  # fmt: skip
    # The batch: size_actuators over each prefix up to a right heel strike (the second on),
    # with the strikes so far, and over every frame; no chunked reductions, no caches.
    ends = events["right"][1:]
    expect = []
    for end in ends:
        k = min(int(np.searchsorted(t, end)) + 1, t.size)
        part = {leg: e[e <= end] for leg, e in events.items()}
        expect.append((end, size_actuators(t[:k], tau[:k], qd[:k], qdd[:k], JOINTS, settings,
                                           part)))
    expect.append((None, size_actuators(t, tau, qd, qdd, JOINTS, settings, events)))
    stream = replay_sizing(trial.res, settings, history)
    assert len(stream) == len(expect) == len(ends) + 1 >= 6  # more strides than _KEEP chunks
    worst = 0.0
    for (end, res), (end_b, batch) in zip(stream, expect, strict=True):
        assert (end is None) == (end_b is None)
        if end is not None:
            assert abs(end - end_b) <= TOL
        m, o = sizing_fields(res), sizing_fields(batch)
        assert m["cycles"] == o["cycles"]
        assert list(m["motor"]) == list(o["motor"])
        for f in ("peak_torque", "rms_torque", "peak_speed", "peak_power",
                  "positive_work_per_cycle", "negative_work_per_cycle",
                  "required_continuous_torque", "required_peak_torque", "gear_ratio"):
            v, ref = np.asarray(m[f], float), np.asarray(o[f], float)
            assert np.array_equal(np.isinf(v), np.isinf(ref)), f
            fin = np.isfinite(ref)
            worst = max(worst, float(np.max(np.abs(v[fin] - ref[fin]), initial=0.0)))
    assert worst <= TOL, worst


def test_offline_sizing_is_the_stream_then_the_hindsight_pass(trial):
    """Exo process's messages: the streaming stage's per stride, then the final sizing with
    the refined heel strikes over every frame.
    """
    settings = load_actuators(sr.DEFAULT_ACTUATORS)
    out: list = []  # (stamp, message), through a BagWriter's two calls
    w = types.SimpleNamespace(
        new=lambda _msgtype: types.SimpleNamespace(),
        write=lambda _topic, _msgtype, stamp, msg: out.append((stamp, msg)),
    )
    res = copy.copy(trial.res)
    res.notes = []
    final = sr.write_result_sizing(w, res, settings)
    stream = replay_sizing(trial.res, settings, history=np.inf, final=False)
    assert len(out) == len(stream) + 1
    for (stamp, msg), (end, sz) in zip(out, stream, strict=False):
        assert stamp == end
        assert vars(msg) == sizing_fields(sz)
    assert out[-1][0] == trial.t[-1]
    assert vars(out[-1][1]) == sizing_fields(sr.sizing_from_result(trial.res, settings))
    assert final is not None
    assert "refined" in final.segmentation
    assert any("actuator sizing: " in n for n in res.notes)
