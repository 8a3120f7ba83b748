"""The float paths of the core equal the generic numpy paths, and each equation has the property it must have.

Each float path (eq. (52) plant on floats, RK4 on floats, 2 x 2 closed form of
eq. (41), element-wise diagonal Lambda in eq. (51), element-wise diagonal K in
eq. (46), vectorised sum of sines, CSV rows joined once) is compared with an
independent generic computation, and the scalar functions that
dobc_ros.core.compiled compiles are held to properties of their equation
(RK4's order, eq. (41)'s normal equations, the observer's exact recovery of a
constant disturbance, the singular set of eq. (52)'s G). Tolerances are stated
per test: "bit for bit" where the same IEEE operations run in the same order,
otherwise a relative tolerance of a few ulps (``math.exp`` and numpy's SIMD
``exp`` differ by 1 ulp for some arguments, BLAS may fuse a multiply-add).
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from dobc_ros.core import compiled
from dobc_ros.core import sampled as sampled_mod
from dobc_ros.core.build import build_plant
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.controller import CLOSED_FORM_CONDITION, AdaptiveFuzzyController, ControllerGains, closed_form_solve, error_signals, regularised_inverse, regularised_solve
from dobc_ros.core.errors import ConfigError, DivergenceError
from dobc_ros.core.fuzzy import FuzzySystem
from dobc_ros.core.integrate import LinearZOH, rk4_floats, rk4_step
from dobc_ros.core.observer import DisturbanceObserver
from dobc_ros.core.plant_library import NearSingularPlant, ThirdOrderPlant, TwoLinkArm
from dobc_ros.core.plants import Chen2014Plant, Plant, eq52_dynamics, eq52_F, eq52_G
from dobc_ros.core.records import read_csv, write_csv
from dobc_ros.core.reference import SumOfSines, chen2014_reference
from dobc_ros.core.sampled import SampledLoop
from dobc_ros.core.simulate import simulate
from dobc_ros.core.step import PlantStepper

from ros_helpers import ROOT

#: relative tolerance where math.exp / FMA rounding may differ by an ulp or two per operation
ULPS = 1e-13


def _states(seed: int, scale: float, count: int = 200) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return scale * rng.standard_normal((count, 4)), 5.0 * rng.standard_normal((count, 2)), rng.uniform(0.0, 25.0, count)


def _generic_dynamics(p: Plant, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Eq. (3) composed term by term from the array versions (what Plant.dynamics did before the fused path)."""
    F, G = p.F_array(x), p.G_array(x)  # type: ignore[attr-defined]
    lumped = p.uncertainty_gain * p.delta_F(x) + p.disturbance_gain * p.d(x, p.disturbance_frequency_scale * t)
    return np.concatenate((x[2:], F + G @ u + lumped))


# --------------------------------------------------------------------------- plant (52)

@pytest.mark.parametrize("seed,scale", [(0, 0.1), (1, 1.0), (2, 3.0)])
@pytest.mark.parametrize("gains", [(1.0, 1.0, 1.0), (0.0, 1.0, 2.0), (0.5, 0.0, 0.3)])
def test_fused_chen2014_dynamics_equals_the_composition(seed, scale, gains):
    p = Chen2014Plant(uncertainty_gain=gains[0], disturbance_gain=gains[1], disturbance_frequency_scale=gains[2])
    X, U, ts = _states(seed, scale)
    for x, u, t in zip(X, U, ts):
        fused = p.dynamics(t, x, u)
        assert fused.shape == (4,) and fused.dtype == np.float64
        assert_allclose(fused, _generic_dynamics(p, t, x, u), rtol=ULPS, atol=ULPS)
        assert_allclose(fused, Plant.dynamics(p, t, x, u), rtol=ULPS, atol=ULPS)
        assert_allclose(p.F(x), p.F_array(x), rtol=ULPS, atol=ULPS)  # math on floats vs numpy's ufuncs
        assert_allclose(p.G(x), p.G_array(x), rtol=ULPS, atol=ULPS)


