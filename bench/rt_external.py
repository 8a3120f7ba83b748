"""Real time measured from outside: ``dobc-launch --mode realtime`` watched by a foreign rclpy process (issue 15).

For each layout and rate (``--layouts composed processes``, ``--rates 500 1000``) and repeat, this script
starts ``dobc-launch --mode realtime [--composed] --config COPY --duration T`` (COPY: the config with
``control_rate`` set, :func:`_common.config_with`) while its own process, a separate rclpy participant,
subscribes to ``state`` and ``command`` and reports:

* **ticks seen**: state samples the plant published / the samples due, counted from ``--skip`` s after
  t = 0 to the last sample x_K (the observer may match the plant a little after it started); a late plant
  tick advances several periods with one publication, so its skipped samples are missing. "Published" is
  counted from the state writer's sequence numbers, so a sample this observer lost (a starved reader) still
  counts as published (``observer_lost`` says how many);
* **answered**: states received whose command, stamped with that state's sample, arrived (same window);
* **state→command latency** p50/p99/max: the command's receipt minus its state's receipt *in this
  observer*, both the middleware's reception time (rmw ``received_timestamp``, so this process's own
  scheduling enters only through its middleware receive threads: where both messages wait for the same
  wake-up, the difference is too small; a third process's view, as the issue's table);
* **publish-to-publish latency** p50/p99: the command's source timestamp minus its state's (the writers'
  timestamps at ``publish``, one system clock): the loop's own latency without the observer's scheduling;
* **tracking RMS** (and max |e|, per output) of e = y_d - y after ``--transient`` s, from the received states and y_d(t) of the same
  config (:func:`dobc_ros.core.build.build_reference`, t = stamp - t0), against ``dobc-sim --mode sampled``
  on the same config (:func:`dobc_ros.core.simulate.simulate`); ``rms_ratio`` is the larger of the two
  outputs' ratios;
* the CPU time [s] of the run: dobc-launch and every node process (``wait4``'s rusage; start-up included), a
  figure the machine's load moves much less than the timings, to compare variants;
* the load average (1 min) before and after each run, and the exit code.

Both subscriptions are raw (no deserialisation in the observer: the stamp is read from the CDR bytes) with a
reader history deep enough for the whole run, so the observer costs the loop as little as one reader can.
``--variant LABEL:KEY=VAL,...`` runs the same set with another environment (``tree=PATH`` puts another source
tree first on PYTHONPATH, e.g. a ``git archive`` of an earlier commit; ``chrt=PRIO`` starts dobc-launch under
``chrt -f PRIO``, SCHED_FIFO, inherited by every node process and thread; ``taskset=CPUS`` under ``taskset -c``;
``haltpoll=NS`` sets the guest's halt-polling limit (cpuidle-haltpoll, a KVM guest, root) for the run and
restores it after; ``param.NAME=YAML`` sets a parameter in the config copy; ``record=1`` records a bag, as
``--record``, for that variant; ``transport=udp-loopback`` passes ``--transport udp-loopback`` to dobc-launch;
``pin=NODE@CPUS+NODE@CPUS...`` pins each named node process, all its threads, to those CPUs (``taskset -a -p
-c``) as soon as it is seen, before the loop starts (one process per node; ``NODE`` as in ``dobc_ros.nodes.NODE``,
CPUS as taskset writes them without commas, e.g. ``1`` or ``0-1``); any other KEY=VAL is an environment
variable): variants are interleaved per repeat.

Usage::

    python bench/rt_external.py [--layouts composed processes] [--rates 1000] [--duration 8] [--repeats 5]
        [--variant here --variant before:tree=/tmp/before] [--json bench/results/rt_external.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from _common import CONFIG, ForeignParticipant, config_with, guest_halt_poll, header, percentiles, ros_env

from dobc_ros.core.build import build_reference
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.simulate import simulate
from dobc_ros.procs import end_process

LAUNCH = str(Path(sys.executable).parent / "dobc-launch")
#: reader history of the observer's subscriptions: every sample of a run fits
OBSERVER_DEPTH = 50000


def cdr_stamp_ns(raw: bytes) -> int:
    """``header.stamp`` of a serialised JointState [ns] (after the 4-byte CDR encapsulation header)."""
    sec, nsec = struct.unpack_from("<iI" if raw[1] == 1 else ">iI", raw, 4)
    return sec * 1_000_000_000 + nsec


class Observer(ForeignParticipant):
    """A foreign participant on ``<ns>/state`` and ``<ns>/command`` (own context), keeping receipts per stamp."""

    def __init__(self, domain_id: int, namespace: str = "/dobc") -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        super().__init__(domain_id, "rt_external_observer")
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=OBSERVER_DEPTH,
                         durability=DurabilityPolicy.VOLATILE)
        self.states: dict[int, tuple[int, int, bytes, int]] = {}
        self.commands: dict[int, tuple[int, int]] = {}
        self.node.create_subscription(JointState, f"{namespace}/state", self._on_state, qos, raw=True)
        self.node.create_subscription(JointState, f"{namespace}/command", self._on_command, qos, raw=True)

    def _on_state(self, raw: bytes, info: Any) -> None:
        s = cdr_stamp_ns(raw)
        if s not in self.states:
            self.states[s] = (info["received_timestamp"], info["source_timestamp"], raw, info["publication_sequence_number"])

    def _on_command(self, raw: bytes, info: Any) -> None:
        self.commands.setdefault(cdr_stamp_ns(raw), (info["received_timestamp"], info["source_timestamp"]))

    def reset(self) -> None:
        self.states.clear()
        self.commands.clear()



def figures(obs: Observer, values: dict[str, Any], duration: float, transient: float, sim_rms: np.ndarray,
            completed: bool, skip: float = 0.0) -> dict[str, Any]:
    """Ticks seen, answered, latency and tracking of one run from the observer's receipts, counted from ``skip`` s
    after t0 (the observer may match the plant a little after it started) to the last sample x_K."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    rate = float(values["control_rate"])
    T_ns = int(round(1e9 / rate))
    K = int(round(duration * rate))
    stamps = sorted(obs.states)
    if not stamps:
        return dict(ticks_seen=0.0, answered=0.0, first_k=-1, latency_ms=percentiles([]), publish_latency_ms=percentiles([]), rms=[float("nan")] * 2,
                    max_abs_error=[float("nan")] * 2, rms_ratio=float("nan"))
    # t0: the first sample's stamp; a completed run's last state is x_K, so a late observer's missed start shows
    t0 = stamps[0]
    if completed and stamps[-1] - stamps[0] < K * T_ns:
        t0 = stamps[-1] - K * T_ns
    first_k = (stamps[0] - t0) // T_ns
    lo = t0 + int(round(skip * rate)) * T_ns
    inside = [s for s in stamps if lo <= s <= t0 + K * T_ns]
    expected = K - int(round(skip * rate)) + 1
    # samples the plant published in the window, from the writer's sequence numbers (a state the observer
    # itself lost still counts as published: a starved observer does not make the plant look late)
    published = obs.states[inside[-1]][3] - obs.states[inside[0]][3] + 1 if inside else 0
    answered = [s for s in inside if s in obs.commands]
    lat = [(obs.commands[s][0] - obs.states[s][0]) * 1e-6 for s in answered]
    pub = [(obs.commands[s][1] - obs.states[s][1]) * 1e-6 for s in answered]
    ref = build_reference(values)
    n, m = int(values["n"]), int(values["m"])
    whole = [s for s in stamps if t0 <= s <= t0 + K * T_ns]
    t = np.array([(s - t0) * 1e-9 for s in whole])
    x1 = np.array([deserialize_message(obs.states[s][2], JointState).position[:m] for s in whole])
    yd = np.array([ref(tk, n)[0] for tk in t]).reshape(len(t), m)
    e = (yd - x1)[t >= transient]
    rms = np.sqrt(np.mean(e ** 2, axis=0)) if len(e) else np.full(m, np.nan)
    max_e = np.max(np.abs(e), axis=0) if len(e) else np.full(m, np.nan)
    return dict(ticks_seen=published / expected, answered=len(answered) / max(len(inside), 1), first_k=int(first_k),
                observer_lost=published - len(inside),
                states=len(inside), commands=len(answered), latency_ms=percentiles(lat), publish_latency_ms=percentiles(pub),
                rms=rms.tolist(), max_abs_error=max_e.tolist(), rms_ratio=float(np.max(rms / sim_rms)))


