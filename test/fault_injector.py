"""Helper processes of test/test_faults_live.py: inject bad input, monitor a run, storm a node with parameter sets.

Run as ``python test/fault_injector.py MODE OUT.json ARGS...`` in the test's domain; each mode writes its
findings as JSON to OUT.json and exits 0 (on its own or on SIGINT/SIGTERM).

* ``bad-input OUT SPEC.json``: drives four isolated real-time nodes (each in its own namespace) with a clean
  feed on every topic they subscribe, injects every kind of bad message (:data:`CONTENT_CASES`,
  :data:`STAMP_CASES`), then a flood at 100x the loop rate per topic, and records what the nodes published
  and reported on /diagnostics.
* ``lockstep-noise OUT SECONDS``: bad messages on the five subscribed /dobc topics of a lockstep run.
* ``monitor OUT``: every message on /dobc/{state,command,applied_input,disturbance_estimate,reference,
  virtual_control} (receive time, stamp, values) and every /diagnostics status, until SIGINT.
* ``param-storm OUT NODE RATE SECONDS BASE``: ``gamma`` sets at RATE/s (every 10th one, and the last one,
  refused by Theorem 2), each answer recorded.
* ``param-cases OUT NODE CASES_JSON``: each ``[name, value]`` set alone; answer and value read back.
* ``counter OUT TOPIC N1 RATE PAUSE N2 PID SIG``: N1 Int64 at RATE, acked, PAUSE s, N2 at once, then SIG to PID.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

LOOP_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100,
                      durability=DurabilityPolicy.VOLATILE)
DIAG_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)
STATE = ["x1_1", "x1_2", "x2_1", "x2_2"]
REFERENCE = [f"yd{k}_{j}" for k in range(3) for j in (1, 2)]

#: content faults: (name, expected cause). Each is sent 3 times in a row on every subscribed topic.
CONTENT_CASES = [
    ("nan", "non-finite value"), ("+inf", "non-finite value"), ("-inf", "non-finite value"),
    ("short", "wrong size"), ("long", "wrong size"), ("empty", "empty message"), ("no labels", "missing labels"),
    ("swapped labels", "labels do not match"), ("extra label", "labels do not match"),
    ("1e300", "absurd magnitude"), ("bad nanosec", "malformed stamp"),
]
#: stamp faults (finite, plausible values): backwards / repeated need a newest accepted stamp
STAMP_CASES = [("backwards", "stamp goes backwards"), ("repeat", "stamp repeats"), ("future", "stamp from the future")]
REPEATS = 3
CASE_GAP = 0.08  # s between cases (several clean messages flow in between)
FLOOD_FACTOR = 100
FLOOD_SECONDS = 0.5

_stop = threading.Event()


def _on_signal(signum: int, frame: Any) -> None:
    _stop.set()


def joint_state(labels: list[str], values: Any, stamp_ns: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    m.name = list(labels)
    m.position = [float(v) for v in values]
    return m


def bad_message(case: str, labels: list[str], good: list[float], stamp_ns: int) -> JointState:
    """One malformed message of kind ``case`` for a topic with ``labels``; ``good`` are plausible values."""
    k = len(labels)
    vals = list(good)
    names = list(labels)
    if case in ("nan", "+inf", "-inf"):
        vals[k // 2] = {"nan": math.nan, "+inf": math.inf, "-inf": -math.inf}[case]
    elif case == "short":
        vals, names = vals[:-1], names[:-1]
    elif case == "long":
        vals, names = vals + [0.0], names + ["extra_1"]
    elif case == "empty":
        return joint_state([], [], stamp_ns)
    elif case == "no labels":
        names = []
    elif case == "swapped labels":
        names = names[::-1]
    elif case == "extra label":
        names = names + [names[0]]
    elif case == "1e300":
        vals[0] = 1e300
    m = joint_state(names, vals, stamp_ns)
    if case == "bad nanosec":
        m.header.stamp.nanosec = 1_500_000_000
    return m


def finite(msg: JointState) -> bool:
    return all(math.isfinite(v) for v in msg.position)


def stamp_of(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


class Recorder:
    """Output and /diagnostics bookkeeping shared by the modes."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.outputs: dict[str, list[tuple[int, int, list[float]]]] = {}
        self.nonfinite: dict[str, int] = {}
        self.diag: dict[str, dict[str, Any]] = {}
        self.diag_log: list[tuple[int, str, int, str, dict[str, str]]] = []
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, DIAG_QOS)

    def watch(self, topic: str, keep: bool = True) -> None:
        self.outputs[topic] = []

        def cb(msg: JointState, t: str = topic) -> None:
            if not finite(msg):
                self.nonfinite[t] = self.nonfinite.get(t, 0) + 1
            if keep:
                self.outputs[t].append((time.time_ns(), stamp_of(msg), list(msg.position)))

        self.node.create_subscription(JointState, topic, cb, LOOP_QOS)

    def _on_diag(self, arr: DiagnosticArray) -> None:
        now = time.time_ns()
        for st in arr.status:
            values = {kv.key: kv.value for kv in st.values}
            level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
            self.diag[st.name] = {"time": now, "level": level, "message": st.message, "values": values}
            self.diag_log.append((now, st.name, level, st.message, values))


