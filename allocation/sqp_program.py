"""The paper's exact program (10)-(15) as smooth functions for SLSQP.

Forces ``x`` ``(3k,)`` stack the ``k`` ropes in service; ropes out of service have no
variables (their force is zero by construction). For ``F_i = x[3i:3i+3]``:

- objective (14): ``sum_i sqrt(|F_i|^2 + eps^2)``, a smooth stand-in for ``sum_i |F_i|``;
- equalities (10): ``A x - w = 0`` (``A`` ``(6, 3k)``, world frame), reduced to its
  independent rows when it is rank-deficient (``sqp_layout``);
- (12): ``(1 - r^2/|a_i|^2) |F_i|^2 - (u_i . F_i)^2 >= 0`` with ``u_i = a_i / |a_i|``: the
  NOTES section 3 form ``c_i |F_i|^2 - (a_i . F_i)^2 >= 0`` divided by the positive constant
  ``|a_i|^2`` (and by ``s_i``, see ``RopeProgram.scale_at``);
- the bound: ``max_force_i^2 - |F_i|^2 >= 0`` for ropes with a finite bound;
- (13): ``F_iz >= 0``.

SLSQP works in scaled variables ``y`` with ``F_i = T_i y_i`` (``RopeProgram.scale_at``), so
(13) is a linear inequality row rather than a box. ``PhaseOne`` is the feasibility program
``min 1/2 |A x - w|^2`` under the same inequalities. All derivatives are analytic.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import nnls

from .problem import AllocationProblem
from .rates import RateLimits
from .sqp_kernels import (
    RADIAL_STRETCH,  # noqa: F401  (re-exported)
    inequalities,
    inequality_jacobian,
    phase_gradient,
    phase_value,
    program_gradient,
    program_value,
    residual,
    scaling,
    smooth_norms,
    violation,
)
from .sqp_layout import EQUALITY_ROWS, RopeLayout, equality_blocks

ACTIVE_TOLERANCE = 1e-6
"""N: an inequality row this close to zero counts as active in ``RopeProgram.stationarity``."""


class RopeProgram:
    """The smooth program of one ``AllocationProblem`` (see the module docstring).

    Implements ``sqp_driver.SmoothProgram`` in the scaled variables ``y`` ``(3k,)``, with
    the ``meq`` independent rows of (10) first. Call ``scale_at`` before handing it to a
    driver; the measuring methods take forces ``x`` ``(3k,)``.
    """

    def __init__(self, problem: AllocationProblem, layout: RopeLayout, smoothing: float,
                 rates: SampleRates | None = None):
        act = layout.active
        k = act.size
        self.layout = layout
        self.k = k
        self.nv = 3 * k
        self.meq = layout.meq
        self.mineq = layout.mineq
        self.eps = smoothing
        self.eps2 = smoothing * smoothing
        self.tie_break = problem.tie_break
        blocks = problem.lie_blocks()
        self.lie = None if blocks is None else np.ascontiguousarray(blocks[act])
        """The lie term's blocks ``(k, 3, 3)`` of the ropes in service, or ``None``."""
        self.full_matrix = equality_blocks(problem.arms if layout.full else problem.arms[act]
                                           ).reshape(EQUALITY_ROWS, 3 * k)
        """``A`` ``(6, 3k)`` of (10)."""
        self.full_wrench = problem.wrench
        self.unreachable = 0.0
        """Largest component of the wrench that no forces on these ropes produce (N, N m)."""
        if layout.span is None:
            self.matrix, self.wrench = self.full_matrix, self.full_wrench
        else:  # rank-deficient (10): keep its independent rows (world frame: diag(R, R))
            rot = problem.rotation
            turn = np.zeros((EQUALITY_ROWS, EQUALITY_ROWS))
            turn[:3, :3] = turn[3:, 3:] = rot
            span, gap = turn @ layout.span, turn @ layout.gap
            self.matrix = span.T @ self.full_matrix
            self.wrench = span.T @ self.full_wrench
            self.unreachable = float(np.abs(gap.T @ self.full_wrench).max())
        norms = problem.axis_norms[act]
        self.unit = problem.axes[act] / norms[:, None]
        """``u_i = a_i / |a_i|`` ``(k, 3)``."""
        self.ratio = problem.sphere_radius / norms
        """``r / |a_i|`` ``(k,)``: the sine of the excluded cone's half-angle."""
        self.keep = 1.0 - self.ratio**2
        """``c_i / |a_i|^2`` ``(k,)`` of (12)."""
        self.caps = problem.bounds[act][layout.bounded]
        """Finite bounds ``(kb,)`` of the bounded ropes in service, N."""
        self.caps2 = self.caps**2
        self.free = np.full(3 * k, np.inf)
        """No box on ``y``: every constraint is a row (``(3k,)`` of ``inf``)."""
        self.rates = rates
        """Rate limits of this sample (``allocation.rates``), or ``None``: their rows follow
        (13) (``SampleRates.rows`` of them)."""
        self.rate_weight = 0.0 if rates is None else rates.weight
        self.upward_end = 2 * k + self.caps.size
        if rates is not None:
            self.mineq += rates.rows
        self.bounded = layout.bounded
        """Positions ``(kb,)`` in ``0..k-1`` of the bounded ropes in service."""
        self._x = np.empty(3 * k)
        """Forces of the last evaluation (scratch of the compiled kernels)."""

    # -- scaling ---------------------------------------------------------------------------
    def scale_at(self, x0: np.ndarray) -> np.ndarray:
        """Fix the variable and row scaling at the start ``x0`` ``(3k,)``; return ``y0``.

        SLSQP starts its quasi-Newton Hessian at the identity. For rope i the smooth norm's
        Hessian is ``(I - v v^T |F|^2/s^2) / s`` (``s = sqrt(|F|^2 + eps^2)``, ``v = F/|F|``):
        about ``1/eps`` for a slack rope, ``1/|F|`` across a taut rope and nearly zero along
        it (the norm is linear along its own direction). So ``F_i = T_i y_i`` with
        ``T_i = sqrt(s_i) (I + (beta_i - 1) v_i v_i^T)``, ``beta_i = clip(s_i/eps, 1, 30)``:
        unit curvature across, a long stretch along a taut rope (measured: warm starts need
        about a third of the iterations of a diagonal scaling). Rows of (12) are divided by
        ``s_i`` and bound rows by ``2 max_force_i``, so every row is in newtons and SLSQP's
        tolerance means the same for slack and taut ropes.
        """
        k, nv = self.k, self.nv
        self.blocks = np.empty((k, 3, 3))
        """The symmetric blocks ``T_i`` ``(k, 3, 3)``."""
        self.scale = np.empty((nv, nv))
        """``T`` ``(3k, 3k)``: block diagonal of the symmetric ``T_i``; ``x = T y``."""
        self.cone_weight = np.empty(k)
        self.cone_keep = np.empty(k)
        self.bound_weight = np.empty(self.caps.size)
        self.fixed = np.empty((self.meq + self.mineq, nv))
        """Rows that are linear in ``y``, constant over a solve: (10) and (13)."""
        y0 = np.empty(nv)
        scaling(np.ascontiguousarray(x0, dtype=float), self.eps, self.keep, self.matrix,
                self.caps, self.blocks, self.scale, self.cone_weight, self.cone_keep,
                self.bound_weight, self.fixed, y0)  # compiled: allocation.sqp_kernels
        return y0

    def unscale(self, y: np.ndarray) -> np.ndarray:
        """Forces ``x`` ``(3k,)`` of the scaled variables ``y`` ``(3k,)``; (13) is a row, so
        a last ``-1e-12`` on some ``F_iz`` is clipped to zero."""
        x = self.scale @ y
        x[2::3] = np.maximum(x[2::3], 0.0)
        return x

    # -- SmoothProgram (in the scaled variables y, compiled: allocation.sqp_kernels) --------
    def value(self, y: np.ndarray, constraints: np.ndarray) -> float:
        x = self._x
        # (10), (12), the bounds, (13); (14) smoothed plus the problem's tie-break
        value = program_value(self.blocks, y, self.matrix, self.wrench, self.unit,
                              self.cone_keep, self.cone_weight, self.bounded,
                              self.bound_weight, self.caps2, self.eps2, self.tie_break, x,
                              constraints)
        if self.rates is not None:
            forces = x.reshape(self.k, 3)
            self._rate_values(forces, constraints[self.meq:])
            if self.rate_weight:
                step = forces - self.rates.previous
                value += 0.5 * self.rate_weight * float((step * step).sum())
        if self.lie is not None:  # the ropes' lie (AllocationProblem)
            forces = x.reshape(self.k, 3)
            value += 0.5 * float(np.einsum("ki,kij,kj->", forces, self.lie, forces))
        return value

    def gradient(self, y: np.ndarray, grad: np.ndarray, jacobian: np.ndarray) -> None:
        x = self._x
        program_gradient(self.blocks, y, self.unit, self.cone_keep, self.cone_weight,
                         self.bounded, self.bound_weight, self.eps2, self.tie_break,
                         self.fixed, self.meq, x, grad, jacobian)
        if self.rates is not None:
            forces = x.reshape(self.k, 3)
            if self.rate_weight:
                grad += self.scale @ (self.rate_weight * (forces - self.rates.previous)).ravel()
            self._rate_jacobian(forces, jacobian, self.meq, self.scale)
        if self.lie is not None:
            forces = x.reshape(self.k, 3)
            grad += self.scale @ np.einsum("kij,kj->ki", self.lie, forces).ravel()

    # -- shared with PhaseOne and the prioritised phases (allocation.sqp_priority) ---------
    def _inequalities(self, forces: np.ndarray, sq: np.ndarray, out: np.ndarray) -> None:
        """The inequality rows (``mineq``) at ``forces`` ``(k, 3)`` into ``out``."""
        inequalities(np.ascontiguousarray(forces).ravel(), self.unit, self.cone_keep,
                     self.cone_weight, self.bounded, self.bound_weight, self.caps2, out)
        if self.rates is not None:
            self._rate_values(forces, out)

    def _inequality_jacobian(self, forces: np.ndarray, jacobian: np.ndarray,
                             offset: int) -> None:
        """Their gradients in ``y`` into ``jacobian`` from row ``offset``."""
        inequality_jacobian(np.ascontiguousarray(forces).ravel(), self.unit, self.cone_keep,
                            self.cone_weight, self.bounded, self.bound_weight, self.blocks,
                            jacobian, offset)
        if self.rates is not None:
            self._rate_jacobian(forces, jacobian, offset, self.scale)

    # -- the rate-limit and carrier rows (allocation.rates) ---------------------------------
    def _rate_values(self, forces: np.ndarray, out: np.ndarray) -> None:
        """The rows after (13) at ``forces`` ``(k, 3)`` into ``out`` (the inequalities)."""
        sq = (forces * forces).sum(axis=1)
        out[self.upward_end:] = self.rates.values(forces, sq, self.cone_weight)

    def _rate_jacobian(self, forces: np.ndarray, jacobian: np.ndarray, offset: int,
                       scale: np.ndarray | None) -> None:
        """Their gradients (in ``y`` through ``scale``, or in the forces when ``None``) into
        ``jacobian``, whose inequality rows start at ``offset``."""
        lay = self.layout
        for r, grads in enumerate(self.rates.gradients(forces, self.cone_weight)):
            jacobian[offset + self.upward_end + r * self.k + lay.cone_rows, lay.cone_cols] = (
                grads.ravel() if scale is None else scale @ grads.ravel())

    # -- measuring, in forces x -------------------------------------------------------------
    def objective(self, x: np.ndarray) -> float:
        """The smoothed (14) at ``x`` ``(3k,)``, N."""
        return float(smooth_norms(np.ascontiguousarray(x, dtype=float), self.eps2))

    def residual(self, x: np.ndarray) -> float:
        """Max abs residual of all six rows of (10) at ``x`` ``(3k,)`` (N, N m)."""
        return float(residual(self.full_matrix, self.full_wrench, x))

    def violation(self, x: np.ndarray) -> float:
        """Largest violation at ``x`` ``(3k,)`` of (12) (perpendicular miss, N, as
        ``Violations.sphere``), (13) and the bound, N; ``0`` when all hold."""
        worst = float(violation(x, self.unit, self.ratio, self.bounded, self.caps))
        if self.rates is not None:
            worst = max(worst, self.rates.violation(x.reshape(self.k, 3)))
        return worst

    def stationarity(self, x: np.ndarray) -> float:
        """How far ``x`` ``(3k,)`` is from a first-order (KKT) point of the smooth program:
        ``min |grad f - A^T mu - J_act^T lambda|`` over ``mu`` free and ``lambda >= 0``
        (non-negative least squares), divided by ``max(1, |grad f|)``.

        Active rows: (12) of ropes near slack (``|F_i| < 10 eps``) or within
        ``ACTIVE_TOLERANCE``, bounds and (13) within it. Uses the scaling of the last
        ``scale_at``. SLSQP can report success after a failed line search at a point that
        is not stationary (seen with three ropes of a rectangle, two of them diagonal); this
        catches it.
        """
        k, kb, meq, nv = self.k, self.caps.size, self.meq, self.nv
        forces = x.reshape(k, 3)
        # the gradients in the forces: the kernels with T = I
        grad = np.empty(nv)
        jac = np.empty((meq + self.mineq, nv), order="F")  # as the driver's (one compile)
        program_gradient(self.layout.identity, np.ascontiguousarray(x), self.unit, self.cone_keep,
                         self.cone_weight, self.bounded, self.bound_weight, self.eps2,
                         self.tie_break, np.zeros(jac.shape), meq, np.empty(nv), grad, jac)
        rows = jac[meq:]
        rows[np.arange(k + kb, self.upward_end), np.arange(2, nv, 3)] = 1.0
        values = np.zeros(self.mineq)
        inequalities(x, self.unit, self.cone_keep, self.cone_weight, self.bounded,
                     self.bound_weight, self.caps2, values)
        if self.rates is not None:
            if self.rate_weight:
                grad += self.rate_weight * (forces - self.rates.previous).ravel()
            self._rate_jacobian(forces, rows, 0, None)
            self._rate_values(forces, values)
        if self.lie is not None:
            grad += np.einsum("kij,kj->ki", self.lie, forces).ravel()
        sq = (forces * forces).sum(axis=1)
        active = values <= ACTIVE_TOLERANCE
        active[:k] |= sq < 100.0 * self.eps2
        basis = np.vstack([self.matrix, -self.matrix, rows[active]]).T
        misfit = nnls(basis, grad)[1]
        return misfit / max(1.0, math.sqrt(float(grad @ grad)))

    def forces(self, x: np.ndarray, n: int) -> np.ndarray:
        """All ``n`` ropes' forces ``(n, 3)``: ``x`` on the ropes in service, zero elsewhere."""
        out = np.zeros((n, 3))
        out[self.layout.active] = x.reshape(self.k, 3)
        return out


