"""disturbance_observer: the nonlinear disturbance observer, eq. (46)-(47) or (16)-(17).

Subscribes ``state`` (x) and its drive: ``virtual_control`` (u_r, eq. 46) or
``command`` (v, eq. 16, with ``observer_drive: plant_input``). Publishes
``disturbance_estimate`` (Dhat), stamped with the state sample it belongs to.
The update is :meth:`dobc_ros.core.observer.DisturbanceObserver.update`, the
same code ``dobc-sim --mode sampled`` runs.

Lockstep: on state x_k, once the drive of sample k-1 has arrived, update and
publish Dhat_k. Real time, ``realtime_trigger: sample`` (default): on the
arrival of x_k, with the newest fresh drive; ``timer``: a steady-clock timer
uses the newest state and drive. In both, with no new state for
``stale_after_periods`` it stops publishing and reports it (the controller then
falls back to Dhat = 0), and without a fresh drive it holds the estimate.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState

from dobc_ros.core.build import build_observer, observer_gain
from dobc_ros.core.config import OBSERVER
from dobc_ros.nodes.common import LOOP_QOS, TOPIC_COMMAND, TOPIC_DISTURBANCE, TOPIC_STATE, TOPIC_VIRTUAL, DobcNode, LoopTiming, run_node
from msg_tools.convert import MessageError, from_msg, state_labels, to_msg, vector_labels


class DisturbanceObserverNode(DobcNode):
    """The observer node; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(OBSERVER)
        v = self.values
        self.obs = build_observer(v)
        self.state_labels = state_labels(self.n, self.m)
        drive_topic, prefix = (TOPIC_VIRTUAL, "ur") if self.obs.drive == "virtual_control" else (TOPIC_COMMAND, "v")
        self.drive_topic = drive_topic
        self.drive_labels = vector_labels(prefix, self.m)
        self.dhat_labels = vector_labels("dhat", self.m)
        self.pub = self.create_publisher(JointState, TOPIC_DISTURBANCE, LOOP_QOS)
        self.create_subscription(JointState, TOPIC_STATE, self.on_state, LOOP_QOS)
        self.create_subscription(JointState, drive_topic, self.on_drive, LOOP_QOS)
        self.prev: tuple[int, np.ndarray] | None = None       # last processed state sample
        self.pending: tuple[int, np.ndarray] | None = None    # state waiting for the previous drive (lockstep)
        self.drives: dict[int, np.ndarray] = {}
        self.last_msg: JointState | None = None
        self.latest_state: tuple[int, np.ndarray, float] | None = None
        self.latest_drive: tuple[int, np.ndarray, float] | None = None
        #: the estimate held while no drive comes (published as is: re-deriving it from zhat + K x_n each sample
        #: would let it drift by rounding)
        self.held: np.ndarray | None = None
        self.timing = LoopTiming(self.T)
        if not self.lockstep:
            self.create_timer(self.T, self.realtime_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def process(self, s: int, x: np.ndarray, drive: np.ndarray | None) -> None:
        """Advance from the previous sample with ``drive`` (or hold Dhat without one), apply queued parameters, publish Dhat(s)."""
        if self.prev is None:
            # the first sample sets zhat(0) = Dhat(0) - K x_n(0) from the measured state: initial_state is the plant's
            self.obs.hold(x, np.asarray(self.values["initial_disturbance_estimate"], dtype=float))
            self.get_logger().info(f"estimate initialised at stamp {s} ns from initial_disturbance_estimate: "
                                   f"Dhat = {self.obs.estimate(x).tolist()}")
        else:
            if drive is None:
                if self.held is None:
                    self.held = self.obs.estimate(self.prev[1])
                self.obs.hold(x, self.held)
            else:
                self.held = None
                periods = max(1, int(round((s - self.prev[0]) / self.T_ns))) if not self.lockstep else 1
                self.obs.update(self.prev[1], x, drive, periods)
        changes = self.take_parameter_changes()
        if "observer_gain" in changes:
            self.obs.set_gain(observer_gain(self.values), x)  # Dhat stays continuous
        self.prev = (s, x)
        dhat = self.held if self.held is not None else self.obs.estimate(x)
        self.last_msg = to_msg(JointState(), dhat, self.dhat_labels, s)
        self.pub.publish(self.last_msg)

    # ------------------------------------------------------------ inputs
    def on_state(self, msg: JointState) -> None:
        try:
            s, x = from_msg(msg, self.state_labels)
        except MessageError as exc:
            self.reject(TOPIC_STATE, str(exc))
            return
        if not self.lockstep:
            if self.realtime_stamp_ok(TOPIC_STATE, s, self.latest_state[0] if self.latest_state else None, self.T_ns):
                self.latest_state = (s, x, time.monotonic())
                if self.event_driven:
                    self.realtime_step(self.latest_state[2])
            return
        last = self.pending[0] if self.pending is not None else (self.prev[0] if self.prev is not None else None)
        kind = self.lockstep_stamp(TOPIC_STATE, s, last, self.T_ns)
        if kind == "repeat":
            if self.pending is None and self.last_msg is not None:
                self.pub.publish(self.last_msg)  # a re-sent state: repeat our answer
            return
        if kind is None:
            return
        if self.prev is None:
            self.process(s, x, None)
            return
        self.pending = (s, x)
        self.try_pending()

    def on_drive(self, msg: JointState) -> None:
        try:
            s, b = from_msg(msg, self.drive_labels)
        except MessageError as exc:
            self.reject(self.drive_topic, str(exc))
            return
        if not self.lockstep:
            if self.realtime_stamp_ok(self.drive_topic, s, self.latest_drive[0] if self.latest_drive else None, self.T_ns):
                self.latest_drive = (s, b, time.monotonic())
            return
        # the drive of sample k can come before x_k (the controller may be faster): at most one period ahead
        newest = self.pending[0] if self.pending is not None else (self.prev[0] if self.prev is not None else 0)
        if s > newest + self.T_ns:
            self.reject(self.drive_topic, f"stamp from the future: {s} ns > newest state sample {newest} ns + 1 period")
            return
        if self.prev is not None and s < self.prev[0]:
            self.count_old(self.drive_topic)
            return
        self.accept(self.drive_topic)
        self.drives[s] = b
        if len(self.drives) > 64:
            for key in sorted(self.drives)[:32]:
                del self.drives[key]
        self.try_pending()

    def try_pending(self) -> None:
        if self.pending is None or self.prev is None:
            return
        drive = self.drives.get(self.prev[0])
        if drive is None:
            return  # wait for the drive of the previous sample
        s, x = self.pending
        self.pending = None
        self.process(s, x, drive)

    # ------------------------------------------------------------ real time
    def realtime_tick(self) -> None:
        """The steady-clock timer: the loop itself (``timer``) or its watchdog (``sample``)."""
        now = time.monotonic()
        st = self.latest_state
        if not self.event_driven:
            self.timing.tick()
        if st is None:
            return
        self.timing.ages["state"] = now - st[2]
        if now - st[2] > self.stale_limit:
            self.set_status(DiagnosticStatus.WARN, f"no state for more than {self.values['stale_after_periods']} periods: estimate held, not published")
            return
        if not self.event_driven:
            self.realtime_step(now)

    def realtime_step(self, now: float) -> None:
        """Process the newest state sample, if new, with the newest drive unless that is stale."""
        st = self.latest_state
        if st is None or (self.prev is not None and st[0] == self.prev[0]):
            return  # no new sample
        drv = self.latest_drive
        drive = drv[1] if drv is not None and now - drv[2] <= self.stale_limit else None
        if drive is None and self.prev is not None:
            self.set_status(DiagnosticStatus.WARN, f"no fresh {self.drive_topic} input: estimate held")
        else:
            self.set_status(DiagnosticStatus.OK, "ok")
        if self.event_driven:
            self.timing.tick()
        self.process(st[0], st[1], drive)


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros disturbance_observer``."""
    return run_node(DisturbanceObserverNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
