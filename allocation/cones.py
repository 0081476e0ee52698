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

from .cone_kernels import LEAN_FLOOR, inscribed_axes
from .errors import AllocationError
from .problem import E3, AllocationProblem
from .result import record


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


def inscribed_cones(problem: AllocationProblem, margin: float = 0.0) -> InscribedCones:
    """The largest circular cone inside each rope's feasible set, shrunk by ``margin`` rad.

    In the vertical plane through ``a_i``, let ``u`` be the nappe axis of the excluded double
    cone that points upward (``u = -a_i / |a_i|`` or its opposite, whichever has ``u_z >= 0``),
    ``delta`` its angle from vertical and ``beta = asin(r/|a_i|)``. A cone whose axis leans
    ``theta`` from vertical, away from ``u``, has room ``min(pi/2 - theta, theta + delta -
    beta, pi - theta - delta - beta)`` (the ground plane (13), the upper nappe, the lower
    nappe); the best ``theta`` in ``[0, pi/2]`` is found in closed form (compiled:
    ``allocation.cone_kernels.inscribed_axes``). Where ``u`` is vertical the axis leans
    outward, from the sphere's axis to the tie point. Raises ``AllocationError`` when no
    cone of positive width fits.
    """
    if not 0.0 <= margin < np.pi / 4:
        raise AllocationError("margin", margin, "must be in [0, pi/4) radians")
    n = problem.n
    axes, gamma = np.empty((n, 3)), np.empty(n)
    bad = inscribed_axes(problem.axes, problem.axis_norms, problem.sphere_radius,
                         float(margin), problem.rotation, axes, gamma)
    if bad >= 0:
        raise AllocationError(f"tie_points[{bad}]", problem.tie_points[bad],
                              "leaves no inscribed cone of positive width (margin too large or "
                              "the sphere covers the upper half-space)")
    axes.setflags(write=False)
    gamma.setflags(write=False)
    return record(InscribedCones, axes=axes, half_angles=gamma)


def ray_angles(faces: int) -> np.ndarray:
    """The rays' angles ``2 pi (k - 1/2) / F - pi/2`` ``(F,)`` in each cone's frame ``(b1,
    b2)``: face 0 (between rays 0 and 1) is centred on ``-b2``, the cone's most vertical ray."""
    return 2 * np.pi * (np.arange(faces) - 0.5) / faces - 0.5 * np.pi


def cone_generators(cones: InscribedCones, faces: int) -> np.ndarray:
    """``faces`` unit rays on each cone's surface, ``(n, faces, 3)``.

    The conic hull of the rays of cone i is a polyhedral cone INSIDE cone i (the rays lie on
    its surface and the hull of points on a circle lies inside the disc). A FACE, not a ray,
    is centred on the cone's most vertical direction (``ray_angles``), where an allocation
    that spends the least force puts a rope: the answer then slides along that face as the
    wrench changes, where a ray there would hold it and let it off onto one face or the other
    at each change of sign, a kink in the rope's direction each time (elastic ropes feed the
    kinks back through the quad-rotors' references).
    """
    if faces < 3:
        raise AllocationError("faces", faces, "must be >= 3")
    axes = cones.axes
    # an orthonormal frame (axis, b1, b2) per rope: b1 = d x e3 / |.| horizontal, b2 = d x b1
    # down the axis's lean, so that -b2 is the cone's most vertical ray (e1 for e3 when the
    # axis is vertical and every ray is as vertical as the others)
    helper = np.where((np.hypot(axes[:, 0], axes[:, 1]) > LEAN_FLOOR)[:, None], E3,
                      np.array([1.0, 0.0, 0.0]))
    b1 = np.cross(axes, helper)
    b1 /= np.linalg.norm(b1, axis=1)[:, None]
    b2 = np.cross(axes, b1)
    angles = ray_angles(faces)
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
