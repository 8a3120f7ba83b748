"""Parameter schema, parameter-file loading and validation.

One table, :data:`SCHEMA`, names every parameter of the package: its type,
default, unit, range, which node owns it and whether it is structural
(read-only while a node runs). The simulator, the ROS nodes (descriptors and
the set-parameters callback) and the docs are all built from it.

The parameter files are ROS 2 parameter YAML files: top-level keys are node
names or wildcards (``/**``, ``/**/plant_simulator``, ``plant_simulator``),
each with a ``ros__parameters`` mapping. :func:`load_params_file` reads them with
rcl's rules (:mod:`dobc_ros.core.params_file`) and resolves each node's values
for its name in ``/dobc``, so ``dobc-sim`` reads exactly what the nodes load with
``--ros-args --params-file``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import params_file
from .controller import SCHEMES, hurwitz_problem
from .errors import ConfigError
from .fuzzy import RULE_LAYOUTS
from .observer import DRIVES

PLANT = "plant_simulator"
OBSERVER = "disturbance_observer"
CONTROLLER = "adaptive_fuzzy_controller"
REFERENCE = "reference_generator"
#: the design card's four nodes (the default layout)
NODES = (PLANT, OBSERVER, CONTROLLER, REFERENCE)
#: beyond the paper: the receding-horizon controller node, in place of the adaptive fuzzy controller
#: (docs/BEYOND_THE_PAPER.md section 6.8; :mod:`dobc_ros.nodes.receding_controller`)
RECEDING = "receding_controller"
#: every node that declares schema parameters
ROLES = (*NODES, RECEDING)
ALL = ROLES

INF = float("inf")

#: parameters that are a contract between nodes: every node that declares one must get the same value, given or by
#: default (``observer_fuzzy_drive``: the observer joins the ``fuzzy_term`` the controller publishes only when true)
AGREED = ("observer_fuzzy_drive",)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter.

    ``kind`` is one of ``"double"``, ``"integer"``, ``"string"``, ``"bool"``,
    ``"double_array"``, ``"string_array"``. ``low``/``high`` bound scalars or every array element
    (inclusive unless ``strict``). ``choices`` limits strings.
    """

    name: str
    kind: str
    default: Any
    description: str
    nodes: tuple[str, ...]
    read_only: bool = False
    low: float = -INF
    high: float = INF
    strict_low: bool = False
    choices: tuple[str, ...] = ()
    unit: str = ""
    why: str = ""


def _spec(*args: Any, **kw: Any) -> ParamSpec:
    return ParamSpec(*args, **kw)


