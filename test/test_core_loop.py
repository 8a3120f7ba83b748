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


def _controller(plant, scheme="section5", **kw):
    fz = FuzzySystem(plant.n * plant.m, CENTRES, [2.0])
    gains = ControllerGains(k=np.array([3.0] * (plant.n - 1)), gamma=4.0, beta=0.1, Lambda=0.5 * np.eye(7), delta=0.05)
    return AdaptiveFuzzyController(plant, fz, gains, np.full((7, plant.m), 0.1), 1e-3, scheme, **kw)


def test_section4_raises_on_singular_G():
    ctrl = _controller(Chen2014Plant(), "section4")
    with pytest.raises(SingularGainError, match="singular"):
        ctrl.law(np.zeros(4), np.zeros((3, 2)), np.zeros(2))


def test_section5_is_defined_where_G_is_singular():
    out = _controller(Chen2014Plant(), "section5").law(np.zeros(4), np.ones((3, 2)), np.zeros(2))
    assert np.all(np.isfinite(out.v))


def test_control_laws_match_equations(rng):
    plant = Chen2014Plant()
    x = rng.uniform(-1, 1, 4)
    Yd = rng.standard_normal((3, 2))
    dhat = rng.standard_normal(2)
    c5 = _controller(plant, "section5")
    c4 = _controller(plant, "section4")
    o5 = c5.law(x, Yd, dhat)
    o4 = c4.law(x, Yd, dhat)
    W = c5.W
    ur = -plant.F(x) - W.T @ c5.fuzzy.basis(x) + o5.signals.tau - dhat  # eq. (48)
    assert_allclose(o5.ur, ur, rtol=1e-13)
    G = plant.G(x)
    assert_allclose(o5.v, G.T @ np.linalg.solve(G @ G.T + 0.05 * np.eye(2), ur), rtol=1e-12)  # eq. (41)
    assert_allclose(G @ o4.v, ur, rtol=1e-10)  # eq. (30)


def test_ablations_disable_each_part(rng):
    plant = Chen2014Plant()
    x, Yd, dhat = rng.uniform(-1, 1, 4), rng.standard_normal((3, 2)), np.array([5.0, -5.0])
    full = _controller(plant).law(x, Yd, dhat)
    no_obs = _controller(plant, use_observer=False).law(x, Yd, dhat)
    assert_allclose(no_obs.ur - full.ur, dhat, rtol=1e-12)
    c = _controller(plant, use_fuzzy=False)
    assert np.all(c.W == 0)
    out = c.law(x, Yd, dhat)
    c.update_weights(out)
    assert np.all(c.W == 0)
    assert_allclose(out.ur - full.ur, full.signals.tau * 0 + _controller(plant).W.T @ full.phi, rtol=1e-12)


def test_weight_update_is_the_zoh_of_eq51(rng):
    ctrl = _controller(ConstantGainPlant())
    out = ctrl.law(rng.standard_normal(4), rng.standard_normal((3, 2)), np.zeros(2))
    W0 = ctrl.W.copy()
    # integrate eq. (51) with phi, e_s held, by fine RK4
    W = W0.ravel()
    f = lambda t, w: ctrl.weight_rate(w.reshape(7, 2), out).ravel()
    for _ in range(100):
        W = rk4_step(f, 0.0, W, 1e-5)
    ctrl.update_weights(out)
    assert_allclose(ctrl.W, W.reshape(7, 2), rtol=1e-10, atol=1e-14)
    # and eq. (51) itself: W' = -Lambda (phi e_s^T + beta W)
    assert_allclose(ctrl.weight_rate(W0, out), -0.5 * (np.outer(out.phi, out.signals.es) + 0.1 * W0))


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
