"""The plant library against independent checks, plug-in plants by entry point, and ablations that really disable their part."""

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dobc_ros import sim
from dobc_ros.core.build import build_controller, build_model, build_plant
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.controller import regularised_inverse
from dobc_ros.core.errors import ConfigError, SingularGainError
from dobc_ros.core.integrate import rk4_step
from dobc_ros.core.plant_library import ArmParameters, NearSingularPlant, ThirdOrderPlant, TwoLinkArm, TwoLinkArmVertical
from dobc_ros.core.plants import BUILTIN_PLANTS, Chen2014Plant, Plant, check_plant, make_plant
from dobc_ros.core.records import read_csv
from dobc_ros.core.simulate import simulate
from dobc_ros.exit_codes import ExitCode

from conftest import eq52_terms

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
EXAMPLE = ROOT / "examples" / "plant_plugin"


def _fd(f, x, h=1e-6):
    """Central-difference Jacobian of f at x, shape f(x).shape + (x.size,)."""
    cols = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = h
        cols.append((np.asarray(f(x + dx)) - np.asarray(f(x - dx))) / (2 * h))
    return np.stack(cols, axis=-1)


# --------------------------------------------------------------------------- two-link arm

def _com_positions(p: ArmParameters, q):
    """Centres of mass of link 1 and of the end-effector link, from the geometry only."""
    p1 = p.lc1 * np.array([np.cos(q[0]), np.sin(q[0])])
    a = q[0] + q[1] - p.delta_e
    pe = p.l1 * np.array([np.cos(q[0]), np.sin(q[0])]) + p.lce * np.array([np.cos(a), np.sin(a)])
    return p1, pe


def _inertia_from_geometry(p: ArmParameters, q, payload: float = 1.0):
    """M(q) = m1 J1^T J1 + me Je^T Je + I1 e1 e1^T + Ie (1,1)(1,1)^T, J from the link geometry (finite differences),
    with the end-effector's me and Ie multiplied by ``payload``."""
    J1 = _fd(lambda qq: _com_positions(p, qq)[0], q)
    Je = _fd(lambda qq: _com_positions(p, qq)[1], q)
    return p.m1 * J1.T @ J1 + payload * (p.me * Je.T @ Je + p.Ie * np.ones((2, 2))) + p.I1 * np.diag([1.0, 0.0])


@pytest.mark.parametrize("factor", [1.0, 1.2])
def test_arm_inertia_is_the_kinetic_energy_hessian(rng, factor):
    p = ArmParameters()
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 2)
        M = p.scaled_payload(factor).M(q)
        assert_allclose(M, _inertia_from_geometry(p, q, factor), rtol=1e-8, atol=1e-8)
        assert_allclose(M, M.T, rtol=0, atol=0)
        assert np.linalg.eigvalsh(M).min() > 0


def test_default_arm_is_slotine_and_li_example(rng):
    """The default arm is that of Slotine & Li (Applied Nonlinear Control, ex. 9.2): M11 = a1 + 2 a3 cos q2 + 2 a4 sin q2,
    M12 = a2 + a3 cos q2 + a4 sin q2, M22 = a2 with their a = (3.34, 0.97, 1.04, 0.6) (a3 = 1.2 cos 30 deg)."""
    a1, a2, a3, a4 = 3.34, 0.97, 1.2 * np.cos(np.pi / 6), 0.6
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 2)
        c, s_ = np.cos(q[1]), np.sin(q[1])
        book = np.array([[a1 + 2 * a3 * c + 2 * a4 * s_, a2 + a3 * c + a4 * s_], [a2 + a3 * c + a4 * s_, a2]])
        assert_allclose(ArmParameters().M(q), book, rtol=1e-12)


def test_arm_mdot_minus_2c_is_skew_and_gravity_is_grad_v(rng):
    p = ArmParameters(grav=9.81)
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2, 2, 2)
        Mdot = _fd(p.M, q) @ qd
        S = Mdot - 2 * p.C(q, qd)
        assert_allclose(S, -S.T, atol=1e-7)
        assert_allclose(p.gravity(q), _fd(lambda qq: np.array(p.potential(qq)), q), rtol=1e-7, atol=1e-7)


