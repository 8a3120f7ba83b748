"""Robot plants in the core: the URDF nominal model (Pinocchio) and MuJoCo as the true plant (issue 13, §2-§3).

Oracles are independent of the code under test: the library's closed-form two-link arm
(Slotine & Li), a textbook cart-pole M(q), h(q, q'), and MuJoCo's own forward dynamics.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dobc_ros import sim
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.errors import ConfigError
from dobc_ros.core.mujoco_plant import Wrench
from dobc_ros.core.plant_library import TwoLinkArm, TwoLinkArmVertical
from dobc_ros.core.records import read_csv
from dobc_ros.core.simulate import simulate
from dobc_ros.core.step import PlantStepper

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "models" / "two_link_arm.urdf"
MJCF = ROOT / "models" / "two_link_arm.xml"
CONFIG = ROOT / "config" / "two_link_urdf.yaml"


def _pin():
    return pytest.importorskip("pinocchio")


def _mujoco():
    return pytest.importorskip("mujoco")


def _urdf_plant(**kw):
    from dobc_ros.core.urdf_model import UrdfPlant

    return UrdfPlant(**kw)


def _mujoco_plant(path, **kw):
    from dobc_ros.core.mujoco_plant import MujocoPlant

    return MujocoPlant(mjcf_file=str(path), **kw)


def _one_line_error(fn, *words):
    with pytest.raises(ConfigError) as info:
        fn()
    text = str(info.value)
    assert "\n" not in text, text
    for w in words:
        assert w in text, text
    return text


# --------------------------------------------------------------------------- the core without the extras

def test_core_imports_and_refuses_cleanly_without_pinocchio_and_mujoco():
    code = textwrap.dedent("""
        import sys
        sys.modules["pinocchio"] = None   # import pinocchio -> ImportError
        sys.modules["mujoco"] = None
        import dobc_ros.core, dobc_ros.core.build, dobc_ros.core.simulate
        from dobc_ros.core.config import validate
        from dobc_ros.core.errors import ConfigError
        from dobc_ros.core.build import build_model
        validate({})
        try:
            build_model(validate({"plant": "urdf", "urdf_file": "x.urdf"})[0])
        except ConfigError as exc:
            print(exc)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True).stdout
    assert "needs Pinocchio: pip install pin" in out


# --------------------------------------------------------------------------- URDF model (Pinocchio)

def _max_diff(a, b, states):
    return max(max(np.abs(a.F(x) - b.F(x)).max(), np.abs(a.G(x) - b.G(x)).max()) for x in states)


def test_urdf_two_link_arm_equals_the_library_arm_to_1e_9():
    _pin()
    rng = np.random.default_rng(13)
    states = [np.concatenate((rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2))) for _ in range(200)]
    # joint axes along z, gravity along -z: no gravity torque = the horizontal arm
    horizontal = _urdf_plant(urdf_file=str(URDF), joints=["shoulder", "elbow"])
    assert _max_diff(horizontal, TwoLinkArm(), states) < 1e-9
    # gravity along -y of the plane of motion = the vertical arm (gravity inside F)
    vertical = _urdf_plant(robot_description=URDF.read_text(), joints=["shoulder", "elbow"], gravity=[0.0, -9.81, 0.0])
    assert _max_diff(vertical, TwoLinkArmVertical(), states) < 1e-9
    # the nominal parts only: the library arm with a model error has the same F, G (dF, dG are separate)
    assert _max_diff(horizontal, TwoLinkArm(model_error=0.2), states[:20]) < 1e-9


def test_urdf_joint_order_is_the_order_of_joints():
    _pin()
    p = _urdf_plant(urdf_file=str(URDF), joints=["elbow", "shoulder"])
    lib = TwoLinkArm()
    swap = [1, 0, 3, 2]
    for x in np.random.default_rng(1).uniform(-2, 2, (20, 4)):
        assert_allclose(p.F(x[swap]), lib.F(x)[[1, 0]], atol=1e-9)
        assert_allclose(p.G(x[swap]), lib.G(x)[np.ix_([1, 0], [1, 0])], atol=1e-9)


