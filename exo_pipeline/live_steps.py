"""The streaming sizing stage (no rclpy here), and the gait stage's names
(:mod:`exo_pipeline.gait_step`) for the live nodes.

The offline pipeline (:mod:`exo_pipeline.gait_outputs`, :mod:`exo_pipeline.sizing_outputs`)
sees a whole trial; the steps take one inverse-dynamics frame at a time (time,
coordinates, velocities, accelerations, torques, foot loads) and call the same detectors of
:mod:`exo_sensors` in the same order, so that replaying the offline frames through them gives
the offline *causal* variant (:func:`exo_pipeline.gait_step.replay_gait`,
:func:`replay_sizing` run them over a processed trial):

* events: ``PlateContactDetector`` (unrefined: the offline refinement of plate events walks
  forward in time for toe off and uses the whole record's noise floor) and
  ``FootKinematicsDetector`` exactly as ``gait_outputs.kinematic_events``;
* phase: ``GaitPhaseEstimator`` fed in detection order with toe off predicted, i.e.
  ``run_phases(events, t, live=True)``; the source is the plates when plates are configured,
  else foot kinematics (offline decides with hindsight);
* activity: ``walking`` from the frame at which both legs have a complete stride (offline
  labels the whole trial); otherwise sit-to-stand by the causal ``SitToStandDetector``,
  reported once the centre of mass has risen half of ``rise_min`` above its height at the
  detected start and while no toe off has been seen (walking also moves the centre of mass
  past ``v_on``; offline rules walking out with hindsight);
* sizing: ``size_actuators`` over the frames so far, with the heel strikes so far, after
  each completed right-leg stride; offline writes these messages too, then a final one
  from the hindsight pass (``sizing_outputs.write_result_sizing``: refined heel strikes).
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from exo_core.names import COORDINATES, JOINTS
from exo_pipeline.gait_step import FOOT, GaitFrame, GaitStep, foot_fz  # noqa: F401
from exo_sensors import gait_events as ge
from exo_sizing.catalogue import SizingError, SizingSettings
from exo_sizing.ranks import SortedColumns
from exo_sizing.selection import CycleCache, SizingResult, size_actuators
from exo_sizing.streaming import (
    DemandChunk,
    StatsChunk,
    demand_chunk,
    merge_demand,
    merge_stats,
    select_chunks,
    stats_chunk,
    whole_stats,
)

_KEEP = 4  # with an unbounded history, older chunks are merged into the first

_JOINT_IDX = [COORDINATES.index(j) for j in JOINTS]


def _split(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """tau, qd, qdd of sizing rows (their last axis: tau, qd, qdd of ``JOINTS``)."""
    n = len(JOINTS)
    return rows[..., :n], rows[..., n : 2 * n], rows[..., 2 * n :]


@dataclass
class _Chunk:
    """Frames ``i0`` to ``i1`` (exclusive, frame numbers since the start) of one chunk and
    their reductions (motor demand, statistics).
    """

    i0: int
    i1: int
    demand: DemandChunk
    stats: StatsChunk


_ROW = 3 * len(JOINTS)


@dataclass
class _Frames:
    """Every frame kept, appended in place: times and rows (tau, qd, qdd of ``JOINTS``);
    frame ``i`` (numbered since the start) sits at ``i - base``. Growing or dropping frames
    makes new arrays, so a view handed out earlier never changes.
    """

    t: np.ndarray = field(default_factory=lambda: np.empty(1024))
    rows: np.ndarray = field(default_factory=lambda: np.empty((1024, _ROW)))
    base: int = 0  # frame number of t[0]
    end: int = 0  # frame number after the last

    def append(self, t: float, row: np.ndarray) -> None:
        """Add one frame."""
        k = self.end - self.base
        if k == self.t.size:
            self.t = np.concatenate([self.t, np.empty(self.t.size)])
            self.rows = np.concatenate([self.rows, np.empty(self.rows.shape)])
        self.t[k] = t
        self.rows[k] = row
        self.end += 1

    def view(self, i0: int, i1: int) -> tuple[np.ndarray, np.ndarray]:
        """Times and rows of frames ``i0`` to ``i1`` (views)."""
        return self.t[i0 - self.base : i1 - self.base], self.rows[i0 - self.base : i1 - self.base]

    def drop(self, first: int) -> None:
        """Forget the frames before ``first`` (copied out once half the space is unused)."""
        if first - self.base > self.t.size // 2:
            k = first - self.base
            self.t, self.rows = self.t[k:].copy(), self.rows[k:].copy()
            self.base = first


@dataclass
class SizingStep:
    """Actuator sizing over the frames so far, after every completed right-leg stride.

    Frames are kept in chunks of about ``chunk`` s, closed at each sizing; each chunk's motor
    demand and statistics are reduced once (:mod:`exo_sizing.streaming`), its values inserted
    once into sorted columns for the percentiles (:mod:`exo_sizing.ranks`), and per-cycle
    statistics computed once, so a sizing does not go over the frames kept again.
    ``history``: seconds of frames kept (bounded memory live), trimmed one whole chunk at a
    time, so the statistics cover between ``history`` and ``history + chunk`` s; a bag
    shorter than that is sized exactly as offline. With an infinite ``history`` (offline)
    the older chunks' reductions are merged into one. Heel strikes come from the plate
    detector with the sizing threshold (``on = strike_threshold``, ``off`` half of it),
    unrefined.
    """

    settings: SizingSettings
    history: float = 120.0
    chunk: float = 1.0
    chunks: deque[_Chunk] = field(default_factory=deque)
    kept: _Frames = field(default_factory=_Frames)
    open_from: int = 0  # frame number of the open chunk's first frame
    ranks: SortedColumns = field(default_factory=lambda: SortedColumns(2 * len(JOINTS)))
    strikes: dict[str, list[float]] = field(default_factory=lambda: {leg: [] for leg in ge.LEGS})
    detectors: dict[str, ge.PlateContactDetector] = field(default_factory=dict)
    cycle_cache: CycleCache = field(default_factory=CycleCache)
    loaded: bool = False  # a foot was loaded above the threshold (else no events)
    published: int = 0

    def __post_init__(self) -> None:
        thr = self.settings.strike_threshold
        self.detectors = {leg: ge.PlateContactDetector(leg, on=thr, off=thr / 2) for leg in ge.LEGS}

    @property
    def frames(self) -> int:
        """Frames kept."""
        return self.kept.end - (self.chunks[0].i0 if self.chunks else self.open_from)

    @property
    def kept_t(self) -> np.ndarray:
        """Times of the frames in closed chunks."""
        if not self.chunks:
            return np.empty(0)
        return self.kept.view(self.chunks[0].i0, self.chunks[-1].i1)[0]

    def step(
        self,
        t: float,
        tau: np.ndarray,
        qd: np.ndarray,
        qdd: np.ndarray,
        fz: Mapping[str, float],
    ) -> tuple[float, SizingResult] | None:
        """Feed one frame (``COORDINATES`` order; ``fz``: leg -> vertical foot force, N, see
        :func:`foot_fz`); (cycle end, sizing) when a right-leg stride completes, else None.
        """
        i = _JOINT_IDX
        return self.step_row(t, np.concatenate([tau[i], qd[i], qdd[i]]), fz)

    def step_row(
        self, t: float, row: np.ndarray, fz: Mapping[str, float]
    ) -> tuple[float, SizingResult] | None:
        """:meth:`step` with ``row`` = tau, qd, qdd of ``JOINTS`` (18 values)."""
        self.kept.append(t, row)
        end = None
        for leg, det in self.detectors.items():
            f = fz[leg]
            self.loaded = self.loaded or f > self.settings.strike_threshold
            for e in det.step(t, f):
                if e.event == ge.HEEL_STRIKE:
                    self.strikes[leg].append(e.time)
                    if leg == "right" and len(self.strikes[leg]) >= 2:
                        end = e.time
        if end is None:
            if t - self.kept.view(self.open_from, self.open_from + 1)[0][0] >= self.chunk:
                self._close()
            return None
        return end, self.size(end)

    def _close(self) -> None:
        """Close the open chunk (reduce its motor demand and statistics, sort its values
        in), then trim the history.
        """
        i0, i1 = self.open_from, self.kept.end
        if i1 == i0:
            return
        t, rows = self.kept.view(i0, i1)
        prev = None
        if self.chunks:
            pt, prow = self.kept.view(i0 - 1, i0)
            prev = (float(pt[0]), *_split(prow[0]))
        tau, qd, qdd = _split(rows)
        demand = demand_chunk(t, tau, qd, qdd, self.settings, prev)
        stats = stats_chunk(t, tau, qd)
        self.ranks.add(*_rank_values(t, tau, qd))
        self.chunks.append(_Chunk(i0, i1, demand, stats))
        self.open_from = i1
        if np.isinf(self.history) and len(self.chunks) > _KEEP:  # nothing is ever trimmed
            a, b = self.chunks.popleft(), self.chunks.popleft()
            self.chunks.appendleft(_Chunk(
                a.i0, b.i1, merge_demand(a.demand, b.demand), merge_stats(a.stats, b.stats),
            ))  # fmt: skip
        trimmed = False
        while len(self.chunks) > 1 and t[-1] - self._last_t(self.chunks[0]) > self.history:
            old = self.chunks.popleft()
            ot, orows = self.kept.view(old.i0, old.i1)
            self.ranks.remove(*_rank_values(ot, *_split(orows)[:2]))
            trimmed = True
        if trimmed:
            self.kept.drop(self.chunks[0].i0)
            t0 = float(self.kept.view(self.chunks[0].i0, self.chunks[0].i0 + 1)[0][0])
            for k in [k for k in self.cycle_cache if k[1] < t0]:
                del self.cycle_cache[k]
            # the last strike stays: it starts the next stride
            self.strikes = {leg: [s for s in hs if s >= t0] or hs[-1:]
                            for leg, hs in self.strikes.items()}  # fmt: skip

    def _last_t(self, c: _Chunk) -> float:
        return float(self.kept.view(c.i1 - 1, c.i1)[0][0])

    def size(self, end: float | None = None) -> SizingResult:
        """Sizing of the frames kept and the heel strikes up to ``end`` (None: all)."""
        self._close()
        if not self.chunks:
            raise SizingError("no frames to size")
        t, rows = self.kept.view(self.chunks[0].i0, self.chunks[-1].i1)
        tau, qd, qdd = _split(rows)
        events = None
        if self.loaded:
            lim = np.inf if end is None else end
            events = {}
            for leg, hs in self.strikes.items():
                h = np.asarray(hs, float)
                events[leg] = h[(h <= lim) & (h >= t[0])]
        self.published += 1
        picks = select_chunks([c.demand for c in self.chunks], self.settings)
        n = len(JOINTS)
        pct = self.ranks.percentiles([95, 99])  # (2, 2J): |tau| columns, then |qd|
        ranks = np.vstack([pct[:, :n], pct[:, n:]])
        whole = whole_stats([c.stats for c in self.chunks], t, tau, qd, ranks=ranks)
        return size_actuators(
            t, tau, qd, qdd, JOINTS, self.settings, events,
            selections=dict(zip(JOINTS, picks, strict=True)), cycle_cache=self.cycle_cache,
            whole=whole,
        )  # fmt: skip


def _rank_values(t: np.ndarray, tau: np.ndarray, qd: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``|tau|`` and ``|qd|`` side by side (n, 2J), and which of them the percentiles use:
    a joint's samples where the time, its torque and its speed are all finite.
    """
    ok = np.isfinite(t)[:, None] & np.isfinite(tau) & np.isfinite(qd)
    return np.abs(np.hstack([tau, qd])), np.hstack([ok, ok])


