"""Convex pieces of each rope's NON-convex feasible set (NOTES section 3).

Rope i may pull along any ``F`` with ``F_z >= 0`` whose line misses the sphere: ``F`` must
stay at an angle ``>= beta_i = asin(r / |a_i|)`` from both ``+a_i`` and ``-a_i``. That set is
a half-space minus a double cone: non-convex. Convex allocators use INNER approximations:

- ``inscribed_cones``: the largest circular cone ``{F : |F| cos(gamma) <= d . F}`` inside the
  set, its axis ``d`` in the vertical plane through ``a_i``, leaning away from the sphere;
- ``cone_generators``: ``k`` rays on that cone's surface, whose conic hull is a polyhedral
  inner approximation of it (the QP's faces).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import AllocationError
from .problem import E3, AllocationProblem


@dataclass(frozen=True)
class InscribedCones:
    """One circular cone per rope: ``axes (n, 3)`` unit, ``half_angles (n,)`` radians.

    ``F`` lies in cone i when ``|F| cos(half_angles[i]) <= axes[i] . F``.
    """

    axes: np.ndarray
    half_angles: np.ndarray

    def contains(self, forces: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Per-rope membership ``(n,)`` bool, with absolute tolerance ``tol`` (N)."""
        mags = np.linalg.norm(forces, axis=1)
        return mags * np.cos(self.half_angles) <= np.einsum("ij,ij->i", self.axes, forces) + tol


def _outward(problem: AllocationProblem) -> np.ndarray:
    """Unit horizontal directions ``(n, 3)`` pointing from the sphere's axis to each tie point."""
    horiz = problem.axes.copy()
    horiz[:, 2] = 0.0
    norms = np.linalg.norm(horiz, axis=1)
    fallback = problem.rotation[:, 0].copy()
    fallback[2] = 0.0
    if np.linalg.norm(fallback) < 1e-9:
        fallback = np.array([1.0, 0.0, 0.0])
    fallback /= np.linalg.norm(fallback)
    small = norms < 1e-12
    horiz[small] = fallback
    norms[small] = 1.0
    return horiz / norms[:, None]


def inscribed_cones(problem: AllocationProblem, margin: float = 0.0) -> InscribedCones:
    """The largest circular cone inside each rope's feasible set, shrunk by ``margin`` rad.

    In the vertical plane through ``a_i``, let ``u`` be the nappe axis of the excluded double
    cone that points upward (``u = -a_i / |a_i|`` or its opposite, whichever has ``u_z >= 0``),
    ``delta`` its angle from vertical and ``beta = asin(r/|a_i|)``. A cone whose axis leans
    ``theta`` from vertical, away from ``u``, has room ``min(pi/2 - theta, theta + delta -
    beta, pi - theta - delta - beta)`` (the ground plane (13), the upper nappe, the lower
    nappe); the best ``theta`` in ``[0, pi/2]`` is found in closed form. Raises
    ``AllocationError`` when no cone of positive width fits.
    """
    if not 0.0 <= margin < np.pi / 4:
        raise AllocationError("margin", margin, "must be in [0, pi/4) radians")
    a, norms = problem.axes, problem.axis_norms
    uz = a[:, 2] / norms  # the upward nappe axis u = -a/|a| (or +a/|a| when a_z > 0)
    delta = np.arccos(np.minimum(np.abs(uz), 1.0))
    beta = np.arcsin(np.minimum(problem.sphere_radius / norms, 1.0))
    # l1 and l3 fall with the same slope, so min(l1, l3) = c0 - theta; the rising l2 meets it
    # at theta* = (c0 - delta + beta) / 2
    c0 = np.minimum(np.pi / 2, np.pi - delta - beta)
    theta = np.clip(0.5 * (c0 - delta + beta), 0.0, np.pi / 2)
    gamma = np.minimum(c0 - theta, theta + delta - beta) - margin
    if np.any(gamma <= 1e-9):
        bad = int(np.argmin(gamma))
        raise AllocationError(f"tie_points[{bad}]", problem.tie_points[bad],
                              "leaves no inscribed cone of positive width (margin too large or "
                              "the sphere covers the upper half-space)")
    # lean away from u: along -u_h, i.e. +a_h where u = -a/|a| (a_z <= 0), -a_h otherwise
    horizontal = np.hypot(a[:, 0], a[:, 1])
    away = np.empty_like(a)
    sign = np.where(uz <= 0.0, 1.0, -1.0) / np.maximum(horizontal, 1e-300)
    away[:, 0], away[:, 1], away[:, 2] = sign * a[:, 0], sign * a[:, 1], 0.0
    flat = horizontal < 1e-12 * norms  # u vertical: any direction will do, take outward
    if flat.any():
        away[flat] = _outward(problem)[flat]
    axes = np.cos(theta)[:, None] * E3 + np.sin(theta)[:, None] * away
    axes.setflags(write=False)
    gamma.setflags(write=False)
    return InscribedCones(axes=axes, half_angles=gamma)


def cone_generators(cones: InscribedCones, faces: int) -> np.ndarray:
    """``faces`` unit rays on each cone's surface, ``(n, faces, 3)``.

    The conic hull of the rays of cone i is a polyhedral cone INSIDE cone i (the rays lie on
    its surface and the hull of points on a circle lies inside the disc).
    """
    if faces < 3:
        raise AllocationError("faces", faces, "must be >= 3")
    axes = cones.axes
    # an orthonormal frame (axis, b1, b2) per rope
    helper = np.where((np.abs(axes[:, 2]) < 0.9)[:, None], E3, np.array([1.0, 0.0, 0.0]))
    b1 = np.cross(axes, helper)
    b1 /= np.linalg.norm(b1, axis=1)[:, None]
    b2 = np.cross(axes, b1)
    angles = 2 * np.pi * np.arange(faces) / faces
    cos_g, sin_g = np.cos(cones.half_angles), np.sin(cones.half_angles)
    rays = (cos_g[:, None, None] * axes[:, None, :]
            + sin_g[:, None, None] * (np.cos(angles)[None, :, None] * b1[:, None, :]
                                      + np.sin(angles)[None, :, None] * b2[:, None, :]))
    return rays


def polyhedral_faces(cones: InscribedCones, faces: int) -> np.ndarray:
    """Inward normals ``(n, faces, 3)`` of the polyhedral inner cone: ``N[i] @ F >= 0``.

    Face k of rope i is the plane through the origin and the consecutive rays k, k+1 of
    ``cone_generators``; its normal points into the cone.
    """
    rays = cone_generators(cones, faces)
    normals = np.cross(rays, np.roll(rays, -1, axis=1))
    inward = np.einsum("ikj,ij->ik", normals, cones.axes)
    normals *= np.sign(inward)[:, :, None]
    normals /= np.linalg.norm(normals, axis=2)[:, :, None]
    return normals