CART_POLE = """<?xml version="1.0"?>
<robot name="cart_pole">
  <link name="world_link"/>
  <joint name="cart" type="prismatic">
    <parent link="world_link"/><child link="cart_link"/>
    <axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="10"/>
  </joint>
  <link name="cart_link">
    <inertial><origin xyz="0 0 0"/><mass value="{mc}"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="cart_link"/><child link="pole"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="100" velocity="10"/>
  </joint>
  <link name="pole">
    <inertial><origin xyz="0 0 {l}"/><mass value="{mp}"/><inertia ixx="{I}" ixy="0" ixz="0" iyy="{I}" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="wrist" type="{wrist}">
    <parent link="pole"/><child link="tip"/>
    <origin xyz="0 0 {tip}"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="tip">
    <inertial><origin xyz="0.05 0 0.05"/><mass value="0.3"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.004"/></inertial>
  </link>
</robot>
"""


def test_urdf_prismatic_and_revolute_against_the_textbook_cart_pole():
    _pin()
    mc, mp, l, I, g = 2.0, 0.7, 0.4, 0.05, 9.81
    xml = CART_POLE.format(mc=mc, mp=mp, l=l, I=I, wrist="fixed", tip=0.8)
    tip = xml.index('<link name="tip">')
    xml = xml[:tip] + '<link name="tip"/>\n</robot>\n'  # a massless tip: the textbook cart-pole
    p = _urdf_plant(robot_description=xml, joints=["cart", "hinge"])
    for xc, th, xd, thd in np.random.default_rng(2).uniform(-2, 2, (30, 4)):
        M = np.array([[mc + mp, mp * l * np.cos(th)], [mp * l * np.cos(th), mp * l**2 + I]])
        h = np.array([-mp * l * np.sin(th) * thd**2, -mp * g * l * np.sin(th)])
        x = np.array([xc, th, xd, thd])
        assert_allclose(p.G(x), np.linalg.inv(M), atol=1e-9)
        assert_allclose(p.F(x), -np.linalg.solve(M, h), atol=1e-9)


def test_urdf_unlisted_joints_are_locked_at_zero():
    _pin()
    movable = _urdf_plant(robot_description=CART_POLE.format(mc=2, mp=0.7, l=0.4, I=0.05, wrist="revolute", tip=0.8),
                          joints=["cart", "hinge"])
    fixed = _urdf_plant(robot_description=CART_POLE.format(mc=2, mp=0.7, l=0.4, I=0.05, wrist="fixed", tip=0.8),
                        joints=["cart", "hinge"])
    assert movable.arm.locked == ["wrist"] and fixed.arm.locked == []
    for x in np.random.default_rng(3).uniform(-2, 2, (20, 4)):
        assert_allclose(movable.F(x), fixed.F(x), atol=1e-12)
        assert_allclose(movable.G(x), fixed.G(x), atol=1e-12)


BRANCHED = """<robot name="branched"><link name="base"/>
  <joint name="left" type="revolute"><parent link="base"/><child link="l"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <link name="l"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="right" type="revolute"><parent link="base"/><child link="r"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <link name="r"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="spin" type="continuous"><parent link="l"/><child link="s"/><axis xyz="0 0 1"/></joint>
  <link name="s"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
</robot>"""


