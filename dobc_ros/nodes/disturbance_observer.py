"""disturbance_observer: the nonlinear disturbance observer, eq. (46)-(47) or (16)-(17).

Subscribes ``state`` (x) and its drive: ``virtual_control`` (u_r, eq. 46), ``command`` (v, eq. 16, with
``observer_drive: plant_input``) or the plant's ``applied_input`` (u = sat(v), eq. 16 with the input applied,
``observer_drive: applied_input``, beyond the paper; a robot's reported effort). With ``observer_fuzzy_drive: true``
(beyond the paper, no double counting) it also subscribes the controller's ``fuzzy_term`` (W^T phi of the law) and
joins it exactly as the drive (same sample, same lag), adding it to the drive ``b`` as ``dobc-sim --mode sampled``
does; a drive without its fuzzy term counts as no drive. Publishes ``disturbance_estimate`` (Dhat), stamped with
the state sample it belongs to. The update is :meth:`dobc_ros.core.observer.DisturbanceObserver.update`, the same code
``dobc-sim --mode sampled`` runs; when to update is the node's :mod:`dobc_ros.sync` strategy.

Lockstep: on state x_k, once the drive of sample k-1 has arrived (it may come before x_k), update and publish
Dhat_k. Real time, ``realtime_trigger: sample`` (default): on the arrival of x_k, with the newest fresh drive;
``timer``: a steady-clock timer uses the newest state and drive. In both, with no new state for
``stale_after_periods`` it stops publishing and reports it (the controller then falls back to Dhat = 0), and
without a fresh drive it holds the estimate. With ``robot_interface: joint_states`` the state is the robot's
JointState on ``joint_states_topic`` (matched by the names in ``joints``, docs/ROBOTS.md).
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState

from dobc_ros.core.build import build_observer, observer_gain
from dobc_ros.core.config import OBSERVER
from dobc_ros.core.labels import fuzzy_term_labels, vector_labels
from dobc_ros.nodes.common import DobcNode, run_nodes
from dobc_ros.ros.lifecycle import ManagedNode
from dobc_ros.ros.parameters import show
from dobc_ros.ros.topics import LOOP_QOS, TOPIC_APPLIED, TOPIC_COMMAND, TOPIC_DISTURBANCE, TOPIC_FUZZY_TERM, TOPIC_STATE, TOPIC_VIRTUAL
from dobc_ros.sync import Input, Joined, Outcome


class DisturbanceObserverNode(DobcNode, ManagedNode):
    """The observer node; see the module docstring (``managed: true``: a lifecycle node, :mod:`dobc_ros.ros.lifecycle`)."""

    def __init__(self) -> None:
        super().__init__(OBSERVER)

    def build(self) -> None:
        """Core, publisher, subscriptions, timers: at start, or at ``configure`` when managed."""
        self.obs = build_observer(self.values)
        self.drive_topic, prefix = {"virtual_control": (TOPIC_VIRTUAL, "ur"), "plant_input": (TOPIC_COMMAND, "v"),
                                    "applied_input": (TOPIC_APPLIED, "u")}[self.obs.drive]
        self.labels = {TOPIC_STATE: self.state_labels, self.drive_topic: vector_labels(prefix, self.m),
                       TOPIC_FUZZY_TERM: fuzzy_term_labels(self.m)}
        #: the drive's inputs: the drive, and the controller's W^T phi with observer_fuzzy_drive (joined alike)
        self.drive_inputs = (self.drive_topic, TOPIC_FUZZY_TERM) if self.obs.fuzzy_drive else (self.drive_topic,)
        self.dhat_labels = vector_labels("dhat", self.m)
        self.pub = self.create_publisher(JointState, TOPIC_DISTURBANCE, self.writer_qos)
        self.subscribe_state(lambda msg: self.on_input(TOPIC_STATE, msg))
        for topic in self.drive_inputs:
            self.create_subscription(JointState, topic, lambda msg, tp=topic: self.on_input(tp, msg), LOOP_QOS, raw=True)
        # the drive of sample k-1 moves the estimate to k; real time: never waited for, dropped when stale
        self.sync = self.join_strategy(TOPIC_STATE, [Input(t, lag=1, wait=False, required=False) for t in self.drive_inputs])
        self.prev: tuple[int, np.ndarray] | None = None  # the last processed state sample
        self.last_msg: bytes | None = None
        #: the estimate held while no drive comes (published as is: re-deriving it from zhat + K x_n each sample
        #: would let it drift by rounding)
        self.held: np.ndarray | None = None
        self.waited: int | None = None  # the last state stamp the lockstep join waited on (check_fuzzy_term)
        self.said_no_fuzzy_term = False
        if self.sync.uses_timer:
            self.create_timer(self.T, self.on_tick, clock=self.steady)

    def on_input(self, topic: str, msg: bytes) -> None:
        sample = self.receive_state(msg) if topic == TOPIC_STATE else self.receive(topic, msg, self.labels[topic])
        if sample is not None:
            out = self.sync.offer(topic, sample, self.now())
            waiting = out is None or out is Outcome.RESEND_PREVIOUS  # our D̂_{k-1} is joined by no one later: nothing to re-send
            if waiting and topic == TOPIC_STATE and self.obs.fuzzy_drive and self.params.lockstep:
                self.check_fuzzy_term(sample.stamp_ns)
            self.act(out)

    def check_fuzzy_term(self, stamp: int) -> None:
        """Lockstep, ``observer_fuzzy_drive``: the state ``stamp`` came again (the plant re-sends it when unanswered)
        and no node publishes ``fuzzy_term``: the controller runs without the option (nodes started by hand with
        different values; a parameters file that gives them different ones is refused by dobc-launch and dobc-sim).
        The loop cannot go on: said once, on /diagnostics as ERROR (and so in the log)."""
        again, self.waited = stamp == self.waited, stamp
        if again and not self.said_no_fuzzy_term and self.count_publishers(f"{self.get_namespace().rstrip('/')}/{TOPIC_FUZZY_TERM}") == 0:
            self.said_no_fuzzy_term = True
            why = (f"waiting for {TOPIC_FUZZY_TERM} (W^T phi) to answer state {stamp} ns, and no node publishes it: "
                   "observer_fuzzy_drive is true here, so the controller must run with observer_fuzzy_drive: true")
            self.status(DiagnosticStatus.ERROR, why)  # logged as an error by the status change

    def on_tick(self) -> None:
        """The steady-clock timer (real time): the loop itself (``timer``) or its watchdog (``sample``)."""
        self.act(self.sync.tick(self.now()))

    def act(self, out: Joined | Outcome | None) -> None:
        if out is Outcome.ANSWER_AGAIN and self.last_msg is not None:
            self.pub.publish(self.last_msg)  # a re-sent state: repeat our answer
        elif out is Outcome.TRIGGER_STALE:
            self.status(DiagnosticStatus.WARN, f"no state for more than {self.values['stale_after_periods']} periods: "
                                               "estimate held, not published")
        elif isinstance(out, Joined):
            got = {t: out.inputs.get(t) for t in self.drive_inputs}
            missing = [t for t, sample in got.items() if sample is None]
            values = [sample.values for sample in got.values() if sample is not None]
            if not self.params.lockstep:
                self.status(*((DiagnosticStatus.OK, "ok") if not missing or out.first else
                              (DiagnosticStatus.WARN, f"no fresh {' or '.join(missing)} input: estimate held")))
            # the drive, and W^T phi with observer_fuzzy_drive; one without the other is no drive (hold)
            drive, known = (None, None) if missing else (values[0], values[1] if len(values) > 1 else None)
            self.process(out.stamp_ns, out.trigger.values, drive, known)

    def process(self, s: int, x: np.ndarray, drive: np.ndarray | None, known: np.ndarray | None = None) -> None:
        """Advance from the previous sample with ``drive`` (plus ``known``, the controller's W^T phi, with
        ``observer_fuzzy_drive``), or hold Dhat without one; apply queued parameters, publish Dhat(s)."""
        if self.prev is None:
            # the first sample sets zhat(0) = Dhat(0) - K x_n(0) from the measured state: initial_state is the plant's
            self.obs.hold(x, np.asarray(self.values["initial_disturbance_estimate"], dtype=float))
            self.get_logger().info(f"estimate initialised at stamp {s} ns from initial_disturbance_estimate: "
                                   f"Dhat = {show(self.obs.estimate(x).tolist())}")
        elif drive is None:
            self.held = self.obs.estimate(self.prev[1]) if self.held is None else self.held
            self.obs.hold(x, self.held)
        else:
            self.held = None
            periods = 1 if self.params.lockstep else max(1, int(round((s - self.prev[0]) / self.T_ns)))
            self.obs.update(self.prev[1], x, drive, periods, known)
        if "observer_gain" in self.params.take_changes():
            self.obs.set_gain(observer_gain(self.values), x)  # Dhat stays continuous
        self.prev = (s, x)
        self.last_msg = self.message(self.held if self.held is not None else self.obs.estimate(x), self.dhat_labels, s)
        self.pub.publish(self.last_msg)
        self.sync.answered(s)


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros disturbance_observer``."""
    return run_nodes([DisturbanceObserverNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
