"""The adaptive element: a single-hidden-layer neural network per channel (37)-(38), (54)-(61),
with the signs and index ranges of NOTES section 5.

For one channel (translation xi or rotation eta) of one agent, with tracking error
``e = (q_r - q, q_r_dot - q_dot)`` ``(6,)`` and network inputs ``q`` ``(n1,)``:

    v = q_r_ddot + v_PD - v_a                                               (54)
    e_dot = A e + B (v_a - Delta),  A = [[0, I], [-K_p, -K_d]],  B = [0; I]  (56)-(57)
    v_a = W^T sigma_bar(V^T q_bar),  q_bar = (1, q)                          (37), (58)
    sigma_bar(z) = (1, sigma(z_1), ..., sigma(z_n2)),  sigma(z) = 1 / (1 + exp(-alpha z))
    r = (e^T P B)^T,  A^T P + P A + Q = 0                                    (40), (61)
    W_dot = -[(sigma_bar - sigma_bar' V^T q_bar) r^T + kappa |e| W] Gamma_W  (38), (61)
    V_dot = -Gamma_V [q_bar (r^T W^T sigma_bar') + kappa |e| V]

``sigma_bar'`` is the ``(n2+1, n2)`` Jacobian of ``sigma_bar`` (zero first row). The element is
batched over ``n`` agents: ``V`` ``(n, n1+1, n2)``, ``W`` ``(n, n2+1, 3)``; ``Gamma_W = gamma_w
I``, ``Gamma_V = gamma_v I``.

Discretisation (once per control sample ``dt``): explicit Euler for the learning terms and
the exact decay factor ``exp(-gamma kappa |e| dt)`` for the e-modification leak (exponential
Euler). The two agree to first order in ``dt``; the exponential keeps the leak a contraction
for any error size, where plain Euler would flip the weights' sign once ``gamma kappa |e| dt
> 1`` (|e| > 6.25 at the paper's gamma = 2, kappa = 4, dt = 0.02 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from dynamics.errors import ModelError
from dynamics.validation import finite_array, non_negative, positive
from squadlift.compiled import callee


@dataclass(frozen=True)
class AdaptiveParams:
    """Parameters of one channel's network (shared by its ``n`` agents).

    - ``enabled``: False gives an output of exactly zero and no learning (ablations).
    - ``gamma_w``, ``gamma_v``, ``kappa``: learning rates and e-modification gain; the paper
      gives 2, 2 and 4 (Section 7). 0 is accepted (frozen layer / no e-modification).
    - ``hidden``: n2, hidden units. Not given by the paper; 8 (default) represents the
      smooth, mostly affine model errors of a mass or inertia mismatch with room, and keeps
      a sample cheap.
    - ``alpha``: sigmoid slope. Not given; 1 (default) with inputs scaled to O(1) keeps the
      hidden units in their sensitive range.
    - ``lyapunov_q``: diagonal of Q in A^T P + P A + Q = 0 (40): a scalar q (Q = q I6),
      ``(q_e, q_de)`` (Q = diag(q_e I3, q_de I3)) or six values (per axis). Not given; it
      sets r = B^T P e and so the learning speed and the e-modification cap on the weights
      (about |r| / (kappa |e|)). The default (64, 1) is the quad-rotor translation channel's
      horizontal choice; ``control.quad`` holds the tuned defaults of both channels and
      the reasoning.
    - ``input_scales``: the inputs are divided by these before entering the network (scalar
      or one per input), so that the hidden pre-activations are O(1).
    - ``initial_weight_scale``: ``V`` starts as N(0, scale^2 / (n1 + 1)) entries drawn from
      ``seed``; ``W`` starts at zero so that the element starts with a zero output (the
      baseline controller) and learns from there.
    """

    enabled: bool = True
    hidden: int = 8
    alpha: float = 1.0
    gamma_w: float = 2.0
    gamma_v: float = 2.0
    kappa: float = 4.0
    lyapunov_q: float | tuple[float, ...] = (64.0, 1.0)
    input_scales: float | tuple[float, ...] = 1.0
    initial_weight_scale: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool | np.bool_):
            raise ModelError("adaptive.enabled", self.enabled, "must be a bool")
        if isinstance(self.hidden, bool) or not isinstance(self.hidden, int | np.integer) \
                or self.hidden < 1:
            raise ModelError("adaptive.hidden", self.hidden, "must be an integer >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) \
                or self.seed < 0:
            raise ModelError("adaptive.seed", self.seed, "must be an integer >= 0")
        object.__setattr__(self, "alpha", positive("adaptive.alpha", self.alpha))
        for name in ("gamma_w", "gamma_v", "kappa", "initial_weight_scale"):
            object.__setattr__(self, name, non_negative(f"adaptive.{name}", getattr(self, name)))
        q = np.atleast_1d(np.asarray(self.lyapunov_q, dtype=float))
        if q.shape not in ((1,), (2,), (6,)) or not np.all(np.isfinite(q)) \
                or np.any(q <= 0.0):
            raise ModelError("adaptive.lyapunov_q", self.lyapunov_q,
                             "must be 1, 2 or 6 finite numbers > 0")
        scales = np.atleast_1d(np.asarray(self.input_scales, dtype=float))
        if scales.ndim != 1 or not np.all(np.isfinite(scales)) or np.any(scales <= 0.0):
            raise ModelError("adaptive.input_scales", self.input_scales,
                             "must be finite numbers > 0")

    def q_matrix(self) -> np.ndarray:
        """Q ``(6, 6)``, diagonal, positive definite."""
        q = np.atleast_1d(np.asarray(self.lyapunov_q, dtype=float))
        if q.size == 6:
            return np.diag(q)
        q_e, q_de = (q[0], q[0]) if q.size == 1 else (q[0], q[1])
        return np.diag([q_e] * 3 + [q_de] * 3)


def error_dynamics_matrix(kp: np.ndarray | float, kd: np.ndarray | float) -> np.ndarray:
    """A = [[0, I], [-K_p, -K_d]] ``(6, 6)`` of (40), (57), gains scalars or ``(3,)``."""
    kp = _gain("adaptive.kp", kp)
    kd = _gain("adaptive.kd", kd)
    a = np.zeros((6, 6))
    a[:3, 3:] = np.eye(3)
    a[3:, :3] = -np.diag(kp)
    a[3:, 3:] = -np.diag(kd)
    return a


def lyapunov_matrix(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """P solving A^T P + P A + Q = 0 (40), symmetrised; ``ModelError`` if not positive
    definite (A not Hurwitz)."""
    p = solve_continuous_lyapunov(a.T, -q)
    p = 0.5 * (p + p.T)
    if not np.all(np.isfinite(p)) or np.linalg.eigvalsh(p).min() <= 0.0:
        raise ModelError("adaptive.P", p, "is not positive definite (are the gains > 0?)")
    return p


class AdaptiveElement:
    """One channel's SHL network for ``n_agents`` agents, updated once per sample ``dt``.

    ``kp``, ``kd``: the channel's PD gains (scalars or ``(3,)``) that define A and so P.
    ``n_inputs``: n1, the length of each agent's input vector ``q``.

    ``output(q)`` -> v_a ``(n, 3)``; ``update(e, q)`` one Euler step of (38) with errors ``e``
    ``(n, 6)`` = (position-like error, rate error); ``step(e, q)`` both with one forward pass
    (output from the weights before the update). ``reset()`` restores the seeded initial
    weights. The weights are updated in place (an ``AdaptiveBank`` may own their storage).
    """

    def __init__(self, params: AdaptiveParams, kp: np.ndarray | float, kd: np.ndarray | float,
                 n_agents: int, dt: float, n_inputs: int):
        if not isinstance(params, AdaptiveParams):
            raise ModelError("adaptive.params", params, "must be an AdaptiveParams")
        self.params = params
        self.n_agents = _count("adaptive.n_agents", n_agents)
        self.n_inputs = _count("adaptive.n_inputs", n_inputs)
        self.dt = positive("adaptive.dt", dt)
        scales = np.atleast_1d(np.asarray(params.input_scales, dtype=float))
        if scales.size not in (1, self.n_inputs):
            raise ModelError("adaptive.input_scales", params.input_scales,
                             f"needs 1 or n_inputs = {self.n_inputs} values")
        self._inv_scale = np.broadcast_to(1.0 / scales, (self.n_inputs,)).copy()
        self.A = error_dynamics_matrix(kp, kd)
        self.Q = params.q_matrix()
        self.P = lyapunov_matrix(self.A, self.Q)
        self.PB = self.P[:, 3:].copy()  # P B (6, 3)
        for mat in (self.A, self.Q, self.P, self.PB):
            mat.setflags(write=False)
        n, n1, n2 = self.n_agents, self.n_inputs, params.hidden
        self._alpha = float(params.alpha)
        self._leak_w = params.gamma_w * params.kappa * self.dt
        self._leak_v = params.gamma_v * params.kappa * self.dt
        self._rate_w = params.gamma_w * self.dt
        self._rate_v = params.gamma_v * self.dt
        # per-agent copies of P B and of the rates (alpha, leaks, learning rates) ``(5, n)``,
        # in the layout ``_learn_kernel`` takes (rows of agents)
        self._pb_rows = np.ascontiguousarray(np.broadcast_to(self.PB, (n, 6, 3)))
        self._rates = np.array([np.full(n, v) for v in (
            self._alpha, self._leak_w, self._leak_v, self._rate_w, self._rate_v)])
        # storage: weights, and the forward pass's q_bar, V^T q_bar, sigma_bar (an
        # AdaptiveBank re-points these at rows of its stacked arrays)
        self._V = np.zeros((n, n1 + 1, n2))
        self._W = np.zeros((n, n2 + 1, 3))
        self._q_bar = np.ones((n, n1 + 1))
        self._z = np.zeros((n, 1, n2))
        self._s_bar = np.ones((n, n2 + 1))
        self.reset()

    # -- state --------------------------------------------------------------------------
    def initial_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """The seeded initial ``(W (n, n2+1, 3) zero, V (n, n1+1, n2) random)``."""
        n, n1, n2 = self.n_agents, self.n_inputs, self.params.hidden
        rng = np.random.default_rng(self.params.seed)
        std = self.params.initial_weight_scale / math.sqrt(n1 + 1)
        return np.zeros((n, n2 + 1, 3)), rng.normal(0.0, 1.0, size=(n, n1 + 1, n2)) * std

    def reset(self) -> None:
        """Seeded initial weights: ``V`` random (``initial_weight_scale``), ``W`` zero."""
        self._W[...], self._V[...] = self.initial_weights()

    @property
    def enabled(self) -> bool:
        return bool(self.params.enabled)

    @property
    def W(self) -> np.ndarray:
        """Output weights ``(n, n2 + 1, 3)`` (a copy); row 0 is the bias."""
        return self._W.copy()

    @property
    def V(self) -> np.ndarray:
        """Input weights ``(n, n1 + 1, n2)`` (a copy); row 0 is the bias."""
        return self._V.copy()

    def first_weights(self) -> np.ndarray:
        """Output weights of the first agent ``(n2 + 1, 3)`` (a copy; Fig. 5, 6 log them)."""
        return self._W[0].copy()

    def set_weights(self, W: np.ndarray | None = None, V: np.ndarray | None = None) -> None:
        """Overwrite the weights (tests, warm starts): ``W`` ``(n, n2+1, 3)``, ``V``
        ``(n, n1+1, n2)``."""
        n, n1, n2 = self.n_agents, self.n_inputs, self.params.hidden
        if W is not None:
            self._W[...] = finite_array("adaptive.W", W, (n, n2 + 1, 3))
        if V is not None:
            self._V[...] = finite_array("adaptive.V", V, (n, n1 + 1, n2))

    def weight_norms(self) -> tuple[np.ndarray, np.ndarray]:
        """Frobenius norms ``(|W| (n,), |V| (n,))`` per agent, for logging (Fig. 5, 6)."""
        return (np.sqrt(np.einsum("nij,nij->n", self._W, self._W)),
                np.sqrt(np.einsum("nij,nij->n", self._V, self._V)))

    # -- the network --------------------------------------------------------------------
    def output(self, q: np.ndarray) -> np.ndarray:
        """v_a = W^T sigma_bar(V^T q_bar) (37), (58) ``(n, 3)`` for inputs ``q`` ``(n, n1)``."""
        q = self._inputs(q)
        if not self.params.enabled:
            return np.zeros((self.n_agents, 3))
        return self._forward(q)

    def update(self, e: np.ndarray, q: np.ndarray) -> None:
        """One Euler step of (38) with errors ``e`` ``(n, 6)`` and inputs ``q`` ``(n, n1)``."""
        e, q = self._errors(e), self._inputs(q)
        if self.params.enabled:
            self._forward(q)
            self._learn(e)

    def step(self, e: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``output(q)`` from the current weights, then ``update(e, q)``: ``(n, 3)``."""
        e, q = self._errors(e), self._inputs(q)
        if not self.params.enabled:
            return np.zeros((self.n_agents, 3))
        out = self._forward(q)
        self._learn(e)
        return out

    def _forward(self, q: np.ndarray) -> np.ndarray:
        """v_a ``(n, 3)``; leaves q_bar, z = V^T q_bar and sigma_bar in the buffers."""
        out = np.empty((self.n_agents, 3))
        _forward_kernel(q, self._inv_scale, self._V, self._W, self._alpha, self._q_bar,
                        self._z, self._s_bar, out)
        return out

    def _learn(self, e: np.ndarray) -> None:
        """One Euler step of (38) in place, from the buffers the last ``_forward`` left."""
        rates = self._rates
        _learn_kernel(self._W, self._V, self._q_bar, self._z, self._s_bar, e, self._pb_rows,
                      rates[0], rates[1], rates[2], rates[3], rates[4])

    # -- checks ---------------------------------------------------------------------------
    def _inputs(self, q: object) -> np.ndarray:
        arr = np.asarray(q, dtype=float)
        if arr.shape != (self.n_agents, self.n_inputs) or not math.isfinite(arr.sum()):
            arr = finite_array("adaptive.q", q, (self.n_agents, self.n_inputs))
        return arr

    def _errors(self, e: object) -> np.ndarray:
        arr = np.asarray(e, dtype=float)
        if arr.shape != (self.n_agents, 6) or not math.isfinite(arr.sum()):
            arr = finite_array("adaptive.e", e, (self.n_agents, 6))
        return arr


