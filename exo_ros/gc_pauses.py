"""The interpreter's garbage-collection pauses, for a live process (no rclpy here).

A full (generation 2) collection walks every tracked object: about 60 ms for the suite's
100,000 objects after start-up (measured), long enough to overflow a 1 kHz sensor queue.
:func:`freeze_startup` moves everything allocated so far out of the collector's reach
(``gc.freeze``: imported modules, the model, the nodes), so later collections walk only what
the running suite allocated; :class:`GcPauses` times every collection through ``gc.callbacks``
and the nodes report it in ``/diagnostics``.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field


@dataclass(eq=False)
class GcPauses:
    """Count, longest and total pause of the cyclic collector, per generation."""

    count: list[int] = field(default_factory=lambda: [0, 0, 0])
    longest_s: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    total_s: float = 0.0
    frozen: int = 0  # objects frozen at start-up (gc.get_freeze_count walks them: 11 ms)
    _start: float | None = None

    def __call__(self, phase: str, info: dict[str, int]) -> None:
        """``gc.callbacks`` hook."""
        if phase == "start":
            self._start = time.perf_counter()
            return
        if self._start is None:
            return
        dt, self._start = time.perf_counter() - self._start, None
        g = info["generation"]
        self.count[g] += 1
        self.longest_s[g] = max(self.longest_s[g], dt)
        self.total_s += dt

    @property
    def installed(self) -> bool:
        """Whether collections are being timed."""
        return any(cb is self for cb in gc.callbacks)

    def install(self) -> GcPauses:
        """Start timing collections (idempotent); returns self."""
        if not self.installed:
            gc.callbacks.append(self)
        return self

    def remove(self) -> None:
        """Stop timing collections."""
        if self.installed:
            gc.callbacks.remove(self)

    def values(self) -> list[tuple[str, str]]:
        """Diagnostic key/values."""
        return [
            ("gc collections (gen 0/1/2)", "/".join(map(str, self.count))),
            (
                "gc longest pause ms (gen 0/1/2)",
                "/".join(f"{s * 1e3:.2f}" for s in self.longest_s),
            ),
            ("gc frozen objects", str(self.frozen)),
        ]


PROCESS = GcPauses()
"""The process's collector timings (installed by :func:`freeze_startup`)."""


def freeze_startup() -> int:
    """Collect once, then freeze every object alive (``gc.freeze``) and start timing
    collections in :data:`PROCESS`; returns the number of objects frozen.
    """
    gc.collect()
    gc.freeze()
    PROCESS.frozen = gc.get_freeze_count()
    PROCESS.install()
    return PROCESS.frozen
