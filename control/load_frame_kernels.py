"""The compiled steps of ``control.load_frame.LoadFrameCommandGenerator``: the load's world
angular velocity and acceleration, the rope forces in the heading frame, the blended rope
directions, and the world references from the filtered heading-frame rope vectors;
``_sample`` chains them with the command filter into one sample without a failure
transition (one compiled call per sample).

With ``H = Rz(psi)`` the heading frame, ``h_f`` the filtered rope vectors and ``w``,
``alpha`` the load's world angular velocity and acceleration (``control.load_frame``):

    xi_r   = xi + R p + H h_f
    xi_r'  = xi' + w x (R p) + psi' e3 x (H h_f) + H h_f'
    xi_r'' = a + alpha x (R p) + w x (w x R p) + psi'' e3 x (H h_f)
             + psi'^2 e3 x (e3 x H h_f) + 2 psi' e3 x (H h_f') + H h_f''
"""

from __future__ import annotations

import math

from squadlift.compiled import kernel

from .command import _filter_step


@kernel
def _load_rates(load, v_attitude, out):
    """The load's world angular velocity ``w = Q eta_dot`` into ``out[0]`` and its commanded
    angular acceleration ``alpha = Q v_eta + Q_dot eta_dot`` into ``out[1]`` (``(2, 3)``),
    from ``load`` ``(12,)`` = ``[xi, eta, xi_dot, eta_dot]`` and the pseudo-control (9)
    ``v_attitude`` ``(3,)``; ``Q`` the world rate map of (3) (NOTES 1)."""
    theta, psi = load[4], load[5]
    fd, td, pd = load[9], load[10], load[11]
    ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    q00, q01, q10, q11, q20 = ct * cp, -sp, ct * sp, cp, -st
    out[0, 0] = q00 * fd + q01 * td + 0.0 * pd
    out[0, 1] = q10 * fd + q11 * td + 0.0 * pd
    out[0, 2] = q20 * fd + 0.0 * td + 1.0 * pd
    d00, d01 = -st * cp * td - ct * sp * pd, -cp * pd
    d10, d11 = -st * sp * td + ct * cp * pd, -sp * pd
    d20 = -ct * td
    v0, v1, v2 = v_attitude[0], v_attitude[1], v_attitude[2]
    out[1, 0] = (q00 * v0 + q01 * v1 + 0.0 * v2) + (d00 * fd + d01 * td + 0.0 * pd)
    out[1, 1] = (q10 * v0 + q11 * v1 + 0.0 * v2) + (d10 * fd + d11 * td + 0.0 * pd)
    out[1, 2] = (q20 * v0 + 0.0 * v1 + 1.0 * v2) + (d20 * fd + 0.0 * td + 0.0 * pd)


@kernel
def _heading_forces(forces, c, s, local):
    """``H^T F_i`` into ``local`` ``(n, 3)``: the forces ``(n, 3)`` in the heading frame
    ``H = Rz(psi)`` with ``c, s = cos psi, sin psi``."""
    for i in range(forces.shape[0]):
        f0, f1, f2 = forces[i, 0], forces[i, 1], forces[i, 2]
        local[i, 0] = f0 * c + f1 * s + f2 * 0.0
        local[i, 1] = f0 * -s + f1 * c + f2 * 0.0
        local[i, 2] = f0 * 0.0 + f1 * 0.0 + f2 * 1.0


@kernel
def _blend_directions(local, directions, slack_force, hold_slack, out):
    """``d_i = (H^T F_i + s_i d_i_prev) / |...|`` into ``out`` ``(n, 3)`` (``rope_vectors``),
    the previous direction kept where the blend vanishes; ``s_i = slack_force``, or with
    ``hold_slack`` ``s (s / |F_i|)^2`` below it."""
    floor = 1e-6 * max(slack_force, 1e-300)
    for i in range(local.shape[0]):
        l0, l1, l2 = local[i, 0], local[i, 1], local[i, 2]
        weight = slack_force
        if hold_slack:
            ratio = slack_force / max(math.sqrt(l0 * l0 + l1 * l1 + l2 * l2), floor)
            weight = slack_force * max(ratio * ratio, 1.0)
        b0 = l0 + weight * directions[i, 0]
        b1 = l1 + weight * directions[i, 1]
        b2 = l2 + weight * directions[i, 2]
        size = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        if size > 1e-12:
            out[i, 0], out[i, 1], out[i, 2] = b0 / size, b1 / size, b2 / size
        else:
            out[i, 0], out[i, 1], out[i, 2] = directions[i, 0], directions[i, 1], \
                directions[i, 2]


