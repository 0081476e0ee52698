"""The quad-rotor tracking controller (23)-(32) with the corrections of NOTES sections 1, 2 and
4, augmented by the adaptive element (37)-(38) of ``control.adaptive``; vectorised over the
``n`` quad-rotors.

Per quad-rotor, errors ``e = reference - actual`` (24) and, for the translation:

    v_xi = xi_r_ddot + k_d e_xi_dot + k_p e_xi - v_a_xi                    (23)-(27), (54)
    Phi  = m_q (v_xi + g e3) + F_i                                          (28), NOTES 4

``F_i`` is the force the rope applies to the LOAD, so the quad-rotor must also supply it.
``R(phi_o, theta_o, psi_r) u e3 = Phi`` gives the attitude command and thrust (NOTES 4, the
replacement of the garbled (29)); (30)-(31) amount to commanding ``eta_cmd = (phi_o,
theta_o, psi_r)``, which goes through a second-order command filter for ``eta_r`` and its
first two derivatives. Then the computed-torque attitude loop:

    v_eta   = eta_r_ddot + k_d e_eta_dot + k_p e_eta - v_a_eta              (31), (54)
    tau_eta = J_eta v_eta + C(eta, eta_dot),  tau_b = W^-T tau_eta         (32), NOTES 1-2

evaluated without a matrix inverse as ``tau_b = J (W v_eta + W_dot eta_dot) + omega x J omega``
(``W^-T W^T = I``), then the mixer (22) and the rotor-speed saturation. The thrust is
``u = |Phi|`` as in NOTES 4 (not its projection on the current body axis).

Adaptive element, per channel (``control.adaptive``; defaults ``POSITION_ADAPTIVE``,
``ATTITUDE_ADAPTIVE`` below): translation inputs ``(xi_r_ddot + v_PD, xi_dot)``, error
``(e_xi, e_xi_dot)``; rotation inputs ``(eta_r_ddot + v_PD, eta_dot)``, error ``(e_eta,
e_eta_dot)``. Each sample the outputs come from the weights as they are, then both
channels take one Euler step of (38); the whole sample is one compiled call
(``control.quad_kernels._control``).

Saturation: rotor speeds squared outside ``[0, w_max^2]`` are flagged (``saturated``) and
resolved with priorities thrust > roll/pitch > yaw (``torque_scale``), not by clipping each
rotor on its own, which at these rotor sizes would throw away the lift or the tilt for a
yaw demand (the yaw authority ``D_o / B_o u`` is ~0.7 N m).

The thrust envelope (``control.envelope.limit_thrust``): Phi is clamped, vertical before
horizontal, into ``Phi_z >= min_lift_fraction m_q g`` (``Phi_z <= 0`` would mean flipping),
``|Phi| <= max_thrust`` (the rotors' total thrust, when given) and a tilt of at most
``max_tilt`` from the vertical, which bounds the commanded acceleration; where it acted is
reported per sample (``QuadCommand.envelope_clamped``) and counted
(``QuadController.envelope_count``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynamics.errors import GimbalLockError, ModelError
from dynamics.quadrotor import Quadrotor
from dynamics.validation import finite_array, positive

from . import quad_kernels as qk
from .adaptive import AdaptiveElement, AdaptiveParams
from .command import CommandFilter, FilteredCommand, FilterSpec
from .load import gain_vector


@dataclass(frozen=True)
class QuadGains:
    """PD gains of (23)-(31), each a number > 0 or ``(3,)``; the paper's values (Section 7)."""

    kp_position: np.ndarray | float = 16.0
    kd_position: np.ndarray | float = 4.0
    kp_attitude: np.ndarray | float = 120.0
    kd_attitude: np.ndarray | float = 12.0

    def __post_init__(self) -> None:
        for name in ("kp_position", "kd_position", "kp_attitude", "kd_attitude"):
            object.__setattr__(self, name, gain_vector(f"quad_gains.{name}", getattr(self, name)))


