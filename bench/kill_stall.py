"""Does SIGKILL of one DDS participant stall the others? Which transport does it?

Three processes in their own domain: a ``talker`` publishes ``a`` on a timer at
``--rate`` Hz (the plant's role) and subscribes ``b``; two ``peer`` processes
answer every ``a`` with a ``b`` (the other nodes' role), all with the loop's
message type and QoS (``LOOP_QOS``). After ``--before`` seconds one peer is
SIGKILLed; ``--restart-after`` seconds later a new peer is started in its place
(0: none), and the talker and the surviving peer go on for ``--after`` seconds
after the kill. The
talker records, per tick, its wall time and how long ``publish()`` took; the
survivor records when each ``a`` arrived. Reported per run: the largest tick
gap and the longest ``publish()`` before and after the kill, and the survivor's
largest receive gap after it. Run per Fast DDS transport
(``FASTDDS_BUILTIN_TRANSPORTS``: ``DEFAULT`` = shared memory + UDPv4, ``UDPv4``,
``SHM``). **But** with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (set here, as in every bench)
rmw_fastrtps configures the transports itself and the variable has no effect: the three runs are the
same configuration (``bench/results/fastdds_transport_env_check.txt``); the option is kept so that the
earlier results can be re-run as they were.

Usage::

    python bench/kill_stall.py --repeats 5 --restart-after 1.5 --transports DEFAULT UDPv4 SHM --json bench/results/kill_stall.json
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from _common import Procs, header, ros_env, wait_for


def talker(rate: float, out: Path) -> None:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from dobc_ros.core.labels import state_labels
    from dobc_ros.messages import to_msg
    from dobc_ros.nodes.common import LOOP_QOS

    labels = state_labels(2, 2)
    rclpy.init()
    node = Node("talker")
    pub = node.create_publisher(JointState, "a", LOOP_QOS)
    ticks: list[tuple[float, float]] = []
    answers = [0]
    node.create_subscription(JointState, "b", lambda _m: answers.__setitem__(0, answers[0] + 1), LOOP_QOS)

    def tick() -> None:
        if pub.get_subscription_count() < 2 and not ticks:
            return
        t0 = time.perf_counter()
        pub.publish(to_msg(JointState(), [0.1, 0.2, 0.3, 0.4], labels, len(ticks)))
        ticks.append((time.time(), time.perf_counter() - t0))
        if len(ticks) == 1:
            print("talker started", flush=True)

    node.create_timer(1.0 / rate, tick)
    spin_until_interrupted(node, lambda: out.write_text(json.dumps({"ticks": ticks, "answers": answers[0]})))


def peer(out: Path | None) -> None:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from dobc_ros.nodes.common import LOOP_QOS

    rclpy.init()
    node = Node("peer")
    pub = node.create_publisher(JointState, "b", LOOP_QOS)
    got: list[float] = []

    def on_a(msg: JointState) -> None:
        got.append(time.time())
        pub.publish(msg)

    node.create_subscription(JointState, "a", on_a, LOOP_QOS)
    spin_until_interrupted(node, lambda: out is not None and out.write_text(json.dumps({"got": got})))


def spin_until_interrupted(node: Any, at_exit: Callable[[], object]) -> None:
    """Spin ``node`` until SIGINT; then ``at_exit()`` and shut down."""
    import rclpy

    from dobc_ros.nodes.common import make_executor, spin_until

    ex = make_executor()
    ex.add_node(node)
    try:
        spin_until(ex, rclpy.task.Future())
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        at_exit()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def one_run(transport: str, domain: int, args: argparse.Namespace, work: Path) -> dict[str, float]:
    env = ros_env(domain)
    env["FASTDDS_BUILTIN_TRANSPORTS"] = transport
    me = [sys.executable, str(Path(__file__).resolve())]
    with Procs(env, work) as procs:
        procs.start("talker", [*me, "talker", "--rate", str(args.rate), "--out", str(work / "talker.json")])
        procs.start("survivor", [*me, "peer", "--out", str(work / "survivor.json")])
        victim = procs.start("victim", [*me, "peer"])
        if not wait_for(lambda: "talker started" in procs.log("talker"), 30):
            raise RuntimeError("talker never found both peers:\n" + procs.log("talker"))
        time.sleep(args.before)
        t_kill = time.time()
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(10)
        if args.restart_after > 0:
            time.sleep(args.restart_after)
            procs.start("victim2", [*me, "peer"])
            time.sleep(args.after - args.restart_after)
        else:
            time.sleep(args.after)
        procs.stop("talker")
        procs.stop("survivor")
    ticks = json.loads((work / "talker.json").read_text())["ticks"]
    got = json.loads((work / "survivor.json").read_text())["got"]
    T = 1.0 / args.rate

    def gap(times: list[float], lo: float, hi: float) -> float:
        ts = [t for t in times if lo <= t <= hi]
        return max((b - a for a, b in zip(ts, ts[1:])), default=float("nan"))

    def longest_publish(lo: float, hi: float) -> float:
        return max((d for t, d in ticks if lo <= t <= hi), default=float("nan"))

    tt = [t for t, _ in ticks]
    after_end = t_kill + args.after
    return {
        "tick_gap_before_ms": 1e3 * gap(tt, t_kill - args.before + 1.0, t_kill),
        "tick_gap_after_ms": 1e3 * gap(tt, t_kill, after_end),
        "publish_max_before_ms": 1e3 * longest_publish(t_kill - args.before + 1.0, t_kill),
        "publish_max_after_ms": 1e3 * longest_publish(t_kill, after_end),
        "survivor_gap_after_ms": 1e3 * gap(got, t_kill, after_end),
        "ticks_after_per_period": sum(1 for t in tt if t_kill <= t <= after_end) / (args.after / T),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="stall of DDS peers after one participant's SIGKILL, per transport")
    ap.add_argument("role", nargs="?", choices=("talker", "peer"), help="(internal) run one process")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--before", type=float, default=3.0, help="seconds of run before the kill")
    ap.add_argument("--after", type=float, default=4.0, help="seconds of run after the kill")
    ap.add_argument("--restart-after", type=float, default=1.5, help="seconds after the kill to start a new peer (0: none)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--transports", nargs="+", default=["DEFAULT", "UDPv4", "SHM"])
    ap.add_argument("--domain-id", type=int, default=221)
    ap.add_argument("--work", type=Path, default=Path("/tmp/dobc_kill_stall"))
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    if a.role == "talker":
        talker(a.rate, a.out)
        return 0
    if a.role == "peer":
        peer(a.out)
        return 0
    header(f"SIGKILL of one of three participants at {a.rate:g} Hz, {a.repeats} repeats per transport")
    rows: dict[str, list[dict[str, float]]] = {}
    keys = ("tick_gap_before_ms", "tick_gap_after_ms", "publish_max_before_ms", "publish_max_after_ms",
            "survivor_gap_after_ms", "ticks_after_per_period")
    print(f"{'transport':<9} {'run':>3} " + " ".join(f"{k:>22}" for k in keys))
    for r in range(a.repeats):
        for tr in a.transports:  # interleaved: the transports see the same machine load
            row = one_run(tr, a.domain_id, a, a.work / f"{tr}_{r}")
            rows.setdefault(tr, []).append(row)
            print(f"{tr:<9} {r:>3} " + " ".join(f"{row[k]:>22.2f}" for k in keys), flush=True)
    print("\nmedian / max over runs of the largest tick gap after the kill [ms]:")
    for tr, rs in rows.items():
        g = sorted(x["tick_gap_after_ms"] for x in rs)
        print(f"  {tr:<9} median {g[len(g) // 2]:8.1f}  max {g[-1]:8.1f}  (period {1e3 / a.rate:.1f} ms)")
    if a.json:
        a.json.write_text(json.dumps({"rate": a.rate, "runs": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
