"""The settings and the one-sample data of the ``qp`` allocator, which every QP backend reads.

``QPSettings`` (the validated options), ``QPData`` (one sample's QP, rope by rope),
``QPBackend`` (what the allocator asks of a backend) and ``DenseQP`` (the dense buffers of
DAQP and qpsolvers). ``allocation.qp`` holds the allocator and builds ``QPData``; the backend
modules (``qp_osqp``, ``qp_daqp``, ``qp_qpsolvers``) import from here, not from ``qp``, so no
module imports one that imports it back.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .base import Outcome
from .errors import AllocationError
from .qp_kernels import dense_fill

DIRECT_BACKENDS = ("osqp", "daqp")
"""Backends that call the solver's own API (no qpsolvers)."""
QPSOLVERS_PREFIX = "qpsolvers."
CAPS = ("plane", "tent")
MAX_FACES = 256
"""The most faces of a rope's polyhedral cone: 256 already approximates the circular cone to
within 1e-4 of its angle; more only slows every sample."""
DEFAULTS: dict[str, Any] = {
    "backend": "osqp", "faces": 8, "weights": None, "cap": "plane", "eps_abs": 1e-6,
    "eps_rel": 1e-6, "max_iterations": 4000, "polish": True,
}
"""Default settings; ``QPAllocator.options`` lists the ones that differ, besides the
``backend`` and ``faces`` that always define the variant."""


@dataclass(frozen=True)
class QPSettings:
    """The options of ``QPAllocator``, validated on construction (``AllocationError``).

    - ``backend``: ``"osqp"``, ``"daqp"``, a name in ``qpsolvers.available_solvers`` or
      ``"qpsolvers.<name>"``;
    - ``faces``: faces of each rope's polyhedral cone, int ``>= 3``;
    - ``weights``: ``None`` (all ones) or ``(n,)`` positive weights of ``sum w_i |F_i|^2``;
      a string of ``/``-separated numbers (``"1/2/1/1"``) is accepted so a label can carry it;
    - ``cap``: ``"plane"`` or ``"tent"`` (module docstring);
    - ``eps_abs``, ``eps_rel``: absolute (N, N m) and relative tolerances, ``> 0``;
    - ``max_iterations``: iteration limit, int ``>= 1``;
    - ``polish``: OSQP's solution polishing (tightens the equality); bool.
    """

    backend: str = DEFAULTS["backend"]
    faces: int = DEFAULTS["faces"]
    weights: tuple[float, ...] | None = DEFAULTS["weights"]
    cap: str = DEFAULTS["cap"]
    eps_abs: float = DEFAULTS["eps_abs"]
    eps_rel: float = DEFAULTS["eps_rel"]
    max_iterations: int = DEFAULTS["max_iterations"]
    polish: bool = DEFAULTS["polish"]

    def __post_init__(self) -> None:
        object.__setattr__(self, "backend", _backend(self.backend))
        faces = _integer("faces", self.faces, 3)
        if faces > MAX_FACES:
            raise AllocationError("faces", faces, f"must be <= {MAX_FACES}: each rope gets "
                                  f"{faces} inequality rows per sample (a dense QP of "
                                  f"{6 + 4 * faces} x 12 for 4 ropes)")
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "weights", _weights(self.weights))
        if self.cap not in CAPS:
            raise AllocationError("cap", self.cap, f"must be one of {', '.join(CAPS)}")
        for name in ("eps_abs", "eps_rel"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    np.isfinite(value) and value > 0):
                raise AllocationError(name, value, "must be a finite number > 0")
            object.__setattr__(self, name, float(value))
        object.__setattr__(self, "max_iterations",
                           _integer("max_iterations", self.max_iterations, 1))
        if not isinstance(self.polish, bool | np.bool_):
            raise AllocationError("polish", self.polish, "must be a bool")
        object.__setattr__(self, "polish", bool(self.polish))

    @property
    def solver(self) -> str:
        """The solver's own name (``"qpsolvers.daqp"`` -> ``"daqp"``)."""
        return self.backend.removeprefix(QPSOLVERS_PREFIX)