def test_urdf_bad_input_gives_one_line_config_errors():
    _pin()
    _one_line_error(lambda: _urdf_plant(robot_description="<robot name='x'><link name='a'>", joints=["a"]), "does not parse")
    _one_line_error(lambda: _urdf_plant(urdf_file=str(URDF), joints=["shoulder", "wrist"]), "'wrist'", "shoulder, elbow")
    _one_line_error(lambda: _urdf_plant(robot_description=BRANCHED, joints=["left", "right"]), "'left'", "'right'", "non-serial")
    _one_line_error(lambda: _urdf_plant(robot_description=BRANCHED, joints=["left", "spin"]), "'spin'", "revolute and prismatic")
    _one_line_error(lambda: _urdf_plant(urdf_file="/nonexistent.urdf", joints=["a"]), "cannot read urdf_file")
    _one_line_error(lambda: _urdf_plant(joints=["a"]), "exactly one of urdf_file")
    _one_line_error(lambda: _urdf_plant(urdf_file=str(URDF), joints=["shoulder", "shoulder"]), "twice")
    # through the parameters: m and the joints disagree (joints is not in the schema until phase 2: given directly)
    from dobc_ros.core.robots import robot_cross_check

    values = {**validate({"plant": "urdf", "urdf_file": str(URDF)})[0], "joints": ["shoulder"]}
    _one_line_error(lambda: robot_cross_check(values, values), "m = 2")
    _one_line_error(lambda: validate({"plant": "mujoco"}), "true plant only")
    from dobc_ros.core.build import build_model

    both = validate({"plant": "urdf", "urdf_file": "a", "robot_description": "<robot/>"})[0]
    _one_line_error(lambda: build_model(both), "exactly one")


def test_string_array_parameters_are_coerced_and_checked():
    from dobc_ros.core.config import check_scalar, coerce
    from dobc_ros.core.robots import joints_spec

    spec = joints_spec()
    assert coerce(spec, ("shoulder", "elbow")) == ["shoulder", "elbow"]
    check_scalar(spec, ["shoulder"])
    for bad in ("shoulder", [1, 2], [["a"]]):
        _one_line_error(lambda: coerce(spec, bad), "list of strings")


def test_urdf_locked_branch_is_allowed_and_an_empty_joints_list_means_every_movable_joint():
    _pin()
    p = _urdf_plant(robot_description=BRANCHED, joints=["left"])  # right and spin locked
    assert p.m == 1 and sorted(p.arm.locked) == ["right", "spin"]
    assert _urdf_plant(urdf_file=str(URDF)).arm.joints == ["shoulder", "elbow"]


# --------------------------------------------------------------------------- MuJoCo plant

NOMINAL_MJCF = """<mujoco model="nominal_arm">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="{integrator}"/>
  <default><geom contype="0" conaffinity="0"/><joint type="hinge" axis="0 0 1"/></default>
  <worldbody>
    <body name="link1"><joint name="shoulder"/>
      <inertial pos="0.5 0 0" mass="1.0" diaginertia="0.12 0.12 0.12"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.04"/>
      <body name="link2" pos="1 0 0"><joint name="elbow"/>
        <inertial pos="0.5196152422706632 -0.3 0" mass="2.0" diaginertia="0.25 0.25 0.25"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.03"/>
      </body>
    </body>
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>"""
MOTORS = '<motor joint="shoulder"/><motor joint="elbow" gear="2"/>'


def _nominal(tmp_path, integrator="RK4", actuators=MOTORS, name="nominal.xml"):
    path = tmp_path / name
    path.write_text(NOMINAL_MJCF.format(integrator=integrator, actuators=actuators))
    return path


def _stepper(plant, x0, rate=1000.0):
    from dobc_ros.core.mujoco_plant import MujocoStepper

    return MujocoStepper(plant, np.full(2, -50.0), np.full(2, 50.0), 1.0 / rate, 1e3, np.asarray(x0, dtype=float))


def _inputs(steps):
    t = np.arange(steps) * 1e-3
    return np.stack((3.0 * np.sin(2.0 * t) + 1.0, -2.0 * np.cos(3.0 * t)), axis=1)


