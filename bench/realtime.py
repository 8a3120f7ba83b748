"""Benchmark 3: the four-node suite in real time: deadline misses, jitter, sense-to-actuate latency, CPU.

For each rate, executor and trigger (``--rates 200 500 1000``, ``--executors single events``, ``--triggers sample timer``)
and repeat, the nodes run ``time_mode: realtime`` for ``--duration`` seconds
(``dobc-launch``'s :class:`~dobc_ros.launcher.Launch`) while this process
listens to ``/diagnostics`` and keeps each node's newest status. Reported:

* deadline misses per node, as a rate: ``misses / (ticks + misses)`` inside the
  measured window (:class:`dobc_ros.nodes.common.LoopTiming`: a tick later than
  1.5 periods counts the periods it skipped);
* period jitter ``|dt - T|`` p50/p99/max (each node's last 5000 periods, so at
  low rates the start-up is inside);
* sense-to-actuate latency p50/p99/max (the plant: state stamp -> command
  received for it, last 20000 samples, start-up included);
* watchdog trips: status changes away from "ok" logged by any node inside the
  measured window (``status: no command ...``, ``status: no state ...``, stale
  inputs; the log is rate-limited to one line per cause and second);
* CPU per node: ``(utime + stime)`` from ``/proc/PID/stat`` over the run, in
  percent of one core (with ``--layouts composed``, the one process of all four).

``--layouts processes composed``: one process per node (``dobc-launch``'s
default), or the four nodes in one process (``dobc-launch --composed``).

A rate "runs reliably" when no watchdog tripped after the start-up second and
the misses stay under 0.5 %.

Usage::

    python bench/realtime.py [--rates 200 500 1000] [--duration 10] [--repeats 5] [--executors single events] [--triggers sample timer]
        [--layouts processes composed]
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from _common import CONFIG, ForeignParticipant, config_with, cpu_seconds, header, ros_env

from dobc_ros.launcher import Launch

TRIP = re.compile(r"status: (no |.*stale|.*missing)")


class DiagnosticsListener(ForeignParticipant):
    """Keeps the newest /diagnostics status of every node (in this process's own rclpy context)."""

    def __init__(self, domain_id: int) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from dobc_ros.nodes.common import DIAGNOSTICS_QOS

        super().__init__(domain_id, "bench_diagnostics")
        self.latest: dict[str, dict[str, str]] = {}
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on, DIAGNOSTICS_QOS)

    def _on(self, msg: Any) -> None:
        for st in msg.status:
            self.latest[st.name] = {kv.key: kv.value for kv in st.values} | {"_level": str(st.level[0] if isinstance(st.level, bytes) else st.level), "_message": st.message}



_STAMP = re.compile(r"\[(\d+\.\d+)\]")


def run_once(config: Path, duration: float, domain_id: int, executor: str, logdir: Path, listener: DiagnosticsListener,
             composed: bool = False) -> dict[str, Any]:
    """One real-time run.

    The measured window starts 2 s after the processes (imports, discovery, the
    first samples) and ends when the plant reaches ``stop_time``: deadline misses,
    ticks and watchdog trips are counted inside it only (the others watching the
    plant stop, and the plant waiting for its first command, are not trips).
    """
    listener.latest.clear()
    launch = Launch(str(config), "realtime", duration, domain_id=domain_id, logdir=str(logdir), composed=composed)
    launch.env.update(ros_env(domain_id, executor))
    cpu0: dict[str, float] = {}
    cpu1: dict[str, float] = {}
    t_cpu0 = t_cpu1 = 0.0
    code = None
    try:
        launch.start()
        listener.spin(3.0)  # start-up (imports, discovery): not measured
        diag0 = {name.rsplit("/", 1)[-1]: dict(vals) for name, vals in listener.latest.items()}
        window_start = time.time()
        cpu0 = {n: cpu_seconds(p.pid) for n, p in launch.procs.items()}
        t_cpu0 = time.monotonic()
        end = time.monotonic() + duration + 60.0
        while time.monotonic() < end and launch.procs[launch.plant].poll() is None:
            listener.spin(0.2)
            cpu1 = {n: cpu_seconds(p.pid) for n, p in launch.procs.items()}
            t_cpu1 = time.monotonic()
        code = launch.procs[launch.plant].poll()
    finally:
        launch.stop()
    cpu = {n: 100.0 * (cpu1.get(n, 0.0) - cpu0.get(n, 0.0)) / max(t_cpu1 - t_cpu0, 1e-9) for n in cpu0}
    diag = {name.rsplit("/", 1)[-1]: vals for name, vals in listener.latest.items()}
    plant_log = (logdir / f"{launch.plant}.log").read_text(errors="replace")
    stop = next((float(m.group(1)) for line in plant_log.splitlines() if "stop_time reached" in line
                 for m in [_STAMP.search(line)] if m), float("inf"))
    trips = {}
    for n in cpu0:
        log = (logdir / f"{n}.log").read_text(errors="replace")
        trips[n] = []
        for line in log.splitlines():
            m = _STAMP.search(line)
            if TRIP.search(line) and m and window_start <= float(m.group(1)) < stop:
                trips[n].append(line[:160])
    return dict(code=code, cpu=cpu, diag=diag, diag0=diag0, trips=trips, window=[window_start, stop])


