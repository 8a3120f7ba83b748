"""The receding controller one sample at a time (``RecedingController``): what the ``receding_controller`` node
runs, its plan made now or later (a real-time node's plan process), its parameters, its layout, and the plan
process itself. In-process, short runs; casadi is the ``analysis`` extra (skipped without it)."""

import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from dobc_ros.core.config import RECEDING, load_params_file, specs_for, validate
from dobc_ros.core.errors import ConfigError
from dobc_ros.launch_table import layout_problem, node_table, processes

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "receding_working.yaml"


def values_of(**overrides):
    params = load_params_file(CONFIG)
    params.update(overrides)
    return validate(params)[0]


# ---------------------------------------------------------------- parameters and layout (no casadi)

@pytest.mark.parametrize("change, why", [
    ({"receding_interval": 0.0505}, "receding_interval 0.0505 s must be a whole number"),
    ({"receding_compute_delay": 0.05}, "below receding_interval"),
    ({"receding_compute_delay": 0.0105}, "whole number of control periods"),
    ({"receding_replan": 21}, "receding_replan 21 must be <= receding_horizon 20"),
    ({"receding_learn_memory": 0.005}, "receding_learn_memory must exceed"),
    ({"control_rate": 250.0}, "(0.004 s)"),  # 50 ms is 12.5 periods of 4 ms
])
def test_the_receding_conditions_are_refused_with_their_reason(change, why):
    with pytest.raises(ConfigError, match=None) as exc:
        values_of(**change)
    assert why in str(exc.value)


def test_the_receding_node_declares_what_it_plans_with_and_nothing_of_the_paper_law():
    names = {s.name for s in specs_for(RECEDING)}
    assert {"saturation_lower", "saturation_upper", "initial_state", "initial_disturbance_estimate",
            "reference_amplitudes", "receding_horizon", "receding_compute_delay", "control_rate"} <= names
    assert not names & {"k", "gamma", "delta", "observer_gain", "fuzzy_centres", "uncertainty_gain"}


def test_a_parameters_file_section_for_the_receding_node_is_read_and_checked(tmp_path):
    assert values_of()["receding_compute_delay"] == 0.01
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**/receding_controller:\n  ros__parameters:\n    gamma: 3.0\n")
    with pytest.raises(ConfigError, match="given only to /dobc/receding_controller, which does not declare it"):
        load_params_file(bad)


def test_the_layout_needs_the_applied_input_drive_and_no_fuzzy_term():
    assert layout_problem(values_of(), "receding_controller") is None
    assert "observer_drive: applied_input" in layout_problem(values_of(observer_drive="virtual_control"), "receding_controller")
    assert "fuzzy_term" in layout_problem(values_of(observer_fuzzy_drive=True), "receding_controller")
    assert layout_problem(values_of(observer_drive="virtual_control"), "adaptive_fuzzy_controller") is None
    names = [e.name for e in node_table("lockstep", 1.0, controller="receding_controller")]
    assert names == ["plant_simulator", "disturbance_observer", "receding_controller", "reference_generator"]
    (one,) = processes("realtime", 1.0, composed=True, controller="receding_controller")
    assert one.executable == "composed_receding" and [e.name for e in one.nodes] == names and one.ends_run


# ---------------------------------------------------------------- the controller (casadi)

casadi = pytest.importorskip("casadi")

from dobc_ros.analysis.receding import RecedingController, run_receding, settings_from_values  # noqa: E402
from dobc_ros.core.build import build_observer, build_plant  # noqa: E402
from dobc_ros.core.integrate import rk4_step  # noqa: E402


