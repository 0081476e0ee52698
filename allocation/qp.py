"""``"qp"``: the allocation (10)-(15) made a quadratic program (NOTES section 3).

    minimise    sum_i w_i |F_i|^2                                    (14)'s sum |F_i|, squared
    subject to  sum_i F_i = f,  sum_i (R p_i) x F_i = tau           (10), world frame
                N_ik . F_i >= 0,  k < faces                         polyhedral inner cone
                C_ij . F_i <= b_ij                                  linear cap: |F_i| <= max_force_i
                F_i = 0 for ropes out of service

The sphere constraint (12) with (13) is non-convex; each rope's set is replaced by the
polyhedral cone of ``allocation.cones.polyhedral_faces`` (``faces`` rays on the surface of
the inscribed circular cone ``|F| cos(gamma_i) <= d_i . F``), which lies inside the inscribed
cone, which lies inside the ORIGINAL set: every solution satisfies (12) and (13).

The bound ``|F_i| <= M_i`` (a ball) is replaced by a linear cap that implies it inside the
polyhedral cone (option ``cap``):

- ``"plane"`` (default, one row per rope): ``d_i . F_i <= M_i cos(gamma_i)``. The polytope
  left is ``conv(0, M_i r_ik)``, whose vertices (the rays ``r_ik`` scaled to the bound) lie
  on the ball: it is the largest one-plane cap, but along the cone axis it allows only
  ``M_i cos(gamma_i)`` (about 0.83 M_i in the paper's geometry).
- ``"tent"`` (``faces`` rows per rope): the facets of ``conv(0, M_i d_i, M_i r_ik)``, one
  plane through ``M_i d_i, M_i r_ik, M_i r_i,k+1`` per face: ``t_ik . F_i <= M_i cos(rho_i)``
  with ``t_ik = cos(rho_i) d_i + sin(rho_i) m_ik`` (``m_ik`` the unit bisector of the face)
  and ``tan(rho_i) = tan(gamma_i / 2) / cos(pi / faces)``. Every vertex is on the ball, so
  the polytope is inside it; it is never closer than ``M_i cos(rho_i)`` (about 0.95 M_i).

Cap rows exist only when some rope has a finite bound (``has_caps``).

Backends (option ``backend``): ``"osqp"`` (OSQP's own API, one workspace per problem shape,
updated in place each sample: ``allocation.qp_osqp``), ``"daqp"`` (DAQP's own API:
``allocation.qp_daqp``), or any solver of ``qpsolvers.available_solvers`` through qpsolvers'
``Problem``/``solve_problem`` (``allocation.qp_qpsolvers``); ``"qpsolvers.<name>"`` forces the
qpsolvers path for a solver that also has a direct one (``"qpsolvers.daqp"``).

This module holds the allocator and builds the one-sample data every backend reads
(``QPData``, with the settings in ``allocation.qp_data``), with closed-form, vectorised face
normals (no ``np.cross``, which costs more than a whole QP solve at n = 4).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .base import Allocator, Outcome
from .carrier import carrier_faces
from .cones import inscribed_cones
from .errors import AllocationError
from .problem import AllocationProblem
from .qp_data import (  # noqa: F401  (re-exported: allocation.qp.QPData, ...)
    CAPS,
    DEFAULTS,
    DIRECT_BACKENDS,
    QPSOLVERS_PREFIX,
    DenseQP,
    QPBackend,
    QPData,
    QPSettings,
)
from .rates import rate_options

# columns of the per-rope cone table (see ``cone_table``)
AXIS, B1, B2 = slice(0, 3), slice(3, 6), slice(6, 9)
FACE_COEF, TENT_COEF = slice(9, 12), slice(12, 15)
GAMMA, COS_GAMMA, COS_RHO = 15, 16, 12
TABLE_WIDTH = 17
SCALAR_ROPES = 8
"""Up to this many ropes the cone table is built with Python floats (fewer numpy calls)."""


class ConeGeometry:
    """Each rope's polyhedral inner cone and cap for fixed ``faces`` and ``cap``: the inner
    approximation of (11)-(13) (NOTES section 3) and of the bound ``|F_i| <= max_force_i``.

    The faces are those of ``allocation.cones.polyhedral_faces(inscribed_cones(p), faces)``
    (equal to rounding), in closed form: face k of rope i holds the rays at angles
    ``2 pi k / F`` and ``2 pi (k+1) / F`` of ``cone_generators``, so its inward normal lies in
    the plane of the axis ``d_i`` and the face's bisector ``m_ik = cos(mu_k) b1 + sin(mu_k)
    b2`` (``mu_k = 2 pi (k + 1/2) / F``):
    ``N_ik = (sin(g) cos(pi/F) d_i - cos(g) m_ik) / sqrt(sin(g)^2 cos(pi/F)^2 + cos(g)^2)``.
    """

    def __init__(self, faces: int, cap: str):
        self.faces = faces
        self.cap = cap
        mid = 2 * np.pi * (np.arange(faces) + 0.5) / faces
        self._basis = np.stack([np.ones(faces), np.cos(mid), np.sin(mid)])  # (3, F)
        self.half_turn_cos = float(np.cos(np.pi / faces))

    def n_caps(self, bounded: bool) -> int:
        """Cap rows per rope."""
        if not bounded:
            return 0
        return 1 if self.cap == "plane" else self.faces

    def __call__(self, problem: AllocationProblem) -> tuple[np.ndarray, np.ndarray]:
        """``(blocks (n, 3, F + c), cap_bounds (n, c))`` of ``QPData``; a problem with a
        carrier cone adds its ``F`` polygon rows (``allocation.carrier.carrier_faces``) to
        the caps."""
        blocks, bounds = self._cones(problem)
        if problem.carrier_tilt is None:
            return blocks, bounds
        normals, bound = carrier_faces(problem, self.faces)
        n = problem.n
        blocks = np.concatenate([blocks, np.broadcast_to(normals.T, (n, 3, self.faces))],
                                axis=2)
        return blocks, np.concatenate([bounds, np.full((n, self.faces), bound)], axis=1)

    def _cones(self, problem: AllocationProblem) -> tuple[np.ndarray, np.ndarray]:
        table = cone_table(problem, self.half_turn_cos)
        n, faces = problem.n, self.faces
        frames = table[:, :9].reshape(n, 3, 3).transpose(0, 2, 1)  # columns d, b1, b2
        bounded = has_caps(problem)
        caps = self.n_caps(bounded)
        blocks = np.empty((n, 3, faces + caps))
        np.matmul(frames * table[:, None, FACE_COEF], self._basis, out=blocks[:, :, :faces])
        if not bounded:
            return blocks, np.empty((n, 0))
        if self.cap == "plane":
            # d . F <= M cos(gamma): the plane through the rays scaled to the bound
            blocks[:, :, faces] = table[:, AXIS]
            return blocks, (problem.bounds * table[:, COS_GAMMA])[:, None]
        # tent: t_k . F <= M cos(rho), t_k = cos(rho) d + sin(rho) m_k
        np.matmul(frames * table[:, None, TENT_COEF], self._basis, out=blocks[:, :, faces:])
        bound = (problem.bounds * table[:, COS_RHO])[:, None]
        return blocks, np.broadcast_to(bound, (n, faces))


def has_caps(problem: AllocationProblem) -> bool:
    """Whether the QP of ``problem`` carries cap rows: some rope, in service or not, has a
    finite bound (so taking a rope out of service never changes the QP's shape)."""
    return bool(problem.bounds.min() < np.inf)


def cone_table(problem: AllocationProblem, half_turn_cos: float) -> np.ndarray:
    """Per-rope cone data ``(n, TABLE_WIDTH)``: ``inscribed_cones`` and more, vectorised.

    Columns: ``AXIS`` (the inscribed cone's unit axis d), ``B1``, ``B2`` (the frame of
    ``cone_generators``), ``FACE_COEF`` ``(a, -b, -b)`` with ``N_k = a d - b m_k``,
    ``TENT_COEF`` ``(cos rho, sin rho, sin rho)``, ``GAMMA`` (half-angle), ``COS_GAMMA``.
    ``half_turn_cos`` is ``cos(pi / faces)``.

    The formulas of ``allocation.cones.inscribed_cones``, simplified: with ``delta`` the
    upward nappe's angle from vertical, ``beta = asin(r/|a|)`` and ``c0 = min(pi/2, pi -
    delta - beta)``, the two rooms ``c0 - theta`` and ``theta + delta - beta`` are equal at
    ``theta = (c0 - delta + beta)/2`` (always in ``[0, pi/2)``), so ``gamma = (c0 + delta -
    beta)/2`` and ``theta = c0 - gamma``. Where that function must fall back (a vertical
    ``a_i``; no cone of positive width, for which it raises ``AllocationError``) it is called.
    """
    if problem.n <= SCALAR_ROPES:
        rows = _scalar_rows(problem, half_turn_cos)
        if rows is not None:
            return np.array(rows)
    a, norms = problem.axes, problem.axis_norms
    delta = np.arccos(np.minimum(np.abs(a[:, 2] / norms), 1.0))
    beta = np.arcsin(problem.sphere_radius / norms)
    c0 = np.minimum(np.pi / 2, np.pi - delta - beta)
    gamma = 0.5 * (c0 + delta - beta)
    horizontal = np.hypot(a[:, 0], a[:, 1])
    table = np.empty((problem.n, TABLE_WIDTH))
    if gamma.min() <= 1e-9 or (horizontal / norms).min() <= 1e-12:
        cones = inscribed_cones(problem)  # raises AllocationError when no cone fits
        table[:, AXIS] = cones.axes
        gamma = np.asarray(cones.half_angles)
    else:
        # the axis leans theta from vertical, away from the upward nappe: outward (along
        # a's horizontal part) when a points down, inward when it points up
        lean = np.sin(c0 - gamma) * np.where(a[:, 2] <= 0.0, 1.0, -1.0) / horizontal
        table[:, 0] = lean * a[:, 0]
        table[:, 1] = lean * a[:, 1]
        table[:, 2] = np.cos(c0 - gamma)
    table[:, 3:9] = _frames(table[:, AXIS])
    sin_g, cos_g = np.sin(gamma), np.cos(gamma)
    along = sin_g * half_turn_cos
    scale = 1.0 / np.sqrt(along * along + cos_g * cos_g)
    table[:, 9] = along * scale
    table[:, 10] = table[:, 11] = -cos_g * scale
    tan_r = sin_g / ((1.0 + cos_g) * half_turn_cos)  # tan(rho) = tan(gamma / 2) / cos(pi / F)
    table[:, 12] = 1.0 / np.sqrt(1.0 + tan_r * tan_r)
    table[:, 13] = table[:, 14] = tan_r * table[:, 12]
    table[:, GAMMA] = gamma
    table[:, COS_GAMMA] = cos_g
    return table


def _scalar_rows(problem: AllocationProblem, half_turn_cos: float) -> list[tuple] | None:
    """``cone_table`` rows with Python floats; ``None`` at a degenerate rope."""
    radius = problem.sphere_radius
    rows = []
    for (ax, ay, az), norm in zip(problem.axes.tolist(), problem.axis_norms.tolist(),
                                  strict=True):
        delta = math.acos(min(abs(az) / norm, 1.0))
        beta = math.asin(radius / norm)
        c0 = min(0.5 * math.pi, math.pi - delta - beta)
        gamma = 0.5 * (c0 + delta - beta)
        horizontal = math.hypot(ax, ay)
        if gamma <= 1e-9 or horizontal <= 1e-12 * norm:
            return None
        lean = (1.0 if az <= 0.0 else -1.0) / horizontal
        ux, uy = lean * ax, lean * ay
        sin_t, cos_t = math.sin(c0 - gamma), math.cos(c0 - gamma)
        dx, dy, dz = sin_t * ux, sin_t * uy, cos_t
        if cos_t < 0.9:  # b1 = d x e3 / |.| = (uy, -ux, 0), b2 = d x b1
            b1 = (uy, -ux, 0.0)
            b2 = (cos_t * ux, cos_t * uy, -sin_t)
        else:  # b1 = d x e1 / |.|
            inv = 1.0 / math.hypot(dz, dy)
            b1 = (0.0, dz * inv, -dy * inv)
            b2 = (dy * b1[2] - dz * b1[1], -dx * b1[2], dx * b1[1])
        sin_g, cos_g = math.sin(gamma), math.cos(gamma)
        along = sin_g * half_turn_cos
        scale = 1.0 / math.sqrt(along * along + cos_g * cos_g)
        tan_r = sin_g / ((1.0 + cos_g) * half_turn_cos)  # tan(gamma / 2) / cos(pi / F)
        cos_r = 1.0 / math.sqrt(1.0 + tan_r * tan_r)
        rows.append((dx, dy, dz, *b1, *b2, along * scale, -cos_g * scale, -cos_g * scale,
                     cos_r, tan_r * cos_r, tan_r * cos_r, gamma, cos_g))
    return rows


class QPAllocator(Allocator):
    """Polyhedral-cone QP allocation; see the module docstring and ``QPSettings``.

    ``QPAllocator(backend="osqp", faces=8, weights=None, cap="plane", eps_abs=1e-6,
    eps_rel=1e-6, max_iterations=4000, polish=True)``; ``solve(problem) -> Allocation``
    (``Allocation.cost`` is ``sum w_i |F_i|^2``); ``data(problem) -> QPData``.
    ``rate_weight``, ``max_change``, ``max_turn``: rate-aware allocation against the previous
    answer (``allocation.rates``; off by default), as polyhedral rows (``allocation.qp_rates``).

    ``setups`` counts the solver workspaces created: for ``"osqp"`` one per problem shape
    (ropes, bounded or not) until ``reset``; each later sample only updates numbers.
    """

    name = "qp"
    constraint_set = "polyhedral"

    def __init__(self, backend: str = DEFAULTS["backend"], faces: int = DEFAULTS["faces"],
                 weights: Any = DEFAULTS["weights"], cap: str = DEFAULTS["cap"],
                 eps_abs: float = DEFAULTS["eps_abs"], eps_rel: float = DEFAULTS["eps_rel"],
                 max_iterations: int = DEFAULTS["max_iterations"],
                 polish: bool = DEFAULTS["polish"], rate_weight: float = 0.0,
                 max_change: float | None = None, max_turn: float | None = None):
        super().__init__()
        self.rates = rate_options(rate_weight, max_change, max_turn)
        self.settings = QPSettings(backend=backend, faces=faces, weights=weights, cap=cap,
                                   eps_abs=eps_abs, eps_rel=eps_rel,
                                   max_iterations=max_iterations, polish=polish)
        self.geometry = ConeGeometry(self.settings.faces, self.settings.cap)
        self._backend: QPBackend = _make_backend(self.settings)
        self._weights_cache: tuple[int, np.ndarray] | None = None

    @property
    def setups(self) -> int:
        """Solver workspaces (qpsolvers: solver instances) created by this allocator."""
        return self._backend.setups

    def data(self, problem: AllocationProblem) -> QPData:
        """The QP of ``problem`` as the backends read it."""
        blocks, cap_bounds = self.geometry(problem)
        return QPData(problem.arms, problem.wrench, blocks, self.settings.faces, cap_bounds,
                      problem.mask, self._weights(problem.n))

    def _solve(self, problem: AllocationProblem) -> Outcome:
        if self.rates.applies(self._previous, problem.n):  # allocation.rates
            from .qp_rates import solve_with_rates

            return solve_with_rates(self, problem)
        return self._backend.solve(self.data(problem), self._previous)

    def _reset(self) -> None:
        self._backend.reset()

    def _least_residual(self, problem: AllocationProblem, force: np.ndarray | None,
                        start: np.ndarray | None) -> Outcome:
        """A quadratic residual over the polyhedral set (``allocation.qp_priority``)."""
        from .qp_priority import qp_least_residual

        return qp_least_residual(self, problem, force, start)

    def options(self) -> dict[str, Any]:
        opts: dict[str, Any] = {"backend": self.settings.backend, "faces": self.settings.faces}
        for key in ("weights", "cap", "eps_abs", "eps_rel", "max_iterations", "polish"):
            value = getattr(self.settings, key)
            if value != DEFAULTS[key]:
                opts[key] = "/".join(format(w, ".17g") for w in value) if key == "weights" \
                    else value
        return {**opts, **self.rates.options()}

    def _weights(self, n: int) -> np.ndarray:
        if self._weights_cache is not None and self._weights_cache[0] == n:
            return self._weights_cache[1]
        weights = self.settings.weights
        if weights is None:
            arr = np.ones(n)
        elif len(weights) != n:
            raise AllocationError("weights", weights, f"has {len(weights)} entries but the "
                                  f"problem has {n} ropes")
        else:
            arr = np.array(weights)
        arr.setflags(write=False)
        self._weights_cache = (n, arr)
        return arr


# -- cone frames ---------------------------------------------------------------------------
def _frames(axes: np.ndarray) -> np.ndarray:
    """``(n, 6)``: the ``(b1, b2)`` of ``cone_generators`` for any unit axes ``(n, 3)``.

    ``b1 = axis x helper / |.|`` with helper ``e3`` when ``|axis_z| < 0.9`` else ``e1``;
    ``b2 = axis x b1``. Written out: ``np.cross`` is slow on small arrays.
    """
    x, y, z = axes[:, 0], axes[:, 1], axes[:, 2]
    out = np.empty((axes.shape[0], 6))
    vertical = np.abs(z) >= 0.9
    # axis x e3 = (y, -x, 0); axis x e1 = (0, z, -y)
    b1x = np.where(vertical, 0.0, y)
    b1y = np.where(vertical, z, -x)
    b1z = np.where(vertical, -y, 0.0)
    inv = 1.0 / np.sqrt(b1x * b1x + b1y * b1y + b1z * b1z)
    b1x, b1y, b1z = b1x * inv, b1y * inv, b1z * inv
    out[:, 0], out[:, 1], out[:, 2] = b1x, b1y, b1z
    out[:, 3] = y * b1z - z * b1y
    out[:, 4] = z * b1x - x * b1z
    out[:, 5] = x * b1y - y * b1x
    return out


def _make_backend(settings: QPSettings) -> QPBackend:
    if settings.backend == "osqp":
        from .qp_osqp import OSQPBackend

        return OSQPBackend(settings)
    if settings.backend == "daqp":
        from .qp_daqp import DAQPBackend

        return DAQPBackend(settings)
    from .qp_qpsolvers import QpsolversBackend

    return QpsolversBackend(settings)