def _energy_drift(plant, h, duration=2.0):
    """max |E(t) - E(0)| / (T(0) + |V(0)|) of the true arm under RK4 with u = 0."""
    true = plant.true
    x = np.array([0.3, -1.0, 1.5, -2.0])
    E0 = true.energy(x[:2], x[2:])
    scale = 0.5 * x[2:] @ true.M(x[:2]) @ x[2:] + abs(true.potential(x[:2]))
    u = np.zeros(2)
    worst = 0.0
    for i in range(int(round(duration / h))):
        x = rk4_step(lambda t, s: plant.dynamics(t, s, u), i * h, x, h)
        worst = max(worst, abs(true.energy(x[:2], x[2:]) - E0))
    assert abs(x[2]) + abs(x[3]) > 0.1  # still moving: the test is not vacuous
    return worst / scale


@pytest.mark.parametrize("cls", [TwoLinkArm, TwoLinkArmVertical])
@pytest.mark.parametrize("model_error", [0.0, 0.2])
def test_arm_energy_is_conserved_without_input(cls, model_error):
    """The true, frictionless arm with u = 0 and d = 0 keeps T + V: drift < 1e-7 of T(0) + |V(0)| over 2 s of RK4 at
    h = 1 ms, and the drift falls like h^4 (RK4's order): halving h divides it by more than 10."""
    plant = cls(model_error=model_error, disturbance_gain=0.0)
    coarse, fine = _energy_drift(plant, 1e-3), _energy_drift(plant, 5e-4)
    assert coarse < 1e-7, coarse
    assert coarse / fine > 10.0, (coarse, fine)


def test_arm_dynamics_are_eq3_with_dG(rng):
    """The fast dynamics equal F + G u + c (dF + dG u) + c_d d(s t) of the base class, and c = 1 is M_t^-1 (u - C_t q' - g_t) + d."""
    for c, cd, s in ((1.0, 1.0, 1.0), (0.5, 2.0, 1.7), (0.0, 0.0, 1.0)):
        plant = TwoLinkArmVertical(model_error=0.3, uncertainty_gain=c, disturbance_gain=cd, disturbance_frequency_scale=s)
        x, u, t = rng.uniform(-1, 1, 4), rng.uniform(-5, 5, 2), 1.3
        assert_allclose(plant.dynamics(t, x, u), Plant.dynamics(plant, t, x, u), rtol=1e-12, atol=1e-12)
    plant = TwoLinkArmVertical(model_error=0.3)
    q, qd = x[:2], x[2:]
    tr = plant.true
    tau_d = [0.5 * np.sin(2 * t) + 0.3 * np.sin(0.7 * t + 1), 0.4 * np.sin(1.5 * t) + 0.2 * np.cos(3 * t)]  # the docstring's
    expect = np.linalg.solve(tr.M(q), u - tr.C(q, qd) @ qd - tr.gravity(q) + tau_d)
    assert_allclose(plant.dynamics(t, x, u)[2:], expect, rtol=1e-12)
    # the true arm is the nominal one with a payload (me, Ie) 1 + model_error = 1.3 times heavier
    assert_allclose(tr.M(q), _inertia_from_geometry(ArmParameters(), q, 1.3), rtol=1e-8, atol=1e-8)
    nominal = TwoLinkArmVertical()
    assert_allclose(nominal.F(x) + nominal.G(x) @ u, np.linalg.solve(nominal.model.M(q), u - nominal.model.C(q, qd) @ qd - nominal.model.gravity(q)))
    assert np.all(nominal.delta_F(x) == 0) and np.all(nominal.delta_G(x) == 0)


def test_plant_parameters_refused_where_unused():
    with pytest.raises(ConfigError, match="has no parameter model_error.*two_link_arm"):
        make_plant("chen2014_eq52", 2, 2, model_error=0.2)
    with pytest.raises(ConfigError, match="has no parameter gain_determinant.*near_singular_2dof"):
        make_plant("two_link_arm", 2, 2, gain_determinant=0.5)
    values, _ = validate(load_params_file(CONFIG / "paper_sec5_working.yaml") | {"model_error": 0.1})
    with pytest.raises(ConfigError, match="has no parameter model_error"):
        build_plant(values)


