"""The compiled per-sample steps of ``control.quad.QuadController`` (vectorised over the ``n``
quad-rotors, writing into the controller's buffers): the trigonometry of the Euler angles,
the errors (24) and pseudo-controls (26), (31), the attitude command of NOTES 4, the body
torque (32) with NOTES 1-2, and the mixer (22) with its prioritised saturation; ``_control``
chains them with the envelope, the attitude filter and the adaptive element into one sample
(one compiled call per sample)."""

from __future__ import annotations

import math

import numpy as np

from dynamics.rotations import GIMBAL_TOLERANCE
from squadlift.compiled import callee, kernel

from .adaptive import _forward_kernel, _learn_kernel
from .command import _filter_step
from .envelope import _limit_position_error, _limit_thrust, _slew_limit

_TWO_PI = 2.0 * math.pi


@callee
def _trigonometry(eta, yaw, trig):
    """``trig`` ``(2, n, 3)`` = cos, sin of ``(phi, theta, psi_r)`` per quad-rotor; False when
    a pitch is within ``GIMBAL_TOLERANCE`` of +-pi/2 (the Euler-angle model is singular)."""
    ok = True
    for i in range(eta.shape[0]):
        for j, angle in enumerate((eta[i, 0], eta[i, 1], yaw[i])):
            trig[0, i, j] = math.cos(angle)
            trig[1, i, j] = math.sin(angle)
        ok = ok and abs(trig[0, i, 1]) >= GIMBAL_TOLERANCE
    return ok


@callee
def _pd_errors(ref, value, ref_rate, rate, ref_acceleration, kp, kd, period, errors, inputs,
               v_hat):
    """Errors (24) ``e = (ref - value, ref_rate - rate)`` into ``errors`` ``(n, 6)`` (wrapped
    into ``[-period / 2, period / 2)`` when ``period > 0``: 2 pi for the angles, 0 for the
    positions; a float, not a flag, so that both loops share one compilation), the
    pseudo-control before the adaptive term
    ``v_hat = ref_acceleration + k_p e + k_d e_dot`` (26), (31) into ``v_hat`` ``(n, 3)``, and
    the adaptive element's inputs ``(v_hat, rate)`` into ``inputs`` ``(n, 6)``."""
    for i in range(ref.shape[0]):
        for c in range(3):
            e = ref[i, c] - value[i, c]
            if period > 0.0:
                half = 0.5 * period
                e = np.remainder(e + half, period) - half
            e_dot = ref_rate[i, c] - rate[i, c]
            errors[i, c] = e
            errors[i, 3 + c] = e_dot
            v = ref_acceleration[i, c] + (kp[c] * e + kd[c] * e_dot)
            v_hat[i, c] = v
            inputs[i, c] = v
            inputs[i, 3 + c] = rate[i, c]


@callee
def _attitude_command(thrust_vec, yaw, trig, held, command, thrust):
    """NOTES 4 (replacing the garbled (29)): ``R(phi_o, theta_o, psi_r) u e3 = Phi`` gives the
    command ``(phi_o, theta_o, psi_r)`` into ``command`` ``(n, 3)`` (the yaw unwrapped next to
    the filter's ``held`` value) and the thrust ``u = |Phi|`` into ``thrust`` ``(n,)``."""
    for i in range(thrust_vec.shape[0]):
        cy, sy = trig[0, i, 2], trig[1, i, 2]
        tx, ty, tz = thrust_vec[i, 0], thrust_vec[i, 1], thrust_vec[i, 2]
        px = cy * tx + sy * ty
        py = sy * tx - cy * ty  # minus the P_y of NOTES 4
        hyp = math.hypot(px, tz)
        thrust[i] = math.hypot(hyp, py)
        command[i, 0] = math.atan2(py, hyp)  # |phi_o|, |theta_o| < pi/2 by construction
        command[i, 1] = math.atan2(px, tz)
        h = held[i, 2]
        command[i, 2] = np.remainder(yaw[i] - h + math.pi, _TWO_PI) + (h - math.pi)


