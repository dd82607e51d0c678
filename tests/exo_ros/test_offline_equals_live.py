"""A bag replayed through the live nodes in one process gives what ``exo process`` gives.

* Joint states, estimates and torques: the causal Kalman filter (``kinematics.filter:
  kalman``), frame by frame, to 1e-9.
* Gait events and phase: equal (exactly, 1e-9 on fractions) to the product's offline causal
  path, ``gait_step.replay_gait`` (the streaming stage over ``exo process``'s frames; that it
  is the detectors' causal composition is ``tests/exo_pipeline/test_streaming_stages.py``).
  Against the hindsight output of ``exo process`` (``gait_outputs``) each difference is
  measured and bounded below.
* Actuator sizing: equal to ``live_steps.replay_sizing`` (every per-stride message, and the
  final one when the frames stop); that equals ``size_actuators`` over each prefix with the
  unrefined heel strikes (``test_streaming_stages.py``), and ``exo process`` writes the same
  per-stride messages before its hindsight final one.

Both compositions of ``exo run`` are replayed: frames handed to the gait and sizing nodes
in-process (``--frames in_process``) and over their topic subscriptions (``--frames
topics``), with the same results.
"""

import types

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from exo_io.config import parse_config  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_pipeline import sizing_outputs as sr  # noqa: E402
from exo_pipeline.gait_outputs import gait_outputs  # noqa: E402
from exo_pipeline.gait_step import foot_fz, replay_gait  # noqa: E402
from exo_pipeline.live_steps import replay_sizing, sizing_fields  # noqa: E402
from exo_pipeline.offline import load_trial, process_trial  # noqa: E402
from exo_ros.base import stamp_seconds  # noqa: E402
from exo_ros.play import Player, read_raw  # noqa: E402
from exo_ros.pytest_plugin import exo_outputs  # noqa: E402
from exo_ros.suite import Suite  # noqa: E402
from exo_sensors import gait_events as ge  # noqa: E402
from exo_sensors import gait_phase as gp  # noqa: E402
from exo_sensors.gait_events import SOURCE_FORCEPLATE  # noqa: E402
from exo_sizing.catalogue import load_actuators  # noqa: E402

from .conftest import by_name, collect  # noqa: E402

TOL = 1e-9
OUTPUTS = {t: m for t, m in exo_outputs().items() if t != topics.DIAGNOSTICS}
SIZING_FLOATS = (
    "peak_torque", "rms_torque", "peak_speed", "peak_power", "positive_work_per_cycle",
    "negative_work_per_cycle", "required_continuous_torque", "required_peak_torque",
    "required_motor_speed", "gear_ratio", "torque_margin", "speed_margin",
)  # fmt: skip


@pytest.fixture(scope="module", params=["in_process", "topics"])
def replay(request):
    """Replay the demo bag through the whole suite once (lock step); collect every output."""
    from rclpy.context import Context

    from .conftest import BAG, demo_raw, lockstep, spin_until, wait_matched

    raw = demo_raw()
    cfg = parse_config(raw)
    offline = process_trial(load_trial(BAG, cfg), cfg)
    ctx = Context()
    rclpy.init(context=ctx)
    suite = Suite(raw, ctx, "events", frames=request.param)
    joint, dyn, gait, sizing = suite.nodes
    sizing.idle = 0.5  # the final sizing once the frames stop
    driver = rclpy.create_node("exo_test_driver", context=ctx)
    suite.executor.add_node(driver)
    got = collect(driver, OUTPUTS)
    try:
        consumers = {topics.JOINT_STATES_MEASURED: joint}
        consumers.update({topics.forceplate_wrench(p): dyn for p in cfg.plates})
        messages = [m for m in read_raw(BAG) if m.topic in consumers]
        player = Player(driver)
        pubs = [player.publisher(m.topic, m.msgtype) for m in messages[:50]]
        outs = [joint.pub_estimate, dyn.pub, gait.pub_phase, gait.pub_events, sizing.pub]
        assert wait_matched(suite.executor, [*set(pubs), *outs])
        lockstep(suite.executor, player, messages, consumers)
        n = offline.frames
        assert spin_until(suite.executor, lambda: len(got[topics.GAIT_PHASE]) >= n, 20.0)
        assert spin_until(  # the final sizing comes after idle_publish
            suite.executor,
            lambda: sizing.published > 0 and sizing._idle_done and not sizing._conn.poll(),
            10.0,
        )
        spin_until(suite.executor, lambda: False, 0.3)
    finally:
        suite.close()
        driver.destroy_node()
        rclpy.shutdown(context=ctx)
    return types.SimpleNamespace(
        cfg=cfg, offline=offline, got=got, joint=joint, dyn=dyn, gait=gait, sizing=sizing
    )


