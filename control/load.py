"""The load's tracking controller (6)-(9), with the corrections of NOTES sections 1-2.

Errors (6) ``e_xi = xi_r - xi``, ``e_eta = eta_r - eta`` (the angle error wrapped to (-pi, pi]),
stable error dynamics (7), pseudo-controls (9):

    v_xi  = xi_r_ddot  + k_d^xi  e_xi_dot  + k_p^xi  e_xi                      (9)
    v_eta = eta_r_ddot + k_d^eta e_eta_dot + k_p^eta e_eta

and the feedback-linearising wrench that makes (5) the double integrator (8) for the MODEL:

    f       = m (v_xi + g e3) - f_ext                    (9), f_0 = -m g e3 moved across
    tau_eta = J_eta v_eta + C(eta, eta_dot)             (9) with NOTES 1-2 (J_eta = W^T J W)
    tau_w   = Q^-T tau_eta                               NOTES 2: what (10) allocates

``f_ext`` is an optional known external force on the load (feed-forward, default zero).
Computed without inverting a rate map: with ``omega = W eta_dot`` (body rate),

    tau_b = J (W v_eta + W_dot eta_dot) + omega x (J omega),   tau_eta = W^T tau_b,
    tau_w = Q^-T W^T tau_b = R tau_b          (W = R^T Q, so Q^-T W^T = R)

which is the same vector (``tests/test_control_load.py`` pins it against ``RigidBody``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics.errors import GimbalLockError, ModelError
from dynamics.rigid_body import RigidBody
from dynamics.rotations import GIMBAL_TOLERANCE
from dynamics.validation import finite_array
from squadlift.compiled import kernel

from .trajectory import LoadReference

_TWO_PI = 2.0 * math.pi


def gain_vector(field: str, value: object) -> np.ndarray:
    """A gain as a read-only ``(3,)`` array: a number > 0 or three of them (``ModelError``)."""
    if isinstance(value, bool):
        raise ModelError(field, value, "must be a number > 0 or three of them, not a bool")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(field, value, "is not numeric") from exc
    if arr.shape not in ((), (3,)):
        raise ModelError(field, value, f"has shape {arr.shape}, expected () or (3,)")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ModelError(field, value, "must be finite and > 0")
    out = np.array(np.broadcast_to(arr, (3,)))
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class LoadGains:
    """PD gains of (7), (9): each a number > 0 or ``(3,)`` of them (per axis / per angle).

    The paper does not give the load-loop gains (NOTES 6): the scenario chooses them. Stored
    as read-only ``(3,)`` arrays.
    """

    kp_position: np.ndarray | float
    kd_position: np.ndarray | float
    kp_attitude: np.ndarray | float
    kd_attitude: np.ndarray | float

    def __post_init__(self) -> None:
        for name in ("kp_position", "kd_position", "kp_attitude", "kd_attitude"):
            object.__setattr__(self, name, gain_vector(f"load_gains.{name}", getattr(self, name)))


@dataclass(frozen=True, slots=True)
class LoadCommand:
    """The load controller's output at one sample, each ``(3,)``.

    ``force`` f (world, N) and ``torque`` tau_w (WORLD frame, N m, about the centre of mass:
    what the allocation (10) takes); ``torque_eta`` the generalised torque tau_eta;
    ``v_position``, ``v_attitude`` the pseudo-controls (9); ``position_error`` e_xi and
    ``attitude_error`` e_eta (6).
    """

    force: np.ndarray
    torque: np.ndarray
    torque_eta: np.ndarray
    v_position: np.ndarray
    v_attitude: np.ndarray
    position_error: np.ndarray
    attitude_error: np.ndarray


class LoadController:
    """(6)-(9) for the load MODEL ``model`` (its mass and inertia may differ from the plant's).

    Stateless apart from its parameters; ``reset()`` exists for symmetry with the others.
    """

    def __init__(self, model: RigidBody, gains: LoadGains):
        if not isinstance(model, RigidBody):
            raise ModelError("load_controller.model", model, "must be a RigidBody")
        if not isinstance(gains, LoadGains):
            raise ModelError("load_controller.gains", gains, "must be a LoadGains")
        self.model = model
        self.gains = gains
        self._mass, self._gravity = float(model.mass), float(model.gravity)
        self._inertia = np.array(model.inertia, dtype=float)
        self._kp_p, self._kd_p = gains.kp_position, gains.kd_position
        self._kp_a, self._kd_a = gains.kp_attitude, gains.kd_attitude
        self._gains = np.stack([self._kp_p, self._kd_p, self._kp_a, self._kd_a])

    def reset(self) -> None:
        """Nothing to reset: the load law keeps no internal state."""

    def wrench(self, position: np.ndarray, attitude: np.ndarray, velocity: np.ndarray,
               rates: np.ndarray, reference: LoadReference,
               external_force: np.ndarray | None = None) -> LoadCommand:
        """The wrench that tracks ``reference`` (6)-(9). State: world ``position``, Euler
        ``attitude``, ``velocity``, Euler ``rates``, each ``(3,)``; ``external_force`` ``(3,)``
        a known force on the load to subtract (feed-forward). Raises ``ModelError`` on bad
        input, ``GimbalLockError`` at |cos theta| < GIMBAL_TOLERANCE."""
        if not isinstance(reference, LoadReference):
            raise ModelError("load_controller.reference", reference, "must be a LoadReference")
        xi, eta, xi_dot, eta_dot = _states(position, attitude, velocity, rates)
        out = np.empty((10, 3))  # f, tau_w, tau_eta, v_xi, v_eta, e_xi, e_eta, R
        self.fill(np.concatenate([xi, eta, xi_dot, eta_dot]),
                  np.stack([reference.position, reference.velocity, reference.acceleration,
                            reference.attitude, reference.rate, reference.rate_dot]), out)
        force, tau_w, tau_eta, v_xi, v_eta, e_xi, e_eta = out[:7]
        if external_force is not None:
            force -= finite_array("load_controller.external_force", external_force, (3,))
        return LoadCommand(force, tau_w, tau_eta, v_xi, v_eta, e_xi, e_eta)

    def fill(self, load: np.ndarray, reference: np.ndarray, out: np.ndarray) -> float:
        """``wrench`` for a closed loop, one compiled call on arrays it does not check.

        Parameters
        ----------
        load : (12,)
            The load's ``[xi, eta, xi_dot, eta_dot]`` (float64, finite).
        reference : (6, 3)
            Rows position, velocity, acceleration, attitude, rate, rate_dot (as
            ``LoadReference``'s fields).
        out : (10, 3)
            Written: the rows ``f``, ``tau_w``, ``tau_eta``, ``v_xi``, ``v_eta``, ``e_xi``,
            ``e_eta`` (as ``LoadCommand``'s fields), then the load's rotation ``R(eta)``
            (3 rows, ``dynamics.rotations.rotation``).

        Returns
        -------
        float
            The position error ``|e_xi|`` (m; NaN for a non-finite state).

        Raises
        ------
        GimbalLockError
            At |cos theta| < GIMBAL_TOLERANCE (``e_xi`` and ``e_eta`` are written still).
        """
        error = _wrench(load, reference, self._gains, self._mass, self._gravity,
                        self._inertia, out)
        if error < 0.0:
            raise GimbalLockError("load_controller.attitude", load[3:6].copy(),
                                  "pitch at +-pi/2: the Euler-angle model is singular there")
        return error


@kernel
def _wrench(load, ref, gains, mass, gravity, inertia, out):
    """(6)-(9) for the load state ``load`` ``(12,)`` = ``[xi, eta, xi_dot, eta_dot]``, the
    reference rows ``ref`` ``(6, 3)`` (``LoadReference``'s fields) and the ``gains`` ``(4, 3)``
    (k_p^xi, k_d^xi, k_p^eta, k_d^eta) into the rows of ``out`` ``(10, 3)``: ``f``,
    ``tau_w``, ``tau_eta``, ``v_xi``, ``v_eta``, ``e_xi``, ``e_eta``, then the load's rotation
    ``R`` (3 rows). Returns ``|e_xi|`` (m), or -1 at |cos theta| < GIMBAL_TOLERANCE
    (``e_xi`` and ``e_eta`` written, the rest not).

    Computed without inverting a rate map: with ``omega = W eta_dot`` (body rate),
    ``tau_b = J (W v_eta + W_dot eta_dot) + omega x (J omega)``, ``tau_eta = W^T tau_b`` and
    ``tau_w = R tau_b`` (NOTES 1-2)."""
    ref_x, ref_v, ref_a, ref_eta, ref_rate, ref_rate_dot = ref[0], ref[1], ref[2], ref[3], \
        ref[4], ref[5]
    xi, eta, xi_dot, eta_dot = load[0:3], load[3:6], load[6:9], load[9:12]
    kp_p, kd_p, kp_a, kd_a = gains[0], gains[1], gains[2], gains[3]
    for c in range(3):
        # (6), (9): translation
        e = ref_x[c] - xi[c]
        v = ref_a[c] + kd_p[c] * (ref_v[c] - xi_dot[c]) + kp_p[c] * e
        out[5, c] = e
        out[3, c] = v
        out[0, c] = mass * v
        # (6), (9): rotation, angle error wrapped so a 2 pi offset in yaw is no error
        e = np.remainder(ref_eta[c] - eta[c] + math.pi, _TWO_PI) - math.pi
        out[6, c] = e
        out[4, c] = ref_rate_dot[c] + kd_a[c] * (ref_rate[c] - eta_dot[c]) + kp_a[c] * e
    out[0, 2] += mass * gravity
    error = math.sqrt(out[5, 0] * out[5, 0] + out[5, 1] * out[5, 1] + out[5, 2] * out[5, 2])
    phi, theta, psi = eta[0], eta[1], eta[2]
    fd, td, pd = eta_dot[0], eta_dot[1], eta_dot[2]
    v0, v1, v2 = out[4, 0], out[4, 1], out[4, 2]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    if abs(ct) < GIMBAL_TOLERANCE:
        return -1.0
    # omega_b = W eta_dot; alpha_b = W v + W_dot eta_dot (NOTES 1, W = R^T Q)
    w0, w1, w2 = fd - st * pd, cf * td + ct * sf * pd, -sf * td + ct * cf * pd
    a0 = v0 - st * v2 - ct * td * pd
    a1 = cf * v1 + ct * sf * v2 - sf * fd * td + (ct * cf * fd - st * sf * td) * pd
    a2 = -sf * v1 + ct * cf * v2 - cf * fd * td - (st * cf * td + ct * sf * fd) * pd
    j00, j01, j02 = inertia[0, 0], inertia[0, 1], inertia[0, 2]
    j10, j11, j12 = inertia[1, 0], inertia[1, 1], inertia[1, 2]
    j20, j21, j22 = inertia[2, 0], inertia[2, 1], inertia[2, 2]
    h0, h1, h2 = (j00 * w0 + j01 * w1 + j02 * w2, j10 * w0 + j11 * w1 + j12 * w2,
                  j20 * w0 + j21 * w1 + j22 * w2)
    # tau_b = J alpha_b + omega x J omega (Newton-Euler; W^T of it is (5) with NOTES 2)
    t0 = j00 * a0 + j01 * a1 + j02 * a2 + w1 * h2 - w2 * h1
    t1 = j10 * a0 + j11 * a1 + j12 * a2 + w2 * h0 - w0 * h2
    t2 = j20 * a0 + j21 * a1 + j22 * a2 + w0 * h1 - w1 * h0
    # tau_eta = W^T tau_b
    out[2, 0] = t0
    out[2, 1] = cf * t1 - sf * t2
    out[2, 2] = -st * t0 + ct * sf * t1 + ct * cf * t2
    # tau_w = R tau_b (= Q^-T tau_eta), R = Rz Ry Rx
    out[1, 0] = cp * ct * t0 + (cp * st * sf - sp * cf) * t1 + (cp * st * cf + sp * sf) * t2
    out[1, 1] = sp * ct * t0 + (sp * st * sf + cp * cf) * t1 + (sp * st * cf - cp * sf) * t2
    out[1, 2] = -st * t0 + ct * sf * t1 + ct * cf * t2
    # and R itself into rows 7-9 (the products of dynamics.rotations.rotation)
    out[7, 0], out[7, 1], out[7, 2] = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
    out[8, 0], out[8, 1], out[8, 2] = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
    out[9, 0], out[9, 1], out[9, 2] = -st, ct * sf, ct * cf
    return error


def _states(*arrays: object) -> tuple[np.ndarray, ...]:
    """The four state vectors as float ``(3,)`` arrays; one finiteness test in the fast path."""
    names = ("position", "attitude", "velocity", "rates")
    out = tuple(np.asarray(a, dtype=float) for a in arrays)
    if any(a.shape != (3,) for a in out) or not math.isfinite(
            sum(float(a.sum()) for a in out)):
        out = tuple(finite_array(f"load_controller.{name}", a, (3,))
                    for name, a in zip(names, arrays, strict=True))
    return out
