"""The learned lumped-disturbance model of the receding-horizon controller (dobc_ros.analysis.learned).

Pure numpy (and casadi for the symbolic basis, skipped without it); tolerances stated per test.
"""

import numpy as np
import pytest

from dobc_ros.analysis.learned import (
    RecursiveLeastSquares,
    feature_count,
    polynomial_features,
    quadratic_features,
    replayed_fit,
    replayed_fit_from_csv,
)

RNG = np.random.default_rng(16)


def test_the_basis_holds_the_constant_every_state_and_every_product_once():
    x = np.array([2.0, 3.0, 5.0])
    psi = quadratic_features(x)
    assert psi.size == feature_count(3) == 10
    assert psi[0] == 1.0 and list(psi[1:4]) == [2.0, 3.0, 5.0]
    assert sorted(psi[4:]) == sorted([4.0, 6.0, 10.0, 9.0, 15.0, 25.0])


def test_a_cubic_basis_holds_every_monomial_up_to_degree_three_once():
    x = np.array([2.0, 3.0])
    psi = polynomial_features(x, 3)
    assert psi.size == feature_count(2, 3) == 10
    assert sorted(psi) == sorted([1.0, 2.0, 3.0, 4.0, 6.0, 9.0, 8.0, 12.0, 18.0, 27.0])
    assert feature_count(4, 3) == 35 and feature_count(4) == 15


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_the_symbolic_basis_is_the_numpy_basis(degree):
    ca = pytest.importorskip("casadi")
    xs = ca.SX.sym("x", 4)
    f = ca.Function("psi", [xs], [polynomial_features(xs, degree)])
    for _ in range(20):
        x = RNG.normal(size=4)
        assert np.max(np.abs(np.asarray(f(x)).ravel() - polynomial_features(x, degree))) < 1e-14


def test_without_forgetting_it_recovers_a_model_in_its_span():
    # y = Theta^T psi(x) exactly: least squares over 400 random states must give Theta back; the ridge of
    # 1/p0 = 1e-6 biases it by ~1e-9 at most here (tolerance 1e-6)
    theta = RNG.normal(size=(feature_count(4), 2))
    fit = RecursiveLeastSquares(feature_count(4), 2, forgetting=1.0, p0=1e6)  # no forgetting: no cap
    for _ in range(400):
        psi = quadratic_features(RNG.normal(size=4))
        fit.update(psi, psi @ theta)
    assert np.max(np.abs(fit.theta - theta)) < 1e-6


def test_forgetting_follows_a_model_that_changes_and_no_forgetting_does_not():
    # the model switches halfway; with a memory of 50 updates the fit is on the new one 500 updates later
    # (error < 1e-3), with no forgetting it stays a blend of the two (error > 0.1)
    before, after = RNG.normal(size=(feature_count(2), 1)), RNG.normal(size=(feature_count(2), 1))
    fits = {lam: RecursiveLeastSquares(feature_count(2), 1, forgetting=lam) for lam in (1.0, 0.98)}
    for k in range(1000):
        psi = quadratic_features(RNG.normal(size=2))
        for fit in fits.values():
            fit.update(psi, psi @ (before if k < 500 else after))
    assert np.max(np.abs(fits[0.98].theta - after)) < 1e-3
    assert np.max(np.abs(fits[1.0].theta - after)) > 0.1


def test_the_covariance_is_capped_when_nothing_excites_it_and_the_excited_direction_still_learns():
    # one regressor over and over: with forgetting the covariance of the unexcited directions grows as
    # lam^-k without the cap (0.9^-500 ~ 1e23); its eigenvalues must stay at the cap, and the fit along the
    # regressor must still reach the data (1e-9; a cap that scaled the whole covariance stalls at ~1e-4)
    fit = RecursiveLeastSquares(feature_count(2), 1, forgetting=0.9, p0=10.0, max_eigenvalue=50.0)
    psi = quadratic_features(np.array([0.3, -0.2]))
    for _ in range(500):
        fit.update(psi, np.array([1.0]))
    assert np.max(np.linalg.eigvalsh(fit.P)) <= 50.0 * (1 + 1e-12)
    assert abs(fit.predict(psi)[0] - 1.0) < 1e-9


