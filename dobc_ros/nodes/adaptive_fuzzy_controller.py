"""adaptive_fuzzy_controller: the Section 5 (or Section 4) adaptive fuzzy tracking controller.

Subscribes ``state`` (x), ``reference`` (y_d and its derivatives) and ``disturbance_estimate`` (Dhat).
Publishes ``virtual_control`` (u_r, eq. 48), ``command`` (v, eq. 41 or 30), ``tracking_error`` (e, e_s) and
``fuzzy_weights`` (||W||_F, W), all stamped with the state sample they answer; with ``observer_fuzzy_drive: true``
(beyond the paper, docs/BEYOND_THE_PAPER.md §2) also ``fuzzy_term``, the W^T phi of the law (W_k, the weights the
law of sample k used), every sample: the observer adds it to its drive, as ``dobc-sim --mode sampled`` does.
The law and the weight update are :class:`dobc_ros.core.controller.AdaptiveFuzzyController`, the same code
``dobc-sim --mode sampled`` runs; when to compute is the node's :mod:`dobc_ros.sync` strategy.

Lockstep: computes sample k once x_k, y_d(t_k) and Dhat_k (all stamped t_k) are in. Real time,
``realtime_trigger: sample`` (default): the same, on the arrival of the last of the three, so the command
answers the state within the hops' latency; a steady-clock watchdog at the control rate computes a sample
whose reference or estimate is more than half a period late with the newest ones. ``realtime_trigger: timer``:
a steady-clock timer uses the newest inputs. A law that does not use Dhat (``use_observer: false``, the
``computed_torque`` scheme) never waits for it. Safe behaviour: with no new state for ``stale_after_periods``
it stops commanding (the plant then applies zero input); with a stale or missing Dhat it uses Dhat = 0 and
reports it; with a stale reference it holds the newest one.

``robot_interface: joint_states`` (docs/ROBOTS.md): the state is the robot's JointState on
``joint_states_topic`` (matched by the names in ``joints``); the controller saturates v itself into
``[saturation_lower, saturation_upper]`` and sends u as a Float64MultiArray on ``command_topic``, exactly
once per state sample (a re-sent state is answered again on the suite's topics only, so the robot can match
commands to samples by order), and publishes ``applied_input`` (u) and ``state`` (the x it used) for
echo, bags and ``bag export``. With no new state for ``stale_after_periods`` it sends zero torque ONCE and
then nothing until a fresh state arrives (a robot must not be left with a held torque).
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from dobc_ros.core.build import build_controller, controller_gains
from dobc_ros.core.config import CONTROLLER, monitor_every, n_rules
from dobc_ros.core.errors import SingularGainError
from dobc_ros.core.labels import fuzzy_term_labels, reference_labels, tracking_error_labels, vector_labels, weight_labels
from dobc_ros.exit_codes import ExitCode
from dobc_ros.nodes.common import DobcNode, answer_outcome, run_nodes
from dobc_ros.robot_interface import StaleStop, saturate_command, to_command
from dobc_ros.ros.lifecycle import ManagedNode
from dobc_ros.ros.topics import LOOP_QOS, TOPIC_APPLIED, TOPIC_COMMAND, TOPIC_DISTURBANCE, TOPIC_ERROR, TOPIC_FUZZY_TERM, TOPIC_REFERENCE, TOPIC_STATE, TOPIC_VIRTUAL, TOPIC_WEIGHTS
from dobc_ros.sync import BACKLOG_PERIODS, Input, Joined, Outcome

GAIN_PARAMS = ("k", "gamma", "beta", "adaptation_gain", "delta")
#: published every sample (fuzzy_term: with observer_fuzzy_drive only); the others (monitor topics) only while they
#: have a subscriber
LOOP_OUTPUTS = (TOPIC_COMMAND, TOPIC_VIRTUAL, TOPIC_FUZZY_TERM)
#: re-sent for a re-sent state still waiting (lockstep, Outcome.RESEND_PREVIOUS): the outputs the observer joins with
#: a lag (virtual_control, fuzzy_term; applied_input, mirrored on a robot). Not the command: the plant has stepped
#: on it, and a lifecycle pause ends with a zero command of that stamp, which a re-sent one would contradict on the
#: topic (test_lifecycle_live); so a command lost to an observer driven by it (``observer_drive: plant_input``) is
#: not repaired
LAGGED_OUTPUTS = (TOPIC_VIRTUAL, TOPIC_FUZZY_TERM, TOPIC_APPLIED)
#: the monitor topics ``monitor_rate`` thins out (real time)
MONITORS = (TOPIC_ERROR, TOPIC_WEIGHTS)
#: the inputs besides the state: the reference is held when stale; D̂ is dropped when stale (D̂ = 0 is used)
INPUTS = (Input(TOPIC_REFERENCE, hold=True, age_name="reference"), Input(TOPIC_DISTURBANCE, required=False, age_name="dhat"))
#: why a stale or missing input degrades the command (/diagnostics message, WARN)
PROBLEMS = {TOPIC_DISTURBANCE: "disturbance estimate stale or missing: using Dhat = 0",
            TOPIC_REFERENCE: "reference stale: holding the newest"}


class AdaptiveFuzzyControllerNode(DobcNode, ManagedNode):
    """The controller node; see the module docstring (``managed: true``: a lifecycle node, :mod:`dobc_ros.ros.lifecycle`)."""

    def __init__(self) -> None:
        super().__init__(CONTROLLER)

    def build(self) -> None:
        """Core, publishers, subscriptions, timers: at start, or at ``configure`` when managed."""
        self.ctrl = build_controller(self.values)
        self.monitor_every = monitor_every(self.values)
        n, m = self.n, self.m
        self.labels = {TOPIC_STATE: self.state_labels, TOPIC_REFERENCE: reference_labels(n, m),
                       TOPIC_DISTURBANCE: vector_labels("dhat", m), TOPIC_VIRTUAL: vector_labels("ur", m),
                       TOPIC_COMMAND: vector_labels("v", m), TOPIC_ERROR: tracking_error_labels(m),
                       TOPIC_WEIGHTS: weight_labels(n_rules(self.values), m), TOPIC_APPLIED: vector_labels("u", m),
                       TOPIC_FUZZY_TERM: fuzzy_term_labels(m)}
        # robot interface: the robot's command goes out first (the robot waits for it), then the suite's topics
        self.robot_pub = self.create_publisher(Float64MultiArray, str(self.values["command_topic"]), self.writer_qos) if self.robot else None
        self.stale_stop = StaleStop()
        # command first: the plant waits for it; virtual_control (and fuzzy_term) next: the observer needs it at x_{k+1}
        mirrored = (TOPIC_APPLIED, TOPIC_STATE) if self.robot else ()  # no simulator publishes them on a robot
        fuzzy_term = (TOPIC_FUZZY_TERM,) if self.values["observer_fuzzy_drive"] else ()  # no topic without the option
        self.pubs = {name: self.create_publisher(JointState, name, self.writer_qos)
                     for name in (TOPIC_COMMAND, TOPIC_VIRTUAL, *fuzzy_term, TOPIC_ERROR, TOPIC_WEIGHTS, *mirrored)}
        self.subscribe_state(lambda msg: self.on_input(TOPIC_STATE, msg))
        for topic in (TOPIC_REFERENCE, TOPIC_DISTURBANCE):
            self.create_subscription(JointState, topic, lambda msg, tp=topic: self.on_input(tp, msg), LOOP_QOS, raw=True)
        self.sync = self.join_strategy(TOPIC_STATE, INPUTS, backlog_periods=BACKLOG_PERIODS)
        self.sync.use(TOPIC_DISTURBANCE, self.ctrl.observer_active)
        if not self.params.lockstep and self.params.on_sample:
            self.diag.sources.append(self.sync.diagnostics)  # type: ignore[union-attr]
        self.last_msgs: list[tuple[str, bytes]] = []
        if self.sync.uses_timer:
            self.create_timer(self.T, self.on_tick, clock=self.steady)

    def halt(self) -> None:
        """``deactivate`` (managed): one zero command, stamped with the last sample answered (none if none was)."""
        if self.sync.last is not None:
            self.pubs[TOPIC_COMMAND].publish(self.message(np.zeros(self.m), self.labels[TOPIC_COMMAND], self.sync.last))
        if self.robot_pub is not None:  # the robot interface: zero torque, once
            self.robot_pub.publish(to_command(Float64MultiArray(), np.zeros(self.m)))

    def on_input(self, topic: str, msg: bytes) -> None:
        sample = (self.receive_state(msg) if topic == TOPIC_STATE else
                  self.receive(topic, msg, self.labels[topic], (self.n + 1, self.m) if topic == TOPIC_REFERENCE else None))
        if sample is not None:
            self.act(self.sync.offer(topic, sample, self.now()))

    def on_tick(self) -> None:
        """The steady-clock timer (real time): the loop itself (``timer``) or its watchdog (``sample``)."""
        self.act(self.sync.tick(self.now()))

    def act(self, out: Joined | Outcome | None) -> None:
        if answer_outcome(self, out, LAGGED_OUTPUTS):
            return
        if isinstance(out, Joined):
            if not self.params.lockstep:
                problems = [PROBLEMS[t] for t in (TOPIC_DISTURBANCE, TOPIC_REFERENCE) if t in out.stale]
                self.status(DiagnosticStatus.WARN if problems else DiagnosticStatus.OK, "; ".join(problems) or "ok")
            ref, dhat = out.inputs[TOPIC_REFERENCE], out.inputs.get(TOPIC_DISTURBANCE)
            assert ref is not None
            self.compute(out.stamp_ns, out.trigger.values, ref.values, np.zeros(self.m) if dhat is None else dhat.values)

    def apply_parameter_changes(self) -> None:
        changes = self.params.take_changes()
        if any(name in changes for name in GAIN_PARAMS):
            self.ctrl.set_gains(controller_gains(self.values))
        if "monitor_rate" in changes:
            self.monitor_every = monitor_every(self.values)
        if "use_observer" in changes:
            self.ctrl.use_observer = bool(self.values["use_observer"])
            self.sync.use(TOPIC_DISTURBANCE, self.ctrl.observer_active)

    def compute(self, s: int, x: np.ndarray, Yd: np.ndarray, dhat: np.ndarray) -> None:
        """One control step for sample ``s``: queued parameters, law, publish, weight update."""
        self.apply_parameter_changes()
        try:
            out = self.ctrl.law(x, Yd, dhat)
        except SingularGainError as exc:
            self.status(DiagnosticStatus.ERROR, str(exc))
            self.finish(ExitCode.DIVERGED)
            return
        if not (np.all(np.isfinite(out.v)) and np.all(np.isfinite(out.ur))):
            self.status(DiagnosticStatus.ERROR, "non-finite control output: not published")
            return
        W = self.ctrl.W  # W_k: update_weights below replaces it
        values = {TOPIC_COMMAND: lambda: out.v, TOPIC_VIRTUAL: lambda: out.ur, TOPIC_FUZZY_TERM: lambda: W.T @ out.phi,
                  TOPIC_ERROR: lambda: np.concatenate((out.signals.E[0], out.signals.es)),
                  TOPIC_WEIGHTS: lambda: np.concatenate(([np.linalg.norm(W)], W.ravel()))}
        if self.robot_pub is not None:  # the robot interface: u = sat(v), eq. (40), sent once per sample
            u = saturate_command(out.v, self.values["saturation_lower"], self.values["saturation_upper"])
            self.robot_pub.publish(to_command(Float64MultiArray(), u))
            self.stale_stop.fresh()
            values.update({TOPIC_APPLIED: lambda: u, TOPIC_STATE: lambda: x})
        # real time: the monitor topics only while someone listens (volatile: a message with no subscriber reaches
        # no one), and of those in MONITORS only every monitor_every-th sample (by the sample's index, k = stamp / T
        # up to the constant t0 / T); lockstep: always (a recorder the graph shows may not be matched yet)
        skip = () if self.monitor_every == 1 or (s // self.T_ns) % self.monitor_every == 0 else MONITORS
        self.last_msgs = [(topic, self.message(values[topic](), self.labels[topic], s)) for topic, pub in self.pubs.items()
                          if self.params.lockstep or topic in LOOP_OUTPUTS or (topic not in skip and pub.get_subscription_count())]
        for topic, msg in self.last_msgs:
            self.pubs[topic].publish(msg)
        self.ctrl.update_weights(out)
        self.sync.answered(s)


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros adaptive_fuzzy_controller``."""
    return run_nodes([AdaptiveFuzzyControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
