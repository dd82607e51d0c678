"""Offline pipeline on synthetic trials with known torques; bag round trips; bad input."""

import re
from pathlib import Path

import numpy as np
import pytest

from exo_cli.main import main, truth_rmse
from exo_core.names import COORDINATES, JOINTS
from exo_io.bagio import BagError, open_writer, read_bag, set_floats
from exo_io.config import ConfigError, parse_config
from exo_msgs_py import topics
from exo_pipeline.offline import (
    JOINT_STATE,
    TORQUE_NAMES,
    WRENCH,
    ProcessError,
    process_bag,
)
from exo_sim.walk_bag import SynthSettings, plate_config, synth_config, write_synthetic

SHORT = {"duration": 4.0, "plate_rate": 500.0}  # 4 strides at 5 km/h; plates aligned at 5x


@pytest.fixture(scope="module")
def clean_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("synth") / "clean"
    write_synthetic(path, SynthSettings(noise_deg=0.0, noise_mm=0.0, **SHORT))
    return path


@pytest.fixture(scope="module")
def noisy_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("synth") / "noisy"
    write_synthetic(path, SynthSettings(plate_noise_n=1.0, seed=1, **SHORT))
    return path


def _cfg(threshold=20.0, **kinematics):
    raw = synth_config(SynthSettings(), **kinematics)
    raw["forceplates"] = plate_config(threshold)
    return parse_config(raw)


@pytest.mark.slow
def test_true_kinematics_reproduce_true_torques(clean_bag, worst_truth_error):
    """Fed the true q, qd, qdd and exact plate wrenches, the torques equal the truth to
    1e-6 N m (threshold 0 so no small load is dropped). The truth comes from the whole-body
    Newton-Euler of ``exo_sim.reference``, the estimate from Pinocchio's RNEA: two
    formulations that agree to round-off (1e-11 N m here; 1e-9 on random states in
    tests/exo_sim/reference), so any bug in either shows as N m.
    """
    res = process_bag(
        clean_bag, _cfg(0.0, input="/truth/joint_state_estimate"), show_progress=False
    )
    rmse = truth_rmse(clean_bag, res)
    worst = worst_truth_error(clean_bag, res)
    assert worst < 1e-6, rmse
    assert res.frames == 400


def test_noise_free_angles_through_the_smoother(clean_bag):
    """Noise-free angles through the Kalman + RTS smoother: RMSE <= 0.5 N m per joint.

    Printed 0.00-0.13 N m (``pytest -s``): the remaining error is the white-jerk model's
    bias on a real gait signal, largest at the 4 s trial's ends; 0.5 N m (0.008 N m/kg,
    under 1 % of the peak hip torque) leaves room for seeds without hiding a broken filter
    (a 1-frame lag alone gives several N m).
    """
    res = process_bag(
        clean_bag, _cfg(0.0, filter="rts", noise_std=1e-4, jerk_psd=1e4), show_progress=False
    )
    rmse = truth_rmse(clean_bag, res)
    print("\nnoise-free angles, RTS: RMSE N m", {j: round(v, 2) for j, v in rmse.items()})
    assert max(rmse.values()) < 0.5, rmse


@pytest.mark.slow
def test_noisy_trial_hip_and_knee_rmse(noisy_bag, predicted_torque_std):
    """0.5 deg angle noise, 1 mm pelvis noise, 1 N plate noise, 20 N threshold, RTS.

    Reasoned bound: no joint's RMSE above the torque std that the estimator's own posterior
    (the RTS variances, the plates' noise: 1 N, 0.05 m x 1 N) predicts through the model
    (``predicted_torque_std``, tests/conftest.py: about 11 / 4 / 1.8 N m at hip / knee /
    ankle, printed): an estimate worse than it says is wrong. The smoother overstates its
    uncertainty about 2x at the hip, so the older bounds hip 9 N m and knee 4 N m (1.3x the
    worst of seeds 0-2 when set, not derived) stay, being tighter: no loosening.
    """
    cfg = _cfg(filter="rts", noise_std=np.deg2rad(0.5))
    res = process_bag(noisy_bag, cfg, show_progress=False)
    rmse = truth_rmse(noisy_bag, res)
    pred = predicted_torque_std(noisy_bag, cfg, res)
    print("\nnoisy trial, seed 1, RTS: RMSE / predicted std N m:",
          {j: f"{rmse[j]:.2f} / {pred[j]:.2f}" for j in JOINTS})
    assert all(rmse[j] <= pred[j] for j in JOINTS), (rmse, pred)
    assert max(rmse["hip_r"], rmse["hip_l"]) < 9.0, rmse
    assert max(rmse["knee_r"], rmse["knee_l"]) < 4.0, rmse
    # Every input sample was used: nothing rejected in a clean recording.
    assert all(res.stats.n_rejected(t) == 0 for t in res.stats.topics())


