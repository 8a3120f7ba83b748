"""adaptive_fuzzy_controller: the Section 5 (or Section 4) adaptive fuzzy tracking controller.

Subscribes ``state`` (x), ``reference`` (y_d and its derivatives) and
``disturbance_estimate`` (Dhat). Publishes ``virtual_control`` (u_r, eq. 48),
``command`` (v, eq. 41 or 30), ``tracking_error`` (e, e_s) and
``fuzzy_weights`` (||W||_F, W), all stamped with the state sample they answer.
The law and the weight update are
:class:`dobc_ros.core.controller.AdaptiveFuzzyController`, the same code
``dobc-sim --mode sampled`` runs.

Lockstep: computes sample k once x_k, y_d(t_k) and Dhat_k (all stamped t_k)
are in. Real time, ``realtime_trigger: sample`` (default): the same, on the
arrival of the last of the three, so the command answers the state within the
hops' latency; a steady-clock watchdog at the control rate computes a sample
whose reference or estimate is more than half a period late with the newest
ones. ``realtime_trigger: timer``: a steady-clock timer uses the newest inputs.
Safe behaviour: with no new state for ``stale_after_periods`` it stops
commanding (the plant then applies zero input); with a stale or missing Dhat it
uses Dhat = 0 and reports it; with a stale reference it holds the newest one.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState

from dobc_ros.core.build import build_controller, controller_gains
from dobc_ros.core.config import CONTROLLER, n_rules
from dobc_ros.core.errors import SingularGainError
from dobc_ros.nodes.common import (
    LOOP_QOS,
    TOPIC_COMMAND,
    TOPIC_DISTURBANCE,
    TOPIC_ERROR,
    TOPIC_REFERENCE,
    TOPIC_STATE,
    TOPIC_VIRTUAL,
    TOPIC_WEIGHTS,
    DobcNode,
    LoopTiming,
    run_node,
)
from msg_tools.convert import MessageError, from_msg, reference_labels, state_labels, to_msg, tracking_error_labels, vector_labels, weight_labels

GAIN_PARAMS = ("k", "gamma", "beta", "adaptation_gain", "delta")
#: real time, sample-driven: a state sample older than this many periods when handled is skipped (a backlog)
BACKLOG_PERIODS = 2


class AdaptiveFuzzyControllerNode(DobcNode):
    """The controller node; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(CONTROLLER)
        v = self.values
        self.ctrl = build_controller(v)
        self.labels = {
            TOPIC_STATE: state_labels(self.n, self.m), TOPIC_REFERENCE: reference_labels(self.n, self.m),
            TOPIC_DISTURBANCE: vector_labels("dhat", self.m),
        }
        self.out_labels = dict(ur=vector_labels("ur", self.m), v=vector_labels("v", self.m),
                               err=tracking_error_labels(self.m), w=weight_labels(n_rules(v), self.m))
        self.pubs = {name: self.create_publisher(JointState, name, LOOP_QOS)
                     for name in (TOPIC_VIRTUAL, TOPIC_COMMAND, TOPIC_ERROR, TOPIC_WEIGHTS)}
        self.inbox: dict[str, dict[int, np.ndarray]] = {TOPIC_STATE: {}, TOPIC_REFERENCE: {}, TOPIC_DISTURBANCE: {}}
        self.latest: dict[str, tuple[int, np.ndarray, float]] = {}
        for topic in self.inbox:
            self.create_subscription(JointState, topic, lambda msg, tp=topic: self.on_input(tp, msg), LOOP_QOS)
        self.last_stamp = -1
        self.last_msgs: list[tuple[str, JointState]] = []
        self.timing = LoopTiming(self.T)
        self.late_skipped = 0
        if self.event_driven:
            self.diag_values["late_samples_skipped"] = "0"
        if not self.lockstep:
            self.create_timer(self.T, self.realtime_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def needs_observer(self) -> bool:
        return bool(self.values["use_observer"])

    # ------------------------------------------------------------ the step
    def compute(self, s: int, x: np.ndarray, Yd: np.ndarray, dhat: np.ndarray) -> None:
        """One control step for sample ``s``: queued parameters, law, publish, weight update."""
        changes = self.take_parameter_changes()
        if any(name in changes for name in GAIN_PARAMS):
            self.ctrl.set_gains(controller_gains(self.values))
        if "use_observer" in changes:
            self.ctrl.use_observer = bool(self.values["use_observer"])
        try:
            out = self.ctrl.law(x, Yd, dhat)
        except SingularGainError as exc:
            self.set_status(DiagnosticStatus.ERROR, str(exc))
            self.finish(3)
            return
        if not (np.all(np.isfinite(out.v)) and np.all(np.isfinite(out.ur))):
            self.set_status(DiagnosticStatus.ERROR, "non-finite control output: not published")
            return
        W = self.ctrl.W
        msgs = [
            (TOPIC_COMMAND, to_msg(JointState(), out.v, self.out_labels["v"], s)),  # first: the plant waits for it
            (TOPIC_VIRTUAL, to_msg(JointState(), out.ur, self.out_labels["ur"], s)),  # the observer needs it at x_{k+1}
            (TOPIC_ERROR, to_msg(JointState(), np.concatenate((out.signals.E[0], out.signals.es)), self.out_labels["err"], s)),
            (TOPIC_WEIGHTS, to_msg(JointState(), np.concatenate(([np.linalg.norm(W)], W.ravel())), self.out_labels["w"], s)),
        ]
        for topic, msg in msgs:
            self.pubs[topic].publish(msg)
        self.last_msgs = msgs
        self.ctrl.update_weights(out)
        self.last_stamp = s

    # ------------------------------------------------------------ inputs
    def on_input(self, topic: str, msg: JointState) -> None:
        try:
            s, vals = from_msg(msg, self.labels[topic])
        except MessageError as exc:
            self.reject(topic, str(exc))
            return
        if topic == TOPIC_REFERENCE:
            vals = vals.reshape(self.n + 1, self.m)
        if not self.lockstep:
            prev = self.latest.get(topic)
            if self.realtime_stamp_ok(topic, s, prev[0] if prev else None, self.T_ns):
                self.latest[topic] = (s, vals, time.monotonic())
                if self.event_driven:
                    self.realtime_step(self.latest[topic][2], force=False)
            return
        kind = self.lockstep_stamp(topic, s, self.last_stamp if self.last_stamp >= 0 else None, self.T_ns)
        if kind == "repeat":
            if topic == TOPIC_STATE:
                for tp, m in self.last_msgs:
                    self.pubs[tp].publish(m)  # a re-sent state: repeat our answer
            return
        if kind is None:
            return
        box = self.inbox[topic]
        box[s] = vals
        if len(box) > 64:
            for key in sorted(box)[:32]:
                del box[key]
        self.try_compute(s)

    def try_compute(self, s: int) -> None:
        x = self.inbox[TOPIC_STATE].get(s)
        Yd = self.inbox[TOPIC_REFERENCE].get(s)
        dhat = self.inbox[TOPIC_DISTURBANCE].get(s)
        if x is None or Yd is None or (dhat is None and self.needs_observer):
            return
        for box in self.inbox.values():
            for key in [k for k in box if k <= s]:
                del box[key]
        self.compute(s, x, Yd, dhat if dhat is not None else np.zeros(self.m))

    # ------------------------------------------------------------ real time
    def realtime_tick(self) -> None:
        """The steady-clock timer: the loop itself (``timer``) or its watchdog (``sample``)."""
        now = time.monotonic()
        if not self.event_driven:
            self.timing.tick()
        for name, topic in (("state", TOPIC_STATE), ("reference", TOPIC_REFERENCE), ("dhat", TOPIC_DISTURBANCE)):
            item = self.latest.get(topic)
            if item is not None:
                self.timing.ages[name] = now - item[2]
        st = self.latest.get(TOPIC_STATE)
        if st is not None and now - st[2] > self.stale_limit:
            self.set_status(DiagnosticStatus.ERROR, f"no state for more than {self.values['stale_after_periods']} periods: not commanding")
            return
        # sample mode: a state sample whose reference or estimate is over half a period late goes ahead without them
        self.realtime_step(now, force=not self.event_driven or (st is not None and now - st[2] > 0.5 * self.T))

    def realtime_step(self, now: float, force: bool) -> None:
        """Compute the newest state sample if it is new and its inputs are in (or ``force``: with the newest ones).

        Without ``force`` it waits for the reference and the estimate stamped like the state, unless those
        inputs are stale (then it goes ahead at once: a dead observer costs no extra latency), and it skips a
        sample more than :data:`BACKLOG_PERIODS` periods old when it is handled: the node is working through a
        backlog, and computing every queued sample would only grow it (the newest one is computed, or the
        watchdog computes the newest sample with ``force``).
        """
        st, ref, dh = (self.latest.get(t) for t in (TOPIC_STATE, TOPIC_REFERENCE, TOPIC_DISTURBANCE))
        if st is None or ref is None or st[0] <= self.last_stamp:
            return  # nothing new (or no reference yet)
        if not force and self.get_clock().now().nanoseconds - st[0] > BACKLOG_PERIODS * self.T_ns:
            self.late_skipped += 1
            self.diag_values["late_samples_skipped"] = str(self.late_skipped)
            return
        limit = self.stale_limit
        ref_stale = now - ref[2] > limit
        dh_fresh = dh is not None and now - dh[2] <= limit
        if not force and ((ref[0] < st[0] and not ref_stale) or
                          (self.needs_observer and dh_fresh and dh is not None and dh[0] < st[0])):
            return  # wait for this sample's reference / estimate
        problems = []
        dhat = np.zeros(self.m)
        if self.needs_observer:
            if dh is None or not dh_fresh:
                problems.append("disturbance estimate stale or missing: using Dhat = 0")
            else:
                dhat = dh[1]
        if ref_stale:
            problems.append("reference stale: holding the newest")
        self.set_status(DiagnosticStatus.WARN if problems else DiagnosticStatus.OK, "; ".join(problems) or "ok")
        if self.event_driven:
            self.timing.tick()
        self.compute(st[0], st[1], ref[1], dhat)


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros adaptive_fuzzy_controller``."""
    return run_node(AdaptiveFuzzyControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