def test_states_and_torques(replay):
    offline, got, joint, dyn = replay.offline, replay.got, replay.joint, replay.dyn
    n = offline.frames
    # Same inputs used and rejected as offline.
    for topic, count in offline.stats.used.items():
        node = joint if topic == topics.JOINT_STATES_MEASURED else dyn
        assert node.stats.used[topic] == count, topic
    assert dict(dyn.step.missing_plate) == offline.missing_plate
    assert len(got[topics.JOINT_TORQUES]) == n == len(got[topics.JOINT_STATE_ESTIMATE])

    t_off = np.array([e.t for e in offline.estimates])
    est = got[topics.JOINT_STATE_ESTIMATE]
    tor = got[topics.JOINT_TORQUES]
    states = got[topics.JOINT_STATES]
    # Every output carries its input's stamp (here: the offline frame times, in order).
    for msgs in (est, tor, states, got[topics.GAIT_PHASE]):
        assert np.array_equal([stamp_seconds(m.header.stamp) for m in msgs], t_off)
    pairs = (
        ("position", "q"),
        ("velocity", "qd"),
        ("acceleration", "qdd"),
        ("position_variance", "var_q"),
        ("velocity_variance", "var_qd"),
        ("acceleration_variance", "var_qdd"),
    )
    worst = {}
    for field, attr in pairs:
        live = np.array([by_name(m, field) for m in est])
        off = np.array([getattr(e, attr) for e in offline.estimates])
        assert np.array_equal(np.isnan(live), np.isnan(off)), field
        worst[field] = float(np.nanmax(np.abs(live - off)))
    live_tau = np.array([by_name(m, "effort") for m in tor])
    assert np.array_equal(np.isnan(live_tau), np.isnan(offline.tau))
    worst["effort"] = float(np.nanmax(np.abs(live_tau - offline.tau)))
    live_q = np.array([by_name(m, "position") for m in states])
    worst["joint_states position"] = float(
        np.nanmax(np.abs(live_q - [e.q for e in offline.estimates]))
    )
    print("max |live - offline|:", worst)
    # Bit-exact, as docs/live.md says: the node runs the offline step's code on the same
    # float64 inputs in the same order (no fused or reordered arithmetic), so the difference
    # is 0.0, not merely round-off.
    assert all(v == 0.0 for v in worst.values()), worst


def _fz(offline, leg):
    return np.array([foot_fz(ld, leg) for ld in offline.loads])


def _event_tuples(msgs):
    return [
        (m.leg, m.event, m.source, stamp_seconds(m.event_time), stamp_seconds(m.header.stamp))
        for m in msgs
    ]


