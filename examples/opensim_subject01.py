"""Side-by-side table: the project's joint torques versus OpenSim's on ``subject01`` walking.

Data: OpenSim example Gait10dof18musc (CC BY 3.0; J. Higginson and C. John, University of
Delaware, John et al. 2012, CMBBE; OpenSim: Delp et al. 2007, Seth et al. 2018), shipped in
``validation/opensim_subject01_walk/`` (see its ``SOURCE.md``).

Run: ``PYTHONPATH=. python examples/opensim_subject01.py``; with ``--grf estimated`` the
ground reaction comes from the kinematics alone (no plates) and is compared with the plates.
"""

from __future__ import annotations

import argparse

import numpy as np

from validation import opensim_subject01 as osim
from validation.opensim_subject01 import BODY_MASS, compare_subject01

_RULES = ("vpp", "ren", "ren_vertical")
_CASES = [(c, r, "estimated") for c in osim.CONTACT_SOURCES for r in _RULES]
_DIAGNOSTICS = [("plates", r, tot) for tot in ("measured", "lumbar")
                for r in _RULES]


def estimated_grf() -> None:
    """Tables of the kinematics-only ground reaction: GRF and moment RMSE per phase for both
    contact sources and split rules, the diagnostics, and the measured double-support share.
    """
    runs = [osim.compare_subject01_estimated_grf(*case) for case in _CASES + _DIAGNOSTICS]
    first = runs[0]
    print(f"subject01, GRF from the kinematics (IK low-passed at 6 Hz, order 6); frames "
          f"{first.t[0]:.3f}-{first.t[-1]:.3f} s ({first.t.size}, excluded: "
          f"{first.excluded.size}); phases from the plates (Fz > 20 N); "
          f"body mass {first.body_mass:.1f} kg")
    print("\nGRF RMSE per foot, N (% body weight); COP x, mm (plate stance)")
    print(f"{'contact':10s} {'rule':12s} {'total':9s} {'foot':6s} {'phase':6s} "
          f"{'Fx':>13s} {'Fz':>13s} {'COPx':>6s}")
    for r in runs:
        for foot in ("foot_r", "foot_l"):
            for ph in osim.PHASES:
                fx, fz = r.grf[foot, "Fx", ph], r.grf[foot, "Fz", ph]
                print(f"{r.contact:10s} {r.rule:12s} {r.total:9s} {foot:6s} {ph:6s} "
                      f"{fx:6.1f} ({100 * fx / r.body_weight:4.1f}) "
                      f"{fz:6.1f} ({100 * fz / r.body_weight:4.1f}) "
                      f"{1000 * r.grf[foot, 'COPx', ph]:6.0f}")
    print("\nmoment RMSE vs OpenSim ID (vs the plate-based moments), N m | N m/kg vs OpenSim")
    joints = list(osim.JOINT_COLUMNS)
    print(f"{'contact':10s} {'rule':12s} {'total':9s} {'phase':6s} "
          + " ".join(f"{j:>13s}" for j in joints) + " | " + " ".join(f"{j:>7s}" for j in joints))
    for r in runs:
        for ph in osim.PHASES:
            print(f"{r.contact:10s} {r.rule:12s} {r.total:9s} {ph:6s} "
                  + " ".join(f"{r.moment[j, ph]:5.1f} ({r.moment_plates[j, ph]:5.1f})"
                             for j in joints)
                  + " | " + " ".join(f"{r.moment[j, ph] / r.body_mass:7.3f}" for j in joints))
    grf = osim.read_grf(osim.data_dir() / "subject01_walk_grf.mot")
    ds = osim.double_support_share(grf)
    dense = osim.double_support_share(grf, tuple(np.linspace(0.0, 1.0, 101)))
    print(f"\ntrailing foot's vertical force in double support ({len(ds['force'])} complete "
          "double supports, mean [min-max])")
    print(f"{'tau':>5s} {'F/F_total(t_hs)':>20s} {'F/F_total(t)':>20s} {'Ren STA':>8s} "
          f"{'smoothstep':>10s}")
    for k, tau in enumerate(ds["tau"]):
        f, s = ds["force"][:, k], ds["share"][:, k]
        print(f"{tau:5.2f} {f.mean():8.3f} [{f.min():.3f}-{f.max():.3f}] "
              f"{s.mean():8.3f} [{s.min():.3f}-{s.max():.3f}] {ds['ren'][k]:8.3f} "
              f"{ds['smoothstep'][k]:10.3f}")
    for key in ("force", "share"):
        m = dense[key].mean(axis=0)
        print(f"RMS over tau of {key}: Ren {np.sqrt(np.mean((m - dense['ren']) ** 2)):.3f}, "
              f"smoothstep {np.sqrt(np.mean((m - dense['smoothstep']) ** 2)):.3f}")


def main() -> None:
    """Print RMS, correlation and the right-stance peaks; last column: the same with OpenSim's
    moving knee emulated (the diagnostic that attributes the difference). ``--grf estimated``:
    :func:`estimated_grf` instead.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grf", choices=("plates", "estimated"), default="plates")
    if parser.parse_args().grf == "estimated":
        estimated_grf()
        return
    res = compare_subject01(cutoff_hz=6.0)
    knee = compare_subject01(cutoff_hz=6.0, knee="moving")
    lo, hi = res["window"]
    print(f"subject01 walk, {lo}-{hi} s, IK low-passed at 6 Hz, mass {BODY_MASS} kg; "
          "knees flexion-positive")
    print(f"{'joint':8s} {'RMS N m':>8s} {'N m/kg':>7s} {'max N m':>8s} {'corr':>7s}"
          f" {'RMS, OpenSim knee':>17s}")
    for j in res["rms"]:
        print(f"{j:8s} {res['rms'][j]:8.2f} {res['rms_per_kg'][j]:7.3f} "
              f"{res['max_abs'][j]:8.2f} {res['corr'][j]:7.4f} {knee['rms'][j]:17.2f}")
    print("\nright stance 0.618-1.410 s, OpenSim signs (knee + = extensor), N m")
    print(f"{'peak':14s} {'ours':>8s} {'OpenSim':>8s} {'diff':>7s} {'OpenSim knee':>13s}")
    for name, (ours, ref) in res["peaks"].items():
        print(f"{name:14s} {ours:8.1f} {ref:8.1f} {ours - ref:7.1f} {knee['peaks'][name][0]:13.1f}")


if __name__ == "__main__":
    main()
