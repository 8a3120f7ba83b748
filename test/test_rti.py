"""Real-time iteration of the receding-horizon problem (dobc_ros.analysis.rti): the box QP and the planner.

The box QP is checked against an exhaustive search over active sets; the planner, iterated to convergence,
against IPOPT on the same transcription (dobc_ros.analysis.optimal); the parametric planning model against
the one IPOPT's plans are made with. casadi is the ``analysis`` extra (skipped without it).
"""

import itertools
from pathlib import Path

import numpy as np
import pytest

from dobc_ros.analysis.rti import box_qp
from dobc_ros.core.config import load_params_file, validate

ROOT = Path(__file__).resolve().parents[1]
PRINTED = ROOT / "config" / "paper_sec5.yaml"


def enumerated_box_qp(H, g, lower, upper):
    """The minimiser by trying every assignment of (free, at lower, at upper): exact for small q."""
    q = g.size
    best, arg = np.inf, None
    for act in itertools.product((0, 1, 2), repeat=q):
        x = np.where(np.array(act) == 1, lower, np.where(np.array(act) == 2, upper, 0.0))
        free = np.array(act) == 0
        if free.any():
            x[free] = np.linalg.solve(H[np.ix_(free, free)], -(g[free] + H[np.ix_(free, ~free)] @ x[~free]))
            if np.any(x < lower - 1e-12) or np.any(x > upper + 1e-12):
                continue
        f = 0.5 * x @ H @ x + g @ x
        if f < best:
            best, arg = f, x
    return arg


@pytest.mark.parametrize("seed", range(40))
def test_box_qp_finds_the_enumerated_minimiser(seed):
    # random strictly convex QPs with 1-4 unknowns and a box that cuts the unconstrained minimiser in most draws;
    # the exhaustive search over 3^q active sets is the reference; tolerance 1e-9 on x (both are exact methods)
    rng = np.random.default_rng(seed)
    q = int(rng.integers(1, 5))
    A = rng.normal(size=(q + 2, q))
    H = A.T @ A + 1e-3 * np.eye(q)
    g = rng.normal(size=q) * 5.0
    lower, upper = -rng.uniform(0.0, 1.0, q), rng.uniform(0.0, 1.0, q)
    res = box_qp(H, g, lower, upper, x0=rng.uniform(lower, upper))
    assert res.converged
    assert np.max(np.abs(res.x - enumerated_box_qp(H, g, lower, upper))) < 1e-9


def test_box_qp_kkt_on_larger_ill_conditioned_problems():
    # 60 unknowns, condition ~1e8 (the planner's Hessian near a singular G is like that): the result is in the box,
    # free variables have zero gradient and bound ones a gradient pointing outwards (KKT), to 1e-8 relative
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = 60
        Q, _ = np.linalg.qr(rng.normal(size=(q, q)))
        H = (Q * np.logspace(-6, 2, q)) @ Q.T
        H = 0.5 * (H + H.T)
        g = rng.normal(size=q) * 10.0
        lower, upper = -rng.uniform(0.1, 1.0, q), rng.uniform(0.1, 1.0, q)
        res = box_qp(H, g, lower, upper)
        assert res.converged
        x, grad = res.x, H @ res.x + g
        assert np.all(x >= lower) and np.all(x <= upper)
        scale = 1e-8 * (1.0 + np.max(np.abs(g)))
        free = (x > lower) & (x < upper)
        assert np.max(np.abs(grad[free]), initial=0.0) < scale
        assert np.all(grad[x <= lower] >= -scale) and np.all(grad[x >= upper] <= scale)


def test_box_qp_without_active_bounds_is_the_newton_step():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(8, 5))
    H, g = A.T @ A, rng.normal(size=5)
    x = np.linalg.solve(H, -g)
    res = box_qp(H, g, x - 1.0, x + 1.0)
    assert res.converged and np.allclose(res.x, x, atol=1e-12)


def values_of(**overrides):
    params = load_params_file(PRINTED)
    params.update(overrides)
    return validate(params)[0]


@pytest.fixture(scope="module")
def ca():
    return pytest.importorskip("casadi")


