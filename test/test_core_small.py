"""Saturation (40), regularised inverse (41)-(42), integrators, references, Hurwitz check, plant (52)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dobc_ros.core.controller import error_signals, hurwitz_problem, regularised_inverse
from dobc_ros.core.errors import ConfigError
from dobc_ros.core.integrate import LinearZOH, rk4_step
from dobc_ros.core.plants import Chen2014Plant, make_plant
from dobc_ros.core.reference import SmoothStep, SumOfSines, chen2014_reference
from dobc_ros.core.saturation import saturate, saturated_mask

from conftest import eq52_terms


# ---- eq. (40)
@pytest.mark.parametrize("lower,upper", [([-2.0, -1.5], [1.8, 1.2]), ([0.0, -1.0], [0.0, 5.0]), ([-np.inf, -1], [np.inf, 1])])
def test_saturation_respects_both_limits(lower, upper, rng):
    lo, hi = np.array(lower), np.array(upper)
    for _ in range(50):
        v = 5 * rng.standard_normal(2)
        u = saturate(v, lo, hi)
        assert np.all(u >= lo) and np.all(u <= hi)
        inside = (v >= lo) & (v <= hi)
        assert_allclose(u[inside], v[inside], rtol=0, atol=0)
        assert_allclose(saturate(u, lo, hi), u)  # idempotent
        assert np.array_equal(saturated_mask(v, lo, hi), ~inside)


# ---- eqs. (41)-(42)
@pytest.mark.parametrize("delta", [1e-3, 0.05, 1.0])
@pytest.mark.parametrize("singular", [False, True])
def test_identity_42_and_bounded_gain(delta, singular, rng):
    for _ in range(20):
        G = rng.standard_normal((3, 3))
        if singular:
            G[:, 2] = G[:, 0] + G[:, 1]
        R = regularised_inverse(G, delta)
        inv = np.linalg.inv(G @ G.T + delta * np.eye(3))
        assert_allclose(G @ R, np.eye(3) - delta * inv, rtol=0, atol=1e-10)
        # ||G^T (GG^T + dI)^-1|| = max s/(s^2+d) <= 1/(2 sqrt(d)): bounded however singular G is
        assert np.linalg.norm(R, 2) <= 1 / (2 * np.sqrt(delta)) * (1 + 1e-12)


def test_regularised_inverse_tends_to_inverse(rng):
    G = rng.standard_normal((2, 2)) + 2 * np.eye(2)
    assert_allclose(regularised_inverse(G, 1e-12), np.linalg.inv(G), rtol=1e-8)


# ---- integrators
def test_rk4_is_fourth_order():
    """Harmonic oscillator x'' = -x: halving h divides the global error by 2^4."""
    f = lambda t, x: np.array([x[1], -x[0]])
    errs = []
    for h in (0.1, 0.05, 0.025):
        x = np.array([1.0, 0.0])
        for i in range(int(round(2.0 / h))):
            x = rk4_step(f, i * h, x, h)
        errs.append(abs(x[0] - np.cos(2.0)))
    for a, b in zip(errs, errs[1:]):
        assert 14 < a / b < 18


@pytest.mark.parametrize("T", [1e-4, 1e-3, 0.1, 10.0])
def test_linear_zoh_is_exact(T, rng):
    M = rng.standard_normal((3, 3))
    A = M @ M.T + 0.5 * np.eye(3)
    x0 = rng.standard_normal(3)
    c = rng.standard_normal(3)
    lam, Q = np.linalg.eigh(A)
    expAT = Q @ np.diag(np.exp(-lam * T)) @ Q.T
    expected = expAT @ x0 + np.linalg.solve(A, (np.eye(3) - expAT) @ c)
    assert_allclose(LinearZOH(A, T)(x0, c), expected, rtol=1e-10, atol=1e-12)
    # matrix argument: each column independently
    X0, C = rng.standard_normal((3, 2)), rng.standard_normal((3, 2))
    out = LinearZOH(A, T)(X0, C)
    for j in range(2):
        assert_allclose(out[:, j], LinearZOH(A, T)(X0[:, j], C[:, j]), rtol=1e-12)


def test_linear_zoh_tiny_rate_keeps_precision():
    """beta*Lambda = 2e-5 at T = 1 ms: x(T) - x0 ~ T (c - A x0) must not cancel to zero."""
    A = 2e-5 * np.eye(7)
    step = LinearZOH(A, 1e-3)(np.zeros(7), np.ones(7))
    assert_allclose(step, 1e-3 * (1 - 1e-8) * np.ones(7), rtol=1e-9)


# ---- e_s, Hurwitz
@pytest.mark.parametrize("k,ok", [([200.0], True), ([0.0], False), ([-1.0], False), ([2.0, 3.0], True),
                                  ([2.0, -1.0], False), ([6.0, 11.0, 6.0], True), ([1.0, 1.0, 1.0], False), ([], True)])
def test_hurwitz_check(k, ok):
    assert (hurwitz_problem(np.array(k)) is None) == ok


#: Hurwitz polynomials with known roots: s + 3; (s + 2)(s + 3); (s + 1)(s + 2)(s + 3), as k = [k_0, ..., k_{n-2}]
ORDERS = {2: [3.0], 3: [6.0, 5.0], 4: [6.0, 11.0, 6.0]}


def _sines(t, order, w, p, a):
    """Rows 0..order: the derivatives of a_j sin(w_j t + p_j), shape (order + 1, m)."""
    return np.array([a * w**i * np.sin(w * t + p + i * np.pi / 2) for i in range(order + 1)])


@pytest.mark.parametrize("n", sorted(ORDERS))
def test_es_bar_is_the_part_of_es_dot_free_of_the_nth_derivative(n, rng):
    """eqs. (28)-(29): along any smooth y(t), y_d(t), d/dt e_s(t) - e^(n)(t) = es_bar(t) (central differences)."""
    m, k = 2, np.array(ORDERS[n])
    wy, py, ay = rng.uniform(0.5, 2, m), rng.uniform(0, 6, m), rng.uniform(0.5, 1.5, m)
    wd, pd, ad = rng.uniform(0.5, 2, m), rng.uniform(0, 6, m), rng.uniform(0.5, 1.5, m)
    sig = lambda t: error_signals(_sines(t, n - 1, wy, py, ay).ravel(), _sines(t, n, wd, pd, ad), k, 7.0, n, m)
    h = 1e-5
    for t in (0.3, 1.7, 4.0):
        es_dot = (sig(t + h).es - sig(t - h).es) / (2 * h)
        e_n = _sines(t, n, wd, pd, ad)[n] - _sines(t, n, wy, py, ay)[n]
        assert_allclose(sig(t).es_bar, es_dot - e_n, rtol=1e-6, atol=1e-6)
        assert_allclose(sig(t).E, _sines(t, n - 1, wd, pd, ad) - _sines(t, n - 1, wy, py, ay), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("n", sorted(ORDERS))
def test_tau_makes_es_decay_at_gamma_and_e_follow_the_hurwitz_poles(n, rng):
    """eq. (31): if x_n' = tau exactly (every other term cancelled), e_s(t) = e_s(0) e^(-gamma t), and e -> 0 at the
    slowest root of s^(n-1) + k_(n-2) s^(n-2) + ... + k_0 (here -1, -2 or -3)."""
    m, k, gamma = 2, np.array(ORDERS[n]), 5.0
    wd, pd, ad = rng.uniform(0.5, 2, m), rng.uniform(0, 6, m), rng.uniform(0.5, 1.5, m)
    Yd = lambda t: _sines(t, n, wd, pd, ad)
    sig = lambda t, x: error_signals(x, Yd(t), k, gamma, n, m)
    f = lambda t, x: np.concatenate((x[m:], sig(t, x).tau))
    x = rng.standard_normal(n * m)
    es0 = sig(0.0, x).es
    h, steps = 1e-3, 8000
    for i in range(steps):
        x = rk4_step(f, i * h, x, h)
        if (i + 1) % 1000 == 0:
            t = (i + 1) * h
            assert_allclose(sig(t, x).es, es0 * np.exp(-gamma * t), rtol=1e-6, atol=1e-10)  # atol: cancellation in e_s of O(1) terms
    slowest = -max(np.roots(np.r_[1.0, k[::-1]]).real) if n > 2 else k[0]
    assert np.abs(sig(steps * h, x).E[0]).max() < 50 * np.exp(-slowest * steps * h) * (1 + np.abs(es0).max())


# ---- references
def _fd_check(ref, order, ts):
    h = 1e-5
    for t in ts:
        Y = ref(t, order)
        for kk in range(order):
            fd = (ref(t + h, order)[kk] - ref(t - h, order)[kk]) / (2 * h)
            assert_allclose(Y[kk + 1], fd, rtol=1e-5, atol=1e-6)


def test_paper_reference_values_and_derivatives():
    ref = chen2014_reference()
    for t in (0.0, 0.7, 3.3, 20.0):
        Y = ref(t, 3)
        assert_allclose(Y[0], [0.5 * (1.6 * np.sin(t) - np.sin(0.5 * t)), 0.5 * (np.sin(t) + np.sin(0.5 * t))], rtol=1e-14, atol=1e-15)
        assert_allclose(Y[2], [0.5 * (-1.6 * np.sin(t) + 0.25 * np.sin(0.5 * t)), 0.5 * (-np.sin(t) - 0.25 * np.sin(0.5 * t))], atol=1e-14)
    _fd_check(ref, 3, [0.3, 2.0, 9.0])


def test_sum_of_sines_with_phase_and_offset():
    ref = SumOfSines(np.array([[1.0, 2.0]]), np.array([[3.0, 0.5]]), np.array([[0.2, -1.0]]), np.array([4.0]))
    assert_allclose(ref(1.0, 0)[0], [4 + np.sin(3.2) + 2 * np.sin(-0.5)])
    _fd_check(ref, 4, [0.1, 1.3])


@pytest.mark.parametrize("smooth", [1, 2, 3])
def test_smooth_step_levels_and_continuity(smooth):
    ref = SmoothStep(np.array([0.0, 1.0]), np.array([2.0, -1.0]), t0=1.0, rise=2.0, smoothness=smooth)
    assert_allclose(ref(0.5, smooth)[0], [0.0, 1.0])
    assert_allclose(ref(3.5, smooth)[0], [2.0, -1.0])
    assert_allclose(ref(2.0, 0)[0], [1.0, 0.0])  # symmetric midpoint
    eps = 1e-7
    for t in (1.0, 3.0):  # C^smooth: every derivative up to `smooth` is continuous at the ends
        assert_allclose(ref(t - eps, smooth), ref(t + eps, smooth), atol=1e-4)
    _fd_check(ref, smooth, [1.3, 2.2, 2.9])


# ---- plant eq. (52), transcribed independently (conftest.eq52_terms)
def test_chen2014_plant_matches_eq52(rng):
    p = Chen2014Plant()
    for _ in range(20):
        x = rng.uniform(-2, 2, 4)
        t = rng.uniform(0, 25)
        u = rng.standard_normal(2)
        F, G, dF, d = eq52_terms(x, t)
        dx = p.dynamics(t, x, u)
        assert_allclose(dx[:2], x[2:], rtol=0, atol=0)
        assert_allclose(dx[2:], F + G @ u + dF + d, rtol=1e-13)
        assert_allclose(p.F(x), F, rtol=1e-14)
        assert_allclose(p.G(x), G, rtol=1e-14)


def test_chen2014_G_is_singular_somewhere():
    assert abs(np.linalg.det(Chen2014Plant().G(np.array([0.0, 0.0, 0.0, 0.0])))) == 0.0


def test_make_plant_checks_orders():
    assert make_plant("chen2014_eq52", 2, 2).m == 2
    with pytest.raises(ConfigError, match="n=2, m=2 but the parameters say n=3"):
        make_plant("chen2014_eq52", 3, 2)
    with pytest.raises(ConfigError, match="unknown plant"):
        make_plant("nope", 2, 2)
