"""``StageTimer``: wall time per sample of each stage of the closed loop (Figure 2)."""

from __future__ import annotations

from time import perf_counter

import numpy as np

STAGES = ("wrench", "allocate", "command", "quads", "plant", "record")
"""The closed loop's stages, in the order a sample runs them."""

_WIDTH = len(STAGES)


class StageTimer:
    """Seconds spent in each of ``STAGES`` at each of ``steps`` samples, ``times`` ``(steps,
    len(STAGES))``. ``start(k)`` before sample ``k``, ``lap(k, j)`` at the end of stage ``j``:
    each lap is the time since the previous one (the loop stores only the clock readings, in
    a flat list: a list item store costs less than a 2-D array's; ``times`` subtracts them).
    """

    def __init__(self, steps: int):
        self._steps = steps
        self._stamps = [0.0] * (steps * _WIDTH)
        self._starts = [0.0] * steps

    def start(self, k: int) -> None:
        self._starts[k] = perf_counter()

    def lap(self, k: int, stage: int) -> None:
        self._stamps[k * _WIDTH + stage] = perf_counter()

    @property
    def times(self) -> np.ndarray:
        """The laps ``(steps, len(STAGES))`` (s), a new array; zero for a stage not reached
        (the sample where a run stopped, the samples after it)."""
        stamps = np.array(self._stamps).reshape(self._steps, _WIDTH)
        before = np.column_stack([self._starts, stamps[:, :-1]])
        return np.where(stamps > 0.0, stamps - before, 0.0)

    def total(self, *stages: str) -> np.ndarray:
        """Per-sample sum ``(steps,)`` of the named stages."""
        return self.times[:, [STAGES.index(s) for s in stages]].sum(axis=1)