@callee
def _forward_kernel(q, inv_scale, V, W, alpha, q_bar, z, s_bar, out):
    """(37), (58) for rows of agents: ``q_bar = (1, q / scale)``, ``z = V^T q_bar``,
    ``sigma_bar = (1, sigma(z))``, ``out = W^T sigma_bar`` ``(N, 3)``. ``q`` (N, n1), ``V``
    (N, n1+1, n2), ``W`` (N, n2+1, 3); ``q_bar`` (N, n1+1), ``z`` (N, 1, n2) and ``s_bar``
    (N, n2+1) are written (their first entries stay 1)."""
    rows, n1 = q.shape
    n2 = V.shape[2]
    for a in range(rows):
        for j in range(n1):
            q_bar[a, j + 1] = q[a, j] * inv_scale[j]
        for h in range(n2):
            acc = 0.0
            for j in range(n1 + 1):
                acc += q_bar[a, j] * V[a, j, h]
            z[a, 0, h] = acc
            s_bar[a, h + 1] = 1.0 / (1.0 + math.exp(acc * -alpha))
        for c in range(3):
            acc = 0.0
            for h in range(n2 + 1):
                acc += s_bar[a, h] * W[a, h, c]
            out[a, c] = acc


@callee
def _learn_kernel(W, V, q_bar, z, s_bar, e, pb, alpha, leak_w, leak_v, rate_w, rate_v):
    """(38) for rows of agents, in place. ``W`` (N, n2+1, 3), ``V`` (N, n1+1, n2), ``q_bar``
    (N, n1+1), ``z`` (N, 1, n2), ``s_bar`` = sigma_bar (N, n2+1) (overwritten), ``e`` (N, 6),
    ``pb`` = P B (N, 6, 3) (so r = (e^T P B)^T, (40), (61)); the rates ``(N,)``.

    Exponential Euler for the e-modification leak, explicit Euler for the rest; r^T W^T
    sigma_bar' with the weights before this step (simultaneous Euler)."""
    rows = W.shape[0]
    n_in, n2 = V.shape[1], V.shape[2]
    for a in range(rows):
        r0 = r1 = r2 = 0.0
        e_sq = 0.0
        for k in range(6):
            ek = e[a, k]
            e_sq += ek * ek
            r0 += ek * pb[a, k, 0]
            r1 += ek * pb[a, k, 1]
            r2 += ek * pb[a, k, 2]
        e_norm = math.sqrt(e_sq)  # |e|
        decay_w = math.exp(e_norm * -leak_w[a])
        decay_v = math.exp(e_norm * -leak_v[a])
        step_v = rate_v[a]
        for h in range(n2):
            sigma = s_bar[a, h + 1]
            d_sigma = sigma * (1.0 - sigma) * alpha[a]  # sigma_bar' below its zero first row
            g = d_sigma * (W[a, h + 1, 0] * r0 + W[a, h + 1, 1] * r1 + W[a, h + 1, 2] * r2)
            # s_bar becomes sigma_bar - sigma_bar' V^T q_bar: first entry 1, then sigma - sigma' z
            s_bar[a, h + 1] = sigma - d_sigma * z[a, 0, h]
            gv = g * step_v
            for j in range(n_in):
                V[a, j, h] = V[a, j, h] * decay_v - q_bar[a, j] * gv
        sw0, sw1, sw2 = r0 * rate_w[a], r1 * rate_w[a], r2 * rate_w[a]
        for h in range(n2 + 1):
            s = s_bar[a, h]
            W[a, h, 0] = W[a, h, 0] * decay_w - s * sw0
            W[a, h, 1] = W[a, h, 1] * decay_w - s * sw1
            W[a, h, 2] = W[a, h, 2] * decay_w - s * sw2