@pytest.mark.parametrize("model", ["nominal", "held", "true", "learned"])
def test_parametric_model_equals_the_per_plan_model(ca, model):
    # the RTI planner builds one model with its held terms as a parameter; with planning_parameters it must be the
    # model IPOPT's plans are built from (planning_model) at any state, input and time: 1e-12
    from dobc_ros.analysis.learned import RecursiveLeastSquares, feature_count, polynomial_features
    from dobc_ros.analysis.receding import RecedingSettings, nominal_plant, parametric_planning_model, planning_model, planning_parameters
    from dobc_ros.analysis.symbolic import checked_dynamics
    from dobc_ros.core.build import build_plant

    values = values_of()
    rng = np.random.default_rng(1)
    x0 = np.asarray(values["initial_state"], dtype=float)
    st = RecedingSettings(model=model)
    known = build_plant(values) if model == "true" else nominal_plant(values)
    f_known = checked_dynamics(known, x0)
    fit = None
    if model == "learned":
        fit = RecursiveLeastSquares(feature_count(4, st.learn_degree), 2, 0.99)
        for _ in range(30):  # a non-trivial Theta
            x = rng.normal(size=4)
            fit.update(polynomial_features(x, st.learn_degree), np.array([np.sin(x[0] * x[3]), x[1] * x[2]]))
    fp = parametric_planning_model(st, f_known, 2, 2)
    dhat = rng.normal(size=2)
    f = planning_model(st, f_known, 2, 2, x0, dhat, fit)
    p = planning_parameters(st, 2, x0, dhat, fit)
    for _ in range(20):
        x, u, t = rng.normal(size=4), rng.normal(size=2), float(rng.uniform(0.0, 25.0))
        a = np.asarray(f(x, u, t), dtype=float).ravel()
        b = np.asarray(fp(x, u, t, p), dtype=float).ravel()
        assert np.max(np.abs(a - b)) < 1e-12


def test_rti_converges_to_the_ipopt_cost(ca):
    # Gauss-Newton on the transcription of dobc_ros.analysis.optimal must converge to a stationary point of the
    # problem IPOPT solves (plant (52), nominal model with a held Dhat, working band, H = 0.5 s from 0.2 off the
    # reference, so u1 sits at a band end over most of the horizon). From IPOPT's optimum with its nodes and inputs
    # perturbed (inputs by 1 % of the band), 100 damped steps must close the nodes' defects (< 1e-9) and reach
    # IPOPT's cost, evaluated by single shooting, to 1e-7 relative (measured 4e-8 at 1e-6 damping). The inputs
    # themselves are not compared: near x22 = 0 the cost hardly depends on u1 (the two differ by up to 0.4 of 57
    # at equal cost). Undamped (0; the closed loop's default 1e-9 too), the same iteration cycles (defects ~1e-3):
    # checked as the break case.
    from dobc_ros.analysis.optimal import Problem, solve
    from dobc_ros.analysis.receding import RecedingSettings, nominal_plant, parametric_planning_model, planning_model
    from dobc_ros.analysis.rti import RTIPlanner
    from dobc_ros.analysis.symbolic import checked_dynamics
    from dobc_ros.analysis.verify import initial_guesses, reference_states
    from dobc_ros.core.build import build_reference

    values = values_of()
    lower = np.asarray(values["saturation_lower"]) * np.array([15.0, 2.5])
    upper = np.asarray(values["saturation_upper"]) * np.array([15.0, 2.5])
    reference = build_reference(values)
    x3 = reference_states(reference, np.array([3.0]), 2, 2)[0] + np.array([0.2, -0.2, 0.0, 0.0])
    known = nominal_plant(values)
    f_known = checked_dynamics(known, x3)
    st = RecedingSettings(model="nominal")
    dhat = np.array([0.05, -0.1])
    N = 10
    p = Problem(planning_model(st, f_known, 2, 2, x3, dhat, None), 2, 2, reference, x3, x3, lower, upper, 3.0, N,
                0.05, 4, 3.0, "l2", 1e3)
    _, X, U = initial_guesses(known, p, 1)[0]
    best = solve(p, X, U, tol=1e-12)
    assert best.success
    assert np.mean(np.isclose(best.U, lower) | np.isclose(best.U, upper)) > 0.5, "the band should bind here"
    rng = np.random.default_rng(0)
    Xp = best.X + rng.normal(scale=1e-3, size=best.X.shape)
    Up = best.U + 0.01 * (upper - lower) * rng.uniform(-1.0, 1.0, best.U.shape)

    def defect(planner, plan):
        t_nodes = 3.0 + 0.05 * np.arange(N)
        ends = np.asarray(planner._interval(plan.X[:N].T, plan.U.T, t_nodes[None, :], np.tile(dhat[:, None], (1, N)))[0])
        return float(np.max(np.abs(ends.T.reshape(N, 4, 4)[:, -1] - plan.X[1:])))

    damped = RTIPlanner(parametric_planning_model(st, f_known, 2, 2), 2, 2, reference, lower, upper, N, 0.05, 4,
                        regularisation=1e-6)
    assert abs(damped.cost(x3, 3.0, best.U, dhat) - best.objective) < 1e-12 * (1.0 + best.objective)
    plan = damped.plan(x3, 3.0, Xp, Up, dhat, iterations=100)
    assert plan.qp_converged
    assert defect(damped, plan) < 1e-9
    assert abs(damped.cost(x3, 3.0, plan.U, dhat) - best.objective) <= 1e-7 * best.objective
    undamped = RTIPlanner(parametric_planning_model(st, f_known, 2, 2), 2, 2, reference, lower, upper, N, 0.05, 4,
                          regularisation=0.0)
    assert defect(undamped, undamped.plan(x3, 3.0, Xp, Up, dhat, iterations=100)) > 1e-4