@dataclass(frozen=True)
class ThrustEnvelope:
    """Limits on the thrust vector Phi before it becomes an attitude command.

    - ``min_lift_fraction``: floor on ``Phi_z`` as a fraction of the model weight ``m_q g``.
      0.1 keeps the attitude command defined (``Phi_z <= 0`` means flipping over) while
      leaving any thrust a normal manoeuvre asks for untouched.
    - ``max_tilt``: largest angle (rad) between Phi and the vertical. pi/3 (60 deg) keeps the
      Euler angles far from gimbal lock and needs at most twice the hover thrust to hold
      altitude (the Section 7 quad-rotors hover at ~27 N of ~80 N).
    - ``max_thrust``: largest ``|Phi|`` (N), the rotors' total thrust ``4 B_o w_max^2``;
      ``inf`` leaves the magnitude to the rotor saturation.
    - ``max_tilt_rate``: largest rate (rad/s) of the roll and pitch commands at hover thrust
      (``control.envelope.slew_limit``) once ``QuadController.limit_tilt_rate`` engages it;
      each vehicle's bound is that times its thrust ``|Phi|`` over its weight (its torque
      authority grows with its thrust); ``inf`` for none.
    - ``max_position_error``: the largest horizontal position error (m) the proportional term
      of (26) sees once ``QuadController.limit_tilt_rate`` engages the limits
      (``control.envelope.limit_position_error``); while they are engaged the adaptive
      element does not learn on a sample where the envelope changed Phi (the anti-windup of
      the saturated loop); ``inf`` for none.
    """

    min_lift_fraction: float = 0.1
    max_tilt: float = math.pi / 3.0
    max_thrust: float = math.inf
    max_tilt_rate: float = math.inf
    max_position_error: float = math.inf

    def __post_init__(self) -> None:
        frac = positive("envelope.min_lift_fraction", self.min_lift_fraction)
        tilt = positive("envelope.max_tilt", self.max_tilt)
        if tilt >= 0.5 * math.pi:
            raise ModelError("envelope.max_tilt", self.max_tilt, "must be < pi/2")
        top = float(self.max_thrust)
        if not top > 0.0:
            raise ModelError("envelope.max_thrust", self.max_thrust, "must be > 0")
        object.__setattr__(self, "min_lift_fraction", frac)
        object.__setattr__(self, "max_tilt", tilt)
        object.__setattr__(self, "max_thrust", top)
        rate = float(self.max_tilt_rate)
        if not rate > 0.0:
            raise ModelError("envelope.max_tilt_rate", self.max_tilt_rate, "must be > 0")
        object.__setattr__(self, "max_tilt_rate", rate)
        limit = float(self.max_position_error)
        if not limit > 0.0:
            raise ModelError("envelope.max_position_error", self.max_position_error,
                             "must be > 0")
        object.__setattr__(self, "max_position_error", limit)


DEFAULT_ATTITUDE_FILTER = FilterSpec(frequency=25.0, damping=1.0)
"""The attitude command filter: critically damped (no overshoot of the commanded tilt), 25
rad/s, about twice the attitude loop's natural frequency sqrt(120) = 11 rad/s so that it
adds only 2 zeta / w = 0.08 s of lag to the position loop (4 rad/s) but still smooths the
attitude command into a twice-differentiable eta_r."""

POSITION_ADAPTIVE = AdaptiveParams(
    hidden=8, alpha=1.0, gamma_w=2.0, gamma_v=2.0, kappa=4.0,
    lyapunov_q=(64.0, 64.0, 256.0, 1.0, 1.0, 1.0), input_scales=(5.0, 5.0, 5.0, 2.0, 2.0, 2.0),
    initial_weight_scale=1.0, seed=0,
)
"""Translation channel defaults (gamma_W = gamma_V = 2, kappa = 4 from the paper).

- Inputs q_xi = (xi_r_ddot + v_PD, xi_dot): the pseudo-control before the adaptive term (the
  paper's q_bar = (v, q) of (58), without v_a so there is no algebraic loop) and the
  velocity, divided by 5 m/s^2 and 2 m/s (their size on the Section 7 helix with gusts).
  The error vector is the channel's e = (xi_r - xi, xi_r_dot - xi_dot) (n, 6).
- hidden = 8: the model errors here (mass, inertia, gusts) are smooth and mostly affine in
  the inputs; 8 units represent that with room, and cost little.
- Q = diag(64, 64, 256, 1, 1, 1) (x, y, z errors; then rate errors). Learning integrates
  r = P_12 e + P_22 e_dot, so near z = 0 it acts like an integral gain K_I ~ gamma c P_12
  plus an extra stiffness gamma c P_22 that brings no damping (c ~ 1 + n2 / 4 = 3 counts the
  bias and the hidden units; per axis P_12 = q_e / (2 k_p), P_22 = (q_e / k_p + q_de) /
  (2 k_d)); the e-modification caps the learnt bias near c P_12 / kappa. Hence q_de = 1,
  well below q_e / k_p, keeps the stiffening at its minimum. The vertical axis acts through
  the thrust magnitude, with no lag: q_e = 256 gives K_I ~ 48 /s^3 and a cap ~ 6 m/s^2,
  three times the 1.96 m/s^2 a 20 % mass error costs. The horizontal axes act through the
  attitude loop and its command filter (~0.1 s of lag): q_e = 64 (K_I ~ 12 /s^3, cap ~ 1.5
  m/s^2, ample for the gusts' 1 m/s^2). Measured on the 62.8 s helix with the 0.8 m / 0.7 J
  mismatch (the scenario of tests/test_control_quad.py): the loop diverged at q_e = 256
  horizontally; vertically it tracked twice worse at q_e = 1024 and diverged at 2048. Both
  defaults sit a factor 4 inside those limits.
"""

