"""The numbers one ``socp`` solve needs, shared by its two backends (NOTES section 3).

Each rope's convex inner approximation of (12) is written as ONE three-dimensional
second-order cone in its force, ``s_i = G_i @ F_i + h_i`` with ``|(s_i1, s_i2)| <= s_i0``,
so both cones (and a mix of them across ropes) share one sparsity pattern:

- inscribed cone ``|F| cos(gamma) <= d . F`` (``allocation.cones.inscribed_cones``), with
  ``(d, b1, b2)`` an orthonormal frame: ``G = [sin(gamma) d; cos(gamma) b1; cos(gamma) b2]``,
  ``h = 0``;
- tangent cone of (12), the convex-concave linearisation. (12) says the angle between
  ``F`` and the line of ``a`` is at least ``beta = asin(r / |a|)``: with ``a_hat = a / |a|``
  it is the difference of convex functions ``(r / |a|) |F| - |a_hat x F| <= 0``. Replacing
  the concave part ``-|a_hat x F|`` by its tangent at ``F_p`` (``|a_hat x F| >= w . F``,
  ``w`` the unit part of ``F_p`` perpendicular to ``a``) gives the convex
  ``(r / |a|) |F| <= w . F``: the circular cone of axis ``w`` and half-angle ``pi/2 - beta``,
  the widest cone inside (12) (it touches both nappes of the excluded double cone). With
  ``k = sqrt(c) / r``, ``c = |a|^2 - r^2``: ``G = [k w; a_hat; a_hat x w]``, ``h = 0``. It
  lies inside (12) WHATEVER ``F_p`` is, contains the whole ray of ``F_p`` when ``F_p``
  satisfies (12), and touches (12)'s boundary along it. (NOTES' split ``(a.F)^2 <= c (2
  F_p.F - |F_p|^2)`` linearises the same constraint written as a difference of quadratics;
  its set contains only ``F_p`` itself on the ray of a boundary point and is empty-ish at a
  slack rope, so its iterations crawl and a rope slack at the start never joins in.)

A rope whose previous force was slack, missing or along ``a`` takes the tangent cone whose
axis is the perpendicular part of its inscribed cone's axis: that cone contains the whole
inscribed cone (both axes lie in the vertical plane of ``a`` and the inscribed cone clears
the same nappes), so a cold pass is never worse than the inscribed program. Out-of-service
ropes get vacuous rows (``sample_data``).

The penalty convex-concave procedure (``allocation.socp_penalty``) relaxes each rope's
tangent cone by a slack ``sigma_i >= 0`` (N) on its first row, ``|(s_i1, s_i2)| <= s_i0 +
sigma_i``, and adds ``penalty * sum sigma_i`` to the objective (``SampleData.penalty``).

Forces are in N, torques in N m, the cone offsets ``h`` in N; ``sample_data`` divides all
of them by one scale so that the solver sees numbers of order one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from squadlift.geometry import read_only

from .cone_kernels import (
    inscribed_cone_gains,
    inscribed_gains,
    perpendicular,
    tangent_gains,
    tangent_parts,
)
from .cones import InscribedCones, inscribed_cones
from .problem import AllocationProblem, cross_rows
from .result import record
from .socp_kernels import scaled_sample

PERPENDICULAR_FLOOR = 1e-9
"""A previous force whose part perpendicular to ``a_i`` is below this fraction of its size
gives no tangent direction (it lies along the excluded cone's axis)."""
DEEP_MISS = 0.1
"""A force pushed out of its cone whose miss of (12) (``AllocationProblem.sphere_miss``)
exceeds this fraction of its size lies deep in the excluded cone: its own direction would
keep it on the side it came from, so its worth's direction replaces it."""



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
    """Where (12) was linearised: the tangent cone of rope i has axis ``directions[i]``.

    - ``points`` ``(n, 3)``: the forces it was built at (the previous answer; zeros where
      there was none);
    - ``directions`` ``(n, 3)``: unit, perpendicular to ``a_i``;
    - ``from_previous`` ``(n,)`` bool: the direction came from ``points`` or, for a slack
      rope, from the multipliers of (10) (else from the inscribed cone's axis).
    """

    points: np.ndarray
    directions: np.ndarray
    from_previous: np.ndarray

    def gap(self, problem: AllocationProblem, forces: np.ndarray) -> np.ndarray:
        """``w_i . F_i - (r / |a_i|) |F_i|`` per rope ``(n,)``, N; ``>= 0`` inside the
        tangent cone (and then (12) holds)."""
        mags = np.sqrt(np.einsum("ij,ij->i", forces, forces))
        return (np.einsum("ij,ij->i", self.directions, forces)
                - problem.sphere_radius / problem.axis_norms * mags)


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
      ``tie_break * scale`` (the problem's tie-break, see ``AllocationProblem``);
    - ``penalty``: ``None`` for the program without slacks (the inscribed cones), else the
      weight of ``sum sigma_i`` (each rope's slack on its cone, module docstring), per N of
      slack in N of objective;
    - ``carrier``: ``None``, or ``(tan(carrier_tilt), carrier_lift / scale)`` of the problem's
      carrier cone, one more SOC(3) per rope: ``(slope (lift + y_iz), y_ix, y_iy)``;
    - ``lie``: ``None``, or the problem's lie blocks times ``scale`` ``(n, 3, 3)``
      (``AllocationProblem.lie_blocks``): ``1/2 sum_i y_i^T lie_i y_i`` in the objective.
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
    penalty: float | None = None
    carrier: tuple[float, float] | None = None
    lie: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.arms.shape[0]


def sample_data(problem: AllocationProblem, rows: ConeRows,
                penalty: float | None = None) -> SampleData:
    """The backend data of ``problem`` with cone rows ``rows`` (in N, unscaled) and the
    slack ``penalty`` (``None``: no slacks); the scale is the largest force component asked
    (at least 1 N)."""
    n = problem.n
    wrench, columns, upward, gain, value = (np.empty(6), np.empty(n), np.empty(n),
                                            np.empty(n), np.empty(n))
    gains, offsets = np.empty((n, 3, 3)), np.empty((n, 3))
    scale = scaled_sample(problem.force, problem.wrench, problem.mask, problem.bounds,
                          rows.gains, rows.offsets, wrench, columns, upward, gain, value,
                          gains, offsets)  # compiled: allocation.socp_kernels
    lie = problem.lie_blocks()
    return record(
        SampleData,
        arms=problem.arms,
        columns=columns,
        wrench=wrench,
        upward_value=upward,
        bound_gain=gain,
        bound_value=value,
        rows=record(ConeRows, gains=gains, offsets=offsets),
        scale=scale,
        quadratic=problem.tie_break * scale,
        penalty=penalty,
        carrier=(None if problem.carrier_tilt is None
                 else (problem.carrier_slope, problem.carrier_lift / scale)),
        lie=None if lie is None else lie * scale,
    )


def inscribed_rows(cones: InscribedCones) -> ConeRows:
    """The inscribed cones as SOC(3) rows: ``|F| cos(gamma) <= d . F`` (compiled:
    ``allocation.cone_kernels.inscribed_gains``).

    The frame: ``h`` the unit horizontal part of ``d`` (``e1`` when ``d`` is vertical),
    ``b1 = e3 x h`` horizontal, ``b2 = d_z h - |d_h| e3`` in the vertical plane of ``d``.
    """
    n = cones.axes.shape[0]
    gains = np.empty((n, 3, 3))
    inscribed_gains(cones.axes, cones.half_angles, gains)
    return record(ConeRows, gains=gains, offsets=np.zeros((n, 3)))


def inscribed_problem_rows(problem: AllocationProblem, margin: float) -> ConeRows:
    """``inscribed_rows(inscribed_cones(problem, margin))`` in one compiled pass
    (``allocation.cone_kernels.inscribed_cone_gains``); ``inscribed_cones`` raises its
    error when no cone of positive width fits."""
    n = problem.n
    axes, gamma, gains = np.empty((n, 3)), np.empty(n), np.empty((n, 3, 3))
    if inscribed_cone_gains(problem.axes, problem.axis_norms, problem.sphere_radius,
                            float(margin), problem.rotation, axes, gamma, gains) >= 0:
        return inscribed_rows(inscribed_cones(problem, margin))
    return record(ConeRows, gains=gains, offsets=np.zeros((n, 3)))


def tangent_rows(problem: AllocationProblem, lin: Linearization) -> ConeRows:
    """The tangent cones of (12) along ``lin.directions`` as SOC(3) rows (module docstring):
    ``G = [k w; a_hat; a_hat x w]``, ``k = sqrt(c) / r``, ``h = 0`` (compiled:
    ``allocation.cone_kernels.tangent_gains``)."""
    gains = np.empty((problem.n, 3, 3))
    tangent_gains(problem.axes, problem.axis_norms, problem.cone_slack,
                  problem.sphere_radius, np.ascontiguousarray(lin.directions), gains)
    return record(ConeRows, gains=gains, offsets=np.zeros((problem.n, 3)))


def rope_prices(problem: AllocationProblem, prices: np.ndarray) -> np.ndarray:
    """``g_i = y_f + y_tau x (R p_i)`` ``(n, 3)``: what a unit force on rope i is worth
    through (10), for the multipliers ``prices = (y_f, y_tau)`` ``(6,)``."""
    return prices[:3] + cross_rows(np.broadcast_to(prices[3:], problem.arms.shape),
                                   problem.arms)


def linearization(problem: AllocationProblem, previous: np.ndarray | None,
                  cones: Callable[[], InscribedCones], slack_force: float,
                  prices: np.ndarray | None = None,
                  pushed: np.ndarray | None = None) -> Linearization:
    """Where to linearise (12) this pass: the tangent cone along each previous force
    (module docstring).

    A rope whose previous force is at least ``slack_force`` N and not along ``a_i`` takes
    that force's direction perpendicular to ``a_i`` (the tangent cone lies inside (12)
    whatever the force). When the multipliers ``prices`` ``(6,)`` of (10) are known, a
    slack rope, and a rope ``pushed`` ``(n,)`` bool out of its cone by its slack in the
    pass that gave ``previous``, take the direction of their worth ``rope_prices``
    instead: the tangent cone nearest to where a pull would lower the objective most. (A
    slack rope's ``F = 0`` lies in every cone, so descent is kept; a force pushed into the
    excluded cone would keep its rope on the side it came from, where the penalty passes
    can stall.) The others (no force yet, along the axis, no prices) take the
    perpendicular part of their inscribed cone's axis, whose tangent cone contains the
    whole inscribed cone. ``cones`` is called only when some rope needs it.
    """
    n = problem.n
    if previous is not None and previous.shape == (n, 3):
        points = read_only(previous)  # as the allocator's answers (one compilation)
        perp, size, mags = np.empty((n, 3)), np.empty(n), np.empty(n)
        taut, directions = np.empty(n, dtype=np.bool_), np.empty((n, 3))
        every = tangent_parts(points, problem.axes, problem.axis_norms, slack_force,
                              PERPENDICULAR_FLOOR, perp, size, mags, taut, directions)
        if every and (pushed is None or not pushed.any()):  # the common case
            directions.setflags(write=False)  # perp / size, written by tangent_parts
            return record(Linearization, points=points, directions=directions,
                          from_previous=taut)
        guide = ~taut
        if pushed is not None and pushed.any():
            # only a force pushed deep into the excluded cone: one just outside its cone
            # keeps its own direction (the plain convex-concave step)
            guide = guide | (pushed & (problem.sphere_miss(points) > DEEP_MISS * mags))
        if prices is not None and guide.any():
            worth, worth_size = _perpendicular(problem, rope_prices(problem, prices))
            use = guide & (worth_size > PERPENDICULAR_FLOOR)
            perp = np.where(use[:, None], worth, perp)
            size = np.where(use, worth_size, size)
            taut = taut | use
    else:
        points, perp, size = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
        taut = np.zeros(n, dtype=bool)
    if not taut.all():
        other, other_size = _perpendicular(problem, cones().axes)
        perp = np.where(taut[:, None], perp, other)
        size = np.where(taut, size, other_size)
    directions = perp / size[:, None]
    directions.setflags(write=False)
    return record(Linearization, points=points, directions=directions, from_previous=taut)


def _perpendicular(problem: AllocationProblem, vectors: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The parts of ``vectors`` ``(n, 3)`` perpendicular to each ``a_i`` and their sizes
    ``(n,)`` (compiled: ``allocation.cone_kernels.perpendicular``)."""
    perp, size = np.empty((problem.n, 3)), np.empty(problem.n)
    perpendicular(read_only(vectors), problem.axes,
                  problem.axis_norms, perp, size)
    return perp, size
