"""The thrust envelope of a quad-rotor: limits on the thrust vector Phi of (28) before it
becomes an attitude command (NOTES 4).

``Phi = m_q (v_xi + g e3) + F_i`` is what the position loop asks the rotors for. Two physical
limits bound it: the rotors' total thrust ``u_max = 4 B_o w_max^2`` (22), and the tilt the
vehicle may take, ``max_tilt`` from the vertical (beyond it the attitude loop has no margin
left and the Euler model nears its singularity). ``limit_thrust`` maps any Phi into the set

    min_lift <= Phi_z,   |Phi| <= u_max,   |Phi_h| <= tan(max_tilt) Phi_z

with VERTICAL BEFORE HORIZONTAL: ``Phi_z`` is kept (clipped into ``[min_lift, u_max]``), and
only the horizontal part ``Phi_h`` is scaled down (keeping its direction) to what is left,
``min(tan(max_tilt) Phi_z, sqrt(u_max^2 - Phi_z^2))``. Holding the altitude (and the rope's
vertical pull) comes first; the horizontal acceleration is what a saturated quad-rotor gives
up. Since ``Phi = m (a + g e3) + F``, limiting Phi is limiting the commanded acceleration
``a``: the envelope of the acceleration is this set shifted by ``-F / m - g e3``.

Plain numeric functions (float arrays in, arrays out), so that a compiled loop can call them.
"""

from __future__ import annotations

import math

import numpy as np

from squadlift.compiled import callee


def limit_thrust(thrust: np.ndarray, min_lift: float, tan_tilt: float,
                 max_thrust: float) -> np.ndarray:
    """Clamp thrust vectors into the envelope, in place.

    Parameters
    ----------
    thrust : ndarray, shape (n, 3)
        World-frame thrust vectors Phi (N); modified in place.
    min_lift : float
        Floor on ``Phi_z`` (N), > 0 (``Phi_z <= 0`` would mean flipping over).
    tan_tilt : float
        ``tan(max_tilt)``, > 0.
    max_thrust : float
        The rotors' total thrust (N), ``math.inf`` for none; when ``min_lift > max_thrust``
        the floor wins.

    Returns
    -------
    ndarray, shape (n,), bool
        Which rows the envelope changed.
    """
    clamped = np.empty(thrust.shape[0], dtype=np.bool_)
    _limit_thrust(thrust, float(min_lift), float(tan_tilt), float(max_thrust), clamped)
    return clamped


@callee
def _limit_thrust(thrust, min_lift, tan_tilt, max_thrust, clamped):
    """``limit_thrust`` into ``clamped`` ``(n,)`` (which rows changed), ``thrust`` in place."""
    top = max(max_thrust, min_lift)
    for i in range(thrust.shape[0]):
        z = thrust[i, 2]
        h = math.sqrt(thrust[i, 0] * thrust[i, 0] + thrust[i, 1] * thrust[i, 1])
        zc = min(max(z, min_lift), top)
        room = tan_tilt * zc
        if max_thrust < math.inf:
            room = min(room, math.sqrt(max(max_thrust * max_thrust - zc * zc, 0.0)))
        over = h > room
        clamped[i] = over or zc != z
        if over:  # the horizontal part scaled down to the room left, its direction kept
            scale = room / max(h, 1e-300)
            thrust[i, 0] *= scale
            thrust[i, 1] *= scale
        thrust[i, 2] = zc


def slew_limit(command: np.ndarray, previous: np.ndarray, max_step: float,
               scale: np.ndarray | None = None) -> np.ndarray:
    """Limit how far each roll and pitch command moves in one sample, in place.

    The attitude command goes through a second-order filter (25 rad/s) into a loop whose
    authority is ~16 rad/s^2 at hover: a command STEP of more than a few hundredths of a
    radian saturates the rotors (the filter asks ``w^2`` times the step), and a saturated
    attitude loop overshoots whatever tilt the envelope allowed. A ramp of slope ``r`` asks
    at most about ``r w`` instead, so bounding the command's rate keeps the loop inside its
    authority and the vehicle inside the envelope. That authority grows with the thrust (below
    half the rotors' total, each rotor's room to slow down is a quarter of it), so the closed
    loop passes each vehicle's thrust over its weight as ``scale``: a carrier pulling a rope
    turns faster than one whose rope is near slack.

    Parameters
    ----------
    command : ndarray, shape (n, 3)
        ``(phi, theta, psi)`` commands; columns 0 and 1 are limited in place.
    previous : ndarray, shape (n, 3)
        Last sample's (limited) commands.
    max_step : float
        The largest change per sample (rad) at ``scale`` 1, ``math.inf`` for none.
    scale : ndarray, shape (n,), optional
        Each row's multiple of ``max_step`` (> 0); ``None``: 1 for every row.

    Returns
    -------
    ndarray, shape (n,), bool
        Which rows were limited.
    """
    limited = np.zeros(command.shape[0], dtype=np.bool_)
    rows = np.ones(command.shape[0]) if scale is None else np.asarray(scale, dtype=float)
    if max_step < math.inf:
        _slew_limit(command, previous, float(max_step), rows, limited)
    return limited


