"""The command generator C of Figure 2: quad-rotor references from the rope forces (16),
smoothed by a second-order command filter that also gives their first two derivatives.

(16): the i-th quad-rotor should sit at the end of its rope, stretched along its force,

    xi_r^i = R(eta) p_i + xi + l_i F_i / |F_i|                                   (16)

with ``R`` body-to-world (NOTES 1) and ``F_i`` the force the rope applies to the LOAD. A slack
rope (``|F_i|`` below ``slack_force``) has no direction; its previous direction is kept (or
the vertical when there is none).

The command filter ``x'' = w^2 (u - x) - 2 zeta w x'`` is discretised exactly (zero-order
hold on ``u``, one matrix exponential in ``__init__``), so its value and rate are the
continuous filter's at each sample instant, whatever ``w dt``; its acceleration is the
continuous filter's MEAN acceleration over the coming sample (see ``CommandFilter``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from dynamics.errors import ModelError
from dynamics.rotations import E3, cross_rows, world_rate_map
from dynamics.validation import finite_array, non_negative, positive
from squadlift.compiled import kernel

from .transition import blend, swung, transition_durations

DEFAULT_SLACK_FORCE = 1e-3
"""N. Below this a rope's direction is meaningless: working tensions are ~10 N, solver noise
~1e-8 N, so a milli-newton separates "slack" from "pulling" with room on both sides."""


@dataclass(frozen=True, slots=True)
class FilteredCommand:
    """A filtered command and its derivatives, each of the filter's ``shape`` (e.g. ``(n, 3)``)."""

    value: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray


@dataclass(frozen=True)
class FilterSpec:
    """Natural ``frequency`` w (rad/s) and ``damping`` zeta of a second-order command filter."""

    frequency: float
    damping: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "frequency", positive("filter.frequency", self.frequency))
        object.__setattr__(self, "damping", positive("filter.damping", self.damping))

    @property
    def lag(self) -> float:
        """Steady lag behind a ramp, ``2 zeta / w`` (s), of the continuous filter."""
        return 2.0 * self.damping / self.frequency


class CommandFilter:
    """``x'' = w^2 (u - x) - 2 zeta w x'`` on every element of an array of ``shape``.

    Exact discretisation with a zero-order hold on the command: ``[x, x']_{k+1} =
    A_d [x, x']_k + B_d u_k``, ``A_d``, ``B_d`` from one matrix exponential.

    ``update(u_k)`` returns the filter at the sample instant ``t_k`` -- value ``x_k`` and
    rate ``x'_k``, which do not depend on ``u_k`` (the continuous filter is strictly proper)
    -- with the acceleration ``(x'_{k+1} - x'_k) / dt``, the MEAN acceleration over the hold
    interval ``[t_k, t_k + dt)`` under ``u_k``; then it advances the state to ``t_{k+1}``.

    Why the mean and not the instantaneous ``x''(t_k+) = w^2 (u_k - x_k) - 2 zeta w x'_k``:
    a sampled ramp command is a staircase, and right after each step the instantaneous value
    is biased by about ``slope w^2 dt / 2`` (2.8 for a unit slope at w = 20 rad/s, dt = 0.02
    s), a bias a feed-forward would pass to the plant every sample. The mean is zero on a
    ramp, is exact for the discretised filter (``x'_{k+1} = x'_k + dt a_k``), and is the
    constant acceleration that takes a zero-order-hold double integrator from ``x'_k`` to
    ``x'_{k+1}``. It agrees with ``x''(t_k+)`` to O(w^2 dt) for smooth commands.
    """

    def __init__(self, frequency: float, damping: float, dt: float,
                 shape: tuple[int, ...] | int = ()):
        self.spec = FilterSpec(frequency, damping)
        self.dt = positive("filter.dt", dt)
        self.shape = (shape,) if isinstance(shape, int) else tuple(int(s) for s in shape)
        if any(s < 0 for s in self.shape):
            raise ModelError("filter.shape", shape, "must hold non-negative sizes")
        w, z = self.spec.frequency, self.spec.damping
        aug = np.zeros((3, 3))
        aug[0, 1] = 1.0
        aug[1, 0], aug[1, 1], aug[1, 2] = -w * w, -2.0 * z * w, w * w
        phi = expm(aug * self.dt)
        self.transition = phi[:2, :2].copy()  # A_d (2, 2)
        self.input_gain = phi[:2, 2].copy()  # B_d (2,)
        self.transition.setflags(write=False)
        self.input_gain.setflags(write=False)
        (self._a00, self._a01), (self._a10, self._a11) = self.transition.tolist()
        self._b0, self._b1 = self.input_gain.tolist()
        self._inv_dt = 1.0 / self.dt
        self._value = np.zeros(self.shape)
        self._rate = np.zeros(self.shape)

    @property
    def value(self) -> np.ndarray:
        """Current filter value ``x_k`` (a copy), ``shape``."""
        return self._value.copy()

    @property
    def rate(self) -> np.ndarray:
        """Current filter rate ``x'_k`` (a copy), ``shape``."""
        return self._rate.copy()

    def reset(self, value: np.ndarray | float, rate: np.ndarray | float | None = None) -> None:
        """Set the state: ``value`` and ``rate`` broadcast to ``shape`` (rate 0 by default)."""
        self._value = self._state("filter.value", value)
        self._rate = np.zeros(self.shape) if rate is None else self._state("filter.rate", rate)

    def update(self, command: np.ndarray | float) -> FilteredCommand:
        """Filter outputs at this sample for the held ``command`` (``shape``); advance one dt."""
        u = np.asarray(command, dtype=float)
        if u.shape != self.shape:
            u = self._state("filter.command", command)
        x, xd = self._value, self._rate
        value, rate, acceleration = np.empty(self.shape), np.empty(self.shape), \
            np.empty(self.shape)
        if not _filter_step(x.reshape(-1), xd.reshape(-1), np.ascontiguousarray(u).reshape(-1),
                            self._a00, self._a01, self._a10, self._a11, self._b0, self._b1,
                            self._inv_dt, value.reshape(-1), rate.reshape(-1),
                            acceleration.reshape(-1)):
            raise ModelError("filter.command", command, "contains NaN or infinity")
        self._value = value
        self._rate = rate
        return FilteredCommand(x, xd, acceleration)

    def _state(self, field: str, value: object) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        try:
            arr = np.array(np.broadcast_to(arr, self.shape))
        except ValueError as exc:
            raise ModelError(field, value, f"does not broadcast to {self.shape}") from exc
        if not np.isfinite(arr).all():
            raise ModelError(field, value, "contains NaN or infinity")
        return arr