def replay_sizing(
    res: Any, settings: SizingSettings, history: float = 120.0, final: bool = True
) -> list[tuple[float | None, SizingResult]]:
    """The streaming sizing stage over a processed trial's frames (``exo_pipeline.offline.
    Result``): (stride end, sizing) after each completed right stride and, with ``final``,
    (None, sizing of every frame kept), what the live sizing node publishes for them.
    """
    from exo_pipeline.gait_step import frame_loads

    step = SizingStep(settings, history)
    out: list[tuple[float | None, SizingResult]] = []
    for k, e in enumerate(res.estimates):
        loads = frame_loads(res, k)
        fz = {leg: foot_fz(loads, leg) for leg in ge.LEGS}
        done = step.step(e.t, res.tau[k], e.qd, e.qdd, fz)
        if done is not None:
            out.append(done)
    if final:
        out.append((None, step.size()))
    return out


def sizing_fields(res: SizingResult) -> dict[str, Any]:
    """The ActuatorSizing fields of a sizing (``sizing_report.fill_message``) as a dict of
    plain values (picklable, for a worker process).
    """
    from types import SimpleNamespace

    from exo_pipeline.sizing_outputs import fill_message

    return dict(vars(fill_message(SimpleNamespace(), res)))


def packed_batch(
    frames: Sequence[tuple[float, np.ndarray, np.ndarray, np.ndarray, float, float]],
) -> np.ndarray:
    """Frames (t, tau, qd, qdd in ``COORDINATES`` order, then the vertical foot forces of
    ``ge.LEGS``) as the worker takes them: one (n, 21) array of t, tau, qd, qdd of
    ``JOINTS`` and the two forces, cheap to pickle. Packed a batch at a time, so that a
    frame costs the node only a tuple.
    """
    t, tau, qd, qdd, fz_r, fz_l = (np.asarray(c, float) for c in zip(*frames, strict=True))
    i = _JOINT_IDX
    return np.column_stack((t, tau[:, i], qd[:, i], qdd[:, i], fz_r, fz_l))


