"""The carrier cone of ``AllocationProblem`` as solver rows (NOTES: not in the paper).

A quad-rotor holding its rope's force ``F_i`` at rest needs the thrust ``m_q g e3 + F_i``;
its tilt stays within ``carrier_tilt`` exactly when ``|(F_ix, F_iy)| <= tan(carrier_tilt)
(carrier_lift + F_iz)``: a second-order cone in ``F_i`` with its apex ``carrier_lift`` below
the origin. This module writes it for Clarabel (``socp``'s rate-limited program and the
prioritised residual phases) and as polyhedral rows for ``qp``; ``sqp`` has smooth rows
(``sqp_program.SampleRates``) and ``socp``'s in-place backends their own cones.
"""

from __future__ import annotations

import clarabel
import numpy as np

from .problem import AllocationProblem


def scaled_carrier(problem: AllocationProblem, scale: float) -> tuple[float, float] | None:
    """``(tan(carrier_tilt), carrier_lift / scale)`` of ``problem``, or ``None``."""
    if problem.carrier_tilt is None:
        return None
    return problem.carrier_slope, problem.carrier_lift / scale


def carrier_blocks(carrier: tuple[float, float] | None, k: int
                   ) -> list[tuple[np.ndarray, np.ndarray, object]]:
    """Clarabel blocks of the carrier cone (``SampleData.carrier``: slope and scaled lift)
    over the scaled forces ``(3k,)`` of the ``k`` ropes in service; ``[]`` without one."""
    if carrier is None:
        return []
    slope, lift = carrier
    blocks: list[tuple[np.ndarray, np.ndarray, object]] = []
    for pos in range(k):
        mat = np.zeros((3, 3 * k))
        mat[0, 3 * pos + 2] = -slope
        mat[1, 3 * pos] = mat[2, 3 * pos + 1] = -1.0
        blocks.append((mat, np.array([slope * lift, 0.0, 0.0]),
                       clarabel.SecondOrderConeT(3)))
    return blocks


def carrier_faces(problem: AllocationProblem, faces: int) -> tuple[np.ndarray, np.ndarray]:
    """The carrier cone's inscribed polygon as ``faces`` rows per rope: ``normals`` ``(faces,
    3)`` and the bound ``(,)`` with ``normals @ F_i <= bound`` for every rope, N.

    Row ``j``: ``c_j . F_h - s cos(pi/F) F_z <= s cos(pi/F) lift`` with ``c_j`` the unit
    horizontal at ``2 pi j / F`` and ``s = tan(carrier_tilt)``: the regular polygon inside
    the cone's circle of radius ``s (lift + F_z)`` (an inner approximation, as every row of
    ``qp``).
    """
    angle = 2.0 * np.pi * np.arange(faces) / faces
    reach = problem.carrier_slope * float(np.cos(np.pi / faces))
    normals = np.column_stack([np.cos(angle), np.sin(angle), np.full(faces, -reach)])
    return normals, np.float64(reach * problem.carrier_lift)
