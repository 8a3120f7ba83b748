"""Topic names and QoS profiles of the loop (relative names: the nodes run in a namespace, ``/dobc`` by default)."""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: every loop topic: reliable + keep-last, deep enough that echo and bag recording see every message
LOOP_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100,
                      durability=DurabilityPolicy.VOLATILE)
#: lockstep writers keep this many samples for a reader that falls behind: nothing paces the lockstep loop by its
#: recorders, and the reliable protocol can repair a sample a paused reader missed only while the writer still holds
#: it, which has to last until the reader asks again (Fast DDS's heartbeat period is 3 s by default). Measured with a
#: collector SIGSTOPped for 0.3 s in a 3 s composed run (~1000-1700 steps/s; test_nodes_live.py::
#: test_lockstep_recorder_paused_loses_no_sample): depth 100 lost ~270 samples, 1000 lost 5-40 (those written as the
#: reader stopped) in 4 of 10 runs, 5000 none in 10; the same CPU, wall time and RSS as 100 over 10 s runs (a volatile
#: writer drops acknowledged samples). KEEP_ALL is not used: a reader killed mid-run made ``publish`` fail.
LOCKSTEP_WRITER_DEPTH = 5000
LOCKSTEP_WRITER_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                                 depth=LOCKSTEP_WRITER_DEPTH, durability=DurabilityPolicy.VOLATILE)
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
#: W^T phi of the law of each sample, controller -> observer, with ``observer_fuzzy_drive: true`` only (beyond the
#: paper); not in :data:`LOOP_TOPICS`: see :func:`recorders_matched`
TOPIC_FUZZY_TERM = "fuzzy_term"
#: the loop topics every run has: the plant's start gate asks every recorder for each of them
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
    return recorders_matched(node, need - 3)


#: the loop's nodes besides the plant: their own subscriptions to loop topics are not recorders
LOOP_NODES = ("disturbance_observer", "adaptive_fuzzy_controller", "reference_generator", "receding_controller")
#: the node of the receding-horizon layout that publishes ``command`` (:mod:`dobc_ros.nodes.receding_controller`)
RECEDING_NODE = "receding_controller"
#: the loop topics of that layout: it publishes no virtual_control, tracking_error or fuzzy_weights
RECEDING_LOOP_TOPICS = (TOPIC_REFERENCE, TOPIC_STATE, TOPIC_DISTURBANCE, TOPIC_COMMAND, TOPIC_APPLIED)


def recorders_matched(node: Any, count: int) -> bool:
    """Every topic of :data:`LOOP_TOPICS` in ``node``'s namespace has ``count`` subscribers besides the :data:`LOOP_NODES`
    (of :data:`RECEDING_LOOP_TOPICS` when the command comes from the :data:`RECEDING_NODE`).

    Not :data:`TOPIC_FUZZY_TERM`: it exists only with ``observer_fuzzy_drive``, and a recorder of the loop topics (a
    bag for ``bag export``, which does not read it, or a recorder of a fixed topic list) would hold the start for
    ever; a ``bag record -a`` takes it up with the other topics it discovers.

    Counted by node name: with a plain count the controller's own subscription to ``disturbance_estimate`` (or
    the observer's to ``virtual_control``) stands in for a recorder that has not discovered the topic yet, and
    the recording misses the run's first samples (seen: the first 58-60 ms, and ~470 ms, at load 8-15)."""
    if count <= 0:
        return True
    ns = node.get_namespace().rstrip("/")
    receding = any(info.node_name == RECEDING_NODE for info in node.get_publishers_info_by_topic(f"{ns}/{TOPIC_COMMAND}"))
    return all(sum(1 for info in node.get_subscriptions_info_by_topic(f"{ns}/{t}") if info.node_name not in LOOP_NODES) >= count
               for t in (RECEDING_LOOP_TOPICS if receding else LOOP_TOPICS))