def spin_for(node: Any, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end and not _stop.is_set():
        rclpy.spin_once(node, timeout_sec=min(0.005, max(0.0, end - time.monotonic())))


# ------------------------------------------------------------------ bad-input

class Target:
    """One subscribed topic of one isolated node: a clean feed and the record of what was sent."""

    def __init__(self, node: Any, ns: str, topic: str, labels: list[str], good: list[float], bad_values: list[float]) -> None:
        self.name = f"{ns}/{topic}"
        self.topic = topic
        self.labels = labels
        self.good = good
        self.bad_values = bad_values
        self.pub = node.create_publisher(JointState, self.name, LOOP_QOS)
        self.clean = 0
        self.bad: dict[str, int] = {}
        self.last_clean: int | None = None
        self.feeding = True
        self.flood_sent = 0
        self.flood_seconds = 0.0

    def send_clean(self, stamp_ns: int | None = None) -> int:
        s = time.time_ns() if stamp_ns is None else stamp_ns
        self.pub.publish(joint_state(self.labels, self.good, s))
        self.clean += 1
        self.last_clean = s
        return s

    def send_bad(self, msg: JointState, cause: str) -> None:
        self.pub.publish(msg)
        self.bad[cause] = self.bad.get(cause, 0) + 1


class Flooder:
    """Publishers of its own (own context, own writers), driven from a thread, so the main thread's clean feed and
    bookkeeping go on while one topic is flooded."""

    def __init__(self, topics: list[str]) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node("fault_flooder", context=self.context)
        self.pubs = {t: self.node.create_publisher(JointState, t, LOOP_QOS) for t in topics}

    def flood(self, target: Target, rate: float, seconds: float) -> None:
        """``rate * seconds`` NaN messages on ``target``'s topic, paced in batches of 10. Serialised before the
        flood (each stamped with the wall-clock time it is due), so that sending one costs no message conversion:
        the flood's rate then holds on a loaded host too (it is checked by the test)."""
        pub = self.pubs[target.name]
        msg = bad_message("nan", target.labels, target.good, 0)
        n = int(rate * seconds)
        lead = 0.2  # s for the serialisation below (20-60 us a message here), before the first is due
        wall0 = time.time_ns() + int(lead * 1e9)
        wire = []
        for i in range(n):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(wall0 + int(i * 1e9 / rate), 1_000_000_000)
            wire.append(serialize_message(msg))
        t0 = time.monotonic() + max(0.0, (wall0 - time.time_ns()) / 1e9)
        for i, data in enumerate(wire):
            if i % 10 == 0:
                ahead = t0 + i / rate - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)
            pub.publish(data)
        target.flood_seconds = time.monotonic() - t0
        target.flood_sent = n
        target.bad["non-finite value"] = target.bad.get("non-finite value", 0) + n

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def bad_input(out: Path, spec_path: str) -> dict[str, Any]:
    spec = json.loads(Path(spec_path).read_text())
    rate = float(spec["rate"])
    T = 1.0 / rate
    node = rclpy.create_node("fault_injector")
    rec = Recorder(node)
    ns = spec["namespaces"]  # role -> namespace
    x_good = [0.0, 0.1, -0.1, 0.1]
    x_bad = [0.9, 0.9, 0.0, 0.0]
    ctrl = [Target(node, ns["controller"], "state", STATE, x_good, x_bad),
            Target(node, ns["controller"], "reference", REFERENCE, [0.0] * 6, [5.0] * 6),
            Target(node, ns["controller"], "disturbance_estimate", ["dhat_1", "dhat_2"], [0.0, 0.0], [3.0, 3.0])]
    obs = [Target(node, ns["observer"], "state", STATE, x_good, x_bad),
           Target(node, ns["observer"], "virtual_control", ["ur_1", "ur_2"], [0.0, 0.0], [3.0, 3.0])]
    v_clean, v_bad = [0.5, -0.25], [7.0, 1.5]
    plant_cmd = Target(node, ns["plant"], "command", ["v_1", "v_2"], v_clean, v_bad)
    ref_state = Target(node, ns["reference"], "state", STATE, x_good, x_bad)
    ref_state.feeding = False
    fed = ctrl + obs
    for topic in ("command", "virtual_control", "tracking_error", "fuzzy_weights"):
        rec.watch(f"{ns['controller']}/{topic}")
    rec.watch(f"{ns['observer']}/disturbance_estimate")
    rec.watch(f"{ns['plant']}/applied_input")
    rec.watch(f"{ns['reference']}/reference")
    plant_states: list[int] = []

    def on_plant_state(msg: JointState) -> None:
        plant_states.append(stamp_of(msg))
        del plant_states[:-50]
        if plant_cmd.feeding and matched[0]:
            plant_cmd.send_clean(stamp_of(msg))

    node.create_subscription(JointState, f"{ns['plant']}/state", on_plant_state, LOOP_QOS)
    rec.watch(f"{ns['plant']}/state")

    matched = [False]

    def feed() -> None:
        # clean messages count from the moment every reader is matched (reliable delivery from then on)
        matched[0] = matched[0] or all(t.pub.get_subscription_count() >= 1 for t in fed + [plant_cmd, ref_state])
        for t in fed:
            if t.feeding and matched[0]:
                t.send_clean()

    node.create_timer(T, feed)
    events: list[tuple[str, int]] = []

    def mark(what: str) -> None:
        events.append((what, time.time_ns()))

    flooder = Flooder([t.name for t in fed + [plant_cmd, ref_state]])
    # wait until every node answers
    need = [f"{ns['controller']}/command", f"{ns['observer']}/disturbance_estimate", f"{ns['plant']}/applied_input"]
    end = time.monotonic() + 60
    while time.monotonic() < end and not all(len(rec.outputs[t]) > 10 for t in need) and not _stop.is_set():
        spin_for(node, 0.1)
    while (ref_state.pub.get_subscription_count() < 1 or plant_cmd.pub.get_subscription_count() < 1) and time.monotonic() < end:
        spin_for(node, 0.1)
    spin_for(node, 0.5)
    mark("bad start")
    # ---- every bad case, 3 in a row, on every topic at once; a clean feed flows in between
    for case, cause in CONTENT_CASES + STAMP_CASES + [("unknown", "stamp matches no recent state sample")]:
        for t in fed + [plant_cmd, ref_state]:
            if case == "unknown" and t is not plant_cmd:
                continue
            if t is ref_state and case in ("backwards", "repeat"):
                continue  # the reference generator takes one state (its t = 0): there is no newest stamp yet
            for _ in range(REPEATS):
                now = time.time_ns()
                if case in ("backwards", "repeat", "future", "unknown"):
                    if t is plant_cmd:
                        older = [s for s in plant_states if s < (t.last_clean or 0)]
                        stamp = {"backwards": older[-3] if len(older) >= 3 else 0, "repeat": t.last_clean,
                                 "future": now + 2_000_000_000,
                                 "unknown": (plant_states[-1] if plant_states else now) + int(T * 5e8)}[case]  # between samples
                    else:
                        stamp = {"backwards": (t.last_clean or 0) - 1_000_000, "repeat": t.last_clean,
                                 "future": now + 2_000_000_000}[case]
                    t.send_bad(joint_state(t.labels, t.bad_values, stamp), cause)
                else:
                    t.send_bad(bad_message(case, t.labels, t.bad_values if case != "nan" else t.good, now), cause)
        spin_for(node, CASE_GAP)
    mark("bad end")
    spin_for(node, 2.5)  # at least one /diagnostics of every node after the last bad message
    snapshot = {k: v["values"] for k, v in rec.diag.items()}
    # ---- floods at 100x the loop rate, one topic at a time; its clean feed paused (the node goes to its
    # safe behaviour), then exactly one clean message, which must be used at once
    after_flood: dict[str, dict[str, Any]] = {}
    for t in [ref_state] + fed + [plant_cmd]:
        t.feeding = False
        spin_for(node, 2 * T)
        mark(f"flood start {t.name}")
        flood = threading.Thread(target=flooder.flood, args=(t, FLOOD_FACTOR * rate, FLOOD_SECONDS))
        flood.start()
        while flood.is_alive():
            spin_for(node, 0.005)  # the other topics' clean feed goes on
        flood.join()
        mark(f"flood end {t.name}")
        spin_for(node, 0.5)  # the node drains what was delivered
        if t is plant_cmd:
            s = t.send_clean(plant_states[-1])
        else:
            s = t.send_clean()
        sent_at = time.time_ns()
        spin_for(node, 6 * T)
        after_flood[t.name] = {"clean_stamp": s, "sent_at": sent_at}
        t.feeding = t is not ref_state
    mark("floods end")
    for t in fed + [plant_cmd]:
        t.feeding = False  # so that the last /diagnostics counts everything that was sent
    spin_for(node, 2.5)
    result = {
        "rate": rate,
        "targets": {t.name: {"clean": t.clean, "bad": t.bad, "flood_sent": t.flood_sent, "flood_seconds": t.flood_seconds}
                    for t in fed + [plant_cmd, ref_state]},
        "ref_t0": ref_state.last_clean,
        "v_clean": v_clean, "v_bad": v_bad, "x_good": x_good,
        "events": events, "after_flood": after_flood,
        "snapshot": snapshot, "diag": {k: v["values"] for k, v in rec.diag.items()},
        "outputs": rec.outputs, "nonfinite": rec.nonfinite,
    }
    flooder.close()
    node.destroy_node()
    return result