def offline_rms(values: dict[str, Any], duration: float, transient: float, controller: str) -> np.ndarray:
    """RMS of e after ``transient`` s (m,) of the offline loop the lockstep suite equals: ``dobc-sim --mode
    sampled``, or for the receding controller :func:`dobc_ros.analysis.receding.run_receding` of its settings."""
    if controller == "receding":
        from dobc_ros.analysis.receding import run_receding, settings_from_values

        run = run_receding(values, np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"]),
                           duration, settings_from_values(values))
        e = run.e[run.t >= transient]
    else:
        sim = simulate(values, "sampled", duration)
        e = sim.column("e")[sim.data[:, 0] >= transient]
    return np.sqrt(np.mean(e ** 2, axis=0))


def plan_summary(logdir: Path) -> str:
    """The receding controller's ``plan summary`` log line of a run (plans, computing time p50 / p99 / max, how
    many took longer than the compute delay) from its own process's log or the composed one's, or "" (another
    controller)."""
    logs = [logdir / f"{name}.log" for name in ("receding_controller", "composed_receding")]
    logs = [log for log in logs if log.exists()]
    if not logs:
        return ""
    lines = [ln for log in logs for ln in log.read_text(errors="replace").splitlines() if "plan summary: " in ln]
    return lines[-1].split("plan summary: ", 1)[1] if lines else "no summary (the node did not end cleanly)"


