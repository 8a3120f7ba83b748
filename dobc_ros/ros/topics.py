"""Topic names and QoS profiles of the loop (relative names: the nodes run in a namespace, ``/dobc`` by default)."""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: every loop topic: reliable + keep-last, deep enough that echo and bag recording see every message
LOOP_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100,
                      durability=DurabilityPolicy.VOLATILE)
#: /clock: reliable publisher, compatible with rclpy's best-effort TimeSource subscription
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)
#: /diagnostics: the usual reliable keep-last-10
DIAGNOSTICS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)

TOPIC_REFERENCE = "reference"
TOPIC_STATE = "state"
TOPIC_DISTURBANCE = "disturbance_estimate"
TOPIC_VIRTUAL = "virtual_control"
TOPIC_COMMAND = "command"
TOPIC_APPLIED = "applied_input"
TOPIC_ERROR = "tracking_error"
TOPIC_WEIGHTS = "fuzzy_weights"
LOOP_TOPICS = (TOPIC_REFERENCE, TOPIC_STATE, TOPIC_DISTURBANCE, TOPIC_VIRTUAL, TOPIC_COMMAND, TOPIC_APPLIED, TOPIC_ERROR,
               TOPIC_WEIGHTS)
TOPIC_CLOCK = "/clock"
TOPIC_DIAGNOSTICS = "/diagnostics"
DEFAULT_NAMESPACE = "/dobc"


def peers_matched(node: Any, state_publisher: Any, need: int) -> bool:
    """The plant's start condition: ``need`` subscribers on ``state``, a ``command`` publisher, and the extra
    subscribers (recorders: ``need - 3``) on every other loop topic of ``node``'s namespace."""
    if state_publisher.get_subscription_count() < need:
        return False
    ns = node.get_namespace().rstrip("/")
    if node.count_publishers(f"{ns}/{TOPIC_COMMAND}") < 1:
        return False
    return all(node.count_subscribers(f"{ns}/{t}") >= max(0, need - 3) for t in LOOP_TOPICS)
