"""Tensions that realise the load's wrench along the elastic ropes' MEASURED directions.

The allocation (10)-(15) chooses each rope's force ``F_i``, direction and size; (16) then
asks quad-rotor ``i`` to sit at the end of a rope stretched to ``|F_i|``, along ``F_i``. With
elastic ropes the load receives ``T_i d_i``: the tension the stretch gives, along the rope as
it actually lies, ``d_i = (x_i - xi - R p_i) / |...|``. After a failure the survivors lag
their references by metres for seconds, and a rope 2 m off its direction on a 20 m rope turns
the force it carries by 0.1 rad: a few newtons of the load's wrench that nobody asked for.

A rope's tension follows its stretch within a few tenths of a second (the quad-rotor moves
centimetres along it), its direction only as fast as the vehicle crosses metres. So the
sizes are chosen here, every sample, for the directions the ropes have,

    min_T  | A(d) T - w |^2 + mu | T - |F| |^2,    0 <= T_i <= bound,
    A(d) = [d_1 ... d_n; (R p_1) x d_1 ... (R p_n) x d_n]                          (10)

(``w`` the wrench asked of the allocation, ``mu`` how strongly the sizes stay at the
allocation's), and (16)'s rope lengths take the stretch for ``T``; the directions stay the
allocation's, which the survivors reach as fast as they can. Where the ropes lie as
allocated, ``A(d) |F| = w`` already and ``T = |F|``.

Plain numeric functions (float arrays in, arrays out).
"""

from __future__ import annotations

import numpy as np


def realised_tensions(arms: np.ndarray, quads: np.ndarray, anchors: np.ndarray,
                      force: np.ndarray, torque: np.ndarray, magnitudes: np.ndarray,
                      active: np.ndarray, weight: float, bound: float | None) -> np.ndarray:
    """The tensions ``T`` ``(n,)`` (N) that best realise the wrench along the measured ropes.

    Parameters
    ----------
    arms : ndarray, shape (n, 3)
        ``R p_i``: each tie point from the load's centre of mass, world frame (m).
    quads : ndarray, shape (n, 3)
        Each quad-rotor's position (m).
    anchors : ndarray, shape (n, 3)
        Each tie point's world position ``xi + R p_i`` (m).
    force, torque : ndarray, shape (3,)
        The wrench asked of the ropes (N, N m), as the allocation got it.
    magnitudes : ndarray, shape (n,)
        The allocation's ``|F_i|`` (N).
    active : ndarray, shape (n,), bool
        The ropes counted on; the others get 0.
    weight : float
        ``mu`` (> 0): the pull toward ``magnitudes``.
    bound : float or None
        The largest tension (N), ``None`` for none.

    Returns
    -------
    ndarray, shape (n,)
        ``T``, within ``[0, bound]``; where a rope has no length (a quad-rotor on its tie
        point) or is not counted on, its allocation's size (0 when not counted on).
    """
    span = quads - anchors
    length = np.sqrt(np.einsum("ij,ij->i", span, span))
    usable = active & (length > 1e-9)
    if not usable.any():
        return np.where(active, magnitudes, 0.0)
    d = span[usable] / length[usable, None]
    matrix = np.vstack([d.T, np.cross(arms[usable], d).T])  # (6, m): (10) for these ropes
    wrench = np.concatenate([force, torque])
    m = d.shape[0]
    normal = matrix.T @ matrix + weight * np.eye(m)
    sizes = np.linalg.solve(normal, matrix.T @ wrench + weight * magnitudes[usable])
    out = np.where(active, magnitudes, 0.0)
    out[usable] = np.clip(sizes, 0.0, np.inf if bound is None else bound)
    return out


__all__ = ["realised_tensions"]
