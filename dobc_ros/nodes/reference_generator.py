"""reference_generator: y_d(t) and its derivatives up to order n.

Publishes ``reference`` with labels ``ydk_j`` (k-th derivative of output j), from
:func:`dobc_ros.core.build.build_reference`.

Lockstep: answers each ``state`` sample x_k with y_d(t_k), stamped t_k. Real time, ``realtime_trigger:
sample`` (default): answers each state sample stamped s with y_d(s - t0), stamped s; ``timer``: a
steady-clock timer publishes y_d(now - t0), stamped now. t0 is the stamp of the first state received (the
plant's t = 0). Reference parameters may change during a run; they apply from the next sample. With
``robot_interface: joint_states`` the state samples are the robot's JointState on ``joint_states_topic``.
"""

from __future__ import annotations

from sensor_msgs.msg import JointState

from dobc_ros.core.build import build_reference
from dobc_ros.core.config import REFERENCE, cross_check
from dobc_ros.core.errors import ConfigError
from dobc_ros.core.labels import reference_labels
from dobc_ros.nodes.common import DobcNode, run_nodes
from dobc_ros.ros.topics import TOPIC_REFERENCE, TOPIC_STATE
from dobc_ros.sync import Joined, Outcome, RealtimeJoin


class ReferenceGenerator(DobcNode):
    """The reference node; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(REFERENCE)
        self.ref = build_reference(self.values)
        self.labels = reference_labels(self.n, self.m)
        self.pub = self.create_publisher(JointState, TOPIC_REFERENCE, self.writer_qos)
        self.state_sub = self.subscribe_state(self.on_state)
        self.sync = self.join_strategy(TOPIC_STATE, [], timed=False)
        self.t0: int | None = None
        self.last_msg: bytes | None = None
        self.on_timer = not self.params.lockstep and not self.params.on_sample
        if self.on_timer:
            self.create_timer(self.T, self.on_tick, clock=self.steady)

    def publish_at(self, stamp_ns: int, t: float) -> None:
        if self.params.take_changes():
            try:
                cross_check(self.values, self.params.specs)
                self.ref = build_reference(self.values)
            except (ConfigError, ValueError) as exc:
                self.get_logger().error(f"reference change not applied: {exc}")
        self.last_msg = self.message(self.ref(t, self.n), self.labels, stamp_ns)
        self.pub.publish(self.last_msg)
        self.sync.answered(stamp_ns)

    def on_state(self, msg: bytes) -> None:
        sample = self.receive_state(msg)
        if sample is None:
            return
        out = self.sync.offer(TOPIC_STATE, sample, self.now())
        if out is Outcome.ANSWER_AGAIN and self.last_msg is not None:
            self.pub.publish(self.last_msg)  # a re-sent state: repeat our answer
        elif isinstance(self.sync, RealtimeJoin) and self.on_timer and TOPIC_STATE in self.sync.latest:
            self.t0 = self.sync.latest[TOPIC_STATE].stamp_ns  # the first state accepted: the plant's t = 0
            self.destroy_subscription(self.state_sub)  # the timer needs nothing more
        elif isinstance(out, Joined):
            s = out.stamp_ns
            self.t0 = s if self.t0 is None else self.t0
            # lockstep: t_k = k T exactly as dobc-sim computes it
            self.publish_at(s, round(s / self.T_ns) * self.T if self.params.lockstep else (s - self.t0) * 1e-9)

    def on_tick(self) -> None:
        """``realtime_trigger: timer``: y_d(now - t0), stamped now."""
        if self.t0 is not None:
            now = self.get_clock().now().nanoseconds
            self.publish_at(now, (now - self.t0) * 1e-9)


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros reference_generator``."""
    return run_nodes([ReferenceGenerator], args)


if __name__ == "__main__":
    raise SystemExit(main())