def test_mujoco_follows_the_library_arm_over_1s_with_zoh_input(tmp_path):
    """Same dynamics (the nominal arm without payload, damping or friction) => same trajectory.

    MuJoCo's RK4 and the library's RK4 at 1 ms integrate the same ODE; what is left is round-off
    of two different computations of M and h (CRBA vs closed form): measured 4.4e-16 at worst over
    the 1000 samples, asserted at 1e-12. MuJoCo's semi-implicit Euler (and implicitfast, the same
    without damping) is first order in h: measured 2.1e-3 at worst, asserted at 5e-3.
    A gear of 2 on the elbow checks the torque scaling ctrl = u / gear.
    """
    _mujoco()
    x0 = np.array([0.3, -0.5, 0.2, 0.1])
    ref = PlantStepper(TwoLinkArm(uncertainty_gain=0.0, disturbance_gain=0.0), -50 * np.ones(2), 50 * np.ones(2), 1e-3, 1, 1e3)
    for integrator, tol in (("RK4", 1e-12), ("Euler", 5e-3), ("implicitfast", 5e-3)):
        mj = _stepper(_mujoco_plant(_nominal(tmp_path, integrator, name=f"{integrator}.xml")), x0)
        xa, xb, worst = x0.copy(), x0.copy(), 0.0
        for k, u in enumerate(_inputs(1000)):
            xa, xb = mj.advance(k * 1e-3, xa, u), ref.advance(k * 1e-3, xb, u)
            worst = max(worst, float(np.abs(xa - xb).max()))
        assert abs(xa[0] - x0[0]) > 0.1  # it moved
        assert worst < tol, (integrator, worst)


def test_mujoco_rigid_body_terms_equal_the_library_arm(tmp_path):
    _mujoco()
    p, lib = _mujoco_plant(_nominal(tmp_path)), TwoLinkArm(uncertainty_gain=0.0, disturbance_gain=0.0)
    u = np.array([0.7, -1.1])
    for x in np.random.default_rng(5).uniform(-2, 2, (20, 4)):
        assert_allclose(p.F(x), lib.F(x), atol=1e-9)
        assert_allclose(p.G(x), lib.G(x), atol=1e-9)
        assert_allclose(p.dynamics(0.0, x, u), lib.dynamics(0.0, x, u), atol=1e-9)


@pytest.mark.parametrize("body, torque", [("link2", [1.5, 1.5]), ("link1", [1.5, 0.0])])
def test_mujoco_wrench_torque_is_the_joint_torque_J_transpose_w(tmp_path, body, torque):
    """A torque tau_z on link 2 is the generalised force J^T w = [tau_z, tau_z] (both hinges about z); on link 1,
    [tau_z, 0]: a torque pulse at the shoulder joint is ``wrench_body: link1``."""
    _mujoco()
    path = _nominal(tmp_path)
    x0 = np.array([0.1, 0.4, 0.0, 0.0])
    pushed = _stepper(_mujoco_plant(path, wrench=Wrench(body, (0, 0, 0, 0, 0, 1.5), "pulse", start=0.1, duration=0.2)), x0)
    driven = _stepper(_mujoco_plant(path), x0)
    xa, xb = x0.copy(), x0.copy()
    for k in range(500):
        t = k * 1e-3
        xa = pushed.advance(t, xa, np.zeros(2))
        xb = driven.advance(t, xb, np.array(torque) if 0.1 <= t < 0.1 + 0.2 else np.zeros(2))  # the pulse's own boundary
        assert_allclose(xa, xb, atol=1e-12)
    assert abs(xa[0] - x0[0]) > 1e-3
    assert Wrench(profile="sinusoid", frequency=2.0, start=1.0).level(1.0 + np.pi / 4) == pytest.approx(1.0)
    assert Wrench(profile="constant", start=1.0).level(0.99) == 0.0


def test_mujoco_stepper_resets_to_a_state_it_did_not_return(tmp_path):
    _mujoco()
    plant = _mujoco_plant(_nominal(tmp_path))
    a = _stepper(plant, np.zeros(4))
    a.advance(0.0, np.zeros(4), np.ones(2))
    x1 = np.array([0.5, 0.2, -0.1, 0.3])
    fresh = _stepper(plant, x1)
    assert_allclose(a.advance(0.0, x1, np.ones(2)), fresh.advance(0.0, x1, np.ones(2)), atol=0)


