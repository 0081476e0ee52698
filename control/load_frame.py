"""The command generator C with the rope vectors filtered in the load's HEADING frame.

(16) puts quad-rotor i at ``xi + R p_i + l_i F_i / |F_i|``. Filtering that whole world point
(``CommandGenerator``) makes the reference lag the load's motion by ``2 zeta / w`` seconds:
on the Section 7 helix that is 0.25 s at 0.9 m/s, which ideal ropes shrug off but which
changes an elastic rope's stretch, hence its tension, by several newtons.

Here the rope vector ``l_i F_i / |F_i|`` is written in the heading frame ``H = Rz(psi)`` of
the load (world axes turned by its yaw): ``h_i = l_i H^T F_i / |F_i|`` is constant in
steady flight along the helix (the ropes turn with the load's yaw) and changes only when the
allocation does, so only ``h_i`` goes through the command filter. The load's own motion is
added exactly from its measured state and commanded accelerations (roll and pitch do NOT
swing the ropes: the allocation's directions are world directions):

    xi_r   = xi + R p + H h_f
    xi_r'  = xi' + w x (R p) + psi' e3 x (H h_f) + H h_f'
    xi_r'' = a + alpha x (R p) + w x (w x R p) + psi'' e3 x (H h_f)
             + psi'^2 e3 x (e3 x H h_f) + 2 psi' e3 x (H h_f') + H h_f''

with ``w``, ``alpha`` the load's world angular velocity and acceleration and ``a`` its
acceleration (the load controller's pseudo-controls (9) give the commanded ones).
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.errors import ModelError
from dynamics.rotations import E3, cross_rows, world_rate_map
from dynamics.validation import finite_array, non_negative, positive

from .command import CommandFilter, FilteredCommand, FilterSpec
from .load_frame_kernels import (
    _blend_directions,
    _heading_forces,
    _load_rates,
    _sample,
    _world_references,
)
from .transition import blend, swung, transition_durations, turn_toward

DEFAULT_BLEND_FORCE = 1.0
"""N: forces well below this barely turn a rope's direction (working tensions are ~8 N)."""