# ------------------------------------------------------------------ lockstep-noise

def lockstep_noise(out: Path, seconds: float) -> dict[str, Any]:
    """Bad messages (never a plausible message of the run: bad content, or a stamp far ahead) on every subscribed topic."""
    node = rclpy.create_node("lockstep_noise")
    topics = {"state": STATE, "reference": REFERENCE, "disturbance_estimate": ["dhat_1", "dhat_2"],
              "virtual_control": ["ur_1", "ur_2"], "command": ["v_1", "v_2"]}
    pubs = {t: node.create_publisher(JointState, f"/dobc/{t}", LOOP_QOS) for t in topics}
    end = time.monotonic() + 30
    while not all(p.get_subscription_count() >= 1 for p in pubs.values()) and time.monotonic() < end:
        spin_for(node, 0.05)
    sent: dict[str, dict[str, int]] = {t: {} for t in topics}
    far = 1000 * 1_000_000_000  # 1000 s of simulated time: far ahead of any sample of the run
    t_end = time.monotonic() + seconds
    i = 0
    while time.monotonic() < t_end and not _stop.is_set():
        for topic, labels in topics.items():
            case, cause = (CONTENT_CASES + [("ahead", "ahead")])[i % (len(CONTENT_CASES) + 1)]
            good = [0.1] * len(labels)
            if case == "ahead":
                msg = joint_state(labels, good, far + i)
            else:
                msg = bad_message(case, labels, good, far + i)
            pubs[topic].publish(msg)
            sent[topic][cause] = sent[topic].get(cause, 0) + 1
        i += 1
        spin_for(node, 0.01)
    for p in pubs.values():
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
    node.destroy_node()
    return {"sent": sent}