def summarise(rate: float, executor: str, runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Medians over repeats of the per-run figures."""
    def med(values: list[float]) -> float:
        values = [v for v in values if v == v]
        return statistics.median(values) if values else float("nan")

    def num(d: dict[str, str], key: str) -> float:
        try:
            return float(d[key])
        except (KeyError, ValueError):
            return float("nan")

    out: dict[str, Any] = dict(rate=rate, executor=executor, repeats=len(runs), completed=sum(r["code"] == 0 for r in runs))
    for n in ("plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller"):
        miss = []
        for r in runs:
            d, d0 = r["diag"].get(n, {}), r["diag0"].get(n, {})
            ticks = num(d, "ticks") - (num(d0, "ticks") if "ticks" in d0 else 0.0)
            misses = num(d, "deadline_misses") - (num(d0, "deadline_misses") if "deadline_misses" in d0 else 0.0)
            miss.append(100.0 * misses / (ticks + misses) if ticks == ticks and ticks + misses > 0 else float("nan"))
        out[f"{n}.miss_pct"] = med(miss)
        for k in ("jitter_p50_us", "jitter_p99_us", "jitter_max_us"):
            out[f"{n}.{k}"] = med([num(r["diag"].get(n, {}), k) for r in runs])
    for k in ("latency_p50_ms", "latency_p99_ms", "latency_max_ms"):
        out[f"latency.{k}"] = med([num(r["diag"].get("plant_simulator", {}), k) for r in runs])
    for n in runs[0]["cpu"]:
        out[f"cpu.{n}"] = med([r["cpu"][n] for r in runs])
    out["trips"] = [sum(len(t) for t in r["trips"].values()) for r in runs]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--rates", type=float, nargs="+", default=[200.0, 500.0, 1000.0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--executors", nargs="+", default=["single", "events"], choices=["single", "events"])
    ap.add_argument("--triggers", nargs="+", default=["sample"], choices=["sample", "timer"],
                    help="realtime_trigger of the observer, controller and reference generator")
    ap.add_argument("--layouts", nargs="+", default=["processes"], choices=["processes", "composed"])
    ap.add_argument("--domain-id", type=int, default=216)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    header(f"realtime: rates {a.rates}, {a.duration:g} s per run, {a.repeats} repeats, executors {a.executors}, triggers {a.triggers}")
    listener = DiagnosticsListener(a.domain_id)
    runs: dict[tuple[float, str], list[dict[str, Any]]] = {}
    try:
        with tempfile.TemporaryDirectory(prefix="dobc-bench-rt-") as tmp:
            for rep in range(a.repeats):
                for rate in a.rates:
                    for trig, ex, lay in [(t, e, y) for t in a.triggers for e in a.executors for y in a.layouts]:
                        cfg = config_with(a.config, Path(tmp) / f"rate{rate:g}-{trig}.yaml", control_rate=float(rate), realtime_trigger=trig)
                        r = run_once(cfg, a.duration, a.domain_id, ex, Path(tmp) / f"{rate:g}-{trig}-{ex}-{lay}-{rep}", listener,
                                     lay == "composed")
                        runs.setdefault((rate, f"{ex}, {trig}, {lay}"), []).append(r)
                        p = r["diag"].get("plant_simulator", {})
                        print(f"repeat {rep + 1} {rate:g} Hz {ex} {trig} {lay}: exit {r['code']}, plant ticks {p.get('ticks')} misses {p.get('deadline_misses')}, "
                              f"latency p50/p99/max {p.get('latency_p50_ms')}/{p.get('latency_p99_ms')}/{p.get('latency_max_ms')} ms, "
                              f"trips {sum(len(t) for t in r['trips'].values())}, cpu " + " ".join(f"{v:.0f}%" for v in r["cpu"].values()), flush=True)
    finally:
        listener.close()
    rows = [summarise(rate, ex, rs) for (rate, ex), rs in runs.items()]
    short = {"plant_simulator": "plant", "disturbance_observer": "observer", "adaptive_fuzzy_controller": "controller"}
    print("\n| rate [Hz] | executor, trigger, layout | misses plant / obs / ctrl [%] | jitter p50 / p99 / max, plant [us] | latency p50 / p99 / max [ms] |"
          " watchdog trips per run | CPU plant / obs / ctrl / ref, or all four [% of a core] |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        miss = " / ".join(f"{r[f'{n}.miss_pct']:.2f}" for n in short)
        jit = " / ".join(f"{r[f'plant_simulator.{k}']:.0f}" for k in ("jitter_p50_us", "jitter_p99_us", "jitter_max_us"))
        lat = " / ".join(f"{r[f'latency.{k}']:.3f}" for k in ("latency_p50_ms", "latency_p99_ms", "latency_max_ms"))
        cpu = " / ".join(f"{r[k]:.0f}" for k in r if k.startswith("cpu."))
        print(f"| {r['rate']:g} | {r['executor']} | {miss} | {jit} | {lat} | {r['trips']} | {cpu} |")
    if a.json:
        a.json.write_text(json.dumps(dict(rows=rows, runs={f"{k[0]:g}-{k[1]}": v for k, v in runs.items()}), indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
