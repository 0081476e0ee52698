"""``StageTimer``: wall time per sample of each stage of the closed loop (Figure 2)."""

from __future__ import annotations

from time import perf_counter

import numpy as np

STAGES = ("wrench", "allocate", "command", "quads", "plant", "record")
"""The closed loop's stages, in the order a sample runs them."""

_WIDTH = len(STAGES)


class StageTimer:
    """Seconds spent in each of ``STAGES`` at each of ``steps`` samples, ``times`` ``(steps,
    len(STAGES))``. ``start()`` before a sample, ``lap(k, j)`` at the end of stage ``j``:
    each lap is the time since the previous one (kept in a flat list while the loop runs: a
    list item store costs less than a 2-D array's)."""

    def __init__(self, steps: int):
        self._steps = steps
        self._laps = [0.0] * (steps * _WIDTH)
        self._last = 0.0

    def start(self) -> None:
        self._last = perf_counter()

    def lap(self, k: int, stage: int) -> None:
        now = perf_counter()
        self._laps[k * _WIDTH + stage] = now - self._last
        self._last = now

    @property
    def times(self) -> np.ndarray:
        """The laps ``(steps, len(STAGES))`` (s), a new array."""
        return np.array(self._laps).reshape(self._steps, _WIDTH)

    def total(self, *stages: str) -> np.ndarray:
        """Per-sample sum ``(steps,)`` of the named stages."""
        return self.times[:, [STAGES.index(s) for s in stages]].sum(axis=1)
