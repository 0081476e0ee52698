"""The numbers one ``socp`` solve needs, shared by its two backends (NOTES section 3).

Each rope's convex inner approximation of (12) is written as ONE three-dimensional
second-order cone in its force, ``s_i = G_i @ F_i + h_i`` with ``|(s_i1, s_i2)| <= s_i0``,
so both cones (and a mix of them across ropes) share one sparsity pattern:

- inscribed cone ``|F| cos(gamma) <= d . F`` (``allocation.cones.inscribed_cones``), with
  ``(d, b1, b2)`` an orthonormal frame: ``G = [sin(gamma) d; cos(gamma) b1; cos(gamma) b2]``,
  ``h = 0``;
- convex-concave linearisation of (12) around ``F_p`` (NOTES section 3):
  ``(a.F)^2 <= c (2 F_p.F - |F_p|^2)``, ``c = |a|^2 - r^2``. With ``m = |F_p|``,
  ``e = F_p / m`` and ``a_hat = a / sqrt(c)`` it reads ``(e.F)^2 - (e.F - m)^2 >=
  (a_hat.F)^2``, i.e. ``G = [e; a_hat; e]``, ``h = (0, 0, -m)``. The right side
  under-estimates ``c |F|^2`` (it is its tangent plane at ``F_p``), so the set lies inside
  (12), and it contains ``F_p`` whenever ``F_p`` satisfies (12).

Ropes whose previous force was slack, missing or no longer feasible are either linearised
at a small force along the inscribed axis (``cones.linearization_point``, ``safeguard =
"point"``) or given the inscribed cone itself (``safeguard = "cone"``; it contains
``F = 0``, the linearised set does not). Out-of-service ropes get vacuous rows
(``sample_data``).

Forces are in N, torques in N m, the cone offsets ``h`` in N; ``sample_data`` divides all
of them by one scale so that the solver sees numbers of order one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .cones import InscribedCones, linearization_point
from .problem import AllocationProblem

_VACUOUS = np.array([1.0, 0.0, 0.0])
_VACUOUS.setflags(write=False)
"""Cone rows ``s = (1, 0, 0)``: strictly inside SOC(3) whatever the force."""

REPAIR_ANGLE = 1e-9
"""Radians by which a repaired linearisation point clears the excluded cone of (12): just
enough to pass a strict test despite rounding, small enough not to move the point (the
linearised set lies inside (12) whatever the point; a feasible point keeps it non-empty)."""


@dataclass(frozen=True)
class ConeRows:
    """Per-rope cones ``G_i @ F_i + h_i in SOC(3)``: ``gains (n, 3, 3)``, ``offsets (n, 3)``."""

    gains: np.ndarray
    offsets: np.ndarray

    def slack(self, forces: np.ndarray) -> np.ndarray:
        """``s_0 - |(s_1, s_2)|`` per rope ``(n,)`` for ``forces`` ``(n, 3)``; ``>= 0`` inside."""
        s = np.einsum("ijk,ik->ij", self.gains, forces) + self.offsets
        return s[:, 0] - np.hypot(s[:, 1], s[:, 2])


@dataclass(frozen=True)
class Linearization:
    """Where (12) was linearised: ``points`` ``(n, 3)`` and ``linearized`` ``(n,)`` bool.

    Ropes with ``linearized[i]`` false carried the inscribed cone instead.
    """

    points: np.ndarray
    linearized: np.ndarray

    def gap(self, problem: AllocationProblem, forces: np.ndarray) -> np.ndarray:
        """``c (2 F_p.F - |F_p|^2) - (a.F)^2`` per rope ``(n,)`` (N^2 m^2); ``>= 0`` inside.

        NaN for ropes that were not linearised.
        """
        pts = self.points
        lin = (problem.cone_slack * (2.0 * np.einsum("ij,ij->i", pts, forces)
                                     - np.einsum("ij,ij->i", pts, pts))
               - np.einsum("ij,ij->i", problem.axes, forces) ** 2)
        return np.where(self.linearized, lin, np.nan)


@dataclass(frozen=True)
class SampleData:
    """Everything a backend needs for one SOCP solve.

    - ``arms`` ``(n, 3)``: ``R p_i`` for the torque rows of (10);
    - ``columns`` ``(n,)``: 1.0 for ropes in service, 0.0 for inactive ones. An inactive
      rope's columns of (10) are zeroed and its (13), bound and cone rows made vacuous
      (``0 <= 1``, cone rows ``(1, 0, 0)``), so only ``|F_i| <= t_i`` is left and the
      objective drives it to the apex ``F_i = 0`` (a single, strictly complementary cone);
    - ``wrench`` ``(6,)``: ``(f, tau)`` of (10);
    - ``upward_value`` ``(n,)``: (13) reads ``columns_i F_iz >= -upward_value_i``;
    - ``bound_gain``, ``bound_value`` ``(n,)``: the row ``bound_gain_i t_i <= bound_value_i``
      (``1, max_force_i`` where bounded, ``0, 1`` (vacuous) where not or inactive);
    - ``rows``: each rope's approximation of (12);
    - ``scale``: N. Every force-valued number above (wrench, bounds, cone offsets) is
      divided by it, so the program is solved for ``F / scale`` with data of order one
      (Clarabel then needs no equilibration, which a data update would leave stale);
    - ``quadratic``: the weight of ``1/2 sum |F_i / scale|^2`` in the scaled objective,
      ``tie_break * scale`` (the problem's tie-break, see ``AllocationProblem``).
    """

    arms: np.ndarray
    columns: np.ndarray
    wrench: np.ndarray
    upward_value: np.ndarray
    bound_gain: np.ndarray
    bound_value: np.ndarray
    rows: ConeRows
    scale: float
    quadratic: float = 0.0

    @property
    def n(self) -> int:
        return self.arms.shape[0]


def sample_data(problem: AllocationProblem, rows: ConeRows) -> SampleData:
    """The backend data of ``problem`` with cone rows ``rows`` (in N, unscaled); the scale
    is the largest force component asked (at least 1 N)."""
    mask = problem.mask
    bounded = np.isfinite(problem.bounds) & mask
    scale = max(1.0, float(np.abs(problem.force).max()))
    offsets = rows.offsets / scale
    gains = rows.gains
    if not mask.all():  # out-of-service ropes: vacuous rows
        gains = np.where(mask[:, None, None], gains, 0.0)
        offsets = np.where(mask[:, None], offsets, _VACUOUS)
    return SampleData(
        arms=problem.arms,
        columns=mask.astype(float),
        wrench=problem.wrench / scale,
        upward_value=(~mask).astype(float),
        bound_gain=bounded.astype(float),
        bound_value=np.where(bounded, problem.bounds / scale, 1.0),
        rows=ConeRows(gains=gains, offsets=offsets),
        scale=scale,
        quadratic=problem.tie_break * scale,
    )


def inscribed_rows(cones: InscribedCones) -> ConeRows:
    """The inscribed cones as SOC(3) rows: ``|F| cos(gamma) <= d . F``.

    The frame: ``h`` the unit horizontal part of ``d`` (``e1`` when ``d`` is vertical),
    ``b1 = e3 x h`` horizontal, ``b2 = d_z h - |d_h| e3`` in the vertical plane of ``d``.
    """
    d = cones.axes
    n = d.shape[0]
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    rho2 = dx * dx + dy * dy
    cos_g = np.cos(cones.half_angles)
    gains = np.empty((n, 3, 3))
    gains[:, 0, :] = np.sin(cones.half_angles)[:, None] * d
    if np.all(rho2 > 1e-24):
        k = cos_g / np.sqrt(rho2)  # cos(gamma) / |d_h|, so that k d_h = cos(gamma) h
        gains[:, 1, 0] = -k * dy
        gains[:, 1, 1] = k * dx
        gains[:, 1, 2] = 0.0
        gains[:, 2, 0] = k * dz * dx
        gains[:, 2, 1] = k * dz * dy
        gains[:, 2, 2] = -k * rho2
        return ConeRows(gains=gains, offsets=np.zeros((n, 3)))
    rho = np.sqrt(rho2)
    tilted = rho > 1e-12
    safe = np.where(tilted, rho, 1.0)
    hx = np.where(tilted, dx / safe, 1.0)
    hy = np.where(tilted, dy / safe, 0.0)
    gains[:, 1, 0] = -cos_g * hy
    gains[:, 1, 1] = cos_g * hx
    gains[:, 1, 2] = 0.0
    gains[:, 2, 0] = cos_g * dz * hx
    gains[:, 2, 1] = cos_g * dz * hy
    gains[:, 2, 2] = -cos_g * rho
    return ConeRows(gains=gains, offsets=np.zeros((n, 3)))


def linearized_rows(problem: AllocationProblem, lin: Linearization,
                    fallback: ConeRows | None) -> ConeRows:
    """Rows of the linearisation of (12) at ``lin.points`` (NOTES section 3), with
    ``fallback``'s rows for the ropes not linearised (``None`` when every rope in service
    is linearised; out-of-service rows are overwritten by ``sample_data`` anyway)."""
    pts = lin.points
    mags = np.sqrt(np.einsum("ij,ij->i", pts, pts))
    use = lin.linearized & (mags > 0.0)
    e = pts / np.where(use, mags, 1.0)[:, None]
    gains = np.empty((pts.shape[0], 3, 3))
    gains[:, 0, :] = e
    gains[:, 1, :] = problem.axes / np.sqrt(problem.cone_slack)[:, None]
    gains[:, 2, :] = e
    offsets = np.zeros_like(pts)
    offsets[:, 2] = -mags
    if fallback is None:
        return ConeRows(gains=gains, offsets=offsets)
    return ConeRows(gains=np.where(use[:, None, None], gains, fallback.gains),
                    offsets=np.where(use[:, None], offsets, fallback.offsets))


def repair_points(problem: AllocationProblem, previous: np.ndarray,
                  angle: float = REPAIR_ANGLE) -> tuple[np.ndarray, np.ndarray]:
    """``previous`` ``(n, 3)`` with each force that (just) breaks (12) turned away from the
    excluded cone until its angle to the cone's axis is ``asin(r/|a_i|) + angle``; and
    whether each (repaired) force satisfies (12) ``(n,)`` bool.

    The magnitude is kept. An optimum of the exact program lies ON (12)'s boundary, so the
    attitude change of one sample (or the solver's tolerance) often puts it a hair outside;
    turning it back keeps it usable as a linearisation point. Forces along the axis itself
    cannot be turned (they are reported as not satisfying (12)).
    """
    unit = problem.axes / problem.axis_norms[:, None]
    along = np.einsum("ij,ij->i", unit, previous)
    perp = previous - along[:, None] * unit
    perp_norm = np.sqrt(np.einsum("ij,ij->i", perp, perp))
    beta = np.arcsin(problem.sphere_radius / problem.axis_norms)
    # angle to the nearer nappe axis (+a or -a); (12) holds when it is >= beta
    alpha = np.arctan2(perp_norm, np.abs(along))
    turnable = perp_norm > 1e-12 * (np.abs(along) + perp_norm)
    fix = (alpha < beta + 0.5 * angle) & turnable
    if not fix.any():
        return previous, alpha >= beta
    mags = np.hypot(along, perp_norm)
    target = beta + angle
    sign = np.where(along >= 0.0, 1.0, -1.0)
    w = perp / np.where(fix, perp_norm, 1.0)[:, None]
    turned = mags[:, None] * ((np.cos(target) * sign)[:, None] * unit
                              + np.sin(target)[:, None] * w)
    return np.where(fix[:, None], turned, previous), (alpha >= beta) | fix


def linearization(problem: AllocationProblem, previous: np.ndarray | None,
                  cones: Callable[[], InscribedCones], slack_force: float,
                  safeguard: str) -> Linearization:
    """Where to linearise (12) this pass (NOTES section 3).

    Taut previous forces (``>= slack_force``, repaired by ``repair_points``) that satisfy
    (12)-(13) are used as they are. The others (slack, missing, infeasible) follow
    ``safeguard``: ``"point"`` linearises at ``slack_force`` along the inscribed axis
    (``cones.linearization_point``); ``"cone"`` gives the rope its inscribed cone.
    Inactive ropes are never linearised. ``cones`` is called only when the inscribed cones
    are needed.
    """
    if previous is not None and previous.shape == (problem.n, 3):
        points, feasible = repair_points(problem, previous)
        mags = np.sqrt(np.einsum("ij,ij->i", points, points))
        taut = feasible & (mags >= slack_force) & (points[:, 2] >= 0.0)
    else:
        points, taut = None, np.zeros(problem.n, dtype=bool)
    if safeguard == "point":
        if points is not None:
            # let the lead's helper apply its own test; a taut, repaired point passes it
            points = np.where(taut[:, None], points, 0.0)
        points = linearization_point(problem, points, cones(), slack_force)
        return Linearization(points=points, linearized=problem.mask.copy())
    if points is None:
        points = np.zeros((problem.n, 3))
    return Linearization(points=points, linearized=problem.mask & taut)