@kernel
def _filter_step(x, xd, u, a00, a01, a10, a11, b0, b1, inv_dt, value, rate, acceleration):
    """One exact step of the command filter, element by element: ``[x, x']_{k+1} = A_d [x,
    x']_k + B_d u_k`` into ``value``, ``rate``; the mean acceleration ``(x'_{k+1} - x'_k) /
    dt`` into ``acceleration``. Returns False when the new rate is not finite."""
    ok = True
    for j in range(x.shape[0]):
        r = a10 * x[j] + a11 * xd[j] + b1 * u[j]
        ok = ok and math.isfinite(r)
        value[j] = a00 * x[j] + a01 * xd[j] + b0 * u[j]
        rate[j] = r
        acceleration[j] = (r - xd[j]) * inv_dt
    return ok


def rope_directions(forces: np.ndarray, fallback_directions: np.ndarray | None = None,
                    slack_force: float = DEFAULT_SLACK_FORCE) -> np.ndarray:
    """Unit rope directions ``F_i / |F_i|`` ``(n, 3)`` from forces ``(n, 3)``.

    Where ``|F_i| < slack_force`` the rope is slack: use ``fallback_directions[i]`` (``(n, 3)``,
    normalised here; e.g. the previous sample's directions) or, without one, the vertical e3.
    """
    forces = finite_array("forces", forces, (None, 3))
    slack_force = non_negative("slack_force", slack_force)
    n = forces.shape[0]
    if fallback_directions is None:
        fallback = np.broadcast_to(E3, (n, 3))
    else:
        fallback = finite_array("fallback_directions", fallback_directions, (n, 3))
        norms = np.linalg.norm(fallback, axis=1)
        if np.any(norms < 1e-12):
            raise ModelError("fallback_directions", fallback_directions, "has a zero row")
        fallback = fallback / norms[:, None]
    magnitude = np.linalg.norm(forces, axis=1)
    taut = magnitude >= max(slack_force, 1e-300)
    safe = np.where(taut, magnitude, 1.0)
    return np.where(taut[:, None], forces / safe[:, None], fallback)


