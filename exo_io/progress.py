"""One progress bar on stderr for a whole command, stage by stage (reading, estimating,
writing, ...): each stage shows its name and its own count when it has one, and the elapsed
time keeps moving while a stage blocks in one call (reading a bag, encoding a topic).
"""

from __future__ import annotations

import sys
import threading
from typing import IO, Any

from tqdm import tqdm

TICK = 0.5
"""Seconds between redraws while a stage makes no counted progress."""


class StageBar:
    """A tqdm bar whose stages replace each other; disabled (every call a no-op) when
    ``enabled`` is false, or when ``file`` is not a terminal unless ``force``.
    """

    def __init__(self, enabled: bool = True, file: IO[str] | None = None,
                 force: bool = False) -> None:
        self._bar: Any = None
        self.stages: list[str] = []
        if not enabled:
            return
        self._bar = tqdm(total=None, file=file or sys.stderr, leave=False, desc="starting",
                         disable=False if force else None, dynamic_ncols=True)
        if self._bar.disable:
            self._bar = None
            return
        self._done = threading.Event()
        self._ticker = threading.Thread(target=self._tick, name="exo-progress", daemon=True)
        self._ticker.start()

    def _tick(self) -> None:
        while not self._done.wait(TICK):
            with self._bar.get_lock():
                self._bar.refresh()

    def stage(self, name: str, total: int | None = None, unit: str = "it") -> None:
        """Start stage ``name`` (with ``total`` steps of ``unit``, or uncounted)."""
        self.stages.append(name)
        if self._bar is None:
            return
        with self._bar.get_lock():
            self._bar.refresh()  # the stage before as it ended (its last count drawn)
            self._bar.unit = unit
            self._bar.reset()
            self._bar.total = total
            self._bar.set_description(name, refresh=True)

    def update(self, n: int = 1) -> None:
        """``n`` more steps of the current stage."""
        if self._bar is not None:
            self._bar.update(n)

    def close(self) -> None:
        """Remove the bar (``leave=False``) and stop the redraws."""
        if self._bar is not None:
            self._done.set()
            self._ticker.join()
            self._bar.refresh()  # the last stage as it ended
            self._bar.close()
            self._bar = None

    def __enter__(self) -> StageBar:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
