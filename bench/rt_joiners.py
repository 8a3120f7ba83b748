"""Joiners: tools joining and leaving a running real-time loop (issue 15, goal 3).

Each repeat runs ``dobc-launch --mode realtime [--composed]`` twice, in an order that alternates between
repeats: once undisturbed, once while ``--joins`` tools join and leave one after the other (cycling through
``msg-tools topic echo <ns>/state``, ``msg-tools topic hz <ns>/state``, ``msg-tools bag record -a`` and a
plain rclpy subscriber of ``<ns>/state``; each lives ``--life`` seconds, then gets SIGINT). The loop is
watched from outside as in bench/rt_external.py (ticks seen, answered, latency, tracking RMS against
``dobc-sim --mode sampled``), plus:

* **watchdog trips**: node log lines of a status change to a degraded status (``status: no ...``,
  ``... stale ...``, ``... missing ...``) inside the joined window (from the first join to the plant's
  ``stop_time``), and ``/diagnostics`` ``stale_since_*`` values set inside that window;
* **divergence**: the run's exit code (3 = DIVERGED) and the RMS ratio;
* **extra missed ticks**: ticks seen without joiners minus with joiners, per repeat pair [percentage points].

A joiner starts a Python process (imports, then DDS discovery of the whole graph), so on a 2-core machine its
start-up CPU competes with the loop too: the figure is what a user who runs these tools sees.

Usage::

    python bench/rt_joiners.py [--layout composed] [--rate 200] [--duration 20] [--joins 10] [--repeats 3]
        [--json bench/results/rt_joiners.json]
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import CONFIG, config_with, header, ros_env
from rt_external import Observer, figures, run_once

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.simulate import simulate
from dobc_ros.launch_table import TRANSPORTS
from dobc_ros.launcher import transport_env
from dobc_ros.procs import end_process

MSG_TOOLS = str(Path(sys.executable).parent / "msg-tools")
TRIP = re.compile(r"status: (no |.*stale|.*missing)")
_STAMP = re.compile(r"\[(\d+\.\d+)\]")
#: a plain rclpy subscriber (the default reliable keep-last-10 QoS), spun until SIGINT
PLAIN_SUBSCRIBER = (
    "import sys, rclpy\n"
    "from sensor_msgs.msg import JointState\n"
    "rclpy.init()\n"
    "node = rclpy.create_node('plain_joiner')\n"
    "got = []\n"
    "def on(m):\n    if not got:\n        print('received', flush=True)\n    got.append(1)\n"
    "node.create_subscription(JointState, sys.argv[1], on, 10)\n"
    "try:\n    rclpy.spin(node)\n"
    "except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):\n    pass\n")
KINDS = ("echo", "hz", "bag", "rclpy")


def joiner_cmd(kind: str, ns: str, workdir: Path, i: int) -> list[str]:
    """Command line of one joiner."""
    if kind == "echo":
        return [MSG_TOOLS, "topic", "echo", f"{ns}/state"]
    if kind == "hz":
        return [MSG_TOOLS, "topic", "hz", f"{ns}/state"]
    if kind == "bag":
        return [MSG_TOOLS, "bag", "record", "-a", "-o", str(workdir / f"bag{i}")]
    return [sys.executable, "-c", PLAIN_SUBSCRIBER, f"{ns}/state"]


class Joiners:
    """Starts joiner ``i`` at ``start + i * every`` and ends it (SIGINT, by PID) ``life`` seconds later."""

    def __init__(self, env: dict[str, str], workdir: Path, joins: int, start: float, every: float, life: float,
                 kinds: tuple[str, ...] = KINDS, ns: str = "/dobc") -> None:
        self.env, self.workdir, self.ns = env, workdir, ns
        self.plan = [(start + i * every, kinds[i % len(kinds)]) for i in range(joins)]
        self.life = life
        self.running: list[tuple[float, subprocess.Popen[bytes]]] = []
        self.started: list[tuple[float, str]] = []  # (wall time, kind)
        self.exit_codes: list[int | None] = []

    def __call__(self, elapsed: float) -> None:
        while self.plan and elapsed >= self.plan[0][0]:
            _, kind = self.plan.pop(0)
            i = len(self.started)
            # SCHED_OTHER whatever this process runs at (with --chrt the observer runs SCHED_FIFO): a user's tool
            with open(self.workdir / f"joiner{i}.out", "wb") as out:
                p = subprocess.Popen(["chrt", "-o", "0", *joiner_cmd(kind, self.ns, self.workdir, i)], env=self.env, stdout=out,
                                     stderr=subprocess.STDOUT, start_new_session=True)
            self.running.append((elapsed + self.life, p))
            self.started.append((time.time(), kind))
        for due, p in list(self.running):
            if elapsed >= due:
                self._end(p)
                self.running.remove((due, p))

    def _end(self, p: subprocess.Popen[bytes]) -> None:
        end_process(p, grace=10.0)
        self.exit_codes.append(p.returncode)

    def close(self) -> None:
        for _, p in self.running:
            self._end(p)
        self.running.clear()

    def received(self) -> list[bool]:
        """Per joiner: did it get a message before it left (echo/hz/plain: output; bag: a message in the bag)?"""
        out = []
        for i, (_, kind) in enumerate(self.started):
            text = (self.workdir / f"joiner{i}.out").read_text(errors="replace")
            out.append(("position" in text) if kind == "echo" else ("average rate" in text) if kind == "hz"
                       else ("received" in text) if kind == "rclpy" else bool(re.search(r"wrote .*: [1-9]\d* messages", text)))
        return out


def trips(logdir: Path, since: float, until: float) -> list[str]:
    """Degraded-status log lines of every node log in ``logdir`` stamped in ``[since, until)``."""
    out = []
    for log in sorted(logdir.glob("*.log")):
        for line in log.read_text(errors="replace").splitlines():
            m = _STAMP.search(line)
            if m and TRIP.search(line) and since <= float(m.group(1)) < until:
                out.append(f"{log.stem}: {line[:160]}")
    return out


def stop_time(logdir: Path) -> float:
    """Log stamp of the plant's ``stop_time reached`` (inf if not found)."""
    for log in logdir.glob("*.log"):
        for line in log.read_text(errors="replace").splitlines():
            m = _STAMP.search(line)
            if m and "stop_time reached" in line:
                return float(m.group(1))
    return float("inf")


