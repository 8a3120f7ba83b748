"""Observer (16)/(46), controllers (30)/(41)/(48), adaptive law (34)/(51), Theorem 2 and the two simulation modes."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dobc_ros.core import plants
from dobc_ros.core.config import validate
from dobc_ros.core.controller import AdaptiveFuzzyController, ControllerGains
from dobc_ros.core.errors import SingularGainError
from dobc_ros.core.fuzzy import FuzzySystem
from dobc_ros.core.integrate import rk4_step
from dobc_ros.core.observer import DisturbanceObserver
from dobc_ros.core.plants import Chen2014Plant
from dobc_ros.core.simulate import simulate

from conftest import ConstantGainPlant

CENTRES = np.array([-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5])


@pytest.mark.parametrize("drive", ["plant_input", "virtual_control"])
def test_observer_error_decays_at_rate_K(drive):
    """Constant d, no uncertainty: D~' = -K D~, so D~(t) = expm(-K t) D~(0) (Theorem 1 with W* = 0)."""
    d = np.array([0.7, -0.4])
    plant = ConstantGainPlant(n=2, m=2, d_const=d)
    K = np.array([[30.0, 5.0], [5.0, 20.0]])
    x0 = np.array([0.1, -0.2, 0.3, 0.0])
    obs = DisturbanceObserver(plant, K, np.zeros(2), x0, 1e-3, drive)
    u_of = lambda t: np.array([np.sin(3 * t), np.cos(2 * t)])

    def rhs(t, s):
        x, z = s[:4], s[4:]
        u = u_of(t)
        b = u if drive == "plant_input" else plant.G(x) @ u  # u_r = G u when nothing saturates
        return np.concatenate((plant.dynamics(t, x, u), obs.rate(z, x, b)))

    s = np.concatenate((x0, obs.zhat))
    h = 1e-4
    lam, Q = np.linalg.eigh(K)
    for i in range(2000):
        s = rk4_step(rhs, i * h, s, h)
        if (i + 1) % 250 == 0:
            t = (i + 1) * h
            expected = Q @ np.diag(np.exp(-lam * t)) @ Q.T @ d
            assert_allclose(d - obs.estimate(s[:4], s[4:]), expected, rtol=1e-6, atol=1e-9)


def test_sampled_observer_converges_for_constant_disturbance():
    d = np.array([0.5, 0.25])
    plant = ConstantGainPlant(d_const=d)
    obs = DisturbanceObserver(plant, 50 * np.eye(2), np.zeros(2), np.zeros(4), 1e-3, "plant_input")
    x = np.zeros(4)
    u = np.zeros(2)
    for _ in range(500):
        x_next = x
        for _ in range(10):
            x_next = rk4_step(lambda t, xx: plant.dynamics(t, xx, u), 0.0, x_next, 1e-4)
        obs.update(x, x_next, u)
        x = x_next
    assert_allclose(obs.estimate(x), d, rtol=1e-3)  # no O(KT) bias (KT = 0.05 here)


def test_observer_gain_change_keeps_estimate(rng):
    obs = DisturbanceObserver(Chen2014Plant(), 200 * np.eye(2), np.array([0.3, -0.1]), np.array([0, 0.1, -0.1, 0.1]), 1e-3)
    x = rng.standard_normal(4)
    before = obs.estimate(x)
    obs.set_gain(50 * np.eye(2), x)
    assert_allclose(obs.estimate(x), before, rtol=1e-13)
    assert_allclose(obs.K, 50 * np.eye(2))


GAMMA = 4.0


def _controller(plant, scheme="section5", delta=0.05, Lambda=None, W0=0.1, **kw):
    fz = FuzzySystem(plant.n * plant.m, CENTRES, [2.0])
    Lambda = 0.5 * np.eye(7) if Lambda is None else Lambda
    gains = ControllerGains(k=np.array([3.0] * (plant.n - 1)), gamma=GAMMA, beta=0.1, Lambda=Lambda, delta=delta)
    return AdaptiveFuzzyController(plant, fz, gains, np.full((7, plant.m), W0), 1e-3, scheme, **kw)


def test_section4_raises_on_singular_G():
    ctrl = _controller(Chen2014Plant(), "section4")
    with pytest.raises(SingularGainError, match="singular"):
        ctrl.law(np.zeros(4), np.zeros((3, 2)), np.zeros(2))


def test_section5_is_defined_where_G_is_singular():
    out = _controller(Chen2014Plant(), "section5").law(np.zeros(4), np.ones((3, 2)), np.zeros(2))
    assert np.all(np.isfinite(out.v))


