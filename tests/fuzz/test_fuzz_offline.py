"""Property tests of the offline path: every sample used or counted, no exception other
than the project's own clear errors, outputs finite or flagged.
"""

from __future__ import annotations

import copy
import itertools
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from strategies import FUZZ, VALUES, WRENCHES, joint_samples, stamp_streams

from exo_core.names import COORDINATES
from exo_io.bagio import BagError
from exo_io.config import ConfigError, load_config, parse_config
from exo_msgs_py import topics
from exo_pipeline.offline import ProcessError, Trial, process_bag, process_trial
from exo_pipeline.steps import InputStats, JointInput, PlateBuffer, StampGuard
from exo_sim.walk_bag import SynthSettings, write_synthetic

ROOT = Path(__file__).resolve().parents[2]
DEMO_CONFIG = ROOT / "config" / "demo.yaml"
CFG = load_config(DEMO_CONFIG)


@FUZZ
@given(stamp_streams())
def test_guard_keeps_a_strictly_increasing_finite_stream(stamps: list[float]) -> None:
    g = StampGuard()
    kept = [t for t in stamps if g.check(t) is None]
    assert all(np.isfinite(kept))
    assert all(b > a for a, b in itertools.pairwise(kept))


def _accounted(stats: InputStats) -> None:
    for topic in stats.topics():
        assert stats.used[topic] + stats.n_rejected(topic) == stats.received[topic], topic


@FUZZ
@given(
    st.data(),
    stamp_streams(n_max=60),
    stamp_streams(n_max=300, rate=1000.0),
)
def test_offline_path_counts_everything_and_flags_what_is_wrong(
    data: st.DataObject, js_stamps: list[float], plate_stamps: list[float]
) -> None:
    stats = InputStats()
    joints = JointInput(topics.JOINT_STATES_MEASURED, stats)
    plates = {n: PlateBuffer(n, topics.forceplate_wrench(n), stats, CFG.grf.max_gap)
              for n in CFG.plates}
    t_list, z_list, restarts = [], [], {}
    for t in js_stamps:
        names, pos = data.draw(joint_samples())
        z = joints.parse(t, names, pos)
        if z is not None:
            if joints.guard.resumed:
                restarts[len(t_list)] = joints.guard.resumed
            t_list.append(t)
            z_list.append(z)
    for t in plate_stamps:
        name = data.draw(st.sampled_from(sorted(plates)))
        f = data.draw(WRENCHES)
        plates[name].add(t, f[:3], f[3:])
    _accounted(stats)
    trial = Trial(np.array(t_list), np.array(z_list).reshape(-1, len(COORDINATES)), None,
                  plates, stats, restarts=restarts)
    try:
        res = process_trial(trial, CFG)
    except ProcessError as exc:  # nothing usable: a clear message
        message = str(exc)
        assert message
        return
    assert res.frames == len(t_list)
    tau = res.tau
    bad = ~np.isfinite(tau).all(axis=1)
    if bad.any():
        # a non-finite torque only where its inputs were not finite, and then flagged
        assert res.notes or stats.notes, "non-finite torques without a note"


def _set(raw: dict, path: list[str], value: object) -> None:
    node = raw
    for key in path[:-1]:
        nxt = node.get(key)
        if not isinstance(nxt, dict):
            nxt = node[key] = {}
        node = nxt
    node[path[-1]] = value


CONFIG_KEYS = st.sampled_from([
    ["subject", "mass"], ["subject", "height"], ["subject", "table"], ["subject", "segments"],
    ["subject", "segments", "thigh", "length"], ["subject", "urdf"], ["subject", "nope"],
    ["forceplates", "right", "position"], ["forceplates", "right", "rpy"],
    ["forceplates", "right", "threshold"], ["forceplates", "right", "foot"],
    ["forceplates", "x"], ["kinematics", "filter"], ["kinematics", "jerk_psd"],
    ["kinematics", "noise_std"], ["kinematics", "max_gap"], ["kinematics", "order"],
    ["grf", "max_gap"], ["grf", "source"], ["grf", "split"], ["sensors", "imu"],
    ["markers"], ["treshold"],
])
CONFIG_VALUES = st.one_of(
    VALUES, st.integers(-10**20, 10**20), st.text(max_size=20),
    st.sampled_from(["5e-2", "1e3", "kalman", "rts", "auto", "foot_r", "", "nan", "1e999"]),
    st.lists(VALUES, max_size=4), st.none(), st.booleans(),
    st.dictionaries(st.text(max_size=5), VALUES, max_size=3),
)


@FUZZ
@given(st.lists(st.tuples(CONFIG_KEYS, CONFIG_VALUES), min_size=1, max_size=4))
def test_config_is_valid_or_a_config_error(edits: list[tuple[list[str], object]]) -> None:
    raw = copy.deepcopy(yaml.safe_load(DEMO_CONFIG.read_text()))
    for path, value in edits:
        _set(raw, path, value)
    try:
        cfg = parse_config(raw, "fuzz.yaml")
    except ConfigError as exc:
        message = str(exc)
        assert message.startswith("fuzz.yaml")
        return
    assert cfg.subject.mass > 0
    assert cfg.filter.max_gap > 0


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("fuzzbag") / "walk"
    write_synthetic(bag, SynthSettings(duration=1.5, plate_rate=500.0))
    return bag


@contextmanager
def _time_limit(seconds: int) -> Iterator[None]:
    def fail(*_: object) -> None:
        raise TimeoutError(f"no answer within {seconds} s (a hang?)")

    old = signal.signal(signal.SIGALRM, fail)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@FUZZ
@given(data=st.data())
def test_malformed_bags_give_a_clear_error(small_bag: Path, data: st.DataObject,
                                           tmp_path_factory: pytest.TempPathFactory) -> None:
    bag = tmp_path_factory.mktemp("bad") / "walk"
    bag.mkdir()
    mcap = next(small_bag.glob("*.mcap"))
    body = bytearray(mcap.read_bytes())
    meta = (small_bag / "metadata.yaml").read_text()
    how = data.draw(st.sampled_from(["truncate", "bytes", "metadata", "empty"]))
    if how == "truncate":
        body = body[: data.draw(st.integers(0, len(body) - 1))]
    elif how == "bytes":
        at = data.draw(st.integers(0, len(body) - 1))
        junk = data.draw(st.binary(min_size=1, max_size=64))
        body[at : at + len(junk)] = junk
    elif how == "metadata":
        cut = data.draw(st.integers(0, len(meta)))
        meta = meta[:cut] + data.draw(st.text(max_size=20))
    else:
        body = bytearray()
    (bag / mcap.name).write_bytes(bytes(body))
    (bag / "metadata.yaml").write_text(meta)
    with _time_limit(60):
        try:
            res = process_bag(bag, CFG, None, show_progress=False)
        except (BagError, ProcessError) as exc:
            message = str(exc)
            assert message
            return
    _accounted(res.stats)
