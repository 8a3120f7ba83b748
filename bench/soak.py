"""Soak: the four nodes in real time at 200 Hz (arm plant) for a long run; memory, deadline misses, input ages.

``python bench/soak.py --duration 600 [--out soak.json]`` (>= 10 minutes; not in CI) exits 1 if any check of
:func:`dobc_ros.soak_check.check` fails, the trend in deadline misses included. CI runs the same program for 60 s
with ``--floors-only`` (test/test_faults_live.py::test_soak_60_seconds): memory, deaths, ticks and input ages are
asserted there, and the trend, which 60 s on a shared machine cannot separate from the host's noise, is printed
but not judged.

Every node's RSS is read from /proc/<pid>/status every 2 s; every node's /diagnostics (ticks,
deadline_misses, age_max_*_ms) is recorded as it arrives. The checks and their limits are those of
:mod:`dobc_ros.soak_check`.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from _common import header

from dobc_ros.soak_check import NODES, RATE, check, miss_trend, summarise

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "config" / "manipulator.yaml"


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def run(duration: float, workdir: Path, domain_id: int = 211) -> dict[str, Any]:
    """Run the loop for ``duration`` s; return the samples and a summary."""
    import yaml

    workdir.mkdir(parents=True, exist_ok=True)
    ov = workdir / "soak_overlay.yaml"
    ov.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"control_rate": RATE, "time_mode": "realtime"}}}))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    procs: dict[str, subprocess.Popen[bytes]] = {}
    diag: list[tuple[float, str, dict[str, str]]] = []
    rss: list[tuple[float, dict[str, float | None]]] = []
    stop = threading.Event()

    def listen() -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        node = rclpy.create_node("soak_listener", context=ctx)
        node.create_subscription(DiagnosticArray, "/diagnostics", lambda a: diag.extend(
            (time.time(), s.name, {kv.key: kv.value for kv in s.values}) for s in a.status),
            QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10))
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.1)
        node.destroy_node()
        rclpy.shutdown(context=ctx)

    listener = threading.Thread(target=listen)
    listener.start()
    try:
        for name in NODES:
            log = open(workdir / f"soak_{name}.log", "w")
            procs[name] = subprocess.Popen([sys.executable, "-m", f"dobc_ros.nodes.{name}", "--ros-args", "-r", "__ns:=/dobc",
                                            "--params-file", str(ARM), "--params-file", str(ov)],
                                           env=env, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True)
        t0 = time.time()
        while time.time() - t0 < duration:
            rss.append((time.time() - t0, {n: rss_mb(p.pid) for n, p in procs.items()}))
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead:
                break
            time.sleep(2.0)
        died = {n: p.poll() for n, p in procs.items() if p.poll() is not None}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
        stop.set()
        listener.join(10)
    return summarise(duration, t0, rss, diag, died)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=600.0, help="seconds (default 600)")
    p.add_argument("--out", help="write the full report (JSON) here")
    p.add_argument("--domain-id", type=int, default=211)
    p.add_argument("--floors-only", action="store_true",
                   help="judge memory, deaths, ticks and input ages, not the trend in deadline misses (the 60 s CI run)")
    a = p.parse_args(argv)
    header(f"soak: {a.duration:g} s of the four nodes at {RATE:g} Hz")
    with tempfile.TemporaryDirectory(prefix="dobc-soak-") as tmp:
        report = run(a.duration, Path(tmp), a.domain_id)
    if a.out:
        Path(a.out).write_text(json.dumps(report, indent=1))
    print(json.dumps(report["summary"], indent=1))
    problems = check(report, trend=not a.floors_only)
    for line in problems:
        print(f"soak: {line}", file=sys.stderr)
    if a.floors_only:
        for name, node in report["summary"]["nodes"].items():
            for line in miss_trend(name, node) if name != "reference_generator" else []:
                print(f"soak (not judged in a run this short): {line}", file=sys.stderr)
    print("soak:", "FAIL" if problems else "pass", f"(load average {os.getloadavg()[0]:.1f})")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