def test_mujoco_motor_ranges_must_not_clip_inside_the_saturation_band_and_effort_is_u(tmp_path):
    _mujoco()
    from dobc_ros.core.mujoco_plant import MujocoStepper

    wide = _nominal(tmp_path, actuators='<motor joint="shoulder" ctrlrange="-60 60"/><motor joint="elbow" gear="2" ctrlrange="-30 30"/>',
                    name="wide.xml")
    stepper = _stepper(_mujoco_plant(wide), np.zeros(4))  # band +-50: gear 2 x 30 = 60 covers it
    stepper.advance(0.0, np.zeros(4), np.array([1.5, -2.5]))
    assert_allclose(stepper.effort(), [1.5, -2.5], atol=1e-12)
    _one_line_error(lambda: stepper.set_limits(np.full(2, -70.0), np.full(2, 70.0)), "'shoulder'", "ctrlrange", "clip")
    narrow = _nominal(tmp_path, actuators='<motor joint="shoulder"/><motor joint="elbow" forcerange="-5 5"/>', name="narrow.xml")
    _one_line_error(lambda: MujocoStepper(_mujoco_plant(narrow), np.full(2, -8.0), np.full(2, 8.0), 1e-3, 1e3, np.zeros(4)),
                    "'elbow'", "forcerange", "[-5, 5]")


def test_mujoco_uncertainty_gain_scales_damping_and_friction(tmp_path):
    _mujoco()
    x = np.array([0.2, 0.3, 1.0, -1.0])
    with_d = _mujoco_plant(MJCF).dynamics(0.0, x, np.zeros(2))
    without = _mujoco_plant(MJCF, uncertainty_gain=0.0).dynamics(0.0, x, np.zeros(2))
    rigid = _mujoco_plant(MJCF, uncertainty_gain=0.0)
    assert_allclose(without[2:], rigid.F(x), atol=1e-9)  # no damping, no friction: only the rigid body
    assert np.abs(with_d[2:] - without[2:]).max() > 0.05  # 0.3 N m s/rad damping and 0.2 N m friction act


def test_mujoco_actuator_mismatch_and_bad_mjcf_give_one_line_errors(tmp_path):
    _mujoco()
    one = _nominal(tmp_path, actuators='<motor joint="shoulder"/>', name="one.xml")
    _one_line_error(lambda: _mujoco_plant(one, joints=["shoulder", "elbow"]), "1 actuators", "joints lists 2")
    pos = _nominal(tmp_path, actuators='<motor joint="shoulder"/><position joint="elbow" kp="10"/>', name="pos.xml")
    _one_line_error(lambda: _mujoco_plant(pos, joints=["shoulder", "elbow"]), "not a <motor>")
    order = _nominal(tmp_path, actuators='<motor joint="elbow"/><motor joint="shoulder"/>', name="order.xml")
    _one_line_error(lambda: _mujoco_plant(order, joints=["shoulder", "elbow"]), "order of joints")
    _one_line_error(lambda: _mujoco_plant(_nominal(tmp_path), joints=["shoulder", "wrist"]), "'wrist'")
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body>")
    _one_line_error(lambda: _mujoco_plant(broken, joints=["a"]), "does not load")
    _one_line_error(lambda: _mujoco_plant(_nominal(tmp_path), wrench=Wrench("no_such_body")), "'no_such_body'")
    _one_line_error(lambda: validate({"wrench": [1.0, 0.0]}), "6 entries")
    _one_line_error(lambda: validate({"wrench": [0.0, 1.0, 0, 0, 0, 0]}), "wrench_body")


# --------------------------------------------------------------------------- the shipped example in dobc-sim

def _values(**over):
    params = load_params_file(CONFIG)
    params.update(over)
    return validate(params)[0]


def test_urdf_model_in_the_loop_equals_the_library_model(monkeypatch):
    """plant: urdf (model) with the library arm as the true plant = plant: two_link_arm, sample for sample."""
    _pin()
    monkeypatch.chdir(ROOT)
    common = dict(true_plant="two_link_arm", model_error=0.2, mjcf_file="", wrench_body="", wrench=[0.0] * 6)
    a = simulate(_values(**common), "sampled", 3.0)
    b = simulate(_values(**common, plant="two_link_arm", urdf_file=""), "sampled", 3.0)
    assert a.divergence is None and b.divergence is None
    assert_allclose(a.data, b.data, rtol=0, atol=1e-9)