SCHEMA: dict[str, ParamSpec] = {s.name: s for s in [
    # structural, shared by every node
    _spec("plant", "string", "chen2014_eq52", "Plant model name (built-in or a dobc_ros.plants entry point).", ALL, True),
    _spec("n", "integer", 2, "Plant order n (x_n = y^(n-1)).", ALL, True, low=1, high=10),
    _spec("m", "integer", 2, "Number of outputs / inputs m.", ALL, True, low=1, high=64),
    _spec("control_rate", "double", 1000.0, "Control loop rate; every node samples at it.", ALL, True, low=0.0, high=100000.0, strict_low=True, unit="Hz"),
    _spec("time_mode", "string", "lockstep", "Node suite only. lockstep: the plant owns /clock and steps when the command for the current sample arrives (deterministic); realtime: the plant runs on a wall-clock timer at control_rate and the others follow it (realtime_trigger).", ALL, True, choices=("lockstep", "realtime")),
    _spec("realtime_trigger", "string", "sample", "Node suite, real time only. sample: the observer, reference generator and controller compute as soon as the inputs of a new state sample are in (the plant's timer is the loop's only clock; their own timers are watchdogs); timer: every node computes on its own wall-clock timer with the newest inputs (adds up to one period of input age per hop).", (OBSERVER, CONTROLLER, REFERENCE, RECEDING), True, choices=("sample", "timer")),
    _spec("stale_after_periods", "integer", 5, "Node suite, real time: an input older than this many control periods is stale and the node goes to its safe behaviour.", (PLANT, OBSERVER, CONTROLLER, RECEDING), low=1, high=100000),
    _spec("monitor_rate", "double", 0.0, "Node suite, real time only: the controller publishes the monitor topics tracking_error and fuzzy_weights at this rate, on the samples whose index k (stamp = t0 + k T) is a multiple of control_rate / monitor_rate, so every recorder gets the same samples; 0: every sample, so bags stay complete (the default). Must divide control_rate; lockstep refuses it (its bags feed msg-tools bag export, which needs every sample). command, virtual_control and (with observer_fuzzy_drive) fuzzy_term are always published every sample (the loop needs them), applied_input too (the observer's applied_input drive reads it).", (CONTROLLER,), low=0.0, unit="Hz"),
    _spec("managed", "bool", False, "Node suite: true starts the node as a ROS 2 managed (lifecycle) node, unconfigured: configure declares and validates its parameters and builds it, activate starts computing, deactivate stops (the controller publishes one zero command); false: it runs from the start, with no lifecycle interface.", (OBSERVER, CONTROLLER), True),
    # plant simulator
    _spec("initial_state", "double_array", [0.0, 0.1, -0.1, 0.1], "x(0) = [x_1; ...; x_n], length n*m.", (PLANT, RECEDING), True, unit="state units"),
    _spec("saturation_lower", "double_array", [-2.0, -1.5], "Lower ends of the actuator band, eq. (40) (= -u_i,min), length m. Unknown to the controller, which applies it itself only with robot_interface joint_states (no simulator between it and the robot); known to the receding_controller (beyond the paper: its plans respect it).", (PLANT, CONTROLLER, RECEDING), unit="input units"),
    _spec("saturation_upper", "double_array", [1.8, 1.2], "Upper ends of the actuator band, eq. (40) (= u_i,max), length m.", (PLANT, CONTROLLER, RECEDING), unit="input units"),
    _spec("integration_step", "double", 0.001, "RK4 step H; the control period must be a whole number of steps.", (PLANT,), True, low=0.0, high=1.0, strict_low=True, unit="s"),
    _spec("uncertainty_gain", "double", 1.0, "Scales the model uncertainty dF(x) in the true plant.", (PLANT,), low=0.0, high=100.0),
    _spec("disturbance_gain", "double", 1.0, "Scales the external disturbance d(x, t) in the true plant.", (PLANT,), low=0.0, high=100.0),
    _spec("disturbance_frequency_scale", "double", 1.0, "Time scale s of the external disturbance: the true plant sees d(x, s t), so every sinusoid of t in d has its frequency multiplied by s.", (PLANT,), True, low=0.0, strict_low=True, high=100.0),
    _spec("model_error", "double", 0.0, "Plant-specific relative parameter error of the true plant against the controller's model, for plants that use it (two_link_arm, two_link_arm_vertical: the true payload mass and inertia are (1 + model_error) x nominal); other plants refuse a non-zero value. See docs/PLANTS.md.", (PLANT,), True, low=-0.9, high=10.0),
    _spec("gain_determinant", "double", 1.0, "Plant-specific det G(x) level, part of the known model, so the observer and controller read it too; for plants that use it (near_singular_2dof: G = R(phi) diag(1, gain_determinant) R(phi)^T); other plants refuse a value other than 1. See docs/PLANTS.md.", (PLANT, OBSERVER, CONTROLLER, RECEDING), True, low=0.0, high=100.0),
    _spec("start_after_subscribers", "integer", 3, "Node suite: x_0 is published once this many subscribers match the state topic (the 3 nodes, +1 per recorder), and every other loop topic has the recorders too (then, in real time, after 1 s of settling).", (PLANT,), True, low=0, high=100),
    _spec("stop_time", "double", 0.0, "Node suite: the plant finishes (exit 0) after this much simulated time; 0 runs until stopped.", (PLANT,), True, low=0.0, unit="s"),
    _spec("divergence_bound", "double", 1000.0, "The run stops as diverged when any |x_i| exceeds this.", (PLANT, RECEDING), low=0.0, strict_low=True, unit="state units"),
    # observer
    _spec("observer_gain", "double_array", [200.0], "Observer gain K: length 1 (K = k I), m (diagonal) or m*m (row-major, symmetric). Theorem 1: K - I > 0.", (OBSERVER,)),
    _spec("initial_disturbance_estimate", "double_array", [0.0, 0.1], "Dhat(0), length m; zhat(0) = Dhat(0) - K x_n(0).", (OBSERVER, RECEDING), True),
    _spec("observer_drive", "string", "virtual_control", "virtual_control: eq. (46), driven by u_r (Section 5); plant_input: eq. (16), driven by G(x) v (Section 3); applied_input (beyond the paper, observer anti-windup): eq. (16) driven by G(x) u with the input the plant applied, u = sat(v) (the plant's applied_input topic). docs/BEYOND_THE_PAPER.md.", (OBSERVER,), True, choices=DRIVES),
    _spec("observer_fuzzy_drive", "bool", False, "Beyond the paper (no double counting): add the controller's W^T phi to the observer's drive, so Dhat estimates D - W^T phi and the steady error e = W^T phi / (k0 gamma) of eqs. (46)-(48) vanishes. Node suite: the controller publishes W^T phi of each sample on the fuzzy_term topic and the observer joins it like its drive; both nodes must get the same value (a parameters file that gives them different ones, or gives it to one only, is refused). docs/BEYOND_THE_PAPER.md.", (OBSERVER, CONTROLLER), True),
    # controller
    _spec("scheme", "string", "section5", "section5: eqs. (41), (48), (51); section4: eqs. (30), (31), (34), needs invertible G; computed_torque: baseline v = G^T (G G^T + delta I)^-1 (-F + tau), no observer, no fuzzy system, same k, gamma, delta and saturation; pd (n = 2): baseline v = M0 (Kp e + Kd e') with Kp = k_0 gamma, Kd = k_0 + gamma and M0 = G(x_0)^-1 (eq. (41) inverse) of the model at the first state, nothing else.", (CONTROLLER,), True, choices=SCHEMES),
    _spec("k", "double_array", [200.0], "[k_0, ..., k_{n-2}] of e_s, eq. (28), length n-1; the polynomial must be Hurwitz.", (CONTROLLER,)),
    _spec("gamma", "double", 50.0, "gamma of tau, eq. (31). Theorem 2: gamma > 0.5.", (CONTROLLER,), low=0.5, strict_low=True, high=1e6, why="Theorem 2, eq. (39)"),
    _spec("beta", "double", 0.002, "beta (sigma-modification) of the adaptive law, eq. (34)/(51), > 0.", (CONTROLLER,), low=0.0, strict_low=True, high=1e6, why="eq. (34)/(51)"),
    _spec("adaptation_gain", "double_array", [0.01], "Lambda of eq. (34)/(51): length 1 (Lambda = l I), r (diagonal) or r*r (symmetric); positive definite.", (CONTROLLER,)),
    _spec("delta", "double", 0.05, "delta of the regularised inverse, eq. (41), > 0.", (CONTROLLER,), low=0.0, strict_low=True, high=1e6, why="eq. (41)"),
    _spec("fuzzy_centres", "double_array", [-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5], "Centres of the Gaussian sets (shared by every input), Section 6.", (CONTROLLER,), True),
    _spec("fuzzy_widths", "double_array", [2.0], "Standard deviations sigma of the sets, length 1 or as centres; the paper's /4 is sigma^2 = 4.", (CONTROLLER,), True, low=0.0, strict_low=True),
    _spec("fuzzy_rules", "string", "diagonal", "diagonal: rule j = set j on every input (r = #centres); grid: every combination (r = #centres^(n*m)).", (CONTROLLER,), True, choices=RULE_LAYOUTS),
    _spec("initial_weights", "double_array", [0.2], "W(0): length 1 (every entry) or r*m (row-major r x m).", (CONTROLLER,), True),
    _spec("use_observer", "bool", True, "Ablation: false forces Dhat = 0 in the control law.", (CONTROLLER,)),
    _spec("use_fuzzy", "bool", True, "Ablation: false forces W = 0 and stops adaptation.", (CONTROLLER,), True),
    _spec("weight_bound", "double", 0.0, "Beyond the paper (weight projection): W is kept in the ball (Frobenius norm of W) <= weight_bound (projected after each sampled update; projected rate in continuous mode), so it cannot drift under saturation; 0: off, eq. (51) as printed. docs/BEYOND_THE_PAPER.md.", (CONTROLLER,), True, low=0.0),
    # receding-horizon controller (beyond the paper, docs/BEYOND_THE_PAPER.md section 6.8)
    _spec("receding_interval", "double", 0.05, "Receding controller: hold interval h of the planned input (the plan is piecewise constant on it); a whole number of control periods.", (RECEDING,), True, low=0.0, strict_low=True, high=10.0, unit="s"),
    _spec("receding_horizon", "integer", 20, "Receding controller: intervals N per plan (horizon H = N h).", (RECEDING,), True, low=1, high=1000),
    _spec("receding_replan", "integer", 1, "Receding controller: intervals applied before the next plan (replanning period = receding_replan h).", (RECEDING,), True, low=1, high=1000),
    _spec("receding_substeps", "integer", 4, "Receding controller: RK4 substeps per interval in the planner's model.", (RECEDING,), True, low=1, high=100),
    _spec("receding_model", "string", "nominal", "Receding controller: the planning model. nominal: the known F + G u with the observer's Dhat held over the horizon; learned: plus a quadratic-monomial model of the lumped disturbance fitted on line by recursive least squares to (x, Dhat).", (RECEDING,), True, choices=("nominal", "learned")),
    _spec("receding_compute_delay", "double", 0.01, "Receding controller: a plan made from the state at t_k acts from t_k + this (the previous input applied meanwhile), in lockstep as in real time; in real time a plan must be computed within it (its time is on /diagnostics). A whole number of control periods, < receding_interval.", (RECEDING,), True, low=0.0, unit="s"),
    _spec("receding_compensate_delay", "bool", True, "Receding controller: with a compute delay, plan from the state predicted for t_k + delay (the planning model integrated over the delay with the input applied meanwhile).", (RECEDING,), True),
    _spec("receding_damping", "double", 1e-9, "Receding controller: rho of the Levenberg-Marquardt term rho ||dU||^2 added to the Gauss-Newton Hessian of the real-time iteration (1e-9: only keeps it positive definite at a singular G; docs/BEYOND_THE_PAPER.md section 6.6 reports 1e-6).", (RECEDING,), low=0.0, high=1.0),
    _spec("receding_iterations", "integer", 1, "Receding controller: Gauss-Newton steps per plan of the real-time iteration (the first plan is IPOPT's, to convergence).", (RECEDING,), low=1, high=20),
    _spec("receding_learn_memory", "double", 10.0, "Receding controller, model learned: memory of the least-squares fit (forgetting 1 - receding_learn_every T / memory).", (RECEDING,), True, low=0.0, strict_low=True, unit="s"),
    _spec("receding_learn_every", "integer", 10, "Receding controller, model learned: control periods between two observations of the fit.", (RECEDING,), True, low=1, high=100000),
    # reference
    _spec("reference_type", "string", "sines", "sines: offsets + sum of sinusoids; smooth_step: C^n polynomial steps.", (REFERENCE, RECEDING), True, choices=("sines", "smooth_step")),
    _spec("reference_amplitudes", "double_array", [0.8, -0.5, 0.5, 0.5], "Sines: amplitudes, m*q row-major (output j, term q). Default is Section 6's y_d.", (REFERENCE, RECEDING)),
    _spec("reference_frequencies", "double_array", [1.0, 0.5, 1.0, 0.5], "Sines: angular frequencies, m*q.", (REFERENCE, RECEDING), unit="rad/s"),
    _spec("reference_phases", "double_array", [0.0, 0.0, 0.0, 0.0], "Sines: phases, m*q.", (REFERENCE, RECEDING), unit="rad"),
    _spec("reference_offsets", "double_array", [0.0, 0.0], "Sines: constant offsets, length m.", (REFERENCE, RECEDING)),
    _spec("step_start", "double_array", [0.0, 0.0], "Smooth step: levels before, length m.", (REFERENCE, RECEDING)),
    _spec("step_end", "double_array", [0.5, -0.5], "Smooth step: levels after, length m.", (REFERENCE, RECEDING)),
    _spec("step_time", "double", 1.0, "Smooth step: start time.", (REFERENCE, RECEDING), low=0.0, unit="s"),
    _spec("step_rise", "double", 2.0, "Smooth step: rise time.", (REFERENCE, RECEDING), low=0.0, strict_low=True, unit="s"),
    # robots (dobc_ros.core.robots, docs/ROBOTS.md)
    _spec("true_plant", "string", "", "The plant the simulator steps; empty: plant itself. Any plant name, or mujoco (MuJoCo stepping mjcf_file), while plant stays the controller's model (e.g. urdf).", (PLANT,), True),
    _spec("urdf_file", "string", "", "plant urdf: path of the URDF of the nominal model (or give robot_description).", (PLANT, OBSERVER, CONTROLLER, RECEDING), True),
    _spec("robot_description", "string", "", "plant urdf: the URDF XML itself (as robot_state_publisher takes it), instead of urdf_file.", (PLANT, OBSERVER, CONTROLLER, RECEDING), True),
    _spec("joints", "string_array", [], "Robot plants (urdf, mujoco) and robot_interface joint_states: the controlled joints in order, m of them; x = [q; q'] in this order. Empty: every movable joint of the URDF (depth-first order), the actuated joints of the MJCF (actuator order); robot_interface joint_states needs them written out. An empty list in a parameters file (which rcl cannot type) is the default.", ALL, True),
    _spec("robot_interface", "string", "dobc", "Node suite. dobc: the suite's own topics (state, command, ... in the namespace). joint_states: a robot's, ros2_control conventions: the state is sensor_msgs/JointState on joint_states_topic (joints matched by name, position -> x1, velocity -> x2), the controller sends the saturated torque as std_msgs/Float64MultiArray on command_topic, and the plant simulator plays the robot (docs/ROBOTS.md).", ALL, True, choices=("dobc", "joint_states")),
    _spec("joint_states_topic", "string", "/joint_states", "robot_interface joint_states: the robot's JointState topic (joint_state_broadcaster's).", ALL, True),
    _spec("command_topic", "string", "/effort_controller/commands", "robot_interface joint_states: the robot's effort command topic (Float64MultiArray, one torque per joint in joints order; forward_command_controller's).", (PLANT, CONTROLLER, RECEDING), True),
    _spec("gravity", "double_array", [0.0, 0.0, -9.81], "plant urdf: gravity in the URDF's root frame, 3 entries.", (PLANT, OBSERVER, CONTROLLER, RECEDING), True, unit="m/s^2"),
    _spec("mjcf_file", "string", "", "true_plant mujoco: path of the MJCF; one <motor> per joint of joints, in that order, and no other actuator.", (PLANT,), True),
    _spec("use_mjcf_timestep", "bool", False, "true_plant mujoco: true steps MuJoCo with the MJCF's <option timestep>; false overrides it with integration_step.", (PLANT,), True),
    _spec("wrench_body", "string", "", "true_plant mujoco: body the external wrench acts on (MuJoCo xfrc_applied, at its centre of mass); empty: none.", (PLANT,), True),
    _spec("wrench", "double_array", [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "true_plant mujoco: [f_x, f_y, f_z, tau_x, tau_y, tau_z] in the world frame, times disturbance_gain.", (PLANT,), True, unit="N, N m"),
    _spec("wrench_profile", "string", "constant", "true_plant mujoco: constant (from wrench_start on), sinusoid (wrench sin(wrench_frequency (t - wrench_start)) from wrench_start on) or pulse (on [wrench_start, wrench_start + wrench_duration)).", (PLANT,), True, choices=("constant", "sinusoid", "pulse")),
    _spec("wrench_frequency", "double", 1.0, "true_plant mujoco: angular frequency of the sinusoid profile.", (PLANT,), True, low=0.0, unit="rad/s"),
    _spec("wrench_start", "double", 0.0, "true_plant mujoco: time the wrench starts.", (PLANT,), True, low=0.0, unit="s"),
    _spec("wrench_duration", "double", 0.0, "true_plant mujoco: length of the pulse profile.", (PLANT,), True, low=0.0, unit="s"),
]}


def specs_for(node: str) -> list[ParamSpec]:
    """The parameters node ``node`` declares, in schema order."""
    return [s for s in SCHEMA.values() if node in s.nodes]


def defaults() -> dict[str, Any]:
    """Every parameter at its default."""
    return {name: (list(s.default) if isinstance(s.default, list) else s.default) for name, s in SCHEMA.items()}


# --------------------------------------------------------------------------- files

#: parameters every rclpy node has; a parameters file may carry them (a `param dump` always does)
RCL_PARAMETERS = ("use_sim_time", "start_type_description_service", "start_parameter_event_publisher")


#: the namespace ``dobc-launch`` and the launch file start the nodes in; ``dobc-sim`` resolves a file for it
DEFAULT_NAMESPACE = "/dobc"


def _rcl_own(name: str) -> bool:
    """rclpy's own parameters (every ``param dump`` has them): the nodes handle them, ``dobc-sim`` ignores them."""
    return name in RCL_PARAMETERS or name.startswith("qos_overrides.")


def load_params_file(path: str | Path | Sequence[str | Path], namespace: str = DEFAULT_NAMESPACE) -> dict[str, Any]:
    """The parameter set the nodes (:data:`ROLES`: the four, and the receding controller) receive from a ROS 2
    parameters file, as one mapping.

    The file is read with rcl's rules (:mod:`dobc_ros.core.params_file`: its
    typing, so ``delta: 5e-4`` is a double, and its node-name matching). Each
    node's parameters are resolved for its fully qualified name
    ``<namespace>/<node>`` (``/dobc/plant_simulator`` ...), as rclpy resolves
    them when the node starts with ``--params-file``, and only the parameters
    that node declares (:data:`SCHEMA`) are kept. The results are then
    combined into one mapping:

    * a parameter declared by several nodes (``n``, ``plant``,
      ``gain_determinant`` ...) must get the same value in each node that is
      given one, otherwise the nodes would disagree and the file is refused;
      one of :data:`AGREED` must be the same in every node that declares it,
      a node not given one counting with its default;
    * a name that is not a parameter of the package is refused, and so is a
      parameter given only to nodes that do not declare it (``gamma`` in the
      plant's section) or a section that applies to none of the nodes
      (``adaptive_fuzzy_controller:`` is the root namespace's node, not
      ``/dobc/adaptive_fuzzy_controller``: write ``/**/adaptive_fuzzy_controller``);
    * rclpy's own parameters (``use_sim_time``, ``qos_overrides.*`` ...) are skipped.

    Parameters
    ----------
    path : str or Path, or a sequence of them
        The file(s), merged in order as repeated ``--params-file`` arguments are.
    namespace : str
        The nodes' namespace (default ``/dobc``).

    Returns
    -------
    dict
        Parameter name -> value as written (an integer literal for a double
        stays an int here; :func:`validate` converts it).

    Raises
    ------
    ConfigError
        File unreadable, refused by rcl's rules, unknown or conflicting names.
    """
    sections = params_file.read(path)
    where = path if isinstance(path, (str, Path)) else ", ".join(map(str, path))
    ns = namespace.rstrip("/")
    fqn = {node: f"{ns}/{node}" for node in ROLES}
    unused = [s.key for s in sections.values() if not any(params_file.matches(s.key, f) for f in fqn.values())]
    if unused:
        raise ConfigError(f"config {where}: section {unused[0]!r} applies to none of {', '.join(fqn.values())} "
                          f"(a name without a namespace is the root namespace's node: write '/**/<node>')")
    merged: dict[str, Any] = {}
    given_by: dict[str, str] = {}
    undeclared: dict[str, str] = {}
    resolved = {node: params_file.resolve(sections, name) for node, name in fqn.items()}
    for node, name in fqn.items():
        for pname, value in resolved[node].items():
            if _rcl_own(pname):
                continue
            if pname not in SCHEMA:
                raise ConfigError(f"config {where}: unknown parameter {pname!r} (given to {name})")
            if value is None and SCHEMA[pname].kind == "string_array":
                value = []  # rcl cannot type `[]` (NOT_SET): the node keeps its default, the empty list
            if node not in SCHEMA[pname].nodes:
                undeclared.setdefault(pname, name)
                continue
            if pname in merged and merged[pname] != value:
                raise ConfigError(f"config {where}: parameter {pname!r} is {merged[pname]!r} for {given_by[pname]} "
                                  f"but {value!r} for {name}")
            merged[pname] = value
            given_by.setdefault(pname, name)
    for pname in (p for p in AGREED if p in merged):  # not given to any node: every one has the default
        spec = SCHEMA[pname]
        odd = next((node for node in spec.nodes if resolved[node].get(pname, spec.default) != merged[pname]), None)
        if odd is not None:  # given to some of them only (two given values that differ are refused above)
            raise ConfigError(f"config {where}: parameter {pname!r} is {merged[pname]!r} for {given_by[pname]} but "
                              f"{spec.default!r} (its default: not given to it) for {fqn[odd]}; every node that declares "
                              f"it ({', '.join(fqn[n] for n in spec.nodes)}) must get the same value")
    for pname, name in undeclared.items():
        if pname not in merged:
            owners = ", ".join(SCHEMA[pname].nodes)
            raise ConfigError(f"config {where}: parameter {pname!r} is given only to {name}, which does not declare it "
                              f"(it is a parameter of {owners})")
    return merged


def dump_params(values: Mapping[str, Any]) -> str:
    """Write ``values`` as a ROS 2 parameters file with one section per node (``/**/<node>``) plus ``/**`` for shared ones."""
    doc: dict[str, Any] = {}
    shared = {k: v for k, v in values.items() if SCHEMA[k].nodes == ALL}
    if shared:
        doc["/**"] = {"ros__parameters": shared}
    for node in ROLES:
        own = {k: v for k, v in values.items() if node in SCHEMA[k].nodes and SCHEMA[k].nodes != ALL}
        if own:
            doc[f"/**/{node}"] = {"ros__parameters": own}
    return yaml.dump(doc, Dumper=_NoAliasDumper, sort_keys=False, default_flow_style=None)


class _NoAliasDumper(yaml.SafeDumper):
    """PyYAML's safe dumper without ``&id001``/``*id001`` aliases for repeated values: rcl refuses aliases."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


# --------------------------------------------------------------------------- validation

def coerce(spec: ParamSpec, value: Any) -> Any:
    """Convert ``value`` to ``spec.kind`` (an integer literal is a valid double), or raise ConfigError."""
    name = spec.name
    kind = spec.kind
    if kind == "double":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name} must be a number, got {value!r}")
        return float(value)
    if kind == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name} must be an integer, got {value!r}")
        return int(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{name} must be true or false, got {value!r}")
        return value
    if kind == "string":
        if not isinstance(value, str):
            raise ConfigError(f"{name} must be a string, got {value!r}")
        return value
    if kind == "string_array":
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{name} must be a list of strings, got {value!r}")
        return list(value)
    # double_array
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple, np.ndarray)) or any(isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) for v in value):
        raise ConfigError(f"{name} must be a list of numbers, got {value!r}")
    return [float(v) for v in value]


def check_scalar(spec: ParamSpec, value: Any) -> None:
    """Range, finiteness and choice checks of one coerced value; raises ConfigError."""
    name = spec.name
    if spec.kind == "string":
        if spec.choices and value not in spec.choices:
            raise ConfigError(f"{name} must be one of {', '.join(spec.choices)}; got {value!r}")
        return
    if spec.kind in ("bool", "string_array"):
        return
    vals = np.atleast_1d(np.asarray(value, dtype=float))
    if vals.size and not np.all(np.isfinite(vals)) and not name.startswith("saturation_"):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    if np.isnan(vals).any():
        raise ConfigError(f"{name} must not be NaN")
    lo_ok = vals > spec.low if spec.strict_low else vals >= spec.low
    if not np.all(lo_ok):
        op = ">" if spec.strict_low else ">="
        why = f" ({spec.why})" if spec.why else ""
        raise ConfigError(f"{name} must be {op} {spec.low:g}{why}, got {value!r}")
    if not np.all(vals <= spec.high):
        raise ConfigError(f"{name} must be <= {spec.high:g}, got {value!r}")


def square_matrix(name: str, values: list[float], size: int) -> np.ndarray:
    """Expand a length-1 / length-size / length-size^2 list to a symmetric (size, size) matrix."""
    a = np.asarray(values, dtype=float)
    if a.size == 1:
        return a[0] * np.eye(size)
    if a.size == size:
        return np.diag(a)
    if a.size == size * size:
        M = a.reshape(size, size)
        if not np.allclose(M, M.T, rtol=0, atol=1e-12 * max(1.0, float(np.abs(M).max()))):
            raise ConfigError(f"{name} must be symmetric")
        return M
    raise ConfigError(f"{name} must have length 1, {size} or {size * size}, got {a.size}")


def n_rules(values: Mapping[str, Any]) -> int:
    """Number of fuzzy rules r implied by the parameters."""
    s = len(values["fuzzy_centres"])
    return s if values["fuzzy_rules"] == "diagonal" else s ** (int(values["n"]) * int(values["m"]))


def _require_len(values: Mapping[str, Any], name: str, length: int, what: str) -> None:
    got = len(values[name])
    if got != length:
        raise ConfigError(f"{name} must have length {what} = {length}, got {got}")


#: parameters the number of fuzzy rules depends on, and those the reference's sizes depend on
_RULE_INPUTS = ("fuzzy_centres", "fuzzy_rules", "n", "m")
_REFERENCE_INPUTS = ("reference_type", "reference_amplitudes", "reference_frequencies", "reference_phases", "reference_offsets",
                     "step_start", "step_end", "m")


def _whole(ratio: float) -> int | None:
    """``ratio`` as an integer if it is a whole number (to 1e-9 relative), else None: the rates, periods and steps
    that must divide one another."""
    return int(round(ratio)) if abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio) else None


def receding_problem(values: Mapping[str, Any]) -> None:
    """The receding controller's conditions (:class:`dobc_ros.analysis.receding.RecedingSettings`, whose step is
    the control period): the interval a whole number >= 1 of control periods, the compute delay a whole number of
    them below the interval, ``receding_replan <= receding_horizon``, and the fit's memory longer than its
    sampling. Raises ConfigError with the reason."""
    T = 1.0 / float(values["control_rate"])
    h, d = float(values["receding_interval"]), float(values["receding_compute_delay"])
    per = _whole(h / T)
    if per is None or per < 1:
        raise ConfigError(f"receding_interval {h:g} s must be a whole number (>= 1) of control periods ({T:g} s)")
    if _whole(d / T) is None or not d < h:
        raise ConfigError(f"receding_compute_delay {d:g} s must be a whole number of control periods ({T:g} s) "
                          f"below receding_interval {h:g} s")
    if int(values["receding_replan"]) > int(values["receding_horizon"]):
        raise ConfigError(f"receding_replan {values['receding_replan']} must be <= receding_horizon "
                          f"{values['receding_horizon']} (a plan cannot be applied beyond its horizon)")
    if not float(values["receding_learn_memory"]) > int(values["receding_learn_every"]) * T:
        raise ConfigError(f"receding_learn_memory must exceed receding_learn_every control periods "
                          f"({int(values['receding_learn_every']) * T:g} s)")


def monitor_every(values: Mapping[str, Any]) -> int:
    """Every how many samples the monitor topics are published: ``control_rate / monitor_rate`` (1 for 0).

    Raises ConfigError unless that is a whole number >= 1, and for ``monitor_rate > 0`` in lockstep.
    """
    rate = float(values["monitor_rate"])
    if rate == 0.0:
        return 1
    if values.get("time_mode", "realtime") == "lockstep":
        raise ConfigError("monitor_rate > 0 is refused in lockstep: its bags feed msg-tools bag export, which needs "
                          "every sample; use it with time_mode: realtime")
    ratio = float(values["control_rate"]) / rate
    every = _whole(ratio)
    if every is None or every < 1:
        raise ConfigError(f"monitor_rate must divide control_rate (control_rate / monitor_rate a whole number >= 1); "
                          f"got {ratio:.6g}")
    return every


def cross_check(values: Mapping[str, Any], names: Iterable[str], changed: Iterable[str] | None = None) -> list[str]:
    """Check the conditions linking parameters, for those of ``names`` present.

    Returns the list of warnings (conditions of the proofs that are advisable but
    not required). Raises ConfigError on the first violated hard condition:
    sizes against n and m, ``K = K^T``, ``K - I > 0`` (Theorem 1),
    Hurwitz ``k`` (eq. 28), ``Lambda = Lambda^T > 0``, saturation band order,
    and that the control period is a whole number of RK4 steps.

    With ``changed`` (a live parameter set: the names it changes), only the
    conditions that involve one of those names are checked; the others held
    when the current values were accepted and cannot have changed.
    """
    names = set(names)
    touched = None if changed is None else set(changed)

    def due(*inputs: str) -> bool:
        return touched is None or not touched.isdisjoint(inputs)

    n, m = int(values["n"]), int(values["m"])
    warnings: list[str] = []
    if "initial_state" in names and due("initial_state", "n", "m"):
        _require_len(values, "initial_state", n * m, "n*m")
    # the band is checked where it is used: the plant (and dobc-sim), or a controller on the robot interface; a
    # controller on the dobc interface never reads it, so a params file may give it to the plant alone
    band_used = "initial_state" in names or values.get("robot_interface") == "joint_states"
    for nm in ("saturation_lower", "saturation_upper", "initial_disturbance_estimate"):
        if nm in names and due(nm, "m") and (band_used or not nm.startswith("saturation")):
            _require_len(values, nm, m, "m")
    if {"saturation_lower", "saturation_upper"} <= names and band_used and due("saturation_lower", "saturation_upper"):
        lo, hi = np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"])
        if np.any(lo > hi):
            raise ConfigError(f"saturation_lower must be <= saturation_upper for every input, got {list(lo)} and {list(hi)}")
    if "integration_step" in names and due("integration_step", "control_rate"):
        ratio = 1.0 / (float(values["control_rate"]) * float(values["integration_step"]))
        steps = _whole(ratio)
        if steps is None or steps < 1:
            raise ConfigError(f"the control period 1/control_rate must be a whole number (>= 1) of integration_step; got {ratio:.6g} steps")
    if "monitor_rate" in names and due("monitor_rate", "control_rate", "time_mode") and float(values["monitor_rate"]) > 0:
        monitor_every(values)
    if "observer_gain" in names and due("observer_gain", "m"):
        K = square_matrix("observer_gain", values["observer_gain"], m)
        lam = float(np.linalg.eigvalsh(K).min())
        if lam <= 1.0:
            raise ConfigError(f"observer_gain violates K - I > 0 (Theorem 1): smallest eigenvalue of K is {lam:.6g} <= 1")
        if lam <= 1.5:
            warnings.append(f"observer_gain: K - 1.5 I is not positive definite (smallest eigenvalue {lam:.6g}); the proof of Theorem 2, eq. (38), uses it")
    if "k" in names and due("k", "n"):
        _require_len(values, "k", n - 1, "n-1")
        why = hurwitz_problem(np.asarray(values["k"]))
        if why:
            raise ConfigError(f"k violates the Hurwitz condition of eq. (28): {why}")
    if "adaptation_gain" in names and due("adaptation_gain", *_RULE_INPUTS):
        r = n_rules(values)
        L = square_matrix("adaptation_gain", values["adaptation_gain"], r)
        lam = float(np.linalg.eigvalsh(L).min()) if r <= 512 else float(np.min(np.diag(L)))
        if lam <= 0.0:
            raise ConfigError(f"adaptation_gain violates Lambda > 0 (eq. 34/51): smallest eigenvalue {lam:.6g} <= 0")
    if "fuzzy_widths" in names and due("fuzzy_widths", "fuzzy_centres"):
        w = len(values["fuzzy_widths"])
        if w not in (1, len(values["fuzzy_centres"])):
            raise ConfigError(f"fuzzy_widths must have length 1 or len(fuzzy_centres) = {len(values['fuzzy_centres'])}, got {w}")
    if "fuzzy_rules" in names and due(*_RULE_INPUTS) and n_rules(values) > 100000:
        raise ConfigError(f"fuzzy_rules=grid gives {n_rules(values)} rules; more than 100000 is refused")
    if "initial_weights" in names and due("initial_weights", *_RULE_INPUTS):
        r = n_rules(values)
        if len(values["initial_weights"]) not in (1, r * m):
            raise ConfigError(f"initial_weights must have length 1 or r*m = {r * m}, got {len(values['initial_weights'])}")
    if "reference_amplitudes" in names and values["reference_type"] == "sines" and due(*_REFERENCE_INPUTS):
        q = len(values["reference_amplitudes"])
        if q % m:
            raise ConfigError(f"reference_amplitudes must have length m*q (a multiple of m={m}), got {q}")
        for nm in ("reference_frequencies", "reference_phases"):
            if len(values[nm]) != q:
                raise ConfigError(f"{nm} must have the length of reference_amplitudes ({q}), got {len(values[nm])}")
        _require_len(values, "reference_offsets", m, "m")
    if "step_start" in names and values["reference_type"] == "smooth_step" and due(*_REFERENCE_INPUTS):
        _require_len(values, "step_start", m, "m")
        _require_len(values, "step_end", m, "m")
    if "receding_interval" in names and due("receding_interval", "receding_compute_delay", "receding_replan",
                                            "receding_horizon", "receding_learn_memory", "receding_learn_every",
                                            "control_rate"):
        receding_problem(values)
    from .robots import robot_cross_check  # the robot parameters' conditions (late import: robots imports the plants)

    return warnings + robot_cross_check(values, names)


def validate(values: Mapping[str, Any], names: Iterable[str] | None = None) -> tuple[dict[str, Any], list[str]]:
    """Coerce and check parameters.

    Parameters
    ----------
    values : mapping
        Parameter values; missing names take their defaults.
    names : iterable of str, optional
        Restrict the checks to these (a node's own parameters). Default: all.

    Returns
    -------
    (dict, list of str)
        The complete coerced parameter set and the warnings.

    Raises
    ------
    ConfigError
        Unknown name, wrong type, out of range, or a violated condition.
    """
    full = defaults()
    for name, value in values.items():
        if name not in SCHEMA:
            raise ConfigError(f"unknown parameter {name!r}")
        full[name] = coerce(SCHEMA[name], value)
    check = list(SCHEMA) if names is None else list(names)
    for name in check:
        check_scalar(SCHEMA[name], full[name])
    return full, cross_check(full, check)


def schema_markdown() -> str:
    """The parameter reference (docs/PARAMETERS.md), generated from :data:`SCHEMA`."""
    lines = ["# Parameters", "", "Generated from `dobc_ros.core.config.SCHEMA` by `python -m dobc_ros.core.config --update docs/PARAMETERS.md`"
             " (which keeps the hand-written part at the end); a test keeps it in sync.",
             "Every parameter is a ROS parameter of the node(s) listed; *read-only* ones are structural and fixed while a node runs.", "",
             "| name | type | default | node(s) | read-only | range / choices | description |", "|---|---|---|---|---|---|---|"]
    for s in SCHEMA.values():
        if s.choices:
            rng = ", ".join(s.choices)
        elif np.isfinite(s.low) or np.isfinite(s.high):
            lo = f"{'>' if s.strict_low else '>='} {s.low:g}" if np.isfinite(s.low) else ""
            hi = f"<= {s.high:g}" if np.isfinite(s.high) else ""
            rng = " and ".join(x for x in (lo, hi) if x)
        else:
            rng = ""
        nodes = "all" if s.nodes == ALL else ", ".join(s.nodes)
        unit = f" [{s.unit}]" if s.unit else ""
        lines.append(f"| `{s.name}` | {s.kind} | `{s.default}` | {nodes} | {'yes' if s.read_only else ''} | {rng} | {s.description}{unit} |")
    return "\n".join(lines) + "\n"


#: docs/PARAMETERS.md: the generated table comes before this line, the hand-written (measured) part after it
HANDWRITTEN_MARK = "<!-- Generated above from SCHEMA; written by hand below (kept by --update). -->"


def update_reference(path: str | Path) -> None:
    """Rewrite the generated part of ``path`` (docs/PARAMETERS.md) from :data:`SCHEMA`, keeping what follows
    :data:`HANDWRITTEN_MARK`."""
    p = Path(path)
    text = p.read_text() if p.exists() else ""
    rest = text[text.index(HANDWRITTEN_MARK):] if HANDWRITTEN_MARK in text else HANDWRITTEN_MARK + "\n"
    p.write_text(schema_markdown() + "\n" + rest)


if __name__ == "__main__":
    import sys

    if sys.argv[1:2] == ["--update"] and len(sys.argv) == 3:
        update_reference(sys.argv[2])
    else:
        print(schema_markdown(), end="")
