"""Load references: a pose and its first two derivatives, and the helix of Section 7.

Section 7 flies the load's centre of mass along an upward helix while it turns at the same
rate as it circles:

    P_xi  = (rho sin(Omega t), rho cos(Omega t), V_c t + h_o)
    P_eta = (0, 0, Omega t)

``Helix(t)`` returns that pose with its exact first and second time derivatives. The yaw
``Omega t`` is continuous (never wrapped), so errors taken against it never jump by 2 pi.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics.validation import finite_array, finite_scalar, non_negative
from squadlift.compiled import kernel

_FIELDS = ("position", "velocity", "acceleration", "attitude", "rate", "rate_dot")


@dataclass(frozen=True)
class LoadReference:
    """A load reference at one instant, each field ``(3,)``: world ``position`` (m),
    ``velocity``, ``acceleration``; Euler ``attitude`` eta = (phi, theta, psi) (rad), its
    ``rate`` eta_dot and ``rate_dot`` eta_ddot. The arrays are read-only copies."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    attitude: np.ndarray
    rate: np.ndarray
    rate_dot: np.ndarray

    def __post_init__(self) -> None:
        for name in _FIELDS:
            arr = np.array(finite_array(f"reference.{name}", getattr(self, name), (3,)))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def unchecked(cls, position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray,
                  attitude: np.ndarray, rate: np.ndarray, rate_dot: np.ndarray) -> LoadReference:
        """Build from ``(3,)`` float arrays known to be finite (a generator's own output),
        skipping the validation (it costs more than the helix itself)."""
        ref = object.__new__(cls)
        for name, value in zip(_FIELDS, (position, velocity, acceleration, attitude, rate,
                                         rate_dot), strict=True):
            value.setflags(write=False)
            object.__setattr__(ref, name, value)
        return ref

    @classmethod
    def hold(cls, position: np.ndarray, attitude: np.ndarray | None = None) -> LoadReference:
        """A constant pose: zero velocity, acceleration, rate and rate_dot."""
        zero = np.zeros(3)
        att = zero if attitude is None else attitude
        return cls(position, zero, zero, att, zero, zero)


@dataclass(frozen=True)
class Helix:
    """The Section 7 helix: ``radius`` rho (m), ``angular_rate`` Omega (rad/s, any sign),
    ``climb_rate`` V_c (m/s, any sign), ``start_height`` h_o (m). ``__call__(t)`` gives the
    pose at time ``t`` (s) with exact derivatives; the yaw ``Omega t`` is not wrapped."""

    radius: float
    angular_rate: float
    climb_rate: float
    start_height: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", non_negative("helix.radius", self.radius))
        for name in ("angular_rate", "climb_rate", "start_height"):
            object.__setattr__(self, name, finite_scalar(f"helix.{name}", getattr(self, name)))

    @property
    def period(self) -> float:
        """One turn, ``2 pi / |Omega|`` (s); infinite when Omega = 0."""
        return math.inf if self.angular_rate == 0.0 else 2.0 * math.pi / abs(self.angular_rate)

    def __call__(self, t: float) -> LoadReference:
        t = finite_scalar("helix.t", t)
        out = np.empty((6, 3))
        self.fill(t, out)
        # finite: math on a finite t and finite parameters
        return LoadReference.unchecked(*(row.copy() for row in out))

    def fill(self, t: float, out: np.ndarray) -> None:
        """The pose at time ``t`` (s, finite: not checked) into the rows of ``out`` ``(6, 3)``:
        position, velocity, acceleration, attitude, rate, rate_dot (a closed loop's path,
        one compiled call)."""
        _helix(t, self.radius, self.angular_rate, self.climb_rate, self.start_height, out)


@kernel
def _helix(t, rho, om, climb, height, out):
    """The Section 7 helix at ``t`` into ``out`` ``(6, 3)``: P_xi, P_eta and their first two
    exact derivatives (rows as ``LoadReference``'s fields)."""
    s, c = math.sin(om * t), math.cos(om * t)
    out[0, 0], out[0, 1], out[0, 2] = rho * s, rho * c, climb * t + height
    out[1, 0], out[1, 1], out[1, 2] = rho * om * c, -rho * om * s, climb
    out[2, 0], out[2, 1], out[2, 2] = -rho * om**2 * s, -rho * om**2 * c, 0.0
    out[3, 0], out[3, 1], out[3, 2] = 0.0, 0.0, om * t
    out[4, 0], out[4, 1], out[4, 2] = 0.0, 0.0, om
    out[5, 0], out[5, 1], out[5, 2] = 0.0, 0.0, 0.0
