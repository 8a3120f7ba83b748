"""The physical limit of one hop: ping-pong between two rclpy processes.

Same message type (``sensor_msgs/JointState``, filled like the loop's ``state``
topic: 4 labelled values and a stamp), same QoS (reliable, keep-last 100,
volatile) and the same executor as the node suite (``DOBC_EXECUTOR``). The
``pong`` process answers every ``ping`` with the same content on ``pong``; the
``ping`` process sends the next ping when the pong arrives and records each
round trip.

Usage (each in its own process, same ``ROS_DOMAIN_ID``)::

    python bench/pingpong.py pong
    python bench/pingpong.py ping --count 3000 --warmup 300 --json rtt.json

``both`` runs the two nodes in one process on one executor: the limit of a hop
between composed nodes (``dobc-launch --composed``)::

    python bench/pingpong.py both --count 3000 --json rtt.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState

from dobc_ros.core.labels import state_labels
from dobc_ros.messages import from_msg, to_msg
from dobc_ros.nodes.common import LOOP_QOS, make_executor, spin_until

LABELS = state_labels(2, 2)


class Pong(Node):
    """Answers each ping (unpacks and re-packs it, as a node would)."""

    def __init__(self) -> None:
        super().__init__("pong")
        self.pub = self.create_publisher(JointState, "pong", LOOP_QOS)
        self.create_subscription(JointState, "ping", self.on_ping, LOOP_QOS)

    def on_ping(self, msg: JointState) -> None:
        s, x = from_msg(msg, LABELS)
        self.pub.publish(to_msg(JointState(), x, LABELS, s))


class Ping(Node):
    """Sends ``count + warmup`` pings one at a time and records the round trips [s]."""

    def __init__(self, count: int, warmup: int) -> None:
        super().__init__("ping")
        self.pub = self.create_publisher(JointState, "ping", LOOP_QOS)
        self.create_subscription(JointState, "pong", self.on_pong, LOOP_QOS)
        self.total = count + warmup
        self.warmup = warmup
        self.sent = 0
        self.t_sent = 0.0
        self.rtt: list[float] = []
        self.t_first = self.t_last = 0.0
        self.done = rclpy.task.Future()
        self._start_timer = self.create_timer(0.1, self.maybe_start)

    def maybe_start(self) -> None:
        if self.pub.get_subscription_count() >= 1 and self.count_publishers("pong") >= 1:
            self._start_timer.cancel()
            self.send()

    def send(self) -> None:
        self.sent += 1
        self.t_sent = time.monotonic()
        self.pub.publish(to_msg(JointState(), [0.1, 0.2, 0.3, 0.4], LABELS, self.sent))

    def on_pong(self, msg: JointState) -> None:
        s, _ = from_msg(msg, LABELS)
        if s != self.sent:
            return
        now = time.monotonic()
        if self.sent > self.warmup:
            self.rtt.append(now - self.t_sent)
        if self.sent == self.warmup:
            self.t_first = now
        if self.sent >= self.total:
            self.t_last = now
            self.done.set_result(True)
            return
        self.send()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="rclpy ping-pong round trip")
    ap.add_argument("role", choices=("ping", "pong", "both"))
    ap.add_argument("--count", type=int, default=3000)
    ap.add_argument("--warmup", type=int, default=300)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    rclpy.init()
    node: Node = Ping(a.count, a.warmup) if a.role in ("ping", "both") else Pong()
    ex = make_executor()
    ex.add_node(node)
    partner = Pong() if a.role == "both" else None
    if partner is not None:
        ex.add_node(partner)
    try:
        if isinstance(node, Ping):
            spin_until(ex, node.done)
            out = dict(rtt=node.rtt, wall=node.t_last - node.t_first, count=len(node.rtt))
            if a.json:
                a.json.write_text(json.dumps(out))
            else:
                print(json.dumps(out))
        else:
            spin_until(ex, rclpy.task.Future())  # until SIGINT
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if partner is not None:
            partner.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
