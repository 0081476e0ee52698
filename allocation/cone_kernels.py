"""Each rope's inscribed cone and its SOC(3) rows, compiled (numba ``njit``, cached on disk).

- ``inscribed_axes``: the closed form of ``allocation.cones.inscribed_cones`` (which
  documents it and raises when no cone fits);
- ``inscribed_gains``: those cones as the rows ``G_i`` of ``allocation.socp_data``
  (``inscribed_rows`` documents the frame), and ``inscribed_cone_gains`` both in one call;
- ``tangent_gains``: the tangent cones of (12) along given directions
  (``socp_data.tangent_rows``);
- ``perpendicular``, ``tangent_parts`` and ``turned_share``: the parts of forces
  perpendicular to the ``a_i``, where ``socp_data.linearization`` and
  ``socp_penalty.predicted_decrease`` read them.

One implementation: with ``NUMBA_DISABLE_JIT=1`` the same functions run as Python.
"""

from __future__ import annotations

import math

from squadlift.compiled import kernel

LEAN_FLOOR = 1e-9
"""Below this horizontal part of a cone's unit axis, the axis counts as vertical: the frame of
``allocation.cones.cone_generators`` (and of the qp's faces) then starts from ``e1``."""


@kernel
def inscribed_axes(axes, norms, radius, margin, rotation, out_axes, out_gamma):
    """Unit axes ``out_axes`` ``(n, 3)`` and half-angles ``out_gamma`` ``(n,)`` of the
    largest circular cone inside each rope's feasible set, shrunk by ``margin``; ``axes``
    ``(n, 3)`` are the ``a_i``, ``norms`` ``(n,)`` their sizes. Returns the rope of the
    narrowest cone when it is not wider than 1e-9 rad, else -1."""
    half_pi = 0.5 * math.pi
    worst, narrowest = math.inf, -1
    for i in range(axes.shape[0]):
        ax, ay, az = axes[i, 0], axes[i, 1], axes[i, 2]
        norm = norms[i]
        uz = az / norm  # the upward nappe axis u = -a/|a| (or +a/|a| when a_z > 0)
        delta = math.acos(min(abs(uz), 1.0))
        beta = math.asin(min(radius / norm, 1.0))
        # l1 and l3 fall with the same slope, so min(l1, l3) = c0 - theta; the rising l2
        # meets it at theta* = (c0 - delta + beta) / 2
        c0 = min(half_pi, math.pi - delta - beta)
        theta = min(max(0.5 * (c0 - delta + beta), 0.0), half_pi)
        gamma = min(c0 - theta, theta + delta - beta) - margin
        out_gamma[i] = gamma
        if gamma < worst:
            worst, narrowest = gamma, i
        horizontal = math.hypot(ax, ay)
        if horizontal < 1e-12 * norm:
            # u vertical: any direction will do, take the outward one (the load's x axis
            # when the tie point is on the sphere's axis)
            wx, wy = ax, ay
            size = math.sqrt(wx * wx + wy * wy)
            if size < 1e-12:
                wx, wy = rotation[0, 0], rotation[1, 0]
                size = math.sqrt(wx * wx + wy * wy)
                if size < 1e-9:
                    wx, wy, size = 1.0, 0.0, 1.0
            wx, wy = wx / size, wy / size
        else:
            # lean away from u: along +a_h where u = -a/|a| (a_z <= 0), -a_h otherwise
            sign = (1.0 if uz <= 0.0 else -1.0) / max(horizontal, 1e-300)
            wx, wy = sign * ax, sign * ay
        s, c = math.sin(theta), math.cos(theta)
        out_axes[i, 0] = s * wx
        out_axes[i, 1] = s * wy
        out_axes[i, 2] = c
    return narrowest if worst <= 1e-9 else -1


@kernel
def inscribed_gains(cone_axes, half_angles, gains):
    """``G_i`` ``(n, 3, 3)`` of ``|F| cos(gamma) <= d . F``: ``[sin(gamma) d; cos(gamma)
    b1; cos(gamma) b2]`` with ``h`` the unit horizontal part of ``d`` (``e1`` when ``d`` is
    vertical), ``b1 = e3 x h`` and ``b2 = d_z h - |d_h| e3``."""
    for i in range(cone_axes.shape[0]):
        dx, dy, dz = cone_axes[i, 0], cone_axes[i, 1], cone_axes[i, 2]
        sin_g, cos_g = math.sin(half_angles[i]), math.cos(half_angles[i])
        gains[i, 0, 0], gains[i, 0, 1], gains[i, 0, 2] = sin_g * dx, sin_g * dy, sin_g * dz
        rho2 = dx * dx + dy * dy
        if rho2 > 1e-24:
            k = cos_g / math.sqrt(rho2)  # cos(gamma) / |d_h|, so that k d_h = cos(gamma) h
            gains[i, 1, 0], gains[i, 1, 1], gains[i, 1, 2] = -k * dy, k * dx, 0.0
            gains[i, 2, 0], gains[i, 2, 1], gains[i, 2, 2] = k * dz * dx, k * dz * dy, -k * rho2
        else:  # d vertical: h = e1
            gains[i, 1, 0], gains[i, 1, 1], gains[i, 1, 2] = 0.0, cos_g, 0.0
            gains[i, 2, 0], gains[i, 2, 1], gains[i, 2, 2] = cos_g * dz, 0.0, 0.0