# ------------------------------------------------------------------ monitor

def monitor(out: Path) -> dict[str, Any]:
    node = rclpy.create_node("fault_monitor")
    rec = Recorder(node)
    for t in ("state", "command", "applied_input", "disturbance_estimate", "reference", "virtual_control"):
        rec.watch(f"/dobc/{t}")
    print("monitor ready", flush=True)
    seen = False
    while not _stop.is_set():
        rclpy.spin_once(node, timeout_sec=0.05)
        if not seen and all(len(v) >= 20 for v in rec.outputs.values()):
            seen = True
            print("monitor sees every topic", flush=True)
    res = {"outputs": rec.outputs, "nonfinite": rec.nonfinite, "diag_log": rec.diag_log}
    node.destroy_node()
    return res


# ------------------------------------------------------------------ param-storm

def param_storm(out: Path, target: str, rate: float, seconds: float, base: float) -> dict[str, Any]:
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    node = rclpy.create_node(f"param_storm_{int(base * 1000)}")
    # a reply reader deep enough for every reply in flight: the default keep-last 10 drops replies whenever this
    # client is descheduled for 0.2 s at 50 sets/s (the node did answer them: its log shows each one applied)
    client = AsyncParameterClient(node, target, qos_profile=QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000))
    if not client.wait_for_services(30.0):
        return {"error": "no parameter services"}
    answers: list[dict[str, Any]] = []
    pending: list[tuple[Any, float, float]] = []
    n = int(rate * seconds)
    t0 = time.monotonic()
    for i in range(n):
        # sleep in the executor until this set is due (woken early only by replies): a 1 ms polling loop here
        # cost the two clients much of a core between them, which the loop under test then lacked
        while (wait := t0 + i / rate - time.monotonic()) > 0:
            rclpy.spin_once(node, timeout_sec=wait)
        value = 0.1 if (i % 10 == 9 or i == n - 1) else round(base + 0.001 * i, 6)
        pending.append((client.set_parameters([Parameter("gamma", value=value)]), value, time.time()))
        for f, v, ts in [p for p in pending if p[0].done()]:
            r = f.result().results[0]
            answers.append({"value": v, "sent": ts, "answered": time.time(), "ok": r.successful, "reason": r.reason})
        pending = [p for p in pending if not p[0].done()]
    send_seconds = time.monotonic() - t0
    end = time.monotonic() + 20
    while pending and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
        for f, v, ts in [p for p in pending if p[0].done()]:
            r = f.result().results[0]
            answers.append({"value": v, "sent": ts, "answered": time.time(), "ok": r.successful, "reason": r.reason})
        pending = [p for p in pending if not p[0].done()]
    answers.sort(key=lambda a: a["sent"])
    node.destroy_node()
    return {"sent": n, "answers": answers, "unanswered": len(pending), "seconds": send_seconds}


