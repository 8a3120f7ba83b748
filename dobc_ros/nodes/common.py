"""The base of the four nodes: parameters, diagnostics, a sync strategy, message in/out. No control here."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from dobc_ros.core.labels import state_labels
from dobc_ros.messages import MessageError
from dobc_ros.robot_interface import from_joint_state, to_command
from dobc_ros.ros.diagnostics import Diagnostics
from dobc_ros.ros.executor import make_executor, plain_callback, run_nodes, spin_until
from dobc_ros.ros.lifecycle import ManagedNode
from dobc_ros.ros.parameters import NodeParameters
from dobc_ros.ros.topics import DIAGNOSTICS_QOS, LOCKSTEP_WRITER_QOS, LOOP_QOS, TOPIC_STATE
from dobc_ros.ros.wire import JointStateCodec, decode_any
from dobc_ros.sync import Input, LockstepJoin, LoopTiming, Now, Outcome, RealtimeJoin, Sample

__all__ = ["DIAGNOSTICS_QOS", "LOOP_QOS", "DobcNode", "make_executor", "run_nodes", "spin_until"]
#: what lockstep strategies get for the time (they use only the stamps)
NO_CLOCK = Now(0.0)


class DobcNode(Node):
    """A node of the suite: :attr:`params` (schema parameters), :attr:`diag` (/diagnostics, 1 Hz), ``finished``."""

    def __init__(self, role: str) -> None:
        super().__init__(role)
        self.role = role
        self.finished: Future = Future()
        if isinstance(self, ManagedNode) and self.start_lifecycle():
            return  # managed: built at the configure transition (dobc_ros.ros.lifecycle)
        self.configure_node()

    def configure_node(self) -> None:
        """Parameters, diagnostics, then the node's own :meth:`build`: at start, or at ``configure`` when managed."""
        role = self.role
        self.params = NodeParameters(self, role)
        self.values = self.params.values
        self.n, self.m = int(self.values["n"]), int(self.values["m"])
        self.T, self.T_ns = self.params.T, self.params.T_ns
        self.diag = Diagnostics(self)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diag_timer = self.create_timer(1.0, self.publish_diagnostics, clock=self.steady)
        self.timing = LoopTiming(self.T, self.params.stale_limit)
        self._codecs: dict[tuple[str, ...], JointStateCodec] = {}
        self.state_labels = state_labels(self.n, self.m)  # of every state message (receive_state)
        self.build()

    def build(self) -> None:
        """The node's core, publishers, subscriptions and timers (a node that builds in ``__init__`` has none here)."""

    @property
    def writer_qos(self) -> QoSProfile:
        """QoS of the node's loop publishers: the loop's, with a deeper history in lockstep (``LOCKSTEP_WRITER_QOS``)."""
        return LOCKSTEP_WRITER_QOS if self.params.lockstep else LOOP_QOS

    def codec(self, labels: Sequence[str]) -> JointStateCodec:
        """The serialised-message codec of one label set (made once per node and label set)."""
        key = tuple(labels)
        if key not in self._codecs:
            self._codecs[key] = JointStateCodec(key)
        return self._codecs[key]

    def create_timer(self, timer_period_sec: float, callback: Any, *args: Any, **kwargs: Any) -> Any:
        """rclpy's ``create_timer`` with the callback wrapped by :func:`dobc_ros.ros.executor.plain_callback`."""
        return super().create_timer(timer_period_sec, None if callback is None else plain_callback(callback), *args, **kwargs)

    def join_strategy(self, trigger: str, inputs: Sequence[Input], backlog_periods: int | None = None,
                      timed: bool = True) -> LockstepJoin | RealtimeJoin:
        """The sync strategy of this node's time mode: lockstep join, or real-time join (``timed``: with the
        loop's timing, reported on /diagnostics)."""
        if self.params.lockstep:
            return LockstepJoin(self.T_ns, trigger, inputs, self.diag)
        if timed:
            self.diag.sources.append(self.timing.summary)
        return RealtimeJoin(self.T_ns, trigger, inputs, self.diag, stale_limit=self.params.stale_limit,
                            on_sample=self.params.on_sample, backlog_periods=backlog_periods,
                            timing=self.timing if timed else None)

    def now(self) -> Now:
        """The clocks, read once (lockstep: not read; its time is the samples' stamps)."""
        if self.params.lockstep:
            return NO_CLOCK
        return Now(time.monotonic(), self.get_clock().now().nanoseconds, time.time())

    def receive(self, topic: str, msg: bytes | JointState, labels: Sequence[str], shape: tuple[int, ...] | None = None
                ) -> Sample | None:
        """Check and convert a message (taken raw, or a message object), its values reshaped to ``shape`` if given
        (a refused one is counted and None returned)."""
        if isinstance(self, ManagedNode) and self.ignores(topic):
            return None  # a managed node that is not active: counted on /diagnostics
        try:
            stamp, values = decode_any(msg, self.codec(labels))
        except MessageError as exc:
            self.diag.reject(topic, str(exc))
            return None
        return Sample(stamp, values if shape is None else values.reshape(shape), time.monotonic())

    def message(self, values: np.ndarray, labels: Sequence[str], stamp_ns: int) -> bytes:
        """A serialised JointState with ``values`` stamped ``stamp_ns``, for ``publish`` (:mod:`dobc_ros.ros.wire`)."""
        return self.codec(labels).encode(values, stamp_ns)

    @property
    def robot(self) -> bool:
        """``robot_interface: joint_states``: the state is a robot's JointState, matched by the names in ``joints``."""
        return self.values.get("robot_interface") == "joint_states"

    def subscribe_state(self, callback: Callable[[Any], None]) -> Any:
        """The state's subscription: ``state`` (the suite's layout, taken raw) or the robot's ``joint_states_topic``
        (message objects: a robot's JointState may carry any joints in any order)."""
        if self.robot:
            return self.create_subscription(JointState, str(self.values["joint_states_topic"]), callback, LOOP_QOS)
        return self.create_subscription(JointState, TOPIC_STATE, callback, LOOP_QOS, raw=True)

    def receive_state(self, msg: Any) -> Sample | None:
        """The state sample x (2 m,) of a message on :meth:`subscribe_state`'s topic, None if refused (counted
        under ``state``, with the cause: a robot's message is matched by joint name, docs/ROBOTS.md)."""
        if not self.robot:
            return self.receive(TOPIC_STATE, msg, self.state_labels)
        if isinstance(self, ManagedNode) and self.ignores(TOPIC_STATE):
            return None  # a managed node that is not active: counted on /diagnostics
        try:
            stamp, x = from_joint_state(msg, self.values["joints"])
        except MessageError as exc:
            self.diag.reject(TOPIC_STATE, str(exc))
            return None
        return Sample(stamp, x, time.monotonic())

    def finish(self, code: int) -> None:
        """Stop spinning once what was published is acknowledged (up to 1 s); the process exits with ``code``."""
        for pub in self.publishers:
            try:
                pub.wait_for_all_acked(Duration(seconds=1.0))
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass
        if not self.finished.done():
            self.finished.set_result(code)

    def publish_diagnostics(self, final: bool = False) -> None:
        """Publish /diagnostics (1 Hz, and once at shutdown with ``final``) and log held parameter changes."""
        self.params.change_log.flush(force=final)
        if self.params.change_log.applied:
            self.diag.values["parameter_changes_applied"] = str(self.params.change_log.applied)
        self.diag.publish()

    def status(self, level: Any, message: str) -> None:
        """Set the diagnostic level and message."""
        self.diag.set_status(level, message)