@callee
def _body_torque(trig, eta_dot, v, inertia, torque):
    """(32) with NOTES 1-2: ``tau_b = W^-T (J_eta v + C) = J (W v + W_dot eta_dot) + omega x J
    omega`` into ``torque`` ``(n, 3)`` for Euler accelerations ``v`` ``(n, 3)``, with ``omega
    = W eta_dot`` and ``W_dot eta_dot = (-c_theta m, phi_dot omega_2 - s_theta s_phi m,
    -phi_dot omega_1 - s_theta c_phi m)``, ``m = theta_dot psi_dot``."""
    for i in range(v.shape[0]):
        cf, ct = trig[0, i, 0], trig[0, i, 1]
        sf, st = trig[1, i, 0], trig[1, i, 1]
        fd, td, pd = eta_dot[i, 0], eta_dot[i, 1], eta_dot[i, 2]
        v0, v1, v2 = v[i, 0], v[i, 1], v[i, 2]
        a0 = v0 - st * v2  # W v
        a1 = cf * v1 + ct * sf * v2
        a2 = -sf * v1 + ct * cf * v2
        o0 = fd - st * pd  # omega = W eta_dot
        o1 = cf * td + ct * sf * pd
        o2 = -sf * td + ct * cf * pd
        m = td * pd
        stm = st * m
        a0 -= ct * m
        a1 += fd * o2 - sf * stm
        a2 -= fd * o1 + cf * stm
        j0 = inertia[0, 0] * o0 + inertia[0, 1] * o1 + inertia[0, 2] * o2
        j1 = inertia[1, 0] * o0 + inertia[1, 1] * o1 + inertia[1, 2] * o2
        j2 = inertia[2, 0] * o0 + inertia[2, 1] * o1 + inertia[2, 2] * o2
        torque[i, 0] = inertia[0, 0] * a0 + inertia[0, 1] * a1 + inertia[0, 2] * a2 \
            + (o1 * j2 - o2 * j1)
        torque[i, 1] = inertia[1, 0] * a0 + inertia[1, 1] * a1 + inertia[1, 2] * a2 \
            + (o2 * j0 - o0 * j2)
        torque[i, 2] = inertia[2, 0] * a0 + inertia[2, 1] * a1 + inertia[2, 2] * a2 \
            + (o0 * j1 - o1 * j0)


@callee
def _share(torque, mix_t, i, r, phase):
    """Rotor ``r``'s share of quad-rotor ``i``'s roll-pitch torque (``phase`` 0) or yaw
    torque (1) in the mixer (22) (computed where it is used: no scratch array)."""
    if phase == 0:
        return torque[i, 0] * mix_t[1, r] + torque[i, 1] * mix_t[2, r]
    return torque[i, 2] * mix_t[3, r]


@callee
def _mix(thrust, torque, mix_t, top, thrust_share, speeds, saturated, scale):
    """The mixer (22) ``w^2 = [u, tau] @ M^T`` into ``speeds`` ``(n, 4)``, with the rotors
    outside ``[0, w_max^2]`` flagged in ``saturated`` ``(n, 4)``.

    When any rotor leaves the interval, every quad-rotor's speeds are resolved with priorities
    thrust > roll/pitch > yaw: the thrust share ``u / (4 B_o)`` per rotor clipped into the
    interval, then the roll-pitch share scaled by the largest ``s_rp`` in [0, 1] that keeps
    every rotor inside, then the yaw share by the largest ``s_psi`` within what is left. Each
    torque keeps its direction, so the attitude loop slows down instead of the quad-rotor
    losing its lift or its tilt (yaw authority ``D_o / B_o u`` is the smallest).
    ``scale`` ``(n, 3)`` = ``(s_rp, s_rp, s_psi)`` (1 without saturation)."""
    n = thrust.shape[0]
    anything = False
    for i in range(n):
        for r in range(4):
            w = (thrust[i] * mix_t[0, r] + torque[i, 0] * mix_t[1, r]
                 + torque[i, 1] * mix_t[2, r] + torque[i, 2] * mix_t[3, r])
            speeds[i, r] = w
            out = w < 0.0 or w > top
            saturated[i, r] = out
            anything = anything or out
        scale[i, 0] = scale[i, 1] = scale[i, 2] = 1.0
    if not anything:
        return
    for i in range(n):
        base = min(max(thrust[i] * thrust_share, 0.0), top)
        for r in range(4):
            speeds[i, r] = base
        for phase in range(2):
            # room of each rotor along its share: up to the top if the share raises it, down
            # to zero if it lowers it; a zero share leaves it free
            fit = 1.0
            for r in range(4):
                share = _share(torque, mix_t, i, r, phase)
                if share > 0.0:
                    room = (top - speeds[i, r]) / share
                elif share < 0.0:
                    room = speeds[i, r] / -share
                else:
                    continue
                if room < fit:
                    fit = room
            fit = max(fit, 0.0)
            for r in range(4):  # rounding stays in
                share = _share(torque, mix_t, i, r, phase)
                speeds[i, r] = min(max(speeds[i, r] + fit * share, 0.0), top)
            if phase == 0:
                scale[i, 0] = scale[i, 1] = fit
            else:
                scale[i, 2] = fit


