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
(``QPData``, with the settings in ``allocation.qp_data``), with closed-form face normals
written by the compiled kernels of ``allocation.qp_kernels``.
"""

from __future__ import annotations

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
from .qp_kernels import (  # noqa: F401  (the table's columns, re-exported)
    AXIS,
    B1,
    B2,
    COS_GAMMA,
    COS_RHO,
    FACE_COEF,
    GAMMA,
    NO_CAP,
    PLANE,
    TABLE_WIDTH,
    TENT,
    TENT_COEF,
    blocks_from_table,
    closed_form_table,
    cone_rows,
    face_angles,
    table_rows,
)
from .rates import rate_options

_NO_CARRIER = np.zeros((0, 3))


class ConeGeometry:
    """Each rope's polyhedral inner cone and cap for fixed ``faces`` and ``cap``: the inner
    approximation of (11)-(13) (NOTES section 3) and of the bound ``|F_i| <= max_force_i``.

    The faces are those of ``allocation.cones.polyhedral_faces(inscribed_cones(p), faces)``
    (equal to rounding), in closed form: face k of rope i holds the rays at angles
    ``mu_k -+ pi / F`` of ``cone_generators`` (``cones.ray_angles``), so its inward normal lies
    in the plane of the axis ``d_i`` and the face's bisector ``m_ik = cos(mu_k) b1 + sin(mu_k)
    b2`` (``mu_k = 2 pi k / F - pi/2``: face 0 centred on the cone's most vertical ray):
    ``N_ik = (sin(g) cos(pi/F) d_i - cos(g) m_ik) / sqrt(sin(g)^2 cos(pi/F)^2 + cos(g)^2)``.
    The numbers are written by the compiled ``allocation.qp_kernels.cone_rows``.
    """

    def __init__(self, faces: int, cap: str):
        self.faces = faces
        self.cap = cap
        self._cos_mid, self._sin_mid = face_angles(faces)
        self.half_turn_cos = float(np.cos(np.pi / faces))
        self._carrier: tuple[tuple[float, float], np.ndarray, float] | None = None
        self._bounds: np.ndarray | None = None
        self._bounded = False

    def n_caps(self, bounded: bool) -> int:
        """Cap rows per rope."""
        if not bounded:
            return 0
        return 1 if self.cap == "plane" else self.faces

    def __call__(self, problem: AllocationProblem) -> tuple[np.ndarray, np.ndarray]:
        """``(blocks (n, 3, F + c), cap_bounds (n, c))`` of ``QPData``; a problem with a
        carrier cone adds its ``F`` polygon rows (``allocation.carrier.carrier_faces``) to
        the caps."""
        n, faces = problem.n, self.faces
        if problem.bounds is not self._bounds:  # the loop's problems share one bounds array
            self._bounds, self._bounded = problem.bounds, has_caps(problem)
        bounded = self._bounded
        caps = self.n_caps(bounded)
        cap = NO_CAP if not bounded else PLANE if self.cap == "plane" else TENT
        carrier, carrier_bound = self._carrier_rows(problem)
        width = caps + carrier.shape[0]
        blocks = np.empty((n, 3, faces + width))
        cap_bounds = np.empty((n, width))
        table = np.empty((n, TABLE_WIDTH))
        if cone_rows(problem.axes, problem.axis_norms, problem.sphere_radius,
                     self.half_turn_cos, self._cos_mid, self._sin_mid, cap, problem.bounds,
                     carrier, carrier_bound, table, blocks, cap_bounds) >= 0:
            cone_table(problem, self.half_turn_cos, table)  # a degenerate rope
            blocks_from_table(table, self._cos_mid, self._sin_mid, cap, problem.bounds,
                              carrier, carrier_bound, blocks, cap_bounds)
        return blocks, cap_bounds

    def _carrier_rows(self, problem: AllocationProblem) -> tuple[np.ndarray, float]:
        if problem.carrier_tilt is None:
            return _NO_CARRIER, 0.0
        key = (problem.carrier_tilt, problem.carrier_lift)
        if self._carrier is None or self._carrier[0] != key:
            normals, bound = carrier_faces(problem, self.faces)
            self._carrier = (key, np.ascontiguousarray(normals), float(bound))
        return self._carrier[1], self._carrier[2]


def has_caps(problem: AllocationProblem) -> bool:
    """Whether the QP of ``problem`` carries cap rows: some rope, in service or not, has a
    finite bound (so taking a rope out of service never changes the QP's shape)."""
    return bool(problem.bounds.min() < np.inf)


def cone_table(problem: AllocationProblem, half_turn_cos: float,
               out: np.ndarray | None = None) -> np.ndarray:
    """Per-rope cone data ``(n, TABLE_WIDTH)``: ``inscribed_cones`` and more, compiled
    (``allocation.qp_kernels``), written into ``out`` when given.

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
    table = np.empty((problem.n, TABLE_WIDTH)) if out is None else out
    if closed_form_table(problem.axes, problem.axis_norms, problem.sphere_radius, half_turn_cos,
                   table) >= 0:
        cones = inscribed_cones(problem)  # raises AllocationError when no cone fits
        table_rows(np.ascontiguousarray(cones.axes), np.ascontiguousarray(cones.half_angles),
                   half_turn_cos, table)
    return table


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
        if self.rates.applies(self._previous, problem.n) or problem.has_lie \
                or problem.has_lie_cone:
            from .qp_rates import solve_with_rates  # allocation.rates, or the ropes' lie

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


def _make_backend(settings: QPSettings) -> QPBackend:
    if settings.backend == "osqp":
        from .qp_osqp import OSQPBackend

        return OSQPBackend(settings)
    if settings.backend == "daqp":
        from .qp_daqp import DAQPBackend

        return DAQPBackend(settings)
    from .qp_qpsolvers import QpsolversBackend

    return QpsolversBackend(settings)
