"""Offline == live on a bag whose plates make the node wait, interpolate and give up.

On the demo bag every plate sample falls on a kinematic stamp and arrives first, so the
inverse-dynamics node never waits, never interpolates and never meets ``grf.max_gap``. This
bag (3 s synthetic walk, 100 Hz joint states, two 1 kHz plates) has:

* every plate stamp 0.37 ms after a multiple of 1 ms, so none falls on a kinematic stamp
  (the wrench is always interpolated);
* every plate sample arriving ``DELAY`` after its stamp, longer than a kinematic period, so
  each frame waits for plate samples logged after the next frame;
* every 97th plate sample arriving just after its successor (out of order: rejected and
  counted, offline and live alike);
* a 150 ms gap in the right plate, three times ``grf.max_gap`` (50 ms): frames more than
  ``max_gap`` from a sample get no load from that plate.

The live suite (joint-state and inverse-dynamics nodes) replays the bag in its recorded order,
in lock step (each message counted before the next is published), with a generous
``plate_timeout`` so that only data, not the machine's speed, decides when a frame goes out.
"""

import types

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from sensor_msgs.msg import JointState  # noqa: E402

from exo_dynamics.anthropometry import make_subject  # noqa: E402
from exo_dynamics.model import build_biped  # noqa: E402
from exo_io.bagio import open_writer  # noqa: E402
from exo_io.config import parse_config  # noqa: E402
from exo_msgs_py import topics  # noqa: E402
from exo_pipeline.offline import load_trial, process_trial  # noqa: E402
from exo_ros.base import stamp_seconds  # noqa: E402
from exo_sim.gait_reference import normal_gait  # noqa: E402
from exo_sim.walk import sample_trial, treadmill_kinematics  # noqa: E402
from exo_sim.walk_bag import PLATES, _plate_wrench, write_measured, write_wrench  # noqa: E402

from .conftest import by_name, collect, demo_raw  # noqa: E402

TOL = 1e-9  # the same code offline and live: round-off only
DURATION, RATE, PLATE_RATE = 3.0, 100.0, 1000.0
OFFSET = 3.7e-4  # s, plate stamps after each whole millisecond
DELAY = 0.012  # s, plate arrival after its stamp (> one 10 ms kinematic period)
SWAP_EVERY = 97
GAP = (1.50, 1.65)  # s, right plate silent


def _write_bag(path):
    """The bag described above; returns the facts the test checks it against."""
    rng = np.random.default_rng(3)
    biped = build_biped(make_subject(65.0, 1.78))
    kin = treadmill_kinematics(biped, normal_gait(5.0, 1.78))
    t_kin = np.arange(round(DURATION * RATE)) / RATE
    t_pl = np.arange(round(DURATION * PLATE_RATE)) / PLATE_RATE + OFFSET
    scale = np.array([1e-3] * 2 + [np.deg2rad(0.5)] * 7)
    records = []  # (log time, tie-break, writer)
    for smp in sample_trial(biped, kin, t_kin):
        z = smp.q + rng.normal(0.0, 1.0, smp.q.size) * scale
        records.append((smp.t, 0, lambda w, t=smp.t, z=z: write_measured(w, t, z)))
    log = t_pl + DELAY + rng.uniform(0.0, 2e-4, t_pl.size)  # jitter below the 1 ms spacing
    swapped = np.arange(SWAP_EVERY, t_pl.size - 1, SWAP_EVERY)
    log[swapped] = log[swapped + 1] + 1e-6
    kept = {"right": 0, "left": 0}
    for j, smp in enumerate(sample_trial(biped, kin, t_pl)):
        for name, foot in (("right", "foot_r"), ("left", "foot_l")):
            if name == "right" and GAP[0] < smp.t < GAP[1]:
                continue
            kept[name] += 1
            force, moment = _plate_wrench(smp, name, foot)
            records.append((log[j], 1, lambda w, n=name, t=smp.t, f=force, m=moment, lt=log[j]:
                            write_wrench(w, n, t, f, m, 1.0, rng, lt)))
    records.sort(key=lambda r: (r[0], r[1]))
    with open_writer(path) as w:
        for _, _, write in records:
            write(w)
    return types.SimpleNamespace(t_kin=t_kin, t_pl=t_pl, log=log, swapped=swapped, kept=kept)


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    """Offline result and the live suite's outputs on the bag."""
    from .conftest import feed_in_lockstep, spin_until, torque_suite

    bag = tmp_path_factory.mktemp("plates") / "late_plates"
    facts = _write_bag(bag)
    raw = demo_raw()
    assert {n: list(p["position"]) for n, p in raw["forceplates"].items()} == {
        n: list(p) for n, p in PLATES.items()
    }
    cfg = parse_config(raw)
    offline = process_trial(load_trial(bag, cfg), cfg)
    ctx, suite, driver = torque_suite(raw, "exo_test_driver_plates")
    dyn = suite.nodes[1]
    got = collect(driver, {topics.JOINT_TORQUES: JointState})
    try:
        feed_in_lockstep(suite, driver, bag, cfg)
        n = offline.frames
        assert spin_until(suite.executor, lambda: len(got[topics.JOINT_TORQUES]) >= n, 60.0)
    finally:
        suite.close()
        driver.destroy_node()
        rclpy.shutdown(context=ctx)
    return types.SimpleNamespace(cfg=cfg, offline=offline, got=got, dyn=dyn, facts=facts)