def test_package_uris_resolve_to_the_shipped_models(tmp_path, monkeypatch):
    from dobc_ros.core.robots import resolve_model_path

    monkeypatch.chdir(tmp_path)  # not the checkout: a package:// URI does not depend on the working directory
    assert Path(resolve_model_path("package://dobc_ros/models/two_link_arm.urdf")).read_text() == URDF.read_text()
    assert resolve_model_path("models/x.urdf") == "models/x.urdf"
    _one_line_error(lambda: resolve_model_path("package://other_pkg/urdf/x.urdf"), "only package://dobc_ros/")
    _one_line_error(lambda: resolve_model_path("package://dobc_ros/models/none.urdf"), "no models/none.urdf")


def test_package_uris_resolve_in_an_install_prefix(tmp_path):
    """The layout of pip and colcon installs: <prefix>/lib/pythonX.Y/site-packages/dobc_ros, <prefix>/share/dobc_ros/models."""
    import shutil

    site = tmp_path / "prefix" / "lib" / "python3.x" / "site-packages"
    shutil.copytree(ROOT / "dobc_ros", site / "dobc_ros", ignore=shutil.ignore_patterns("__pycache__"))
    share = tmp_path / "prefix" / "share" / "dobc_ros" / "models"
    share.mkdir(parents=True)
    shutil.copy(URDF, share)
    code = "from dobc_ros.core.robots import resolve_model_path as r; print(r('package://dobc_ros/models/two_link_arm.urdf'))"
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    out = subprocess.run([sys.executable, "-c", code], env={**env, "PYTHONPATH": str(site)}, cwd=tmp_path,
                         capture_output=True, text=True, timeout=60, check=True).stdout.strip()
    assert out == str(share / "two_link_arm.urdf")


def test_dobc_sim_with_mujoco_is_deterministic_across_processes(tmp_path):
    _pin()
    _mujoco()
    outs = [tmp_path / f"run{i}.csv" for i in range(2)]
    for out in outs:
        subprocess.run([sys.executable, "-m", "dobc_ros.sim", "--config", str(CONFIG), "--duration", "2", "-o", str(out), "-q"],
                       cwd=ROOT, check=True, timeout=120)
    assert outs[0].read_bytes() == outs[1].read_bytes()
    cols, data = read_csv(outs[0])
    assert data.shape[0] == 2001 and np.all(np.isfinite(data))


def test_shipped_config_tracks_and_the_observer_sees_the_wrench_pulse(monkeypatch):
    """The example tracks after the transient, and D-hat steps by what the push predicts.

    The pulse is 2 N along +y on the payload, 1 m beyond the elbow: joint torques
    tau = J^T f = 2 [cos q1 + cos(q1 + q2), cos(q1 + q2)] N m. With the observer converged,
    D-hat = x'' - F - u_r settles where the model's G = M_nom^-1 maps it: a step of G tau
    (the true plant's M cancels through u = G^-1 u_r). Measured 5 observer time constants
    (50 ms, K = 100) after the pulse starts and ends: within 0.3 % and 10 % (the trajectory
    moves meanwhile); asserted at 25 %.
    """
    _pin()
    _mujoco()
    monkeypatch.chdir(ROOT)
    values = _values()
    res = simulate(values, "sampled", 13.0)
    assert res.divergence is None
    t, e, dhat = res.data[:, 0], res.column("e"), res.column("dhat")
    x = res.data[:, 1:5]  # x1_1, x1_2, x2_1, x2_2
    assert np.abs(e[(t >= 5.0) & (t < 12.0)]).max() < 0.01  # rad, after the transient
    from dobc_ros.core.build import build_model

    G = build_model(values).G
    for start, sign in ((12.0, 1.0), (12.5, -1.0)):
        k = int(round(start * 1000))
        q1, q2 = x[k, 0], x[k, 1]
        tau = 2.0 * np.array([np.cos(q1) + np.cos(q1 + q2), np.cos(q1 + q2)])
        expected = sign * G(x[k]) @ tau
        step = dhat[k + 50] - dhat[k]
        assert np.linalg.norm(step - expected) < 0.25 * np.linalg.norm(expected), (start, step, expected)


