"""The compiled per-sample steps of ``control.quad.QuadController`` (vectorised over the ``n``
quad-rotors, writing into the controller's buffers): the trigonometry of the Euler angles,
the errors (24) and pseudo-controls (26), (31), the attitude command of NOTES 4, the body
torque (32) with NOTES 1-2, and the mixer (22) with its prioritised saturation."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dynamics.rotations import GIMBAL_TOLERANCE

_TWO_PI = 2.0 * math.pi


@njit(cache=True)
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


@njit(cache=True)
def _pd_errors(ref, value, ref_rate, rate, ref_acceleration, kp, kd, wrap, errors, inputs,
               v_hat):
    """Errors (24) ``e = (ref - value, ref_rate - rate)`` into ``errors`` ``(n, 6)`` (the angle
    error wrapped into [-pi, pi) when ``wrap``), the pseudo-control before the adaptive term
    ``v_hat = ref_acceleration + k_p e + k_d e_dot`` (26), (31) into ``v_hat`` ``(n, 3)``, and
    the adaptive element's inputs ``(v_hat, rate)`` into ``inputs`` ``(n, 6)``."""
    for i in range(ref.shape[0]):
        for c in range(3):
            e = ref[i, c] - value[i, c]
            if wrap:
                e = np.remainder(e + math.pi, _TWO_PI) - math.pi
            e_dot = ref_rate[i, c] - rate[i, c]
            errors[i, c] = e
            errors[i, 3 + c] = e_dot
            v = ref_acceleration[i, c] + (kp[c] * e + kd[c] * e_dot)
            v_hat[i, c] = v
            inputs[i, c] = v
            inputs[i, 3 + c] = rate[i, c]


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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
    share = np.empty(4)
    for i in range(n):
        base = min(max(thrust[i] * thrust_share, 0.0), top)
        for r in range(4):
            speeds[i, r] = base
        for phase in range(2):
            for r in range(4):
                if phase == 0:
                    share[r] = torque[i, 0] * mix_t[1, r] + torque[i, 1] * mix_t[2, r]
                else:
                    share[r] = torque[i, 2] * mix_t[3, r]
            # room of each rotor along its share: up to the top if the share raises it, down
            # to zero if it lowers it; a zero share leaves it free
            fit = 1.0
            for r in range(4):
                if share[r] > 0.0:
                    room = (top - speeds[i, r]) / share[r]
                elif share[r] < 0.0:
                    room = speeds[i, r] / -share[r]
                else:
                    continue
                if room < fit:
                    fit = room
            fit = max(fit, 0.0)
            for r in range(4):  # rounding stays in
                speeds[i, r] = min(max(speeds[i, r] + fit * share[r], 0.0), top)
            if phase == 0:
                scale[i, 0] = scale[i, 1] = fit
            else:
                scale[i, 2] = fit


__all__: list[str] = []