def test_eq52_terms_at_hand_computed_states():
    """F and G of eq. (52) at states where the formulas reduce to numbers computed by hand."""
    assert eq52_F(0.0, 0.0, 0.0, 0.0) == (0.0, 0.0)
    assert eq52_F(1.0, 0.0, 2.0, 0.0) == (4.0, 0.0)            # (1 + 1) * 2 + 0, sin(0) + 0
    assert eq52_F(0.0, 2.0, 3.0, 0.0) == (5.0, 12.0)           # (1 + 0) * 3 + 2 e^0, 0 + 3 * 4
    assert eq52_G(0.0, 0.0, 0.0, 0.0) == (0.0, 1.0, 0.0, 1.0)  # G11 = -1 + 1 + 0, G21 = 1 - 1, G22 = 1 - 0
    # the singular set of the class docstring: x12 x22 = 0 and x11 x22 = 0 give a zero first column, at any x21
    for x11, x12, x21 in [(0.3, 0.0, -1.2), (1.5, 0.0, 0.4), (-2.0, 0.7, 3.0)]:
        g11, _, g21, _ = eq52_G(x11, x12, x21, 0.0)
        assert g11 == 0.0 and g21 == 0.0
    # x' = [x21, x22, F + G u + ...]: with no uncertainty or disturbance, the acceleration is exactly F + G u
    x, u = (0.2, -0.4, 0.7, 0.1), (1.5, -0.5)
    (F1, F2), (g11, g12, g21, g22) = eq52_F(*x), eq52_G(*x)
    dx = eq52_dynamics(3.0, x, u, (0.0, 0.0, 1.0))
    assert dx[:2] == (0.7, 0.1)
    assert_allclose(dx[2:], [F1 + g11 * u[0] + g12 * u[1], F2 + g21 * u[0] + g22 * u[1]], rtol=1e-15)


def test_numpy_evaluation_gives_inf_where_math_raises():
    """The eq. (52) functions evaluated with numpy (F_array, G_array) return inf/nan instead of raising."""
    p = Chen2014Plant()
    with pytest.raises(OverflowError):
        eq52_F(0.1, 0.2, 0.3, -3000.0)                          # math.exp(1500)
    with np.errstate(all="ignore"):
        F = p.F_array(np.array([0.1, 0.2, 0.3, -3000.0]))
        assert F[0] == np.inf and np.isfinite(F[1])
        assert np.isnan(p.G_array(np.array([np.inf, 0.2, 0.3, 0.4]))[0, 0])   # sin(inf)


@pytest.mark.parametrize("x", [[0.1, 0.2, 0.3, 2000.0], [0.1, 800.0, 0.3, 2.0], [1e200, 0.2, 0.3, 0.4],
                               [np.inf, 0.2, 0.3, 0.4], [0.1, np.nan, 0.3, 0.4]])
def test_fused_chen2014_overflow_falls_back_to_numpy(x):
    """math.exp/pow raise OverflowError, math.sin(inf) ValueError: the array path's inf/nan come back instead."""
    p = Chen2014Plant()
    x = np.array(x)
    u = np.array([0.5, -0.3])
    with np.errstate(all="ignore"):
        assert_array_equal(p.dynamics(1.0, x, u), Plant.dynamics(p, 1.0, x, u))
        assert_array_equal(p.F(x), p.F_array(x))
        assert_array_equal(p.G(x), p.G_array(x))
        stepper = PlantStepper(p, np.array([-10.0, -10.0]), np.array([10.0, 10.0]), 1e-3, 2, 1e3)
        generic = x
        for i in range(2):
            generic = rk4_step(lambda tt, xx: Plant.dynamics(p, tt, xx, u), 1.0 + i * 1e-3, generic, 1e-3)
        assert_array_equal(stepper.advance(1.0, x, u), generic)
        assert not np.all(np.isfinite(stepper.advance(1.0, x, u)))
        with pytest.raises(DivergenceError):
            stepper.check(1.002, stepper.advance(1.0, x, u), ["a", "b", "c", "d"])