@kernel
def _world_references(position, velocity, rotation, c, s, yaw_rate, omega, acceleration,
                      yaw_acceleration, alpha, tie, value, rate, accel, raw, refs, points):
    """The world references ``refs`` ``(3, n, 3)`` (value, rate, acceleration; the module
    docstring's formulas) from the filtered heading-frame rope vectors ``value``, ``rate``,
    ``accel`` ``(n, 3)``, and the raw (16) points ``xi + R p + H h`` into ``points`` from the
    raw vectors ``raw``. Load: ``position``, ``velocity``, ``rotation`` R, ``c, s`` = cos,
    sin of its yaw, ``yaw_rate``, world ``omega``; commanded ``acceleration``,
    ``yaw_acceleration``, world ``alpha``; ``tie`` the body-frame tie points ``(n, 3)``."""
    w0, w1, w2 = omega[0], omega[1], omega[2]
    a0, a1, a2 = alpha[0], alpha[1], alpha[2]
    for i in range(tie.shape[0]):
        p0, p1, p2 = tie[i, 0], tie[i, 1], tie[i, 2]
        r0 = p0 * rotation[0, 0] + p1 * rotation[0, 1] + p2 * rotation[0, 2]  # R p
        r1 = p0 * rotation[1, 0] + p1 * rotation[1, 1] + p2 * rotation[1, 2]
        r2 = p0 * rotation[2, 0] + p1 * rotation[2, 1] + p2 * rotation[2, 2]
        v0, v1, v2 = value[i, 0], value[i, 1], value[i, 2]
        h0, h1, h2 = v0 * c + v1 * -s + v2 * 0.0, v0 * s + v1 * c + v2 * 0.0, \
            v0 * 0.0 + v1 * 0.0 + v2 * 1.0  # H h_f
        v0, v1, v2 = rate[i, 0], rate[i, 1], rate[i, 2]
        d0, d1, d2 = v0 * c + v1 * -s + v2 * 0.0, v0 * s + v1 * c + v2 * 0.0, \
            v0 * 0.0 + v1 * 0.0 + v2 * 1.0  # H h_f'
        v0, v1, v2 = accel[i, 0], accel[i, 1], accel[i, 2]
        g0, g1, g2 = v0 * c + v1 * -s + v2 * 0.0, v0 * s + v1 * c + v2 * 0.0, \
            v0 * 0.0 + v1 * 0.0 + v2 * 1.0  # H h_f''
        v0, v1, v2 = raw[i, 0], raw[i, 1], raw[i, 2]
        q0, q1, q2 = v0 * c + v1 * -s + v2 * 0.0, v0 * s + v1 * c + v2 * 0.0, \
            v0 * 0.0 + v1 * 0.0 + v2 * 1.0  # H h
        # cross products as the row-vector products v @ [a]_x^T (a x v) and v @ [e3]_x^T
        s0 = r0 * 0.0 + r1 * -w2 + r2 * w1  # w x R p
        s1 = r0 * w2 + r1 * 0.0 + r2 * -w0
        s2 = r0 * -w1 + r1 * w0 + r2 * 0.0
        t0 = yaw_rate * (h0 * 0.0 + h1 * -1.0 + h2 * 0.0)  # psi' e3 x H h_f
        t1 = yaw_rate * (h0 * 1.0 + h1 * 0.0 + h2 * 0.0)
        t2 = yaw_rate * (h0 * 0.0 + h1 * 0.0 + h2 * 0.0)
        x0, x1, x2 = position[0] + r0, position[1] + r1, position[2] + r2
        refs[0, i, 0], refs[0, i, 1], refs[0, i, 2] = x0 + h0, x1 + h1, x2 + h2
        points[i, 0], points[i, 1], points[i, 2] = x0 + q0, x1 + q1, x2 + q2
        refs[1, i, 0] = velocity[0] + s0 + t0 + d0
        refs[1, i, 1] = velocity[1] + s1 + t1 + d1
        refs[1, i, 2] = velocity[2] + s2 + t2 + d2
        e0 = r0 * 0.0 + r1 * -a2 + r2 * a1  # alpha x R p
        e1 = r0 * a2 + r1 * 0.0 + r2 * -a0
        e2 = r0 * -a1 + r1 * a0 + r2 * 0.0
        f0 = s0 * 0.0 + s1 * -w2 + s2 * w1  # w x (w x R p)
        f1 = s0 * w2 + s1 * 0.0 + s2 * -w0
        f2 = s0 * -w1 + s1 * w0 + s2 * 0.0
        u0 = yaw_acceleration * h0 + yaw_rate * t0 + 2.0 * yaw_rate * d0
        u1 = yaw_acceleration * h1 + yaw_rate * t1 + 2.0 * yaw_rate * d1
        u2 = yaw_acceleration * h2 + yaw_rate * t2 + 2.0 * yaw_rate * d2
        y0 = u0 * 0.0 + u1 * -1.0 + u2 * 0.0  # e3 x (psi'' H h_f + psi' turn + 2 psi' H h_f')
        y1 = u0 * 1.0 + u1 * 0.0 + u2 * 0.0
        y2 = u0 * 0.0 + u1 * 0.0 + u2 * 0.0
        refs[2, i, 0] = acceleration[0] + e0 + f0 + y0 + g0
        refs[2, i, 1] = acceleration[1] + e1 + f1 + y1 + g1
        refs[2, i, 2] = acceleration[2] + e2 + f2 + y2 + g2