def test_section4_law_gives_the_closed_loop_error_equation(rng):
    """Eq. (30) applied to the true plant (52): since e_s' = e^(n) + es_bar and e^(n) = y_d^(n) - x_n', the error obeys
    e_s' = -gamma e_s + (W^T phi - dF) + (Dhat - d), the equation Theorem 2 starts from. x_n' comes from the plant."""
    plant = Chen2014Plant()
    ctrl = _controller(plant, "section4")
    for _ in range(20):
        x, t = rng.uniform(-1, 1, 4), rng.uniform(0, 10)
        Yd, dhat = rng.standard_normal((3, 2)), rng.standard_normal(2)
        out = ctrl.law(x, Yd, dhat)
        xn_dot = plant.dynamics(t, x, out.v)[2:]
        es_dot = Yd[2] - xn_dot + out.signals.es_bar
        expected = -GAMMA * out.signals.es + ctrl.fuzzy.output(ctrl.W, x) - plant.delta_F(x) + dhat - plant.d(x, t)
        assert_allclose(es_dot, expected, rtol=1e-9, atol=1e-9)


def test_section5_law_tends_to_section4_as_delta_vanishes(rng):
    """Eq. (41) where G is invertible: |v(delta) - G^-1 u_r| = O(delta) (identity (42)), with the same u_r (48) = (30)."""
    plant = Chen2014Plant()
    x = np.array([0.3, -0.6, 0.5, 0.8])
    assert np.linalg.svd(plant.G(x), compute_uv=False).min() > 0.1
    Yd, dhat = rng.standard_normal((3, 2)), rng.standard_normal(2)
    o4 = _controller(plant, "section4").law(x, Yd, dhat)
    errs = []
    for delta in (1e-2, 1e-4, 1e-6):
        o5 = _controller(plant, "section5", delta=delta).law(x, Yd, dhat)
        assert_allclose(o5.ur, o4.ur, rtol=1e-14, atol=1e-14)
        errs.append(np.abs(o5.v - o4.v).max())
    for a, b in zip(errs, errs[1:]):
        assert 50 < a / b < 200, errs


def test_ablations_equal_the_full_law_without_their_part(rng):
    """use_observer=False is the full law at Dhat = 0; use_fuzzy=False is the full law with W = 0, and W never adapts."""
    plant = Chen2014Plant()
    x, Yd, dhat = rng.uniform(-1, 1, 4), rng.standard_normal((3, 2)), np.array([5.0, -5.0])
    full = _controller(plant)
    assert np.abs(full.law(x, Yd, dhat).v - full.law(x, Yd, np.zeros(2)).v).max() > 1e-2  # Dhat matters in the full law
    assert_allclose(_controller(plant, use_observer=False).law(x, Yd, dhat).v, full.law(x, Yd, np.zeros(2)).v, rtol=1e-14)
    no_fuzzy, zero_w = _controller(plant, use_fuzzy=False), _controller(plant, W0=0.0)
    assert np.abs(zero_w.law(x, Yd, dhat).v - full.law(x, Yd, dhat).v).max() > 1e-3  # W matters in the full law
    for _ in range(3):
        out = no_fuzzy.law(x, Yd, dhat)
        assert_allclose(out.v, zero_w.law(x, Yd, dhat, np.zeros((7, 2))).v, rtol=1e-14)
        no_fuzzy.update_weights(out)
        assert np.all(no_fuzzy.W == 0)
        assert np.all(no_fuzzy.weight_rate(no_fuzzy.W, out) == 0)


@pytest.mark.parametrize("diagonal", [True, False])
def test_weight_update_is_the_exact_solution_of_eq51(rng, diagonal):
    """With phi and e_s held over a period, eq. (51) W' = -Lambda (phi e_s^T + beta W) is linear with the fixed point
    W* = -phi e_s^T / beta, so W(t) = W* + expm(-beta Lambda t) (W0 - W*): update_weights must give it at t = T,
    and weight_rate integrated by fine RK4 must follow it (diagonal Lambda and a full SPD one)."""
    M = rng.standard_normal((7, 7))
    Lambda = 0.5 * np.eye(7) if diagonal else M @ M.T / 7 + 0.2 * np.eye(7)
    ctrl = _controller(ConstantGainPlant(), Lambda=Lambda)
    ctrl.W = rng.standard_normal((7, 2))
    out = ctrl.law(rng.standard_normal(4), rng.standard_normal((3, 2)), np.zeros(2))
    W0, beta, T = ctrl.W.copy(), 0.1, 1e-3
    W_star = -np.outer(out.phi, out.signals.es) / beta
    lam, Q = np.linalg.eigh(beta * Lambda)
    exact = lambda t: W_star + Q @ np.diag(np.exp(-lam * t)) @ Q.T @ (W0 - W_star)
    assert_allclose(ctrl.weight_rate(W_star, out), 0.0, atol=1e-12)
    W = W0.ravel()
    f = lambda t, w: ctrl.weight_rate(w.reshape(7, 2), out).ravel()
    for _ in range(10):
        W = rk4_step(f, 0.0, W, T / 10)
    assert_allclose(W.reshape(7, 2), exact(T), rtol=1e-12, atol=1e-14)
    ctrl.update_weights(out)
    assert_allclose(ctrl.W, exact(T), rtol=1e-12, atol=1e-14)
    assert np.abs(ctrl.W - W0).max() > 1e-6  # the update moved W: the comparison is not vacuous


