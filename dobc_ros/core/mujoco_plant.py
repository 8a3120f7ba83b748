"""MuJoCo as the true plant (``true_plant: mujoco``, ``mjcf_file``).

The simulated robot is an MJCF model stepped by MuJoCo itself: its integrator
(``<option integrator>``), its joint damping, friction loss, limits and contacts.
The controlled joints ``joints`` (hinge or slide) give the eq. (3) state
``x = [q; q']`` (``n = 2``, ``m = len(joints)``, in ``joints`` order); each must be
driven by exactly one ``<motor>`` actuator, and the MJCF has no other actuator.
The applied input ``u = sat(v)`` (eq. 40, the configured band) is the joint
torque/force: ``ctrl_i = u_i / (gear_i gain_i)``, held over the control period
(zero-order hold), while MuJoCo takes ``T / timestep`` steps.

Disturbances and the plant gains:

- an external wrench on a named body (``wrench_body``, ``wrench`` = [force; torque]
  in the world frame [N, N m], MuJoCo's ``xfrc_applied``) with the profile
  ``constant`` (from ``wrench_start`` on), ``sinusoid`` (``wrench sin(w (t - start))``
  from ``wrench_start`` on) or ``pulse`` (``wrench`` on ``[start, start + duration)``);
- ``disturbance_gain`` multiplies the wrench and ``disturbance_frequency_scale``
  ``s`` runs its profile on ``s t`` (their meaning for every plant);
- ``uncertainty_gain`` multiplies the MJCF's joint damping and friction loss
  (1 = the file as written, 0 = none). It cannot scale the payload: MuJoCo does
  not know the controller's nominal model, so masses stay as written;
- ``model_error`` does not apply (refused, as for every plant that does not use it).

:class:`MujocoPlant` is the :class:`~dobc_ros.core.plants.Plant` face of the MJCF
(``F``, ``G`` of its rigid-body dynamics and ``dynamics`` = MuJoCo's forward
dynamics); :class:`MujocoStepper` is what the loop steps, with the interface of
:class:`~dobc_ros.core.step.PlantStepper`, so ``dobc-sim`` and a node call it once per sample.

MuJoCo (PyPI ``mujoco``, the ``robots`` extra) is imported when a model is built.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError
from .plants import Plant
from .step import PlantStepper

Array = NDArray[np.float64]

WRENCH_PROFILES = ("constant", "sinusoid", "pulse")


def import_mujoco() -> Any:
    """``mujoco``, or a ConfigError that says how to install it."""
    try:
        return importlib.import_module("mujoco")
    except ImportError:
        raise ConfigError("true_plant 'mujoco' needs MuJoCo: pip install mujoco (or the 'robots' extra: pip install 'dobc_ros[robots]')") from None


@dataclass(frozen=True)
class Wrench:
    """An external wrench on one body, a function of time.

    Attributes
    ----------
    body : str
        MJCF body name ("" = no wrench).
    vector : tuple of float, length 6
        [f_x, f_y, f_z, tau_x, tau_y, tau_z] in the world frame [N, N m]; MuJoCo applies
        ``xfrc_applied`` at the body's centre of mass.
    profile : {"constant", "sinusoid", "pulse"}
    frequency : float
        Angular frequency of the sinusoid [rad/s].
    start, duration : float
        Start time and (pulse) length [s].
    """

    body: str = ""
    vector: tuple[float, ...] = (0.0,) * 6
    profile: str = "constant"
    frequency: float = 1.0
    start: float = 0.0
    duration: float = 0.0

    def level(self, t: float) -> float:
        """Profile factor at time ``t`` [s]: the wrench is ``level(t) * vector``."""
        if t < self.start:
            return 0.0
        if self.profile == "constant":
            return 1.0
        if self.profile == "sinusoid":
            return math.sin(self.frequency * (t - self.start))
        return 1.0 if t < self.start + self.duration else 0.0


class MujocoRobot:
    """An MJCF model with its controlled joints and motors resolved, and the checks of the module docstring.

    Parameters
    ----------
    mjcf_file : str
        Path of the MJCF (.xml).
    joints : sequence of str
        Controlled joints (hinge or slide), in order. Empty: the joints of the MJCF's
        joint actuators, in actuator order.
    timestep : float
        MuJoCo step [s]; 0 keeps the MJCF's ``<option timestep>``.
    damping_gain : float
        Multiplies every DOF's damping and friction loss (``uncertainty_gain``).

    Raises
    ------
    ConfigError
        The file does not load, a joint is unknown or of another type, or the actuators do not match ``joints``.
    """

    def __init__(self, mjcf_file: str, joints: Sequence[str], timestep: float = 0.0, damping_gain: float = 1.0) -> None:
        mj = import_mujoco()
        if not mjcf_file:
            raise ConfigError("true_plant 'mujoco' needs mjcf_file (the MJCF path)")
        try:
            model = mj.MjModel.from_xml_path(str(mjcf_file))
        except Exception as exc:  # noqa: BLE001 - MuJoCo raises ValueError with the compiler's message
            raise ConfigError(f"mjcf_file {mjcf_file} does not load: {' '.join(str(exc).split())[:200]}") from None
        joints = list(joints) or [mj.mj_id2name(model, mj.mjtObj.mjOBJ_JOINT, int(model.actuator_trnid[a, 0]))
                                  for a in range(model.nu) if int(model.actuator_trntype[a]) == int(mj.mjtTrn.mjTRN_JOINT)]
        if not joints:
            raise ConfigError(f"the MJCF {mjcf_file} has no actuated joint")
        if timestep > 0.0:
            model.opt.timestep = float(timestep)
        model.dof_damping[:] *= damping_gain
        model.dof_frictionloss[:] *= damping_gain
        self.mj, self.model, self.joints = mj, model, joints
        jids = []
        for j in joints:
            jid = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, j)
            if jid < 0:
                raise ConfigError(f"joint {j!r} is not in the MJCF {mjcf_file}")
            if int(model.jnt_type[jid]) not in (int(mj.mjtJoint.mjJNT_HINGE), int(mj.mjtJoint.mjJNT_SLIDE)):
                raise ConfigError(f"joint {j!r} of the MJCF is not a hinge or slide joint")
            jids.append(jid)
        self.qpos_adr = np.array([model.jnt_qposadr[i] for i in jids])
        self.dof_adr = np.array([model.jnt_dofadr[i] for i in jids])
        self.ctrl_scale = self._motor_scales(mjcf_file, jids)

    def _motor_scales(self, mjcf_file: str, jids: list[int]) -> Array:
        """``gear * gain`` of the motor of each joint, in ``joints`` order (and ctrl index = joint order)."""
        mj, model, joints = self.mj, self.model, self.joints
        if model.nu != len(joints):
            raise ConfigError(f"the MJCF {mjcf_file} has {model.nu} actuators but joints lists {len(joints)}: "
                              "one motor per controlled joint, no other actuator")
        scale = np.empty(len(joints))
        for a in range(model.nu):
            name = mj.mj_id2name(model, mj.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
            target = int(model.actuator_trnid[a, 0])
            if int(model.actuator_trntype[a]) != int(mj.mjtTrn.mjTRN_JOINT) or target not in jids:
                raise ConfigError(f"actuator {name!r} of the MJCF does not drive one of joints {joints}")
            motor = (int(model.actuator_dyntype[a]) == int(mj.mjtDyn.mjDYN_NONE) and int(model.actuator_gaintype[a]) == int(mj.mjtGain.mjGAIN_FIXED)
                     and int(model.actuator_biastype[a]) == int(mj.mjtBias.mjBIAS_NONE))
            if not motor:
                raise ConfigError(f"actuator {name!r} of the MJCF is not a <motor> (torque/force) actuator")
            i = jids.index(target)
            if a != i:
                raise ConfigError(f"actuator {name!r} drives joint {joints[i]!r} but is actuator {a}: "
                                  "list the motors in the order of joints")
            scale[i] = model.actuator_gear[a, 0] * model.actuator_gainprm[a, 0]
        return scale

    def check_band(self, lower: Array, upper: Array) -> None:
        """Refuse a motor ``ctrlrange``/``forcerange`` that would clip inside the saturation band ``[lower, upper]`` (m,).

        MuJoCo clamps silently, so the torque applied would not be the ``u = sat(v)`` the loop reports.
        """
        model, mj = self.model, self.mj
        for a, joint in enumerate(self.joints):
            limits = []
            if model.actuator_ctrllimited[a]:
                limits.append(("ctrlrange", np.sort(model.actuator_ctrlrange[a] * self.ctrl_scale[a])))
            if model.actuator_forcelimited[a]:
                limits.append(("forcerange", np.sort(model.actuator_forcerange[a])))
            for what, (lo, hi) in limits:
                if lo > lower[a] or hi < upper[a]:
                    name = mj.mj_id2name(model, mj.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
                    raise ConfigError(f"actuator {name!r} of joint {joint!r}: its {what} gives [{lo:g}, {hi:g}], inside the "
                                      f"saturation band [{lower[a]:g}, {upper[a]:g}]; MuJoCo would clip silently "
                                      "(widen or remove it: the saturation is the simulator's)")

    def write_state(self, data: Any, x: Array) -> None:
        """Set the controlled joints of ``data`` to ``x = [q; q']``."""
        m = len(self.joints)
        data.qpos[self.qpos_adr] = x[:m]
        data.qvel[self.dof_adr] = x[m:]

    def read_state(self, data: Any) -> Array:
        """``x = [q; q']`` of the controlled joints, shape (2 m,)."""
        return np.concatenate((data.qpos[self.qpos_adr], data.qvel[self.dof_adr]))


class MujocoPlant(Plant):
    """``true_plant: mujoco``: the MJCF robot as an eq. (3) plant (module docstring).

    ``F``, ``G`` are the MJCF's rigid-body terms ``-M^-1 c``, ``M^-1`` (``qfrc_bias``,
    ``mj_fullM``; other DOFs of the MJCF at their current values in the evaluation
    data). ``dynamics`` is MuJoCo's forward dynamics (``mj_forward``: damping,
    friction loss, limits, contacts and the wrench included), which does not split
    into ``dF`` and ``d``: ``delta_F`` and ``d`` stay zero and :meth:`true_lumped`
    does not describe this plant. The loop steps it with :meth:`make_stepper`.
    """

    name = "mujoco"
    n = 2

    def __init__(self, mjcf_file: str = "", joints: Sequence[str] = (), timestep: float = 0.0,
                 wrench: Wrench | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.robot = MujocoRobot(mjcf_file, joints, timestep, self.uncertainty_gain)
        self.m = len(self.robot.joints)
        self.wrench = wrench or Wrench()
        mj, model = self.robot.mj, self.robot.model
        self.body = -1
        if self.wrench.body:
            self.body = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, self.wrench.body)
            if self.body < 0:
                raise ConfigError(f"wrench_body {self.wrench.body!r} is not a body of the MJCF {mjcf_file}")
        self._wrench = np.asarray(self.wrench.vector, dtype=float) * self.disturbance_gain
        self._eval = mj.MjData(model)

    def apply_wrench(self, data: Any, t: float) -> None:
        """Write the wrench at time ``t`` [s] (profile on ``s t``) into ``data.xfrc_applied``."""
        if self.body >= 0:
            data.xfrc_applied[self.body] = self.wrench.level(self.disturbance_frequency_scale * t) * self._wrench

    def _rigid(self, x: Array) -> tuple[Array, Array]:
        mj, robot, d = self.robot.mj, self.robot, self._eval
        robot.write_state(d, np.asarray(x, dtype=float))
        mj.mj_forward(robot.model, d)
        M = np.zeros((robot.model.nv, robot.model.nv))
        mj.mj_fullM(robot.model, d, M)
        Minv = np.linalg.inv(M)
        idx = robot.dof_adr
        return -(Minv @ d.qfrc_bias)[idx], Minv[np.ix_(idx, idx)]

    def F(self, x: Array) -> Array:
        """``-M^-1 c(q, q')`` of the MJCF's rigid body (Coriolis, centrifugal, gravity), shape (m,)."""
        return self._rigid(x)[0]

    def G(self, x: Array) -> Array:
        """``M^-1`` of the MJCF (payload included), shape (m, m)."""
        return self._rigid(x)[1]

    def dynamics(self, t: float, x: Array, u: Array) -> Array:
        """``[q'; q'']`` with ``q''`` from ``mj_forward`` at ``(t, x, u)``, shape (2 m,)."""
        mj, robot, d = self.robot.mj, self.robot, self._eval
        robot.write_state(d, np.asarray(x, dtype=float))
        d.ctrl[:] = np.asarray(u, dtype=float) / robot.ctrl_scale
        self.apply_wrench(d, t)
        mj.mj_forward(robot.model, d)
        return np.concatenate((d.qvel[robot.dof_adr], d.qacc[robot.dof_adr]))

    def make_stepper(self, values: Mapping[str, Any]) -> MujocoStepper:
        """The :class:`MujocoStepper` of this plant at ``initial_state``, from the parameters."""
        return MujocoStepper(self, np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"]),
                             1.0 / float(values["control_rate"]), float(values["divergence_bound"]),
                             np.asarray(values["initial_state"], dtype=float))


class MujocoStepper(PlantStepper):
    """MuJoCo behind the actuator: ZOH input, ``mj_step`` over one control period, divergence check.

    The interface of :class:`~dobc_ros.core.step.PlantStepper` (``apply``, ``advance``,
    ``check``, ``set_limits``, ``bound``, ``step`` = MuJoCo's timestep, ``substeps``).
    MuJoCo's full state (other DOFs, contacts, warm start) lives in :attr:`data`;
    :meth:`advance` continues from it when ``x`` is the state it returned last and
    otherwise first writes ``x`` into the controlled joints (a reset).

    Parameters
    ----------
    plant : MujocoPlant
    lower, upper : ndarray, shape (m,)
        Saturation band, eq. (40).
    period : float
        Control period ``T`` [s]; a whole number of MuJoCo timesteps.
    bound : float
        Divergence bound on ``max |x_i|``.
    x0 : ndarray, shape (2 m,)
        Initial state of the controlled joints (the others as in the MJCF's ``qpos0``).

    Raises
    ------
    ConfigError
        ``T`` is not a whole number of timesteps.
    """

    def __init__(self, plant: MujocoPlant, lower: Array, upper: Array, period: float, bound: float, x0: Array) -> None:
        h = float(plant.robot.model.opt.timestep)
        ratio = period / h
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ConfigError(f"the control period {period:g} s must be a whole number (>= 1) of the MuJoCo timestep "
                              f"{h:g} s; got {ratio:.6g}")
        super().__init__(plant, lower, upper, h, int(round(ratio)), bound)
        plant.robot.check_band(self.lower, self.upper)
        self.mujoco_plant = plant
        self.data = plant.robot.mj.MjData(plant.robot.model)
        plant.robot.write_state(self.data, np.asarray(x0, dtype=float))
        plant.robot.mj.mj_forward(plant.robot.model, self.data)
        self._last = plant.robot.read_state(self.data)

    def set_limits(self, lower: Array, upper: Array) -> None:
        """Change the saturation band (from the next sample); refused if a motor's range would clip inside it."""
        self.mujoco_plant.robot.check_band(np.asarray(lower, dtype=float), np.asarray(upper, dtype=float))
        super().set_limits(lower, upper)

    def advance(self, t: float, x: Array, u: Array) -> Array:
        """MuJoCo from ``t`` over one period with ``u`` (m,) held; returns ``x(t + T)``, shape (2 m,)."""
        plant, data = self.mujoco_plant, self.data
        robot = plant.robot
        x = np.asarray(x, dtype=float)
        if x.tobytes() != self._last.tobytes():
            robot.write_state(data, x)
        data.ctrl[:] = np.asarray(u, dtype=float) / robot.ctrl_scale
        step, model, h = robot.mj.mj_step, robot.model, self.step
        for i in range(self.substeps):
            data.time = t + i * h
            plant.apply_wrench(data, data.time)
            step(model, data)
        self._last = robot.read_state(data)
        return self._last.copy()

    def effort(self) -> Array:
        """Actuator torque/force of the last step at each controlled joint, shape (m,) (for ``JointState.effort``)."""
        robot = self.mujoco_plant.robot
        return np.array(self.data.qfrc_actuator[robot.dof_adr])
