"""Contract topics written by the importers, time-ordered: joint states, plate wrenches,
marker sets and IMU samples (each importer gathers arrays, this writes them).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exo_core.errors import InputError  # noqa: F401  (importers raise it from here)
from exo_io.bagio import BagWriter, open_writer, set_floats
from exo_msgs_py import topics

JOINT_STATE = topics.JOINT_STATE_MSG
WRENCH = topics.WRENCH_MSG
MARKER_SET = topics.MARKER_SET_MSG
IMU = topics.IMU_MSG
POINT = topics.POINT_MSG
_NOT_GIVEN = np.array([-1.0] + [0.0] * 8)


@dataclass(frozen=True)
class Series:
    """One topic's samples: stamps (T,) and what each message carries."""

    kind: str  # joint_states | wrench | markers | imu
    name: str  # plate name, IMU segment, or "" for joint states and markers
    t: np.ndarray
    values: dict[str, np.ndarray]
    labels: tuple[str, ...] = ()  # joint or marker names

    def write(self, w: BagWriter, k: int) -> None:
        """Write sample ``k``."""
        t = float(self.t[k])
        v = {key: arr[k] for key, arr in self.values.items()}
        if self.kind == "joint_states":
            msg = w.new(JOINT_STATE)
            msg.name = list(self.labels)
            nan = np.full(len(self.labels), np.nan)
            set_floats(msg, position=v["position"], velocity=nan, effort=nan)
            w.write(topics.JOINT_STATES_MEASURED, JOINT_STATE, t, msg)
        elif self.kind == "wrench":
            msg = w.new(WRENCH)
            msg.header.frame_id = f"forceplate_{self.name}"
            f, m = msg.wrench.force, msg.wrench.torque
            f.x, f.y, f.z = (float(x) for x in v["force"])
            m.x, m.y, m.z = (float(x) for x in v["moment"])
            w.write(topics.forceplate_wrench(self.name), WRENCH, t, msg)
        elif self.kind == "markers":
            msg = w.new(MARKER_SET)
            msg.header.frame_id = "world"
            msg.names = list(self.labels)
            pts = []
            for p in v["position"]:
                pt = w.new(POINT)
                pt.x, pt.y, pt.z = (float(x) for x in p)
                pts.append(pt)
            msg.positions = pts
            w.write(topics.MOCAP_MARKERS, MARKER_SET, t, msg)
        else:
            self._write_imu(w, t, v)

    def _write_imu(self, w: BagWriter, t: float, v: dict[str, np.ndarray]) -> None:
        msg = w.new(IMU)
        msg.header.frame_id = f"imu_{self.name}"
        la, av, ori = msg.linear_acceleration, msg.angular_velocity, msg.orientation
        la.x, la.y, la.z = (float(x) for x in v["accel"])
        msg.linear_acceleration_covariance = np.zeros(9)
        gyro = v.get("gyro")
        if gyro is not None and np.isfinite(gyro).all():
            av.x, av.y, av.z = (float(x) for x in gyro)
            msg.angular_velocity_covariance = np.zeros(9)
        else:
            msg.angular_velocity_covariance = _NOT_GIVEN.copy()
        quat = v.get("quat")  # x y z w
        if quat is not None and np.isfinite(quat).all():
            ori.x, ori.y, ori.z, ori.w = (float(x) for x in quat)
            msg.orientation_covariance = np.zeros(9)
        else:
            ori.w = 1.0
            msg.orientation_covariance = _NOT_GIVEN.copy()
        w.write(topics.imu(self.name), IMU, t, msg)


def write_series(out: str | Path, series: Sequence[Series]) -> int:
    """Write every series to a new mcap bag at ``out`` in stamp order; returns messages."""
    order: Iterable[tuple[float, int, int]] = sorted(
        (float(s.t[k]), i, k) for i, s in enumerate(series) for k in range(len(s.t)))
    n = 0
    with open_writer(out) as w:
        for _, i, k in order:
            series[i].write(w, k)
            n += 1
    return n
