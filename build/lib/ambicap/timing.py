"""Wall-clock time per named stage, for the per-stage figures of the tracker and the cues.

``timer = StageTimer()``, then ``with timer("cues"): ...`` adds the block's
milliseconds to ``timer.ms["cues"]``; ``timer.reset()`` starts a new frame.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager


class StageTimer:
    """Accumulates milliseconds per stage name (``ms``), in the order stages first ran."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.ms[stage] = self.ms.get(stage, 0.0) + 1e3 * (time.perf_counter() - t0)

    def add(self, stage: str, ms: float) -> None:
        """Add ``ms`` milliseconds measured elsewhere to ``stage``."""
        self.ms[stage] = self.ms.get(stage, 0.0) + float(ms)

    def reset(self) -> None:
        self.ms = {}
