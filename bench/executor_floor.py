"""The executor's floor: CPU per sample of rclpy alone carrying the composed loop's messages, beside the composed loop.

Issue 15 asks for 2 kHz composed, "or the profile that shows why not". py-spy attributes most of the composed
process's busy samples (four nodes, one EventsExecutor thread) to rclpy's C++ executor (``spin_until`` as the
innermost Python frame), which would make rclpy the limit. This bench measures it directly: how much of the main
thread's CPU per sample rclpy and Fast DDS need for the *same message graph* with callbacks that do nothing but
pass bytes on (measured: a sixth of the composed loop's; the rest is the nodes' own Python, docs/PERFORMANCE.md,
"The executor's floor"):

* ``floor``: one process (``python bench/executor_floor.py child``), four plain rclpy nodes on the nodes'
  executor (:func:`dobc_ros.ros.executor.make_executor`, the EventsExecutor) and QoS (``LOOP_QOS``, raw
  subscriptions, pre-serialised ``sensor_msgs/JointState`` of the loop's sizes), wired as the loop is: a
  steady-clock timer at the rate publishes ``state`` (to three subscribers); on ``state`` one node publishes
  ``reference`` and one ``disturbance_estimate``; the controller node, once it has the three of a tick,
  publishes ``command`` (to the plant node) and ``virtual_control`` (to the observer node); two more timers at
  the rate (the watchdogs) do nothing. Each callback is a few Python lines: that, the executor's dispatch and
  the middleware are what is left.
* ``composed``: ``dobc-launch --mode realtime --composed`` on ``--config`` at the rate (the loop itself);
  ``--tree DIR`` adds ``composed@tree``, the same with another source tree first on PYTHONPATH.

Both run under ``chrt -f PRIO`` when ``--chrt`` is given, interleaved, ``--repeats`` times, the order reversed
every other repeat. From outside each
process (``/proc/PID/task/*/stat``, over a ``--window`` s window after ``--settle`` s), the CPU of its main
thread and of all its other threads, per nominal sample [us]; and the main thread's share of one period.

``--perf`` also samples each process's main thread over the same window with Linux ``perf record -e cpu-clock``
(a software clock: no hardware counters needed, none exist in this KVM guest; the process is not stopped, unlike
py-spy's native mode) and splits its CPU per sample by the library the sampled instruction was in
(:func:`_common.library_group`: the Python interpreter, numpy, ROS 2 + Fast DDS, the C/C++ runtime, the kernel).

Usage::

    python bench/executor_floor.py [--rate 1000] [--repeats 3] [--chrt 20] [--haltpoll NS] [--tree DIR] [--perf] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from _common import CONFIG, LIBRARY_GROUPS, PERF_HZ, config_with, cpu_seconds, cpu_ticks, guest_halt_poll, header, perf_record, perf_split, ros_env, steal_pct

#: the loop's messages: topic -> number of JointState values (the Section 5 plant, n = 2 outputs, m = 2 inputs)
SIZES = {"state": 4, "reference": 6, "disturbance_estimate": 2, "command": 2, "virtual_control": 2}


def child(rate: float, seconds: float) -> int:
    """The floor process: four plain nodes passing pre-serialised messages along the loop's graph."""
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.serialization import serialize_message
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    from dobc_ros.ros.executor import make_executor, plain_callback, spin_until
    from dobc_ros.ros.topics import LOOP_QOS

    rclpy.init()
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    payload = {t: serialize_message(JointState(name=[f"{t}_{i}" for i in range(k)], position=[0.0] * k))
               for t, k in SIZES.items()}
    nodes = {n: rclpy.create_node(n, namespace="/floor") for n in ("plant", "observer", "reference", "controller")}
    pubs = {t: nodes[n].create_publisher(JointState, t, LOOP_QOS) for t, n in
            (("state", "plant"), ("reference", "reference"), ("disturbance_estimate", "observer"),
             ("command", "controller"), ("virtual_control", "controller"))}
    got: dict[str, int] = {}
    counts = {"ticks": 0, "commands": 0}

    def tick() -> None:
        counts["ticks"] += 1
        pubs["state"].publish(payload["state"])

    def on_state_ref(_: bytes) -> None:
        pubs["reference"].publish(payload["reference"])

    def on_state_obs(_: bytes) -> None:
        pubs["disturbance_estimate"].publish(payload["disturbance_estimate"])

    def controller_input(topic: str) -> None:
        got[topic] = counts["ticks"]
        if len(got) == 3 and len(set(got.values())) == 1:
            got.clear()
            counts["commands"] += 1
            pubs["command"].publish(payload["command"])
            pubs["virtual_control"].publish(payload["virtual_control"])

    def nothing(_: bytes) -> None:
        pass

    def idle() -> None:
        pass

    sub = nodes["controller"].create_subscription
    for topic in ("state", "reference", "disturbance_estimate"):
        sub(JointState, topic, lambda _m, tp=topic: controller_input(tp), LOOP_QOS, raw=True)
    nodes["reference"].create_subscription(JointState, "state", on_state_ref, LOOP_QOS, raw=True)
    nodes["observer"].create_subscription(JointState, "state", on_state_obs, LOOP_QOS, raw=True)
    nodes["observer"].create_subscription(JointState, "virtual_control", nothing, LOOP_QOS, raw=True)
    nodes["plant"].create_subscription(JointState, "command", nothing, LOOP_QOS, raw=True)
    nodes["plant"].create_timer(1.0 / rate, plain_callback(tick), clock=steady)
    nodes["observer"].create_timer(1.0 / rate, plain_callback(idle), clock=steady)
    nodes["controller"].create_timer(1.0 / rate, plain_callback(idle), clock=steady)
    executor = make_executor()
    for node in nodes.values():
        executor.add_node(node)
    done: Future = Future()
    nodes["plant"].create_timer(seconds, plain_callback(lambda: done.set_result(True)), clock=steady)
    print("floor: spinning", flush=True)
    spin_until(executor, done)
    print(f"floor: {counts['ticks']} ticks, {counts['commands']} commands", flush=True)
    for node in nodes.values():
        node.destroy_node()
    rclpy.shutdown()
    return 0


