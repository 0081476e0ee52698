"""How far forces are from satisfying the ORIGINAL allocation problem (10)-(13): one set
(``Violations``, what ``AllocationProblem.violations`` returns) or a logged run's samples at
once (``batch_violations``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem_geometry import cross_rows
from .problem_inputs import _bounds


@dataclass(frozen=True)
class Violations:
    """How far a set of forces is from satisfying the ORIGINAL problem; all ``>= 0``.

    - ``equality``: max abs residual of (10) over its six rows (N for force, N m for torque);
    - ``sphere``: max over ropes of the perpendicular miss of (12), in NEWTONS:
      ``max(0, (r / |a_i|) |F_i| - |a_i/|a_i| x F_i|)``. It is zero exactly when (12) holds
      and scales with the force, so a slack rope never counts as a violation;
    - ``upward``: max over ropes of ``max(0, -F_iz)`` (13), N;
    - ``bound``: max over ropes of ``max(0, |F_i| - max_force_i)``, N;
    - ``inactive``: max force magnitude on a rope out of service, N.
    """

    equality: float
    sphere: float
    upward: float
    bound: float
    inactive: float

    @property
    def inequality(self) -> float:
        """Largest violation of (12), (13), the bound and the inactive mask."""
        return max(self.sphere, self.upward, self.bound, self.inactive)

    def within(self, equality_tol: float, inequality_tol: float) -> bool:
        return self.equality <= equality_tol and self.inequality <= inequality_tol

    def as_dict(self) -> dict[str, float]:
        return {
            "equality": self.equality,
            "sphere": self.sphere,
            "upward": self.upward,
            "bound": self.bound,
            "inactive": self.inactive,
        }


def _max0(values: np.ndarray) -> float:
    return float(max(0.0, values.max())) if values.size else 0.0


def batch_violations(tie_points: np.ndarray, rotations: np.ndarray, forces: np.ndarray,
                     wrenches: np.ndarray, sphere_height: float, sphere_radius: float,
                     active: np.ndarray | None = None,
                     max_force: float | np.ndarray | None = None) -> dict[str, np.ndarray]:
    """``AllocationProblem.violations`` for ``k`` samples at once (e.g. a logged run).

    ``tie_points`` ``(n, 3)``, ``rotations`` ``(k, 3, 3)``, ``forces`` ``(k, n, 3)``,
    ``wrenches`` ``(k, 6)``, ``active`` ``(k, n)`` bool. Returns ``{"equality", "sphere",
    "upward", "bound", "inactive"}``, each ``(k,)``, with the meanings of ``Violations``.
    """
    tie = np.asarray(tie_points, dtype=float)
    k, n = forces.shape[0], tie.shape[0]
    mask = np.ones((k, n), dtype=bool) if active is None else np.asarray(active, dtype=bool)
    bounds = _bounds(max_force, n)
    arms = np.einsum("kij,nj->kni", rotations, tie)  # R p_i (k, n, 3)
    axes = arms.copy()
    axes[..., 2] -= sphere_height
    norms = np.linalg.norm(axes, axis=2)
    mags = np.linalg.norm(forces, axis=2)
    residual = np.concatenate([forces.sum(axis=1) - wrenches[:, :3],
                               cross_rows(arms, forces).sum(axis=1) - wrenches[:, 3:]], axis=1)
    perp = np.linalg.norm(cross_rows(axes / norms[..., None], forces), axis=2)
    miss = sphere_radius / norms * mags - perp

    def worst(values: np.ndarray, where: np.ndarray) -> np.ndarray:
        return np.maximum(np.where(where, values, 0.0).max(axis=1, initial=0.0), 0.0)

    return {
        "equality": np.abs(residual).max(axis=1),
        "sphere": worst(miss, mask),
        "upward": worst(-forces[..., 2], mask),
        "bound": worst(mags - bounds, mask),
        "inactive": worst(mags, ~mask),
    }


__all__ = ["Violations", "batch_violations"]