@kernel
def inscribed_cone_gains(axes, norms, radius, margin, rotation, out_axes, out_gamma, gains):
    """``inscribed_axes`` then ``inscribed_gains`` of its cones into ``gains`` ``(n, 3,
    3)`` (written only when every cone fits); returns ``inscribed_axes``'s answer."""
    bad = inscribed_axes(axes, norms, radius, margin, rotation, out_axes, out_gamma)
    if bad < 0:
        inscribed_gains(out_axes, out_gamma, gains)
    return bad


@kernel
def tangent_gains(axes, norms, slack, radius, directions, gains):
    """``G_i = [k w_i; a_hat_i; a_hat_i x w_i]`` ``(n, 3, 3)``, ``k = sqrt(c_i) / r``, of the
    tangent cones of (12) along the unit ``directions`` ``w`` ``(n, 3)``; ``axes``
    ``(n, 3)``, ``norms`` and ``slack`` ``(n,)`` are the ``a_i``, ``|a_i|``, ``c_i``."""
    for i in range(axes.shape[0]):
        norm = norms[i]
        ux, uy, uz = axes[i, 0] / norm, axes[i, 1] / norm, axes[i, 2] / norm
        wx, wy, wz = directions[i, 0], directions[i, 1], directions[i, 2]
        k = math.sqrt(slack[i]) / radius
        gains[i, 0, 0], gains[i, 0, 1], gains[i, 0, 2] = k * wx, k * wy, k * wz
        gains[i, 1, 0], gains[i, 1, 1], gains[i, 1, 2] = ux, uy, uz
        gains[i, 2, 0] = uy * wz - uz * wy
        gains[i, 2, 1] = uz * wx - ux * wz
        gains[i, 2, 2] = ux * wy - uy * wx


@kernel
def perpendicular(vectors, axes, norms, perp, size):
    """The parts ``perp`` ``(n, 3)`` of ``vectors`` ``(n, 3)`` perpendicular to each
    ``a_i`` (``axes`` ``(n, 3)``, ``norms`` ``(n,)``) and their sizes ``size`` ``(n,)``."""
    for i in range(vectors.shape[0]):
        norm = norms[i]
        ux, uy, uz = axes[i, 0] / norm, axes[i, 1] / norm, axes[i, 2] / norm
        vx, vy, vz = vectors[i, 0], vectors[i, 1], vectors[i, 2]
        dot = vx * ux + vy * uy + vz * uz
        px, py, pz = vx - dot * ux, vy - dot * uy, vz - dot * uz
        perp[i, 0], perp[i, 1], perp[i, 2] = px, py, pz
        size[i] = math.sqrt(px * px + py * py + pz * pz)


@kernel
def tangent_parts(points, axes, norms, slack_force, floor, perp, size, mags, taut,
                  directions):
    """``perpendicular`` of the forces ``points`` ``(n, 3)``, their sizes ``mags`` and
    ``taut`` ``(n,)``: at least ``slack_force`` N and not within ``floor`` of their size
    along ``a_i``. Returns whether every rope is taut; only then are the unit
    perpendicular parts ``perp_i / size_i`` written into ``directions`` ``(n, 3)``."""
    perpendicular(points, axes, norms, perp, size)
    every = True
    for i in range(points.shape[0]):
        mags[i] = math.sqrt(points[i, 0] ** 2 + points[i, 1] ** 2 + points[i, 2] ** 2)
        taut[i] = mags[i] >= slack_force and size[i] > floor * mags[i]
        every = every and taut[i]
    if every:
        for i in range(points.shape[0]):
            for j in range(3):
                directions[i, j] = perp[i, j] / size[i]
    return every


@kernel
def turned_share(axes, norms, mask, forces, directions, slack_force, slack):
    """``sum |F_i| (1 - w_i . w_i') / sum |F_i|`` over the taut ropes in service (``w_i``
    the ``directions``, ``w_i'`` the unit part of ``F_i`` perpendicular to ``a_i``; the sum
    below over every rope in service), 0 when none is taut or no rope pulls; ``slack``
    ``(n,)`` gets the ropes in service that are not taut (weaker than ``slack_force`` N, or
    along ``a_i``). Returns the share and whether any rope is slack."""
    total = 0.0
    weighted = 0.0
    taut_any = False
    slack_any = False
    for i in range(forces.shape[0]):
        norm = norms[i]
        ux, uy, uz = axes[i, 0] / norm, axes[i, 1] / norm, axes[i, 2] / norm
        fx, fy, fz = forces[i, 0], forces[i, 1], forces[i, 2]
        dot = fx * ux + fy * uy + fz * uz
        px, py, pz = fx - dot * ux, fy - dot * uy, fz - dot * uz
        size = math.sqrt(px * px + py * py + pz * pz)
        mag = math.sqrt(fx * fx + fy * fy + fz * fz)
        taut = mask[i] and mag >= slack_force and size > 0.0
        slack[i] = mask[i] and not taut
        slack_any = slack_any or slack[i]
        if mask[i]:
            total += mag
        if taut:
            taut_any = True
            cos = (directions[i, 0] * px + directions[i, 1] * py + directions[i, 2] * pz) / size
            weighted += mag * (1.0 - cos)
    if total <= 0.0 or not taut_any:
        return 0.0, slack_any
    return weighted / total, slack_any


__all__ = ["inscribed_axes", "inscribed_cone_gains", "inscribed_gains", "perpendicular",
           "tangent_gains", "tangent_parts", "turned_share"]