def thread_cpu(pid: int) -> dict[int, float]:
    """CPU [s] of every thread of ``pid`` (utime + stime), by thread id."""
    try:
        tids = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        return {}
    return {tid: cpu_seconds(pid, tid) for tid in tids}


def measure(cmd: list[str], env: dict[str, str], find: str | None, settle: float, window: float, rate: float,
            perf_dir: Path | None = None) -> dict[str, Any]:
    """Run ``cmd``; after ``settle`` s, the CPU per nominal sample of its main thread and other threads over ``window`` s.
    ``find``: the measured process is the one whose command line matches this pattern (else ``cmd`` itself);
    ``perf_dir``: also ``perf record`` the main thread over the window (``perf_us``: us per sample by library group)."""
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(settle)
        pid = proc.pid
        if find is not None:
            found = subprocess.run(["pgrep", "-f", find], capture_output=True, text=True).stdout.split()
            pid = int(found[0]) if found else proc.pid
        data = perf_dir / f"perf-{pid}.data" if perf_dir is not None else None
        rec = perf_record(pid, data, window) if data is not None else None
        a, sa = thread_cpu(pid), cpu_ticks()
        time.sleep(window)
        b, sb = thread_cpu(pid), cpu_ticks()
        ended_early = proc.poll() is not None or pid not in b  # gone before the window's end: no figure
        if rec is not None:
            rec.wait(timeout=30)
        out = proc.communicate(timeout=120)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    d = {tid: b[tid] - a[tid] for tid in b if tid in a and b[tid] >= a[tid]}  # a thread gone in between reads as 0
    per_sample = 1e6 / (rate * window)
    main = d.get(pid, 0) * per_sample
    others = (sum(d.values()) - d.get(pid, 0)) * per_sample
    r = dict(main_us=main, other_us=others, main_share_of_period=main * rate * 1e-6, steal_pct=steal_pct(sa, sb),
             code=proc.returncode, tail=out.strip().splitlines()[-3:], ended_early=ended_early)
    if data is not None:
        samples = perf_split(data) if data.exists() else {}
        r["perf_samples"] = samples
        r["perf_us"] = {g: n / PERF_HZ * per_sample for g, n in samples.items()}  # each sample: 1/PERF_HZ s of CPU
    return r