@pytest.fixture(scope="module")
def causal_run(noisy_bag, clean_bag, predicted_torque_std):
    """The noisy trial through the causal Kalman filter (what the live nodes run): RMSE and
    what it should be. The filter is linear, so its error is the noise's response (zero
    mean; its std is what the posterior predicts) plus the deterministic error of its
    white-jerk model on this gait (the lag, which no posterior contains): the same filter,
    same gains, on the noise-free recording of the same trial. Expected RMSE^2 = predicted
    std^2 + lag^2.
    """
    cfg = _cfg(filter="kalman", noise_std=np.deg2rad(0.5))
    res = process_bag(noisy_bag, cfg, show_progress=False)
    rmse, pred = truth_rmse(noisy_bag, res), predicted_torque_std(noisy_bag, cfg, res)
    lag = truth_rmse(clean_bag, process_bag(clean_bag, cfg, show_progress=False))
    bound = {j: float(np.hypot(pred[j], lag[j])) for j in JOINTS}
    print("\nnoisy trial, seed 1, causal Kalman: RMSE / predicted std / noise-free lag error "
          "/ bound N m:",
          {j: f"{rmse[j]:.2f} / {pred[j]:.2f} / {lag[j]:.2f} / {bound[j]:.2f}" for j in JOINTS})
    return rmse, pred, bound


@pytest.mark.slow
def test_noisy_trial_causal_kalman_hip_and_knee(causal_run):
    """The causal filter lags (no smoothing), so its torques are 3-4x the smoother's; hip
    and knee stay within the torque std its own posterior predicts (the reasoned bound of
    test_noisy_trial_hip_and_knee_rmse).
    """
    rmse, pred, _ = causal_run
    assert all(rmse[j] <= pred[j] for j in JOINTS if not j.startswith("ankle")), (rmse, pred)


@pytest.mark.slow
def test_noisy_trial_causal_kalman_ankle(causal_run):
    """The ankles' RMSE within the predicted std and the filter's lag error combined (see
    causal_run): the posterior alone (3.69 N m at ankle_l) leaves out the lag, which brings
    the error to 3.82 N m: the prediction was incomplete, the filter is as designed.
    """
    rmse, _, bound = causal_run
    assert all(rmse[j] <= bound[j] for j in ("ankle_r", "ankle_l")), (rmse, bound)


@pytest.mark.slow
@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bag_round_trip(tmp_path, storage):
    bag = tmp_path / f"in_{storage}"
    write_synthetic(bag, SynthSettings(duration=1.0, plate_rate=200.0, storage=storage))
    out = tmp_path / "out"
    res = process_bag(bag, _cfg(), out, csv_dir=tmp_path / "csv", show_progress=False)
    per_frame = (topics.JOINT_STATES, topics.JOINT_STATE_ESTIMATE, topics.JOINT_TORQUES)
    got: dict[str, list] = {}
    for m in read_bag(out):
        got.setdefault(m.topic, []).append(m)
    assert {k: len(got[k]) for k in per_frame} == dict.fromkeys(per_frame, res.frames)
    order = [COORDINATES.index(c) for c in TORQUE_NAMES]
    for k, m in enumerate(got[topics.JOINT_TORQUES]):
        assert list(m.msg.name) == list(TORQUE_NAMES)
        assert m.stamp == pytest.approx(res.estimates[k].t, abs=1e-9)
        np.testing.assert_array_equal(m.msg.effort, res.tau[k, order])
    est = got[topics.JOINT_STATE_ESTIMATE][-1].msg
    np.testing.assert_array_equal(est.acceleration, res.estimates[-1].qdd)
    csv = np.loadtxt(tmp_path / "csv" / "joint_torques.csv", delimiter=",", skiprows=1)
    assert csv.shape == (res.frames, 1 + len(COORDINATES))
    assert (out / "metadata.yaml").exists()