def test_cli_reports_a_bad_urdf_in_one_line(tmp_path, capsys, monkeypatch):
    _pin()
    monkeypatch.chdir(ROOT)
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(CONFIG.read_text().replace("package://dobc_ros/models/two_link_arm.urdf", str(tmp_path / "bad.urdf")))
    (tmp_path / "bad.urdf").write_text("<robot name='x'><link name='a'>")
    assert sim.command(str(cfg), "sampled", 1.0, str(tmp_path / "o.csv")) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line.lower()]
    assert len(err) == 1 and "does not parse" in err[0], err


def test_bench_mujoco_step_smoke():
    """bench/mujoco_step.py runs and prints its tables (no time asserted)."""
    _pin()
    _mujoco()
    out = subprocess.run([sys.executable, str(ROOT / "bench" / "mujoco_step.py"), "--duration", "0.05", "--repeats", "1"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300, check=True).stdout
    assert "| urdf + mujoco | plant |" in out and "mujoco.mj_step" in out


@pytest.mark.timeout(240)
@pytest.mark.live
def test_four_node_lockstep_with_mujoco_equals_dobc_sim(tmp_path):
    """The node suite of today (the /dobc/state layout) already steps MuJoCo per sample: lockstep = dobc-sim.

    Measured: every column equal (t to 2.2e-16, the stamp's ns rounding); asserted at 1e-9 as for the other configs.
    """
    _pin()
    _mujoco()
    pytest.importorskip("rclpy")
    from ros_helpers import fresh_domain_id

    out = tmp_path / "lockstep.csv"
    p = subprocess.run([sys.executable, "-m", "dobc_ros.launcher", "--config", str(CONFIG), "--duration", "1", "--csv", str(out), "--quiet",
                        "--domain-id", str(fresh_domain_id()), "--log-dir", str(tmp_path / "logs")],
                       cwd=tmp_path, capture_output=True, text=True, timeout=200)
    assert p.returncode == 0, p.stderr + p.stdout
    cols, data = read_csv(out)
    res = simulate(_values(), "sampled", 1.0)
    assert cols == res.columns and data.shape == res.data.shape == (1001, 18)
    assert_allclose(data, res.data, rtol=0, atol=1e-9)


def test_mujoco_timestep_from_the_mjcf_or_overridden(tmp_path):
    _mujoco()
    from dobc_ros.core.mujoco_plant import MujocoStepper

    half = tmp_path / "half.xml"
    half.write_text(NOMINAL_MJCF.format(integrator="RK4", actuators=MOTORS).replace('timestep="0.001"', 'timestep="0.0005"'))
    own = _stepper(_mujoco_plant(half), np.zeros(4))  # timestep=0: the MJCF's
    assert (own.step, own.substeps) == (0.0005, 2)
    over = _stepper(_mujoco_plant(half, timestep=0.00025), np.zeros(4))
    assert (over.step, over.substeps) == (0.00025, 4)
    odd = _mujoco_plant(half, timestep=0.0003)
    _one_line_error(lambda: MujocoStepper(odd, np.full(2, -1.0), np.ones(2), 1e-3, 1e3, np.zeros(4)), "whole number")
    # through the parameters: use_mjcf_timestep picks the file's step, otherwise integration_step
    from dobc_ros.core.robots import robot_parameters

    values = _values(mjcf_file=str(half), use_mjcf_timestep=True)
    assert robot_parameters("mujoco", values)["timestep"] == 0.0
    assert robot_parameters("mujoco", _values(mjcf_file=str(half)))["timestep"] == 0.001