class AdaptiveBank:
    """Learning steps of several enabled ``AdaptiveElement`` s with equal ``n_inputs`` and
    ``hidden``, done as ONE batch over all their agents (a speed-up: numpy's per-call cost
    dominates at these sizes).

    The bank stacks the elements' weights and forward-pass buffers and re-points each
    element's arrays at its rows, so every element keeps working (``output``, ``W``,
    ``weight_norms``, ``reset``) and sees the bank's updates. Use: each element's
    ``_forward(q)`` (in any order, e.g. when one channel's inputs need another's output),
    then ``learn(errors)`` once with the errors of all agents stacked in element order.
    """

    def __init__(self, elements: list[AdaptiveElement]):
        if not elements or not all(isinstance(el, AdaptiveElement) for el in elements):
            raise ModelError("adaptive_bank.elements", elements, "must be AdaptiveElements")
        shapes = {(el.n_inputs, el.params.hidden) for el in elements}
        if len(shapes) != 1:
            raise ModelError("adaptive_bank.elements", shapes,
                             "need equal n_inputs and hidden sizes")
        if not all(el.params.enabled for el in elements):
            raise ModelError("adaptive_bank.elements", [el.params.enabled for el in elements],
                             "must all be enabled")
        self.elements = list(elements)
        rows = [el.n_agents for el in elements]
        self.n_rows = sum(rows)
        stacked = {name: np.concatenate([getattr(el, name) for el in elements])
                   for name in ("_W", "_V", "_q_bar", "_z", "_s_bar")}
        start = 0
        for el, count in zip(elements, rows, strict=True):
            for name, arr in stacked.items():
                setattr(el, name, arr[start:start + count])
            start += count
        self._W, self._V = stacked["_W"], stacked["_V"]
        self._q_bar, self._z, self._s_bar = stacked["_q_bar"], stacked["_z"], stacked["_s_bar"]

        def column(attr: str) -> np.ndarray:
            return np.concatenate([np.full(c, float(getattr(el, attr)))
                                   for el, c in zip(elements, rows, strict=True)])

        self._pb = np.ascontiguousarray(np.concatenate([
            np.broadcast_to(el.PB, (c, 6, 3)) for el, c in zip(elements, rows, strict=True)]))
        self._alpha = column("_alpha")
        self._leak_w, self._leak_v = column("_leak_w"), column("_leak_v")
        self._rate_w, self._rate_v = column("_rate_w"), column("_rate_v")

    def learn(self, errors: np.ndarray) -> None:
        """One Euler step of (38) for every agent of every element, from the buffers their
        last ``_forward`` left; ``errors`` ``(N, 6)`` stacked in element order."""
        _learn_kernel(self._W, self._V, self._q_bar, self._z, self._s_bar, errors, self._pb,
                      self._alpha, self._leak_w, self._leak_v, self._rate_w, self._rate_v)


def _gain(field: str, value: object) -> np.ndarray:
    arr = np.asarray(value, dtype=float) if not isinstance(value, bool) else None
    if arr is None or arr.shape not in ((), (3,)) or not np.all(np.isfinite(arr)) \
            or np.any(arr <= 0.0):
        raise ModelError(field, value, "must be a number > 0 or three of them")
    return np.broadcast_to(arr, (3,)).astype(float)


def _count(field: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ModelError(field, value, "must be an integer >= 1")
    return int(value)