class SampleRates:
    """This sample's rate limits for ``RopeProgram`` (``allocation.rates``), on the ``k``
    ropes in service: ``previous`` ``(k, 3)``, the change bound (``k`` rows, N, when set) and
    the turn bound (``2k`` rows when set: ``e.F >= 0`` and ``((e.F)^2 - cos^2 |F|^2) / s``;
    ropes that were slack get the vacuous value 1 and a zero gradient), and the problem's
    carrier cone (``k`` rows when ``carrier = (tan(carrier_tilt), carrier_lift)`` is given:
    ``(tan^2 (lift + F_z)^2 - |F_h|^2) / s``; with (13) and ``lift >= 0`` only its upper
    nappe is reachable, so the row is the convex cone of ``AllocationProblem``), and the
    problem's lie cone (``2k`` rows when ``lie = (u (k, 3), lie_angle)`` is given: the turn
    bound's rows around the ropes' ``lying`` directions)."""

    def __init__(self, limits: RateLimits, previous: np.ndarray, turning: np.ndarray,
                 carrier: tuple[float, float] | None = None,
                 lie: tuple[np.ndarray, float] | None = None):
        self.weight = limits.rate_weight
        self.previous = previous
        self.change = limits.max_change
        self.turn = limits.max_turn
        self.turning = turning.astype(float)
        mags = np.linalg.norm(previous, axis=1)
        self.axis = np.where(turning[:, None], previous / np.where(mags > 0, mags, 1.0)[:, None],
                             0.0)
        self.cos2 = 0.0 if self.turn is None else float(np.cos(self.turn) ** 2)
        k = previous.shape[0]
        self.carrier = carrier
        # the turn bound and the lie cone as (axis (k, 3), angle, cos^2, on (k,)): one form
        self.turn_cone = (None if self.turn is None else
                          (self.axis, self.turn, self.cos2, self.turning))
        self.lie = (None if lie is None else
                    (lie[0], lie[1], float(np.cos(lie[1]) ** 2), np.ones(k)))
        self.rows = ((k if self.change is not None else 0) + (2 * k if self.turn is not None else 0)
                     + (k if carrier is not None else 0) + (2 * k if lie is not None else 0))

    def values(self, forces: np.ndarray, sq: np.ndarray, weight: np.ndarray) -> np.ndarray:
        out = []
        if self.change is not None:
            step = forces - self.previous
            out.append((0.5 / self.change) * (self.change**2 - (step * step).sum(axis=1)))
        if self.turn_cone is not None:
            out += _cone_values(forces, sq, weight, self.turn_cone)
        if self.carrier is not None:
            slope, lift = self.carrier
            up = lift + forces[:, 2]
            out.append(weight * (slope * slope * up * up - forces[:, 0] ** 2 - forces[:, 1] ** 2))
        if self.lie is not None:
            out += _cone_values(forces, sq, weight, self.lie)
        return np.concatenate(out) if out else np.zeros(0)

    def gradients(self, forces: np.ndarray, weight: np.ndarray) -> list[np.ndarray]:
        """Per block of ``k`` rows, the gradients ``(k, 3)`` in the forces."""
        out = []
        if self.change is not None:
            out.append(-(forces - self.previous) / self.change)
        if self.turn_cone is not None:
            out += _cone_gradients(forces, weight, self.turn_cone)
        if self.carrier is not None:
            slope, lift = self.carrier
            grad = -2.0 * forces
            grad[:, 2] = 2.0 * slope * slope * (lift + forces[:, 2])
            out.append(weight[:, None] * grad)
        if self.lie is not None:
            out += _cone_gradients(forces, weight, self.lie)
        return out

    def violation(self, forces: np.ndarray) -> float:
        """Largest violation, N: change beyond the bound, distance outside the turn, carrier
        or lie cone."""
        worst = 0.0
        if self.change is not None:
            worst = max(worst, float((np.linalg.norm(forces - self.previous, axis=1)
                                      - self.change).max()))
        if self.turn_cone is not None and self.turning.any():
            worst = max(worst, _cone_miss(forces, self.turn_cone))
        if self.carrier is not None:
            slope, lift = self.carrier
            tilt = math.atan(slope)
            miss = (math.cos(tilt) * np.hypot(forces[:, 0], forces[:, 1])
                    - math.sin(tilt) * (lift + forces[:, 2]))
            worst = max(worst, float(miss.max()))
        if self.lie is not None:
            worst = max(worst, _cone_miss(forces, self.lie))
        return worst