@kernel
def _sample(load, rotation, v_position, v_attitude, forces, lengths, tie, slack_force,
            hold_slack, directions, filter_coefficients, filter_value, filter_rate, last,
            rates, local, raw, filtered, refs, points):
    """One sample of the generator without a failure transition, in place: the directions
    ``(n, 3)`` blended (``_blend_directions``), the raw vectors ``l_i d_i`` into ``raw``, the
    command filter (its state ``filter_value``, ``filter_rate``; ``filter_coefficients``
    ``(7,)`` = a00, a01, a10, a11, b0, b1, 1 / dt) into ``filtered`` ``(3, n, 3)`` and
    ``last``, then ``refs`` ``(3, n, 3)`` and ``points`` ``(n, 3)``
    (``_world_references``); ``rates`` ``(2, 3)`` and ``local`` ``(n, 3)`` are scratch.
    Returns False when a length is not > 0 or the filter's input is not finite."""
    n = forces.shape[0]
    for i in range(n):
        if not lengths[i] > 0.0:
            return False
    _load_rates(load, v_attitude, rates)
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    _heading_forces(forces, c, s, local)
    _blend_directions(local, directions, slack_force, hold_slack, directions)
    for i in range(n):
        for j in range(3):
            raw[i, j] = lengths[i] * directions[i, j]
    for i in range(n):  # loops, not slice assignments (see dynamics.system_kernel.rk4)
        for j in range(3):
            filtered[0, i, j] = filter_value[i, j]
            filtered[1, i, j] = filter_rate[i, j]
    k = filter_coefficients
    if not _filter_step(filtered[0].reshape(-1), filtered[1].reshape(-1), raw.reshape(-1),
                        k[0], k[1], k[2], k[3], k[4], k[5], k[6], filter_value.reshape(-1),
                        filter_rate.reshape(-1), filtered[2].reshape(-1)):
        return False
    for i in range(n):
        for j in range(3):
            last[i, j] = filtered[0, i, j]
    _world_references(load[0:3], load[6:9], rotation, c, s, rates[0, 2], rates[0], v_position,
                      rates[1, 2], rates[1], tie, filtered[0], filtered[1], filtered[2], raw,
                      refs, points)
    return True


__all__: list[str] = []
