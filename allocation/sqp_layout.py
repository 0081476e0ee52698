"""What the ``"sqp"`` allocator keeps between samples: sizes, index arrays and the rank of (10).

A ``RopeLayout`` depends only on the tie points (body frame), the ropes in service and which
of them are bounded, so it is built once and reused while those stay the same.

The rank of (10) does not depend on the attitude: with ``F_i = R G_i``, (10) in the world
frame is ``diag(R, R)`` times (10) in the body frame. With fewer than three ropes in service,
or tie points on one line, (10) has rank ``r < 6`` (no rope can produce a moment about the
line through the tie points). SLSQP then stalls on dependent equality rows, so the layout
keeps an orthonormal basis of the wrenches the ropes can produce, and the program keeps the
``r`` independent rows; a wrench with a component outside that span is infeasible, exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from squadlift.geometry import read_only

from .problem import AllocationProblem
from .problem_geometry import equality_rows

EQUALITY_ROWS = 6
RANK_TOLERANCE = 1e-9
"""Singular values of (10) below this times the largest count as zero."""


def equality_blocks(arms: np.ndarray) -> np.ndarray:
    """``A`` of (10) as ``(6, k, 3)`` for lever arms ``(k, 3)``: rows 0-2 sum the forces,
    rows 3-5 sum ``arm x F`` (a skew block per rope); compiled
    (``problem_geometry.equality_rows``, handed read-only arms as the problem's own)."""
    mat = np.empty((EQUALITY_ROWS, arms.shape[0], 3))
    equality_rows(read_only(arms), mat)
    return mat


@dataclass(frozen=True, eq=False)
class RopeLayout:
    """Sizes and index arrays for the ropes in service.

    ``active`` ``(k,)`` indices of the ropes in service; ``bounded`` ``(kb,)`` positions
    (in ``0..k-1``) of those with a finite bound. Inequality rows are ordered: (12) for every
    rope, the bound for each bounded rope, (13) for every rope. ``*_rows`` and ``*_cols``
    ``(3k,)`` / ``(3kb,)`` scatter the non-constant rows into the ``(mineq, 3k)`` Jacobian;
    ``block_rows``/``block_cols`` ``(9k,)`` scatter ``k`` 3x3 blocks onto a block diagonal.
    ``span`` ``(6, r)`` and ``gap`` ``(6, 6 - r)``: orthonormal bases (body frame) of the
    wrenches the ropes can and cannot produce; ``span`` is ``None`` when ``r = 6``.
    """

    active: np.ndarray
    bounded: np.ndarray
    cone_rows: np.ndarray
    cone_cols: np.ndarray
    bound_rows: np.ndarray
    bound_cols: np.ndarray
    block_rows: np.ndarray
    block_cols: np.ndarray
    span: np.ndarray | None
    gap: np.ndarray | None
    identity: np.ndarray
    """``k`` identity blocks ``(k, 3, 3)``: the scaling ``T = I`` (not to be written)."""
    full: bool
    """Whether every rope serves."""

    @staticmethod
    def key(problem: AllocationProblem) -> tuple[bytes, bytes, bytes]:
        """A cache key: the tie points, the mask and which ropes are bounded."""
        return (problem.tie_points.tobytes(), problem.mask.tobytes(),
                np.isfinite(problem.bounds).tobytes())

    @classmethod
    def of(cls, problem: AllocationProblem) -> RopeLayout:
        active = np.flatnonzero(problem.mask)
        k = active.size
        bounded = np.flatnonzero(np.isfinite(problem.bounds[active]))
        cone_rows = np.repeat(np.arange(k), 3)
        cone_cols = np.arange(3 * k)
        bound_rows = k + np.repeat(np.arange(bounded.size), 3)
        bound_cols = (3 * bounded[:, None] + np.arange(3)).ravel()
        block = 3 * np.arange(k)[:, None, None]
        block_rows = np.broadcast_to(block + np.arange(3)[None, :, None], (k, 3, 3)).ravel()
        block_cols = np.broadcast_to(block + np.arange(3)[None, None, :], (k, 3, 3)).ravel()
        body = equality_blocks(problem.tie_points[active]).reshape(EQUALITY_ROWS, 3 * k)
        left, sing, _ = np.linalg.svd(body)
        rank = int(np.sum(sing > RANK_TOLERANCE * sing.max()))
        span = gap = None
        if rank < EQUALITY_ROWS:
            span, gap = left[:, :rank].copy(), left[:, rank:].copy()
        identity = np.zeros((k, 3, 3))
        identity[:, 0, 0] = identity[:, 1, 1] = identity[:, 2, 2] = 1.0
        arrays = [active, bounded, cone_rows, cone_cols, bound_rows, bound_cols, block_rows,
                  block_cols, span, gap]
        for arr in arrays:
            if arr is not None:
                arr.setflags(write=False)
        # identity stays writable: the kernels then take it as they take the scaling blocks
        return cls(*arrays, identity=identity, full=bool(k == problem.n))

    @property
    def k(self) -> int:
        """Ropes in service."""
        return self.active.size

    @property
    def nv(self) -> int:
        """Variables: three per rope in service."""
        return 3 * self.active.size

    @property
    def meq(self) -> int:
        """Independent rows of (10): its rank."""
        return EQUALITY_ROWS if self.span is None else self.span.shape[1]

    @property
    def mineq(self) -> int:
        """Inequality rows: (12) and (13) per rope, one bound row per bounded rope."""
        return 2 * self.active.size + self.bounded.size