ATTITUDE_ADAPTIVE = AdaptiveParams(
    hidden=8, alpha=1.0, gamma_w=2.0, gamma_v=2.0, kappa=4.0,
    lyapunov_q=(2400.0, 1.0), input_scales=(20.0, 20.0, 20.0, 1.0, 1.0, 1.0),
    initial_weight_scale=1.0, seed=1,
)
"""Rotation channel defaults. Inputs q_eta = (eta_r_ddot + v_PD, eta_dot) divided by 20
rad/s^2 and 1 rad/s; error e = (eta_r - eta, eta_r_dot - eta_dot). Q = diag(2400 I, 1 I):
with k_p = 120, P_12 = 10, K_I ~ 60 /s^3 and a cap c P_12 / kappa ~ 7.5 rad/s^2 (what a 30 %
inertia error costs at the ~8 rad/s^2 the Section 7 rotors can give). On the helix it does
little (the attitude errors are small there: the RMS position error changed by < 1 % with it
off); it stayed stable with a Q 16 times larger and diverged at 64 times. It is on by
default because the paper has it."""


@dataclass(frozen=True, slots=True)
class QuadCommand:
    """One sample of the quad-rotor controller, for ``n`` quad-rotors.

    ``rotor_speeds_sq`` (n, 4) saturated squared rotor speeds to apply; ``saturated`` (n, 4)
    which rotors were clipped; ``thrust`` (n,) the commanded |Phi| (before saturation);
    ``thrust_vector`` (n, 3) Phi after the envelope; ``attitude_command`` (n, 3) eta_cmd =
    (phi_o, theta_o, psi_r) before the filter; ``attitude_reference`` (n, 3) the filtered
    eta_r; ``torque_body`` (n, 3) tau_b before the mixer; ``adaptive_output`` (n, 6) =
    (v_a_xi, v_a_eta); ``position_error``, ``attitude_error`` (n, 3) = reference - actual;
    ``envelope_clamped`` (n,) where the thrust envelope changed Phi; ``torque_scale`` (n, 3)
    the fraction of each ``torque_body`` component the rotors deliver (1 unless
    saturated); ``v_position``, ``v_attitude`` (n, 3) the pseudo-controls v_xi, v_eta of
    (26)/(54) (v_a included).
    """

    rotor_speeds_sq: np.ndarray
    saturated: np.ndarray
    thrust: np.ndarray
    thrust_vector: np.ndarray
    attitude_command: np.ndarray
    attitude_reference: np.ndarray
    torque_body: np.ndarray
    adaptive_output: np.ndarray
    position_error: np.ndarray
    attitude_error: np.ndarray
    envelope_clamped: np.ndarray
    torque_scale: np.ndarray
    v_position: np.ndarray
    v_attitude: np.ndarray


AdaptiveSpec = AdaptiveParams | tuple[AdaptiveParams, AdaptiveParams] | None