def test_rti_closed_loop_matches_ipopt_on_a_short_run(ca):
    # the closed loop with one Gauss-Newton step per plan against IPOPT to convergence, 0.5 s from x(0) on the
    # working band, H = 0.5 s (10 plans after the shared first one): the errors differ by < 5 % of IPOPT's max |e|
    # and the RMS errors by < 2 % (measured 0.0031 against 0.1, and 0.04 % / 0.13 %). Inputs are not compared:
    # where u1 hardly reaches the outputs the two pick inputs up to 12 % of the band apart at equal cost.
    from dobc_ros.analysis.receding import RecedingSettings, run_receding

    values = values_of()
    lower = np.asarray(values["saturation_lower"]) * np.array([15.0, 2.5])
    upper = np.asarray(values["saturation_upper"]) * np.array([15.0, 2.5])
    ip = run_receding(values, lower, upper, 0.5, RecedingSettings(horizon=10))
    rt = run_receding(values, lower, upper, 0.5, RecedingSettings(horizon=10, solver="rti"))
    assert rt.status_counts() == {"Solve_Succeeded": 1, "rti": len(rt.plans) - 1}, "first plan IPOPT's, then RTI"
    assert rt.fallbacks() == 0
    assert np.allclose(rt.first_plan.U, ip.first_plan.U), "the same first plan"
    assert np.all(rt.u >= lower) and np.all(rt.u <= upper)
    de = np.max(np.abs(rt.e - ip.e))
    assert de < 0.05 * np.max(np.abs(ip.e)), f"errors differ by {de:.3g} (IPOPT's max |e| {np.max(np.abs(ip.e)):.3g})"
    rms_ip, rms_rt = np.sqrt(np.mean(ip.e**2, axis=0)), np.sqrt(np.mean(rt.e**2, axis=0))
    assert np.all(np.abs(rms_rt - rms_ip) < 0.02 * rms_ip)


def test_a_compute_delay_keeps_the_previous_input_until_the_plan_arrives(ca):
    # compute_delay d: over [t_k, t_k + d) the plant gets the input applied just before t_k, from t_k + d the new
    # plan's first input; with d = 0 the plan acts at t_k (both solvers share this code; RTI is the faster here)
    from dobc_ros.analysis.receding import RecedingSettings, run_receding
    from dobc_ros.core.errors import ConfigError

    values = values_of()
    lower = np.asarray(values["saturation_lower"]) * np.array([15.0, 2.5])
    upper = np.asarray(values["saturation_upper"]) * np.array([15.0, 2.5])
    late = run_receding(values, lower, upper, 0.3, RecedingSettings(horizon=6, solver="rti", compute_delay=0.01))
    at_once = run_receding(values, lower, upper, 0.3, RecedingSettings(horizon=6, solver="rti"))
    for run, held in ((late, 10), (at_once, 0)):
        for k in range(1, 6):  # replanning instants 0.05 k s, 50 plant steps apart
            i = 50 * k
            assert np.all(run.u[i:i + held] == run.u[i - 1]), f"plan {k}: the previous input must stay {held} steps"
            assert np.all(run.u[i + held:i + 50] == run.u[i + held]), "then the plan's first input, held"
        changed = [np.any(run.u[50 * k + held] != run.u[50 * k - 1]) for k in range(1, 6)]
        assert any(changed), "the plans should change the input at some replanning instant"
    assert not np.allclose(late.x[-1], at_once.x[-1]), "the delay must change the trajectory"
    with pytest.raises(ConfigError, match="compute_delay"):
        RecedingSettings(compute_delay=0.0105).check()
    with pytest.raises(ConfigError, match="compute_delay"):
        RecedingSettings(compute_delay=0.05).check()