def test_theorem2_lyapunov_function_decreases():
    """Well-posed plant (constant invertible G), no dF, no d: W* = 0, D = 0, so
    V = |e_s|^2/2 + |D~|^2/2 + tr(W^T Lambda^-1 W)/2 must decrease along Section 4 (eqs. 30, 31, 34, 16)."""
    plant = ConstantGainPlant()
    ctrl = _controller(plant, "section4")
    Lam_inv = np.linalg.inv(ctrl.gains.Lambda)
    x0 = np.array([0.3, -0.2, 0.1, 0.4])
    obs = DisturbanceObserver(plant, 10 * np.eye(2), np.array([0.5, -0.5]), x0, 1e-3, "plant_input")
    ref = lambda t: np.array([[np.sin(t), np.cos(t)], [np.cos(t), -np.sin(t)], [-np.sin(t), -np.cos(t)]])

    def unpack(s):
        return s[:4], s[4:6], s[6:].reshape(7, 2)

    def rhs(t, s):
        x, z, W = unpack(s)
        out = ctrl.law(x, ref(t), obs.estimate(x, z), W)
        return np.concatenate((plant.dynamics(t, x, out.v), obs.rate(z, x, out.v), ctrl.weight_rate(W, out).ravel()))

    def V(t, s):
        x, z, W = unpack(s)
        out = ctrl.law(x, ref(t), obs.estimate(x, z), W)
        Dt = -obs.estimate(x, z)
        return 0.5 * out.signals.es @ out.signals.es + 0.5 * Dt @ Dt + 0.5 * np.trace(W.T @ Lam_inv @ W)

    s = np.concatenate((x0, obs.zhat, ctrl.W.ravel()))
    h = 1e-3
    Vs = [V(0.0, s)]
    for i in range(3000):
        s = rk4_step(rhs, i * h, s, h)
        Vs.append(V((i + 1) * h, s))
    Vs = np.array(Vs)
    assert np.all(np.diff(Vs) < 0), f"V increased at step {np.argmax(np.diff(Vs) >= 0)}"
    assert Vs[-1] < 0.05 * Vs[0]


@pytest.fixture
def test_plant_registered(monkeypatch):
    monkeypatch.setitem(plants.BUILTIN_PLANTS, "test_constant_gain", ConstantGainPlant)


def _wellposed(**kw):
    base = dict(plant="test_constant_gain", saturation_lower=[-50.0, -50.0], saturation_upper=[50.0, 50.0],
                k=[3.0], gamma=4.0, observer_gain=[20.0], initial_weights=[0.0], adaptation_gain=[1.0], beta=0.1)
    return validate(base | kw)[0]


def test_sampled_mode_converges_to_continuous(test_plant_registered):
    ref = simulate(_wellposed(control_rate=100.0, integration_step=1 / 6400), "continuous", 2.0)
    assert ref.divergence is None
    errs = []
    for rate in (100.0, 200.0, 400.0, 800.0):
        r = simulate(_wellposed(control_rate=rate, integration_step=1 / 6400), "sampled", 2.0)
        every = int(rate / 100)
        diff = r.data[::every, 1:5] - ref.data[:, 1:5]
        assert_allclose(r.data[::every, 0], ref.data[:, 0], atol=1e-12)
        errs.append(np.abs(diff).max())
    for a, b in zip(errs, errs[1:]):
        assert a / b > 1.6, errs  # ZOH sampling error is O(T)
    assert errs[-1] < 5e-3


def test_continuous_mode_is_step_converged(test_plant_registered):
    a = simulate(_wellposed(control_rate=100.0, integration_step=1 / 400), "continuous", 2.0)
    b = simulate(_wellposed(control_rate=100.0, integration_step=1 / 1600), "continuous", 2.0)
    assert_allclose(a.data, b.data, rtol=0, atol=1e-5)


def test_wellposed_loop_tracks(test_plant_registered):
    r = simulate(_wellposed(), "sampled", 10.0)
    assert r.divergence is None
    e = r.column("e")
    assert np.abs(e[r.data[:, 0] > 5]).max() < 0.05
