"""receding_controller: the receding-horizon controller with reference preview (beyond the paper), in place of
adaptive_fuzzy_controller.

Not the paper's scheme: the controller knows the saturation band (``saturation_lower``/``saturation_upper``, an
assumption the paper does not make) and the reference over the horizon (computed from the ``reference_*``
parameters it shares with reference_generator), and plans the input inside the band by the real-time iteration of
:mod:`dobc_ros.analysis.rti` (docs/BEYOND_THE_PAPER.md sections 6 and 6.8). Needs the ``analysis`` extra (casadi).
The plans are :class:`dobc_ros.analysis.receding.RecedingController`, the same code as the offline
``run_receding`` (docs/ablations/beyond/receding/run.py), so lockstep runs equal it.

Subscribes ``state`` (x) and ``disturbance_estimate`` (Dhat: the observer node must run with ``observer_drive:
applied_input``, the input the plant applied; there is no virtual control); publishes ``command`` (u, inside the
band), stamped with the state sample it answers. The first plan (IPOPT, to convergence) is made in lockstep at
the first sample, from its state and Dhat (as the offline loop), in real time at start from ``initial_state`` and
``initial_disturbance_estimate``, before the loop runs (it takes ~0.3 s); every ``receding_replan``
intervals a new plan, made from the state of that sample, acts ``receding_compute_delay`` later (the previous
input meanwhile), in lockstep as in real time. Its computing time (p50 / p99 / max, and how many plans took
longer than the delay) is on /diagnostics.

Lockstep: computes sample k once x_k and Dhat_k are in, a plan in the callback of its sample (deterministic:
equal to the offline loop). Real time (``realtime_trigger: sample``): on their arrival, a watchdog half a period
after the state computes with the newest Dhat; a plan is made by a child process (:class:`dobc_ros.plan_worker.
PlanProcess`: a thread would share the interpreter lock with the loop), so the samples during it are answered at
once with the input the delay prescribes (the previous one), and it acts from the first sample after it is done
(from its sample + ``receding_compute_delay`` when done within the delay, as in lockstep); a plan that fails or a
plan process that is gone leaves the plan in force, said as ERROR. Safe behaviour as adaptive_fuzzy_controller's:
no new state for ``stale_after_periods``: not commanding; a stale Dhat is held (the newest; before the first,
``initial_disturbance_estimate``), reported. With ``robot_interface: joint_states`` (docs/ROBOTS.md) it sends u as a Float64MultiArray on ``command_topic`` once per
state sample and mirrors ``applied_input`` and ``state`` (the observer's drive), and sends zero torque once when
the state goes stale.

Parameters changed during a run apply from the next plan (at the first sample with no plan computing):
``receding_iterations``, ``receding_damping``, the band and the reference parameters; the others are structural.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from dobc_ros.analysis.receding import PlanRequest, RecedingController, settings_from_values
from dobc_ros.core.build import build_reference
from dobc_ros.core.config import RECEDING
from dobc_ros.core.errors import ConfigError
from dobc_ros.core.labels import vector_labels
from dobc_ros.exit_codes import ExitCode
from dobc_ros.nodes.common import DobcNode, answer_outcome, run_nodes
from dobc_ros.plan_worker import PlanProcess, PlanWorkerError
from dobc_ros.robot_interface import StaleStop, to_command
from dobc_ros.ros.topics import LOOP_QOS, TOPIC_APPLIED, TOPIC_COMMAND, TOPIC_DISTURBANCE, TOPIC_STATE
from dobc_ros.sync import BACKLOG_PERIODS, Input, Joined, Outcome, RingBuffer

#: D̂ is held when stale (the newest is used: it is a parameter of the plans' model, not a feedback term; before
#: the first one, initial_disturbance_estimate)
INPUTS = (Input(TOPIC_DISTURBANCE, hold=True, required=False, age_name="dhat"),)
BAND = ("saturation_lower", "saturation_upper")
ITERATION = ("receding_iterations", "receding_damping")
#: re-sent for a re-sent state still waiting (lockstep): the output the observer joins with a lag (on a robot)
LAGGED_OUTPUTS = (TOPIC_APPLIED,)


class RecedingControllerNode(DobcNode):
    """The receding-horizon controller node; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(RECEDING)

    def build(self) -> None:
        """The controller and its first plan, publishers, subscriptions, timers."""
        values = self.values
        x0 = np.asarray(values["initial_state"], dtype=float)
        dhat0 = np.asarray(values["initial_disturbance_estimate"], dtype=float)
        started = time.perf_counter()
        self.ctrl = RecedingController(values, np.asarray(values["saturation_lower"], dtype=float),
                                       np.asarray(values["saturation_upper"], dtype=float), settings_from_values(values),
                                       keep_plans=False)  # a node runs for hours: counts, not a record per plan
        self.dhat0 = dhat0
        if not self.params.lockstep:  # lockstep: the first plan at the first sample, from its x and Dhat (as offline)
            self.ctrl.prepare(x0, dhat0)
            assert self.ctrl.first_plan is not None
            self.get_logger().info(f"first plan (IPOPT, {self.ctrl.first_plan.status}) made in {time.perf_counter() - started:.2f} s "
                                   f"from initial_state, horizon {self.ctrl.st.horizon * self.ctrl.st.interval:g} s")
        self.plan_seconds = RingBuffer(5000)
        self.late_plans = 0
        #: real time: the process that makes the plans, and the plan being made (its request, when it was asked)
        self.worker = (None if self.params.lockstep else
                       PlanProcess(values, self.ctrl.lower, self.ctrl.upper, self.ctrl.st, self.ctrl.rehearsal()))
        if self.worker is not None:
            self.get_logger().info(f"plan process started; its rehearsal plan took {1e3 * self.worker.rehearsal_seconds:.1f} ms")
        self.planning: tuple[PlanRequest, float] | None = None
        self.labels = {TOPIC_STATE: self.state_labels, TOPIC_DISTURBANCE: vector_labels("dhat", self.m),
                       TOPIC_COMMAND: vector_labels("v", self.m), TOPIC_APPLIED: vector_labels("u", self.m)}
        self.robot_pub = (self.create_publisher(Float64MultiArray, str(values["command_topic"]), self.writer_qos)
                          if self.robot else None)
        self.stale_stop = StaleStop()
        mirrored = (TOPIC_APPLIED, TOPIC_STATE) if self.robot else ()  # no simulator publishes them on a robot
        self.pubs = {name: self.create_publisher(JointState, name, self.writer_qos) for name in (TOPIC_COMMAND, *mirrored)}
        self.subscribe_state(lambda msg: self.on_input(TOPIC_STATE, msg))
        self.create_subscription(JointState, TOPIC_DISTURBANCE, lambda msg: self.on_input(TOPIC_DISTURBANCE, msg),
                                 LOOP_QOS, raw=True)
        self.sync = self.join_strategy(TOPIC_STATE, INPUTS, backlog_periods=BACKLOG_PERIODS)
        if not self.params.lockstep and self.params.on_sample:
            self.diag.sources.append(self.sync.diagnostics)  # type: ignore[union-attr]
        self.diag.sources.append(self.plan_summary)
        self.t0: int | None = None
        self.last_msgs: list[tuple[str, bytes]] = []
        if self.sync.uses_timer:
            self.create_timer(self.T, self.on_tick, clock=self.steady)

    def plan_summary(self) -> dict[str, str]:
        """/diagnostics: plans made, their computing time p50 / p99 / max [ms] and how many exceeded the delay."""
        out = {"plans": str(self.ctrl.plan_count), "plan_fallbacks": str(self.ctrl.fallback_count),
               "plans_over_compute_delay": str(self.late_plans)}
        odd = {k: v for k, v in self.ctrl.later_statuses.items() if k != "rti"}
        if odd:  # why plans were not usable (the first is IPOPT's)
            out["plan_statuses"] = "; ".join(f"{k}: {v}" for k, v in odd.items())
        if len(self.plan_seconds):
            secs = self.plan_seconds.values()
            p50, p99 = np.percentile(secs, (50, 99))
            out.update(plan_p50_ms=f"{1e3 * p50:.3f}", plan_p99_ms=f"{1e3 * p99:.3f}", plan_max_ms=f"{1e3 * secs.max():.3f}")
        return out

    def on_input(self, topic: str, msg: bytes) -> None:
        sample = (self.receive_state(msg) if topic == TOPIC_STATE else
                  self.receive(topic, msg, self.labels[topic]))
        if sample is not None and topic == TOPIC_STATE and self.t0 is None:
            self.t0 = sample.stamp_ns  # real time: the first state received is the plant's t = 0 (as the reference's)
        if sample is not None:
            self.act(self.sync.offer(topic, sample, self.now()))

    def on_tick(self) -> None:
        """The steady-clock timer (real time): the loop itself (``timer``) or its watchdog (``sample``)."""
        self.act(self.sync.tick(self.now()))

    def act(self, out: Joined | Outcome | None) -> None:
        if answer_outcome(self, out, LAGGED_OUTPUTS):
            return
        if isinstance(out, Joined):
            dhat = out.inputs.get(TOPIC_DISTURBANCE)
            if not self.params.lockstep:
                stale = TOPIC_DISTURBANCE in out.stale
                self.status(DiagnosticStatus.WARN if stale else DiagnosticStatus.OK,
                            ("disturbance estimate stale: holding the newest" if dhat is not None else
                             "no disturbance estimate yet: using initial_disturbance_estimate") if stale else "ok")
            self.compute(out.stamp_ns, out.trigger.values, self.dhat0 if dhat is None else dhat.values)

    def apply_parameter_changes(self) -> None:
        """The changes accepted since the last sample (module docstring), applied from the next plan."""
        changes = self.params.take_changes()
        if not changes:
            return
        try:
            if any(name in changes for name in ITERATION):
                its, damping = int(self.values["receding_iterations"]), float(self.values["receding_damping"])
                self.ctrl.set_iteration(its, damping)
                if self.worker is not None:
                    self.worker.set_iteration(its, damping)
            if any(name in changes for name in BAND):
                lower = np.asarray(self.values["saturation_lower"], dtype=float)
                upper = np.asarray(self.values["saturation_upper"], dtype=float)
                self.ctrl.set_band(lower, upper)
                if self.worker is not None:
                    self.worker.set_band(lower, upper)
            if any(name.startswith(("reference_", "step_")) for name in changes):
                self.ctrl.set_reference(build_reference(self.values))
                if self.worker is not None:
                    self.worker.set_reference(self.values)
        except (ConfigError, ValueError) as exc:
            self.get_logger().error(f"parameter change not applied: {exc}")

    def planned(self, seconds: float) -> None:
        """A plan took ``seconds`` to compute: kept for /diagnostics."""
        self.plan_seconds.append(seconds)
        self.late_plans += seconds > self.ctrl.st.compute_delay

    def collect(self) -> None:
        """Real time: put the plan the worker finished in force (a failed one is dropped, said as ERROR)."""
        if self.planning is None or self.worker is None:
            return
        req, started = self.planning
        try:
            done = self.worker.result()
        except PlanWorkerError as exc:
            self.planning = None
            self.ctrl.drop(req)
            self.status(DiagnosticStatus.ERROR, f"plan of sample {req.J} failed, the previous plan stays: {exc}")
            return
        if done is not None:
            self.planning = None
            planned, done_at = done
            self.planned(done_at - started)
            self.ctrl.commit(req, planned)

    def destroy_node(self) -> None:
        """Log the plans' summary (:meth:`plan_summary`), stop the plan process with the node."""
        if hasattr(self, "plan_seconds"):
            self.get_logger().info("plan summary: " + ", ".join(f"{k} {v}" for k, v in self.plan_summary().items()))
        if getattr(self, "worker", None) is not None:
            self.worker.close()  # type: ignore[union-attr]
        super().destroy_node()

    def compute(self, s: int, x: np.ndarray, dhat: np.ndarray) -> None:
        """One sample: queued parameters, a plan due (lockstep: made here; real time: handed to the worker), the
        input, publish."""
        if self.ctrl.pending is None:  # the planner is not in use: its settings may change
            self.apply_parameter_changes()
        assert self.t0 is not None
        t = round(s / self.T_ns) * self.T if self.params.lockstep else (s - self.t0) * 1e-9
        self.collect()
        req = self.ctrl.request(t, x, dhat)
        if req is not None and self.worker is None:
            started = time.perf_counter()
            self.ctrl.commit(req, self.ctrl.make_plan(req))
            self.planned(time.perf_counter() - started)
        elif req is not None and self.worker is not None:
            try:
                self.worker.submit(req)
                self.planning = (req, time.perf_counter())
            except PlanWorkerError as exc:  # the plan process is gone: the plan in force goes on, said as ERROR
                self.ctrl.drop(req)
                self.status(DiagnosticStatus.ERROR, f"plan of sample {req.J} not made, the previous plan stays: {exc}")
        u = self.ctrl.input_at(self.ctrl.index(t))
        if not np.all(np.isfinite(u)):
            self.status(DiagnosticStatus.ERROR, "non-finite input planned: not published")
            self.finish(ExitCode.DIVERGED)
            return
        values = {TOPIC_COMMAND: u, TOPIC_APPLIED: u, TOPIC_STATE: x}
        if self.robot_pub is not None:  # the robot interface: u (inside the band already), sent once per sample
            self.robot_pub.publish(to_command(Float64MultiArray(), u))
            self.stale_stop.fresh()
        self.last_msgs = [(topic, self.message(values[topic], self.labels[topic], s)) for topic in self.pubs]
        for topic, msg in self.last_msgs:
            self.pubs[topic].publish(msg)
        self.sync.answered(s)


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros receding_controller``."""
    return run_nodes([RecedingControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