def test_a_compensated_delay_plans_from_the_state_the_plan_acts_on(ca):
    # compensate_delay: the plan made at t_k starts from x predicted at t_k + d with the input applied meanwhile.
    # With the model that knows dF and d (model "true") the prediction is the plant's own RK4 path: it must equal
    # the recorded state at t_k + d to 1e-9 (measured ~1e-15; the casadi mirror agrees with the plant to 1e-12).
    # Without compensation the plan starts from x(t_k) itself.
    from dobc_ros.analysis.receding import RecedingSettings, run_receding

    values = values_of()
    lower = np.asarray(values["saturation_lower"]) * np.array([15.0, 2.5])
    upper = np.asarray(values["saturation_upper"]) * np.array([15.0, 2.5])
    settings = RecedingSettings(horizon=6, solver="rti", model="true", compute_delay=0.01, compensate_delay=True)
    run = run_receding(values, lower, upper, 0.3, settings)
    for k, plan in enumerate(run.plans[1:], start=1):
        assert abs(plan["t_plan"] - (plan["t"] + 0.01)) < 1e-12
        i = 50 * k + 10  # the sample at t_k + d
        assert abs(run.t[i] - plan["t_plan"]) < 1e-9
        assert np.max(np.abs(np.asarray(plan["x_plan"]) - run.x[i])) < 1e-9
        assert np.max(np.abs(np.asarray(plan["x_plan"]) - run.x[50 * k])) > 1e-6, "the state moves in 10 ms"
    plain = run_receding(values, lower, upper, 0.1, RecedingSettings(horizon=6, solver="rti", model="true",
                                                                     compute_delay=0.01))
    assert np.allclose(plain.plans[1]["x_plan"], plain.x[50]) and plain.plans[1]["t_plan"] == plain.plans[1]["t"]


def test_box_qp_reports_a_singular_hessian_instead_of_raising():
    # a Hessian singular on the free set (here exactly: a zero row and column) must end with converged False and a
    # point in the box, not an exception: the closed loop then applies the previous plan (found by the printed-band
    # Monte-Carlo, where a linearisation far outside the plant's range gave one)
    H = np.diag([1.0, 0.0])
    res = box_qp(H, np.array([1.0, 1.0]), -np.ones(2), np.ones(2))
    assert not res.converged
    assert np.all(np.abs(res.x) <= 1.0)


def test_a_plan_from_an_escaped_prediction_is_reported_not_raised(ca):
    # nodes far outside the plant's range (x ~ 1e150: the RK4 prediction overflows) give a non-finite Gauss-Newton
    # system: the plan must come back marked not converged, with the inputs it was given
    from dobc_ros.analysis.receding import RecedingSettings, nominal_plant, parametric_planning_model
    from dobc_ros.analysis.rti import RTIPlanner
    from dobc_ros.analysis.symbolic import checked_dynamics
    from dobc_ros.core.build import build_reference

    values = values_of()
    lower, upper = np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"])
    x0 = np.asarray(values["initial_state"], dtype=float)
    f_known = checked_dynamics(nominal_plant(values), x0)
    planner = RTIPlanner(parametric_planning_model(RecedingSettings(), f_known, 2, 2), 2, 2, build_reference(values),
                         lower, upper, 4, 0.05, 4)
    X = np.full((5, 4), 1e150)
    U = np.zeros((4, 2))
    with np.errstate(all="ignore"):
        plan = planner.plan(x0, 0.0, X, U, np.zeros(2))
    assert not plan.qp_converged and not plan.finite
    assert np.array_equal(plan.U, U)