def test_a_subclass_overriding_a_term_gets_the_generic_composition():
    class Shifted(Chen2014Plant):
        name = "test_shifted_chen"

        def d(self, x, t):
            return super().d(x, t) + 1.0

    p = Shifted()
    assert p.dynamics_floats is None and Chen2014Plant().dynamics_floats is not None
    X, U, ts = _states(5, 1.0, 20)
    for x, u, t in zip(X, U, ts):
        assert_array_equal(p.dynamics(t, x, u), Plant.dynamics(p, t, x, u))
        assert_allclose(p.dynamics(t, x, u)[2:] - Chen2014Plant().dynamics(t, x, u)[2:], [1.0, 1.0], rtol=1e-12)


def test_delta_G_is_skipped_only_where_it_is_zero():
    assert not Chen2014Plant.has_delta_G and not NearSingularPlant.has_delta_G and not ThirdOrderPlant.has_delta_G
    assert TwoLinkArm.has_delta_G
    arm = TwoLinkArm(model_error=0.3)
    rng = np.random.default_rng(4)
    for _ in range(20):
        x, u = rng.standard_normal(4), rng.standard_normal(2)
        expected = arm.delta_F(x) + arm.delta_G(x) @ u + arm.d(x, 0.7)
        assert_allclose(arm.true_lumped(x, 0.7, u), expected, rtol=1e-12, atol=1e-12)
    p = NearSingularPlant(gain_determinant=0.1)
    for _ in range(20):
        x, u = rng.standard_normal(4), rng.standard_normal(2)
        assert_array_equal(p.true_lumped(x, 0.7, u), p.delta_F(x) + p.d(x, 0.7))  # + 0 @ u: bit for bit


# --------------------------------------------------------------------------- RK4 on floats

@pytest.mark.parametrize("h", [1e-3, 0.05])
def test_rk4_on_floats_is_rk4_bit_for_bit(h):
    p = Chen2014Plant()
    step = rk4_floats(eq52_dynamics)
    X, U, ts = _states(7, 0.5, 50)
    for x, u, t in zip(X, U, ts):
        on_floats = step(t, x.tolist(), u.tolist(), p.dynamics_params, h)
        on_arrays = rk4_step(p.dynamics, t, x, h, u)
        assert_array_equal(np.array(on_floats), on_arrays)


def test_rk4_on_floats_has_fourth_order_accuracy():
    """x' = A x (two damped oscillators): the one-step error against expm is O(h^5), so halving h divides it by ~32."""
    A = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [-4.0, 0.0, -0.4, 0.0], [0.0, -9.0, 0.0, -0.2]])
    from scipy.linalg import expm

    def f(t, x, u, p):
        return tuple(float(v) for v in A @ np.array(x))

    step, x0 = rk4_floats(f), (1.0, -0.5, 0.3, 0.8)
    errs = [np.abs(np.array(step(0.0, x0, (), (), h)) - expm(A * h) @ np.array(x0)).max() for h in (0.04, 0.02)]
    assert 20.0 < errs[0] / errs[1] < 45.0 and errs[1] < 1e-7, errs


def test_plant_stepper_fast_path_equals_the_array_path():
    p = Chen2014Plant()
    stepper = PlantStepper(p, np.array([-3.0, -3.0]), np.array([3.0, 3.0]), 2.5e-4, 4, 1e3)
    X, U, ts = _states(8, 0.5, 50)
    for x, u, t in zip(X, U, ts):
        generic = x
        for i in range(4):
            generic = rk4_step(p.dynamics, t + i * 2.5e-4, generic, 2.5e-4, u)
        assert_array_equal(stepper.advance(t, x, u), generic)


@pytest.mark.parametrize("bad,label", [(np.nan, "non-finite state b"), (np.inf, "non-finite state b"), (2e3, "|b| = 2000")])
def test_divergence_check_fast_path_still_raises(bad, label):
    stepper = PlantStepper(Chen2014Plant(), np.zeros(2), np.zeros(2), 1e-3, 1, 1e3)
    stepper.check(0.0, np.array([999.0, -999.0, 0.0, 1e3]), list("abcd"))  # sum |x| > bound, max |x| = bound: passes
    with pytest.raises(DivergenceError, match=label.replace("|", r"\|")):
        stepper.check(0.0, np.array([0.1, bad, 0.0, 0.0]), list("abcd"))


