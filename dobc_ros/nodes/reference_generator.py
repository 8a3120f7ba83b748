"""reference_generator: y_d(t) and its derivatives up to order n.

Publishes ``reference`` with labels ``ydk_j`` (k-th derivative of output j),
from :func:`dobc_ros.core.build.build_reference`.

Lockstep: answers each ``state`` sample x_k with y_d(t_k), stamped t_k.
Real time, ``realtime_trigger: sample`` (default): answers each state sample
stamped s with y_d(s - t0), stamped s; ``timer``: a steady-clock timer
publishes y_d(now - t0), stamped now. t0 is the stamp of the first state
received (the plant's t = 0).
Reference parameters may change during a run; they apply from the next sample.
"""

from __future__ import annotations

from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState

from dobc_ros.core.build import build_reference
from dobc_ros.core.config import REFERENCE, cross_check
from dobc_ros.core.errors import ConfigError
from dobc_ros.nodes.common import LOOP_QOS, TOPIC_REFERENCE, TOPIC_STATE, DobcNode, run_node
from msg_tools.convert import MessageError, from_msg, reference_labels, state_labels, to_msg


class ReferenceGenerator(DobcNode):
    """The reference node; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(REFERENCE)
        v = self.values
        self.ref = build_reference(v)
        self.labels = reference_labels(self.n, self.m)
        self.state_labels = state_labels(self.n, self.m)
        self.pub = self.create_publisher(JointState, TOPIC_REFERENCE, LOOP_QOS)
        self.state_sub = self.create_subscription(JointState, TOPIC_STATE, self.on_state, LOOP_QOS)
        self.t0: int | None = None
        self.last: tuple[int, JointState] | None = None
        if not self.lockstep and not self.event_driven:
            self.create_timer(self.T, self.realtime_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish_at(self, stamp_ns: int, t: float) -> None:
        if self.take_parameter_changes():
            try:
                cross_check(self.values, self._specs)
                self.ref = build_reference(self.values)
            except (ConfigError, ValueError) as exc:
                self.get_logger().error(f"reference change not applied: {exc}")
        msg = to_msg(JointState(), self.ref(t, self.n), self.labels, stamp_ns)
        self.pub.publish(msg)
        self.last = (stamp_ns, msg)

    def on_state(self, msg: JointState) -> None:
        try:
            s, _ = from_msg(msg, self.state_labels)
        except MessageError as exc:
            self.reject(TOPIC_STATE, str(exc))
            return
        if self.event_driven:
            if self.realtime_stamp_ok(TOPIC_STATE, s, self.last[0] if self.last else None, self.T_ns):
                self.t0 = s if self.t0 is None else self.t0
                self.publish_at(s, (s - self.t0) * 1e-9)
            return
        if not self.lockstep:
            if self.t0 is None and self.realtime_stamp_ok(TOPIC_STATE, s, None, self.T_ns):
                self.t0 = s
                self.destroy_subscription(self.state_sub)  # the timer needs only the plant's t = 0
            return
        kind = self.lockstep_stamp(TOPIC_STATE, s, self.last[0] if self.last else None, self.T_ns)
        if kind == "repeat" and self.last is not None:
            self.pub.publish(self.last[1])  # a re-sent state: repeat our answer
        elif kind == "new":
            self.publish_at(s, round(s / self.T_ns) * self.T)  # t_k = k T exactly as dobc-sim computes it

    def realtime_tick(self) -> None:
        if self.t0 is None:
            return
        now = self.get_clock().now().nanoseconds
        self.publish_at(now, (now - self.t0) * 1e-9)


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros reference_generator``."""
    return run_node(ReferenceGenerator, args)


if __name__ == "__main__":
    raise SystemExit(main())