def _write_bad_bag(path: Path) -> None:
    good = np.zeros(len(COORDINATES))
    with open_writer(path) as w:

        def joints(t, names, values, log_t=None):
            m = w.new(JOINT_STATE)
            m.name = list(names)
            set_floats(
                m, position=values, velocity=np.zeros(len(names)), effort=np.zeros(len(names))
            )
            w.write(topics.JOINT_STATES_MEASURED, JOINT_STATE, t, m, log_t)

        def plate(name, t, fz, log_t=None):
            m = w.new(WRENCH)
            m.wrench.force.z = fz
            w.write(topics.forceplate_wrench(name), WRENCH, t, m, log_t)

        for k in range(10):
            t = 0.01 * (k + 1)
            joints(t, COORDINATES, good)
            plate("right", t, 300.0)
            plate("middle", t, 300.0)  # no pose in config
        joints(0.2, COORDINATES, np.full(len(COORDINATES), np.nan))  # all NaN: rejected
        joints(0.21, (*COORDINATES, "elbow"), np.append(good, 1.0))  # unknown name noted
        vals = good.copy()
        vals[3] = np.nan
        joints(0.22, COORDINATES, vals)  # one NaN coordinate: dropped, sample used
        joints(0.22, COORDINATES, good)  # duplicate stamp
        joints(0.15, COORDINATES, good, log_t=0.23)  # arrived after 0.22: out of order
        plate("right", 0.05, 300.0, log_t=0.2)  # out of order
        plate("right", 0.21, float("nan"))  # NaN wrench


def test_bad_input_is_counted_never_lost(tmp_path):
    bag = tmp_path / "bad"
    _write_bad_bag(bag)
    res = process_bag(bag, _cfg(), show_progress=False)
    st = res.stats
    js, right = topics.JOINT_STATES_MEASURED, topics.forceplate_wrench("right")
    middle = topics.forceplate_wrench("middle")
    assert st.received[js] == 15
    assert st.used[js] == 12
    assert dict(st.rejected[js]) == {
        "no finite known coordinate": 1,
        "duplicate stamp": 1,
        "out-of-order stamp": 1,
    }
    assert any("unknown joint name 'elbow'" in n for n in st.notes)
    assert any("non-finite hip_r" in n for n in st.notes)
    assert st.received[right] == 12
    assert st.used[right] == 10
    assert dict(st.rejected[right]) == {"out-of-order stamp": 1, "non-finite wrench": 1}
    assert st.n_rejected(middle) == 10
    assert "no pose in config" in next(iter(st.rejected[middle]))
    # Every sample is used or counted as rejected.
    for topic in st.topics():
        assert st.used[topic] + st.n_rejected(topic) == st.received[topic]
    assert res.frames == 12
    assert np.isfinite(res.tau).all()


def test_missing_inputs_and_broken_files(tmp_path):
    empty = tmp_path / "empty"
    with open_writer(empty):
        pass
    with pytest.raises(ProcessError, match="no usable kinematics"):
        process_bag(empty, _cfg(), show_progress=False)
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    with pytest.raises(BagError, match="cannot read bag"):
        process_bag(corrupt, _cfg(), show_progress=False)
    with pytest.raises(BagError, match="does not exist"):
        process_bag(tmp_path / "nope", _cfg(), show_progress=False)
    # Kinematics without any plate topic: torques still come out, with a note.
    only = tmp_path / "noplates"
    with open_writer(only) as w:
        for k in range(5):
            m = w.new(JOINT_STATE)
            m.name = list(COORDINATES)
            set_floats(m, position=np.zeros(9), velocity=np.zeros(9), effort=np.zeros(9))
            w.write(topics.JOINT_STATES_MEASURED, JOINT_STATE, 0.01 * (k + 1), m)
    res = process_bag(only, _cfg(), show_progress=False)
    assert res.frames == 5
    assert res.missing_plate == {"right": 5, "left": 5}
    assert any("no force-plate data" in n for n in res.notes)