class QuadController:
    """(23)-(32) + adaptive element for ``n`` quad-rotors sharing one MODEL ``model``.

    ``dt`` is the control sample time; ``attitude_filter`` a ``FilterSpec`` (or a
    ``(frequency, damping)`` pair) for eta_r; ``adaptive_params`` one ``AdaptiveParams`` for
    both channels, a ``(translation, rotation)`` pair, or None for ``(POSITION_ADAPTIVE,
    ATTITUDE_ADAPTIVE)``; ``envelope`` the thrust limits. Call ``reset`` before the first
    ``update``.
    """

    N_INPUTS = 6
    """Inputs per channel: the channel's pseudo-control without v_a (3) and its rates (3)."""

    def __init__(self, model: Quadrotor, gains: QuadGains | None = None, n: int = 1,
                 dt: float = 0.02,
                 attitude_filter: FilterSpec | tuple[float, float] = DEFAULT_ATTITUDE_FILTER,
                 adaptive_params: AdaptiveSpec = None,
                 envelope: ThrustEnvelope | None = None):
        if not isinstance(model, Quadrotor):
            raise ModelError("quad_controller.model", model, "must be a Quadrotor")
        gains = QuadGains() if gains is None else gains
        if not isinstance(gains, QuadGains):
            raise ModelError("quad_controller.gains", gains, "must be a QuadGains")
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ModelError("quad_controller.n", n, "must be an integer >= 1")
        if not isinstance(attitude_filter, FilterSpec):
            try:
                attitude_filter = FilterSpec(*attitude_filter)
            except TypeError as exc:
                raise ModelError("quad_controller.attitude_filter", attitude_filter,
                                 "must be a FilterSpec or (frequency, damping)") from exc
        if adaptive_params is None:
            adaptive_params = (POSITION_ADAPTIVE, ATTITUDE_ADAPTIVE)
        elif isinstance(adaptive_params, AdaptiveParams):
            adaptive_params = (adaptive_params, adaptive_params)
        if not (isinstance(adaptive_params, tuple) and len(adaptive_params) == 2
                and all(isinstance(p, AdaptiveParams) for p in adaptive_params)):
            raise ModelError("quad_controller.adaptive_params", adaptive_params,
                             "must be AdaptiveParams, a pair of them, or None")
        envelope = ThrustEnvelope() if envelope is None else envelope
        if not isinstance(envelope, ThrustEnvelope):
            raise ModelError("quad_controller.envelope", envelope, "must be a ThrustEnvelope")
        self.model, self.gains, self.n = model, gains, int(n)
        self.dt = positive("quad_controller.dt", dt)
        self.envelope = envelope
        self.attitude_filter = CommandFilter(attitude_filter.frequency, attitude_filter.damping,
                                             self.dt, (self.n, 3))
        self.adaptive_position = AdaptiveElement(
            adaptive_params[0], gains.kp_position, gains.kd_position, self.n, self.dt,
            self.N_INPUTS)
        self.adaptive_attitude = AdaptiveElement(
            adaptive_params[1], gains.kp_attitude, gains.kd_attitude, self.n, self.dt,
            self.N_INPUTS)
        weight = float(model.mass * model.gravity)
        self._max_step = envelope.max_tilt_rate * self.dt
        f, a, b = self.attitude_filter, self.adaptive_position, self.adaptive_attitude
        n = self.n
        # the compiled sample's numbers and buffers (``step``), the blocks of one work space
        # (quad_kernels.work_space): one array for the kernel, each block a view of it
        self._work, self._layout, views = qk.work_space(
            n, self.N_INPUTS, (a.params.hidden, b.params.hidden))
        self._params, self._gains = views[qk.B_PARAMS], views[qk.B_GAINS]
        self._gains[:] = (gains.kp_position, gains.kd_position, gains.kp_attitude,
                          gains.kd_attitude)  # rows k_p^xi, k_d^xi, k_p^eta, k_d^eta
        views[qk.B_INERTIA][:] = model.inertia
        # the mixer (22) as a matrix, read off the model's own mixer: w^2 = [u, tau] @ M^T
        self._mix_t = views[qk.B_MIX]
        self._mix_t[:] = model.mixer(np.eye(4)[:, 0], np.eye(4)[:, 1:])
        self._params[:qk.FILTER] = (
            float(model.mass), weight, envelope.min_lift_fraction * weight,
            math.tan(envelope.max_tilt), envelope.max_thrust, self._max_step,
            float(model.max_rotor_speed) ** 2,
            float(self._mix_t[0, 0]),  # w_j^2 per newton of thrust, 1/(4 B)
            a._alpha, b._alpha, 0.0, float(a.enabled), float(b.enabled),
            envelope.max_position_error)
        self._params[qk.FILTER:] = (f._a00, f._a01, f._a10, f._a11, f._b0, f._b1, f._inv_dt)
        # the rows of quad_kernels.VECTORS, |Phi| and the errors (rows: translation, then
        # rotation) that ``update`` reports
        self._vectors, self._thrust = views[qk.B_VECTORS], views[qk.B_THRUST]
        self._vectors[qk.TORQUE_SCALE] = 1.0
        self._errors = views[qk.B_ERRORS]
        self._e_xi, self._e_eta = self._errors[:n], self._errors[n:]
        # each adaptive element's weights, rates and forward-pass buffers live in the work
        # space (their values moved there; the element keeps working on the views)
        for first, element in ((qk.B_XI, a), (qk.B_XI + qk.CHANNEL, b)):
            for k, name in enumerate(_CHANNEL_ARRAYS):
                view = views[first + k]
                view[...] = getattr(element, name)
                setattr(element, name, view)
        # the last sample's squared rotor speeds, clipped rotors, and where the thrust
        # envelope acted (``step``'s results)
        self.rotor_speeds_sq = views[qk.B_SPEEDS]
        self.saturated = np.zeros((n, 4), dtype=np.bool_)
        self.envelope_clamped = np.zeros(n, dtype=np.bool_)
        self._ready = False
        self.envelope_count = np.zeros(self.n, dtype=np.int64)

    # -- state ----------------------------------------------------------------------------
    def reset(self, position: np.ndarray, attitude: np.ndarray, velocity: np.ndarray,
              rates: np.ndarray) -> None:
        """Start at the current state (each ``(n, 3)``): the attitude filter at ``attitude``
        with ``rates``, the adaptive weights at their seeded initial values, counters zero."""
        shape = (self.n, 3)
        finite_array("quad_controller.position", position, shape)
        finite_array("quad_controller.velocity", velocity, shape)
        att = finite_array("quad_controller.attitude", attitude, shape)
        rat = finite_array("quad_controller.rates", rates, shape)
        self.attitude_filter.reset(att, rat)
        self._vectors[qk.LAST_COMMAND] = att
        self.adaptive_position.reset()
        self.adaptive_attitude.reset()
        self.envelope_count = np.zeros(self.n, dtype=np.int64)
        self._params[qk.RATE_LIMITED] = 0.0
        self._ready = True

    @property
    def output_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """The adaptive elements' output weights ``(W_xi, W_eta)``, each ``(n, n2 + 1, 3)``:
        the live arrays (read them, do not write them; ``AdaptiveElement.W`` gives a copy)."""
        return self.adaptive_position._W, self.adaptive_attitude._W

    def limit_tilt_rate(self, on: bool = True) -> None:
        """Engage the envelope's limits of a saturated loop from the next ``update`` on
        (``on``) or release them: the roll and pitch commands' rate within
        ``envelope.max_tilt_rate`` times each vehicle's thrust over its weight, the
        horizontal error of the proportional term within
        ``envelope.max_position_error``, and no learning on a sample the envelope clipped
        (a failure response engages them at detection: in nominal flight they only add
        lag)."""
        self._params[qk.RATE_LIMITED] = float(bool(on))

    # -- one sample -----------------------------------------------------------------------
    def update(self, position: np.ndarray, attitude: np.ndarray, velocity: np.ndarray,
               rates: np.ndarray, reference: FilteredCommand, rope_forces: np.ndarray,
               yaw: np.ndarray | float) -> QuadCommand:
        """Rotor commands for this sample. State ``position``, Euler ``attitude``,
        ``velocity``, Euler ``rates`` (each ``(n, 3)``); ``reference`` the filtered position
        references (value, rate, acceleration ``(n, 3)``); ``rope_forces`` F_i ``(n, 3)``
        (on the LOAD); ``yaw`` psi_r ``(n,)`` or a scalar."""
        if not self._ready:
            raise ModelError("quad_controller.reset", None, "call reset(...) before update")
        xi, eta, xi_dot, eta_dot, ref_x, ref_v, ref_a, force, yaw = self._inputs(
            position, attitude, velocity, rates, reference, rope_forces, yaw)
        self.step(np.concatenate([xi, eta, xi_dot, eta_dot], axis=1),
                  np.stack([ref_x, ref_v, ref_a]), np.array(force, order="C"),
                  np.array(yaw, order="C"))
        vec = self._vectors
        return QuadCommand(
            rotor_speeds_sq=self.rotor_speeds_sq.copy(),
            saturated=self.saturated.copy(),
            torque_scale=vec[qk.TORQUE_SCALE].copy(),
            thrust=self._thrust.copy(),
            thrust_vector=vec[qk.PHI].copy(),
            attitude_command=vec[qk.COMMAND].copy(),
            attitude_reference=vec[qk.ETA_R].copy(),
            torque_body=vec[qk.TORQUE].copy(),
            adaptive_output=np.concatenate([vec[qk.V_A], vec[qk.V_A + 1]], axis=1),
            position_error=self._e_xi[:, :3].copy(),
            attitude_error=self._e_eta[:, :3].copy(),
            envelope_clamped=self.envelope_clamped.copy(),
            v_position=vec[qk.V].copy(),
            v_attitude=vec[qk.V + 1].copy(),
        )

    def step(self, quads: np.ndarray, references: np.ndarray, rope_forces: np.ndarray,
             yaw: np.ndarray) -> np.ndarray:
        """``update`` for a closed loop: one compiled call (23)-(32) on arrays the caller
        vouches for (float64, C-ordered, writable; only the outcome is checked), no
        ``QuadCommand``. ``quads`` ``(n, 12)`` rows ``[xi, eta, xi_dot, eta_dot]``,
        ``references`` ``(3, n, 3)`` the filtered position references (value, rate,
        acceleration), ``rope_forces`` F_i ``(n, 3)`` (on the LOAD), ``yaw`` psi_r ``(n,)``.

        Returns
        -------
        (n, 4)
            The saturated squared rotor speeds: the buffer ``rotor_speeds_sq``, which, like
            ``saturated`` and ``envelope_clamped``, holds until the next call.

        Raises
        ------
        GimbalLockError, ModelError
            At a pitch of +-pi/2; when the attitude command is not finite.
        """
        f = self.attitude_filter
        code = qk._control(quads, references, rope_forces, yaw, f._value, f._rate, self._work,
                           self._layout, self.envelope_count, self.saturated,
                           self.envelope_clamped)
        if code == qk.GIMBAL:
            raise GimbalLockError("quad_controller.attitude", quads[:, 3:6].copy(),
                                  "pitch at +-pi/2: the Euler-angle model is singular there")
        if code == qk.NOT_FINITE:
            raise ModelError("filter.command", self._vectors[qk.COMMAND].copy(),
                             "contains NaN or infinity")
        return self.rotor_speeds_sq

    def _inputs(self, position, attitude, velocity, rates, reference, rope_forces, yaw):
        if not isinstance(reference, FilteredCommand):
            raise ModelError("quad_controller.reference", reference, "must be a FilteredCommand")
        values = (position, attitude, velocity, rates, reference.value, reference.rate,
                  reference.acceleration, rope_forces)
        shape = (self.n, 3)
        arrays = [v if type(v) is np.ndarray and v.dtype == np.float64
                  else np.asarray(v, dtype=float) for v in values]
        yaw_arr = np.asarray(yaw, dtype=float)
        if yaw_arr.shape != (self.n,):
            if yaw_arr.shape != ():
                raise ModelError("quad_controller.yaw", yaw, f"has shape {yaw_arr.shape}, "
                                 f"expected ({self.n},) or a scalar")
            yaw_arr = np.full(self.n, float(yaw_arr))
        if any(a.shape != shape for a in arrays) or not math.isfinite(
                np.concatenate(arrays).sum() + yaw_arr.sum()):
            arrays = [finite_array(f"quad_controller.{name}", v, shape)
                      for name, v in zip(_INPUT_NAMES, values, strict=True)]
            yaw_arr = finite_array("quad_controller.yaw", yaw_arr, (self.n,))
        return (*arrays, yaw_arr)


_CHANNEL_ARRAYS = ("_inv_scale", "_V", "_W", "_q_bar", "_z", "_s_bar", "_pb_rows", "_rates")
"""An ``AdaptiveElement``'s arrays in the order of its channel's blocks (``quad_kernels.C_*``)."""

_INPUT_NAMES = ("position", "attitude", "velocity", "rates", "reference.value",
                "reference.rate", "reference.acceleration", "rope_forces")
