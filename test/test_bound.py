"""dobc-bound (issue 16 section 1): the symbolic plant, the optimum's properties, the CLI.

Short horizons and coarse grids, so that the whole file runs in seconds; casadi is
the ``analysis`` extra (the file is skipped without it; the last test hides it
from a subprocess to check the package without it).
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dobc_ros.core.config import load_params_file, validate

ca = pytest.importorskip("casadi")

from dobc_ros.analysis.symbolic import check_against_plant, symbolic_dynamics  # noqa: E402
from dobc_ros.analysis.tracking_bound import BoundSettings, compute_bound  # noqa: E402
from dobc_ros.batch import run_case  # noqa: E402
from dobc_ros.bound import main  # noqa: E402
from dobc_ros.core.build import build_plant  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PRINTED = ROOT / "config" / "paper_sec5.yaml"
WORKING = ROOT / "config" / "paper_sec5_working.yaml"
QUICK = BoundSettings(interval=0.1, substeps=2, starts=1, halving=False, window=0.0)


def values_of(path, **overrides):
    params = load_params_file(path)
    params.update(overrides)
    return validate(params)[0]


def eq52_as_printed(t, x, u, cu, cd, s):
    """Eq. (52) transcribed from the paper (PAPER_NOTES.md) independently of dobc_ros.core.plants."""
    x11, x12, x21, x22 = x
    F = [(1 + x11**2) * x21 + x12 * math.exp(-0.5 * x22), math.sin(x11 * x22) + x21 * x12**2]
    G = [[-1 + math.cos(x12 * x22) + math.sin(x11 * x22), 1.0], [1 - math.exp(x12 * x22), 1 - x12 * x22 * math.exp(-x11 * x21)]]
    dF = [0.2 * math.sin(0.1 * x11 * x21) + 0.3 * math.sin(0.2 * x12 * x22),
          0.2 * math.sin(0.1 * x12 * x21) + 0.3 * math.sin(0.2 * x11 * x22)]
    ts = s * t
    d = [0.2 * math.sin(0.5 * x11 * x22) + 0.3 * math.sin(0.2 * math.sqrt(ts) * x12 * x21),
         0.3 * math.sin(0.25 * x12 * x21) + 0.2 * math.sin(0.2 * math.sqrt(ts + 1) * x11 * x22)]
    acc = [F[i] + G[i][0] * u[0] + G[i][1] * u[1] + cu * dF[i] + cd * d[i] for i in range(2)]
    return np.array([x21, x22, *acc])


@pytest.mark.parametrize("gains", [(1.0, 1.0, 1.0), (0.3, 2.0, 0.5)])
def test_symbolic_plant_matches_numpy_plant_and_the_printed_formulas(gains):
    cu, cd, s = gains
    values = values_of(PRINTED, uncertainty_gain=cu, disturbance_gain=cd, disturbance_frequency_scale=s)
    plant = build_plant(values)
    f = symbolic_dynamics(plant)
    # against the simulator's own path (plant.dynamics), at 200 random (x, u, t)
    assert check_against_plant(plant, f, np.zeros(4), spread=1.5, count=200, seed=3) <= 1e-12
    rng = np.random.default_rng(7)
    for _ in range(100):
        x, u, t = rng.uniform(-1.5, 1.5, 4), rng.uniform(-3, 3, 2), rng.uniform(0, 30)
        sym = np.asarray(f(x, u, t), dtype=float).ravel()
        assert np.max(np.abs(sym - eq52_as_printed(t, x, u, cu, cd, s))) <= 1e-12 * (1 + np.max(np.abs(sym)))


def test_optimum_respects_the_band_and_resimulation_agrees_with_the_solver():
    rep = compute_bound(values_of(PRINTED), "minimax", duration=3.0, transient=1.0, settings=QUICK)
    assert rep.best.success, rep.best.status
    assert np.all(rep.best.U >= rep.lower - 1e-9) and np.all(rep.best.U <= rep.upper + 1e-9)
    assert np.all(rep.resim.u >= rep.lower - 1e-9) and np.all(rep.resim.u <= rep.upper + 1e-9)
    # stated tolerance: the 1 ms re-simulation finds max |e| within 1e-3 of the solver's grid value
    # (the grid misses peaks between points; the RK4 with h/S = 50 ms differs from 1 ms by ~1e-6 here)
    solver_max = max(rep.best.max_abs_error(1.0))
    assert abs(max(rep.resim.max_abs_error) - solver_max) <= 1e-3
    assert rep.resim.defect <= 1e-4


def test_l2_resimulated_cost_agrees_with_the_solver():
    rep = compute_bound(values_of(PRINTED), "l2", duration=3.0, transient=1.0, settings=QUICK)
    assert rep.best.success, rep.best.status
    resim_ise = float(np.sum(rep.resim.rms_error**2)) * (3.0 - 1.0)  # RMS over [T0, T] back to int ||e||^2 dt
    assert resim_ise == pytest.approx(rep.best.objective, rel=0.02)


def test_a_wider_band_gives_a_bound_no_larger_than_a_narrower_one():
    values = values_of(PRINTED)
    narrow = compute_bound(values, "minimax", duration=3.0, transient=1.0, band_scale=[1.0], settings=QUICK)
    wide = compute_bound(values, "minimax", duration=3.0, transient=1.0, band_scale=[2.0, 1.5], settings=QUICK)
    assert wide.best.success and narrow.best.success
    assert max(wide.resim.max_abs_error) <= max(narrow.resim.max_abs_error) + 1e-4
    assert np.allclose(wide.upper, [3.6, 1.8]) and np.allclose(wide.lower, [-4.0, -2.25])


def test_with_a_practically_unbounded_band_the_error_goes_to_about_zero():
    # [0, 1.5] s: y2d' = 0.5 (cos t + 0.5 cos t/2) > 0, so G stays away from its singular set x22 = 0;
    # x(0) is off the reference (e2(0) = -0.1), so the error must be removed within T0 = 0.5 s.
    # Band x20: the optimum never reaches it (so it acts as no band); x1000 asks IPOPT for steps the RK4 grid
    # cannot resolve (it stops at max_iter)
    rep = compute_bound(values_of(PRINTED), "minimax", duration=1.5, transient=0.5, band_scale=[20.0],
                        settings=QUICK)
    assert rep.best.success, rep.best.status
    assert np.all(rep.saturated == 0.0)
    assert max(rep.resim.max_abs_error) < 1e-3
    printed = compute_bound(values_of(PRINTED), "minimax", duration=1.5, transient=0.5, settings=QUICK)
    assert max(printed.resim.max_abs_error) > 10 * max(rep.resim.max_abs_error)


def test_the_bound_is_below_what_our_controller_achieves_on_the_same_scenario():
    values = values_of(WORKING)
    ours = run_case(values, "sampled", 4.0, 2.0)
    assert ours.metrics is not None
    rep = compute_bound(values, "minimax", duration=4.0, transient=2.0, settings=QUICK)
    assert max(rep.resim.max_abs_error) <= max(ours.metrics.max_after)
    l2 = compute_bound(values, "l2", duration=4.0, transient=2.0, settings=QUICK)
    assert np.sum(l2.resim.rms_error**2) <= np.sum(ours.metrics.rms_after**2)


def test_windowed_bounds_stay_below_the_full_run_optimum():
    st = BoundSettings(interval=0.1, substeps=2, starts=1, halving=False, window=1.0, window_step=1.0, window_box=0.5)
    rep = compute_bound(values_of(PRINTED), "minimax", duration=4.0, transient=1.0, settings=st)
    assert len(rep.windows) == 3 and all(w["success"] for w in rep.windows)
    assert rep.window_bound() <= rep.best.objective + 1e-6


def test_cli_json_keys_and_exit_codes(tmp_path, capsys):
    out = tmp_path / "b.json"
    png = tmp_path / "b.png"
    rc = main(["--config", str(PRINTED), "--duration", "2", "--transient", "1", "--interval", "0.1", "--substeps", "2",
               "--starts", "2", "--window", "1", "--json", str(out), "--plot", str(png), "--quiet"])
    assert rc == 0
    data = json.loads(out.read_text())
    for key in ("objective", "solver_status", "max_abs_error", "rms_error", "solver_max_abs_error", "saturated_fraction", "band"):
        assert key in data
    assert data["objective"] == "minimax"
    assert len(data["max_abs_error"]) == len(data["rms_error"]) == len(data["solver_max_abs_error"]) == 2
    assert len(data["saturated_fraction"]) == 2 and all(0 <= f <= 1 for f in data["saturated_fraction"])
    assert data["band"] == [[-2.0, -1.5], [1.8, 1.2]]
    assert data["halved"]["interval"] == pytest.approx(0.05)
    assert len(data["starts"]) == 2 and png.stat().st_size > 10_000
    assert main(["--config", str(PRINTED), "--band-scale", "1", "2", "3", "--quiet"]) == 1
    assert "--band-scale needs 1 or 2 values" in capsys.readouterr().err
    assert main(["--config", str(tmp_path / "missing.yaml"), "--quiet"]) == 1


def test_without_casadi_the_package_imports_and_the_command_says_so():
    code = ("import sys; sys.modules['casadi'] = None\n"
            "import dobc_ros.bound, dobc_ros.analysis.tracking_bound, dobc_ros.core.simulate\n"
            f"sys.exit(dobc_ros.bound.main(['--config', {str(PRINTED)!r}]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1, p.stderr
    assert p.stderr.strip().splitlines() == ["dobc-bound: error: the bound needs casadi: pip install 'dobc_ros[analysis]' (or pip install casadi)"]