@pytest.mark.parametrize("c,cd,scale", [(1.0, 1.0, 1.0), (0.0, 1.0, 2.0), (0.5, 2.0, 0.7)])
def test_chen2014_parameters_scale_the_terms_of_eq52(rng, c, cd, scale):
    """x_n' = F + G u + c dF + cd d(x, scale t), each term transcribed from eq. (52) independently (conftest.eq52_terms);
    the defaults (1, 1, 1) are eq. (52) itself."""
    p = Chen2014Plant(uncertainty_gain=c, disturbance_gain=cd, disturbance_frequency_scale=scale)
    for _ in range(10):
        x, u, t = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 2), rng.uniform(0, 20)
        F, G, dF, _ = eq52_terms(x, t)
        d = eq52_terms(x, scale * t)[3]
        assert_allclose(p.dynamics(t, x, u)[2:], F + G @ u + c * dF + cd * d, rtol=1e-13, atol=1e-15)
        assert_allclose(p.true_lumped(x, t), c * dF + cd * d, rtol=1e-13, atol=1e-15)


# --------------------------------------------------------------------------- near-singular and third-order

@pytest.mark.parametrize("eps", [1.0, 0.05, 1e-3, 0.0])
def test_near_singular_det_and_singular_values(rng, eps):
    plant = NearSingularPlant(gain_determinant=eps)
    for _ in range(5):
        x = rng.uniform(-2, 2, 4)
        G = plant.G(x)
        assert_allclose(np.linalg.det(G), eps, atol=1e-12)
        assert_allclose(np.linalg.svd(G, compute_uv=False), [1.0, eps], atol=1e-12)
    if eps == 1.0:
        assert_allclose(G, np.eye(2), atol=1e-12)


def test_regularised_inverse_passes_sigma2_over_sigma2_plus_delta(rng):
    """Along the weak direction w of G (sigma = eps), G v = eps^2 / (eps^2 + delta) u_r: what delta costs."""
    eps, delta = 0.05, 0.0025
    plant = NearSingularPlant(gain_determinant=eps)
    x = rng.uniform(-1, 1, 4)
    G = plant.G(x)
    _, V = np.linalg.eigh(G)
    w = V[:, 0]  # eigenvalue eps
    delivered = G @ regularised_inverse(G, delta) @ w
    assert_allclose(delivered, eps**2 / (eps**2 + delta) * w, atol=1e-12)
    assert_allclose(np.linalg.norm(regularised_inverse(G, delta) @ w), eps / (eps**2 + delta), rtol=1e-12)


def test_near_singular_model_reads_gain_determinant():
    values, _ = validate(load_params_file(CONFIG / "near_singular.yaml"))
    assert_allclose(np.linalg.det(build_model(values).G(np.zeros(4))), values["gain_determinant"])
    assert_allclose(np.linalg.det(build_plant(values).G(np.zeros(4))), values["gain_determinant"])


