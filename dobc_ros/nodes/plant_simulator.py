"""plant_simulator: the true plant behind its (unknown) saturating actuator.

Subscribes ``command`` (v); publishes ``state`` (x), ``applied_input``
(u = sat(v)) and, in lockstep, ``/clock``. The integration is
:class:`dobc_ros.core.step.PlantStepper`, the same code ``dobc-sim`` runs.

Lockstep: publishes x_0 once its subscribers are matched, then advances one
control period each time the command stamped with the current sample arrives;
if none arrives within 0.25 s it re-sends the current state (receivers ignore
duplicates), so a message lost to a discovery race cannot stall the loop.
Real time: a steady-clock timer at ``control_rate`` applies the newest command,
or zero input once the newest command is older than ``stale_after_periods``.
The plant's time is locked to the wall clock: sample k is stamped t0 + k T
(never ahead of the wall clock), and a tick that comes late advances every
period that has passed with the input held (what a physical plant behind a
zero-order hold does when its controller is late), so stamps, the plant's t and
y_d(t) stay consistent.

Exit codes: 0 finished (``stop_time``) or stopped, 1 bad parameters, 3 diverged.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from dobc_ros.core.build import build_plant
from dobc_ros.core.config import PLANT
from dobc_ros.core.errors import DivergenceError
from dobc_ros.core.step import build_plant_stepper
from dobc_ros.nodes.common import CLOCK_QOS, LOOP_QOS, LOOP_TOPICS, TOPIC_APPLIED, TOPIC_CLOCK, TOPIC_COMMAND, TOPIC_STATE, DobcNode, LoopTiming, run_node
from msg_tools.convert import MessageError, from_msg, ns_to_stamp, state_labels, to_msg, vector_labels

RESEND_AFTER = 0.25  # s of wall time without the current command before the state is re-sent (lockstep)
MAX_CATCH_UP = 1000  # periods one late real-time tick may advance at most (beyond that the plant's time falls behind)
START_SETTLE = 1.0   # s to wait after the subscribers are matched, before x_0: graph discovery precedes endpoint matching


class PlantSimulator(DobcNode):
    """The plant node; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(PLANT)
        v = self.values
        self.plant = build_plant(v)
        self.stepper = build_plant_stepper(v, self.plant)
        self.x = np.asarray(v["initial_state"], dtype=float)
        self.k = 0
        self.stop_k = int(round(v["stop_time"] / self.T)) if v["stop_time"] > 0 else None
        self.exit_code: int | None = None
        self.state_labels = state_labels(self.n, self.m)
        self.cmd_labels = vector_labels("v", self.m)
        self.u_labels = vector_labels("u", self.m)
        self.pub_state = self.create_publisher(JointState, TOPIC_STATE, LOOP_QOS)
        self.pub_applied = self.create_publisher(JointState, TOPIC_APPLIED, LOOP_QOS)
        self.create_subscription(JointState, TOPIC_COMMAND, self.on_command, LOOP_QOS)
        self.timing = LoopTiming(self.T)
        self.latency: deque[float] = deque(maxlen=20000)
        self._sent_at: dict[int, float] = {}
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        if self.lockstep:
            self.pub_clock = self.create_publisher(ClockMsg, TOPIC_CLOCK, CLOCK_QOS)
            self.started = False
            self._ready_since: float | None = None
            self._last_sent = 0.0
            self.create_timer(0.02, self.lockstep_watch, clock=self._wall)
        else:
            self.latest_cmd: tuple[int, np.ndarray, float] | None = None
            self.t0_ns = self.get_clock().now().nanoseconds
            self._t0_wall = time.monotonic()
            self.started = False  # real time too starts once its peers are matched, so t = 0 is not spent open loop
            self._ready_since = None
            self.early_ticks = 0
            self._tick_timer = self.create_timer(self.T, self.realtime_tick, clock=self._wall)

    # ------------------------------------------------------------ shared
    def stamp(self) -> int:
        """Stamp of the current sample: simulation time k T (lockstep) or t0 + k T in ROS time (real time)."""
        return self.k * self.T_ns if self.lockstep else self.t0_ns + self.k * self.T_ns

    def publish_state(self) -> None:
        """Publish the current sample: ``state`` first (the loop's critical path), then ``/clock`` (lockstep)."""
        s = self.stamp()
        self._sent_at[s] = time.monotonic()
        if len(self._sent_at) > 1000:
            for key in sorted(self._sent_at)[:500]:
                del self._sent_at[key]
        self.pub_state.publish(to_msg(JointState(), self.x, self.state_labels, s))
        if self.lockstep:
            msg = ClockMsg()
            ns_to_stamp(s, msg.clock)
            self.pub_clock.publish(msg)
        self._last_sent = time.monotonic()

    def apply_parameter_changes(self) -> None:
        changes = self.take_parameter_changes()
        if "saturation_lower" in changes or "saturation_upper" in changes:
            self.stepper.set_limits(np.asarray(self.values["saturation_lower"]), np.asarray(self.values["saturation_upper"]))
        if "uncertainty_gain" in changes or "disturbance_gain" in changes:
            self.plant.uncertainty_gain = float(self.values["uncertainty_gain"])
            self.plant.disturbance_gain = float(self.values["disturbance_gain"])
        if "divergence_bound" in changes:
            self.stepper.bound = float(self.values["divergence_bound"])

    def step(self, v: np.ndarray, periods: int = 1) -> None:
        """Apply ``v`` for ``periods`` periods (1 but for a late real-time tick) from the current sample:
        publish x_{k+periods}, then u_k.

        ``applied_input`` (u_k) goes out after the new state, which is what the
        other nodes wait for; at the last sample or on divergence it goes out alone.
        """
        self.apply_parameter_changes()
        u = self.stepper.apply(v)
        applied = to_msg(JointState(), u, self.u_labels, self.stamp())
        if self.stop_k is not None and self.k >= self.stop_k:
            self.pub_applied.publish(applied)
            self.get_logger().info(f"stop_time reached at t={self.k * self.T:.6g} s after {self.k} steps"
                                   + ("" if self.lockstep else f" ({self.timing.ticks} ticks, {self.early_ticks} early ticks held)"))
            self.exit_code = 0
            self.finish(0)
            return
        for _ in range(periods if self.stop_k is None else min(periods, self.stop_k - self.k)):
            t = self.k * self.T
            x_next = self.stepper.advance(t, self.x, u)
            try:
                self.stepper.check(t + self.T, x_next, self.state_labels)
            except DivergenceError as exc:
                self.pub_applied.publish(applied)
                self.get_logger().error(str(exc))
                self.set_status(DiagnosticStatus.ERROR, str(exc))
                self.exit_code = 3
                self.finish(3)
                return
            self.x = x_next
            self.k += 1
        self.publish_state()
        self.pub_applied.publish(applied)

    # ------------------------------------------------------------ lockstep
    def lockstep_watch(self) -> None:
        now = time.monotonic()
        if not self.started:
            if self.peers_matched():
                self._ready_since = self._ready_since or now
                if now - self._ready_since >= START_SETTLE:
                    self.started = True
                    self.get_logger().info("peers matched: starting the lockstep run")
                    self.publish_state()
            return
        if now - self._last_sent > RESEND_AFTER:
            self.publish_state()  # idempotent: receivers ignore a stamp they have processed
        self.diag_values.update(step=str(self.k), sim_time=f"{self.k * self.T:.6f}")

    def peers_matched(self) -> bool:
        """Lockstep start condition: ``start_after_subscribers`` on ``state``, a command publisher, and the
        extra subscribers (recorders, ``start_after_subscribers - 3``) on every other loop topic."""
        need = int(self.values["start_after_subscribers"])
        if self.pub_state.get_subscription_count() < need:
            return False
        ns = self.get_namespace().rstrip("/")
        if self.count_publishers(f"{ns}/{TOPIC_COMMAND}") < 1:
            return False
        extra = max(0, need - 3)
        return all(self.count_subscribers(f"{ns}/{t}") >= extra for t in LOOP_TOPICS)

    def on_command(self, msg: JointState) -> None:
        try:
            s, v = from_msg(msg, self.cmd_labels)
        except MessageError as exc:
            self.reject(TOPIC_COMMAND, str(exc))
            return
        if self.lockstep:
            if not self.started or s < self.stamp():
                self.count_old(TOPIC_COMMAND)  # a repeat of an older sample: already applied
                return
            if s > self.stamp():
                self.reject(TOPIC_COMMAND, f"stamp from the future: {s} ns > current sample {self.stamp()} ns")
                return
            self.accept(TOPIC_COMMAND)
            self.step(v)
            return
        # a command must answer a recent state sample, newer than the one of the command in use
        if not self.realtime_stamp_ok(TOPIC_COMMAND, s, self.latest_cmd[0] if self.latest_cmd else None, self.T_ns,
                                      known=self._sent_at):
            return
        self.latency.append(time.monotonic() - self._sent_at[s])
        self.latest_cmd = (s, v, time.monotonic())

    # ------------------------------------------------------------ real time
    def realtime_tick(self) -> None:
        if not self.started:
            now = time.monotonic()
            if not self.peers_matched():
                return
            self._ready_since = self._ready_since or now
            if now - self._ready_since < START_SETTLE:
                return
            self.started = True
            late = self.set_time_origin()
            self.get_logger().info(f"peers matched: starting the real-time run (t = 0 at this tick's schedule, {1e3 * late:.3f} ms ago)")
            self.publish_state()
            return
        due = int((time.monotonic() - self._t0_wall) / self.T)  # whole periods since t0 by the wall clock
        if due <= self.k:
            # a tick before sample k + 1 is due: after a late tick (which advanced every elapsed period) the
            # timer fires its missed calls back to back; advancing on them stamped samples ahead of the wall
            # clock (by up to 5.7 ms at 200 Hz, measured). Held and counted; the next due tick advances.
            self.early_ticks += 1
            self.diag_values["early_ticks"] = str(self.early_ticks)
            return
        self.timing.tick()
        limit = self.stale_limit
        cmd = self.latest_cmd
        age = time.monotonic() - cmd[2] if cmd is not None else float("inf")
        self.timing.ages["command"] = age if cmd is not None else -1.0
        if cmd is None or age > limit:
            v = np.zeros(self.m)
            if self.k > 0:
                self.set_status(DiagnosticStatus.WARN, f"no command for more than {self.values['stale_after_periods']} periods: applying zero input")
        else:
            v = cmd[1]
            self.set_status(DiagnosticStatus.OK, "ok")
        self.step(v, min(due - self.k, MAX_CATCH_UP))

    def set_time_origin(self) -> float:
        """t = 0 (real time): the scheduled time of the current timer tick, in ROS time and on the steady clock.

        Not the moment the tick ran: it may run late, and with that lateness in the origin every later tick
        that is less late would find fewer whole periods elapsed than it advances, and stamps would lead
        the wall clock by up to a period. Ticks run at or after their schedule, so from the schedule's origin
        ``t0 + k T`` stays at or behind the time the sample is published. Returns how late the tick ran [s].
        """
        ros_now, mono_now = self.get_clock().now().nanoseconds, time.monotonic()
        until = self._tick_timer.time_until_next_call()
        late = min(max(self.T - until * 1e-9, 0.0), self.T) if until is not None else 0.0
        self._t0_wall = mono_now - late
        self.t0_ns = ros_now - int(round(late * 1e9))
        return late

    def publish_diagnostics(self, final: bool = False) -> None:
        """/diagnostics with the sense-to-actuate latency (state stamp -> command received) of real time."""
        if self.latency:
            lat = np.asarray(self.latency)
            self.diag_values.update(latency_p50_ms=f"{1e3 * np.percentile(lat, 50):.3f}",
                                    latency_p99_ms=f"{1e3 * np.percentile(lat, 99):.3f}",
                                    latency_max_ms=f"{1e3 * lat.max():.3f}")
        super().publish_diagnostics(final)


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros plant_simulator``."""
    return run_node(PlantSimulator, args)


if __name__ == "__main__":
    raise SystemExit(main())
