"""plant_simulator: the true plant behind its (unknown) saturating actuator.

Subscribes ``command`` (v); publishes ``state`` (x), ``applied_input`` (u = sat(v)) and, in lockstep,
``/clock``. The integration is :class:`dobc_ros.core.step.PlantStepper`, the same code ``dobc-sim`` runs;
when to step is :class:`dobc_ros.sync.PlantLockstep` or :class:`dobc_ros.sync.PlantRealtime`.

Lockstep: publishes x_0 once its subscribers are matched, then advances one control period each time the
command stamped with the current sample arrives; if none arrives within 0.25 s it re-sends the current state
(receivers answer it again), so a message lost to a discovery race cannot stall the loop.
Real time: a steady-clock timer at ``control_rate`` applies the newest command, or zero input once the newest
command is older than ``stale_after_periods``. The plant's time is locked to the wall clock: sample k is
stamped t0 + k T (never ahead of the wall clock), and a tick that comes late advances every period that has
passed with the input held (a physical plant behind a zero-order hold), so stamps, t and y_d(t) agree.

``robot_interface: joint_states`` (and :mod:`dobc_ros.nodes.mujoco_robot`, this class with the interface
fixed): the simulator is a robot (docs/ROBOTS.md). It publishes JointState on ``joint_states_topic``
(name = ``joints``, position, velocity, effort) instead of ``state``, takes the Float64MultiArray on
``command_topic`` instead of ``command`` (saturated again here: the limits are the robot's), publishes no
``applied_input`` (the controller does). Lockstep: the first command after publishing sample k answers k
(:class:`dobc_ros.robot_interface.CommandOrder`). Real time: the newest command is held, zero before the first
(:class:`dobc_ros.robot_interface.CommandHold`, as forward_command_controller holds it).

Exit codes (:class:`dobc_ros.exit_codes.ExitCode`): OK finished (``stop_time``) or stopped, ERROR bad
parameters, DIVERGED.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from dobc_ros.core.build import build_plant
from dobc_ros.core.config import PLANT, cross_check
from dobc_ros.core.errors import DivergenceError
from dobc_ros.core.labels import vector_labels
from dobc_ros.core.step import build_plant_stepper
from dobc_ros.exit_codes import ExitCode
from dobc_ros.messages import MessageError, ns_to_stamp
from dobc_ros.nodes.common import DobcNode, run_nodes
from dobc_ros.robot_interface import CommandHold, CommandOrder, from_command, to_joint_state
from dobc_ros.ros.topics import CLOCK_QOS, LOOP_QOS, TOPIC_APPLIED, TOPIC_CLOCK, TOPIC_COMMAND, TOPIC_STATE, peers_matched, recorders_matched
from dobc_ros.sync import PlantLockstep, PlantRealtime, Sample, StartGate


class PlantSimulator(DobcNode):
    """The plant node; see the module docstring."""

    #: a subclass that is a robot fixes the interface (:mod:`dobc_ros.nodes.mujoco_robot`); None: the parameter
    INTERFACE: str | None = None

    def check_plant(self) -> None:
        """A subclass's conditions on the parameters, checked before the plant is built (none here)."""

    def __init__(self) -> None:
        super().__init__(PLANT)
        v = self.values
        if self.INTERFACE is not None:
            v["robot_interface"] = self.INTERFACE
            cross_check(v, self.params.specs)  # joints must name the m joints
        self.check_plant()
        self.plant = build_plant(v)
        self.stepper = build_plant_stepper(v, self.plant)
        self.x = np.asarray(v["initial_state"], dtype=float)
        self.k = 0
        self.stop_k = int(round(v["stop_time"] / self.T)) if v["stop_time"] > 0 else None
        self.labels = dict(x=self.state_labels, v=vector_labels("v", self.m), u=vector_labels("u", self.m))
        self.order, self.hold = CommandOrder(), CommandHold(np.zeros(self.m))
        self.last_applied: bytes | None = None  # u_{k-1} serialised, re-sent with x_k (lockstep)
        if self.robot:
            self.joints = [str(j) for j in v["joints"]]
            self.pub_state = self.create_publisher(JointState, str(v["joint_states_topic"]), self.writer_qos)
            self.pub_applied = None
            self.create_subscription(Float64MultiArray, str(v["command_topic"]), self.on_robot_command, LOOP_QOS)
            self.get_logger().info(f"robot interface: JointState on {v['joint_states_topic']} (joints {', '.join(self.joints)}), "
                                   f"Float64MultiArray on {v['command_topic']}")
        else:
            self.pub_state = self.create_publisher(JointState, TOPIC_STATE, self.writer_qos)
            self.pub_applied = self.create_publisher(JointState, TOPIC_APPLIED, self.writer_qos)
            self.create_subscription(JointState, TOPIC_COMMAND, self.on_command, LOOP_QOS, raw=True)
        self.u = np.zeros(self.m)  # the input applied over the last period (a robot's effort without MuJoCo)
        self.gate = StartGate()
        self.t0_ns, self._t0_wall = 0, time.monotonic()
        self.sync: PlantLockstep | PlantRealtime
        if self.params.lockstep:
            self.sync = PlantLockstep(self.diag)
            self.pub_clock = self.create_publisher(ClockMsg, TOPIC_CLOCK, CLOCK_QOS)
            self.create_timer(0.02, self.lockstep_watch, clock=self.steady)
        else:
            self.sync = PlantRealtime(self.diag, self.T_ns, self.timing, self.params.stale_limit)
            self.t0_ns = self.get_clock().now().nanoseconds
            self.diag.sources += [self.timing.summary, self.sync.diagnostics]
            self._tick_timer = self.create_timer(self.T, self.realtime_tick, clock=self.steady)

    def stamp(self) -> int:
        """Stamp of the current sample: simulation time k T (lockstep) or t0 + k T in ROS time (real time)."""
        return self.t0_ns + self.k * self.T_ns

    def publish_state(self) -> None:
        """Publish the current sample: ``state`` first (the loop's critical path), then ``/clock`` (lockstep)."""
        s = self.stamp()
        self.sync.sending(s, time.monotonic())
        if self.robot:
            effort = getattr(self.stepper, "effort", lambda: self.u)()
            self.order.published(s)
            self.pub_state.publish(to_joint_state(JointState(), self.joints, self.x, effort, s))
        else:
            self.pub_state.publish(self.message(self.x, self.labels["x"], s))
        if self.params.lockstep:
            msg = ClockMsg()
            ns_to_stamp(s, msg.clock)
            self.pub_clock.publish(msg)
        self.sync.sent(time.monotonic())

    def apply_parameter_changes(self) -> None:
        changes, v = self.params.take_changes(), self.values
        if "saturation_lower" in changes or "saturation_upper" in changes:
            self.stepper.set_limits(np.asarray(v["saturation_lower"]), np.asarray(v["saturation_upper"]))
        if "uncertainty_gain" in changes or "disturbance_gain" in changes:
            self.plant.uncertainty_gain = float(v["uncertainty_gain"])
            self.plant.disturbance_gain = float(v["disturbance_gain"])
        if "divergence_bound" in changes:
            self.stepper.bound = float(v["divergence_bound"])

    def step(self, v: np.ndarray, periods: int = 1) -> None:
        """Apply ``v`` for ``periods`` periods (1 but for a late real-time tick): publish x_{k+periods}, then u_k
        (after the new state, which the other nodes wait for; at the last sample or on divergence alone)."""
        self.apply_parameter_changes()
        u = self.stepper.apply(v)
        applied = self.message(u, self.labels["u"], self.stamp())
        if self.stop_k is not None and self.k >= self.stop_k:
            self.publish_applied(applied)
            sync = self.sync
            early = f" ({self.timing.ticks} ticks, {sync.early_ticks} early ticks held)" if isinstance(sync, PlantRealtime) else ""
            self.get_logger().info(f"stop_time reached at t={self.k * self.T:.6g} s after {self.k} steps{early}")
            self.finish(ExitCode.OK)
            return
        for _ in range(periods if self.stop_k is None else min(periods, self.stop_k - self.k)):
            t = self.k * self.T
            x_next = self.stepper.advance(t, self.x, u)
            try:
                self.stepper.check(t + self.T, x_next, self.labels["x"])
            except DivergenceError as exc:
                self.publish_applied(applied)
                self.get_logger().error(str(exc))
                self.status(DiagnosticStatus.ERROR, str(exc))
                self.finish(ExitCode.DIVERGED)
                return
            self.x, self.k, self.u = x_next, self.k + 1, u
        self.publish_state()
        self.publish_applied(applied)

    def publish_applied(self, msg: bytes) -> None:
        """``applied_input`` (the suite's layout; on the robot interface the controller publishes it)."""
        if self.pub_applied is not None:
            self.pub_applied.publish(msg)
            self.last_applied = msg

    def peers_matched(self) -> bool:
        """Start condition: see :func:`dobc_ros.ros.topics.peers_matched`; a robot: ``start_after_subscribers``
        subscribers on its JointState topic and a publisher on its command topic."""
        need = int(self.values["start_after_subscribers"])
        if self.robot:
            return (self.pub_state.get_subscription_count() >= need
                    and (need == 0 or self.count_publishers(str(self.values["command_topic"])) >= 1)
                    and recorders_matched(self, need - 3))
        return peers_matched(self, self.pub_state, need)

    def on_robot_command(self, msg: Float64MultiArray) -> None:
        """The robot interface's command: lockstep, the answer to the waiting sample; real time, held."""
        try:
            u = from_command(msg, self.m)
        except MessageError as exc:
            self.diag.reject("command", str(exc))
            return
        if not self.params.lockstep:
            self.diag.accept("command")
            self.hold.offer(u, time.monotonic())
        elif not self.gate.started or self.order.answer() is None:
            self.diag.reject("command", f"command without a state sample: none waits (sample {self.stamp()} ns)")
        else:
            self.diag.accept("command")
            self.step(u)

    def on_command(self, msg: bytes) -> None:
        sample = self.receive(TOPIC_COMMAND, msg, self.labels["v"])
        if sample is None:
            return
        if isinstance(self.sync, PlantLockstep):
            if self.sync.offer(sample, self.stamp(), self.gate.started):
                self.step(sample.values)
        else:
            self.sync.offer(sample, self.now())

    def lockstep_watch(self) -> None:
        """20 ms steady timer (lockstep): start once the peers are matched, re-send a state left unanswered."""
        now = time.monotonic()
        if self.gate.ready(not self.gate.started and self.peers_matched(), now):
            self.get_logger().info("peers matched: starting the lockstep run")
            self.publish_state()
        elif self.gate.started:
            if self.sync.resend_due(now):  # type: ignore[union-attr]
                self.publish_state()  # receivers answer a re-sent sample again without recomputing
                if self.last_applied is not None:  # and u_{k-1}: an observer driven by it may have lost it
                    self.publish_applied(self.last_applied)
            self.diag.values.update(step=str(self.k), sim_time=f"{self.k * self.T:.6f}")

    def realtime_tick(self) -> None:
        """The plant's clock (real time): advance every period due with the newest fresh command, or zero input."""
        sync = self.sync
        assert isinstance(sync, PlantRealtime)
        if not self.gate.started:
            if self.gate.ready(self.peers_matched(), time.monotonic()):
                late = self.set_time_origin()
                self.get_logger().info(f"peers matched: starting the real-time run (t = 0 at this tick's schedule, "
                                       f"{1e3 * late:.3f} ms ago)")
                self.publish_state()
            return
        periods = sync.periods_due(time.monotonic() - self._t0_wall, self.k)
        if periods == 0:
            return  # an early tick (after a late one, the timer fires its missed calls back to back): held
        if self.robot:  # the newest command, held (a robot's forward_command_controller)
            now = self.now()
            self.timing.tick(now.mono)
            self.timing.ages.observe("command", self.hold.age(now.mono), now)
            self.step(self.hold.input(), periods)
            return
        cmd: Sample | None = sync.input_for(self.now())
        if cmd is None and self.k > 0:
            self.status(DiagnosticStatus.WARN, f"no command for more than {self.values['stale_after_periods']} "
                                               "periods: applying zero input")
        elif cmd is not None:
            self.status(DiagnosticStatus.OK, "ok")
        self.step(cmd.values if cmd is not None else np.zeros(self.m), periods)

    def set_time_origin(self) -> float:
        """t = 0 (real time): the scheduled time of the current timer tick, in ROS time and on the steady clock.

        Not the moment the tick ran: with its lateness in the origin, a later, less late tick would find fewer
        whole periods elapsed than it advances, and stamps would lead the wall clock by up to a period. Ticks
        run at or after their schedule, so ``t0 + k T`` stays at or behind the publication. Returns how late
        the tick ran [s].
        """
        ros_now, mono_now = self.get_clock().now().nanoseconds, time.monotonic()
        until = self._tick_timer.time_until_next_call()
        late = min(max(self.T - until * 1e-9, 0.0), self.T) if until is not None else 0.0
        self._t0_wall = mono_now - late
        self.t0_ns = ros_now - int(round(late * 1e9))
        return late


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros plant_simulator``."""
    return run_nodes([PlantSimulator], args)


if __name__ == "__main__":
    raise SystemExit(main())