def test_third_order_plant_is_its_documented_equations(rng):
    """The chain x1' = x2, x2' = x3 and x3' = F + G u + dF + d with each term transcribed from the class docstring;
    det G >= 1.38 everywhere (e_s, es_bar and tau of order 3: test_core_small's property tests with n = 3)."""
    plant = ThirdOrderPlant()
    for _ in range(20):
        x11, x12, x21, x22, x31, x32 = x = rng.uniform(-3, 3, 6)
        u, t = rng.uniform(-2, 2, 2), rng.uniform(0, 10)
        F = [-x11 - 1.5 * x21 - x31 + 0.5 * np.sin(x12), -0.8 * x12 - x22 - 1.2 * x32 + 0.3 * x11 * x21]
        G = np.array([[2 + 0.5 * np.cos(x11), 0.4], [0.3 * np.sin(x12), 1.5 + 0.5 * np.cos(x22)]])
        dF = [0.3 * np.sin(x21 * x12) + 0.2 * x31 * np.cos(x11), 0.2 * np.sin(x11 + x32)]
        d = [0.4 * np.sin(t) + 0.2 * np.sin(3 * t), 0.3 * np.cos(2 * t) + 0.1 * x21 * np.sin(t)]
        assert np.linalg.det(plant.G(x)) >= 1.38 - 1e-12
        dx = plant.dynamics(t, x, u)
        assert_allclose(dx[:4], x[2:], rtol=0, atol=0)
        assert_allclose(dx[4:], np.add(F, G @ u) + np.add(dF, d), rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("name", ["manipulator.yaml", "near_singular.yaml", "third_order.yaml"])
def test_library_configs_run_end_to_end(name):
    values, warnings = validate(load_params_file(CONFIG / name))
    r = simulate(values, "sampled", 1.0)
    assert r.divergence is None and r.data.shape[0] == 1001
    assert np.all(np.isfinite(r.data))


# --------------------------------------------------------------------------- checks of a plant against the parameters

class _BadShape(Plant):
    name = "bad_shape"
    n, m = 2, 2

    def F(self, x):
        return np.zeros(3)

    def G(self, x):
        return np.eye(2)


class _Raises(_BadShape):
    name = "raises"

    def F(self, x):
        raise ZeroDivisionError("boom")


def test_plant_terms_checked_at_build(monkeypatch):
    with pytest.raises(ConfigError, match=r"F\(x\) has shape \(3,\), but n=2, m=2 need \(2,\)"):
        check_plant(_BadShape(), np.zeros(4))
    with pytest.raises(ConfigError, match=r"F\(x\) raised ZeroDivisionError: boom"):
        check_plant(_Raises(), np.zeros(4))
    monkeypatch.setitem(BUILTIN_PLANTS, "bad_shape", _BadShape)
    monkeypatch.setitem(BUILTIN_PLANTS, "not_a_plant", lambda **kw: object())
    with pytest.raises(ConfigError, match="F\\(x\\) has shape"):
        make_plant("bad_shape", 2, 2)
    with pytest.raises(ConfigError, match="not a dobc_ros.core.plants.Plant"):
        make_plant("not_a_plant", 2, 2)
    with pytest.raises(ConfigError, match="has n=3, m=2 but the parameters say n=2, m=2"):
        make_plant("third_order_2dof", 2, 2)


def test_dobc_sim_refuses_mismatched_plant(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text((CONFIG / "third_order.yaml").read_text().replace("plant: third_order_2dof", "plant: two_link_arm"))
    assert sim.command(str(cfg), "sampled", 0.1, str(tmp_path / "o.csv"), quiet=True) == ExitCode.ERROR
    assert "plant 'two_link_arm' has n=2, m=2 but the parameters say n=3, m=2" in capsys.readouterr().err
    cfg.write_text((CONFIG / "manipulator.yaml").read_text().replace("plant: two_link_arm", "plant: chen2014_eq52"))
    assert sim.command(str(cfg), "sampled", 0.1, str(tmp_path / "o.csv"), quiet=True) == ExitCode.ERROR
    assert "plant 'chen2014_eq52' has no parameter model_error" in capsys.readouterr().err


# --------------------------------------------------------------------------- plug-in by entry point

def _install_plugin(root: Path, module_src: str, entry: str = "pendulum = dobc_pendulum:Pendulum") -> None:
    """A minimal installed distribution: the module plus a .dist-info with entry_points.txt, on ``root``."""
    (root / "dobc_pendulum").mkdir()
    (root / "dobc_pendulum" / "__init__.py").write_text(module_src)
    info = root / "dobc_pendulum-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: dobc-pendulum\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text(f"[dobc_ros.plants]\n{entry}\n")


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """The example plug-in of docs/PLANTS.md (examples/plant_plugin) installed into a temporary path entry."""
    site = tmp_path / "site"
    site.mkdir()
    _install_plugin(site, (EXAMPLE / "dobc_pendulum" / "__init__.py").read_text())
    monkeypatch.syspath_prepend(str(site))
    yield site
    sys.modules.pop("dobc_pendulum", None)


def test_entry_point_is_declared_in_the_example_pyproject():
    assert 'pendulum = "dobc_pendulum:Pendulum"' in (EXAMPLE / "pyproject.toml").read_text()
    assert '[project.entry-points."dobc_ros.plants"]' in (EXAMPLE / "pyproject.toml").read_text()


def test_docs_show_the_example_plugin_verbatim():
    doc = (ROOT / "docs" / "PLANTS.md").read_text()
    for f in (EXAMPLE / "dobc_pendulum" / "__init__.py", EXAMPLE / "pyproject.toml", EXAMPLE / "pendulum.yaml"):
        assert f.read_text().strip() in doc, f"docs/PLANTS.md does not show {f.relative_to(ROOT)} as it is"


def test_plugin_selected_by_plant_parameter_in_dobc_sim(plugin, tmp_path):
    out = tmp_path / "run.csv"
    assert sim.command(str(EXAMPLE / "pendulum.yaml"), "sampled", 3.0, str(out), quiet=True) == ExitCode.OK
    cols, data = read_csv(out)
    assert cols[:3] == ["t", "x1_1", "x2_1"] and data.shape == (3001, len(cols))
    e = data[:, cols.index("e_1")]
    assert abs(e[-1000:]).max() < 0.05 * abs(e[0])  # it tracks
    from dobc_pendulum import Pendulum

    assert isinstance(make_plant("pendulum", 2, 1), Pendulum)


def test_plugin_in_a_fresh_dobc_sim_process(plugin, tmp_path):
    """The console script in a new interpreter finds the plug-in through PYTHONPATH alone: no change to dobc_ros."""
    out = tmp_path / "run.csv"
    env = {"PYTHONPATH": str(plugin), "PATH": str(Path(sys.executable).parent)}
    p = subprocess.run([sys.executable, "-m", "dobc_ros.sim", "--config", str(EXAMPLE / "pendulum.yaml"), "--duration", "0.5",
                        "-o", str(out)], capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert out.exists()


def test_plugin_with_wrong_orders_or_broken_import_is_refused(tmp_path, monkeypatch, capsys):
    site = tmp_path / "site"
    site.mkdir()
    _install_plugin(site, textwrap.dedent("""
        import numpy as np
        from dobc_ros.core.plants import Plant
        class Pendulum(Plant):
            name = "pendulum"; n = 2; m = 1
            def F(self, x): return np.zeros(2)
            def G(self, x): return np.eye(1)
        """), entry="pendulum = dobc_pendulum:Pendulum\nbroken = dobc_pendulum_missing:Nothing")
    monkeypatch.syspath_prepend(str(site))
    try:
        with pytest.raises(ConfigError, match=r"F\(x\) has shape \(2,\), but n=2, m=1 need \(1,\)"):
            make_plant("pendulum", 2, 1)
        with pytest.raises(ConfigError, match="plant 'broken': entry point 'dobc_pendulum_missing:Nothing'.*failed to load: ModuleNotFoundError"):
            make_plant("broken", 2, 1)
        cfg = tmp_path / "c.yaml"
        cfg.write_text((EXAMPLE / "pendulum.yaml").read_text())
        assert sim.command(str(cfg), "sampled", 0.1, str(tmp_path / "o.csv"), quiet=True) == ExitCode.ERROR
        assert "F(x) has shape (2,)" in capsys.readouterr().err
    finally:
        sys.modules.pop("dobc_pendulum", None)


# --------------------------------------------------------------------------- ablations

ARM = CONFIG / "manipulator.yaml"


def _arm(**kw):
    """The manipulator config with a band wide enough that the inputs do not saturate in these short runs."""
    wide = {"saturation_lower": [-1e3, -1e3], "saturation_upper": [1e3, 1e3]}
    return validate(load_params_file(ARM) | wide | kw)[0]


def _traj(values, duration=0.5):
    r = simulate(values, "sampled", duration)
    assert r.divergence is None
    return r


def _xu(r):
    return np.hstack((r.column("x1"), r.column("x2"), r.column("u")))


def test_full_scheme_depends_on_observer_and_fuzzy():
    """The invariance tests below are not vacuous: in the full scheme K, Dhat(0), Lambda and W(0) all matter."""
    base = _xu(_traj(_arm()))
    for change in ({"observer_gain": [50.0]}, {"initial_disturbance_estimate": [1.0, -1.0]},
                   {"initial_weights": [0.5]}, {"adaptation_gain": [10.0]}):
        assert np.abs(_xu(_traj(_arm(**change))) - base).max() > 1e-6, change


def test_no_observer_ignores_the_observer():
    base = _traj(_arm(use_observer=False))
    for change in ({"observer_gain": [50.0]}, {"initial_disturbance_estimate": [1.0, -1.0]}):
        r = _traj(_arm(use_observer=False, **change))
        assert np.array_equal(_xu(r), _xu(base)), change
        assert not np.array_equal(r.column("dhat"), base.column("dhat"))  # the observer still runs, unused
    ctrl = build_controller(_arm(use_observer=False))
    x, Yd = np.array([0.1, -0.2, 0.3, 0.0]), np.ones((3, 2))
    assert np.array_equal(ctrl.law(x, Yd, np.zeros(2)).v, ctrl.law(x, Yd, np.array([50.0, -50.0])).v)


def test_no_fuzzy_keeps_w_zero_and_ignores_fuzzy_parameters():
    base = _traj(_arm(use_fuzzy=False, initial_weights=[0.3]))
    assert np.all(base.column("w_norm") == 0.0)
    for change in ({"adaptation_gain": [10.0]}, {"initial_weights": [0.7]}, {"fuzzy_widths": [0.5]}):
        assert np.array_equal(_xu(_traj(_arm(use_fuzzy=False, **change))), _xu(base)), change


def test_computed_torque_is_section5_without_observer_and_fuzzy():
    ct = _traj(_arm(scheme="computed_torque", use_observer=True, use_fuzzy=True, initial_weights=[0.3]))
    ref = _traj(_arm(use_observer=False, use_fuzzy=False))
    assert np.array_equal(_xu(ct), _xu(ref))
    assert np.all(ct.column("w_norm") == 0.0)
    # on the nominal model, with a vanishing delta, computed torque makes x'' = y_d'' + Kd e' + Kp e (Kd = k0 + gamma,
    # Kp = k0 gamma): the tracking error obeys e'' + Kd e' + Kp e = 0 whatever Dhat and W say
    values = _arm(scheme="computed_torque", delta=1e-12)
    ctrl, model = build_controller(values), build_model(values)
    x, Yd = np.array([0.1, -0.2, 0.3, 0.0]), np.array([[0.2, 0.1], [0.0, 0.3], [1.0, -1.0]])
    out = ctrl.law(x, Yd, np.array([50.0, -50.0]))
    assert np.array_equal(out.v, ctrl.law(x, Yd, np.zeros(2)).v)
    E = Yd[:2] - x.reshape(2, 2)
    k0, g = values["k"][0], values["gamma"]
    e_dd = Yd[2] - (model.F(x) + model.G(x) @ out.v)
    assert_allclose(e_dd + (k0 + g) * E[1] + k0 * g * E[0], 0.0, atol=1e-8)


def test_section4_uses_the_exact_inverse():
    values = _arm(scheme="section4")
    ctrl, model = build_controller(values), build_model(values)
    x, Yd = np.array([0.1, -0.2, 0.3, 0.0]), np.ones((3, 2))
    out = ctrl.law(x, Yd, np.array([0.5, -0.5]))
    assert_allclose(model.G(x) @ out.v, out.ur, rtol=1e-12)
    s5 = build_controller(_arm(delta=0.5)).law(x, Yd, np.array([0.5, -0.5]))
    assert_allclose(s5.ur, out.ur, rtol=1e-13)
    assert np.abs(model.G(x) @ s5.v - s5.ur).max() > 1e-3  # section5 with a large delta does not invert exactly
    sing = validate(load_params_file(CONFIG / "near_singular.yaml") | {"scheme": "section4", "gain_determinant": 0.0})[0]
    with pytest.raises(SingularGainError):
        build_controller(sing).law(np.zeros(4), np.ones((3, 2)), np.zeros(2))


# --------------------------------------------------------------------------- the node suite (live: deselected by -k "not live")

@pytest.mark.live
@pytest.mark.timeout(300)
@pytest.mark.parametrize("which", ["near_singular", "plugin"])
def test_live_nodes_select_library_and_plugin_plants(which, tmp_path, monkeypatch):
    """The four nodes, in lockstep, run a library plant whose G needs gain_determinant in the observer and controller,
    and an entry-point plant found through PYTHONPATH alone; both equal dobc-sim's sampled run."""
    pytest.importorskip("rclpy")
    from test_nodes_live import run_lockstep

    if which == "plugin":
        site = tmp_path / "site"
        site.mkdir()
        _install_plugin(site, (EXAMPLE / "dobc_pendulum" / "__init__.py").read_text())
        monkeypatch.setenv("PYTHONPATH", str(site))
        monkeypatch.syspath_prepend(str(site))
        config = EXAMPLE / "pendulum.yaml"
    else:
        config = CONFIG / "near_singular.yaml"
    try:
        cols, data, _ = run_lockstep(tmp_path, config, 0.3)
        values, _ = validate(load_params_file(config))
        ref = simulate(values, "sampled", 0.3)
    finally:
        sys.modules.pop("dobc_pendulum", None)
    assert cols == ref.columns
    assert data.shape == ref.data.shape == (301, len(ref.columns)), (data[:2, 0], data[-2:, 0])
    assert np.all(np.isfinite(data))
    assert_allclose(data[:, cols.index("t")], ref.data[:, 0], atol=1e-12)
    dhat0 = data[0, [i for i, c in enumerate(cols) if c.startswith("dhat_")]]
    assert_allclose(dhat0, values["initial_disturbance_estimate"], rtol=0, atol=1e-12)  # zhat(0) from the measured x(0)
    assert_allclose(data, ref.data, rtol=0, atol=1e-9)