def print_perf_table(rows: dict[str, list[dict[str, Any]]]) -> None:
    """``--perf``: the main thread's CPU per sample by library group, median over the repeats, per process."""
    groups = [g for g, _ in LIBRARY_GROUPS] + ["other"]
    print("\n| main thread, us/sample by library (perf, median of the repeats) | " + " | ".join(groups) + " | sum | /proc |")
    print("|---" * (len(groups) + 3) + "|")
    for name, rs in [(n, rs) for n, rs in rows.items() if rs]:
        med = {g: statistics.median(r.get("perf_us", {}).get(g, 0.0) for r in rs) for g in groups}
        total = statistics.median(sum(r.get("perf_us", {}).values()) for r in rs)
        print(f"| {name} | " + " | ".join(f"{med[g]:.0f}" for g in groups)
              + f" | {total:.0f} | {statistics.median(r['main_us'] for r in rs):.0f} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("role", nargs="?", default="parent", choices=("parent", "child"))
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=14.0, help="length of each run [s]")
    ap.add_argument("--settle", type=float, default=5.5, help="s after start before the window (start-up excluded)")
    ap.add_argument("--window", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chrt", type=int, default=0, metavar="PRIO")
    ap.add_argument("--haltpoll", type=int, default=None, metavar="NS", help="guest halt polling during the runs (root)")
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--domain-id", type=int, default=221)
    ap.add_argument("--tree", type=Path, help="also the composed loop of this source tree (first on PYTHONPATH): "
                    "'composed@tree', e.g. a git archive of another commit")
    ap.add_argument("--perf", action="store_true", help="split each main thread's CPU by library with Linux perf "
                    "(cpu-clock sampling; needs perf and root or perf_event_paranoid <= 1)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    if a.perf and shutil.which("perf") is None:
        print("executor_floor: --perf needs Linux perf on PATH (linux-perf / linux-tools)", file=sys.stderr)
        return 2
    if a.role == "child":
        return child(a.rate, a.seconds)
    header(f"executor_floor: {a.rate:g} Hz, {a.repeats} repeats, window {a.window:g} s after {a.settle:g} s"
           f"{f', SCHED_FIFO {a.chrt}' if a.chrt else ''}{f', halt polling {a.haltpoll} ns' if a.haltpoll else ''}")
    env = ros_env(a.domain_id)
    prefix = ["chrt", "-f", str(a.chrt)] if a.chrt else []
    rows: dict[str, list[dict[str, Any]]] = {"composed": [], "floor": []} | ({"composed@tree": []} if a.tree else {})
    with tempfile.TemporaryDirectory(prefix="dobc-bench-floor-") as tmp, guest_halt_poll(a.haltpoll):
        params = dict(control_rate=a.rate, realtime_trigger="sample")
        if a.rate > 1000:
            params["integration_step"] = 1.0 / a.rate
        cfg = config_with(a.config, Path(tmp) / "rate.yaml", **params)
        launch = str(Path(sys.executable).parent / "dobc-launch")
        composed = prefix + [launch, "--mode", "realtime", "--composed", "--duration", str(a.seconds),
                             "--domain-id", str(a.domain_id), "--quiet", "--config", str(cfg)]
        find = r"nodes/composed\.py|nodes\.composed"
        cmds = {"composed": (composed, find, env),
                "floor": (prefix + [sys.executable, __file__, "child", "--rate", str(a.rate), "--seconds", str(a.seconds)],
                          None, env)}
        if a.tree:
            tree_path = str(a.tree.resolve()) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
            cmds["composed@tree"] = (composed, find, env | {"PYTHONPATH": tree_path})
        for rep in range(a.repeats):
            # the order alternates between repeats: with a fixed order the variant run last, the tree's, came out
            # 5-10 % slower whatever its code (an A/A set, docs/PERFORMANCE.md, the clock-read re-measurement; its
            # place and its tree not separated): alternating takes out the place's part
            order = list(cmds) if rep % 2 == 0 else list(reversed(cmds))
            for name in order:
                cmd, pattern, run_env = cmds[name]
                r = measure(cmd, run_env, pattern, a.settle, a.window, a.rate, Path(tmp) if a.perf else None)
                rows[name].append(r)
                ticks = next((m.group(0) for line in r["tail"] for m in [re.search(r"\d+ (steps|ticks).*", line)] if m), "")
                if r["ended_early"]:
                    print(f"repeat {rep + 1} {name}: ended before the window's end (exit {r['code']}), not counted: "
                          f"{' / '.join(r['tail'])[-300:]}", flush=True)
                    continue
                print(f"repeat {rep + 1} {name}: main thread {r['main_us']:.0f} us/sample ({100 * r['main_share_of_period']:.0f} % "
                      f"of a period), other threads {r['other_us']:.0f} us/sample, steal {r['steal_pct']:.2f} %, exit {r['code']}; "
                      f"{ticks}", flush=True)
    print("\n| process | main thread [us/sample] min / median / max | other threads [us/sample] median | main thread, share of a period (median) |")
    print("|---|---|---|---|")
    whole = {name: [r for r in rs if not r["ended_early"]] for name, rs in rows.items()}  # the figures: whole windows only
    for name in [n for n, rs in whole.items() if not rs]:
        print(f"| {name} | no run lasted the window | | |")
    for name, rs in [(n, rs) for n, rs in whole.items() if rs]:
        m = sorted(r["main_us"] for r in rs)
        print(f"| {name} | {m[0]:.0f} / {statistics.median(m):.0f} / {m[-1]:.0f} | {statistics.median(r['other_us'] for r in rs):.0f} | "
              f"{100 * statistics.median(r['main_share_of_period'] for r in rs):.0f} % |")
    for name in [n for n in rows if n.startswith("composed")]:
        ratio = [c["main_us"] / f["main_us"] for c, f in zip(rows[name], rows["floor"])  # per repeat, both runs whole
                 if f["main_us"] > 0 and not (c["ended_early"] or f["ended_early"])]
        if ratio:
            print(f"\n{name} / floor, main thread, per repeat: {[round(x, 2) for x in ratio]}, median {statistics.median(ratio):.2f}")
    if a.perf:
        print_perf_table(whole)
    if a.json:
        a.json.write_text(json.dumps(dict(rows=rows, argv=sys.argv[1:]), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
