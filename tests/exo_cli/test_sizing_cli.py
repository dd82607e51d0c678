"""exo size and /exo/actuator_sizing on a synthetic walk with known true torques."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from exo_cli.main import main
from exo_cli.size_cmd import size_bag
from exo_core.names import JOINTS
from exo_io.bagio import read_bag
from exo_io.config import parse_config
from exo_msgs_py import topics
from exo_pipeline.offline import process_bag
from exo_pipeline.sizing_outputs import DEFAULT_ACTUATORS
from exo_sim.gait_reference import normal_gait
from exo_sim.walk_bag import SynthSettings, synth_config, write_synthetic
from exo_sizing.catalogue import load_actuators

S = SynthSettings(duration=4.5, plate_rate=500.0, noise_deg=0.0, noise_mm=0.0)
STRIDE = normal_gait(S.speed_kmh, S.height).stride_time


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    d = tmp_path_factory.mktemp("size")
    bag = d / "walk"
    write_synthetic(bag, S)
    cfg = d / "cfg.yaml"
    cfg.write_text(yaml.safe_dump(synth_config(S)))
    return bag, cfg


def _truth(bag: Path):
    t, tau, qd = [], [], []
    for m in read_bag(bag, [topics.TRUTH_JOINT_TORQUES]):
        idx = [list(m.msg.name).index(j) for j in JOINTS]
        t.append(m.stamp)
        tau.append(np.asarray(m.msg.effort)[idx])
        qd.append(np.asarray(m.msg.velocity)[idx])
    return np.array(t), np.array(tau), np.array(qd)


@pytest.mark.slow
def test_truth_statistics_and_cycles(walk):
    """From /truth/joint_torques: heel strikes at k * stride (right), (k + 1/2) * stride
    (left), with one constant lag under 10 ms (where the ramped load leaves the noise
    floor); peak and RMS equal numpy on the truth; a periodic walk gives the same work every
    cycle (SD < 2 % of the mean).
    """
    bag, cfg = walk
    res, notes = size_bag(bag, cfg, load_actuators(DEFAULT_ACTUATORS), truth=True)
    t, tau, qd = _truth(bag)
    assert res.cycles == 4
    assert "right leg: right heel strikes" in res.segmentation
    for js in res.joints:
        start = np.array([a for a, _ in js.cycles])
        k0 = 0.5 if js.joint.endswith("_l") else 0.0
        want = (np.round(start / STRIDE - k0) + k0) * STRIDE
        lag = start - want  # the synthetic load ramps up from 0: found a few ms late
        assert np.all((lag >= 0) & (lag < 0.01)), js.joint
        assert np.ptp(lag) < 1e-3, js.joint
        # start = stride multiple + lag, lag spread < 1e-3 (above); was 2.5e-3
        assert np.diff(start) == pytest.approx(STRIDE, abs=1e-3)
    for i, j in enumerate(JOINTS):
        js = res.joint(j)
        assert js.whole.peak_torque == pytest.approx(np.abs(tau[:, i]).max(), rel=1e-12)
        rms = np.sqrt(np.trapezoid(tau[:, i] ** 2, t) / (t[-1] - t[0]))
        assert js.whole.rms_torque == pytest.approx(rms, rel=1e-9)  # same trapezoid: round-off
        assert js.whole.peak_speed == pytest.approx(np.abs(qd[:, i]).max(), rel=1e-12)
        assert js.cycle_sd.positive_work < 0.02 * js.cycle_mean.positive_work, j
        assert js.cycle_sd.peak_torque < 0.02 * js.cycle_mean.peak_torque, j
        assert js.cycle_mean.duration == pytest.approx(STRIDE, abs=1e-3)  # as np.diff(start)
    assert "accelerations from /truth/joint_state_estimate" in notes


@pytest.mark.slow
def test_process_writes_sizing_per_cycle_and_size_reads_the_output(walk, tmp_path, capsys):
    """Process writes /exo/actuator_sizing after every completed cycle (the streaming
    stage, as live) and a final one at the last sample (the hindsight pass); size on the
    output bag gives the input run's table (same torques and accelerations).
    """
    bag, cfg_path = walk
    cfg = parse_config(yaml.safe_load(cfg_path.read_text()))
    out = tmp_path / "out"
    res = process_bag(bag, cfg, out, show_progress=False)
    msgs = list(read_bag(out, [topics.ACTUATOR_SIZING]))
    assert [m.msg.cycles for m in msgs] == [1, 2, 3, 4, 4]
    assert msgs[-1].stamp == pytest.approx(res.estimates[-1].t, abs=1e-9)
    assert np.all(np.diff([m.stamp for m in msgs]) > 0)
    final = msgs[-1].msg
    assert list(final.joint) == list(JOINTS)
    assert len(final.motor) == len(final.limiting_factor) == len(final.gear_ratio) == 6
    assert final.safety_factor == 1.5
    assert all(np.asarray(final.negative_work_per_cycle) <= 0)
    assert any("actuator sizing: 4 cycles" in n for n in res.notes)

    settings = load_actuators(DEFAULT_ACTUATORS)
    from_out, notes = size_bag(out, cfg_path, settings)
    from_in, _ = size_bag(bag, cfg_path, settings)
    assert "accelerations from /exo/joint_state_estimate" in notes
    # issue 19: the output bag's heel strikes come from two detectors; each cycle once
    assert from_out.cycles == from_in.cycles == 4
    assert "source forceplate; kinematics heel strikes not used" in from_out.segmentation
    for a, b in zip(from_out.joints, from_in.joints, strict=True):
        assert a.whole.peak_torque == pytest.approx(b.whole.peak_torque, rel=1e-9)
        assert a.whole.rms_torque == pytest.approx(b.whole.rms_torque, rel=1e-6)
        sa, sb = a.selection.closest, b.selection.closest
        assert (sa.motor.name, sa.ratio) == (sb.motor.name, sb.ratio)
    assert np.asarray(final.peak_torque) == pytest.approx(
        [j.whole.peak_torque for j in from_in.joints], rel=1e-9
    )

    rep, plots = tmp_path / "rep", tmp_path / "plots"
    rc = main(["size", str(out), "--config", str(cfg_path), "--report", str(rep),
               "--plots", str(plots), "--safety-factor", "2"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "safety factor 2" in text
    assert "knee_r" in text
    assert "limit" in text
    for f in ("sizing.md", "sizing_stats.csv", "sizing_selection.csv"):
        assert (rep / f).stat().st_size > 0
    for f in ("sizing_torque_speed.png", "sizing_cycles.png"):
        assert (plots / f).read_bytes()[:4] == b"\x89PNG"


def test_size_errors_are_reported(walk, tmp_path, capsys):
    bag, cfg = walk
    bad = tmp_path / "act.yaml"
    bad.write_text("motors: []\n")
    assert main(["size", str(bag), "--config", str(cfg), "--actuators", str(bad)]) == 2
    assert "motors" in capsys.readouterr().err


@pytest.mark.slow
def test_size_leaves_out_frames_whose_stamp_was_never_set(walk, tmp_path):
    """A live recording's first torque frame may carry stamp 0 in a stream of clock times
    (issue 19: work per cycle 0.0); that frame is left out and said so.
    """
    from exo_io.bagio import open_writer

    bag, cfg_path = walk
    out = tmp_path / "out"
    process_bag(bag, parse_config(yaml.safe_load(cfg_path.read_text())), out,
                show_progress=False)
    shifted = tmp_path / "live"
    offset = 1.7e9
    with open_writer(shifted) as w:
        first = True
        for m in read_bag(out):
            t = m.stamp + offset
            if m.topic == topics.JOINT_TORQUES and first:
                t, first = 0.0, False
            w.write(m.topic, m.msgtype, t, m.msg)
    settings = load_actuators(DEFAULT_ACTUATORS)
    res, notes = size_bag(shifted, cfg_path, settings)
    ref, _ = size_bag(out, cfg_path, settings)
    assert "1 frames with an unset stamp (0 s) left out" in notes
    assert res.cycles == ref.cycles
    for a, b in zip(res.joints, ref.joints, strict=True):
        assert a.whole.peak_torque == pytest.approx(b.whole.peak_torque, rel=1e-6)
