"""The receding-horizon controller with preview (dobc_ros.analysis.receding): properties on short runs.

Short horizons, coarse grids (seconds); casadi is the ``analysis`` extra (skipped without it).
"""

from pathlib import Path

import numpy as np
import pytest

from dobc_ros.core.config import load_params_file, validate

pytest.importorskip("casadi")

from dobc_ros.analysis.optimal import Problem, solve  # noqa: E402
from dobc_ros.analysis.receding import RecedingSettings, run_receding  # noqa: E402
from dobc_ros.analysis.symbolic import checked_dynamics  # noqa: E402
from dobc_ros.analysis.verify import initial_guesses, reference_states  # noqa: E402
from dobc_ros.core.build import build_plant, build_reference  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PRINTED = ROOT / "config" / "paper_sec5.yaml"
WORKING_SCALE = np.array([15.0, 2.5])


def values_of(**overrides):
    params = load_params_file(PRINTED)
    params.update(overrides)
    return validate(params)[0]


def band(values, scale=1.0):
    return np.asarray(values["saturation_lower"]) * scale, np.asarray(values["saturation_upper"]) * scale


def test_the_applied_input_stays_in_the_printed_band_and_reaches_its_ends():
    # from x(0) the printed band binds at once (the bound's optimum starts at u = (-2, 1.2)): every applied
    # input must lie in the band, and some must sit at an end, or the band was not what the plan used
    values = values_of()
    lower, upper = band(values)
    run = run_receding(values, lower, upper, 0.2, RecedingSettings(horizon=6))
    assert run.diverged_at is None
    assert np.all(run.u >= lower) and np.all(run.u <= upper)
    assert np.all(run.first_plan.U >= lower) and np.all(run.first_plan.U <= upper)
    at_end = np.isclose(run.u, lower, atol=1e-3) | np.isclose(run.u, upper, atol=1e-3)
    assert at_end.any(axis=0).all(), "both inputs should be driven to an end of the printed band"


@pytest.mark.parametrize("model", ["true", "nominal", "learned"])
def test_from_the_reference_with_a_wide_band_it_tracks(model):
    # start on x_d(3 s), away from the singular points of G (x22 = 0 at 1.87 / 5.15 s, x11 = x12 = 0 at 2 pi k);
    # band x100. With inputs held for h = 50 ms the reachable accuracy is of the order of the acceleration change
    # over one hold times h^2 (|y_d'''| h^3 ~ 1e-4); measured 8.6e-5 / 2.1e-5 ("true") and 1.4e-4 / 2.3e-4
    # ("nominal": the observer starts from D^(0) = (0, 0.1), not from dF + d). A plan made on the reference one
    # interval late gives 0.043 (checked by hand). Not caught here: a nominal model without D^ (1.2e-4, checked
    # by hand: dF + d ~ 0.1 costs only ~0.1 h^2 / 2 per replanning from the measured state).
    values = values_of()
    lower, upper = band(values, 100.0)
    x3 = reference_states(build_reference(values), np.array([3.0]), 2, 2)[0]
    run = run_receding(values, lower, upper, 0.5, RecedingSettings(horizon=10, model=model), t_start=3.0, x_start=x3)
    assert run.diverged_at is None
    assert run.t[0] == 3.0 and abs(run.t[-1] - 3.5) < 1e-9
    assert np.max(np.abs(run.e)) < 5e-4
    assert set(run.status_counts()) <= {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


def test_without_dF_and_d_the_first_segment_is_the_full_horizon_optimum():
    # dF = d = 0 and D^(0) = 0: the nominal model (F, G, D^ held) is then the plant, and the receding controller's
    # first plan, on a horizon H = 1 s shorter than the full problem's T = 2 s, must start with the input of the
    # full-horizon l2 optimum of dobc_ros.analysis.optimal (one source of truth, solved independently here).
    # Start 0.2 off x_d(3 s) in both positions, band x100: the optimum's first input has u1 at its lower end and
    # u2 inside the band (measured: (-199.999, 36.743) full, (-199.968, 36.741) receding), and the cost is not
    # tiny (on the reference it is ~1e-10 and IPOPT's tolerance leaves the input loosely determined).
    values = values_of(uncertainty_gain=0.0, disturbance_gain=0.0, initial_disturbance_estimate=[0.0, 0.0])
    lower, upper = band(values, 100.0)
    plant, reference = build_plant(values), build_reference(values)
    x3 = reference_states(reference, np.array([3.0]), 2, 2)[0] + np.array([0.2, -0.2, 0.0, 0.0])
    p = Problem(checked_dynamics(plant, x3), 2, 2, reference, x3, x3, lower, upper, 3.0, 40, 0.05, 4, 3.0, "l2", 1e3)
    _, X, U = initial_guesses(plant, p, 1)[0]
    full = solve(p, X, U)
    assert full.success
    assert lower[1] + 1.0 < full.U[0, 1] < upper[1] - 1.0, "u2 of the optimum should be inside the band"
    run = run_receding(values, lower, upper, 0.05, RecedingSettings(horizon=20), t_start=3.0, x_start=x3)
    first = run.first_plan.U[0]
    assert np.allclose(run.u[0], first)
    assert np.all(np.abs(first - full.U[0]) < 2e-4 * (upper - lower))


def test_a_run_can_start_from_an_earlier_fit_and_leaves_it_untouched():
    # model "learned" with initial_fit: the first plan's model moves with the state as the given Theta says, so
    # the first plan differs from the one of a fit from Theta = 0 (by more than 1e-3 in some input); the fit
    # passed in is copied (its Theta unchanged to the bit after the run); another model, or a Theta of another
    # shape, is refused
    from dobc_ros.analysis.learned import RecursiveLeastSquares, feature_count
    from dobc_ros.core.errors import ConfigError

    values = values_of()
    lower, upper = band(values)
    prior = RecursiveLeastSquares(feature_count(4), 2, forgetting=0.99)
    prior.theta = 0.5 * np.random.default_rng(3).normal(size=prior.theta.shape)
    before = prior.theta.copy()
    st = RecedingSettings(horizon=6, model="learned")
    fresh = run_receding(values, lower, upper, 0.05, st)
    started = run_receding(values, lower, upper, 0.05, st, initial_fit=prior)
    assert np.array_equal(prior.theta, before) and prior.forgetting == 0.99
    assert np.max(np.abs(started.first_plan.U - fresh.first_plan.U)) > 1e-3
    with pytest.raises(ConfigError, match="initial_fit"):
        run_receding(values, lower, upper, 0.05, RecedingSettings(horizon=6, model="nominal"), initial_fit=prior)
    with pytest.raises(ConfigError, match="initial_fit"):
        run_receding(values, lower, upper, 0.05, st, initial_fit=RecursiveLeastSquares(3, 2, 0.99))
