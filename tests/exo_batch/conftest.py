"""A small synthetic cohort for the batch tests (12 trials, different subjects and speeds),
written once per session with the product's own ``exo synth`` code.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from exo_sim.walk_bag import SynthSettings, plate_config, write_synthetic

# (id, speed km/h, mass kg, height m, condition)
COHORT = [
    (f"s{i:02d}", speed, mass, height, cond)
    for i, (speed, mass, height, cond) in enumerate([
        (3.5, 55.0, 1.60, "slow"), (4.0, 62.0, 1.68, "slow"), (4.0, 70.0, 1.75, "slow"),
        (4.5, 80.0, 1.85, "slow"), (5.0, 58.0, 1.62, "fast"), (5.5, 66.0, 1.72, "fast"),
        (6.0, 74.0, 1.80, "fast"), (6.5, 90.0, 1.92, "fast"), (5.0, 68.0, 1.76, "fast"),
        (4.5, 72.0, 1.70, "slow"),
    ])
]
DURATION = 4.0  # s: two to three strides at these speeds
PLATE_RATE = 500.0  # Hz


@dataclass
class Cohort:
    """Where the cohort lives and what the generator said about each trial."""

    root: Path
    config: Path
    manifest: Path
    facts: dict[str, dict[str, float]]  # id -> write_synthetic's facts
    ids: list[str]  # the trials that exist (not the corrupt and missing ones)

    def manifest_copy(self, dest: Path, trials: list[str] | None = None) -> Path:
        """A manifest at ``dest`` listing ``trials`` (default: all, incl. the bad ones)."""
        raw = yaml.safe_load(self.manifest.read_text())
        if trials is not None:
            raw["trials"] = [t for t in raw["trials"] if t["id"] in trials]
        raw["config"] = str(self.config)
        for t in raw["trials"]:
            t["bag"] = str(self.root / t["bag"])
        dest.write_text(yaml.safe_dump(raw))
        return dest


@pytest.fixture(scope="session")
def cohort(tmp_path_factory: pytest.TempPathFactory) -> Cohort:
    """Ten good trials, one corrupt (a truncated mcap), one missing, one long (20 s)."""
    root = tmp_path_factory.mktemp("cohort")
    facts = {}
    trials = []
    for tid, speed, mass, height, cond in COHORT:
        s = SynthSettings(speed_kmh=speed, duration=DURATION, mass=mass, height=height,
                          plate_rate=PLATE_RATE, seed=len(facts))
        facts[tid] = write_synthetic(root / tid, s)
        trials.append({"id": tid, "bag": tid, "subject": {"mass": mass, "height": height},
                       "tags": {"subject": tid.upper(), "condition": cond,
                                "speed": str(speed)}})
    corrupt = root / "corrupt"
    shutil.copytree(root / "s00", corrupt)
    mcap = next(corrupt.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 3])  # as a killed recorder leaves it
    trials.append({"id": "corrupt", "bag": "corrupt", "tags": {"condition": "slow"}})
    trials.append({"id": "missing", "bag": "no_such_bag", "tags": {"condition": "fast"}})
    facts["long"] = write_synthetic(
        root / "long", SynthSettings(duration=20.0, plate_rate=PLATE_RATE, seed=99)
    )
    config = root / "walk.yaml"
    config.write_text(yaml.safe_dump({
        "subject": {"mass": 65.0, "height": 1.78},
        "forceplates": plate_config(),
        "kinematics": {"filter": "kalman"},
    }))
    manifest = root / "manifest.yaml"
    manifest.write_text(yaml.safe_dump({"config": "walk.yaml", "trials": trials}))
    return Cohort(root, config, manifest, facts, [c[0] for c in COHORT])
