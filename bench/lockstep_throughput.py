"""Benchmark 2: lockstep throughput of the four-node suite against the hop-latency limit.

In one run, for each executor and repeat (interleaved):

* the four nodes in lockstep (``dobc-launch``'s :class:`~dobc_ros.launcher.Launch`)
  for ``--duration`` simulated seconds; throughput = steps / wall time between
  the plant's "starting the lockstep run" and "stop_time reached" log lines;
* the ping-pong of ``bench/pingpong.py`` (same message type, QoS and executor):
  median round trip ``RTT``; one hop = ``RTT / 2``.

A lockstep step needs the critical chain state -> observer -> controller ->
plant: three hops (the reference's state -> reference -> controller runs in
parallel and is one hop shorter). The limit is therefore ``3 RTT / 2`` per
step, and the table reports ``step time / (3 RTT / 2)``.

Layouts (``--layouts``): ``processes`` (one process per node, the default of
``dobc-launch``) against a two-process ping-pong, and ``composed`` (the four
nodes in one process, ``dobc-launch --composed``) against a ping-pong of two
nodes in one process (``pingpong.py both``).

Usage::

    python bench/lockstep_throughput.py [--duration 5] [--repeats 5] [--executors single events]
        [--layouts processes composed] [--domain-id 214]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

from _common import CONFIG, ROOT, Procs, header, log_time, ros_env, stats

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.launcher import Launch

CRITICAL_HOPS = 3


def lockstep_run(config: Path, duration: float, domain_id: int, executor: str, logdir: Path,
                 composed: bool = False) -> dict[str, Any]:
    """One lockstep run; returns steps, wall time and steps/s."""
    launch = Launch(str(config), "lockstep", duration, domain_id=domain_id, logdir=str(logdir), composed=composed)
    launch.env.update(ros_env(domain_id, executor))
    try:
        launch.start()
        code = launch.wait(120.0 + 30.0 * duration)
    finally:
        launch.stop()
    log = (logdir / f"{launch.plant}.log").read_text(errors="replace")
    t0, t1 = log_time(log, "starting the lockstep run"), log_time(log, "stop_time reached")
    if code != 0 or t0 is None or t1 is None:
        raise RuntimeError(f"lockstep run failed (exit {code}); see {logdir}")
    values, _ = validate(load_params_file(config))
    steps = int(round(duration * float(values["control_rate"])))
    return dict(steps=steps, wall=t1 - t0, steps_per_s=steps / (t1 - t0))


def pingpong_run(domain_id: int, executor: str, count: int, logdir: Path, composed: bool = False) -> dict[str, Any]:
    """One ping-pong run of ``count`` round trips (two processes, or one with ``composed``); returns RTT statistics [s]."""
    out = logdir / "rtt.json"
    py = sys.executable
    with Procs(ros_env(domain_id, executor), logdir) as procs:
        if not composed:
            procs.start("pong", [py, str(ROOT / "bench" / "pingpong.py"), "pong"])
        role = "both" if composed else "ping"
        ping = procs.start("ping", [py, str(ROOT / "bench" / "pingpong.py"), role, "--count", str(count), "--json", str(out)])
        ping.wait(180)
    d = json.loads(out.read_text())
    rtt = sorted(d["rtt"])
    return dict(rtt_median=statistics.median(rtt), rtt_min=rtt[0], rtt_p99=rtt[int(0.99 * (len(rtt) - 1))], count=len(rtt))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per lockstep run (1 kHz: 1000 steps/s)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--pings", type=int, default=2000)
    ap.add_argument("--executors", nargs="+", default=["single", "events"], choices=["single", "events"])
    ap.add_argument("--layouts", nargs="+", default=["processes", "composed"], choices=["processes", "composed"])
    ap.add_argument("--domain-id", type=int, default=214)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    header(f"lockstep_throughput: {a.config.name}, {a.duration:g} s per run, {a.repeats} repeats, executors {a.executors}, "
           f"layouts {a.layouts}")
    cases = [(ex, lay) for ex in a.executors for lay in a.layouts]
    res: dict[str, dict[str, list[Any]]] = {f"{ex} {lay}": {"lock": [], "pp": []} for ex, lay in cases}
    with tempfile.TemporaryDirectory(prefix="dobc-bench-lockstep-") as tmp:
        for rep in range(a.repeats):
            for ex, lay in cases:
                key, comp = f"{ex} {lay}", lay == "composed"
                pp = pingpong_run(a.domain_id, ex, a.pings, Path(tmp) / f"pp-{ex}-{lay}-{rep}", comp)
                lk = lockstep_run(a.config, a.duration, a.domain_id, ex, Path(tmp) / f"lock-{ex}-{lay}-{rep}", comp)
                res[key]["pp"].append(pp)
                res[key]["lock"].append(lk)
                print(f"repeat {rep + 1} {key}: {lk['steps_per_s']:.0f} steps/s ({lk['steps']} steps in {lk['wall']:.2f} s); "
                      f"ping-pong RTT median {1e6 * pp['rtt_median']:.0f} us (min {1e6 * pp['rtt_min']:.0f}, p99 {1e6 * pp['rtt_p99']:.0f})",
                      flush=True)
    print("\n| executor layout | steps/s min | steps/s median | step time median [us] | RTT median of medians [us] | hop = RTT/2 [us] |"
          " step / (3 hops) |")
    print("|---|---|---|---|---|---|---|")
    for ex in res:
        sps = [r["steps_per_s"] for r in res[ex]["lock"]]
        rtts = [r["rtt_median"] for r in res[ex]["pp"]]
        lo, med = stats(sps)
        step_us = 1e6 / med
        rtt_us = 1e6 * statistics.median(rtts)
        print(f"| {ex} | {lo:.0f} | {med:.0f} | {step_us:.0f} | {rtt_us:.0f} | {rtt_us / 2:.0f} | {step_us / (CRITICAL_HOPS * rtt_us / 2):.2f} |")
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