def test_the_learned_plan_model_is_the_estimate_at_the_measured_state_and_varies_away_from_it():
    ca = pytest.importorskip("casadi")
    from dobc_ros.analysis.receding import RecedingSettings, planning_model

    n, m = 2, 2
    xs, us, ts = ca.SX.sym("x", 4), ca.SX.sym("u", 2), ca.SX.sym("t")
    f_known = ca.Function("known", [xs, us, ts], [ca.vertcat(xs[2], xs[3], us)])
    fit = RecursiveLeastSquares(feature_count(4), m, forgetting=1.0)
    fit.theta = RNG.normal(size=fit.theta.shape)
    x, dhat, u = np.array([0.1, -0.2, 0.3, 0.05]), np.array([0.4, -0.7]), np.zeros(2)
    f = planning_model(RecedingSettings(model="learned"), f_known, n, m, x, dhat, fit)
    assert np.max(np.abs(np.asarray(f(x, u, 0.0)).ravel()[2:] - dhat)) < 1e-12
    away = x + np.array([0.5, 0.0, 0.0, 0.0])
    expected = dhat + fit.predict(quadratic_features(away)) - fit.predict(quadratic_features(x))
    assert np.max(np.abs(np.asarray(f(away, u, 0.0)).ravel()[2:] - expected)) < 1e-12
    assert np.max(np.abs(expected - dhat)) > 1e-3
    held = planning_model(RecedingSettings(model="nominal"), f_known, n, m, x, dhat, None)
    assert np.max(np.abs(np.asarray(held(away, u, 0.0)).ravel()[2:] - dhat)) < 1e-12


def test_a_replayed_log_gives_the_model_behind_it_and_skips_rows_that_are_not_finite():
    # a log of 300 rows (20 ms apart) whose estimates are Theta^T psi(x) exactly, with a diverged tail of nan:
    # the replay (memory 1e6 s: forgetting 1 - 2e-8) must give Theta back (ridge 1/p0 = 1e-6: 1e-6), and the nan
    # rows must not reach the fit (with them it would be nan)
    theta = RNG.normal(size=(feature_count(4), 2))
    states = RNG.normal(size=(300, 4))
    estimates = np.array([quadratic_features(x) @ theta for x in states])
    states[-5:] = np.nan
    fit = replayed_fit(states, estimates, 0.02, 1e6, p0=1e6)
    assert np.max(np.abs(fit.theta - theta)) < 1e-6
    assert fit.forgetting == 1.0 - 0.02 / 1e6
    with pytest.raises(ValueError, match="as many states as estimates"):
        replayed_fit(states, estimates[:-1], 0.02, 10.0)
    with pytest.raises(ValueError, match="spacing < memory"):
        replayed_fit(states, estimates, 20.0, 10.0)


def test_a_run_csv_is_replayed_with_its_states_and_estimates_in_the_order_of_the_fit(tmp_path):
    # a CSV in dobc-sim's columns with others (yd, e, u) beside them: its fit must be the array replay's exactly
    # (same updates in the same order: 0 difference), and so must the fit of the same CSV with its columns in
    # another order (taken by name, not by position); the states' order matters (swapped: > 1e-3 off)
    from dobc_ros.core.labels import state_labels, vector_labels
    from dobc_ros.core.records import write_csv

    t = np.arange(200) * 0.02
    states, estimates = RNG.normal(size=(200, 4)), RNG.normal(size=(200, 2))
    cols = ["t", *state_labels(2, 2), *vector_labels("yd", 2), *vector_labels("e", 2), *vector_labels("u", 2),
            *vector_labels("dhat", 2)]
    rows = np.column_stack([t, states, RNG.normal(size=(200, 6)), estimates])
    direct = replayed_fit(states, estimates, 0.02, 10.0)
    order = [0, 12, 11, 4, 3, 2, 1, *range(5, 11)]
    for name, c, r in (("run.csv", cols, rows), ("shuffled.csv", [cols[i] for i in order], rows[:, order])):
        write_csv(tmp_path / name, c, r)
        from_csv = replayed_fit_from_csv(tmp_path / name, 10.0)
        assert np.max(np.abs(from_csv.theta - direct.theta)) == 0.0 and from_csv.forgetting == direct.forgetting
    swapped = replayed_fit(states[:, [1, 0, 2, 3]], estimates, 0.02, 10.0)
    assert np.max(np.abs(swapped.theta - direct.theta)) > 1e-3


def test_an_observation_that_is_not_finite_or_overflows_leaves_the_fit_as_it_was():
    # a state escaping towards the divergence bound gives features that overflow (found by the printed-band
    # Monte-Carlo of the receding controller, where eigh then failed on a nan covariance and ended the batch):
    # such rows must be refused, the fit unchanged to the bit, and the next finite row used as usual
    fit = RecursiveLeastSquares(feature_count(4, 2), 2, 0.99)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.normal(size=4)
        assert fit.update(polynomial_features(x, 2), np.array([x[0] * x[1], x[2]]))
    theta, P = fit.theta.copy(), fit.P.copy()
    x = rng.normal(size=4)
    assert not fit.update(polynomial_features(x, 2), np.array([np.nan, 0.0]))
    with np.errstate(over="ignore"):
        huge = polynomial_features(np.full(4, 1e200), 2)
    assert not fit.update(huge, np.zeros(2))
    assert not fit.update(np.full(theta.shape[0], 1e300), np.zeros(2)), "finite features whose update overflows"
    assert np.array_equal(fit.theta, theta) and np.array_equal(fit.P, P)
    assert fit.update(polynomial_features(x, 2), np.array([x[0] * x[1], x[2]]))
    assert not np.array_equal(fit.theta, theta)