def set_fifo(priority: int) -> None:
    """Every thread of this process to SCHED_FIFO at ``priority`` (0: back to SCHED_OTHER): the observer must not
    be starved by a loop that runs SCHED_FIFO (``chrt=`` variants)."""
    policy = os.SCHED_FIFO if priority > 0 else os.SCHED_OTHER
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(tid), policy, os.sched_param(priority))
        except OSError:
            pass


def run_once(obs: Observer, config: Path, duration: float, domain_id: int, composed: bool, env_extra: dict[str, str],
             logdir: Path, during: Callable[[float], None] | None = None, record: Path | None = None,
             controller: str = "adaptive_fuzzy") -> dict[str, Any]:
    """One ``dobc-launch --mode realtime`` run watched by ``obs``: exit code, load before/after; ``during`` is
    called between spin slices with the seconds since the start (bench/rt_joiners.py starts its joiners there);
    ``record``: a ``msg-tools bag record -a`` into that folder all through the run (its CPU is not counted)."""
    obs.reset()
    env = ros_env(domain_id)
    tree = env_extra.get("tree")
    env.update({k: v for k, v in env_extra.items() if k not in ("tree", "chrt", "taskset", "record", "haltpoll", "transport", "pin")
                and not k.startswith("param.")})
    if tree:
        env["PYTHONPATH"] = tree + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    cmd = [LAUNCH, "--mode", "realtime", "--config", str(config), "--duration", str(duration), "--quiet",
           "--log-dir", str(logdir), "--domain-id", str(domain_id)] + (["--composed"] if composed else []) \
        + (["--transport", env_extra["transport"]] if "transport" in env_extra else []) \
        + (["--controller", controller] if controller != "adaptive_fuzzy" else [])
    if "taskset" in env_extra:
        cmd = ["taskset", "-c", env_extra["taskset"], *cmd]
    if "chrt" in env_extra:  # SCHED_FIFO at this priority, inherited by every process and thread of the run
        cmd = ["chrt", "-f", env_extra["chrt"], *cmd]
    pins = dict(spec.split("@", 1) for spec in env_extra["pin"].split("+")) if "pin" in env_extra else {}
    with guest_halt_poll(int(env_extra["haltpoll"]) if "haltpoll" in env_extra else None):
        return _launch_and_watch(obs, cmd, env, duration, int(env_extra.get("chrt", "0")), during, record, pins)


def pin_nodes(pins: dict[str, str]) -> dict[str, str]:
    """Pin every node process of ``pins`` (node name -> CPUs) that runs now, all its threads; returns those not
    found yet. Threads made later inherit the affinity of the thread that makes them."""
    left = {}
    for node, cpus in pins.items():
        found = subprocess.run(["pgrep", "-f", f"dobc_ros\\.nodes\\.{node}( |$)"], capture_output=True, text=True).stdout.split()
        if not found:
            left[node] = cpus
        for pid in found:
            subprocess.run(["taskset", "-a", "-p", "-c", cpus, pid], capture_output=True, check=True)
    return left


