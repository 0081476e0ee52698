"""Rope models between the load's tie points and the quad-rotors (NOTES section 6).

Sign convention everywhere: a rope force is the force the rope applies to the LOAD at its
tie point; the quad-rotor at the other end feels the opposite (NOTES section 4).

- ``IdealRope``: the paper's simplification (its conclusion). The load receives exactly the
  allocated force ``F_i`` and quad-rotor ``i`` feels ``-F_i``, whatever the geometry; the
  rope length ``l_i`` of (16) is only the reference that places the quad-rotor.
- ``ElasticRope``: a tension-only spring-damper from the tie point to the quad-rotor, a
  physical check the paper lacks. With ``d = quad - tie``, ``L = |d|``, ``e = d / L``,
  ``s = L - rest_length`` and ``s_dot = e . (v_quad - v_tie)``:

      T = max(0, k s + c s_dot)  when s > 0,   T = 0  when s <= 0 (slack)
      force on the load = T e

  The damper never makes the rope push: a taut rope that shortens fast goes to zero
  tension, not to compression.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .validation import boolean_mask, finite_array

__all__ = ["ElasticRope", "IdealRope", "Rope"]

TINY_LENGTH = 1e-12
"""m; a tie point and its quad-rotor closer than this have no rope direction (force 0)."""


def _parameter(field: str, value: object, minimum_exclusive: bool) -> np.ndarray:
    """A scalar or ``(n,)`` rope parameter as a read-only float array (0-d or 1-d)."""
    if isinstance(value, bool):
        raise ModelError(field, value, "must be a number, not a bool")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(field, value, "is not numeric") from exc
    if arr.ndim > 1 or (arr.ndim == 1 and arr.size == 0):
        raise ModelError(field, value, f"has shape {arr.shape}, expected a scalar or (n,)")
    if not np.all(np.isfinite(arr)):
        raise ModelError(field, value, "contains NaN or infinity")
    if minimum_exclusive and np.any(arr <= 0.0):
        raise ModelError(field, value, "must be > 0")
    if not minimum_exclusive and np.any(arr < 0.0):
        raise ModelError(field, value, "must be >= 0")
    arr.setflags(write=False)
    return arr


def _check_count(field: str, value: np.ndarray, n: int) -> None:
    if value.ndim == 1 and value.shape[0] != n:
        raise ModelError(field, value, f"has {value.shape[0]} entries for {n} ropes")


def _tensions_in(field: str, tension: object) -> np.ndarray:
    arr = np.asarray(tension, dtype=float) if not isinstance(tension, str) else tension
    arr = finite_array(field, arr, (None,))
    if np.any(arr < 0.0):
        raise ModelError(field, tension, "a rope tension must be >= 0")
    return arr


@dataclass(frozen=True, eq=False)
class IdealRope:
    """The paper's rope: transmits the allocated force exactly (NOTES section 6).

    ``length`` (m, scalar or ``(n,)``) is ``l_i`` of (16), the distance at which the command
    generator places each quad-rotor along its force; the default is Section 7's 20 m. It
    does not enter the dynamics.
    """

    length: float | np.ndarray = 20.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", _parameter("rope.length", self.length, True))

    @property
    def n(self) -> int | None:
        """Number of ropes the parameters fix (``None`` when every parameter is a scalar)."""
        return None if self.length.ndim == 0 else int(self.length.shape[0])

    def check_count(self, n: int) -> None:
        """Raise ``ModelError`` when a per-rope parameter does not have ``n`` entries."""
        _check_count("rope.length", self.length, n)

    def length_for_tension(self, tension: np.ndarray) -> np.ndarray:
        """Reference length ``l_i`` ``(n,)`` whatever the tension ``(n,)`` (an ideal rope does
        not stretch); same interface as ``ElasticRope.length_for_tension``."""
        tension = _tensions_in("tension", tension)
        self.check_count(tension.shape[0])
        return np.broadcast_to(self.length, tension.shape).copy()

    def force_on_load(self, allocated: np.ndarray, intact: np.ndarray | None = None) -> np.ndarray:
        """The allocated forces ``(n, 3)``, zero where ``intact`` ``(n,)`` is False."""
        allocated = finite_array("rope_forces", allocated, (None, 3))
        if intact is None:
            return allocated.copy()
        mask = boolean_mask("rope_intact", intact, allocated.shape[0])
        return allocated * mask[:, None]


@dataclass(frozen=True, eq=False)
class ElasticRope:
    """Tension-only spring-damper rope (NOTES section 6); parameters scalar or ``(n,)``.

    ``rest_length`` (m, > 0), ``stiffness`` ``k`` (N/m, > 0), ``damping`` ``c`` (N s/m, >= 0).
    """

    rest_length: float | np.ndarray
    stiffness: float | np.ndarray
    damping: float | np.ndarray = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "rest_length",
                           _parameter("rope.rest_length", self.rest_length, True))
        object.__setattr__(self, "stiffness", _parameter("rope.stiffness", self.stiffness, True))
        object.__setattr__(self, "damping", _parameter("rope.damping", self.damping, False))
        sizes = {p.shape[0] for p in (self.rest_length, self.stiffness, self.damping)
                 if p.ndim == 1}
        if len(sizes) > 1:
            raise ModelError("rope", (self.rest_length.shape, self.stiffness.shape,
                                      self.damping.shape),
                             "per-rope parameters must all have the same length")

    @property
    def n(self) -> int | None:
        """Number of ropes the parameters fix (``None`` when every parameter is a scalar)."""
        for p in (self.rest_length, self.stiffness, self.damping):
            if p.ndim == 1:
                return int(p.shape[0])
        return None

    def check_count(self, n: int) -> None:
        """Raise ``ModelError`` when a per-rope parameter does not have ``n`` entries."""
        _check_count("rope.rest_length", self.rest_length, n)
        _check_count("rope.stiffness", self.stiffness, n)
        _check_count("rope.damping", self.damping, n)

    # -- public, validated ---------------------------------------------------------------
    def tension(self, tie_position: np.ndarray, tie_velocity: np.ndarray,
                quad_position: np.ndarray, quad_velocity: np.ndarray) -> np.ndarray:
        """Tension ``(n,)`` (N, >= 0) of each rope; every argument is ``(n, 3)``, world frame."""
        args = self._check(tie_position, tie_velocity, quad_position, quad_velocity)
        return self._tension_and_direction(*args)[0]

    def force_on_load(self, tie_position: np.ndarray, tie_velocity: np.ndarray,
                      quad_position: np.ndarray, quad_velocity: np.ndarray) -> np.ndarray:
        """Force ``(n, 3)`` each rope applies to the LOAD (``T e``, from the tie point toward the
        quad-rotor); the quad-rotor feels the opposite. Arguments ``(n, 3)``, world frame."""
        args = self._check(tie_position, tie_velocity, quad_position, quad_velocity)
        tension, direction = self._tension_and_direction(*args)
        return tension[:, None] * direction

    def length_for_tension(self, tension: np.ndarray) -> np.ndarray:
        """``rest_length + tension / stiffness`` ``(n,)``: the tie-point-to-quad distance at
        which a rope at rest pulls with ``tension`` ``(n,)`` (N, >= 0)."""
        tension = _tensions_in("tension", tension)
        self.check_count(tension.shape[0])
        return self.rest_length + tension / self.stiffness

    def potential_energy(self, tie_position: np.ndarray, quad_position: np.ndarray) -> np.ndarray:
        """Elastic energy ``(n,)`` (J): ``k s^2 / 2`` where stretched (``s > 0``), else 0."""
        tie = finite_array("tie_position", tie_position, (None, 3))
        quad = finite_array("quad_position", quad_position, (tie.shape[0], 3))
        self.check_count(tie.shape[0])
        stretch = np.maximum(np.linalg.norm(quad - tie, axis=1) - self.rest_length, 0.0)
        return 0.5 * self.stiffness * stretch**2

    # -- internals -----------------------------------------------------------------------
    def _check(self, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
        names = ("tie_position", "tie_velocity", "quad_position", "quad_velocity")
        first = finite_array(names[0], arrays[0], (None, 3))
        n = first.shape[0]
        out = (first,) + tuple(
            finite_array(name, arr, (n, 3)) for name, arr in zip(names[1:], arrays[1:],
                                                                  strict=True)
        )
        self.check_count(n)
        return out

    def _tension_and_direction(self, tie_position: np.ndarray, tie_velocity: np.ndarray,
                               quad_position: np.ndarray, quad_velocity: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
        """Unchecked ``(tension (n,), unit direction tie -> quad (n, 3))``."""
        d = quad_position - tie_position
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        direction = d / np.maximum(length, TINY_LENGTH)[:, None]
        rate = np.einsum("ij,ij->i", direction, quad_velocity - tie_velocity)
        stretch = length - self.rest_length
        tension = np.maximum(self.stiffness * stretch + self.damping * rate, 0.0)
        return np.where(stretch > 0.0, tension, 0.0), direction


Rope = IdealRope | ElasticRope
"""Either rope model."""