# --------------------------------------------------------------------------- eq. (41)

def _reference_solve(G: np.ndarray, delta: float, ur: np.ndarray) -> np.ndarray:
    A = G @ G.T + delta * np.eye(G.shape[0])
    return G.T @ np.linalg.solve(A, ur)


@pytest.mark.parametrize("m", [2, 3, 5])
@pytest.mark.parametrize("delta", [5e-4, 0.05, 1.0])
@pytest.mark.parametrize("kind", ["random", "near_singular", "singular"])
def test_regularised_solve_equals_the_solve(m, delta, kind, rng):
    for _ in range(50):
        G = rng.standard_normal((m, m))
        if kind != "random":
            G[:, -1] = G[:, 0] + (1e-4 * rng.standard_normal(m) if kind == "near_singular" else 0.0)
        ur = rng.standard_normal(m)
        v = regularised_solve(G, delta, ur)
        assert v.shape == (m,)
        # closed form and LU both lose ~cond(A) ulps in y = A^-1 u_r, then v = G^T y:
        # norm-wise |dv| <= 10 eps (cond(A) |G| |y| + |v|)
        A = G @ G.T + delta * np.eye(m)
        y = np.linalg.solve(A, ur)
        atol = 10.0 * 2.2e-16 * (np.linalg.cond(A) * np.linalg.norm(G, 2) * np.abs(y).max() + np.abs(v).max())
        assert_allclose(v, _reference_solve(G, delta, ur), rtol=0, atol=atol)
        assert_allclose(v, regularised_inverse(G, delta) @ ur, rtol=0, atol=atol)
        assert_allclose(regularised_solve(G, delta, ur, delta * np.eye(m)), v, rtol=0, atol=0)


def test_closed_form_solves_the_regularised_normal_equations(rng):
    """Eq. (41) is the minimiser of |G v - u_r|^2 + delta |v|^2: (G^T G + delta I) v = G^T u_r."""
    for _ in range(200):
        G, ur, delta = rng.standard_normal((2, 2)), rng.standard_normal(2), rng.uniform(1e-3, 1.0)
        ok, v1, v2 = closed_form_solve(*G.ravel().tolist(), delta, *ur.tolist(), CLOSED_FORM_CONDITION)
        if not ok:
            continue
        v = np.array([v1, v2])
        assert_allclose((G.T @ G + delta * np.eye(2)) @ v, G.T @ ur, rtol=0, atol=1e-10 * (1 + np.abs(G.T @ ur).max()))
    # an ill-conditioned A is refused, so that the caller takes the LU
    assert closed_form_solve(1.0, 1.0, 1.0, 1.0, 1e-9, 1.0, 0.0, CLOSED_FORM_CONDITION)[0] is False


def test_regularised_solve_ill_conditioned_2x2_uses_the_lu_bit_for_bit(rng):
    for _ in range(50):
        G = rng.standard_normal((2, 2))
        G[:, 1] = G[:, 0] * 3.0
        ur = rng.standard_normal(2)
        assert_array_equal(regularised_solve(G, 1e-6, ur), regularised_inverse(G, 1e-6) @ ur)


# --------------------------------------------------------------------------- eqs. (28), (29), (31)

@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("m", [1, 2, 3])
def test_error_signals_equal_the_accumulating_loop(n, m, rng):
    for _ in range(50):
        x, Yd, k = rng.standard_normal(n * m), rng.standard_normal((n + 1, m)), rng.uniform(0.5, 5.0, n - 1)
        E = Yd[:n] - x.reshape(n, m)
        es, es_bar = E[n - 1].copy(), np.zeros(m)
        for i in range(n - 1):
            es += k[i] * E[i]
            es_bar += k[i] * E[i + 1]
        sig = error_signals(x, Yd, k, 2.5, n, m)
        for got, want in ((sig.E, E), (sig.es, es), (sig.es_bar, es_bar), (sig.tau, Yd[n] + 2.5 * es + es_bar)):
            assert_array_equal(got, want)  # bit for bit: the same operations in the same order


