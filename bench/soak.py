"""Soak: the four nodes in real time at 200 Hz (arm plant) for a long run; memory, deadline misses, input ages.

``python bench/soak.py --duration 600 [--out soak.json]`` (>= 10 minutes; not in CI). CI runs the same
:func:`run` and :func:`check` for 60 s (test/test_faults_live.py::test_soak_60_seconds).

Every node's RSS is read from /proc/<pid>/status every 2 s; every node's /diagnostics (ticks,
deadline_misses, age_max_*_ms) is recorded as it arrives. The checks, the same for any duration:

* memory: RSS growth per node after a warm-up (the first 20 s, or 10 % of the run) <= GROWTH_MB;
* misses: no trend, the deadline misses per tick in the last quarter <= 2x those of the first quarter + 1 %,
  each quarter's figure the median over its /diagnostics intervals (~1 s): a burst of load from elsewhere on
  the machine that is shorter than half a quarter does not move it, a trend does. (The quarter means are
  reported too; a CI run of the 60 s soak failed on them once, 0.008 -> 0.047 misses per tick on the plant,
  from a burst in the last 15 s.)
* ages: the largest input age any node saw <= AGE_LIMIT_S (the loop never starved), and every node ticked.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "config" / "manipulator.yaml"
NODES = ("plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller", "reference_generator")
RATE = 200.0
GROWTH_MB = 5.0
AGE_LIMIT_S = 1.0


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


def summarise(duration: float, t0: float, rss: list, diag: list, died: dict) -> dict[str, Any]:
    warm = max(20.0, 0.1 * duration)
    summary: dict[str, Any] = {"duration_s": duration, "warmup_s": warm, "died": died, "nodes": {}}
    for name in NODES:
        series = [(t, r[name]) for t, r in rss if r.get(name) is not None]
        after = [v for t, v in series if t >= warm]
        node: dict[str, Any] = {"rss_start_mb": after[0] if after else None, "rss_end_mb": after[-1] if after else None,
                                "rss_growth_mb": (max(after[-3:]) - min(after[:3])) if len(after) >= 6 else None}
        d = [(t - t0, v) for t, n, v in diag if n == f"/dobc/{name}" and "ticks" in v]
        if d:
            span = [(t, int(v["ticks"]), int(v["deadline_misses"])) for t, v in d if t >= warm]
            if len(span) >= 8:
                q = len(span) // 4
                first = (span[q][1] - span[0][1], span[q][2] - span[0][2])
                last = (span[-1][1] - span[-1 - q][1], span[-1][2] - span[-1 - q][2])
                node["misses_per_tick_first_quarter"] = first[1] / max(first[0], 1)
                node["misses_per_tick_last_quarter"] = last[1] / max(last[0], 1)
                # per /diagnostics interval (~1 s): the median of each quarter, which a burst of load shorter than
                # half a quarter does not move and a trend does (the check uses these)
                rates = [(b[2] - a[2]) / max(b[1] - a[1], 1) for a, b in zip(span, span[1:])]
                node["median_misses_per_tick_first_quarter"] = statistics.median(rates[:q])
                node["median_misses_per_tick_last_quarter"] = statistics.median(rates[-q:])
            node["ticks"] = int(d[-1][1]["ticks"])
            node["deadline_misses"] = int(d[-1][1]["deadline_misses"])
            ages = [float(x) for _, v in d for k, x in v.items() if k.startswith("age_max_")]
            node["largest_input_age_s"] = max(ages) / 1e3 if ages else None
            node["status_changes"] = int(d[-1][1].get("status_changes", "0"))
        summary["nodes"][name] = node
    return {"summary": summary, "rss": rss, "diag_count": len(diag)}


def check(report: dict[str, Any]) -> list[str]:
    """What violates the soak's goals (empty if none)."""
    s = report["summary"]
    problems = [f"{n} died (code {c})" for n, c in s["died"].items()]
    for name, n in s["nodes"].items():
        if n.get("rss_growth_mb") is None:
            problems.append(f"{name}: no memory samples after the warm-up")
        elif n["rss_growth_mb"] > GROWTH_MB:
            problems.append(f"{name}: RSS grew {n['rss_growth_mb']:.1f} MB (> {GROWTH_MB} MB)")
        if name == "reference_generator":
            continue  # no loop timing of its own
        if "ticks" not in n or n["ticks"] < 0.25 * RATE * s["duration_s"]:
            problems.append(f"{name}: only {n.get('ticks')} ticks")
        first, last = n.get("median_misses_per_tick_first_quarter"), n.get("median_misses_per_tick_last_quarter")
        if first is None or last is None:
            problems.append(f"{name}: too few /diagnostics to see a trend in deadline misses")
        elif last > 2 * first + 0.01:
            problems.append(f"{name}: deadline misses per tick (median of 1 s intervals) went from {first:.3f} to {last:.3f}")
        age = n.get("largest_input_age_s")
        if age is None or age > AGE_LIMIT_S:
            problems.append(f"{name}: largest input age {age} s (> {AGE_LIMIT_S} s)")
    return problems


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=600.0, help="seconds (default 600)")
    p.add_argument("--out", help="write the full report (JSON) here")
    p.add_argument("--domain-id", type=int, default=211)
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="dobc-soak-") as tmp:
        report = run(a.duration, Path(tmp), a.domain_id)
    if a.out:
        Path(a.out).write_text(json.dumps(report, indent=1))
    print(json.dumps(report["summary"], indent=1))
    problems = check(report)
    for line in problems:
        print(f"soak: {line}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
