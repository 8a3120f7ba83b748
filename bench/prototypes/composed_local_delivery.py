"""PROTOTYPE (scratch, not committed): composed with in-process delivery of the loop topics after the start gate."""

from __future__ import annotations

from collections import deque

import rclpy.node
import rclpy.publisher

from dobc_ros.nodes.adaptive_fuzzy_controller import AdaptiveFuzzyControllerNode
from dobc_ros.nodes.common import run_nodes
from dobc_ros.nodes.disturbance_observer import DisturbanceObserverNode
from dobc_ros.nodes.plant_simulator import PlantSimulator
from dobc_ros.nodes.reference_generator import ReferenceGenerator

LOCAL: dict = {}
SUBS: list = []
QUEUE: deque = deque()
ACTIVE = [False]
_cs = rclpy.node.Node.create_subscription
_pub = rclpy.publisher.Publisher.publish


def _create_subscription(self, msg_type, topic, callback, qos, **kw):
    sub = _cs(self, msg_type, topic, callback, qos, **kw)
    if kw.get("raw"):
        LOCAL.setdefault(sub.topic_name, []).append(callback)
        SUBS.append((self, sub))
    return sub


def _publish(self, msg):
    if ACTIVE[0] and self.topic_name in LOCAL:
        QUEUE.append((self.topic_name, msg))
        if self.get_subscription_count() == 0:
            return
    _pub(self, msg)


def _drain():
    while QUEUE:
        topic, msg = QUEUE.popleft()
        for cb in LOCAL[topic]:
            cb(msg)


_tick = PlantSimulator.realtime_tick


def _realtime_tick(self):
    _tick(self)
    if not ACTIVE[0] and self.gate.started:
        for node, sub in SUBS:
            node.destroy_subscription(sub)
        ACTIVE[0] = True
    _drain()


rclpy.node.Node.create_subscription = _create_subscription
rclpy.publisher.Publisher.publish = _publish
PlantSimulator.realtime_tick = _realtime_tick


def main(args=None):
    return run_nodes([PlantSimulator, DisturbanceObserverNode, AdaptiveFuzzyControllerNode, ReferenceGenerator], args)


if __name__ == "__main__":
    raise SystemExit(main())