def controller(values, **settings):
    st = settings_from_values(values)
    for k, v in settings.items():
        setattr(st, k, v)
    return RecedingController(values, np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"]), st)


def started(values):
    """A controller whose first plan is made (prepare) and whose sample 0 is done, with x(0) and D^(0)."""
    ctrl = controller(values)
    x0 = np.asarray(values["initial_state"], dtype=float)
    dhat0 = np.asarray(values["initial_disturbance_estimate"], dtype=float)
    ctrl.prepare(x0, dhat0)
    ctrl.step(0.0, x0, dhat0)
    return ctrl, x0, dhat0


def closed_loop(values, ctrl, samples, commit_after=None):
    """The true plant and the applied-input observer around ``ctrl`` for ``samples`` samples (as run_receding);
    ``commit_after``: a plan requested at sample J is committed at J + commit_after (a plan process), else at once.
    Returns the inputs (samples, m) and the samples each plan was committed at."""
    plant = build_plant(values)
    obs = build_observer(values)
    x = np.asarray(values["initial_state"], dtype=float)
    obs.hold(x, np.asarray(values["initial_disturbance_estimate"], dtype=float))
    T = ctrl.st.step
    us, commits, waiting = [], [], None
    for J in range(samples):
        t, dhat = J * T, obs.estimate(x)
        if waiting is not None and J >= waiting[0]:
            ctrl.commit(waiting[1], ctrl.make_plan(waiting[1]))
            commits.append(J)
            waiting = None
        req = ctrl.request(t, x, dhat)
        if req is not None and (commit_after is None or ctrl.prev is None):  # the first plan: before the loop
            ctrl.commit(req, ctrl.make_plan(req))
            commits.append(J)
        elif req is not None:
            waiting = (J + commit_after, req)
        u = ctrl.input_at(ctrl.index(t))
        us.append(u)
        x_next = rk4_step(plant.dynamics, t, x, T, u)
        obs.update(x, x_next, u)
        x = x_next
    return np.array(us), commits


def test_step_by_step_equals_run_receding_to_the_bit():
    # the node's lockstep path (step per sample, observer outside) is the offline loop's: same inputs, same plans
    values = values_of()
    st = settings_from_values(values)
    run = run_receding(values, np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"]), 0.3, st)
    ctrl = controller(values)
    us, _ = closed_loop(values, ctrl, 300)
    assert np.array_equal(us, run.u[:300])
    assert len(ctrl.plans) == len(run.plans) == 6
    # without the per-plan records (the node's setting) the same inputs, and the counts the records give
    lean = RecedingController(values, ctrl.lower, ctrl.upper, settings_from_values(values), keep_plans=False)
    us_lean, _ = closed_loop(values, lean, 300)
    assert np.array_equal(us_lean, us) and lean.plans == []
    assert lean.plan_count == 6 and lean.fallback_count == sum(p["fallback"] for p in ctrl.plans) == 0
    assert dict(lean.later_statuses) == {"rti": 5} == dict(Counter(p["status"] for p in ctrl.plans[1:]))


def test_a_plan_done_within_the_compute_delay_gives_the_same_inputs_as_one_made_at_once():
    # the delay (10 ms = 10 samples) holds the previous input anyway: a plan process that takes 3 or 9 samples
    # changes nothing, to the bit; one that takes 15 holds the previous input 5 samples longer
    values = values_of()
    at_once, _ = closed_loop(values, controller(values), 160)
    for lag in (3, 9):
        later, commits = closed_loop(values, controller(values), 160, commit_after=lag)
        assert np.array_equal(later, at_once), lag
        assert commits == [0, 50 + lag, 100 + lag, 150 + lag]
    late, commits = closed_loop(values, controller(values), 160, commit_after=15)
    assert np.array_equal(late[:60], at_once[:60])  # until the second plan's delay ends (sample 60)
    held = late[50:65]
    assert np.all(held == late[49]), "the previous input stays until the late plan is committed"
    assert not np.array_equal(late[65], late[49])


def test_a_prepared_first_plan_is_used_at_sample_zero_and_a_late_first_sample_replans_from_it():
    values = values_of()
    x0 = np.asarray(values["initial_state"], dtype=float)
    dhat0 = np.asarray(values["initial_disturbance_estimate"], dtype=float)
    plain, prepared = controller(values), controller(values)
    prepared.prepare(x0, dhat0)
    assert len(prepared.plans) == 1 and prepared.plans[0]["status"] == "Solve_Succeeded"
    # sample 0 with the observer's Dhat(0) (zhat + K x_n: rounded), as a node gets it: no second plan
    obs = build_observer(values)
    obs.hold(x0, dhat0)
    u_prepared = prepared.step(0.0, x0, obs.estimate(x0))
    assert len(prepared.plans) == 1
    np.testing.assert_allclose(u_prepared, plain.step(0.0, x0, obs.estimate(x0)), rtol=0, atol=1e-9)
    # a real-time node whose first sample is the 27th: it plans at once from the prepared plan (RTI), on time t
    late = controller(values)
    late.prepare(x0, dhat0)
    late.step(0.027, x0 + 1e-3, dhat0)
    assert len(late.plans) == 2 and late.plans[1]["status"] == "rti" and late.plans[1]["t"] == pytest.approx(0.027)
    assert late.next_plan == 27 + late.period


def test_drop_keeps_the_plan_in_force_and_waits_a_period():
    ctrl, x0, dhat0 = started(values_of())
    req = ctrl.request(0.05, x0, dhat0)
    assert req is not None and ctrl.request(0.051, x0, dhat0) is None  # one plan at a time
    before = ctrl.prev
    ctrl.drop(req)
    assert ctrl.pending is None and ctrl.prev is before and ctrl.next_plan == 100
    assert ctrl.request(0.06, x0, dhat0) is None and ctrl.request(0.1, x0, dhat0) is not None


def test_a_narrower_band_applies_to_the_next_input_and_plan():
    values = values_of()
    ctrl = controller(values)
    x0 = np.asarray(values["initial_state"], dtype=float)
    dhat0 = np.asarray(values["initial_disturbance_estimate"], dtype=float)
    u0 = ctrl.step(0.0, x0, dhat0)
    assert np.max(np.abs(u0)) > 1.0  # the working band's first input is large
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    ctrl.set_band(lower, upper)
    assert np.all(np.abs(ctrl.step(0.001, x0, dhat0)) <= 1.0)  # clipped at once, the held input too
    ctrl.step(0.05, x0, dhat0)
    assert np.all(ctrl.prev.U >= lower - 1e-12) and np.all(ctrl.prev.U <= upper + 1e-12)
    with pytest.raises(ConfigError, match="lower <= upper"):
        ctrl.set_band(upper, lower)


def test_the_plan_process_makes_the_parents_plan():
    from dobc_ros.plan_worker import PlanProcess, PlanWorkerError

    values = values_of()
    ctrl, x0, dhat0 = started(values)
    rehearsal = ctrl.rehearsal()  # changes nothing in the controller
    assert ctrl.pending is None and len(ctrl.plans) == 1 and rehearsal.J == 50 and rehearsal.Xg is not None
    req = ctrl.request(0.05, x0 * 1.01, dhat0)
    here, _ = ctrl.make_plan(req)
    worker = PlanProcess(values, ctrl.lower, ctrl.upper, ctrl.st, rehearsal)
    try:
        assert worker.rehearsal_seconds > 0.0
        assert worker.result() is None  # nothing submitted
        worker.submit(req)
        with pytest.raises(PlanWorkerError, match="being made already"):
            worker.submit(req)
        for _ in range(2000):
            done = worker.result()
            if done is not None:
                break
            time.sleep(0.005)
        assert done is not None
        (there, record), _ = done
        np.testing.assert_allclose(there.U, here.U, rtol=0, atol=1e-12)
        assert record["status"] == "rti"
        worker.set_band(np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
        worker.submit(req)
        while (done := worker.result()) is None:
            time.sleep(0.005)
        assert np.all(np.abs(done[0][0].U) <= 1.0 + 1e-12)  # the band reached the child before the plan
        req.x = np.full(3, np.nan)  # a request the child cannot plan: its error comes back as ours
        worker.submit(req)
        with pytest.raises(PlanWorkerError, match="a plan raised in the plan process"):
            while worker.result() is None:
                time.sleep(0.005)
    finally:
        worker.close()
    assert not worker.process.is_alive()
    with pytest.raises(PlanWorkerError, match="the plan process is gone"):
        worker.submit(req)

