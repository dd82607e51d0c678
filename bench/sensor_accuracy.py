"""RMSE table of the IMU, accelerometer-only and marker estimators on synthetic 5 km/h walks.

Writes synthetic bags (65 kg, 1.78 m, treadmill, two plates at 1000 Hz, realistic sensor
noise: see exo_sim/imu.py and exo_pipeline/sensor_inputs.SynthSensors), runs
``exo process``'s path with each input kind and estimator, and compares with the truth
topics after a 1 s warm-up. Usage: ``python bench/sensor_accuracy.py [--duration S]``.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from exo_io.config import load_config, parse_config
from exo_msgs_py import topics
from exo_pipeline.offline import process_bag
from exo_pipeline.sensor_inputs import SynthSensors, truth_errors
from exo_sim.walk_bag import SynthSettings, synth_config, write_synthetic

ROOT = Path(__file__).resolve().parents[1]
JOINT_COLS = {"hip": (3, 6), "knee": (4, 7), "ankle": (5, 8)}
TAU_COLS = {"hip": (0, 3), "knee": (1, 4), "ankle": (2, 5)}


def _cases(tmp: Path, duration: float, seed: int) -> list[tuple[str, str, Path, object]]:
    base = SynthSettings(duration=duration, seed=seed, joint_states=True)
    bags = {
        "imu": SynthSensors(imu_segments=topics.IMU_SEGMENTS),
        "accel-only": SynthSensors(imu_segments=topics.IMU_SEGMENTS, accel_only=True),
        "markers": SynthSensors(markers=True, occlusions=10),
    }
    paths = {}
    for kind, sens in bags.items():
        paths[kind] = tmp / kind
        write_synthetic(paths[kind], replace(base, sensors=sens))
    imu_cfg = load_config(ROOT / "config" / "imu_walk.yaml")
    lab_cfg = load_config(ROOT / "config" / "lab_walk.yaml")
    js_cfg = parse_config(synth_config(base, filter="rts", noise_std=0.0087))
    js_causal = parse_config(synth_config(base, filter="kalman", noise_std=0.0087))
    return [
        ("imu (gyro+accel)", "chain EKF", paths["imu"], imu_cfg),
        ("imu (gyro+accel)", "complementary", paths["imu"], _sensors(imu_cfg, "complementary")),
        ("accel-only", "chain EKF (no gyro)", paths["accel-only"], imu_cfg),
        ("accel-only", "incl. low-pass", paths["accel-only"], _sensors(imu_cfg, "complementary")),
        ("markers (1 mm)", "Kalman+RTS", paths["markers"], lab_cfg),
        ("markers (1 mm)", "Kalman causal", paths["markers"], _filter(lab_cfg, "kalman")),
        ("joint angles 0.5deg", "Kalman+RTS", paths["markers"], js_cfg),
        ("joint angles 0.5deg", "Kalman causal", paths["markers"], js_causal),
    ]


def _sensors(cfg: object, estimator: str) -> object:
    return replace(cfg, sensors={**cfg.sensors, "estimator": estimator})  # type: ignore[attr-defined]


def _filter(cfg: object, method: str) -> object:
    return replace(cfg, filter=replace(cfg.filter, method=method))  # type: ignore[attr-defined]


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cases = _cases(Path(tmp), args.duration, args.seed)
        head = (
            f"{'input':<20}{'estimator':<21}"
            f"{'angle deg h/k/a':>17}{'vel deg/s h/k/a':>18}{'acc deg/s2 h/k/a':>19}"
            f"{'torque Nm h/k/a':>18}{'tilt':>6}{'px mm':>7}"
        )
        print(head)
        print("-" * len(head))
        for kind, name, bag, cfg in cases:
            res = process_bag(bag, cfg, show_progress=False)  # type: ignore[arg-type]
            e = truth_errors(bag, res, skip=1.0)

            def cols(arr: np.ndarray, table: dict, deg: bool = True) -> str:
                v = [float(np.mean(arr[list(ix)])) for ix in table.values()]
                v = [np.rad2deg(x) if deg else x for x in v]
                return "/".join(f"{x:.2f}" if x < 10 else f"{x:.0f}" for x in v)

            print(
                f"{kind:<20}{name:<21}{cols(e['q'], JOINT_COLS):>17}"
                f"{cols(e['qd'], JOINT_COLS):>18}{cols(e['qdd'], JOINT_COLS):>19}"
                f"{cols(e['tau'], TAU_COLS, False):>18}"
                f"{np.rad2deg(e['q'][2]):>6.2f}{1e3 * e['q'][0]:>7.1f}"
            )
    print("\nRMSE over both legs (mean of right and left), after 1 s; torque via the plates")


if __name__ == "__main__":
    main()