@dataclass(frozen=True, slots=True)
class QPData:
    """One sample's QP, rope by rope; every backend assembles its matrices from it.

    ``n`` ropes, ``F`` faces, ``c`` cap rows per rope (0 when the problem is unbounded, 1 for
    ``"plane"``, ``F`` for ``"tent"``).

    - ``arms`` ``(n, 3)``: ``R p_i``, the lever arms of (10);
    - ``wrench`` ``(6,)``: ``(f, tau)`` of (10);
    - ``blocks`` ``(n, 3, F + c)``: column ``k`` of ``blocks[i]`` is the normal of rope i's
      row k: the ``F`` inward face normals ``N_ik`` (``N_ik . F_i >= 0``), then the ``c`` cap
      normals ``C_ij`` (``C_ij . F_i <= cap_bounds[i, j]``). This is the order of OSQP's
      CSC columns; ``faces`` and ``caps`` are the ``(n, F, 3)`` and ``(n, c, 3)`` views;
    - ``cap_bounds`` ``(n, c)``: ``inf`` where a rope is unbounded;
    - ``mask`` ``(n,)`` bool: ropes in service (the others must be exactly zero);
    - ``weights`` ``(n,)``: the cost ``sum_i w_i |F_i|^2``.
    """

    arms: np.ndarray
    wrench: np.ndarray
    blocks: np.ndarray
    n_faces: int
    cap_bounds: np.ndarray
    mask: np.ndarray
    weights: np.ndarray

    @property
    def n(self) -> int:
        return self.arms.shape[0]

    @property
    def n_caps(self) -> int:
        return self.cap_bounds.shape[1]

    @property
    def faces(self) -> np.ndarray:
        """``(n, F, 3)`` inward unit face normals."""
        return self.blocks[:, :, :self.n_faces].transpose(0, 2, 1)

    @property
    def caps(self) -> np.ndarray:
        """``(n, c, 3)`` cap normals."""
        return self.blocks[:, :, self.n_faces:].transpose(0, 2, 1)

    def cost(self, forces: np.ndarray) -> float:
        """``sum_i w_i |F_i|^2`` of ``forces`` ``(n, 3)``."""
        return float(self.weights @ np.einsum("ij,ij->i", forces, forces))


class QPBackend(Protocol):
    """What ``QPAllocator`` asks of a backend module's solver object."""

    setups: int
    """How many solver workspaces (or, for qpsolvers, solver instances) were created."""

    def solve(self, data: QPData, warm: np.ndarray | None) -> Outcome:
        """Solve ``data``; ``warm`` ``(n, 3)`` is the previous solution or ``None``."""

    def reset(self) -> None:
        """Drop any workspace."""


class DenseQP:
    """Dense buffers of one QP shape, refilled in place each sample (DAQP, qpsolvers).

    ``min 1/2 x'Hx`` subject to ``lower <= A x <= upper`` with ``x = forces.ravel()``
    ``(3n,)``, ``H = diag(2 w_i)`` ``(3n, 3n)`` and ``A`` ``(6 + n (F + c), 3n)``: rows 0-5 the
    equality (10) (``lower = upper = (f, tau)``), then for each rope its ``F`` faces
    (``0 <= N_ik . F_i``, ``upper = infinity``) and its ``c`` caps (``C_ij . F_i <= b_ij``,
    ``lower = -infinity``). A rope out of service has its columns zeroed, so its rows are
    zero and ``H`` drives its force to 0. ``infinity`` is the solver's (DAQP: ``1e30``).
    """

    def __init__(self, data: QPData, infinity: float = np.inf):
        n, faces, caps = data.n, data.n_faces, data.n_caps
        self.shape = (n, faces, caps)
        self.weights = data.weights
        self.infinity = infinity
        rows_per_rope = faces + caps
        m = 6 + n * rows_per_rope
        self.a = np.zeros((m, 3 * n))
        self.lower = np.zeros(m)
        self.upper = np.full(m, infinity)
        self.lower[6:].reshape(n, rows_per_rope)[:, faces:] = -infinity
        self.h = np.diag(np.repeat(2.0 * data.weights, 3))
        self.rows = np.arange(6, m).reshape(n, rows_per_rope)
        """Row indices of each rope's faces then caps ``(n, F + c)``."""

    def fill(self, data: QPData) -> bool:
        """Write ``data``'s numbers into ``a``, ``lower``, ``upper``; whether all ropes serve
        (compiled: ``allocation.qp_kernels.dense_fill``)."""
        return dense_fill(data.arms, data.blocks, data.mask, data.wrench, data.cap_bounds,
                          data.n_faces, self.infinity, self.a, self.lower, self.upper)


# -- option validation ---------------------------------------------------------------------
def _backend(value: object) -> str:
    if not isinstance(value, str):
        raise AllocationError("backend", value, "must be a string")
    if value in DIRECT_BACKENDS:
        return value
    import qpsolvers  # imported only for the qpsolvers backends

    name = value.removeprefix(QPSOLVERS_PREFIX)
    if name not in qpsolvers.available_solvers:
        raise AllocationError("backend", value, "is not available; choose osqp, daqp or one "
                              f"of qpsolvers' {', '.join(sorted(qpsolvers.available_solvers))}")
    return value


def _integer(name: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise AllocationError(name, value, f"must be an integer >= {minimum}")
    return int(value)


def _weights(value: object) -> tuple[float, ...] | None:
    if value is None:
        return None
    if isinstance(value, str):
        try:
            parsed = [float(part) for part in value.split("/")]
        except ValueError as exc:
            raise AllocationError("weights", value, "is not a '/'-separated list of numbers"
                                  ) from exc
        arr = np.array(parsed)
    else:
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise AllocationError("weights", value, "is not numeric") from exc
    if arr.ndim != 1 or arr.size == 0:
        raise AllocationError("weights", value, "must be a non-empty 1-D sequence (n,)")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise AllocationError("weights", value, "must be finite and > 0")
    return tuple(float(w) for w in arr)