OK, GIMBAL, NOT_FINITE = 0, 1, 2
"""Return codes of ``_control``: done, a pitch at gimbal lock, a non-finite attitude command."""

(MASS, WEIGHT, MIN_LIFT, TAN_TILT, MAX_THRUST, MAX_STEP, TOP, SHARE, XI_ALPHA, ETA_ALPHA,
 RATE_LIMITED, XI_ON, ETA_ON, MAX_ERROR, FILTER) = range(15)
"""Entries of ``_control``'s ``params`` (its work space's block ``B_PARAMS``): m_q, m_q g,
the envelope's floor, tan(max_tilt), max_thrust and command step, w_max^2, 1 / (4 B_o), each
channel's sigmoid slope, the flags (1.0 or 0.0) of the engaged limits
(``QuadController.limit_tilt_rate``) and of each channel, the envelope's
``max_position_error``, then the attitude filter's a00, a01, a10, a11, b0, b1, 1 / dt (7
entries from ``FILTER``)."""
PARAMS = FILTER + 7

V_A, V, PHI, COMMAND, ETA_R, TORQUE, TORQUE_SCALE, LAST_COMMAND = 0, 2, 4, 5, 6, 9, 10, 11
"""Rows of the ``VECTORS`` block ``(12, n, 3)``: v_a (translation, rotation), v (the same),
Phi, eta_cmd, eta_r (value, rate, acceleration), tau_b, the torque scale, and the last
sample's (limited) eta_cmd (state)."""
VECTORS = 12

(B_PARAMS, B_GAINS, B_INERTIA, B_MIX, B_TRIG, B_ERRORS, B_INPUTS, B_VECTORS, B_THRUST,
 B_SPEEDS, B_XI) = range(11)
"""Blocks of ``_control``'s work space ``work``, in order: the ``params`` ``(PARAMS,)``
named above; the gains ``(4, 3)`` (rows k_p^xi, k_d^xi, k_p^eta, k_d^eta); the model's
inertia ``(3, 3)`` and mixer ``mix_t`` ``(4, 4)``; the trigonometry ``(2, n, 3)``, the
errors ``(2n, 6)`` (e_xi then e_eta (24)) and the networks' inputs ``(2, n, n1)`` (scratch);
the rows of ``VECTORS`` ``(12, n, 3)``, |Phi| ``(n,)`` and the squared rotor speeds
``(n, 4)`` (outputs); then from ``B_XI`` the translation channel's ``CHANNEL`` blocks, and
the rotation channel's after them."""
(C_SCALE, C_V, C_W, C_Q_BAR, C_Z, C_S_BAR, C_PB, C_RATES) = range(8)
"""A channel's blocks, from its first (``AdaptiveElement``'s arrays): 1 / input scale
``(n1,)``, V ``(n, n1 + 1, n2)``, W ``(n, n2 + 1, 3)``, q_bar ``(n, n1 + 1)``, z ``(n, 1,
n2)``, sigma_bar ``(n, n2 + 1)``, P B ``(n, 6, 3)`` and the rates ``(5, n)``."""
CHANNEL = 8
BLOCKS = B_XI + 2 * CHANNEL


def work_shapes(n: int, n1: int, hidden: tuple[int, int]) -> list[tuple[int, ...]]:
    """The shapes of ``_control``'s ``BLOCKS`` blocks for ``n`` quad-rotors, ``n1`` network
    inputs and each channel's hidden units ``hidden`` ``(n2_xi, n2_eta)``."""
    shapes: list[tuple[int, ...]] = [(PARAMS,), (4, 3), (3, 3), (4, 4), (2, n, 3), (2 * n, 6),
                                     (2, n, n1), (VECTORS, n, 3), (n,), (n, 4)]
    for n2 in hidden:
        shapes += [(n1,), (n, n1 + 1, n2), (n, n2 + 1, 3), (n, n1 + 1), (n, 1, n2),
                   (n, n2 + 1), (n, 6, 3), (5, n)]
    return shapes


