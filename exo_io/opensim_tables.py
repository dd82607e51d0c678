"""OpenSim storage tables (.mot / .sto): the header up to ``endheader``, column labels, and
the numbers, as every OpenSim importer and comparison reads them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exo_core.errors import ExoError


class OpenSimError(ExoError, ValueError):
    """Raised for an OpenSim file that cannot be read or lacks what the mapping needs."""


@dataclass(frozen=True)
class Table:
    """An OpenSim storage table: header key/values, column labels and the data (rows, cols)."""

    header: dict[str, str]
    labels: tuple[str, ...]
    data: np.ndarray

    @property
    def time(self) -> np.ndarray:
        """The ``time`` column (s)."""
        return self["time"]

    @property
    def in_degrees(self) -> bool:
        """True when the header says the angles are in degrees."""
        return self.header.get("inDegrees", "no").strip().lower() == "yes"

    def __getitem__(self, label: str) -> np.ndarray:
        try:
            return self.data[:, self.labels.index(label)]
        except ValueError:
            raise OpenSimError(f"no column {label!r}; columns: {self.labels}") from None


def read_table(path: str | Path) -> Table:
    """Read an OpenSim .mot/.sto file: header lines up to ``endheader``, then a tab- or
    space-separated table whose first line holds the column labels.
    """
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    ends = [i for i, line in enumerate(lines) if line.strip().lower() == "endheader"]
    if not ends:
        raise OpenSimError(f"{path}: no 'endheader' line")
    header: dict[str, str] = {}
    for line in lines[:ends[0]]:
        key, eq, val = line.partition("=")
        if eq:
            header[key.strip()] = val.strip()
    body = [ln for ln in lines[ends[0] + 1:] if ln.strip()]
    if not body:
        raise OpenSimError(f"{path}: no column labels after 'endheader'")
    labels = tuple(body[0].split())
    try:
        data = np.array([[float(x) for x in ln.split()] for ln in body[1:]], dtype=float)
    except ValueError as exc:
        raise OpenSimError(f"{path}: non-numeric value in the table ({exc})") from None
    if data.ndim != 2 or data.shape[1] != len(labels):
        raise OpenSimError(f"{path}: rows do not have {len(labels)} columns")
    return Table(header, labels, data)
