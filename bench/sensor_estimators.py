"""Per-sample cost (us) of the IMU, accelerometer-only and marker estimators.

Times each estimator's causal ``step`` over a simulated 5 km/h walk (7 IMUs at 200 Hz;
16 markers at 100 Hz). Not a test: numbers depend on the machine. Usage:
``python bench/sensor_estimators.py``.
"""

from __future__ import annotations

import time

import numpy as np

from exo_dynamics.anthropometry import make_subject
from exo_dynamics.model import build_biped
from exo_msgs_py import topics
from exo_pipeline.steps import new_estimator
from exo_sensors.accel_only import AccelOnlyEKF
from exo_sensors.chain_ekf import ChainEKF, ChainSettings
from exo_sensors.complementary import ComplementaryFilter
from exo_sensors.imu_model import ImuReading, default_mounts
from exo_sensors.joint_filter import FilterSettings
from exo_sensors.markers import MarkerMap, MarkerModel, helen_hayes_layout, reconstruct
from exo_sim.gait_reference import normal_gait
from exo_sim.imu import simulate_imus
from exo_sim.walk import treadmill_kinematics


def _time(step, items) -> float:  # noqa: ANN001 - bench helper
    start = time.perf_counter()
    for t, x in items:
        step(t, x)
    return (time.perf_counter() - start) / len(items) * 1e6


def main() -> None:
    """Print microseconds per sample."""
    subject = make_subject(65.0, 1.78)
    biped = build_biped(subject)
    kin = treadmill_kinematics(biped, normal_gait(5.0, 1.78))
    mounts = default_mounts(biped, topics.IMU_SEGMENTS)
    st = simulate_imus(biped, kin, mounts, 4.0, 200.0)
    full = [
        (t, {s: ImuReading(st.gyro[k, i], st.accel[k, i]) for i, s in enumerate(st.segments)})
        for k, t in enumerate(st.t)
    ]
    print(f"{'estimator':<44}{'us/sample':>10}")
    rows = {
        "chain EKF, 7 IMUs (44 rows, 34 states)": ChainEKF(biped, mounts, ChainSettings()).step,
        "accel-only chain EKF, 7 IMUs": AccelOnlyEKF(biped, mounts).step,
        "complementary baseline, 7 IMUs": ComplementaryFilter(biped, mounts).step,
    }
    for name, step in rows.items():
        print(f"{name:<44}{_time(step, full):>10.0f}")
    mmap = MarkerMap()
    model = MarkerModel(biped, helen_hayes_layout(biped, mmap, subject.hip_separation))
    t_m = np.arange(400) / 100.0
    frames = [dict(zip(model.names, model.positions(q), strict=True)) for q in kin.coordinates(t_m)]
    bank = new_estimator(FilterSettings(method="kalman"))
    recon = _time(lambda _t, f: reconstruct(mmap, f), list(zip(t_m, frames, strict=True)))
    zs = [(t, reconstruct(mmap, f)) for t, f in zip(t_m, frames, strict=True)]
    kal = _time(bank.step, zs)
    print(f"{'markers -> coordinates (16 markers)':<44}{recon:>10.0f}")
    print(f"{'  + Kalman bank step (9 coordinates)':<44}{kal:>10.0f}")


if __name__ == "__main__":
    main()
