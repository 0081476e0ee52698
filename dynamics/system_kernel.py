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

The kernels take their parameters and buffers in a few arrays of rows (a compiled call costs
per array it is handed), indexed by the row constants below:

- ``body_params`` ``(2, n + 1)``: ``INV_MASS``, ``WIND_MASK`` (1 where the wind acts);
- ``rope_params`` ``(4, n)``: ``REST`` length, ``STIFFNESS``, ``DAMPING`` (elastic ropes;
  zeros for ideal ones), ``MAX_SPEED_SQ`` of the rotors;
- ``inertias`` ``(2, n + 1, 3, 3)``: ``J`` and ``J^-1`` of each body;
- ``held`` ``(9, n + 1)`` (written by ``hold``): ``THRUST``, ``TORQUE`` (3 rows), ``BASE``
  forces (3 rows: gravity, plus ideal ropes'), the elastic ropes' ``STIFF`` and ``DAMP``
  (columns ``0..n-1``, zero where cut);
- ``scratch`` ``(7, 12 (n + 1))``: RK4's stage derivatives, stage and current states, and the
  elastic ropes' forces (``3 n`` values, rope by rope).
"""

from __future__ import annotations

import math

from numba import njit

from squadlift.compiled import callee, kernel

from .ropes import TINY_LENGTH
from .rotations import GIMBAL_TOLERANCE

GIMBAL_BOUND = 1.0 / GIMBAL_TOLERANCE**2
"""``sum_b 1 / cos(theta_b)^2`` below this proves every ``|cos theta_b| >= GIMBAL_TOLERANCE``."""

OK, GIMBAL, NOT_FINITE = 0, 1, 2
"""Return codes of ``rk4``."""

INV_MASS, WIND_MASK = 0, 1
"""Rows of ``body_params``."""
REST, STIFFNESS, DAMPING, MAX_SPEED_SQ = 0, 1, 2, 3
"""Rows of ``rope_params``."""
THRUST, TORQUE, BASE, STIFF, DAMP = 0, 1, 4, 7, 8
"""First rows of each part of ``held``."""

NO_WIND, GUST, TABLE = 0, 1, 2
"""How ``rk4`` gets the wind: none, a Gaussian gust (49) from its parameters, or a table of
the force at each stage time."""


@njit(cache=True, inline="always")
def hold(rotor_speeds_sq, rope_forces, intact, motor, elastic, rope_params, unmix, weight,
         held, held_forces):
    """Digest one sample's input (zero-order hold) into the rows of ``held`` (module
    docstring): the thrust, rotor torque and base forces of every body, the elastic ropes'
    stiffness and damping (zero where cut), and ``held_forces`` ``(n, 3)`` (the ideal ropes'
    forces on the load, cut ropes zeroed). ``weight`` ``(3, n + 1)`` is gravity on every body.
    Rotor speeds squared are clipped into ``[0, w_max^2]``; a quad-rotor without motors gives
    no thrust or torque (21)."""
    n = rotor_speeds_sq.shape[0]
    for r in range(3):
        for b in range(n + 1):
            held[BASE + r, b] = weight[r, b]
            held[TORQUE + r, b] = 0.0
    held[THRUST, 0] = 0.0
    for i in range(n):
        top = rope_params[MAX_SPEED_SQ, i]
        w0 = min(max(rotor_speeds_sq[i, 0], 0.0), top)
        w1 = min(max(rotor_speeds_sq[i, 1], 0.0), top)
        w2 = min(max(rotor_speeds_sq[i, 2], 0.0), top)
        w3 = min(max(rotor_speeds_sq[i, 3], 0.0), top)
        on = motor[i]
        for r in range(4):
            value = (unmix[i, r, 0] * w0 + unmix[i, r, 1] * w1 + unmix[i, r, 2] * w2
                     + unmix[i, r, 3] * w3) * on
            if r == 0:
                held[THRUST, i + 1] = value
            else:
                held[TORQUE + r - 1, i + 1] = value
        if elastic:
            held[STIFF, i] = rope_params[STIFFNESS, i] * intact[i]
            held[DAMP, i] = rope_params[DAMPING, i] * intact[i]
        else:
            for r in range(3):
                f = rope_forces[i, r] * intact[i]
                held_forces[i, r] = f
                held[BASE + r, 0] += f
                held[BASE + r, i + 1] -= f


@callee
def derivative(x, wind_x, wind_y, wind_z, elastic, held, held_forces, rope_params, tie,
               body_params, inertias, rope, out):
    """``dx/dt`` into ``out`` ``(12 (n + 1),)`` at state ``x`` with the held input (``hold``)
    and the wind force ``(wind_x, wind_y, wind_z)`` on each body it acts on; ``rope``
    ``(>= 3 n,)`` is scratch for the elastic ropes' forces. Returns ``GIMBAL`` when a body's
    pitch is within ``GIMBAL_TOLERANCE`` of +-pi/2 (nothing written), else ``OK``."""
    nb = body_params.shape[1]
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
            stretch = length - rope_params[REST, i]
            tension = (held[STIFF, i] * stretch
                       + held[DAMP, i] * ((dx * vx + dy * vy + dz * vz) * inv_length))
            tension = max(tension, 0.0) if stretch > 0.0 else 0.0
            scale = tension * inv_length
            fx, fy, fz = dx * scale, dy * scale, dz * scale
            rope[3 * i], rope[3 * i + 1], rope[3 * i + 2] = fx, fy, fz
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
        fx, fy, fz = held[BASE, b], held[BASE + 1, b], held[BASE + 2, b]
        if b == 0:
            fx += lfx
            fy += lfy
            fz += lfz
            bx, by, bz = tx, ty, tz
        else:
            if elastic:  # the quad-rotor feels the opposite of its rope's pull
                fx -= rope[3 * b - 3]
                fy -= rope[3 * b - 2]
                fz -= rope[3 * b - 1]
            bx, by, bz = held[TORQUE, b], held[TORQUE + 1, b], held[TORQUE + 2, b]
        m = body_params[WIND_MASK, b]
        fx += wind_x * m
        fy += wind_y * m
        fz += wind_z * m
        # thrust u R e3 (19) with NOTES 4
        u = held[THRUST, b]
        stcf = st * cf
        ctcf = ct * cf
        fx += u * (cp * stcf + sp * sf)
        fy += u * (sp * stcf - cp * sf)
        fz += u * ctcf
        out[s], out[s + 1], out[s + 2] = x[s + 6], x[s + 7], x[s + 8]
        out[s + 3], out[s + 4], out[s + 5] = fd, td, pd
        im = body_params[INV_MASS, b]
        out[s + 6], out[s + 7], out[s + 8] = fx * im, fy * im, fz * im
        # omega_b = W eta_dot (NOTES 1)
        stpd = st * pd
        ctsf = ct * sf
        w0 = fd - stpd
        w1 = cf * td + ctsf * pd
        w2 = ctcf * pd - sf * td
        # omega_dot = J^-1 (tau - omega x J omega)   (Newton-Euler form of (5), NOTES 2)
        inertia, inv_inertia = inertias[0, b], inertias[1, b]
        j0 = inertia[0, 0] * w0 + inertia[0, 1] * w1 + inertia[0, 2] * w2
        j1 = inertia[1, 0] * w0 + inertia[1, 1] * w1 + inertia[1, 2] * w2
        j2 = inertia[2, 0] * w0 + inertia[2, 1] * w1 + inertia[2, 2] * w2
        c0 = bx - (w1 * j2 - w2 * j1)
        c1 = by - (w2 * j0 - w0 * j2)
        c2 = bz - (w0 * j1 - w1 * j0)
        a0 = inv_inertia[0, 0] * c0 + inv_inertia[0, 1] * c1 + inv_inertia[0, 2] * c2
        a1 = inv_inertia[1, 0] * c0 + inv_inertia[1, 1] * c1 + inv_inertia[1, 2] * c2
        a2 = inv_inertia[2, 0] * c0 + inv_inertia[2, 1] * c1 + inv_inertia[2, 2] * c2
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


@njit(cache=True, inline="always")
def _wind(kind, tk, h, fraction, k, gust, table):
    """The wind force ``(3,)`` as three floats at ``t = tk + fraction h`` of substep ``k``
    (``fraction`` 0, 1/2 or 1: RK4's stage times, the table's stages ``2 fraction``; a float,
    so that the three stages share one compilation, where constant stage numbers would each
    compile their own)."""
    t = tk + fraction * h
    if kind == GUST:  # (49) with NOTES 6: rho exp(-((t - t_c) / sigma)^2)
        zx = (t - gust[1, 0]) * gust[2, 0]
        zy = (t - gust[1, 1]) * gust[2, 1]
        zz = (t - gust[1, 2]) * gust[2, 2]
        return (gust[0, 0] * math.exp(-(zx * zx)), gust[0, 1] * math.exp(-(zy * zy)),
                gust[0, 2] * math.exp(-(zz * zz)))
    if kind == TABLE:
        stage = int(2.0 * fraction)
        return table[k, stage, 0], table[k, stage, 1], table[k, stage, 2]
    return 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def rk4(t, x, dt, substeps, wind_kind, gust, table, elastic, held, held_forces, rope_params, tie,
        body_params, inertias, scratch, out):
    """``substeps`` classic RK4 steps of ``dt / substeps`` from ``x`` into ``out``, the input
    held (``hold``), the wind at each stage's time, in the rows of ``scratch`` (module
    docstring); ``out`` may be ``x`` (read once, at the start). Returns ``OK``; ``GIMBAL``
    (``out`` holds the stage state that reached it); or ``NOT_FINITE`` (``out`` holds the
    final state)."""
    size = x.shape[0]
    h = dt / substeps
    stage, cur, rope = scratch[4], scratch[5], scratch[6]
    for j in range(size):
        cur[j] = x[j]
    for k in range(substeps):
        tk = t + k * h
        # the four stages in one loop, so that the derivative and the wind are compiled
        # into one call site each: stage s evaluates at ``src`` (cur, then the stage state)
        # into ``scratch[s]``, at the time fraction 0, 1/2, 1/2, 1 of the step
        for s in range(4):
            src = cur if s == 0 else stage
            fraction = 0.0 if s == 0 else (1.0 if s == 3 else 0.5)
            wx, wy, wz = _wind(wind_kind, tk, h, fraction, k, gust, table)
            if derivative(src, wx, wy, wz, elastic, held, held_forces, rope_params, tie,
                          body_params, inertias, rope, scratch[s]) != OK:
                for j in range(size):  # a loop: a slice assignment compiles numba's
                    # shape-error formatting (seconds of first-run compilation)
                    out[j] = src[j]
                return GIMBAL
            if s < 3:
                ks, step = scratch[s], (0.5 * h if s < 2 else h)
                for j in range(size):
                    stage[j] = cur[j] + step * ks[j]
        k1, k2, k3, k4 = scratch[0], scratch[1], scratch[2], scratch[3]
        for j in range(size):
            cur[j] = cur[j] + (h / 6.0) * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
    for j in range(size):
        out[j] = cur[j]
    for j in range(size):
        if not math.isfinite(cur[j]):
            return NOT_FINITE
    return OK


@kernel
def advance(rotor_speeds_sq, rope_forces, intact, motor, unmix, weight, t, x, dt, substeps,
            wind_kind, gust, table, elastic, held, held_forces, rope_params, tie, body_params,
            inertias, scratch, out):
    """``hold`` then ``rk4`` in one compiled call (each argument handed once): one step of
    the plant from one sample's input. Returns ``rk4``'s code."""
    hold(rotor_speeds_sq, rope_forces, intact, motor, elastic, rope_params, unmix, weight,
         held, held_forces)
    return rk4(t, x, dt, substeps, wind_kind, gust, table, elastic, held, held_forces,
               rope_params, tie, body_params, inertias, scratch, out)