def work_space(n: int, n1: int, hidden: tuple[int, int]
               ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """``_control``'s work space: ``(work, layout, views)``, ``work`` one zeroed float
    buffer, ``layout`` ``(BLOCKS, 4)`` int64 rows ``(offset, d0, d1, d2)`` of its blocks
    (the shape padded with ones in front), and ``views`` each block's C-ordered view of
    ``work`` in its shape."""
    shapes = work_shapes(n, n1, hidden)
    layout = np.ones((BLOCKS, 4), dtype=np.int64)
    offset = 0
    for k, shape in enumerate(shapes):
        layout[k, 0] = offset
        layout[k, 4 - len(shape):] = shape
        offset += math.prod(shape)
    work = np.zeros(offset)
    views = [work[row[0]:row[0] + math.prod(shape)].reshape(shape)
             for row, shape in zip(layout, shapes, strict=True)]
    return work, layout, views


@callee
def _view(work, row):
    """The block of ``work`` at layout row ``row`` as a 3-D view ``(d0, d1, d2)`` (index it
    with ``[0]`` or ``[0, 0]`` for the blocks of fewer dimensions): one compiled reshape for
    every block (the row is an array, so no specialisation per block or shape)."""
    return work[row[0]:row[0] + row[1] * row[2] * row[3]].reshape((row[1], row[2], row[3]))


@callee
def _channel_output(enabled, q, inv_scale, V, W, alpha, q_bar, z, s_bar, v_hat, out):
    """``v = v_hat - v_a`` (26), (31) into ``out`` ``(n, 3)``, with the adaptive element's
    output ``v_a`` (37) (zero when the channel is disabled) into ``v_hat``'s place."""
    if enabled:
        _forward_kernel(q, inv_scale, V, W, alpha, q_bar, z, s_bar, out)
    else:
        for i in range(out.shape[0]):
            for c in range(3):
                out[i, c] = 0.0
    for i in range(out.shape[0]):
        for c in range(3):
            va = out[i, c]
            out[i, c] = v_hat[i, c] - va
            v_hat[i, c] = va


@kernel
def _control(quads, refs, force, yaw, filter_value, filter_rate, work, layout, envelope_count,
             saturated, clamped):
    """One sample of ``QuadController`` (23)-(32) for ``n`` quad-rotors, into the buffers.

    Inputs: ``quads`` ``(n, 12)`` rows ``[xi, eta, xi_dot, eta_dot]``; ``refs`` ``(3, n, 3)``
    the filtered position references (value, rate, acceleration); ``force`` ``(n, 3)`` the
    rope forces F_i on the load; ``yaw`` ``(n,)`` psi_r. ``work`` the controller's numbers
    and buffers as the blocks ``B_*`` (above) where ``layout`` puts them (``work_space``).
    State updated in place: the attitude filter's ``filter_value``, ``filter_rate``
    ``(n, 3)``, ``envelope_count``, both channels' weights and ``vectors[LAST_COMMAND]``.
    Outputs: the blocks' vectors, |Phi| and squared rotor speeds, the mixer's ``saturated``
    ``(n, 4)`` and the envelope's ``clamped`` ``(n,)``. Returns ``OK``, ``GIMBAL`` or
    ``NOT_FINITE``."""
    n = quads.shape[0]
    params, thrust = _view(work, layout[B_PARAMS])[0, 0], _view(work, layout[B_THRUST])[0, 0]
    gains, inertia = _view(work, layout[B_GAINS])[0], _view(work, layout[B_INERTIA])[0]
    mix_t, errors = _view(work, layout[B_MIX])[0], _view(work, layout[B_ERRORS])[0]
    speeds, trig = _view(work, layout[B_SPEEDS])[0], _view(work, layout[B_TRIG])
    q, vectors = _view(work, layout[B_INPUTS]), _view(work, layout[B_VECTORS])
    c = B_XI
    xi_scale, xi_V = _view(work, layout[c + C_SCALE])[0, 0], _view(work, layout[c + C_V])
    xi_W, xi_q_bar = _view(work, layout[c + C_W]), _view(work, layout[c + C_Q_BAR])[0]
    xi_z, xi_s_bar = _view(work, layout[c + C_Z]), _view(work, layout[c + C_S_BAR])[0]
    xi_pb, xi_rates = _view(work, layout[c + C_PB]), _view(work, layout[c + C_RATES])[0]
    c = B_XI + CHANNEL
    eta_scale, eta_V = _view(work, layout[c + C_SCALE])[0, 0], _view(work, layout[c + C_V])
    eta_W, eta_q_bar = _view(work, layout[c + C_W]), _view(work, layout[c + C_Q_BAR])[0]
    eta_z, eta_s_bar = _view(work, layout[c + C_Z]), _view(work, layout[c + C_S_BAR])[0]
    eta_pb, eta_rates = _view(work, layout[c + C_PB]), _view(work, layout[c + C_RATES])[0]
    xi, eta = quads[:, 0:3], quads[:, 3:6]
    xi_dot, eta_dot = quads[:, 6:9], quads[:, 9:12]
    if not _trigonometry(eta, yaw, trig):
        return GIMBAL
    e_xi, e_eta = errors[:n], errors[n:]
    # -- translation (23)-(28), NOTES 4 --------------------------------------------------
    _pd_errors(refs[0], xi, refs[1], xi_dot, refs[2], gains[0], gains[1], 0.0, e_xi, q[0],
               vectors[V_A])
    engaged = params[RATE_LIMITED] > 0.0
    if engaged:  # the anti-windup of a saturated loop (control.envelope); ``clamped`` is
        # its scratch (the envelope below writes every entry)
        _limit_position_error(vectors[V_A], e_xi, gains[0], params[MAX_ERROR], clamped)
    v_xi = vectors[V]
    _channel_output(params[XI_ON] > 0.0, q[0], xi_scale, xi_V, xi_W, params[XI_ALPHA],
                    xi_q_bar, xi_z, xi_s_bar, vectors[V_A], v_xi)
    thrust_vec, mass, weight = vectors[PHI], params[MASS], params[WEIGHT]
    for i in range(n):
        for c in range(3):
            thrust_vec[i, c] = mass * v_xi[i, c] + force[i, c]
        thrust_vec[i, 2] += weight
    _limit_thrust(thrust_vec, params[MIN_LIFT], params[TAN_TILT], params[MAX_THRUST], clamped)
    for i in range(n):
        envelope_count[i] += clamped[i]
    # -- attitude command (NOTES 4 replacing (29)), (30)-(31) via the filter ---------------
    command, last = vectors[COMMAND], vectors[LAST_COMMAND]
    _attitude_command(thrust_vec, yaw, trig, filter_value, command, thrust)
    if engaged and params[MAX_STEP] < math.inf:
        # the step at hover thrust, scaled by each vehicle's thrust (its torque authority)
        _slew_limit(command, last, params[MAX_STEP] / weight, thrust, clamped)
    value, rate, accel = vectors[ETA_R], vectors[ETA_R + 1], vectors[ETA_R + 2]
    for i in range(n):  # loops, not slice assignments (see dynamics.system_kernel.rk4)
        for c in range(3):
            last[i, c] = command[i, c]
            value[i, c] = filter_value[i, c]
            rate[i, c] = filter_rate[i, c]
    f = FILTER
    if not _filter_step(value.reshape(-1), rate.reshape(-1), command.reshape(-1), params[f],
                        params[f + 1], params[f + 2], params[f + 3], params[f + 4],
                        params[f + 5], params[f + 6], filter_value.reshape(-1),
                        filter_rate.reshape(-1), accel.reshape(-1)):
        return NOT_FINITE
    # -- attitude loop (31)-(32), NOTES 1-2 -----------------------------------------------
    _pd_errors(value, eta, rate, eta_dot, accel, gains[2], gains[3], _TWO_PI, e_eta, q[1],
               vectors[V_A + 1])
    v_eta = vectors[V + 1]
    _channel_output(params[ETA_ON] > 0.0, q[1], eta_scale, eta_V, eta_W, params[ETA_ALPHA],
                    eta_q_bar, eta_z, eta_s_bar, vectors[V_A + 1], v_eta)
    _body_torque(trig, eta_dot, v_eta, inertia, vectors[TORQUE])
    # -- adaptation (38): one Euler step of each channel's weights --------------------------
    if params[XI_ON] > 0.0:
        learning = e_xi
        if engaged:
            # anti-windup: a clipped sample's position error says nothing about the model
            # error (the shortfall is the envelope's); with zero errors (38) leaves the
            # translation weights be. The rows go into the translation inputs' scratch (the
            # forward pass is done with it): a loop, not numba's ``any`` and ``copy``
            learning = q[0]
            for i in range(n):
                for c in range(6):
                    learning[i, c] = 0.0 if clamped[i] else e_xi[i, c]
        _learn_kernel(xi_W, xi_V, xi_q_bar, xi_z, xi_s_bar, learning, xi_pb, xi_rates[0],
                      xi_rates[1], xi_rates[2], xi_rates[3], xi_rates[4])
    if params[ETA_ON] > 0.0:
        _learn_kernel(eta_W, eta_V, eta_q_bar, eta_z, eta_s_bar, e_eta, eta_pb, eta_rates[0],
                      eta_rates[1], eta_rates[2], eta_rates[3], eta_rates[4])
    # -- mixer (22) and saturation ------------------------------------------------------------
    _mix(thrust, vectors[TORQUE], mix_t, params[TOP], params[SHARE], speeds, saturated,
         vectors[TORQUE_SCALE])
    return OK


__all__: list[str] = []
