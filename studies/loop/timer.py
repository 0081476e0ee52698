"""``StageTimer``: wall time per sample of each stage of the closed loop (Figure 2)."""

from __future__ import annotations

from time import perf_counter

import numpy as np

STAGES = ("wrench", "allocate", "command", "quads", "plant", "record")
"""The closed loop's stages, in the order a sample runs them."""

_WIDTH = len(STAGES)

clock = perf_counter
"""The clock whose readings ``StageTimer.lap`` takes (seconds)."""


class StageTimer:
    """Seconds spent in each of ``STAGES`` at each of ``steps`` samples, ``times`` ``(steps,
    len(STAGES))``.

    ``lap(clock())`` stores a reading of ``clock`` (``time.perf_counter``): one at the start
    of each sample and one at the end of each of its stages, in order; each stage's time is
    the difference from the reading before. ``lap`` is the bound ``append`` of the list of
    readings (no Python frame per reading: the loop takes seven a sample).
    """

    def __init__(self, steps: int):
        self._steps = steps
        self._stamps: list[float] = []
        self.lap = self._stamps.append

    @property
    def times(self) -> np.ndarray:
        """The laps ``(steps, len(STAGES))`` (s), a new array; zeros for the samples not
        completed (the one where a run stopped, and after)."""
        done = min(len(self._stamps) // (_WIDTH + 1), self._steps)
        stamps = np.array(self._stamps[:done * (_WIDTH + 1)]).reshape(done, _WIDTH + 1)
        out = np.zeros((self._steps, _WIDTH))
        out[:done] = np.diff(stamps, axis=1)
        return out

    def total(self, *stages: str) -> np.ndarray:
        """Per-sample sum ``(steps,)`` of the named stages."""
        return self.times[:, [STAGES.index(s) for s in stages]].sum(axis=1)