def quad_references(load_position: np.ndarray, load_rotation: np.ndarray,
                    tie_points: np.ndarray, forces: np.ndarray, lengths: np.ndarray,
                    fallback_directions: np.ndarray | None = None,
                    slack_force: float = DEFAULT_SLACK_FORCE) -> np.ndarray:
    """(16): quad-rotor reference positions ``(n, 3)``.

    ``xi_r^i = R p_i + xi + l_i d_i`` with ``load_position`` xi ``(3,)``, body-to-world
    ``load_rotation`` R ``(3, 3)``, body-frame ``tie_points`` p_i ``(n, 3)``, rope ``forces``
    F_i on the load ``(n, 3)``, rope ``lengths`` l_i ``(n,)`` (> 0) and ``d_i`` the rope
    direction of ``rope_directions`` (slack ropes fall back as described there).
    """
    xi = finite_array("load_position", load_position, (3,))
    rot = finite_array("load_rotation", load_rotation, (3, 3))
    tie = finite_array("tie_points", tie_points, (None, 3))
    n = tie.shape[0]
    forces = finite_array("forces", forces, (n, 3))
    lengths = finite_array("lengths", lengths, (n,))
    if np.any(lengths <= 0.0):
        raise ModelError("lengths", lengths, "must be > 0")
    directions = rope_directions(forces, fallback_directions, slack_force)
    return tie @ rot.T + xi + lengths[:, None] * directions