def test_bad_config_gives_clear_errors():
    with pytest.raises(ConfigError, match=r"subject\.mass: required key missing"):
        parse_config({"subject": {"height": 1.8}})
    with pytest.raises(ConfigError, match="check the units"):
        parse_config({"subject": {"mass": 65, "height": 178}})
    with pytest.raises(ConfigError, match=r"forceplates\.a\.position: required key missing"):
        parse_config({"subject": {"mass": 65, "height": 1.8}, "forceplates": {"a": {}}})
    with pytest.raises(ConfigError, match="plates: unknown key"):
        parse_config({"subject": {"mass": 65, "height": 1.8}, "plates": {}})
    with pytest.raises(ConfigError, match=r"kinematics\.filter: input should be 'kalman'"):
        parse_config({"subject": {"mass": 65, "height": 1.8}, "kinematics": {"filter": "x"}})
    ros = {"exo": {"ros__parameters": {"subject": {"mass": 70.0, "height": 1.7}}}}
    assert parse_config(ros).subject.mass == 70.0


def test_cli_reports_errors_with_exit_code_2(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("subject: {mass: 65}\n")
    assert (
        main(
            ["process", str(tmp_path / "nope"), "--config", str(cfg), "--out", str(tmp_path / "o")]
        )
        == 2
    )
    assert "height" in capsys.readouterr().err


def test_demo_runs_on_the_bundled_bag(capsys):
    assert main(["demo", "--quiet"]) == 0
    out = capsys.readouterr().out
    for j in JOINTS:
        assert j in out
    assert "torque RMSE against the bag's ground truth" in out


def test_urdf_command_writes_the_model_it_uses(tmp_path):
    out = tmp_path / "m.urdf"
    assert (
        main(
            [
                "urdf",
                "--config",
                str(Path(__file__).parents[2] / "config" / "demo.yaml"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    from exo_dynamics.model import load_biped

    b = load_biped(out)
    assert b.model.nq == len(COORDINATES)
    assert sum(i.mass for i in b.model.inertias) == pytest.approx(65.0)


@pytest.mark.slow
def test_synth_is_deterministic_for_a_seed(tmp_path):
    def contents(path):
        return [
            (m.topic, m.log_ns, np.asarray(m.msg.position).tolist())
            for m in read_bag(path, [topics.JOINT_STATES_MEASURED])
        ]

    kw = {"duration": 0.5, "plate_rate": 100.0}
    write_synthetic(tmp_path / "a", SynthSettings(seed=7, **kw))
    write_synthetic(tmp_path / "b", SynthSettings(seed=7, **kw))
    write_synthetic(tmp_path / "c", SynthSettings(seed=8, **kw))
    assert contents(tmp_path / "a") == contents(tmp_path / "b")
    assert contents(tmp_path / "a") != contents(tmp_path / "c")


@pytest.mark.slow
def test_demo_bag_is_what_exo_synth_writes(tmp_path):
    """The shipped bag is reproducible: its first second equals a fresh 1 s synth with the
    command in config/demo.yaml (noise is drawn in time order, so a prefix matches). Topics,
    stamps and every non-float field must match exactly; floats to 1e-6 (relative), far below
    the bag's 1 N / 0.5 deg noise: BLAS kernels differ between CPUs in the last bits
    (measured: 1e-11 N on the plates).
    """
    assert (
        main(["synth", "--out", str(tmp_path / "b"), "--plate-noise", "1.0", "--duration", "1.0"])
        == 0
    )
    demo = Path(__file__).parents[2] / "bags" / "walk_5kmh"
    number = re.compile(r"-?\d+\.\d+(?:e[-+]?\d+)?")

    def split(msgs):
        text = [(m.topic, m.log_ns, re.sub(r"\s+", "", number.sub("#", repr(m.msg))))
                for m in msgs]
        vals = [float(v) for m in msgs for v in number.findall(repr(m.msg))]
        return text, np.array(vals)

    fresh, f_vals = split(list(read_bag(tmp_path / "b")))
    shipped, s_vals = split([m for m in read_bag(demo) if m.log_ns < 10**9])
    assert fresh == shipped
    np.testing.assert_allclose(f_vals, s_vals, rtol=1e-6, atol=1e-9)