@callee
def _slew_limit(command, previous, max_step, scale, limited):
    """``slew_limit`` with ``max_step`` finite: row ``i`` moves at most ``max_step *
    scale[i]``; the limited rows OR-ed into ``limited`` ``(n,)``, ``command`` in place."""
    for i in range(command.shape[0]):
        bound = max_step * scale[i]
        for c in range(2):
            step = command[i, c] - previous[i, c]
            bounded = min(max(step, -bound), bound)
            limited[i] = limited[i] or bounded != step
            command[i, c] = previous[i, c] + bounded


def limit_position_error(v_hat: np.ndarray, errors: np.ndarray, kp: np.ndarray,
                         max_error: float) -> np.ndarray:
    """The position loop's anti-windup: the proportional term of (26) as if each quad-rotor's
    HORIZONTAL position error were at most ``max_error`` long (its direction kept), in place.

    A survivor far from its reference (a transition it could not fly, a limit cycle of the
    saturated loop) otherwise asks ``k_p |e|`` of horizontal acceleration, which the
    envelope clips; the vehicle arrives at full tilt with the speed that ``k_p |e|`` built up,
    overshoots, and the clipped loop settles into a limit cycle tens of metres wide. With the
    error saturated the loop chases at the relative speed ``k_p max_error / k_d`` (the PD's
    terms balance) and lands without overshoot. The vertical error is left alone (vertical
    before horizontal).

    Parameters
    ----------
    v_hat : ndarray, shape (n, 3)
        The pseudo-controls of (26) before the adaptive term; columns 0 and 1 are corrected in
        place.
    errors : ndarray, shape (n, >= 2)
        The position errors ``reference - position`` (columns 0 and 1 read).
    kp : ndarray, shape (3,)
        The proportional gains.
    max_error : float
        The horizontal error (m) the proportional term sees at most, ``math.inf`` for none.

    Returns
    -------
    ndarray, shape (n,), bool
        Which rows were limited.
    """
    limited = np.zeros(v_hat.shape[0], dtype=np.bool_)
    _limit_position_error(v_hat, errors, np.asarray(kp, dtype=float), float(max_error),
                          limited)
    return limited


@callee
def _limit_position_error(v_hat, errors, kp, max_error, limited):
    """``limit_position_error`` into ``limited`` ``(n,)``, ``v_hat`` in place."""
    for i in range(v_hat.shape[0]):
        ex, ey = errors[i, 0], errors[i, 1]
        norm = math.sqrt(ex * ex + ey * ey)
        limited[i] = norm > max_error
        if limited[i]:  # k_p e -> k_p e max_error / |e|: the excess taken off
            cut = (norm - max_error) / norm
            v_hat[i, 0] -= kp[0] * ex * cut
            v_hat[i, 1] -= kp[1] * ey * cut


def tilt_of(thrust: np.ndarray) -> np.ndarray:
    """The angle of each thrust vector from the vertical (rad) ``(n,)`` for ``(n, 3)``."""
    h = np.hypot(thrust[:, 0], thrust[:, 1])
    return np.arctan2(h, thrust[:, 2])


def horizontal_budget(weight: float, rope_vertical: np.ndarray, rope_horizontal: np.ndarray,
                      mass: float, tan_tilt: float, max_thrust: float) -> np.ndarray:
    """The horizontal acceleration (m/s^2) ``(n,)`` each quad-rotor can add inside the
    envelope while it holds its weight and its rope: ``(room - |F_h|) / m`` with ``room`` the
    envelope's horizontal thrust at ``Phi_z = m g + F_z`` (0 when the rope alone uses it up).

    Parameters
    ----------
    weight : float
        ``m_q g`` (N).
    rope_vertical, rope_horizontal : ndarray, shape (n,)
        The rope force's vertical component and horizontal magnitude (N).
    mass : float
        ``m_q`` (kg).
    tan_tilt, max_thrust : float
        As in ``limit_thrust``.
    """
    z = weight + rope_vertical
    room = tan_tilt * z
    if max_thrust < math.inf:
        room = np.minimum(room, np.sqrt(np.maximum(max_thrust**2 - z * z, 0.0)))
    return np.maximum(room - rope_horizontal, 0.0) / mass


__all__ = ["horizontal_budget", "limit_position_error", "limit_thrust", "slew_limit",
           "tilt_of"]