# --------------------------------------------------------------------------- eq. (51), diagonal Lambda

def _controller(Lambda: np.ndarray, r: int) -> AdaptiveFuzzyController:
    fuzzy = FuzzySystem(4, np.linspace(-1.5, 1.5, r), np.array([2.0]))
    gains = ControllerGains(k=np.array([2.0]), gamma=3.0, beta=0.4, Lambda=Lambda, delta=0.05)
    W0 = np.random.default_rng(3).standard_normal((r, 2))
    return AdaptiveFuzzyController(Chen2014Plant(), fuzzy, gains, W0, period=1e-3)


@pytest.mark.parametrize("r", [7, 49])
@pytest.mark.parametrize("diag", ["scalar", "vector"])
def test_diagonal_lambda_elementwise_equals_dense(r, diag, rng):
    lam = 0.01 * np.ones(r) if diag == "scalar" else rng.uniform(0.005, 0.5, r)
    Lambda = np.diag(lam)
    ctrl = _controller(Lambda, r)
    dense_zoh = LinearZOH(0.4 * Lambda + 1e-300 * (np.ones((r, r)) - np.eye(r)), 1e-3)  # forced through eigh
    assert not dense_zoh.diagonal
    for _ in range(10):
        x = rng.standard_normal(4)
        out = ctrl.law(x, rng.standard_normal((3, 2)), rng.standard_normal(2))
        W = ctrl.W.copy()
        outer = np.outer(out.phi, out.signals.es)
        assert_allclose(ctrl.weight_rate(W, out), -Lambda @ (outer + 0.4 * W), rtol=0, atol=0)
        expected = dense_zoh(W, -Lambda @ outer)
        ctrl.update_weights(out)
        assert_allclose(ctrl.W, expected, rtol=1e-12, atol=1e-15)


def test_non_diagonal_lambda_keeps_the_dense_product(rng):
    r = 7
    B = rng.standard_normal((r, r))
    Lambda = 0.01 * (np.eye(r) + 0.1 * (B + B.T) / 2)
    ctrl = _controller(Lambda, r)
    x = rng.standard_normal(4)
    out = ctrl.law(x, rng.standard_normal((3, 2)), rng.standard_normal(2))
    W = ctrl.W.copy()
    assert_allclose(ctrl.weight_rate(W, out), -Lambda @ (np.outer(out.phi, out.signals.es) + 0.4 * W), rtol=1e-14)
    ctrl.update_weights(out)
    assert_allclose(ctrl.W, LinearZOH(0.4 * Lambda, 1e-3)(W, -Lambda @ np.outer(out.phi, out.signals.es)), rtol=1e-13)


# --------------------------------------------------------------------------- eq. (46), diagonal K

@pytest.mark.parametrize("drive", ["virtual_control", "plant_input"])
@pytest.mark.parametrize("K", [np.diag([200.0, 200.0]), np.diag([50.0, 300.0]), np.array([[200.0, 20.0], [20.0, 150.0]])])
def test_observer_update_equals_the_matrix_formula(drive, K, rng):
    p = Chen2014Plant()
    for _ in range(20):
        x, x_next, b = rng.standard_normal(4), rng.standard_normal(4), rng.standard_normal(2)
        obs = DisturbanceObserver(p, K, rng.standard_normal(2), x, 1e-3, drive)
        zhat = obs.zhat.copy()
        drive_term = p.F_array(x) + (b if drive == "virtual_control" else p.G_array(x) @ b)
        measured = (x_next[2:] - x[2:]) / 1e-3 - drive_term
        dhat_next = LinearZOH(K, 1e-3)(zhat + K @ x[2:], K @ measured)
        obs.update(x, x_next, b)
        assert_allclose(obs.zhat, dhat_next - K @ x_next[2:], rtol=1e-12, atol=1e-9)
        assert_allclose(obs.estimate(x_next), dhat_next, rtol=1e-12, atol=1e-9)


