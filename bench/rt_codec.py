"""Per-message cost of the loop's JointState: rclpy message objects against dobc_ros.ros.wire's codec (issue 15).

Publishes on a topic with one subscriber in this process (the loop's QoS) and times, per call (min of 5 x
3000): ``publish(to_msg(JointState(), ...))`` against ``publish(codec.encode(...))``, and
``from_msg(deserialize_message(raw))`` against ``codec.decode(raw)``, for the 4 labels of ``state`` and the
99 of ``fuzzy_weights`` (49 rules, m = 2); also ``get_subscription_count()``.

Usage::

    python bench/rt_codec.py [--domain-id 211]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from _common import header

from dobc_ros.core.labels import state_labels, weight_labels


def best_us(fn: Callable[[], object], n: int = 3000, repeats: int = 5) -> float:
    """Fastest mean time per call [us] over ``repeats`` loops of ``n`` calls."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t) / n * 1e6)
    return min(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain-id", type=int, default=211)
    ap.add_argument("--calls", type=int, default=3000)
    a = ap.parse_args(argv)
    import rclpy
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from dobc_ros.messages import from_msg, to_msg
    from dobc_ros.ros.topics import LOOP_QOS
    from dobc_ros.ros.wire import JointStateCodec

    header("rt_codec: per-message cost, rclpy objects vs the template codec")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=a.domain_id)
    node = rclpy.create_node("rt_codec", context=context)
    print("| labels | publish(to_msg) [us] | publish(encode) [us] | from_msg(deserialize) [us] | decode [us] | get_subscription_count [us] |")
    print("|---|---|---|---|---|---|")
    for name, labels in [("state", state_labels(2, 2)), ("fuzzy_weights", ["W_norm"] + weight_labels(49, 2))]:
        pub = node.create_publisher(JointState, f"rt_codec_{name}", LOOP_QOS)
        node.create_subscription(JointState, f"rt_codec_{name}", lambda m: None, LOOP_QOS)
        codec = JointStateCodec(labels)
        v = np.random.default_rng(0).normal(size=len(labels))
        raw = bytes(serialize_message(to_msg(JointState(), v, labels, 5)))
        own = codec.encode(v, 5)
        row = [best_us(lambda: pub.publish(to_msg(JointState(), v, labels, 5)), a.calls),
               best_us(lambda: pub.publish(codec.encode(v, 5)), a.calls),
               best_us(lambda: from_msg(deserialize_message(raw, JointState), labels), a.calls),
               best_us(lambda: codec.decode(own), a.calls),
               best_us(pub.get_subscription_count, a.calls)]
        print(f"| {name} ({len(labels)}) | " + " | ".join(f"{x:.1f}" for x in row) + " |", flush=True)
    node.destroy_node()
    context.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
