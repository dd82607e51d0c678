"""Synthetic sit-to-stand bag: seat plate on the pelvis, truth torques and phases."""

import numpy as np
import pytest

from exo_cli.main import main, truth_rmse
from exo_io.bagio import read_bag
from exo_io.config import parse_config
from exo_msgs_py import topics
from exo_pipeline.offline import process_bag
from exo_sim.sit_to_stand_bag import TRUTH_GAIT_PHASE, sts_config, write_sit_to_stand
from exo_sim.walk_bag import SynthSettings


@pytest.fixture(scope="module")
def sts_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("sts") / "sts"
    write_sit_to_stand(path, SynthSettings(plate_rate=500.0))
    return path


def _cfg(threshold, **kin):
    raw = sts_config(SynthSettings(), **kin)
    for plate in raw["forceplates"].values():
        plate["threshold"] = threshold
    return parse_config(raw)


@pytest.mark.slow
def test_true_kinematics_and_seat_plate_reproduce_true_torques(sts_bag, worst_truth_error):
    """The seat load (on the pelvis until seat-off) and the foot loads, with true
    kinematics: torques equal the truth to 1e-6 N m (threshold 0 keeps the fading seat).
    Truth from the reference whole-body Newton-Euler, estimate from RNEA: independent
    formulations agreeing to round-off.
    """
    res = process_bag(sts_bag, _cfg(0.0, input="/truth/joint_state_estimate"), show_progress=False)
    worst = worst_truth_error(sts_bag, res)
    assert worst < 1e-6


def test_measured_angles_give_sts_torques_within_bounds(sts_bag, predicted_torque_std):
    """0.5 deg / 1 mm noise through Kalman + RTS, 20 N thresholds, noise-free plates.

    Reasoned bound: no joint's RMSE above the torque std the smoother's own posterior
    predicts through the model (``predicted_torque_std``, tests/conftest.py; printed with
    the RMSE). The hip carries the HAT (68 % of body mass) times the error of the
    twice-differentiated pelvis noise, as in the walking trial. The older bounds, hip 8 N m
    and knee and ankle 3 N m (1.6x the RMSE measured when set, not derived), stay where
    they are tighter: the rules forbid loosening them.
    """
    cfg = _cfg(20.0, filter="rts", noise_std=np.deg2rad(0.5))
    res = process_bag(sts_bag, cfg, show_progress=False)
    rmse = truth_rmse(sts_bag, res)
    pred = predicted_torque_std(sts_bag, cfg, res, plate_force_std=0.0, plate_moment_std=0.0)
    print("\nsit-to-stand, RTS: RMSE / predicted std N m:",
          {j: f"{rmse[j]:.2f} / {pred[j]:.2f}" for j in rmse})
    assert all(rmse[j] <= pred[j] for j in rmse), (rmse, pred)
    assert max(rmse["hip_r"], rmse["hip_l"]) < 8.0, rmse
    assert max(rmse[j] for j in ("knee_r", "knee_l", "ankle_r", "ankle_l")) < 3.0, rmse


def test_truth_phases_are_in_seed004_order(sts_bag):
    labels = [m.msg.activity_phase for m in read_bag(sts_bag, [TRUTH_GAIT_PHASE])]
    firsts = [lab for i, lab in enumerate(labels) if i == 0 or lab != labels[i - 1]]
    assert firsts == ["sitting", "I", "II", "III", "standing"]


@pytest.mark.slow
def test_cli_writes_the_sit_to_stand_bag(tmp_path, capsys):
    assert (
        main(
            [
                "synth",
                "--activity",
                "sit_to_stand",
                "--out",
                str(tmp_path / "b"),
                "--plate-rate",
                "200",
            ]
        )
        == 0
    )
    assert "seat-off 1.70 s" in capsys.readouterr().out


def _boundaries(bag, topic):
    out, last = {}, None
    for m in read_bag(bag, [topic]):
        if m.msg.activity_phase != last:
            out[m.msg.activity_phase] = m.stamp
            last = m.msg.activity_phase
    return out


def test_exo_process_finds_the_sit_to_stand_phases(sts_bag, tmp_path):
    """``exo process`` labels the rise sit_to_stand and finds seed 004's phase boundaries.

    Measured: start +100 ms, I->II +40 ms, II->III 0 ms, standing -110 ms. The minimum-jerk
    rise starts and ends with zero COM velocity and acceleration, so onset and end (COM
    speed thresholds) are late/early by up to ~0.1 s: bound 150 ms; the velocity peaks that
    end phases I and II are sharp: bound 60 ms.
    """
    out = tmp_path / "out"
    process_bag(
        sts_bag, _cfg(20.0, filter="rts", noise_std=np.deg2rad(0.5)), out, show_progress=False
    )
    acts = {m.msg.activity for m in read_bag(out, [topics.GAIT_PHASE])}
    assert acts == {"sit_to_stand"}
    est, true = _boundaries(out, topics.GAIT_PHASE), _boundaries(sts_bag, TRUTH_GAIT_PHASE)
    assert set(est) == set(true)
    for phase, bound in (("I", 0.15), ("II", 0.06), ("III", 0.06), ("standing", 0.15)):
        assert abs(est[phase] - true[phase]) < bound, (phase, est[phase], true[phase])
