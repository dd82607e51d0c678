"""Seed scenarios: they run, our numbers against the papers' where they should agree, and our
independent formulations (Lagrange, Lagrange-Euler, Newton-Euler) against Pinocchio.
"""

import argparse

import numpy as np
import pytest

from exo_cli import seeds_cmd
from exo_dynamics.anthropometry import make_subject
from exo_sim.gait_reference import normal_gait
from validation import seeds

XCHECK = 1e-9  # N m: independent formulations vs RNEA (round-off is ~1e-13)


@pytest.fixture(scope="module")
def reports() -> dict[str, seeds.SeedReport]:
    return {name: fn() for name, fn in seeds.SEEDS.items()}


def test_every_cross_check_agrees_to_round_off(reports: dict[str, seeds.SeedReport]) -> None:
    for rep in reports.values():
        assert rep.rows
        assert rep.notes
        for name, err in rep.checks.items():
            print(f"\nseed {rep.seed} {name}: {err:.1e}")
            assert err < XCHECK, (rep.seed, name)
    assert len(reports["004"].checks) == 2  # 004: LE vs NE and LE vs RNEA


def test_seed000_swing_and_eq9() -> None:
    r = seeds.swing_5kmh()
    full = r["lagrange"]
    # single swing: the gait's swing share of its stride; the samples inside an interval span
    # its length less up to two of the 2,000 sample steps (+1e-9: round-off)
    gait = normal_gait(seeds.SEED000_SPEED_KMH, seeds.SEED000_SUBJECT[1])
    swing, step = (1.0 - gait.stance_fraction) * gait.stride_time, gait.stride_time / 2000
    assert swing - 2 * step - 1e-9 <= r["t"][-1] - r["t"][0] <= swing
    for key in ("rnea", "newton_euler"):
        np.testing.assert_allclose(r[key], full, atol=XCHECK)
    # the plant's segments are at the paper's D-H lengths
    sub = seeds.seed000_subject()
    assert (sub.segments["thigh"].length, sub.segments["shank"].length) == (0.505, 0.38)
    # eq. 9 drops couplings and has a sign error: it is far off (measured 40 / 7.6 N m rms
    # at hip / knee); 3 N m is a discrimination threshold, not an accuracy bound: 3e9 x the
    # round-off a correct formulation agrees to, 30 % of the knee torque's 9.8 N m rms
    rms = np.sqrt(np.mean((r["eq9_printed"] - full) ** 2, axis=0))
    assert rms.min() > 3.0


def test_seed001_tables_and_our_static_torques() -> None:
    assert [row[0] for row in seeds.SEED001_TABLE2] == list("abcde")
    dist = [row[1] for row in seeds.SEED001_TABLE2]
    assert dist == sorted(dist)
    res = seeds.lifting()
    for case, r in res.items():
        np.testing.assert_allclose(r["c"], r["rnea"], atol=XCHECK)
        assert np.abs(r["residual"]).max() < XCHECK
        # quasi-static lift: the velocity terms are small beside gravity (measured 1.6-2.7 %;
        # 10 % is a threshold for "small", not derived)
        assert np.abs(r["h"]).max() < 0.1 * np.abs(r["c"]).max()
        # the paper's columns are not tau = D q'' + h + c of a slow lift (see notes): its
        # torque is a few % of its gravity term at every joint (a check of the published
        # numbers themselves, at most 3.7 %; fixed data, nothing measured)
        for tau_p, _, c_p in seeds.SEED001_TABLES3_7[case].values():
            assert abs(tau_p) < 0.05 * abs(c_p)
    # knee flexion grows from standing (a) to the deepest posture (e)
    knee = [res[c]["joints"][1] for c in "abcde"]
    assert knee == sorted(knee)


def test_seed003_regressions_reproduce_table_2_2() -> None:
    tab = seeds.SEED003_TABLE2_2
    for side in ("r", "l"):  # to its printed precision (0.01 kg)
        assert abs(seeds.foot_mass_003(side) - tab[f"foot_{side}"][0]) <= 0.005 + 1e-12
    rows = seeds.seed003(simulate=False).rows
    for key, moduli in seeds.SEED003_APPENDIX_B.items():
        row = next(r for r in rows if r.quantity == f"Appendix B modulus {key}")
        assert row.ours == pytest.approx(moduli[0], abs=1e-12)
    for seg in ("thigh", "calf"):
        for side in ("r", "l"):
            c = seeds.implied_circumference_003(seg, side)
            assert 0.3 < c < 0.5  # plausible adult circumferences
            mass, _, flex, _, _ = tab[f"{seg}_{side}"]
            length = seeds.SEED003_TABLE2_1[f"{seg}_length"][side]
            fixed = seeds.cylinder_moi_003(mass, length, c, corrected=True)[0]
            printed = seeds.cylinder_moi_003(mass, length, c, corrected=False)[0]
            # cylinder with r = C / 2 pi: 4-9 % from the table (a uniform cylinder is not the
            # tapered segment the table's regressions describe; 10 % is not derived); the
            # formula as printed (C for r) gives (2 pi)^2 x its radial term: far off
            assert abs(fixed / flex - 1) < 0.10
            assert printed / flex > 1.7
    assert seeds.implied_circumference_003("calf", "r") == seeds.implied_circumference_003(
        "calf", "l")


def test_seed003_direct_simulation(reports: dict[str, seeds.SeedReport]) -> None:
    row = next(r for r in reports["003"].rows if r.quantity.startswith("direct sim"))
    # standing: the ground carries the weight; 2 % not derived (measured 1e-4 off)
    assert row.ours == pytest.approx(1.0, abs=0.02)


def test_seed004_motor_rule_and_posture() -> None:
    r = seeds.sit_to_stand()
    np.testing.assert_allclose(r["lagrange_euler"], r["newton_euler"], atol=XCHECK)
    np.testing.assert_allclose(r["lagrange_euler"], r["rnea"], atol=XCHECK)
    peaks = np.abs(r["lagrange_euler"]).max(axis=0) / seeds.SEED004_SUBJECT[0]
    # "~1 N m per kg" is a one-figure rule: the largest joint peak within 30 % of it
    assert abs(peaks.max() / seeds.SEED004_RULE - 1.0) < 0.3
    assert np.argmax(peaks) == 1  # the knee sizes the motor
    foot = make_subject(*seeds.SEED004_SUBJECT).foot
    assert foot.heel_x < r["com_x"][0] < foot.toe_x  # seat-off over the feet
    np.testing.assert_allclose(r["joints"][-1], 0.0, atol=1e-12)  # ends upright


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="exo")
    seeds_cmd.add_parser(p.add_subparsers(dest="command", required=True))
    return p


def test_cli_prints_a_seed(capsys: pytest.CaptureFixture[str]) -> None:
    """``exo seeds 000`` (cli.build_parser registers the same parser)."""
    args = _parser().parse_args(["seeds", "000"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "seed 000" in out
    assert "cross-checks" in out
    with pytest.raises(SystemExit):
        _parser().parse_args(["seeds", "002"])
