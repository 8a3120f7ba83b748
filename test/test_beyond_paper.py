"""The beyond-the-paper options (docs/BEYOND_THE_PAPER.md): observer anti-windup (observer_drive: applied_input),
no double counting (observer_fuzzy_drive) and weight projection (weight_bound).

Each test states a property that fails without the option (the paper's scheme) and holds with it.
"""

from pathlib import Path

import numpy as np
import pytest

from dobc_ros.core import compiled
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.errors import ConfigError
from dobc_ros.core.plants import Chen2014Plant
from dobc_ros.core.sampled import SampledLoop
from dobc_ros.core.simulate import simulate

from conftest import ConstantGainPlant

CONFIG = Path(__file__).resolve().parents[1] / "config"
#: the manipulator's tight band of issue 16 (+-12 / +-5 N m)
TIGHT = {"saturation_lower": [-12.0, -5.0], "saturation_upper": [12.0, 5.0]}


def values(name, **overrides):
    return validate({**load_params_file(CONFIG / name), **overrides})[0]


class ConstantDisturbance(Chen2014Plant):
    """Eq. (52) with d replaced by a constant (along (1, 1), the direction G keeps on the singular set x22 = 0)."""

    def d(self, x, t):
        return np.array([0.1, 0.1])


def run_loop(loop, seconds):
    rows = []
    loop.run(rows, int(round(seconds / loop.T)))
    return np.array(rows)


def errors(data):
    """t and e (columns 7, 8 of the CSV row) of a run."""
    return data[:, 0], data[:, 7:9]


@pytest.mark.parametrize("fix", [False, True])
def test_no_double_counting_removes_the_steady_bias(fix):
    """Default (working) scenario, dF = 0 and a constant d: with eq. (46)'s drive the error settles at
    e = W^T phi / (k0 gamma) = 0.2 / 9 (every W entry stays ~0.2 and phi sums to 1); with the drive
    u_r + W^T phi the bias is gone and the error goes to ~0 between the singular crossings."""
    loop = SampledLoop(values("paper_sec5_working.yaml", uncertainty_gain=0.0, observer_fuzzy_drive=fix))
    loop.stepper.plant = ConstantDisturbance(uncertainty_gain=0.0)
    t, e = errors(run_loop(loop, 25.0))
    late = t >= 10.0
    mean, median = e[late].mean(axis=0), np.median(np.abs(e[late]), axis=0)
    if not fix:
        assert np.all(np.abs(mean - 0.2 / 9.0) < 0.1 * 0.2 / 9.0), mean
    else:
        assert np.all(np.abs(mean) < 2e-3), mean
        assert np.all(median < 3e-3), median


@pytest.mark.parametrize("drive", ["virtual_control", "applied_input"])
@pytest.mark.parametrize("fix", [False, True])
def test_no_double_counting_converges_to_zero_without_singularity(fix, drive):
    """A plant with constant invertible G (not I: W^T phi must be added after G), constant d, no saturation, a
    set-point, delta ~ 0: the error converges to 0 exactly with the fix (the observer is then integral action on
    e_s), and to W^T phi / (k0 gamma) without, with either drive."""
    v = values("paper_sec5_working.yaml", reference_type="smooth_step", step_start=[0.0, 0.0], step_end=[0.3, -0.2],
               step_time=0.5, step_rise=2.0, initial_state=[0.0, 0.0, 0.0, 0.0], saturation_lower=[-1e3, -1e3],
               saturation_upper=[1e3, 1e3], delta=1e-10, observer_drive=drive, observer_fuzzy_drive=fix)
    loop = SampledLoop(v)
    plant = ConstantGainPlant(d_const=[0.4, -0.3])
    loop.stepper.plant = loop.obs.plant = loop.ctrl.plant = plant
    assert np.abs(plant.G(np.zeros(4)) - np.eye(2)).max() > 0.1
    data = run_loop(loop, 20.0)
    e_end = data[-1, 7:9]
    if fix:
        assert np.all(np.abs(e_end) < 1e-5), e_end
    else:
        x = data[-1, 1:5]
        bias = loop.ctrl.W.T @ loop.ctrl.fuzzy.basis(x) / (3.0 * 3.0)
        assert np.all(np.abs(bias) > 0.015)
        np.testing.assert_allclose(e_end, bias, rtol=1e-3)


def test_applied_input_observer_does_not_wind_up_in_the_literal_case():
    """Printed settings: eq. (46)'s Dhat passes 1e3 at 7 ms (the report's observer wind-up); driven by the applied
    input it stays O(1) (it estimates dF + d only) until the state leaves (the band still binds: it diverges)."""
    paper = simulate(values("paper_sec5.yaml"), "sampled", 0.5)
    dhat = np.abs(paper.column("dhat")).max(axis=1)
    assert paper.data[np.argmax(dhat > 1e3), 0] == pytest.approx(0.007)
    beyond = simulate(values("paper_sec5.yaml", observer_drive="applied_input"), "sampled", 1.0)
    assert beyond.divergence is None
    assert np.abs(beyond.column("dhat")).max() < 1.0