def heading(yaw: float) -> np.ndarray:
    """``Rz(yaw)`` ``(3, 3)``: world axes turned by the load's yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class LoadFrameCommandGenerator:
    """C of Figure 2 for ``tie_points`` ``(n, 3)`` (body frame); ``spec`` filters the
    heading-frame rope vectors at sample time ``dt``; ``slack_force`` and ``hold_slack`` as
    in ``rope_vectors``. Call ``reset`` before ``update``."""

    def __init__(self, tie_points: np.ndarray, spec: FilterSpec, dt: float,
                 slack_force: float = DEFAULT_BLEND_FORCE, hold_slack: bool = True):
        self.tie_points = finite_array("tie_points", tie_points, (None, 3)).copy()
        self.n = self.tie_points.shape[0]
        self.slack_force = non_negative("slack_force", slack_force)
        self.hold_slack = bool(hold_slack)
        self.filter = CommandFilter(spec.frequency, spec.damping, dt, (self.n, 3))
        self._directions = np.tile(E3, (self.n, 1))  # heading frame, unit
        self.dt = float(dt)
        self._pending: tuple[np.ndarray, float] | None = None
        self._swing: tuple[tuple[np.ndarray, float], float] | None = None
        """After a failure transition with a swing speed: its settings and the most an anchor
        may move in one sample (m) before a new transition starts."""
        self._raw: np.ndarray | None = None  # the last sample's raw anchors
        self._anchor_step: float | None = None  # m per sample an anchor may move, or None
        self._start = np.zeros((self.n, 3))  # heading frame, where the transition began
        self._durations = np.ones(self.n)
        self._elapsed = np.inf  # no transition under way
        self._last = np.zeros((self.n, 3))  # the rope vectors flown at the last sample
        self._until = 1.0  # the longest duration of the last transition (s)
        f = self.filter
        self._filter_coefficients = np.array([f._a00, f._a01, f._a10, f._a11, f._b0, f._b1,
                                              f._inv_dt])
        # the compiled sample's scratch: the load's rates, local forces, raw and filtered
        # vectors
        self._rates, self._local = np.zeros((2, 3)), np.zeros((self.n, 3))
        self._raw_vectors, self._filtered = np.zeros((self.n, 3)), np.zeros((3, self.n, 3))

    # -- failure transitions (control.transition) ------------------------------------------
    def begin_transition(self, budget: np.ndarray, min_duration: float,
                         swing_speed: float | None = None,
                         anchor_speed: float | None = None) -> None:
        """From the next ``update`` on, move each reference from where it is to its new
        anchor on a minimum-jerk path (``control.transition``) whose duration keeps its
        acceleration within ``budget`` ``(n,)`` (m/s^2, > 0), and lasts at least
        ``min_duration`` (s). A transition under way restarts from where it has got to.
        With ``swing_speed`` (m/s, > 0) every later anchor that moves faster than it in one
        sample (a slack rope taut again in another direction) starts a new transition with
        the same budget. With ``anchor_speed`` (m/s, > 0) every later change of a rope's
        direction moves its anchor at most that fast (a near-slack rope's direction, which
        follows the solver's small force, would otherwise wander faster than a survivor at
        its envelope can follow)."""
        budget = np.asarray(budget, dtype=float)
        if budget.shape != (self.n,) or not np.all(budget > 0):
            raise ModelError("transition.budget", budget, f"must be {self.n} values > 0")
        self._pending = (budget.copy(), non_negative("transition.min_duration", min_duration))
        self._swing = None if swing_speed is None else (
            self._pending, positive("transition.swing_speed", swing_speed) * self.dt)
        self._anchor_step = None if anchor_speed is None else (
            positive("transition.anchor_speed", anchor_speed) * self.dt)

    @property
    def transition_active(self) -> bool:
        """Whether the last ``update`` flew a transition."""
        return bool(self._elapsed <= self._until)

    @property
    def transition_durations(self) -> np.ndarray:
        """Each reference's duration (s) ``(n,)`` of the last transition (a copy)."""
        return self._durations.copy()

    def blend_directions(self, slack_force: float) -> None:
        """From now on blend each rope's direction with its previous one weighted by
        ``slack_force`` (N, ``>= 0``; ``rope_vectors``): a larger weight is a slower
        direction (the failure response's ``steady`` on elastic ropes)."""
        self.slack_force = non_negative("slack_force", slack_force)

    def rope_vectors(self, yaw: float, forces: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Heading-frame rope vectors ``h_i = l_i d_i`` ``(n, 3)``.

        The direction blends the force with the previous direction,
        ``d_i = (H^T F_i + s d_i_prev) / |...|`` with ``s = slack_force``: for a rope pulling
        well above ``s`` it is ``F_i / |F_i|`` within a sample (and exactly so in steady
        flight), while a rope near slack, whose force direction means nothing, keeps its
        previous direction instead of swinging the quad-rotor 20 m across the sky. With
        ``hold_slack``, below ``s`` the previous direction's weight grows as
        ``s (s / |F_i|)^2``, so that a rope
        left slack for seconds (a carrier the allocation no longer needs) holds its
        direction: with a fixed weight the blend would turn it, sample by sample, onto the
        direction of the solver's residual force.
        """
        local = np.empty((self.n, 3))
        _heading_forces(np.array(forces, dtype=float), math.cos(yaw), math.sin(yaw), local)
        return self._rope_vectors(local, lengths)

    def _rope_vectors(self, local: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """``rope_vectors`` from the heading-frame forces ``local`` ``(n, 3)``."""
        new = np.empty((self.n, 3))
        _blend_directions(local, self._directions, self.slack_force, self.hold_slack, new)
        lengths = np.asarray(lengths, dtype=float)
        if self._anchor_step is not None:  # after a failure: the anchors move at most so fast
            new = turn_toward(self._directions, new, self._anchor_step / lengths)
        self._directions = new
        if lengths.shape != (self.n,) or np.any(lengths <= 0):
            raise ModelError("lengths", lengths, f"must be {self.n} lengths > 0")
        return lengths[:, None] * self._directions

    def reset(self, yaw: float, forces: np.ndarray, lengths: np.ndarray) -> None:
        """Start the filter at rest on the rope vectors of ``forces`` ``(n, 3)``: along each
        force exactly (vertical for a slack rope)."""
        local = forces @ heading(yaw)
        mags = np.sqrt(np.einsum("ij,ij->i", local, local))
        taut = mags > 1e-12
        self._directions = np.where(taut[:, None], local / np.where(taut, mags, 1.0)[:, None],
                                    E3)
        self.filter.reset(np.asarray(lengths, dtype=float)[:, None] * self._directions)
        self._last = self.filter.value
        self._pending, self._elapsed = None, np.inf
        self._swing, self._raw, self._anchor_step = None, None, None

    def _align(self, local: np.ndarray) -> None:
        """Start a transition's blend of directions on the heading-frame forces ``local``
        ``(n, 3)`` themselves (taut ropes): the transition carries the whole swing, so the
        anchor does not creep after it."""
        mags = np.sqrt(np.einsum("ij,ij->i", local, local))
        taut = mags > max(self.slack_force, 1e-12)
        self._directions = np.where(taut[:, None], local / np.where(taut, mags, 1.0)[:, None],
                                    self._directions)

    def points(self, position: np.ndarray, rotation: np.ndarray, yaw: float,
               vectors: np.ndarray) -> np.ndarray:
        """World points ``xi + R p_i + H h_i`` ``(n, 3)`` for heading vectors ``h`` ``(n, 3)``."""
        return position + self.tie_points @ rotation.T + vectors @ heading(yaw).T

    def update(self, position: np.ndarray, velocity: np.ndarray, rotation: np.ndarray,
               yaw_rate: float, omega: np.ndarray, acceleration: np.ndarray,
               yaw_acceleration: float, angular_acceleration: np.ndarray,
               forces: np.ndarray, lengths: np.ndarray) -> tuple[FilteredCommand, np.ndarray]:
        """The quad-rotor references and their two derivatives (world, each ``(n, 3)``), and
        the raw (16) points ``(n, 3)``.

        Load state: ``position``, ``velocity`` ``(3,)``, body-to-world ``rotation``
        ``(3, 3)`` (its yaw is read from it), ``yaw_rate``, world angular velocity ``omega``
        ``(3,)``; commanded ``acceleration``, ``yaw_acceleration`` and world
        ``angular_acceleration``; rope ``forces`` on the load ``(n, 3)``, ``lengths`` ``(n,)``.
        """
        refs, points = np.empty((3, self.n, 3)), np.empty((self.n, 3))
        self._advance(*(np.array(v, dtype=float) for v in (
            position, velocity, rotation, yaw_rate, omega, acceleration, yaw_acceleration,
            angular_acceleration, forces)), lengths, refs, points)
        return FilteredCommand(refs[0], refs[1], refs[2]), points

    def _advance(self, position: np.ndarray, velocity: np.ndarray, rotation: np.ndarray,
                 yaw_rate: float, omega: np.ndarray, acceleration: np.ndarray,
                 yaw_acceleration: float, angular_acceleration: np.ndarray,
                 forces: np.ndarray, lengths: np.ndarray, refs: np.ndarray,
                 points: np.ndarray) -> None:
        """``update`` into ``refs`` ``(3, n, 3)`` and ``points`` ``(n, 3)``, through the
        failure transitions (the compiled steps chained here)."""
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
        c, s = math.cos(yaw), math.sin(yaw)
        local = np.empty((self.n, 3))
        _heading_forces(forces, c, s, local)
        if self._pending is not None:
            self._align(local)
        raw = self._rope_vectors(local, lengths)
        if self._pending is None and self._swing is not None and swung(raw, self._raw,
                                                                       self._swing[1]):
            # a rope taut again in another direction: a new transition carries the swing
            self._pending = self._swing[0]
            self._align(local)
            raw = self._rope_vectors(local, lengths)
        self._raw = raw
        if self._pending is not None:
            budget, shortest = self._pending
            self._pending = None
            self._start = self._last.copy()
            distance = np.sqrt(np.einsum("ij,ij->i", raw - self._start, raw - self._start))
            self._durations = transition_durations(distance, budget, max(shortest, self.dt))
            self._until = float(self._durations.max())
            self._elapsed = 0.0
            self.filter.reset(raw)  # the anchor itself; the blend carries the move
        h = self.filter.update(raw)
        value, rate, accel = h.value, h.rate, h.acceleration
        if self._elapsed <= self._until:
            value, rate, accel = blend(self._start, value, rate, accel, self._elapsed,
                                       self._durations)
            self._elapsed += self.dt
        self._last = value
        _world_references(position, velocity, rotation, c, s, float(yaw_rate), omega,
                          acceleration, float(yaw_acceleration), angular_acceleration,
                          self.tie_points, value, rate, accel, raw, refs, points)

    # -- the generator interface the closed loop calls (shared with CommandGenerator) -------
    def start(self, load: np.ndarray, rotation: np.ndarray, forces: np.ndarray,
              lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start at rest on the rope vectors of ``forces`` ``(n, 3)`` for the load state
        ``load`` ``(12,)`` (``[xi, eta, xi_dot, eta_dot]``, ``rotation`` its ``R``); returns
        where each quad-rotor starts and its velocity ``(points (n, 3), velocities (n, 3))``."""
        xi, eta, xi_dot, eta_dot = load[0:3], load[3:6], load[6:9], load[9:12]
        self.reset(eta[2], forces, lengths)
        points = self.points(xi, rotation, eta[2], self.filter.value)
        omega = world_rate_map(eta) @ eta_dot
        return points, xi_dot + cross_rows(omega, points - xi)

    def sample(self, load: np.ndarray, rotation: np.ndarray, v_position: np.ndarray,
               v_attitude: np.ndarray, forces: np.ndarray,
               lengths: np.ndarray) -> tuple[FilteredCommand, np.ndarray]:
        """One sample of C from the load state ``load`` ``(12,)``, its ``rotation``, the load
        controller's pseudo-controls ``v_position``, ``v_attitude`` (9) ``(3,)`` (the
        commanded accelerations), rope ``forces`` ``(n, 3)`` and ``lengths`` ``(n,)``: the
        filtered references and the raw (16) points, as ``update``."""
        refs, points = np.empty((3, self.n, 3)), np.empty((self.n, 3))
        self.step(*(np.array(v, dtype=float) for v in (load, rotation, v_position, v_attitude,
                                                       forces, lengths)), refs, points)
        return FilteredCommand(refs[0], refs[1], refs[2]), points

    def step(self, load: np.ndarray, rotation: np.ndarray, v_position: np.ndarray,
             v_attitude: np.ndarray, forces: np.ndarray, lengths: np.ndarray,
             refs: np.ndarray, points: np.ndarray) -> None:
        """``sample`` for a closed loop, into its buffers: one compiled call outside a
        failure transition, on arrays the caller vouches for (float64, C-ordered, writable;
        the arguments of ``sample``).

        Parameters
        ----------
        load, rotation, v_position, v_attitude, forces, lengths
            As in ``sample``.
        refs : (3, n, 3)
            Written: the filtered references' value, rate and acceleration.
        points : (n, 3)
            Written: the raw (16) points.

        Raises
        ------
        ModelError
            Naming ``lengths`` when one is not > 0, or the filter's command when it is not
            finite.
        """
        if self._pending is None and self._swing is None and self._anchor_step is None \
                and not self._elapsed <= self._until:
            f = self.filter
            if not _sample(load, rotation, v_position, v_attitude, forces, lengths,
                           self.tie_points, self.slack_force, self.hold_slack,
                           self._directions, self._filter_coefficients, f._value, f._rate,
                           self._last, self._rates, self._local, self._raw_vectors,
                           self._filtered, refs, points):
                if np.all(lengths > 0):
                    raise ModelError("filter.command", self._raw_vectors.copy(),
                                     "contains NaN or infinity")
                raise ModelError("lengths", lengths, f"must be {self.n} lengths > 0")
            return
        rates = self._rates  # w = Q eta_dot, alpha = Q v_eta + Q_dot eta_dot
        _load_rates(load, v_attitude, rates)
        # the heading frame turns at the world yaw rate omega_z (= psi' only when level)
        self._advance(load[0:3], load[6:9], rotation, rates[0, 2], rates[0], v_position,
                      rates[1, 2], rates[1], forces, lengths, refs, points)