def test_gait_events_and_phase(replay):
    offline, got, cfg = replay.offline, replay.got, replay.cfg
    t = np.array([e.t for e in offline.estimates])
    biped = cfg.biped()
    # The product's offline causal path: the streaming gait stage over the offline frames.
    frames = replay_gait(offline, biped, use_plates=True)
    causal = [e for f in frames for e in f.events]
    plate = [e for e in causal if e.source == SOURCE_FORCEPLATE]
    live = _event_tuples(got[topics.GAIT_EVENTS])
    assert len(live) == len(causal)
    for a, e in zip(live, causal, strict=True):
        assert a[:3] == (e.leg, e.event, e.source)
        assert abs(a[3] - max(e.time, 0.0)) <= 1e-9
        assert a[4] == e.detected
    msgs = got[topics.GAIT_PHASE]
    assert len(msgs) == len(frames)
    for k, m in enumerate(msgs):
        f = frames[k]
        assert (m.activity, m.activity_phase) == (f.activity, f.activity_phase)
        assert abs(m.cadence - (f.cadence if np.isfinite(f.cadence) else 0.0)) <= TOL
        for i, leg in enumerate(m.leg):
            p = f.phases[leg]
            assert (m.phase[i], m.sub_phase[i]) == (p.phase, p.sub_phase)
            for field in ("cycle_fraction", "stride_time"):
                a, b = getattr(m, field)[i], getattr(p, field)
                assert (np.isnan(a) and np.isnan(b)) or abs(a - b) <= TOL, (k, leg, field)

    # Against the hindsight output of exo process: measured, explained, bounded.
    hind = gait_outputs(offline, biped)
    assert hind.phase_source == ge.SOURCE_FORCEPLATE == replay.gait.gait.source
    # 1. Plate events: refinement moves heel strikes back (toe offs forward) from the
    #    threshold (20 N on / 10 N off) to the noise floor: at most one frame here (10 ms).
    off_plate = [e for e in hind.events if e.source == ge.SOURCE_FORCEPLATE]
    assert len(off_plate) == len(plate)
    key = lambda e: (e.leg, e.event, e.detected)  # noqa: E731
    shift = {a.event: [] for a in off_plate}
    for a, b in zip(sorted(off_plate, key=key), sorted(plate, key=key), strict=True):
        assert key(a) == key(b)
        shift[a.event].append(a.time - b.time)
    hs, to = np.array(shift[ge.HEEL_STRIKE]), np.array(shift[ge.TOE_OFF])
    assert np.all((hs <= 0) & (hs >= -0.010)), hs
    assert np.all((to >= 0) & (to <= 0.010)), to
    # 2. Kinematic events: the same causal detector offline and live (identical).
    off_kin = [e for e in hind.events if e.source == ge.SOURCE_KINEMATICS]
    assert off_kin == [e for e in causal if e.source == ge.SOURCE_KINEMATICS]
    # 3. Phase: offline enters events when they happened and knows toe off (no prediction);
    #    live enters them when confirmed and predicts toe off from the last stance share.
    #    Sub-phases then differ only within a few frames of a transition.
    agree = np.mean(
        [
            m.sub_phase[i] == hind.phases[leg][k].sub_phase
            for k, m in enumerate(msgs)
            for i, leg in enumerate(m.leg)
            if hind.phases[leg][k].sub_phase != "unknown"
        ]
    )
    frac = np.array(
        [
            gp.phase_error(m.cycle_fraction[i], hind.phases[leg][k].cycle_fraction)
            for k, m in enumerate(msgs)
            for i, leg in enumerate(m.leg)
        ]
    )
    frac = np.abs(frac[np.isfinite(frac)])
    print(
        f"hindsight vs live: HS shift {hs.min() * 1e3:.1f}..{hs.max() * 1e3:.1f} ms, "
        f"TO shift {to.min() * 1e3:.1f}..{to.max() * 1e3:.1f} ms; sub-phase agreement "
        f"{agree:.3f}; |cycle fraction diff| p50 {np.median(frac):.4f} max {frac.max():.4f}"
    )
    # 6 sub-phase boundaries a stride, each entered within a frame (1.): 1 - 6 dt / stride,
    # 0.945 at a 1.1 s stride; 0.95 kept (never loosened), not otherwise derived
    assert agree >= 0.95
    # the phases restart at heel strikes that differ by at most one frame (1. above) and are
    # entered up to one frame apart: two frames over a stride
    dt = float(np.median(np.diff(t)))
    stride = float(np.nanmedian([m.stride_time[0] for m in msgs]))
    assert frac.max() <= 2 * dt / stride, (frac.max(), 2 * dt / stride)
    # 4. Activity: offline labels the whole trial walking; live from the frame at which both
    #    legs have a complete stride.
    act = [m.activity for m in msgs]
    first = act.index("walking")
    assert set(act[:first]) == {"unknown"}
    assert set(act[first:]) == {"walking"}
    assert hind.activity == "walking"
    right_hs = sorted(e.detected for e in plate if e.event == ge.HEEL_STRIKE)
    assert t[first] <= max(
        right_hs[1],
        sorted(e.detected for e in plate if e.event == ge.HEEL_STRIKE and e.leg == "left")[1],
    )
    # 5. Cadence: live is the running estimate; offline one value over the whole trial.
    assert abs(msgs[-1].cadence - hind.cadence) <= 0.05 * hind.cadence