def test_applied_input_observer_tracks_the_manipulator_with_the_tight_band():
    """+-12 / +-5 N m: the paper's drive winds up and the arm spins away (max |e| after 5 s > 1 rad); the
    applied-input drive tracks (max |e| after 5 s < 0.01 rad)."""
    for drive, ok in (("virtual_control", False), ("applied_input", True)):
        r = simulate(values("manipulator.yaml", observer_drive=drive, **TIGHT), "sampled", 8.0)
        late = np.abs(r.column("e")[r.data[:, 0] >= 5.0]).max()
        assert (late < 0.01) if ok else (late > 1.0), (drive, late)


def test_weight_projection_bounds_the_weights_under_sustained_saturation():
    """Manipulator, tight band (inputs pinned): eq. (51)'s W drifts past 1 in 10 s; with weight_bound = 0.5 it
    never leaves the ball (sampled: projection after each update)."""
    free = simulate(values("manipulator.yaml", **TIGHT), "sampled", 10.0)
    assert free.column("w_norm").max() > 1.0
    bounded = simulate(values("manipulator.yaml", weight_bound=0.5, **TIGHT), "sampled", 10.0)
    assert bounded.divergence is None
    assert bounded.column("w_norm").max() <= 0.5 * (1 + 1e-12)


def test_weight_projection_continuous_mode():
    """Continuous mode (projected rate): ||W|| grows to ~0.043 in 3 s unprojected; with weight_bound = 0.02 it stays
    within RK4's error of the ball (the rate is tangent on the sphere, RK4 steps leave it by O(h^2): measured
    +0.08 % over 3 s)."""
    free = simulate(values("manipulator.yaml", **TIGHT), "continuous", 3.0)
    assert free.column("w_norm").max() > 0.03
    bounded = simulate(values("manipulator.yaml", weight_bound=0.02, **TIGHT), "continuous", 3.0)
    assert bounded.column("w_norm").max() <= 0.02 * (1 + 1e-3)


@pytest.mark.parametrize("option", [{"observer_drive": "applied_input"}, {"observer_fuzzy_drive": True},
                                    {"weight_bound": 0.5}, {"observer_drive": "applied_input", "observer_fuzzy_drive": True}])
def test_numba_hands_the_options_to_python(option):
    """The compiled kernel does not implement the options: it says so and the run is the Python loop's."""
    if not compiled.available():
        pytest.skip("numba not installed")
    v = values("paper_sec5_working.yaml", **option)
    fast = simulate(v, "sampled", 0.5, engine="numba")
    assert fast.engine.startswith("python (numba does not cover the beyond-the-paper options")
    assert np.array_equal(fast.data, simulate(v, "sampled", 0.5).data)


def test_options_off_by_default_and_validated():
    v = values("paper_sec5_working.yaml")
    assert v["observer_drive"] == "virtual_control" and v["observer_fuzzy_drive"] is False and v["weight_bound"] == 0.0
    for bad in ({"weight_bound": -1.0}, {"observer_drive": "applied"}):
        with pytest.raises(ConfigError):
            values("paper_sec5_working.yaml", **bad)


def test_beyond_configs_use_the_options():
    assert values("paper_sec5_beyond.yaml")["observer_fuzzy_drive"] is True
    assert values("manipulator_beyond.yaml")["observer_drive"] == "applied_input"
    paper = values("paper_sec5_working.yaml")
    beyond = values("paper_sec5_beyond.yaml")
    assert {k for k in paper if paper[k] != beyond[k]} == {"observer_fuzzy_drive"}


def test_compare_beyond_runs_each_option_once():
    from dobc_ros import compare

    path = str(CONFIG / "paper_sec5_working.yaml")
    cases = compare.build_cases([path], [], beyond=True)
    assert [c.label for c in cases] == [f"paper_sec5_working: {s}" for s in
                                        ("full", "applied-input observer", "no double counting", "weight projection")]
    assert [c.values["observer_drive"] for c in cases] == ["virtual_control", "applied_input", "virtual_control", "virtual_control"]
    assert [c.values["observer_fuzzy_drive"] for c in cases] == [False, False, True, False]
    assert [c.values["weight_bound"] for c in cases] == [0.0, 0.0, 0.0, 1.0]
    both = compare.build_cases([path], [], ablations=True, beyond=True)
    assert len(both) == len(compare.ABLATIONS) + len(compare.BEYOND)
