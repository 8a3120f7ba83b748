"""The compiled sampled loop (``engine="numba"``, dobc_ros/core/compiled.py) against the Python loop.

The kernel is built from the scalar functions the Python objects run on their float paths (compiled, not copied):
the first test holds each compiled function to its Python original on random arguments. The loops the kernel writes
itself (fuzzy basis, ``W^T phi``, the norm) reduce in another order than numpy's, so the rest hold the whole run to
the Python loop's results (1e-9 absolute on every column, the lockstep tolerance, or 1e-12 relative) on every shipped
configuration it covers, at its hand-overs, and in what it refuses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dobc_ros.core import compiled
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.errors import ConfigError
from dobc_ros.core.integrate import rk4_floats
from dobc_ros.core.simulate import simulate
from dobc_ros.sim import command

pytest.importorskip("numba")

CONFIG = Path(__file__).resolve().parents[1] / "config"
COVERED = ["paper_sec5_working.yaml", "paper_sec5_working_realtime.yaml", "paper_sec5.yaml"]
NOT_COVERED = {"manipulator.yaml": "plant 'two_link_arm'", "near_singular.yaml": "plant 'near_singular_2dof'",
               "third_order.yaml": "plant 'third_order_2dof'"}


def values(name: str, **overrides: object) -> dict:
    params = load_params_file(CONFIG / name)
    params.update(overrides)
    return validate(params)[0]


def same_run(a, b) -> None:
    """Equal runs: 1e-9 absolute, and 1e-12 relative for the large demanded inputs near a singular G (|v| ~ 5e3,
    where eq. (41) amplifies rounding by cond(G G^T + delta I) < 1e4: measured 2e-13 relative)."""
    assert a.columns == b.columns and a.data.shape == b.data.shape
    assert_allclose(b.data, a.data, rtol=1e-12, atol=1e-9)
    assert str(a.divergence) == str(b.divergence)


def test_the_kernel_compiles_the_python_float_functions_and_they_agree(rng):
    """Each function the kernel calls is a numba compilation of the function the Python path calls (its
    ``py_func``), and both give the same floats (numba's ``exp``/``sin`` are libm's: measured bit for bit; allowed
    2 ulps)."""
    from dobc_ros.core import controller, observer, plants

    pairs = [(compiled._f52, plants.eq52_F), (compiled._g52, plants.eq52_G), (compiled._dyn, plants.eq52_dynamics),
             (compiled._errors, controller.second_order_errors), (compiled._solve, controller.closed_form_solve),
             (compiled._weight, controller.diagonal_weight_update), (compiled._observe, observer.diagonal_update)]
    for jitted, python in pairs:
        assert jitted.py_func is python
    for _ in range(200):
        x = tuple(rng.uniform(-2.0, 2.0, 4).tolist())
        u, p = tuple(rng.uniform(-5.0, 5.0, 2).tolist()), (1.0, 1.0, rng.uniform(0.5, 2.0))
        a = rng.uniform(-3.0, 3.0, 9).tolist()
        for got, want in [(compiled._f52(*x), plants.eq52_F(*x)), (compiled._g52(*x), plants.eq52_G(*x)),
                          (compiled._dyn(3.0, x, u, p), plants.eq52_dynamics(3.0, x, u, p)),
                          (compiled._rk4(3.0, x, u, p, 1e-3), rk4_floats(plants.eq52_dynamics)(3.0, x, u, p, 1e-3)),
                          (compiled._errors(*a[:4], 2.0), controller.second_order_errors(*a[:4], 2.0)),
                          (compiled._solve(*a[:4], 5e-4, *a[4:6], 1e4)[1:], controller.closed_form_solve(*a[:4], 5e-4, *a[4:6], 1e4)[1:]),
                          ((compiled._weight(*a[:5]),), (controller.diagonal_weight_update(*a[:5]),)),
                          ((compiled._observe(*a[:8], 1e-3),), (observer.diagonal_update(*a[:8], 1e-3),))]:
            assert_allclose(got, want, rtol=4.5e-16, atol=0)


@pytest.mark.parametrize("name", COVERED)
def test_compiled_loop_equals_python_loop_on_the_covered_configs(name):
    v = values(name)
    py, nb = simulate(v, "sampled", 6.0), simulate(v, "sampled", 6.0, engine="numba")
    same_run(py, nb)
    assert nb.engine.startswith("numba")


@pytest.mark.parametrize("overrides", [
    {"observer_drive": "plant_input"},
    {"use_fuzzy": False},
    {"use_observer": False},
    {"scheme": "computed_torque"},
    {"fuzzy_centres": [-1.0, 0.0, 1.0], "fuzzy_widths": [1.0, 2.0, 3.0], "adaptation_gain": [0.02, 0.01, 0.03]},
    {"uncertainty_gain": 0.0, "disturbance_gain": 2.0, "disturbance_frequency_scale": 3.0},
    {"saturation_lower": [-3.0, -2.5], "saturation_upper": [2.5, 3.5]},  # saturates often, does not diverge
    {"integration_step": 0.0005},
])
def test_compiled_loop_equals_python_loop_with_each_option(overrides):
    v = values("paper_sec5_working.yaml", **overrides)
    py, nb = simulate(v, "sampled", 3.0), simulate(v, "sampled", 3.0, engine="numba")
    same_run(py, nb)
    assert nb.engine == "numba"


def test_divergence_is_handed_over_and_reported_by_the_python_loop():
    """Where the run diverges the Python loop reports it. (On a run that diverges chaotically the two engines'
    rounding-level differences can move the divergence by a few samples: with a band of [-2, 1] x [-1, 3] the
    Python loop diverged at t = 2.567 s and the compiled one 3 samples later; the literal settings diverge at the
    same sample.)"""
    v = values("paper_sec5.yaml")  # the literal settings diverge at t = 1.329 s
    py, nb = simulate(v, "sampled", 3.0), simulate(v, "sampled", 3.0, engine="numba")
    same_run(py, nb)
    assert py.divergence is not None and "t=1.329" in str(nb.divergence)
    k = int(nb.engine.split("sample ")[1].split(",")[0])
    assert 1000 < k < len(nb.data), nb.engine  # compiled most of the way, the last samples in Python


def test_a_sample_the_closed_form_does_not_cover_is_handed_over(monkeypatch):
    # with a conditioning limit no sample meets, the kernel hands over at once: the whole run is Python's
    monkeypatch.setattr(compiled, "CLOSED_FORM_CONDITION", 0.0)
    v = values("paper_sec5_working.yaml")
    nb = simulate(v, "sampled", 1.0, engine="numba")
    assert nb.engine == "numba to sample 0, then python"
    same_run(simulate(v, "sampled", 1.0), nb)


@pytest.mark.parametrize("name", sorted(NOT_COVERED))
def test_configurations_it_does_not_cover_run_in_python_and_say_why(name):
    v = values(name)
    nb = simulate(v, "sampled", 1.0, engine="numba")
    assert nb.engine.startswith("python (numba does not cover " + NOT_COVERED[name]), nb.engine
    same_run(simulate(v, "sampled", 1.0), nb)


def test_grid_rules_are_not_covered():
    v = values("paper_sec5_working.yaml", fuzzy_rules="grid", fuzzy_centres=[-1.0, 1.0])
    assert "fuzzy rule layout 'grid'" in simulate(v, "sampled", 0.05, engine="numba").engine


def test_continuous_mode_and_unknown_engines_are_refused():
    v = values("paper_sec5_working.yaml")
    with pytest.raises(ConfigError, match="sampled mode only"):
        simulate(v, "continuous", 0.01, engine="numba")
    with pytest.raises(ValueError, match="engine must be one of"):
        simulate(v, "sampled", 0.01, engine="fortran")


def test_cli_engine_numba_writes_the_same_csv_and_notes_a_fallback(tmp_path, capsys):
    a, b = tmp_path / "py.csv", tmp_path / "nb.csv"
    assert command(str(CONFIG / "paper_sec5_working.yaml"), "sampled", 2.0, str(a), quiet=True) == 0
    assert command(str(CONFIG / "paper_sec5_working.yaml"), "sampled", 2.0, str(b), quiet=True, engine="numba") == 0
    assert_allclose(np.loadtxt(b, delimiter=",", skiprows=1), np.loadtxt(a, delimiter=",", skiprows=1), rtol=0, atol=1e-9)
    assert command(str(CONFIG / "manipulator.yaml"), "sampled", 0.1, str(tmp_path / "arm.csv"), quiet=True, engine="numba") == 0
    assert "note: engine python (numba does not cover plant 'two_link_arm'" in capsys.readouterr().err