def test_observer_recovers_a_constant_disturbance_without_bias():
    """Where x_n' = F(x_k) + u_r + D over each period (D constant), the sampled update makes the estimate
    error shrink by exactly e^{-kT} per period: no O(KT) bias, at any K T (here K T = 0.2 and 20)."""
    p = Chen2014Plant()
    D = np.array([0.7, -1.3])
    for K, T in ((200.0, 1e-3), (200.0, 0.1)):
        x = np.array([0.1, -0.2, 0.3, 0.05])
        obs = DisturbanceObserver(p, K * np.eye(2), np.zeros(2), x, T)  # Dhat(0) = 0
        err, floor = [np.abs(obs.estimate(x) - D).max()], []
        for _ in range(30):
            ur = np.array([0.2, -0.1]) - p.F(x) - D  # a drive that keeps the (open-loop unstable) plant bounded
            x_next = x.copy()
            x_next[2:] = x[2:] + T * (p.F(x) + ur + D)
            x_next[:2] = x[:2] + T * x[2:]
            obs.update(x, x_next, ur)
            x = x_next
            err.append(np.abs(obs.estimate(x) - D).max())
            # rounding floor: ulps of K x_n and of the measured increment (x_n,k+1 - x_n,k) / T
            floor.append(1e-14 * (K + 1.0 / T) * (1.0 + np.abs(x).max()))
        decay = math.exp(-K * T)
        assert_allclose(err[1] / err[0], decay, rtol=1e-3)
        for a, b, eps in zip(err, err[1:], floor):
            assert b <= a * decay * (1 + 1e-6) + eps  # down to rounding, never a bias


# --------------------------------------------------------------------------- reference

@pytest.mark.parametrize("order", [0, 1, 2, 3, 5])
@pytest.mark.parametrize("shape", [(2, 2), (3, 1), (1, 4)])
def test_vectorised_sum_of_sines_equals_the_loop(order, shape, rng):
    ref = SumOfSines(rng.standard_normal(shape), rng.uniform(0.1, 3.0, shape), rng.uniform(-3, 3, shape),
                     rng.standard_normal(shape[0]))
    ts = rng.uniform(0.0, 50.0, 40)
    table = ref.table(ts, order)
    assert table.shape == (40, order + 1, shape[0])
    for i, t in enumerate(ts):
        Y = ref(t, order)
        assert Y.shape == (order + 1, shape[0])
        assert_allclose(Y, ref.loop(t, order), rtol=1e-15, atol=1e-15)
        assert_array_equal(table[i], Y)
        # and against the analytic derivatives, independently of both
        k = np.arange(order + 1)[:, None, None]
        analytic = np.sum(ref.a * ref.w**k * np.sin(ref.w * t + ref.p + k * np.pi / 2), axis=2)
        analytic[0] += ref.offsets
        assert_allclose(Y, analytic, rtol=1e-12, atol=1e-12)


def test_simulate_reference_blocks_do_not_change_the_run(monkeypatch):
    values, _ = validate(load_params_file(ROOT / "config" / "paper_sec5_working.yaml"))
    whole = simulate(values, "sampled", 0.2).data
    monkeypatch.setattr(sampled_mod, "REFERENCE_BLOCK", 7)
    assert_array_equal(simulate(values, "sampled", 0.2).data, whole)
    ref = chen2014_reference()
    assert_array_equal(whole[:, 5:7], np.array([ref(k * 1e-3, 2)[0] for k in range(201)]))


# --------------------------------------------------------------------------- records

def test_write_csv_is_byte_identical_to_csv_writer(tmp_path, rng):
    data = rng.standard_normal((30, 5)) * 10.0 ** rng.integers(-300, 300, (30, 5))
    data[0] = [np.nan, np.inf, -np.inf, -0.0, 0.0]
    data[1] = [1.0, 0.1, 1 / 3, 5e-324, 1.7976931348623157e308]
    cols = ["t", "x1_1", "x1_2", "e_1", "w_norm"]
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(cols)
    for row in data:
        w.writerow([repr(float(v)) for v in row])
    write_csv(tmp_path / "a.csv", cols, data)
    assert (tmp_path / "a.csv").read_bytes() == buf.getvalue().encode()
    back_cols, back = read_csv(tmp_path / "a.csv")
    assert back_cols == cols
    assert_array_equal(back, data)


