"""What real skin markers add to a synthetic trial: a constant placement error per marker
and soft-tissue motion, both in the marker's segment frame, so the marker path is tested on
markers that do not sit where the reconstruction assumes.

Soft-tissue artefact follows the adjacent joint's motion (thigh markers the most, with knee
flexion; Cappozzo et al. 1996, Clin Biomech 11:90; Leardini et al. 2005, Gait Posture
21:212): each marker moves along its own fixed random direction by ``skin_mm`` times the
segment's gain times the driving angle's departure from its mean (rad).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from exo_core.names import COORDINATES
from exo_sensors.markers import Placement

SKIN_DRIVER = {"pelvis": "hip", "thigh": "knee", "shank": "knee", "foot": "ankle"}
"""The joint whose angle drives a segment's soft-tissue motion (hip: both hips' mean)."""
SKIN_GAIN = {"pelvis": 0.3, "thigh": 1.0, "shank": 0.5, "foot": 0.3}
"""Soft-tissue amplitude per segment relative to the thigh's (thigh > shank > pelvis, foot)."""


@dataclass(frozen=True)
class MarkerArtefacts:
    """``placement_mm``: std per axis of each marker's constant offset; ``skin_mm``: soft
    tissue displacement per rad of the driving joint's motion for a thigh marker.
    """

    placement_mm: float = 0.0
    skin_mm: float = 0.0

    @property
    def any(self) -> bool:
        """True when the artefacts move any marker."""
        return self.placement_mm > 0.0 or self.skin_mm > 0.0


def _kind(segment: str) -> str:
    return segment.rsplit("_", 1)[0]


def misplaced(layout: Mapping[str, Placement], mm: float, rng: np.random.Generator
              ) -> dict[str, Placement]:
    """``layout`` with every marker moved by a normal offset of ``mm`` std per axis."""
    if mm <= 0.0:
        return dict(layout)
    return {name: replace(p, position=p.position + rng.normal(0.0, mm * 1e-3, 3))
            for name, p in layout.items()}


def skin_offsets(layout: Mapping[str, Placement], q: np.ndarray, mm: float,
                 rng: np.random.Generator) -> np.ndarray:
    """(T, M, 3) soft-tissue displacements (m, segment frames) at coordinates ``q`` (T, 9)."""
    out = np.zeros((q.shape[0], len(layout), 3))
    if mm <= 0.0:
        return out
    for j, p in enumerate(layout.values()):
        kind = _kind(p.segment)
        side = p.segment.rsplit("_", 1)[-1] if "_" in p.segment else ""
        driver = SKIN_DRIVER[kind]
        if side:
            angle = q[:, COORDINATES.index(f"{driver}_{side}")]
        else:
            angle = 0.5 * (q[:, COORDINATES.index(f"{driver}_r")]
                           + q[:, COORDINATES.index(f"{driver}_l")])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        out[:, j] = (mm * 1e-3 * SKIN_GAIN[kind]) * (angle - angle.mean())[:, None] * u
    return out