class StaleWatch:
    """``stale_since_*`` values of /diagnostics (on the observer's node), with the wall time they name."""

    def __init__(self, obs: Observer) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from dobc_ros.ros.topics import DIAGNOSTICS_QOS

        self.seen: set[tuple[str, str, float]] = set()
        obs.node.create_subscription(DiagnosticArray, "/diagnostics", self._on, DIAGNOSTICS_QOS)

    def _on(self, msg: Any) -> None:
        for st in msg.status:
            for kv in st.values:
                if kv.key.startswith("stale_since_") and kv.value not in ("-", ""):
                    self.seen.add((st.name, kv.key, float(kv.value)))

    def inside(self, since: float, until: float) -> list[tuple[str, str, float]]:
        return sorted(s for s in self.seen if since <= s[2] < until)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--layout", choices=["composed", "processes"], default="composed")
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--joins", type=int, default=10)
    ap.add_argument("--first-join", type=float, default=4.0, help="s after dobc-launch started")
    ap.add_argument("--life", type=float, default=4.0,
                    help="s each joiner lives (on a loaded machine a Python tool needs ~1-2 s to import and discover)")
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--transient", type=float, default=2.0)
    ap.add_argument("--max-extra-miss", type=float, default=None,
                    help="exit 1 if the median extra missed ticks exceed this [percentage points] (the goal: 0.5)")
    ap.add_argument("--chrt", type=int, default=0, metavar="PRIO",
                    help="run the loop (and the observer) SCHED_FIFO at PRIO, as rt_external's chrt= variant; joiners stay SCHED_OTHER")
    ap.add_argument("--no-baseline", action="store_true", help="only the runs with joiners (the live test)")
    ap.add_argument("--tree", help="another source tree first on PYTHONPATH (as rt_external's tree= variant)")
    ap.add_argument("--transport", choices=TRANSPORTS, default="default",
                    help="dobc-launch --transport of the loop's nodes (as rt_external's transport= variant)")
    ap.add_argument("--joiner-transport", choices=TRANSPORTS, default="default",
                    help="the joiners' DDS transports (default: Fast DDS's, as a user's ros2 topic echo has)")
    ap.add_argument("--domain-id", type=int, default=213)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    header(f"rt_joiners: {a.layout} at {a.rate:g} Hz{f', SCHED_FIFO {a.chrt}' if a.chrt else ''}, {a.duration:g} s per run, {a.joins} joins ({a.kinds}), {a.repeats} repeats, "
           f"transport {a.transport} (joiners: {a.joiner_transport})")
    obs = Observer(a.domain_id)
    watch = StaleWatch(obs)
    env_extra = ({"chrt": str(a.chrt)} if a.chrt else {}) | ({"tree": a.tree} if a.tree else {}) \
        | ({"transport": a.transport} if a.transport != "default" else {})
    joiner_env = transport_env(ros_env(a.domain_id), a.joiner_transport, network=False)
    every = max(1.0, (a.duration - a.first_join - 1.0) / max(a.joins, 1))
    runs: dict[str, list[dict[str, Any]]] = {"without": [], "with": []}
    try:
        with tempfile.TemporaryDirectory(prefix="dobc-bench-join-") as tmp:
            cfg = config_with(a.config, Path(tmp) / "rate.yaml", control_rate=float(a.rate))
            values = validate(load_params_file(cfg))[0]
            sim = simulate(values, "sampled", a.duration)
            e = sim.column("e")[sim.data[:, 0] >= a.transient]
            sim_rms = np.sqrt(np.mean(e ** 2, axis=0))
            for rep in range(a.repeats):
                order = ("without", "with") if rep % 2 == 0 else ("with", "without")
                for kind in (("with",) if a.no_baseline else order):
                    logdir = Path(tmp) / f"log-{kind}-{rep}"
                    joiners = Joiners(joiner_env, Path(tmp), a.joins if kind == "with" else 0, a.first_join, every, a.life,
                                      tuple(a.kinds))
                    watch.seen.clear()
                    t_start = time.time()
                    try:
                        r = run_once(obs, cfg, a.duration, a.domain_id, a.layout == "composed",
                                     env_extra, logdir, during=joiners)
                    finally:
                        joiners.close()
                    r.update(figures(obs, values, a.duration, a.transient, sim_rms, r["code"] == 0))
                    since = joiners.started[0][0] if joiners.started else t_start + a.first_join
                    until = stop_time(logdir)
                    r.update(trips=trips(logdir, since, until), stale=watch.inside(since, until), joins=joiners.started,
                             joiner_exit=joiners.exit_codes, window=[since, until],
                             joiner_received=joiners.received())
                    runs[kind].append(r)
                    lat = r["latency_ms"]
                    print(f"repeat {rep + 1} {kind} joiners: exit {r['code']}, ticks seen {100 * r['ticks_seen']:.2f} %, "
                          f"answered {100 * r['answered']:.2f} %, p50/p99 {lat['p50']:.3f}/{lat['p99']:.3f} ms, RMS ratio "
                          f"{r['rms_ratio']:.3f}, trips {len(r['trips'])}, stale_since in window {len(r['stale'])}, "
                          f"joins {len(joiners.started)} (exit codes {joiners.exit_codes}, received {sum(r['joiner_received'])}), load {r['load'][0]:.1f}-{r['load'][1]:.1f}",
                          flush=True)
                    for t in r["trips"][:5]:
                        m = _STAMP.search(t)
                        print(f"    t - first join = {float(m.group(1)) - since if m else float('nan'):.3f} s, "
                              f"stop in {until - float(m.group(1)) if m else float('nan'):.3f} s:", t, flush=True)
    finally:
        obs.close()
    runs = {k: v for k, v in runs.items() if v}
    extra = [100.0 * (w["ticks_seen"] - j["ticks_seen"]) for w, j in zip(runs.get("without", []), runs["with"])]
    extra_ans = [100.0 * (w["answered"] - j["answered"]) for w, j in zip(runs.get("without", []), runs["with"])]
    print("\n| joiners | runs (exit 0) | ticks seen [%] min / med / max | answered [%] | p99 [ms] med | RMS / sampled med | "
          "watchdog trips per run | stale_since set per run | load min / max |")
    print("|---|---|---|---|---|---|---|---|---|")
    for kind, rows in runs.items():
        def mmm(vals: list[float]) -> str:
            return " / ".join(f"{v:.2f}" for v in (min(vals), statistics.median(vals), max(vals)))
        loads = [x for r in rows for x in r["load"]]
        print(f"| {kind} | {len(rows)} ({sum(r['code'] == 0 for r in rows)}) | {mmm([100 * r['ticks_seen'] for r in rows])} | "
              f"{mmm([100 * r['answered'] for r in rows])} | {statistics.median(r['latency_ms']['p99'] for r in rows):.3f} | "
              f"{statistics.median(r['rms_ratio'] for r in rows):.3f} | {[len(r['trips']) for r in rows]} | "
              f"{[len(r['stale']) for r in rows]} | {min(loads):.1f} / {max(loads):.1f} |")
    med_extra = statistics.median(extra) if extra else float("nan")
    print(f"\nextra missed ticks with joiners (without - with, per repeat) [percentage points]: {[round(x, 3) for x in extra]}, "
          f"median {med_extra:.3f}; extra unanswered: {[round(x, 3) for x in extra_ans]}")
    if a.json:
        for rows in runs.values():
            for r in rows:
                r.pop("tail", None)
        a.json.write_text(json.dumps(dict(runs=runs, extra_missed_pp=extra, extra_unanswered_pp=extra_ans,
                                          sim_rms=sim_rms.tolist(), argv=sys.argv[1:]), indent=1, default=str))
    if a.max_extra_miss is not None and med_extra > a.max_extra_miss:
        print(f"median extra missed ticks {med_extra:.3f} pp > {a.max_extra_miss:g}: goal not met", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