def _launch_and_watch(obs: Observer, cmd: list[str], env: dict[str, str], duration: float, fifo: int,
                      during: Callable[[float], None] | None, record: Path | None,
                      pins: dict[str, str] | None = None) -> dict[str, Any]:
    """Start ``cmd`` (and the recorder), spin ``obs`` until it ends, reap it for its CPU time (see run_once);
    ``pins``: :func:`pin_nodes` until every one is pinned (an error if one is not seen within 10 s)."""
    set_fifo(fifo)
    load0 = os.getloadavg()[0]
    recorder = None if record is None else subprocess.Popen(
        [sys.executable, "-m", "msg_tools.cli", "bag", "record", "-a", "-o", str(record)], env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    cpu = float("nan")
    try:
        start = time.monotonic()
        end = start + duration + 90.0
        left = dict(pins or {})
        while left:
            left = pin_nodes(left)
            if left and time.monotonic() - start > 10.0:
                raise RuntimeError(f"rt_external: no process to pin for {', '.join(left)}")
            time.sleep(0.02)
        while proc.returncode is None and time.monotonic() < end:
            obs.spin(0.05 if during else 0.2)
            if during:
                during(time.monotonic() - start)
            # reaped here (not by poll) for the CPU time of dobc-launch and every node process it waited for
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                proc.returncode = os.waitstatus_to_exitcode(status)
                cpu = usage.ru_utime + usage.ru_stime
        obs.spin(0.3)  # the last messages in flight
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        if recorder is not None:
            end_process(recorder, grace=20.0)
    set_fifo(0)
    out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
    return dict(code=proc.returncode, load=[load0, os.getloadavg()[0]], cpu_s=cpu, tail=out[-400:])


def summary(rows: list[dict[str, Any]]) -> dict[str, list[float]]:
    """min / median / max over repeats of each figure."""
    def mmm(vals: list[float]) -> list[float]:
        vals = [v for v in vals if v == v]
        return [min(vals), statistics.median(vals), max(vals)] if vals else [float("nan")] * 3
    return {"ticks_seen": mmm([r["ticks_seen"] for r in rows]), "answered": mmm([r["answered"] for r in rows]),
            "p50_ms": mmm([r["latency_ms"]["p50"] for r in rows]), "p99_ms": mmm([r["latency_ms"]["p99"] for r in rows]),
            "rms_ratio": mmm([r["rms_ratio"] for r in rows]), "cpu_s": mmm([r["cpu_s"] for r in rows]),
            "load": mmm([x for r in rows for x in r["load"]])}


def variant_config(cfg: Path, label: str, env: dict[str, str]) -> Path:
    """``cfg``, or a copy beside it with the variant's ``param.NAME=YAML`` settings in the ``/**`` section."""
    params = {k.removeprefix("param."): v for k, v in env.items() if k.startswith("param.")}
    if not params:
        return cfg
    import yaml

    doc = yaml.safe_load(cfg.read_text())
    doc.setdefault("/**", {}).setdefault("ros__parameters", {}).update({k: yaml.safe_load(v) for k, v in params.items()})
    out = cfg.with_name(f"{cfg.stem}-{label}.yaml")
    out.write_text(yaml.safe_dump(doc))
    return out


def parse_variant(spec: str) -> tuple[str, dict[str, str]]:
    label, _, rest = spec.partition(":")
    return label, dict(kv.split("=", 1) for kv in rest.split(",") if kv)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--layouts", nargs="+", default=["composed", "processes"], choices=["composed", "processes"])
    ap.add_argument("--rates", type=float, nargs="+", default=[1000.0])
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip", type=float, default=2.5, help="s after t0 not counted in ticks, answered, latency")
    ap.add_argument("--transient", type=float, default=2.0, help="s excluded from the RMS (as bench/realtime_tracking.py)")
    ap.add_argument("--variant", action="append", default=[], metavar="LABEL[:KEY=VAL,...]",
                    help="environment of a variant (tree=PATH: that source tree first on PYTHONPATH; param.NAME=YAML: "
                         "a parameter of every node that has it in its section or in /**; record=1: --record for this variant "
                         "only); default: 'here'")
    ap.add_argument("--set", action="append", default=[], metavar="PARAM=YAML", help="extra parameter for every node (also in a node's own section that sets it)")
    ap.add_argument("--record", action="store_true", help="a msg-tools bag record -a all through every run")
    ap.add_argument("--domain-id", type=int, default=214)
    ap.add_argument("--controller", choices=("adaptive_fuzzy", "receding"), default="adaptive_fuzzy",
                    help="dobc-launch --controller; receding: the RMS is compared with the offline run_receding of "
                         "the same settings (what the lockstep suite equals), not with dobc-sim")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    import yaml

    variants = [parse_variant(v) for v in (a.variant or ["here"])]
    extra = {k: yaml.safe_load(v) for k, v in (s.split("=", 1) for s in a.set)}
    header(f"rt_external: layouts {a.layouts}, rates {a.rates}, {a.duration:g} s per run, {a.repeats} repeats, "
           f"variants {[v[0] for v in variants]}, extra {extra}")
    obs = Observer(a.domain_id)
    results: dict[str, list[dict[str, Any]]] = {}
    sims: dict[float, np.ndarray] = {}
    try:
        with tempfile.TemporaryDirectory(prefix="dobc-bench-rtx-") as tmp:
            for rate in a.rates:
                cfg = config_with(a.config, Path(tmp) / f"rate{rate:g}.yaml", control_rate=float(rate), **extra)
                values = validate(load_params_file(cfg))[0]
                sims[rate] = offline_rms(values, a.duration, a.transient, a.controller)
                print(f"{'run_receding' if a.controller == 'receding' else 'dobc-sim --mode sampled'} {rate:g} Hz: "
                      f"RMS e after {a.transient:g} s " + " / ".join(f"{v:.5f}" for v in sims[rate]), flush=True)
            for rep in range(a.repeats):
                for rate in a.rates:
                    for lay in a.layouts:
                        for label, env in variants:
                            cfg = variant_config(Path(tmp) / f"rate{rate:g}.yaml", label, env)
                            values = validate(load_params_file(cfg))[0]
                            key = f"{label} {lay} {rate:g}"
                            r = run_once(obs, cfg, a.duration, a.domain_id, lay == "composed", env,
                                         Path(tmp) / f"log-{label}-{lay}-{rate:g}-{rep}",
                                         record=Path(tmp) / f"bag-{label}-{lay}-{rate:g}-{rep}" if a.record or env.get("record") else None,
                                         controller=a.controller)
                            r.update(figures(obs, values, a.duration, a.transient, sims[rate], r["code"] == 0, a.skip))
                            r["plans"] = plan_summary(Path(tmp) / f"log-{label}-{lay}-{rate:g}-{rep}")
                            results.setdefault(key, []).append(r)
                            lat = r["latency_ms"]
                            print(f"repeat {rep + 1} {key} Hz: exit {r['code']}, ticks seen {100 * r['ticks_seen']:.2f} %, "
                                  f"answered {100 * r['answered']:.2f} %, latency p50/p99/max {lat['p50']:.3f}/{lat['p99']:.3f}/"
                                  f"{lat['max']:.3f} ms (publish to publish p50/p99 {r['publish_latency_ms']['p50']:.3f}/"
                                  f"{r['publish_latency_ms']['p99']:.3f} ms), first sample seen {r['first_k']}, "
                                  f"lost by the observer {r.get('observer_lost')}, RMS ratio {r['rms_ratio']:.3f}, "
                                  f"max |e| {' / '.join(f'{v:.5f}' for v in r['max_abs_error'])}, CPU {r['cpu_s']:.1f} s, "
                                  f"load {r['load'][0]:.1f}-{r['load'][1]:.1f}"
                                  + (f", receding plans: {r['plans']}" if r["plans"] else ""),
                                  flush=True)
                            if r["code"] != 0:
                                print("  tail:", r["tail"].replace("\n", " | ")[-300:], flush=True)
    finally:
        obs.close()
    print("\n| variant, layout, rate [Hz] | runs (exit 0) | ticks seen [%] min / med / max | answered [%] | "
          "p50 [ms] | p99 [ms] | RMS / sampled RMS | CPU [s] per run | load avg (1 min) min / med / max |")
    print("|---|---|---|---|---|---|---|---|---|")
    table = {}
    for key, rows in results.items():
        s = table[key] = summary(rows)

        def f(v: list[float], scale: float = 1.0, d: int = 2) -> str:
            return " / ".join(f"{scale * x:.{d}f}" for x in v)
        print(f"| {key} | {len(rows)} ({sum(r['code'] == 0 for r in rows)}) | {f(s['ticks_seen'], 100)} | {f(s['answered'], 100)} | "
              f"{f(s['p50_ms'], d=3)} | {f(s['p99_ms'], d=3)} | {f(s['rms_ratio'], d=3)} | {f(s['cpu_s'], d=1)} | {f(s['load'], d=1)} |")
    if a.json:
        for rows in results.values():
            for r in rows:
                r.pop("tail", None)
        a.json.write_text(json.dumps(dict(summary=table, runs=results, sim_rms={f"{k:g}": v.tolist() for k, v in sims.items()},
                                          argv=sys.argv[1:]), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
