"""A small in-test subscriber that collects every loop topic into dobc-sim's CSV columns.

Run as ``python test/collector.py OUT.csv SECONDS N_SUBSCRIBER_TOPICS`` in the
test's domain; it exits after the plant's last sample or the timeout.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from dobc_ros.core.records import write_csv
from dobc_ros.core.simulate import csv_columns
from dobc_ros.messages import stamp_to_ns

TOPICS = ["state", "reference", "tracking_error", "command", "applied_input", "virtual_control", "disturbance_estimate", "fuzzy_weights"]


def main() -> int:
    out, seconds = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("collector", namespace="/dobc")
    got: dict[str, dict[int, list[float]]] = {t: {} for t in TOPICS}
    # keep-all: a collector slowed down by a loaded machine never loses a sample it has not taken yet
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL, depth=1000)
    # raw: a take costs a few us, so the collector keeps up with any lockstep rate (the reader's queue is bounded
    # too); the messages are deserialised by rclpy after the run
    raws: dict[str, list[bytes]] = {t: [] for t in TOPICS}
    subs = {t: node.create_subscription(JointState, t, raws[t].append, qos, raw=True) for t in TOPICS}
    print("collector ready", flush=True)
    end = time.monotonic() + seconds
    last_change, last_count = time.monotonic(), 0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)  # waits for the next message (and keeps the graph served)
        # then empties every reader's queue directly: far faster than one executor callback per message, so a
        # collector that was descheduled catches up with any lockstep rate
        for t, sub in subs.items():
            with sub.handle:
                while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                    raws[t].append(taken[0])
        c = len(raws["applied_input"])
        if c != last_count:
            last_change, last_count = time.monotonic(), c
        elif c and time.monotonic() - last_change > 1.5:
            break
    for t, msgs in raws.items():
        for raw in msgs:
            m = deserialize_message(raw, JointState)
            got[t][stamp_to_ns(m.header.stamp)] = list(m.position)
    stamps = sorted(set.intersection(*(set(v) for v in got.values())))
    print({t: (len(v), min(v) if v else None) for t, v in got.items()}, flush=True)
    rows = []
    for s in stamps:
        x = got["state"][s]
        m = len(got["command"][s])
        rows.append([s * 1e-9] + x + got["reference"][s][:m] + got["tracking_error"][s][:m] + got["command"][s]
                    + got["applied_input"][s] + got["virtual_control"][s] + got["disturbance_estimate"][s] + [got["fuzzy_weights"][s][0]])
    n = len(got["state"][stamps[0]]) // m if stamps else 2
    write_csv(out, csv_columns(n, m) if stamps else [], np.array(rows))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
