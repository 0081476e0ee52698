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
from .sqp_layout import EQUALITY_ROWS, RopeLayout, equality_blocks

RADIAL_STRETCH = 30.0
"""Largest extra scale along a taut rope's own direction (see ``RopeProgram.scale_at``)."""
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
        self.full_matrix = equality_blocks(problem.arms[act]).reshape(EQUALITY_ROWS, 3 * k)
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
        k, lay = self.k, self.layout
        forces = x0.reshape(k, 3)
        sq = (forces * forces).sum(axis=1)
        size = np.sqrt(sq + self.eps2)
        mags = np.sqrt(sq)
        dirs = np.divide(forces, mags[:, None], out=np.zeros_like(forces),
                         where=mags[:, None] > 0)
        stretch = np.clip(size / self.eps, 1.0, RADIAL_STRETCH)
        root = np.sqrt(size)
        blocks = (root[:, None, None] * (np.eye(3) + (stretch - 1.0)[:, None, None]
                                         * dirs[:, :, None] * dirs[:, None, :]))
        self.scale = np.zeros((self.nv, self.nv))
        """``T`` ``(3k, 3k)``: block diagonal of the symmetric ``T_i``; ``x = T y``."""
        self.scale[lay.block_rows, lay.block_cols] = blocks.ravel()
        self.cone_weight = 1.0 / size
        self.cone_keep = self.keep * self.cone_weight
        self.bound_weight = 0.5 / self.caps
        # rows that are linear in y are constant over a solve: (10) and (13)
        fixed = np.zeros((self.meq + self.mineq, self.nv))
        fixed[:self.meq] = self.matrix @ self.scale
        fixed[self.meq + k + self.caps.size:self.meq + self.upward_end] = self.scale[2::3]
        self.fixed = fixed
        along = (forces * dirs).sum(axis=1) * (1.0 / stretch - 1.0)
        return ((forces + along[:, None] * dirs) / root[:, None]).ravel()  # T^-1 x0

    def unscale(self, y: np.ndarray) -> np.ndarray:
        """Forces ``x`` ``(3k,)`` of the scaled variables ``y`` ``(3k,)``; (13) is a row, so
        a last ``-1e-12`` on some ``F_iz`` is clipped to zero."""
        x = self.scale @ y
        x[2::3] = np.maximum(x[2::3], 0.0)
        return x

    # -- SmoothProgram (in the scaled variables y) -------------------------------------------
    def value(self, y: np.ndarray, constraints: np.ndarray) -> float:
        x = self.scale @ y
        forces = x.reshape(self.k, 3)
        sq = (forces * forces).sum(axis=1)
        constraints[:self.meq] = self.matrix @ x - self.wrench  # (10)
        self._inequalities(forces, sq, constraints[self.meq:])
        # (14), smoothed, plus the problem's tie-break (and the rate penalty)
        value = float(np.sqrt(sq + self.eps2).sum() + 0.5 * self.tie_break * sq.sum())
        if self.rate_weight:
            step = forces - self.rates.previous
            value += 0.5 * self.rate_weight * float((step * step).sum())
        return value

    def gradient(self, y: np.ndarray, grad: np.ndarray, jacobian: np.ndarray) -> None:
        forces = (self.scale @ y).reshape(self.k, 3)
        sq = (forces * forces).sum(axis=1)
        grad[:] = self.scale @ self._cost_gradient(forces, sq).ravel()
        jacobian[:] = self.fixed
        self._inequality_jacobian(forces, jacobian, self.meq)

    def _cost_gradient(self, forces: np.ndarray, sq: np.ndarray) -> np.ndarray:
        """Gradient ``(k, 3)`` in the forces of the smooth cost."""
        grad = forces * (1.0 / np.sqrt(sq + self.eps2) + self.tie_break)[:, None]
        if self.rate_weight:
            grad += self.rate_weight * (forces - self.rates.previous)
        return grad

    # -- shared with PhaseOne ---------------------------------------------------------------
    def _inequalities(self, forces: np.ndarray, sq: np.ndarray, out: np.ndarray) -> None:
        k, kb = self.k, self.caps.size
        dot = (forces * self.unit).sum(axis=1)
        out[:k] = self.cone_keep * sq - self.cone_weight * dot * dot  # (12) / (|a|^2 s)
        if kb:
            out[k:k + kb] = self.bound_weight * (self.caps2 - sq[self.layout.bounded])
        out[k + kb:self.upward_end] = forces[:, 2]  # (13)
        if self.rates is not None:
            out[self.upward_end:] = self.rates.values(forces, sq, self.cone_weight)

    def _cone_rows(self, forces: np.ndarray) -> np.ndarray:
        """Gradients ``(k, 3)`` in ``F_i`` of the scaled (12) rows."""
        dot = (forces * self.unit).sum(axis=1)
        return 2.0 * (self.cone_keep[:, None] * forces
                      - (self.cone_weight * dot)[:, None] * self.unit)

    def _inequality_jacobian(self, forces: np.ndarray, jacobian: np.ndarray,
                             offset: int) -> None:
        lay = self.layout
        # T is block diagonal and symmetric: T @ (stacked rows) maps each row into y
        rows = self._cone_rows(forces)
        jacobian[offset + lay.cone_rows, lay.cone_cols] = self.scale @ rows.ravel()
        if self.rates is not None:
            for r, grads in enumerate(self.rates.gradients(forces, self.cone_weight)):
                jacobian[offset + self.upward_end + r * self.k + lay.cone_rows,
                         lay.cone_cols] = self.scale @ grads.ravel()
        if self.caps.size:
            rows = np.zeros((self.k, 3))
            rows[lay.bounded] = (-2.0 * self.bound_weight)[:, None] * forces[lay.bounded]
            jacobian[offset + lay.bound_rows, lay.bound_cols] = (
                (self.scale @ rows.ravel())[lay.bound_cols])

    # -- measuring, in forces x -------------------------------------------------------------
    def objective(self, x: np.ndarray) -> float:
        """The smoothed (14) at ``x`` ``(3k,)``, N."""
        forces = x.reshape(self.k, 3)
        return float(np.sqrt((forces * forces).sum(axis=1) + self.eps2).sum())

    def residual(self, x: np.ndarray) -> float:
        """Max abs residual of all six rows of (10) at ``x`` ``(3k,)`` (N, N m)."""
        return float(np.abs(self.full_matrix @ x - self.full_wrench).max())

    def violation(self, x: np.ndarray) -> float:
        """Largest violation at ``x`` ``(3k,)`` of (12) (perpendicular miss, N, as
        ``Violations.sphere``), (13) and the bound, N; ``0`` when all hold."""
        forces = x.reshape(self.k, 3)
        sq = (forces * forces).sum(axis=1)
        dot = (forces * self.unit).sum(axis=1)
        mags = np.sqrt(sq)
        miss = self.ratio * mags - np.sqrt(np.maximum(sq - dot * dot, 0.0))
        worst = max(0.0, float(miss.max()), float(-forces[:, 2].min()))
        if self.caps.size:
            worst = max(worst, float((mags[self.layout.bounded] - self.caps).max()))
        if self.rates is not None:
            worst = max(worst, self.rates.violation(forces))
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
        forces = x.reshape(self.k, 3)
        sq = (forces * forces).sum(axis=1)
        grad = self._cost_gradient(forces, sq).ravel()
        rows = np.zeros((self.mineq, self.nv))
        values = np.zeros(self.mineq)
        self._inequalities(forces, sq, values)
        lay, k, kb = self.layout, self.k, self.caps.size
        rows[lay.cone_rows, lay.cone_cols] = self._cone_rows(forces).ravel()
        if kb:
            rows[lay.bound_rows, lay.bound_cols] = (
                (-2.0 * self.bound_weight)[:, None] * forces[lay.bounded]).ravel()
        rows[np.arange(k + kb, self.upward_end), np.arange(2, self.nv, 3)] = 1.0
        if self.rates is not None:
            for r, grads in enumerate(self.rates.gradients(forces, self.cone_weight)):
                rows[self.upward_end + r * k + lay.cone_rows, lay.cone_cols] = grads.ravel()
        active = values <= ACTIVE_TOLERANCE
        active[:k] |= sq < 100.0 * self.eps2
        basis = np.vstack([self.matrix, -self.matrix, rows[active]]).T
        misfit = nnls(basis, grad)[1]
        return misfit / max(1.0, float(np.linalg.norm(grad)))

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
    nappe is reachable, so the row is the convex cone of ``AllocationProblem``)."""

    def __init__(self, limits: RateLimits, previous: np.ndarray, turning: np.ndarray,
                 carrier: tuple[float, float] | None = None):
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
        self.rows = ((k if self.change is not None else 0) + (2 * k if self.turn is not None else 0)
                     + (k if carrier is not None else 0))

    def values(self, forces: np.ndarray, sq: np.ndarray, weight: np.ndarray) -> np.ndarray:
        out = []
        if self.change is not None:
            step = forces - self.previous
            out.append((0.5 / self.change) * (self.change**2 - (step * step).sum(axis=1)))
        if self.turn is not None:
            dot = (forces * self.axis).sum(axis=1)
            vacuous = 1.0 - self.turning
            out.append(self.turning * dot + vacuous)
            out.append(self.turning * weight * (dot * dot - self.cos2 * sq) + vacuous)
        if self.carrier is not None:
            slope, lift = self.carrier
            up = lift + forces[:, 2]
            out.append(weight * (slope * slope * up * up - forces[:, 0] ** 2 - forces[:, 1] ** 2))
        return np.concatenate(out) if out else np.zeros(0)

    def gradients(self, forces: np.ndarray, weight: np.ndarray) -> list[np.ndarray]:
        """Per block of ``k`` rows, the gradients ``(k, 3)`` in the forces."""
        out = []
        if self.change is not None:
            out.append(-(forces - self.previous) / self.change)
        if self.turn is not None:
            dot = (forces * self.axis).sum(axis=1)
            out.append(self.turning[:, None] * self.axis)
            out.append((self.turning * weight)[:, None]
                       * 2.0 * (dot[:, None] * self.axis - self.cos2 * forces))
        if self.carrier is not None:
            slope, lift = self.carrier
            grad = -2.0 * forces
            grad[:, 2] = 2.0 * slope * slope * (lift + forces[:, 2])
            out.append(weight[:, None] * grad)
        return out

    def violation(self, forces: np.ndarray) -> float:
        """Largest violation, N: change beyond the bound, distance outside the turn cone."""
        worst = 0.0
        if self.change is not None:
            worst = max(worst, float((np.linalg.norm(forces - self.previous, axis=1)
                                      - self.change).max()))
        if self.turn is not None and self.turning.any():
            dot = (forces * self.axis).sum(axis=1)
            perp = np.linalg.norm(forces - dot[:, None] * self.axis, axis=1)
            miss = np.cos(self.turn) * perp - np.sin(self.turn) * dot
            worst = max(worst, float((self.turning * miss).max()))
        if self.carrier is not None:
            slope, lift = self.carrier
            tilt = math.atan(slope)
            miss = (math.cos(tilt) * np.hypot(forces[:, 0], forces[:, 1])
                    - math.sin(tilt) * (lift + forces[:, 2]))
            worst = max(worst, float(miss.max()))
        return worst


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
        x = prog.scale @ y
        forces = x.reshape(prog.k, 3)
        prog._inequalities(forces, (forces * forces).sum(axis=1), constraints)
        res = prog.matrix @ x - prog.wrench
        return 0.5 * float(res @ res)

    def gradient(self, y: np.ndarray, grad: np.ndarray, jacobian: np.ndarray) -> None:
        prog = self.program
        x = prog.scale @ y
        grad[:] = prog.scale @ (prog.matrix.T @ (prog.matrix @ x - prog.wrench))
        jacobian[:] = prog.fixed[prog.meq:]
        prog._inequality_jacobian(x.reshape(prog.k, 3), jacobian, 0)