def sizing_worker(
    inbox: Any, conn: Any, settings: SizingSettings, history: float, nice: int = 0
) -> None:
    """A worker process's loop, ``nice`` added to its niceness first. ``inbox`` (a
    multiprocessing queue) brings batches of frames (:func:`packed_batch` arrays), ``"final"``
    (size everything so far) or ``None`` (stop);
    ``conn`` takes ``("ack", frames)`` after each batch, ``("sizing", end or None, fields,
    summary)`` for every sizing and ``("error", message)`` for a final sizing that failed.
    """
    os.nice(nice)
    step = SizingStep(settings, history)
    while True:
        item = inbox.get()
        if item is None:
            break
        done: list[tuple[float | None, SizingResult]] = []
        final = isinstance(item, str)  # "final"
        if final:
            try:
                done.append((None, step.size()))
            except ValueError as exc:  # SizingError: e.g. a single frame
                conn.send(("error", str(exc)))
                continue
        else:
            n = 3 * len(JOINTS)
            for row in item:
                fz = dict(zip(ge.LEGS, row[1 + n :].tolist(), strict=True))
                r = step.step_row(float(row[0]), row[1 : 1 + n], fz)
                if r is not None:
                    done.append(r)
        for end, res in done:
            fits = sum(js.selection.chosen is not None for js in res.joints)
            summary = {
                "cycles": res.cycles,
                "segmentation": res.segmentation,
                "fits": fits,
                "joints": len(res.joints),
                "frames kept": step.frames,
                "sizings": step.published,
            }
            conn.send(("sizing", end, sizing_fields(res), summary))
        if not final:
            conn.send(("ack", len(item)))