def _cone_values(forces: np.ndarray, sq: np.ndarray, weight: np.ndarray, cone: tuple
                 ) -> list[np.ndarray]:
    """The two rows per rope of a cone ``(axis, angle, cos^2, on)`` of ``SampleRates``:
    ``e.F >= 0`` and ``w ((e.F)^2 - cos^2 |F|^2) >= 0``; 1 (vacuous) where it is off."""
    axis, _, cos2, on = cone
    dot = (forces * axis).sum(axis=1)
    vacuous = 1.0 - on
    return [on * dot + vacuous, on * weight * (dot * dot - cos2 * sq) + vacuous]


def _cone_gradients(forces: np.ndarray, weight: np.ndarray, cone: tuple) -> list[np.ndarray]:
    """The gradients ``(k, 3)`` of ``_cone_values``' two rows in the forces."""
    axis, _, cos2, on = cone
    dot = (forces * axis).sum(axis=1)
    return [on[:, None] * axis,
            (on * weight)[:, None] * 2.0 * (dot[:, None] * axis - cos2 * forces)]


def _cone_miss(forces: np.ndarray, cone: tuple) -> float:
    """The largest distance (N) of a force outside its cone, over the ropes where it is on."""
    axis, angle, _, on = cone
    dot = (forces * axis).sum(axis=1)
    perp = np.linalg.norm(forces - dot[:, None] * axis, axis=1)
    return float((on * (np.cos(angle) * perp - np.sin(angle) * dot)).max())