def test_the_bag_exercises_waiting_interpolation_and_gaps(replay):
    """The bag is what the module says: checked from its own arrays and offline's counts."""
    f, off = replay.facts, replay.offline
    # no plate stamp on a kinematic stamp; the first sample at/after each frame arrives after
    # the next frame (so a node that does not wait has no sample to interpolate with)
    assert np.min(np.abs(f.t_pl[:, None] - f.t_kin[None, :])) > 1e-4
    nxt = np.searchsorted(f.t_pl, f.t_kin)
    ok = nxt < f.t_pl.size
    assert np.all(f.log[nxt[ok]] > f.t_kin[ok] + 1.0 / RATE)
    # out-of-order samples rejected and counted (both plates; the right one's gap aside)
    for name in ("right", "left"):
        rej = dict(off.stats.rejected[topics.forceplate_wrench(name)])
        assert rej.get("out-of-order stamp", 0) >= len(f.swapped) - 2, (name, rej)
    # the gap: frames farther than max_gap from the samples on either side get no right load
    gap = replay.cfg.grf.max_gap
    before = f.t_pl[f.t_pl <= GAP[0]][-1]
    after = f.t_pl[f.t_pl >= GAP[1]][0]
    inside = (f.t_kin > before) & (f.t_kin < after)
    far = inside & ((f.t_kin - before > gap) | (after - f.t_kin > gap))
    assert far.sum() >= 5
    # and the frame at 0 s, before any plate sample (a bracketing sample on each side needed)
    ahead = int(np.sum(f.t_kin < f.t_pl[0]))
    assert ahead == 1
    assert off.missing_plate == {"right": int(far.sum()) + ahead, "left": ahead}


def test_live_torques_equal_offline(replay):
    """Every frame: the same torques (the node waited for, and interpolated between, the
    same plate samples), the same frames without a right-plate load, the same counts.
    """
    off, dyn, got = replay.offline, replay.dyn, replay.got
    tor = got[topics.JOINT_TORQUES]
    assert len(tor) == off.frames
    t_off = np.array([e.t for e in off.estimates])
    assert np.array_equal([stamp_seconds(m.header.stamp) for m in tor], t_off)
    live = np.array([by_name(m, "effort") for m in tor])
    assert np.array_equal(np.isnan(live), np.isnan(off.tau))  # NaN: no torque (TorqueGate)
    fin = np.isfinite(off.tau)
    worst = float(np.max(np.abs(live[fin] - off.tau[fin])))
    print(f"max |live - offline| torque: {worst:.2e} N m")
    assert worst <= TOL
    assert dict(dyn.step.missing_plate) == off.missing_plate
    assert dyn.forced == 0  # nothing went out on a timeout
    for name in replay.cfg.plates:
        topic = topics.forceplate_wrench(name)
        assert dyn.stats.used[topic] == off.stats.used[topic]
        assert dict(dyn.stats.rejected[topic]) == dict(off.stats.rejected[topic])
