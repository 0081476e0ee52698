"""The coupled system's state and input: ``SystemState`` (the load and each quad-rotor's
``[xi, eta, xi_dot, eta_dot]``, vector layout ``(12 (n + 1),)``) and ``PlantInput`` (rotor
speeds squared, transmitted forces and the failure masks held over a step); validated on
construction. ``dynamics.system.CoupledSystem`` integrates them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .validation import boolean_mask, finite_array

_BODY_FIELDS = ("position", "attitude", "velocity", "rates")


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class SystemState:
    """State of the load and ``n`` quad-rotors (world frame, SI units).

    Load: ``load_position``, ``load_attitude`` (Euler angles eta), ``load_velocity``,
    ``load_rates`` (eta_dot), each ``(3,)``. Quad-rotors: ``quad_position``,
    ``quad_attitude``, ``quad_velocity``, ``quad_rates``, each ``(n, 3)``.
    """

    load_position: np.ndarray
    load_attitude: np.ndarray
    load_velocity: np.ndarray
    load_rates: np.ndarray
    quad_position: np.ndarray
    quad_attitude: np.ndarray
    quad_velocity: np.ndarray
    quad_rates: np.ndarray

    def __post_init__(self) -> None:
        for name in _BODY_FIELDS:
            attr = f"load_{name}"
            object.__setattr__(self, attr, _frozen(finite_array(attr, getattr(self, attr), (3,))))
        first = finite_array("quad_position", self.quad_position, (None, 3))
        if first.shape[0] < 1:
            raise ModelError("quad_position", self.quad_position, "needs at least one quad-rotor")
        for name in _BODY_FIELDS:
            attr = f"quad_{name}"
            value = finite_array(attr, getattr(self, attr), (first.shape[0], 3))
            object.__setattr__(self, attr, _frozen(value))

    @property
    def n(self) -> int:
        """Number of quad-rotors."""
        return int(self.quad_position.shape[0])

    def to_vector(self) -> np.ndarray:
        """``(12 (n + 1),)``: load ``[xi, eta, xi_dot, eta_dot]``, then each quad-rotor's."""
        bodies = np.empty((self.n + 1, 4, 3))
        for k, name in enumerate(_BODY_FIELDS):
            bodies[0, k] = getattr(self, f"load_{name}")
            bodies[1:, k] = getattr(self, f"quad_{name}")
        return bodies.reshape(-1)

    @classmethod
    def from_vector(cls, x: np.ndarray, n: int) -> SystemState:
        """Inverse of ``to_vector`` for ``n`` quad-rotors; ``x`` ``(12 (n + 1),)``."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ModelError("n", n, "must be an integer >= 1")
        bodies = finite_array("x", x, (12 * (n + 1),)).reshape(n + 1, 4, 3)
        return cls(*(bodies[0, k] for k in range(4)), *(bodies[1:, k] for k in range(4)))


@dataclass(frozen=True, eq=False)
class PlantInput:
    """What the plant receives during one sample (held constant: zero-order hold).

    - ``rotor_speeds_sq`` ``(n, 4)``: squared rotor speeds (rad^2/s^2); the plant clips them
      again into ``[0, w_max^2]``.
    - ``rope_forces`` ``(n, 3)`` or ``None``: the forces IDEAL ropes transmit to the load (the
      allocated ones); ignored by elastic ropes. ``None`` is accepted for elastic ropes only.
    - ``rope_intact`` ``(n,)`` bool (default all True): a cut rope transmits nothing.
    - ``motor_ok`` ``(n,)`` bool (default all True): a quad-rotor with a failed motor set
      produces no thrust and no torque.
    """

    rotor_speeds_sq: np.ndarray
    rope_forces: np.ndarray | None = None
    rope_intact: np.ndarray | None = None
    motor_ok: np.ndarray | None = None

    def __post_init__(self) -> None:
        speeds = finite_array("u.rotor_speeds_sq", self.rotor_speeds_sq, (None, 4))
        n = speeds.shape[0]
        if n < 1:
            raise ModelError("u.rotor_speeds_sq", self.rotor_speeds_sq,
                             "needs at least one quad-rotor")
        object.__setattr__(self, "rotor_speeds_sq", _frozen(speeds))
        if self.rope_forces is not None:
            forces = finite_array("u.rope_forces", self.rope_forces, (n, 3))
            object.__setattr__(self, "rope_forces", _frozen(forces))
        for attr in ("rope_intact", "motor_ok"):
            value = getattr(self, attr)
            mask = (np.ones(n, dtype=bool) if value is None
                    else boolean_mask(f"u.{attr}", value, n))
            mask = np.array(mask, dtype=bool)
            mask.setflags(write=False)
            object.__setattr__(self, attr, mask)

    @property
    def n(self) -> int:
        """Number of quad-rotors."""
        return int(self.rotor_speeds_sq.shape[0])


__all__ = ["PlantInput", "SystemState"]
