"""The adaptive element (37)-(38), (54)-(61) with NOTES 5: P, the update law, its Lyapunov
argument, the e-modification, batching and the ablation switch."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from control.adaptive import (
    AdaptiveBank,
    AdaptiveElement,
    AdaptiveParams,
    error_dynamics_matrix,
    lyapunov_matrix,
)
from dynamics.errors import ModelError

DT = 0.02


def element(n=3, n_inputs=4, kp=16.0, kd=4.0, dt=DT, **kwargs) -> AdaptiveElement:
    params = AdaptiveParams(**{"hidden": 5, "lyapunov_q": (64.0, 4.0), **kwargs})
    return AdaptiveElement(params, kp, kd, n, dt, n_inputs)


def sigma_bar(z: np.ndarray, alpha: float) -> np.ndarray:
    return np.concatenate([[1.0], 1.0 / (1.0 + np.exp(-alpha * z))])


def sigma_bar_prime(z: np.ndarray, alpha: float) -> np.ndarray:
    """(n2 + 1, n2) Jacobian of sigma_bar with its zero first row (NOTES 5)."""
    s = 1.0 / (1.0 + np.exp(-alpha * z))
    return np.vstack([np.zeros(z.size), np.diag(alpha * s * (1.0 - s))])


@pytest.mark.parametrize("kp,kd,q", [(16.0, 4.0, (64.0, 64.0, 512.0, 1.0, 1.0, 1.0)),
                                     (120.0, 12.0, 2400.0),
                                     ([1.0, 4.0, 9.0], [2.0, 2.0, 5.0], (3.0, 0.5))])
def test_P_solves_the_lyapunov_equation_and_is_positive_definite(kp, kd, q):
    el = AdaptiveElement(AdaptiveParams(lyapunov_q=q), kp, kd, 1, DT, 2)
    residual = el.A.T @ el.P + el.P @ el.A + el.Q
    assert np.abs(residual).max() < 1e-9 * np.abs(el.Q).max()
    np.testing.assert_allclose(el.P, el.P.T)
    assert np.linalg.eigvalsh(el.P).min() > 0.0
    np.testing.assert_array_equal(el.PB, el.P[:, 3:])  # B = [0; I]


def test_A_is_the_error_dynamics_of_the_pd_loop():
    a = error_dynamics_matrix([1.0, 2.0, 3.0], 4.0)
    e = np.array([1.0, -1.0, 0.5, 0.2, 0.3, -0.4])
    # e_ddot = -K_p e - K_d e_dot for v_a = Delta (56)-(57)
    np.testing.assert_allclose(a @ e, [0.2, 0.3, -0.4, -1.0 - 0.8, 2.0 - 1.2, -1.5 + 1.6])


def test_lyapunov_matrix_refuses_an_unstable_A():
    with pytest.raises(ModelError, match="adaptive.P"):
        lyapunov_matrix(np.eye(6), np.eye(6))


def test_update_is_the_formula_of_notes_5():
    """One Euler step equals W_dot, V_dot of (38) built with explicit sigma_bar' matrices;
    the e-modification leak enters as its exact decay exp(-gamma kappa |e| dt)."""
    el = element(n=2, n_inputs=3, alpha=1.7, gamma_w=1.5, gamma_v=0.7, kappa=2.0,
                 initial_weight_scale=2.0, seed=5)
    rng = np.random.default_rng(2)
    el.set_weights(W=rng.normal(0.0, 0.5, el.W.shape))
    W0, V0 = el.W, el.V
    e = rng.normal(0.0, 0.3, (2, 6))
    q = rng.normal(0.0, 1.0, (2, 3))
    out = el.step(e, q)
    p = el.params
    for i in range(2):
        q_bar = np.concatenate([[1.0], q[i]])
        z = V0[i].T @ q_bar
        sb, sbp = sigma_bar(z, p.alpha), sigma_bar_prime(z, p.alpha)
        np.testing.assert_allclose(out[i], W0[i].T @ sb, atol=1e-12)  # (37)
        r = (e[i] @ el.P @ np.vstack([np.zeros((3, 3)), np.eye(3)]))  # (e^T P B)^T
        norm = np.linalg.norm(e[i])
        learn_w = -np.outer(sb - sbp @ V0[i].T @ q_bar, r) * p.gamma_w
        learn_v = -p.gamma_v * np.outer(q_bar, r @ W0[i].T @ sbp)
        want_w = W0[i] * np.exp(-p.gamma_w * p.kappa * norm * DT) + DT * learn_w
        want_v = V0[i] * np.exp(-p.gamma_v * p.kappa * norm * DT) + DT * learn_v
        np.testing.assert_allclose(el.W[i], want_w, atol=1e-12)
        np.testing.assert_allclose(el.V[i], want_v, atol=1e-12)


def test_with_r_zero_the_weights_only_decay_and_with_e_zero_they_hold():
    el = element(n=1, initial_weight_scale=1.0)
    rng = np.random.default_rng(4)
    el.set_weights(W=rng.normal(0.0, 1.0, el.W.shape))
    # an error with r = B^T P e = 0 but |e| > 0: only the e-modification acts
    null = np.linalg.svd(el.PB.T)[2][3:]  # (3, 6) basis of the kernel of B^T P
    e = (null.T @ np.array([0.3, -0.2, 0.5]))[None, :]
    np.testing.assert_allclose(e @ el.PB, 0.0, atol=1e-12)
    q = rng.normal(0.0, 1.0, (1, 4))
    p = el.params
    norms = [el.weight_norms()]
    W0, V0 = el.W, el.V
    for _ in range(200):
        el.update(e, q)
        norms.append(el.weight_norms())
    w_norm = np.array([n[0][0] for n in norms])
    v_norm = np.array([n[1][0] for n in norms])
    assert np.all(np.diff(w_norm) < 0.0) and np.all(np.diff(v_norm) < 0.0)
    steps = 200 * DT * p.kappa * np.linalg.norm(e)
    np.testing.assert_allclose(el.W, W0 * np.exp(-p.gamma_w * steps), rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(el.V, V0 * np.exp(-p.gamma_v * steps), rtol=1e-9, atol=1e-13)
    # e = 0: nothing to learn and, e-modification being proportional to |e|, no leak either
    W1, V1 = el.W, el.V
    el.update(np.zeros((1, 6)), q)
    np.testing.assert_array_equal(el.W, W1)
    np.testing.assert_array_equal(el.V, V1)


def test_update_decreases_the_lyapunov_W_part_in_a_computable_case():
    """V = 0 makes sigma_bar = (1, 1/2, ...) constant and sigma_bar' V^T q_bar = 0, so Delta =
    W*^T sigma_bar is matched exactly by W = W*. At the steady error of (56), e = -A^-1 B
    (v_a - Delta), the step changes 1/2 tr(W~ Gamma^-1 W~^T) by -dt (r . W~^T sigma_bar) =
    -dt e^T Q e / 2 < 0 to first order (kappa = 0): the term that cancels against the e-part
    in (45)."""
    el = element(n=1, n_inputs=2, kappa=0.0, initial_weight_scale=0.0, hidden=4)
    rng = np.random.default_rng(7)
    w_star = rng.normal(0.0, 1.0, el.W.shape[1:])
    el.set_weights(W=(w_star + rng.normal(0.0, 0.5, w_star.shape))[None])
    q = rng.normal(0.0, 1.0, (1, 2))
    sb = sigma_bar(np.zeros(4), 1.0)
    delta = w_star.T @ sb
    v_a = el.output(q)[0]
    np.testing.assert_allclose(v_a, el.W[0].T @ sb)
    b = np.vstack([np.zeros((3, 3)), np.eye(3)])
    e = -np.linalg.solve(el.A, b @ (v_a - delta))

    def w_part(W):
        tilde = W - w_star
        return 0.5 * np.trace(tilde @ tilde.T) / el.params.gamma_w

    before = w_part(el.W[0])
    el.update(e[None, :], q)
    change = w_part(el.W[0]) - before
    r = el.PB.T @ e
    # first order: -dt e^T Q e / 2; the Euler step adds |dW|^2 / (2 gamma) exactly
    first = -DT * 0.5 * e @ el.Q @ e
    second = 0.5 * DT**2 * el.params.gamma_w * (sb @ sb) * (r @ r)
    assert change < 0.0
    assert change == pytest.approx(first + second, rel=1e-9)
    assert abs(second) < 0.05 * abs(first)


def test_lyapunov_function_does_not_increase_along_the_error_dynamics():
    """With V = 0 frozen (gamma_v = 0) the law is linear in W and sigma_bar' V^T q_bar = 0,
    so for Delta = W*^T sigma_bar, kappa = 0, the closed loop e_dot = A e + B (v_a - Delta)
    with (38) has dV/dt = -e^T Q e / 2 for V = e^T P e / 2 + tr(W~ Gamma^-1 W~^T) / 2 (39):
    the sampled run must never let it grow beyond Euler-sized noise."""
    dt = 1e-3
    el = element(n=1, n_inputs=2, dt=dt, gamma_v=0.0, kappa=0.0, gamma_w=5.0,
                 initial_weight_scale=0.0, lyapunov_q=(20.0, 5.0))
    rng = np.random.default_rng(11)
    w_star = rng.normal(0.0, 1.0, el.W.shape[1:])
    delta = w_star.T @ sigma_bar(np.zeros(el.params.hidden), 1.0)
    b = np.vstack([np.zeros((3, 3)), np.eye(3)])
    e = np.array([0.3, -0.2, 0.1, 0.0, 0.5, 0.0])

    def lyapunov(e, W):
        tilde = W - w_star
        return 0.5 * e @ el.P @ e + 0.5 * np.trace(tilde @ tilde.T) / el.params.gamma_w

    values, dissipated = [], 0.0
    for k in range(3000):
        q = np.array([[np.sin(2.0 * k * dt), np.cos(0.7 * k * dt)]])
        values.append(lyapunov(e, el.W[0]))
        dissipated += dt * 0.5 * e @ el.Q @ e
        v_a = el.step(e[None, :], q)[0]
        for _ in range(4):
            e = e + dt / 4 * (el.A @ e + b @ (v_a - delta))
    values = np.array(values)
    assert np.max(np.diff(values)) < 1e-5 * values[0]
    assert values[0] - values[-1] == pytest.approx(dissipated, rel=0.02)
    assert values[-1] < 0.9 * values[0]


def test_disabled_element_outputs_exactly_zero_and_never_learns():
    el = element(enabled=False, initial_weight_scale=1.0)
    W0, V0 = el.W, el.V
    rng = np.random.default_rng(0)
    for _ in range(20):
        e, q = rng.normal(size=(3, 6)), rng.normal(size=(3, 4))
        np.testing.assert_array_equal(el.step(e, q), 0.0)
        np.testing.assert_array_equal(el.output(q), 0.0)
        el.update(e, q)
    np.testing.assert_array_equal(el.W, W0)
    np.testing.assert_array_equal(el.V, V0)


def test_shapes_and_seeded_reset():
    el = element(n=3, n_inputs=4, hidden=5, seed=9)
    assert el.V.shape == (3, 5, 5) and el.W.shape == (3, 6, 3)
    np.testing.assert_array_equal(el.W, 0.0)  # zero output at start: the baseline law
    V0 = el.V
    rng = np.random.default_rng(1)
    for _ in range(10):
        el.step(rng.normal(size=(3, 6)), rng.normal(size=(3, 4)))
    assert not np.allclose(el.W, 0.0)
    el.reset()
    np.testing.assert_array_equal(el.V, V0)
    np.testing.assert_array_equal(el.W, 0.0)
    other = element(n=3, n_inputs=4, hidden=5, seed=10)
    assert not np.allclose(other.V, V0)


def test_agents_are_independent():
    batch = element(n=3, initial_weight_scale=1.0)
    singles = [element(n=1, initial_weight_scale=1.0) for _ in range(3)]
    for i, single in enumerate(singles):
        single.set_weights(V=batch.V[i:i + 1])
    rng = np.random.default_rng(3)
    for _ in range(30):
        e, q = rng.normal(0, 0.2, (3, 6)), rng.normal(size=(3, 4))
        out = batch.step(e, q)
        for i, single in enumerate(singles):
            np.testing.assert_allclose(out[i], single.step(e[i:i + 1], q[i:i + 1])[0],
                                       atol=1e-13)
    for i, single in enumerate(singles):
        np.testing.assert_allclose(batch.W[i], single.W[0], atol=1e-13)


def test_bank_learns_exactly_as_its_elements_would():
    def pair():
        a = element(n=2, kp=16.0, kd=4.0, seed=1, lyapunov_q=(64.0, 1.0))
        b = element(n=2, kp=120.0, kd=12.0, seed=2, lyapunov_q=(2400.0, 1.0), gamma_v=1.0,
                    alpha=0.5)
        return a, b

    solo, fused = pair(), pair()
    bank = AdaptiveBank(list(fused))
    rng = np.random.default_rng(5)
    for _ in range(25):
        e = rng.normal(0.0, 0.2, (4, 6))
        q = rng.normal(0.0, 1.0, (4, 4))
        outs_solo = [solo[0].step(e[:2], q[:2]), solo[1].step(e[2:], q[2:])]
        outs_fused = [fused[0]._forward(q[:2]), fused[1]._forward(q[2:])]
        bank.learn(e)
        for want, got in zip(outs_solo, outs_fused, strict=True):
            np.testing.assert_allclose(got, want, atol=1e-13)
    for s, f in zip(solo, fused, strict=True):
        np.testing.assert_allclose(f.W, s.W, atol=1e-13)
        np.testing.assert_allclose(f.V, s.V, atol=1e-13)
        np.testing.assert_allclose(f.weight_norms()[0], s.weight_norms()[0], atol=1e-13)


def test_bank_refuses_mismatched_or_disabled_elements():
    with pytest.raises(ModelError, match="adaptive_bank"):
        AdaptiveBank([element(hidden=4), element(hidden=5)])
    with pytest.raises(ModelError, match="adaptive_bank"):
        AdaptiveBank([element(), element(enabled=False)])


@pytest.mark.parametrize("change,field", [
    (dict(hidden=0), "adaptive.hidden"),
    (dict(alpha=0.0), "adaptive.alpha"),
    (dict(gamma_w=-1.0), "adaptive.gamma_w"),
    (dict(kappa=float("nan")), "adaptive.kappa"),
    (dict(lyapunov_q=(1.0, -1.0)), "adaptive.lyapunov_q"),
    (dict(lyapunov_q=(1.0, 2.0, 3.0)), "adaptive.lyapunov_q"),
    (dict(input_scales=0.0), "adaptive.input_scales"),
    (dict(seed=-1), "adaptive.seed"),
    (dict(enabled="yes"), "adaptive.enabled"),
])
def test_bad_parameters_raise_naming_the_field(change, field):
    with pytest.raises(ModelError) as info:
        dataclasses.replace(AdaptiveParams(), **change)
    assert info.value.field == field


def test_bad_inputs_raise_naming_the_field():
    el = element(n=2, n_inputs=4)
    with pytest.raises(ModelError, match="adaptive.q"):
        el.output(np.zeros((2, 3)))
    with pytest.raises(ModelError, match="adaptive.e"):
        el.update(np.full((2, 6), np.nan), np.zeros((2, 4)))
    with pytest.raises(ModelError, match="adaptive.kp"):
        AdaptiveElement(AdaptiveParams(), -1.0, 4.0, 1, DT, 2)
    with pytest.raises(ModelError, match="adaptive.input_scales"):
        AdaptiveElement(AdaptiveParams(input_scales=(1.0, 2.0)), 16.0, 4.0, 1, DT, 3)