class _Writer:
    """A BagWriter stand-in capturing (stamp, message) of write_result_sizing."""

    def __init__(self):
        self.out = []

    def new(self, _msgtype):
        return types.SimpleNamespace()

    def write(self, _topic, _msgtype, stamp, msg):
        self.out.append((stamp, msg))


def _fields(m):
    return {f: np.asarray(getattr(m, f), float) for f in SIZING_FLOATS}


def test_actuator_sizing(replay):
    offline, got = replay.offline, replay.got
    settings = load_actuators(sr.DEFAULT_ACTUATORS)
    t, tau, qd, _ = sr.sizing_inputs(offline)
    thr = settings.strike_threshold
    fz = {leg: np.nan_to_num(_fz(offline, leg)) for leg in ge.LEGS}
    events = {
        leg: np.array(
            [e.time for e in ge.detect_plate_events(t, f, leg, on=thr, off=thr / 2)
             if e.event == ge.HEEL_STRIKE]
        )
        for leg, f in fz.items()
    }  # fmt: skip
    stream = replay_sizing(offline, settings)  # the product's offline causal path
    live = got[topics.ACTUATOR_SIZING]
    # Live: one message per completed right stride, then the final one when the frames stop.
    assert len(live) == len(stream)
    worst = 0.0
    for m, (end, res) in zip(live, stream, strict=True):
        o = types.SimpleNamespace(**sizing_fields(res))
        if end is not None:
            assert abs(stamp_seconds(m.header.stamp) - end) <= 1e-9
        assert m.cycles == o.cycles
        assert list(m.motor) == list(o.motor)
        assert list(m.limiting_factor) == list(o.limiting_factor)
        for f, v in _fields(m).items():
            ref = np.asarray(getattr(o, f), float)
            assert np.array_equal(np.isinf(v), np.isinf(ref)), f
            fin = np.isfinite(ref)
            worst = max(worst, float(np.max(np.abs(v[fin] - ref[fin]), initial=0.0)))
    assert worst <= TOL, worst
    # Against exo process's (refined heel strikes): the strides start up to one frame
    # earlier, so the per-cycle work differs by the work of that frame; whole-record
    # statistics (peaks, RMS, motor choice) are identical.
    wh = _Writer()
    sr.write_result_sizing(wh, offline, settings)
    a, b = _fields(live[-1]), _fields(wh.out[-1][1])
    assert list(live[-1].motor) == list(wh.out[-1][1].motor)
    for f in ("peak_torque", "rms_torque", "peak_speed", "peak_power"):
        assert np.allclose(a[f], b[f], rtol=0, atol=TOL), f
    # bound: the work of one frame at each end of a stride (|tau qd| dt at the frames next to
    # the right heel strikes that start the strides), over the mean cycle's work (>= 1 J)
    power = np.nan_to_num(np.abs(tau * qd))  # frames without a torque (NaN) do no work
    k = np.searchsorted(t, events["right"])
    k = k[(k > 0) & (k < t.size)]
    at_strike = np.maximum(power[k], power[k - 1]).max(axis=0)
    frame_work = 2 * at_strike * float(np.median(np.diff(t)))
    for f in ("positive_work_per_cycle", "negative_work_per_cycle"):
        den = np.maximum(np.abs(b[f]), 1.0)
        # the former 5 % stays where it is tighter (a bound is never loosened)
        rel, bound = np.abs(a[f] - b[f]) / den, np.minimum(frame_work / den, 0.05)
        print(f"{f}: max |live - hindsight| / max(|hindsight|, 1 J) = {rel.max():.4f} "
              f"(bound per joint {bound.min():.4f}-{bound.max():.4f})")
        assert np.all(rel <= bound), (f, rel, bound)