class PhaseOne:
    """``min 1/2 |A x - w|^2`` subject to (12), (13) and the bounds of ``program``: the least
    equality residual the ropes can reach (a LOCAL answer: the set is non-convex).

    Uses ``program``'s scaling; call ``program.scale_at`` first."""

    meq = 0

    def __init__(self, program: RopeProgram):
        self.program = program
        self.nv = program.nv
        self.mineq = program.mineq

    def value(self, y: np.ndarray, constraints: np.ndarray) -> float:
        prog = self.program
        value = phase_value(prog.blocks, y, prog.matrix, prog.wrench, prog.unit,
                            prog.cone_keep, prog.cone_weight, prog.bounded, prog.bound_weight,
                            prog.caps2, prog._x, constraints)
        if prog.rates is not None:
            prog._rate_values(prog._x.reshape(prog.k, 3), constraints)
        return value

    def gradient(self, y: np.ndarray, grad: np.ndarray, jacobian: np.ndarray) -> None:
        prog = self.program
        phase_gradient(prog.blocks, y, prog.matrix, prog.wrench, prog.unit, prog.cone_keep,
                       prog.cone_weight, prog.bounded, prog.bound_weight, prog.fixed, prog._x,
                       grad, jacobian)
        if prog.rates is not None:
            prog._rate_jacobian(prog._x.reshape(prog.k, 3), jacobian, 0, prog.scale)