# --------------------------------------------------------------------------- the whole loop

def test_sampled_loop_matches_the_generic_plant_path(monkeypatch):
    """The sampled run with every fast path of the plant switched off agrees to rounding (math.exp vs np.exp)."""
    values, _ = validate(load_params_file(ROOT / "config" / "paper_sec5_working.yaml"))
    fast = simulate(values, "sampled", 1.0).data
    monkeypatch.setattr(Chen2014Plant, "F", Chen2014Plant.F_array)
    monkeypatch.setattr(Chen2014Plant, "G", Chen2014Plant.G_array)
    monkeypatch.setattr(Chen2014Plant, "dynamics", Plant.dynamics)
    monkeypatch.setattr(Chen2014Plant, "dynamics_floats", None)
    monkeypatch.setattr(Chen2014Plant, "__init__", Plant.__init__)
    slow = simulate(values, "sampled", 1.0).data
    assert build_plant(values).dynamics_floats is None
    assert_allclose(fast, slow, rtol=0, atol=1e-11)


def test_paper_sec5_diverges_cleanly_in_both_modes():
    """The printed settings diverge (docs/reproduction/FINDINGS.md): the run stops at the first sample whose state
    is not finite, keeps every sample before it (all finite), and the two discretisations of the same closed loop
    (laws held over T, or inside the ODE) diverge within a few periods of each other."""
    values, _ = validate(load_params_file(ROOT / "config" / "paper_sec5.yaml"))
    runs = {mode: simulate(values, mode, 3.0) for mode in ("sampled", "continuous")}
    for res in runs.values():
        assert res.divergence is not None and "non-finite state" in str(res.divergence)
        assert res.data.shape[0] == round(res.divergence.t / 1e-3) and np.all(np.isfinite(res.data))
        assert_allclose(res.data[:, 0], np.arange(res.data.shape[0]) * 1e-3, rtol=0, atol=1e-12)
    assert abs(runs["sampled"].divergence.t - runs["continuous"].divergence.t) < 0.005


def test_shipped_paper_config_runs_on_the_float_paths():
    """The paper scenario has a float form for the plant and is covered by the compiled loop (public API)."""
    values, _ = validate(load_params_file(ROOT / "config" / "paper_sec5_working.yaml"))
    assert build_plant(values).dynamics_floats is eq52_dynamics
    loop = SampledLoop(values)
    assert compiled.unsupported(loop.stepper, loop.obs, loop.ctrl, loop.ref) is None


def test_sampled_loop_parameter_change_applies_from_the_next_sample_and_refusals_change_nothing():
    values, _ = validate(load_params_file(ROOT / "config" / "paper_sec5_working.yaml"))
    runs = []
    for change in ({}, {"gamma": 6.0}):
        loop = SampledLoop(values)
        x, v = loop.x0, []
        for k in range(200):
            if k == 100 and change:
                for bad in ({"n": 3}, {"gamma": 0.1}, {"no_such_parameter": 1.0}):
                    with pytest.raises(ConfigError):
                        loop.set_params(bad, x)
                assert loop.params["gamma"] == 3.0
                loop.set_params(change, x)
                assert loop.params["gamma"] == 6.0
            s = loop.output(k, x)
            v.append(s.out.v)
            x = loop.update(s)
        runs.append(np.array(v))
    assert_array_equal(runs[1][:100], runs[0][:100])  # samples before the change are untouched
    assert np.all(np.any(runs[1][100:] != runs[0][100:], axis=1)[:5])  # and from sample 100 on the law differs
    assert_array_equal(runs[0], simulate(values, "sampled", 0.199).column("v"))  # the loop simulate() runs
