"""``StageTimer``: wall time per sample of each stage of the closed loop (Figure 2)."""

from __future__ import annotations

import time

import numpy as np

STAGES = ("wrench", "allocate", "command", "quads", "plant", "record")
"""The closed loop's stages, in the order a sample runs them."""


class StageTimer:
    """Seconds spent in each of ``STAGES`` at each of ``steps`` samples, ``times`` ``(steps,
    len(STAGES))``. ``start()`` before a sample, ``lap(k, j)`` at the end of stage ``j``:
    each lap is the time since the previous one."""

    def __init__(self, steps: int):
        self.times = np.zeros((steps, len(STAGES)))
        self._last = 0.0

    def start(self) -> None:
        self._last = time.perf_counter()

    def lap(self, k: int, stage: int) -> None:
        now = time.perf_counter()
        self.times[k, stage] = now - self._last
        self._last = now

    def total(self, *stages: str) -> np.ndarray:
        """Per-sample sum ``(steps,)`` of the named stages."""
        return self.times[:, [STAGES.index(s) for s in stages]].sum(axis=1)