class CommandGenerator:
    """C of Figure 2: (16) then a ``CommandFilter`` of shape ``(n, 3)``, remembering each
    rope's last direction for slack samples.

    ``tie_points`` ``(n, 3)`` body frame, ``lengths`` ``(n,)`` or a scalar, ``spec`` the
    filter, ``dt`` the sample time. ``update`` returns the filtered references (value, rate,
    acceleration ``(n, 3)``) that ``QuadController.update`` takes.
    """

    def __init__(self, tie_points: np.ndarray, lengths: np.ndarray | float, spec: FilterSpec,
                 dt: float, slack_force: float = DEFAULT_SLACK_FORCE):
        self.tie_points = finite_array("tie_points", tie_points, (None, 3)).copy()
        n = self.tie_points.shape[0]
        self.lengths = np.array(np.broadcast_to(np.asarray(lengths, dtype=float), (n,)))
        finite_array("lengths", self.lengths, (n,))
        if np.any(self.lengths <= 0.0):
            raise ModelError("lengths", lengths, "must be > 0")
        self.slack_force = non_negative("slack_force", slack_force)
        self.filter = CommandFilter(spec.frequency, spec.damping, dt, (n, 3))
        self._directions = np.tile(E3, (n, 1))
        self.dt = float(dt)
        self._pending: tuple[np.ndarray, float] | None = None
        self._swing: tuple[tuple[np.ndarray, float], float] | None = None
        """After a failure transition with a swing speed: its settings and the most an anchor
        may move in one sample (m) before a new transition starts."""
        self._raw: np.ndarray | None = None  # the last sample's raw anchors
        self._start = np.zeros((n, 3))
        self._durations = np.ones(n)
        self._elapsed = np.inf
        self._last = np.zeros((n, 3))

    @property
    def directions(self) -> np.ndarray:
        """Rope directions used at the last sample ``(n, 3)`` (a copy)."""
        return self._directions.copy()

    def references(self, load_position: np.ndarray, load_rotation: np.ndarray,
                   forces: np.ndarray) -> np.ndarray:
        """Raw (16) references ``(n, 3)`` without filtering; updates the kept directions."""
        self._directions = rope_directions(forces, self._directions, self.slack_force)
        rot = finite_array("load_rotation", load_rotation, (3, 3))
        xi = finite_array("load_position", load_position, (3,))
        return self.tie_points @ rot.T + xi + self.lengths[:, None] * self._directions

    def reset(self, load_position: np.ndarray, load_rotation: np.ndarray,
              forces: np.ndarray | None = None) -> None:
        """Start the filter at rest on the (16) references of this pose (vertical ropes, or
        along ``forces`` when given)."""
        self._directions = np.tile(E3, (self.tie_points.shape[0], 1))
        if forces is None:
            forces = np.zeros_like(self.tie_points)
        self.filter.reset(self.references(load_position, load_rotation, forces))

    def update(self, load_position: np.ndarray, load_rotation: np.ndarray,
               forces: np.ndarray) -> FilteredCommand:
        """Filtered references and their derivatives at this sample, each ``(n, 3)``."""
        return self.fly(self.references(load_position, load_rotation, forces))

    def begin_transition(self, budget: np.ndarray, min_duration: float,
                         swing_speed: float | None = None,
                         anchor_speed: float | None = None) -> None:
        """From the next ``fly`` on, move each reference from where it is to its new (16)
        point on a minimum-jerk path (``control.transition``) within ``budget`` ``(n,)``
        (m/s^2, > 0), lasting at least ``min_duration`` (s). With ``swing_speed`` (m/s,
        > 0) every later raw point that moves faster than it in one sample (a slack rope
        taut again in another direction) starts a new transition with the same budget.
        ``anchor_speed`` is accepted for the loop's one call and not applied: this
        world-frame generator's points carry the load's own motion, so it has no rope
        direction to cap (``LoadFrameCommandGenerator``, the default, caps it)."""
        budget = np.asarray(budget, dtype=float)
        n = self.tie_points.shape[0]
        if budget.shape != (n,) or not np.all(budget > 0):
            raise ModelError("transition.budget", budget, f"must be {n} values > 0")
        self._pending = (budget.copy(), non_negative("transition.min_duration", min_duration))
        self._swing = None if swing_speed is None else (
            self._pending, positive("transition.swing_speed", swing_speed) * self.dt)

    @property
    def transition_active(self) -> bool:
        """Whether the last ``fly`` flew a transition."""
        return bool(self._elapsed <= self._durations.max())

    def fly(self, points: np.ndarray) -> FilteredCommand:
        """The filter's outputs for raw (16) ``points`` ``(n, 3)``, through a failure
        transition when one is under way; advances one sample."""
        if self._pending is None and self._swing is not None and swung(points, self._raw,
                                                                       self._swing[1]):
            self._pending = self._swing[0]  # a rope taut again in another direction
        self._raw = points
        if self._pending is not None:
            budget, shortest = self._pending
            self._pending = None
            self._start = self._last.copy()
            gap = points - self._start
            self._durations = transition_durations(np.sqrt(np.einsum("ij,ij->i", gap, gap)),
                                                   budget, max(shortest, self.dt))
            self._elapsed = 0.0
            self.filter.reset(points)
        out = self.filter.update(points)
        if self._elapsed <= self._durations.max():
            out = FilteredCommand(*blend(self._start, out.value, out.rate, out.acceleration,
                                         self._elapsed, self._durations))
            self._elapsed += self.dt
        self._last = out.value
        return out

    # -- the generator interface the closed loop calls (shared with the load-frame one) -----
    def start(self, load: np.ndarray, rotation: np.ndarray, forces: np.ndarray,
              lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start at rest on this load state and allocation; returns where each quad-rotor
        starts and its velocity, ``(points (n, 3), velocities (n, 3))``.

        ``load`` ``(12,)`` is ``[xi, eta, xi_dot, eta_dot]``, ``rotation`` its ``R`` (3, 3),
        ``forces`` the first allocation ``(n, 3)``, ``lengths`` the rope lengths ``(n,)``. The
        filter starts in its steady state on the load's ramp (it lags ``2 zeta / w`` behind),
        and the quad-rotors on the filtered reference, so that nothing jumps at t = 0.
        """
        xi, eta, xi_dot, eta_dot = load[0:3], load[3:6], load[6:9], load[9:12]
        self.lengths[:] = lengths
        self.reset(xi, rotation, forces)
        points = self.references(xi, rotation, forces)  # (16)
        omega = world_rate_map(eta) @ eta_dot
        velocities = xi_dot + cross_rows(omega, points - xi)
        points = points - self.filter.spec.lag * velocities
        self.filter.reset(points, velocities)
        self._last = points.copy()
        self._pending, self._elapsed = None, np.inf
        self._swing, self._raw = None, None
        return points, velocities

    def sample(self, load: np.ndarray, rotation: np.ndarray, v_position: np.ndarray,
               v_attitude: np.ndarray, forces: np.ndarray,
               lengths: np.ndarray) -> tuple[FilteredCommand, np.ndarray]:
        """One sample of C: the filtered references (value, rate, acceleration ``(n, 3)``)
        and the raw (16) points ``(n, 3)``.

        ``load`` ``(12,)`` ``[xi, eta, xi_dot, eta_dot]``, ``rotation`` ``R`` (3, 3), the load
        controller's pseudo-controls ``v_position``, ``v_attitude`` (9) ``(3,)`` (unused
        here: the whole point is filtered), rope ``forces`` ``(n, 3)`` and ``lengths``
        ``(n,)``.
        """
        self.lengths[:] = lengths
        points = self.references(load[0:3], rotation, forces)  # (16)
        return self.fly(points), points

    def step(self, load: np.ndarray, rotation: np.ndarray, v_position: np.ndarray,
             v_attitude: np.ndarray, forces: np.ndarray, lengths: np.ndarray,
             refs: np.ndarray, points: np.ndarray) -> None:
        """``sample`` for a closed loop, into its buffers (the interface of
        ``LoadFrameCommandGenerator.step``): ``refs`` ``(3, n, 3)`` the filtered references'
        value, rate and acceleration, ``points`` ``(n, 3)`` the raw (16) points."""
        out, raw = self.sample(load, rotation, v_position, v_attitude, forces, lengths)
        refs[0], refs[1], refs[2] = out.value, out.rate, out.acceleration
        points[:] = raw