def answer_outcome(node: Any, out: object, lagged: Sequence[str]) -> bool:
    """A controller node's answer to its strategy's :class:`~dobc_ros.sync.Outcome` (both controllers): a re-sent
    state answered again (``node.last_msgs`` re-published), a re-sent state still waiting (the ``lagged`` outputs
    of the previous sample re-published: a peer joining them with a lag may have lost them), a stale state (not
    commanding; on a robot, zero torque once through ``node.robot_pub`` and ``node.stale_stop``). False when
    ``out`` is not an outcome (a join, or nothing)."""
    if out is Outcome.ANSWER_AGAIN:
        for topic, msg in node.last_msgs:
            node.pubs[topic].publish(msg)  # a re-sent state: repeat our answer
    elif out is Outcome.RESEND_PREVIOUS:
        # a re-sent state we still wait on (for D̂_k or y_d(t_k)): the observer may wait on our drive of k-1 (lost)
        for topic, msg in node.last_msgs:
            if topic in lagged:  # not the monitors, nor the mirrored state (a recorder has them)
                node.pubs[topic].publish(msg)
    elif out is Outcome.TRIGGER_STALE:
        periods = node.values["stale_after_periods"]
        if node.robot_pub is None:
            node.status(DiagnosticStatus.ERROR, f"no state for more than {periods} periods: not commanding")
        else:
            if node.stale_stop.stale():  # once; then silence until a fresh state is computed
                node.robot_pub.publish(to_command(Float64MultiArray(), np.zeros(node.m)))
            node.status(DiagnosticStatus.ERROR, f"no state for more than {periods} periods: zero torque sent once, "
                                                "not commanding")
    else:
        return False
    return True
