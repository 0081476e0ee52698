"""The coupled system's right-hand side and RK4 step, compiled with numba (``njit``, cached on
disk). ``CoupledSystem`` (dynamics.system) validates its inputs and calls these; they are the
ONE implementation of the equations (with ``NUMBA_DISABLE_JIT=1`` they run as plain Python).

Bodies are numbered ``b = 0`` (the load) and ``b = i + 1`` (quad-rotor ``i``); the state holds
each body's ``[xi, eta, xi_dot, eta_dot]`` (12 values) in turn. Per body:

    m xi_ddot = gravity + rope forces + wind + u R e3                       (5), (19), NOTES 4
    omega = W eta_dot,  omega_dot = J^-1 (tau_b - omega x J omega)          (5), (19), NOTES 1-2
    eta_ddot = W^-1 (omega_dot - W_dot eta_dot)

the rope forces being the load's ``sum_i F_i`` with body torque ``sum_i p_i x (R^T F_i)``
(10) and each quad-rotor's ``-F_i``; the rotors give ``(u, tau_b) = unmix @ w^2`` (21).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .ropes import TINY_LENGTH
from .rotations import GIMBAL_TOLERANCE

GIMBAL_BOUND = 1.0 / GIMBAL_TOLERANCE**2
"""``sum_b 1 / cos(theta_b)^2`` below this proves every ``|cos theta_b| >= GIMBAL_TOLERANCE``."""

OK, GIMBAL, NOT_FINITE = 0, 1, 2
"""Return codes of ``rk4``."""

NO_WIND, GUST, TABLE = 0, 1, 2
"""How ``rk4`` gets the wind: none, a Gaussian gust (49) from its parameters, or a table of
the force at each stage time."""


@njit(cache=True)
def hold(rotor_speeds_sq, rope_forces, intact, motor, elastic, max_speed_sq, unmix, weight,
         stiffness, damping, thrust, torque, base, held_forces, stiff, damp):
    """Digest one sample's input (zero-order hold) into ``thrust`` ``(n + 1,)``, rotor
    ``torque`` ``(3, n + 1)``, ``base`` forces ``(3, n + 1)`` (gravity, plus ideal ropes'),
    ``held_forces`` ``(n, 3)`` (the ideal ropes' forces on the load, cut ropes zeroed), and the
    elastic ropes' ``stiff``, ``damp`` ``(n,)`` (zero where cut). Rotor speeds squared are
    clipped into ``[0, w_max^2]``; a quad-rotor without motors gives no thrust or torque (21)."""
    n = rotor_speeds_sq.shape[0]
    for r in range(3):
        for b in range(n + 1):
            base[r, b] = weight[r, b]
            torque[r, b] = 0.0
    thrust[0] = 0.0
    for i in range(n):
        top = max_speed_sq[i]
        w0 = min(max(rotor_speeds_sq[i, 0], 0.0), top)
        w1 = min(max(rotor_speeds_sq[i, 1], 0.0), top)
        w2 = min(max(rotor_speeds_sq[i, 2], 0.0), top)
        w3 = min(max(rotor_speeds_sq[i, 3], 0.0), top)
        on = motor[i]
        for r in range(4):
            value = (unmix[i, r, 0] * w0 + unmix[i, r, 1] * w1 + unmix[i, r, 2] * w2
                     + unmix[i, r, 3] * w3) * on
            if r == 0:
                thrust[i + 1] = value
            else:
                torque[r - 1, i + 1] = value
        if elastic:
            stiff[i] = stiffness[i] * intact[i]
            damp[i] = damping[i] * intact[i]
        else:
            for r in range(3):
                f = rope_forces[i, r] * intact[i]
                held_forces[i, r] = f
                base[r, 0] += f
                base[r, i + 1] -= f


@njit(cache=True)
def derivative(x, wind_x, wind_y, wind_z, elastic, thrust, torque, base, held_forces, stiff,
               damp, rest, tie, inv_mass, inertia, inv_inertia, wind_mask, out):
    """``dx/dt`` into ``out`` ``(12 (n + 1),)`` at state ``x`` with the held input (``hold``)
    and the wind force ``(wind_x, wind_y, wind_z)`` on each body it acts on. Returns ``GIMBAL``
    when a body's pitch is within ``GIMBAL_TOLERANCE`` of +-pi/2 (nothing written), else ``OK``."""
    nb = inv_mass.shape[0]
    n = nb - 1
    bound = 0.0
    for b in range(nb):
        ct = math.cos(x[12 * b + 4])
        bound += 1.0 / (ct * ct)
    if bound >= GIMBAL_BOUND:  # the cheap test failed: look at each body
        for b in range(nb):
            if abs(math.cos(x[12 * b + 4])) < GIMBAL_TOLERANCE:
                return GIMBAL
    # the load's R = Rz Ry Rx (NOTES 1)
    lf, lt, lp = x[3], x[4], x[5]
    lcf, lsf, lct, lst = math.cos(lf), math.sin(lf), math.cos(lt), math.sin(lt)
    lcp, lsp = math.cos(lp), math.sin(lp)
    r00, r10, r20 = lcp * lct, lsp * lct, -lst
    r01, r11, r21 = lcp * lst * lsf - lsp * lcf, lsp * lst * lsf + lcp * lcf, lct * lsf
    r02, r12, r22 = lcp * lst * lcf + lsp * lsf, lsp * lst * lcf - lcp * lsf, lct * lcf
    # forces and load torque of the ropes (10): ideal ones are in base already
    lfx, lfy, lfz = 0.0, 0.0, 0.0  # rope forces on the load (elastic)
    rope = np.empty((n, 3))
    tx, ty, tz = 0.0, 0.0, 0.0  # body torque sum_i p_i x (R^T F_i)
    for i in range(n):
        px, py, pz = tie[i, 0], tie[i, 1], tie[i, 2]
        if elastic:
            ld, ltd, lpd = x[9], x[10], x[11]
            # world angular velocity Q eta_dot of the load
            wx = lct * lcp * ld - lsp * ltd
            wy = lct * lsp * ld + lcp * ltd
            wz = lpd - lst * ld
            ax = r00 * px + r01 * py + r02 * pz  # R p_i
            ay = r10 * px + r11 * py + r12 * pz
            az = r20 * px + r21 * py + r22 * pz
            q = 12 * (i + 1)
            dx = x[q] - (x[0] + ax)  # tie point -> quad-rotor
            dy = x[q + 1] - (x[1] + ay)
            dz = x[q + 2] - (x[2] + az)
            vx = x[q + 6] - (x[6] + (wy * az - wz * ay))
            vy = x[q + 7] - (x[7] + (wz * ax - wx * az))
            vz = x[q + 8] - (x[8] + (wx * ay - wy * ax))
            length = math.sqrt(max(dx * dx + dy * dy + dz * dz, TINY_LENGTH * TINY_LENGTH))
            inv_length = 1.0 / length
            stretch = length - rest[i]
            tension = stiff[i] * stretch + damp[i] * ((dx * vx + dy * vy + dz * vz) * inv_length)
            tension = max(tension, 0.0) if stretch > 0.0 else 0.0
            scale = tension * inv_length
            fx, fy, fz = dx * scale, dy * scale, dz * scale
            rope[i, 0], rope[i, 1], rope[i, 2] = fx, fy, fz
            lfx += fx
            lfy += fy
            lfz += fz
        else:
            fx, fy, fz = held_forces[i, 0], held_forces[i, 1], held_forces[i, 2]
        gx = r00 * fx + r10 * fy + r20 * fz  # R^T F_i
        gy = r01 * fx + r11 * fy + r21 * fz
        gz = r02 * fx + r12 * fy + r22 * fz
        tx += py * gz - pz * gy
        ty += pz * gx - px * gz
        tz += px * gy - py * gx
    for b in range(nb):
        s = 12 * b
        phi, theta, psi = x[s + 3], x[s + 4], x[s + 5]
        fd, td, pd = x[s + 9], x[s + 10], x[s + 11]
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        fx, fy, fz = base[0, b], base[1, b], base[2, b]
        if b == 0:
            fx += lfx
            fy += lfy
            fz += lfz
            bx, by, bz = tx, ty, tz
        else:
            if elastic:  # the quad-rotor feels the opposite of its rope's pull
                fx -= rope[b - 1, 0]
                fy -= rope[b - 1, 1]
                fz -= rope[b - 1, 2]
            bx, by, bz = torque[0, b], torque[1, b], torque[2, b]
        m = wind_mask[b]
        fx += wind_x * m
        fy += wind_y * m
        fz += wind_z * m
        # thrust u R e3 (19) with NOTES 4
        u = thrust[b]
        stcf = st * cf
        ctcf = ct * cf
        fx += u * (cp * stcf + sp * sf)
        fy += u * (sp * stcf - cp * sf)
        fz += u * ctcf
        out[s], out[s + 1], out[s + 2] = x[s + 6], x[s + 7], x[s + 8]
        out[s + 3], out[s + 4], out[s + 5] = fd, td, pd
        im = inv_mass[b]
        out[s + 6], out[s + 7], out[s + 8] = fx * im, fy * im, fz * im
        # omega_b = W eta_dot (NOTES 1)
        stpd = st * pd
        ctsf = ct * sf
        w0 = fd - stpd
        w1 = cf * td + ctsf * pd
        w2 = ctcf * pd - sf * td
        # omega_dot = J^-1 (tau - omega x J omega)   (Newton-Euler form of (5), NOTES 2)
        j0 = inertia[b, 0, 0] * w0 + inertia[b, 0, 1] * w1 + inertia[b, 0, 2] * w2
        j1 = inertia[b, 1, 0] * w0 + inertia[b, 1, 1] * w1 + inertia[b, 1, 2] * w2
        j2 = inertia[b, 2, 0] * w0 + inertia[b, 2, 1] * w1 + inertia[b, 2, 2] * w2
        c0 = bx - (w1 * j2 - w2 * j1)
        c1 = by - (w2 * j0 - w0 * j2)
        c2 = bz - (w0 * j1 - w1 * j0)
        a0 = inv_inertia[b, 0, 0] * c0 + inv_inertia[b, 0, 1] * c1 + inv_inertia[b, 0, 2] * c2
        a1 = inv_inertia[b, 1, 0] * c0 + inv_inertia[b, 1, 1] * c1 + inv_inertia[b, 1, 2] * c2
        a2 = inv_inertia[b, 2, 0] * c0 + inv_inertia[b, 2, 1] * c1 + inv_inertia[b, 2, 2] * c2
        # b = omega_dot - W_dot eta_dot
        fp = fd * pd
        g = td * (fd + stpd)
        b0 = a0 + ct * (td * pd)
        b1 = a1 + sf * g - ctcf * fp
        b2 = a2 + cf * g + ctsf * fp
        # eta_ddot = W^-1 b = (b0 + tan(theta) m, cf b1 - sf b2, m / ct), m = sf b1 + cf b2
        mm = sf * b1 + cf * b2
        out[s + 10] = cf * b1 - sf * b2
        out[s + 11] = mm * (1.0 / ct)
        out[s + 9] = b0 + st * out[s + 11]
    return OK


@njit(cache=True)
def _wind(kind, t, k, stage, gust, table):
    """The wind force ``(3,)`` as three floats at time ``t`` (stage ``stage`` of substep ``k``)."""
    if kind == GUST:  # (49) with NOTES 6: rho exp(-((t - t_c) / sigma)^2)
        zx = (t - gust[1, 0]) * gust[2, 0]
        zy = (t - gust[1, 1]) * gust[2, 1]
        zz = (t - gust[1, 2]) * gust[2, 2]
        return (gust[0, 0] * math.exp(-(zx * zx)), gust[0, 1] * math.exp(-(zy * zy)),
                gust[0, 2] * math.exp(-(zz * zz)))
    if kind == TABLE:
        return table[k, stage, 0], table[k, stage, 1], table[k, stage, 2]
    return 0.0, 0.0, 0.0


@njit(cache=True)
def rk4(t, x, dt, substeps, wind_kind, gust, table, elastic, thrust, torque, base,
        held_forces, stiff, damp, rest, tie, inv_mass, inertia, inv_inertia, wind_mask, out):
    """``substeps`` classic RK4 steps of ``dt / substeps`` from ``x`` into ``out``, the input
    held (``hold``), the wind at each stage's time. Returns ``OK``; ``GIMBAL`` (``out`` holds
    the stage state that reached it); or ``NOT_FINITE`` (``out`` holds the final state)."""
    size = x.shape[0]
    h = dt / substeps
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    stage = np.empty(size)
    cur = x.copy()
    for k in range(substeps):
        tk = t + k * h
        wx, wy, wz = _wind(wind_kind, tk, k, 0, gust, table)
        if derivative(cur, wx, wy, wz, elastic, thrust, torque, base, held_forces, stiff, damp,
                      rest, tie, inv_mass, inertia, inv_inertia, wind_mask, k1) != OK:
            for j in range(size):  # a loop: a slice assignment compiles numba's shape-error
                # formatting (seconds of first-run compilation)
                out[j] = cur[j]
            return GIMBAL
        for j in range(size):
            stage[j] = cur[j] + (0.5 * h) * k1[j]
        wx, wy, wz = _wind(wind_kind, tk + 0.5 * h, k, 1, gust, table)
        if derivative(stage, wx, wy, wz, elastic, thrust, torque, base, held_forces, stiff,
                      damp, rest, tie, inv_mass, inertia, inv_inertia, wind_mask, k2) != OK:
            for j in range(size):
                out[j] = stage[j]
            return GIMBAL
        for j in range(size):
            stage[j] = cur[j] + (0.5 * h) * k2[j]
        if derivative(stage, wx, wy, wz, elastic, thrust, torque, base, held_forces, stiff,
                      damp, rest, tie, inv_mass, inertia, inv_inertia, wind_mask, k3) != OK:
            for j in range(size):
                out[j] = stage[j]
            return GIMBAL
        for j in range(size):
            stage[j] = cur[j] + h * k3[j]
        wx, wy, wz = _wind(wind_kind, tk + h, k, 2, gust, table)
        if derivative(stage, wx, wy, wz, elastic, thrust, torque, base, held_forces, stiff,
                      damp, rest, tie, inv_mass, inertia, inv_inertia, wind_mask, k4) != OK:
            for j in range(size):
                out[j] = stage[j]
            return GIMBAL
        for j in range(size):
            cur[j] = cur[j] + (h / 6.0) * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
    for j in range(size):
        out[j] = cur[j]
    for j in range(size):
        if not math.isfinite(cur[j]):
            return NOT_FINITE
    return OK