# ------------------------------------------------------------------ param-cases

def param_cases(out: Path, target: str, cases_json: str) -> dict[str, Any]:
    """Each ``[name, value]`` set on its own; the answer, and the value read back afterwards."""
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    node = rclpy.create_node("param_cases")
    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(30.0):
        return {"error": "no parameter services"}

    def call(future: Any) -> Any:
        rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
        return future.result() if future.done() else None

    results = []
    for name, value in json.loads(cases_json):
        before = call(client.get_parameters([name]))
        r = call(client.set_parameters([Parameter(name, value=value)]))
        after = call(client.get_parameters([name]))

        def val(resp: Any) -> Any:
            return parameter_value_to_python(resp.values[0]) if resp is not None and resp.values else None

        res = r.results[0] if r is not None and r.results else None
        results.append({"name": name, "value": value, "answered": res is not None,
                        "ok": bool(res.successful) if res else None, "reason": res.reason if res else None,
                        "before": _plain(val(before)), "after": _plain(val(after))})
    node.destroy_node()
    return {"results": results}


def _plain(v: Any) -> Any:
    return list(v) if hasattr(v, "__len__") and not isinstance(v, str) else v


# ------------------------------------------------------------------ counter

def counter(out: Path, topic: str, n1: int, rate: float, pause: float, n2: int, pid: int, sig: int) -> dict[str, Any]:
    """Publish ``n1`` Int64 (0, 1, ...) at ``rate``, wait for their acknowledgement and ``pause`` s, publish ``n2``
    more at once, then send ``sig`` to ``pid`` (the recorder)."""
    from std_msgs.msg import Int64

    node = rclpy.create_node("counter")
    pub = node.create_publisher(Int64, topic, QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=n1 + n2,
                                                         reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        spin_for(node, 0.05)
    spin_for(node, 0.3)
    t0 = time.monotonic()
    for i in range(n1):
        while time.monotonic() < t0 + i / rate:
            time.sleep(0.0005)
        pub.publish(Int64(data=i))
    acked1 = pub.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
    time.sleep(pause)
    for i in range(n1, n1 + n2):
        pub.publish(Int64(data=i))
    acked2 = pub.wait_for_all_acked(rclpy.duration.Duration(seconds=20)) if n2 else True
    killed_at = time.time()
    os.kill(pid, sig)
    print(f"published {n1}+{n2} acked {acked1} {acked2}", flush=True)
    node.destroy_node()
    return {"n1": n1, "n2": n2, "acked": [acked1, acked2], "killed_at": killed_at}


def main(argv: list[str]) -> int:
    mode, out = argv[0], Path(argv[1])
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        if mode == "bad-input":
            res = bad_input(out, argv[2])
        elif mode == "lockstep-noise":
            res = lockstep_noise(out, float(argv[2]))
        elif mode == "monitor":
            res = monitor(out)
        elif mode == "param-cases":
            res = param_cases(out, argv[2], argv[3])
        elif mode == "counter":
            res = counter(out, argv[2], int(argv[3]), float(argv[4]), float(argv[5]), int(argv[6]), int(argv[7]), int(argv[8]))
        elif mode == "param-storm":
            res = param_storm(out, argv[2], float(argv[3]), float(argv[4]), float(argv[5]))
        else:
            print(f"unknown mode {mode}", file=sys.stderr)
            return 2
        tmp = out.with_suffix(".tmp")
        tmp.write_text(json.dumps(res, default=lambda o: o.tolist() if isinstance(o, np.ndarray) else str(o)))
        tmp.replace(out)
        print(f"{mode} done", flush=True)
        return 0
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
