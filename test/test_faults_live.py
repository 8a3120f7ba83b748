"""Fault injection with real DDS on loopback: bad input, node kills, parameter abuse, recorder kills, a soak.

Every test runs in its own ROS_DOMAIN_ID with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ends every
process it started by PID (test/ros_helpers.Processes). The injector, monitor and parameter clients are
the modes of test/fault_injector.py. docs/RELIABILITY.md tabulates the cases and what was measured.

Stated bounds (asserted, not tuned):

* a node's watchdog notices a dead peer at its first check after the input's age passed ``stale_after_periods``
  (5) periods: the check before saw it fresh (asserted from the age and check gap the node reports on
  /diagnostics). How long that takes from the peer's last message is DETECT_PERIODS (5 + 1 for the timer
  phase + 1 for delivery) plus the node's own scheduling delay and the message latency, which no watchdog
  can remove on a loaded 2-core machine: measured and reported, and asserted only against SANITY_PERIODS
  (4 x DETECT_PERIODS), minus any stall of every process at once (a SIGKILLed DDS participant can cause one);
* under a flood or a parameter storm the loop keeps >= 80 % of its rate: a shared 2-core machine cannot promise
  that, so bench/faults_rate.py asserts it (exit 1 below it; docs/RELIABILITY.md has its runs), and what is
  asserted here is a floor that must hold on any host: RATE_FLOOR (50 %) under a flood, STORM_FLOOR (60 %) under
  the storm;
* a log line per cause at most once a second (RateLimitedLogger), measured from the log's own stamps.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_helpers import ROOT, Processes, fresh_domain_id, node_cmd, wait_for

INJECTOR = ROOT / "test" / "fault_injector.py"
WORKING = ROOT / "config" / "paper_sec5_working.yaml"
ARM = ROOT / "config" / "manipulator.yaml"
PAPER = ROOT / "config" / "paper_sec5.yaml"
RT_RATE = 200.0       # Hz: the real-time rate four Python processes sustain here (docs/PERFORMANCE.md)
BAD_INPUT_RATE = 50.0  # Hz: the isolated nodes of the bad-input test, so that a 100x flood (5 kHz) is real
STALE = 5             # stale_after_periods, the default
DETECT_PERIODS = STALE + 2
SANITY_PERIODS = 4 * DETECT_PERIODS
RATE_FLOOR = 0.5      # under a flood: below this the loop has all but stopped
STORM_FLOOR = 0.6     # under the parameter storm (the 80 % of the README: bench/faults_rate.py)
LOG_LINE = re.compile(r"^\[(\w+)\] \[(\d+\.\d+)\] \[([^\]]+)\]: (.*)$")


def injector(*args: str) -> list[str]:
    return [sys.executable, str(INJECTOR), *args]


def overlay(tmp_path: Path, rate: float, mode: str = "realtime", name: str = "overlay.yaml", **extra: object) -> Path:
    """The params file that sets the real-time rate: ``/**: ros__parameters: control_rate: ...``."""
    p = tmp_path / name
    p.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"control_rate": rate, "time_mode": mode, **extra}}}))
    return p


def log_lines(text: str) -> list[tuple[str, float, str, str]]:
    """(severity, time, logger, message) of every rcutils log line."""
    out = []
    for line in text.splitlines():
        m = LOG_LINE.match(line.strip())
        if m:
            out.append((m.group(1), float(m.group(2)), m.group(3), m.group(4)))
    return out


def assert_rate_limited(text: str, what: str) -> dict[str, int]:
    """Every ``rejected message on <topic>: <cause>`` log line of a cause is >= 1 s after the previous one."""
    last: dict[str, float] = {}
    lines: dict[str, int] = {}
    for _, t, _, msg in log_lines(text):
        m = re.match(r"rejected message on (\S+): ([^:]*)", msg)
        if not m:
            continue
        key = f"{m.group(1)}: {m.group(2)}"
        assert t - last.get(key, -1e9) >= 0.999, f"{what}: two log lines for {key!r} within {t - last[key]:.3f} s"
        last[key] = t
        lines[key] = lines.get(key, 0) + 1
    return lines


def read_json(path: Path, timeout: float = 60) -> dict:
    assert wait_for(path.exists, timeout), f"{path} not written"
    return json.loads(path.read_text())


def children(pid: int) -> list[int]:
    """Direct children of ``pid`` (Linux /proc)."""
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


# ====================================================================== bad input

ROLES = {"plant": "plant_simulator", "observer": "disturbance_observer", "controller": "adaptive_fuzzy_controller",
         "reference": "reference_generator"}
NS = {role: f"/fi_{role}" for role in ROLES}


@pytest.mark.timeout(150)
def test_bad_input_on_every_subscribed_topic_is_rejected_counted_and_rate_limited(tmp_path):
    """Four isolated real-time nodes, each fed by the injector on every topic it subscribes: every bad message is
    refused and counted under its cause, nothing bad reaches the math or the outputs, the log is rate-limited, a
    clean message afterwards is used at once, and a 100x flood neither stops the loop nor a clean message after it."""
    from dobc_ros.core.build import build_reference
    from dobc_ros.core.config import load_params_file, validate

    from fault_injector import CONTENT_CASES, REPEATS, STAMP_CASES

    ov = overlay(tmp_path, BAD_INPUT_RATE, start_after_subscribers=1)  # the isolated plant's only peer is the injector
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"rate": BAD_INPUT_RATE, "namespaces": NS}))
    out = tmp_path / "bad.json"
    with Processes(logdir=tmp_path) as procs:
        # the isolated reference generator runs on its timer (realtime_trigger: timer): the injector feeds it one clean
        # state (its t = 0), and its stamp checks are those of the timer path; sample-driven nodes are tested live below
        ref_ov = overlay(tmp_path, BAD_INPUT_RATE, name="ref_overlay.yaml", realtime_trigger="timer")
        for role, node in ROLES.items():
            extra = ["--params-file", str(ref_ov)] if role == "reference" else []
            procs.start(role, node_cmd(node, "--params-file", str(ARM), "--params-file", str(ov), *extra, namespace=NS[role]))
        inj = procs.start("injector", injector("bad-input", str(out), str(spec)))
        assert wait_for(lambda: inj.poll() is not None, 120), procs.log("injector")
        assert inj.returncode == 0, procs.log("injector")
        for role in ROLES:
            assert procs.procs[role].poll() is None, f"{role} died:\n{procs.log(role)}"
        logs = {role: procs.log(role) for role in ROLES}
    res = json.loads(out.read_text())
    T = 1.0 / BAD_INPUT_RATE

    # nothing non-finite was ever published, and every node kept publishing
    assert res["nonfinite"] == {}, res["nonfinite"]
    for topic, msgs in res["outputs"].items():
        assert len(msgs) > 20, topic

    # per topic: every clean message accepted, every bad one refused under its cause (exact counts before the floods)
    node_of = {NS[r]: f"{NS[r]}/{n}" for r, n in ROLES.items()}
    content = {c for _, c in CONTENT_CASES}
    for name, t in res["targets"].items():
        ns, topic = name.rsplit("/", 1)
        snap = res["snapshot"][node_of[ns]]
        final = res["diag"][node_of[ns]]
        causes = content | {c for k, c in STAMP_CASES if not (ns == NS["reference"] and k in ("backwards", "repeat"))}
        if ns == NS["plant"]:
            causes.add("stamp matches no recent state sample")
        expected = {c: REPEATS * sum(1 for _, cc in CONTENT_CASES + STAMP_CASES if cc == c) for c in causes}
        if ns == NS["plant"]:
            expected["stamp matches no recent state sample"] = REPEATS
        got = {k[len(f"rejected[{topic}: "):-1]: int(v) for k, v in snap.items() if k.startswith(f"rejected[{topic}: ")}
        assert got == expected, f"{name}: refusals counted {got}, sent {expected}"
        # after the flood: the non-finite count grew by what the middleware delivered (keep-last 100 drops the rest)
        delivered = int(final[f"rejected[{topic}: non-finite value]"]) - expected["non-finite value"]
        assert 0 < delivered <= t["flood_sent"], (name, delivered, t["flood_sent"])
        assert t["flood_sent"] / t["flood_seconds"] >= 0.9 * 100 * BAD_INPUT_RATE, (name, t["flood_seconds"])
        # every clean message was accepted: before, between and after the floods
        assert int(final[f"accepted[{topic}]"]) == t["clean"], (name, final.get(f"accepted[{topic}]"), t["clean"])
        t["delivered"] = delivered

    # the math never saw a bad value: the plant applied exactly the clean command or zero (stale), never the
    # bad stamps' [7, 1.5]; the controller's e = yd - y is that of the clean state and reference
    applied = np.array([v for _, _, v in res["outputs"][f"{NS['plant']}/applied_input"]])
    is_clean = np.all(applied == res["v_clean"], axis=1)
    is_zero = np.all(applied == 0.0, axis=1)
    assert np.all(is_clean | is_zero), applied[~(is_clean | is_zero)][:5]
    err = np.array([v for _, _, v in res["outputs"][f"{NS['controller']}/tracking_error"]])
    assert np.all(err[:, :2] == [0.0, -0.1]), err[np.any(err[:, :2] != [0.0, -0.1], axis=1)][:5]
    # the reference took its t = 0 from the one clean state, not from any of the bad ones (a future stamp included)
    values, _ = validate(load_params_file(ARM))
    ref = build_reference(values)
    refs = res["outputs"][f"{NS['reference']}/reference"]
    t0 = res["ref_t0"]
    assert refs and all(s >= t0 for _, s, _ in refs)
    for _, s, v in refs[:50]:
        np.testing.assert_allclose(v, ref((s - t0) * 1e-9, 2).ravel(), rtol=0, atol=1e-12)

    # a clean message right after a flood is used at once: the next output answers exactly it
    after = res["after_flood"]
    for ns, topic, out_topic in ((NS["controller"], "state", "command"), (NS["observer"], "state", "disturbance_estimate")):
        a = after[f"{ns}/{topic}"]
        first = [s for rt, s, _ in res["outputs"][f"{ns}/{out_topic}"] if rt >= a["sent_at"] - int(5e6)]
        assert first and first[0] == a["clean_stamp"], (ns, topic, first[:3], a)
    a = after[f"{NS['plant']}/command"]
    nxt = [v for rt, _, v in res["outputs"][f"{NS['plant']}/applied_input"] if rt >= a["sent_at"]][:3]
    assert res["v_clean"] in nxt, nxt
    a = after[f"{NS['reference']}/state"]
    assert refs[0][0] - a["sent_at"] <= 3 * T * 1e9, "the reference did not start at once after its clean state"

    # the loop kept its rate under every flood that leaves it an input to work with: it must keep working (>= half
    # its rate, asserted); the stated 80 % is asserted by bench/faults_rate.py (a shared 2-core host cannot promise it)
    ev = dict((k, v) for k, v in res["events"])
    heartbeat = {f"{NS['controller']}/reference": f"{NS['controller']}/command",
                 f"{NS['controller']}/disturbance_estimate": f"{NS['controller']}/command",
                 f"{NS['observer']}/virtual_control": f"{NS['observer']}/disturbance_estimate",
                 f"{NS['plant']}/command": f"{NS['plant']}/state"}
    for flooded, beat in heartbeat.items():
        t0_, t1_ = ev[f"flood start {flooded}"], ev[f"flood end {flooded}"]
        n = sum(1 for rt, _, _ in res["outputs"][beat] if t0_ <= rt < t1_)
        expected_n = (t1_ - t0_) * 1e-9 * BAD_INPUT_RATE
        res["targets"][flooded]["beat_ratio"] = n / expected_n
        assert n >= RATE_FLOOR * expected_n - 1, f"flood on {flooded}: {n} of {expected_n:.1f} outputs on {beat}"

    # at most one log line per second per cause
    for role, text in logs.items():
        lines = assert_rate_limited(text, role)
        assert lines, f"{role} logged no refusal"
    (tmp_path / "bad_summary.json").write_text(json.dumps(res["targets"], indent=1))
    print(json.dumps(res["targets"], indent=1), f"load average {os.getloadavg()[0]:.1f}")


# ====================================================================== node faults

def rt_config(tmp_path: Path, base: Path = ARM, rate: float = RT_RATE) -> Path:
    """``base`` with ``control_rate: rate`` (one file, for dobc-launch)."""
    doc = yaml.safe_load(base.read_text())
    doc["/**"]["ros__parameters"]["control_rate"] = rate
    p = tmp_path / f"rt_{base.stem}.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def start_loop(procs: Processes, tmp_path: Path) -> Path:
    ov = overlay(tmp_path, RT_RATE)
    for name in ROLES.values():
        procs.start(name, node_cmd(name, "--params-file", str(ARM), "--params-file", str(ov)))
    return ov


def start_monitor(procs: Processes, tmp_path: Path, name: str = "monitor") -> Path:
    out = tmp_path / f"{name}.json"
    procs.start(name, injector("monitor", str(out)))
    assert wait_for(lambda: "monitor ready" in procs.log(name), 60), procs.log(name)
    return out


def stop_monitor(procs: Processes, name: str, out: Path) -> dict:
    procs.procs[name].send_signal(signal.SIGINT)
    procs.procs[name].wait(60)
    return read_json(out)


def first_status(text: str, message: str, after: float) -> float | None:
    """Time of the first ``status: <message>`` log line after ``after`` (s since the epoch)."""
    for _, t, _, msg in log_lines(text):
        if t > after and msg.startswith(f"status: {message}"):
            return t
    return None


#: victim -> (its output, [(watcher, the status it reports, the input age whose stale_since stamps the onset)])
KILLS = {
    "adaptive_fuzzy_controller": ("command", [("plant_simulator", "no command for more than 5 periods: applying zero input", "command"),
                                              ("disturbance_observer", "no fresh virtual_control input: estimate held", None)]),
    "disturbance_observer": ("disturbance_estimate", [("adaptive_fuzzy_controller", "disturbance estimate stale or missing: using Dhat = 0", "dhat")]),
    "plant_simulator": ("state", [("adaptive_fuzzy_controller", "no state for more than 5 periods: not commanding", "state"),
                                  ("disturbance_observer", "no state for more than 5 periods: estimate held, not published", "state")]),
    "reference_generator": ("reference", [("adaptive_fuzzy_controller", "reference stale: holding the newest", "reference")]),
}


@pytest.mark.timeout(180)
def test_sigkill_each_node_in_turn_peers_detect_it_go_safe_and_resume_on_restart(tmp_path):
    """Real time at 200 Hz (arm plant): SIGKILL one node at a time, 1.5 s outage, restart it."""
    T = 1.0 / RT_RATE
    outage = 1.5
    kills: dict[str, dict] = {}
    lives = {name: [name] for name in ROLES.values()}  # one log per incarnation: a restart must not overwrite it

    def log(procs: Processes, name: str) -> str:
        return "".join(procs.log(n) for n in lives[name])

    with Processes(logdir=tmp_path) as procs:
        mon = start_monitor(procs, tmp_path)
        start_loop(procs, tmp_path)
        assert wait_for(lambda: "monitor sees every topic" in procs.log("monitor"), 60), procs.log("monitor")
        time.sleep(1.0)
        for victim in KILLS:
            p = procs.procs[lives[victim][-1]]
            os.kill(p.pid, signal.SIGKILL)
            t_kill = time.time()  # after the signal is sent (this process may be descheduled between the two)
            p.wait(10)
            time.sleep(outage)
            t_restart = time.time()
            lives[victim].append(f"{victim}.{len(lives[victim])}")
            procs.start(lives[victim][-1], node_cmd(victim, "--params-file", str(ARM), "--params-file", str(tmp_path / "overlay.yaml")))
            # the loop resumes: the watchers log "status: ok" again
            for watcher, _, _ in KILLS[victim][1]:
                assert wait_for(lambda w=watcher: first_status(log(procs, w), "ok", t_restart) is not None, 60), \
                    f"{watcher} never back to ok after {victim} restarted:\n{log(procs, watcher)[-3000:]}"
            kills[victim] = {"kill": t_kill, "restart": t_restart, "resumed": time.time()}
            time.sleep(1.5)
        time.sleep(1.5)  # the monitor discovers the last restarted node too (it once missed it in 1.5 s)
        data = stop_monitor(procs, "monitor", mon)
        logs = {n: log(procs, n) for n in ROLES.values()}
        for name in ROLES.values():
            assert procs.procs[lives[name][-1]].poll() is None, f"{name} died:\n{logs[name][-3000:]}"
    out = data["outputs"]
    assert data["nonfinite"] == {}
    # the plant's time never leads the wall clock, also across its restart: no state arrives before its stamp
    early = [1e-6 * (st - rt) for rt, st, _ in out["/dobc/state"] if rt < st]
    assert not early, f"{len(early)} state samples received up to {max(early):.3f} ms before their stamp"
    report = {}
    for victim, (topic, watchers) in KILLS.items():
        k = kills[victim]
        # the stamp of the victim's last message (its sample time: the monitor may receive it late)
        last = max(st for rt, st, _ in out[f"/dobc/{topic}"] if rt < k["restart"] * 1e9) * 1e-9
        # silent once killed. Within a period of kill() returning, a victim was seen to answer one more state sample
        # (0.55 and 0.9 ms after, in 2 of ~10 runs; not explained: SIGKILL is asynchronous, see docs/RELIABILITY.md)
        assert last < k["kill"] + T, f"{victim} published after SIGKILL: last stamp {last:.4f} > kill {k['kill']:.4f} + T"
        for watcher, status, age in watchers:
            # the onset is stamped on /diagnostics: stale_since_<input> (the first tick that saw the input too old) or
            # status_since (the status change; its log line may be rate-limited away, and a status may combine causes)
            during = [(msg, v) for rt, name, _, msg, v in data["diag_log"]
                      if name == f"/dobc/{watcher}" and last * 1e9 < rt < (k["restart"] + 1.5) * 1e9]
            assert any(status in msg for msg, _ in during), f"{watcher} never reported {status!r} after {victim} died"
            key = f"stale_since_{age}"
            said = [float(v[key]) for _, v in during if v.get(key, "-") != "-" and float(v[key]) > last - 0.05] if age else \
                [float(v["status_since"]) for msg, v in during if msg == status]
            assert said, f"{watcher}: no onset of {status!r} on /diagnostics"
            t = said[0]
            # a SIGKILLed participant can stall every other process (Fast DDS, see docs/RELIABILITY.md): the stall,
            # seen as the largest gap in a surviving timer-driven publisher's stamps, is not the watchdog's
            clock = "reference" if victim == "plant_simulator" else "state"
            stamps = sorted(st * 1e-9 for _, st, _ in out[f"/dobc/{clock}"] if last - 1.0 < st * 1e-9 < t + 0.5)
            gaps = [b - a for a, b in zip(stamps, stamps[1:]) if b > last and a < t]
            stall = max(0.0, max(gaps, default=T) - T)
            raw = (t - last) / T
            periods = (t - last - stall) / T
            row = {"periods": round(periods, 2), "raw": round(raw, 2), "stall_s": round(stall, 3)}
            if age:
                # the watchdog acts at its first chance: the tick before the detecting one still saw the input
                # fresh (age at detection - limit <= time since that tick; the node's own lateness and the
                # delivery of the victim's last message are not the watchdog's and are reported, not bounded)
                seen = next(v for _, v in during if v.get(key, "-") != "-" and float(v[key]) == t)
                age_ms, gap_ms = float(seen[f"stale_age_{age}_ms"]), float(seen[f"stale_check_gap_{age}_ms"])
                limit_ms = 1e3 * STALE * T
                row.update(age_ms=age_ms, check_gap_ms=gap_ms)
                assert limit_ms < age_ms <= limit_ms + gap_ms + 1.0, \
                    f"{watcher}: {age} stale at age {age_ms:.1f} ms, limit {limit_ms:.1f} ms, previous check {gap_ms:.1f} ms before"
            report[f"{victim} -> {watcher}"] = row
            # and noticed it within a bound that only a broken watchdog (or a frozen machine) exceeds
            assert periods <= SANITY_PERIODS, f"{watcher} took {periods:.1f} periods (> {SANITY_PERIODS}) to notice {victim} had died"
        # after the restart the victim publishes again
        assert any(rt > k["restart"] * 1e9 for rt, _, _ in out[f"/dobc/{topic}"]), f"{victim} silent after restart"
        # what was sampled (stamps) between 0.3 s after the kill and the restart
        window = lambda name, k=k, lo=0.3: [(rt, s, v) for rt, s, v in out[f"/dobc/{name}"] if (k["kill"] + lo) * 1e9 < s < k["restart"] * 1e9]
        if victim == "adaptive_fuzzy_controller":
            applied = np.array([v for _, _, v in window("applied_input")])
            assert len(applied) > 0.5 * (outage - 0.3) * RT_RATE and np.all(applied == 0.0), "the plant did not apply zero input"
            dh = np.array([v for _, _, v in window("disturbance_estimate")])
            assert len(dh) and np.all(dh == dh[0]), f"the observer did not hold Dhat: {np.ptp(dh, axis=0)}"
        elif victim == "plant_simulator":
            assert not window("command"), "the controller kept commanding without state"
            assert not window("disturbance_estimate"), "the observer kept publishing without state"
        else:  # the controller goes on commanding (with Dhat = 0, or with the newest reference) to the end of the outage
            late = window("command", lo=outage - 0.4)
            assert window("command") and late, f"the controller stopped commanding without {victim}"
    # a restarted observer starts again from its parameters: its first estimate is Dhat(0) of the config
    # (the log says so: its first samples go out before the monitor has discovered the new publisher)
    dhat0 = yaml.safe_load(ARM.read_text())["/**/disturbance_observer"]["ros__parameters"]["initial_disturbance_estimate"]
    init = [msg for _, _, _, msg in log_lines(logs["disturbance_observer"]) if msg.startswith("estimate initialised")]
    assert len(init) == 2, init  # the first start and the restart
    for msg in init:
        got = [float(v) for v in re.search(r"Dhat = \[(.*)\]", msg).group(1).split(",")]
        np.testing.assert_allclose(got, dhat0, rtol=0, atol=1e-9)
    print("detection [periods]:", report)
    (tmp_path / "detect.json").write_text(json.dumps(report))


# ====================================================================== dobc-launch: respawn, exit 4, no orphans, exposure

def launch(procs: Processes, tmp_path: Path, name: str, *args: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "dobc_ros.launcher", "--config", str(rt_config(tmp_path)), "--mode", "realtime",
           "--domain-id", str(procs.domain_id), "--log-dir", str(tmp_path / name), *args]
    return procs.start(name, cmd)


def node_children(pid: int) -> dict[str, int]:
    return {n: c for c in children(pid) for n in ROLES.values() if f"dobc_ros.nodes.{n}" in cmdline(c)}


@pytest.mark.timeout(150)
def test_launcher_respawns_dead_nodes_and_leaves_no_orphan(tmp_path):
    with Processes(logdir=tmp_path) as procs:
        mon = start_monitor(procs, tmp_path)
        p = launch(procs, tmp_path, "launch", "--duration", "15", "--respawn")
        assert wait_for(lambda: len(node_children(p.pid)) == 4, 60)
        assert wait_for(lambda: "monitor sees every topic" in procs.log("monitor"), 60), procs.log("monitor")
        first = node_children(p.pid)
        # exposure: localhost discovery and the domain id from the flag, in every child's environment
        for pid in first.values():
            env = dict(e.split("=", 1) for e in Path(f"/proc/{pid}/environ").read_bytes().decode().split("\0") if "=" in e)
            assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"] == str(procs.domain_id)
        seen = set(first.values())
        for victim in ("adaptive_fuzzy_controller", "plant_simulator"):
            time.sleep(1.0)
            t_kill = time.time()
            os.kill(node_children(p.pid)[victim], signal.SIGKILL)
            assert wait_for(lambda v=victim: node_children(p.pid).get(v) not in (None, *seen), 30), procs.log("launch")  # one snapshot
            seen |= set(node_children(p.pid).values())
            # the loop resumes: new commands, answering new states, after the restart
            assert wait_for(lambda t=t_kill: "monitor sees every topic" in procs.log("monitor") and
                            (tmp_path / "launch" / "plant_simulator.log").exists(), 30)
        assert wait_for(lambda: p.poll() is not None, 90), procs.log("launch")
        data = stop_monitor(procs, "monitor", mon)
    log = procs.log("launch")
    assert p.returncode == 0, log
    assert "adaptive_fuzzy_controller died (code -9); respawning" in log and "plant_simulator died (code -9); respawning" in log
    assert not [pid for pid in seen if alive(pid)], "orphans left"
    cmd = np.array([rt for rt, _, _ in data["outputs"]["/dobc/command"]]) * 1e-9
    assert cmd.size and cmd.max() > t_kill + 1.0, "no commands after the plant was respawned"


@pytest.mark.timeout(120)
def test_launcher_without_respawn_exits_4_and_sigkilled_launcher_leaves_no_orphan(tmp_path):
    with Processes(logdir=tmp_path) as procs:
        p = launch(procs, tmp_path, "launch", "--duration", "60")
        assert wait_for(lambda: len(node_children(p.pid)) == 4, 60)
        time.sleep(2.0)
        kids = node_children(p.pid)
        os.kill(kids["disturbance_observer"], signal.SIGKILL)
        assert wait_for(lambda: p.poll() is not None, 30), procs.log("launch")
        assert p.returncode == 4, procs.log("launch")
        assert "disturbance_observer died (code -9); ending the run" in procs.log("launch")
        assert not [pid for pid in kids.values() if alive(pid)], "orphans left after exit 4"
        # the launcher itself SIGKILLed: its children get SIGTERM (PR_SET_PDEATHSIG) and end
        q = launch(procs, tmp_path, "launch2", "--duration", "60")
        assert wait_for(lambda: len(node_children(q.pid)) == 4, 60)
        kids = node_children(q.pid)
        os.kill(q.pid, signal.SIGKILL)
        assert wait_for(lambda: not [pid for pid in kids.values() if alive(pid)], 20), \
            f"orphans after SIGKILL of the launcher: {[cmdline(c) for c in kids.values() if alive(c)]}"


def test_launcher_exposure_flags(tmp_path, monkeypatch):
    from dobc_ros.launcher import Launch, LaunchError, main

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # as CI exports it
    cfg = str(rt_config(tmp_path))
    assert Launch(cfg, "realtime", 1.0).env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert Launch(cfg, "realtime", 1.0, network=True).env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE")
    assert Launch(cfg, "realtime", 1.0).env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert Launch(cfg, "realtime", 1.0, domain_id=42).env["ROS_DOMAIN_ID"] == "42"
    # --transport udp-loopback: the shipped profile, discovery SUBNET (the profile keeps it on 127.0.0.1)
    from dobc_ros.launch_table import profile_variable

    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "1")  # deprecated, and honoured by Jazzy's rcl: the launcher drops it
    env = Launch(cfg, "realtime", 1.0, transport="udp-loopback").env
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and "ROS_LOCALHOST_ONLY" not in env
    monkeypatch.delenv("ROS_LOCALHOST_ONLY")
    profile = Path(env[profile_variable(env)])
    assert profile.name == "fastdds_udp_loopback.xml" and "<address>127.0.0.1</address>" in profile.read_text()
    for bad, why in ((dict(network=True), "contradicts --network"), (dict(transport="shm"), "must be one of")):
        with pytest.raises(LaunchError, match=why):
            Launch(cfg, "realtime", 1.0, **({"transport": "udp-loopback"} | bad))
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
    with pytest.raises(LaunchError, match="is a Fast DDS profile"):
        Launch(cfg, "realtime", 1.0, transport="udp-loopback")
    monkeypatch.delenv("RMW_IMPLEMENTATION")
    r = subprocess.run([sys.executable, "-m", "dobc_ros.launcher", "--config", cfg, "--domain-id", "300"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "must be in 0..232" in r.stderr
    with pytest.raises(SystemExit):
        main(["--config", cfg, "--domain-id", "x"])


@pytest.mark.timeout(120)
def test_launcher_composed_starts_one_process_of_the_four_nodes(tmp_path):
    """dobc-launch --composed: one child, the composed module in /dobc, whose params file still holds the launcher's
    values per node (read from the running child's command line, not from the launcher's internals)."""
    with Processes(logdir=tmp_path) as procs:
        p = launch(procs, tmp_path, "launch", "--duration", "60", "--composed")
        assert wait_for(lambda: any("dobc_ros.nodes.composed" in cmdline(c) for c in children(p.pid)), 60), procs.log("launch")
        kids = children(p.pid)
        cmd = Path(f"/proc/{kids[0]}/cmdline").read_bytes().decode().split("\0")[:-1]
        assert len(kids) == 1 and cmd[1:3] == ["-m", "dobc_ros.nodes.composed"] and "__ns:=/dobc" in cmd, (kids, cmd)
        doc = yaml.safe_load(Path(cmd[-1]).read_text())
        assert set(doc) == {f"/dobc/{n}" for n in ROLES.values()} and doc["/dobc/plant_simulator"]["ros__parameters"]["stop_time"] == 60.0
        procs.stop("launch")
        assert wait_for(lambda: not alive(kids[0]), 20), "the composed process outlived the launcher"


# ====================================================================== parameters

@pytest.mark.timeout(150)
def test_parameter_abuse_is_answered_with_reasons_and_a_storm_keeps_the_loop(tmp_path):
    ctrl, obs, plant = "/dobc/adaptive_fuzzy_controller", "/dobc/disturbance_observer", "/dobc/plant_simulator"
    cases = {
        ctrl: [["gamma", "fast"], ["gamma", True], ["gamma", 0.1], ["gamma", 0.4], ["gamma", float("nan")], ["k", [-1.0]],
               ["k", [1.0, 2.0]], ["delta", -1.0], ["n", 3], ["control_rate", 100.0], ["no_such_parameter", 1.0],
               ["observer_gain", [300.0]], ["stale_after_periods", 0], ["stale_after_periods", 2.5]],
        obs: [["observer_gain", [1.0]], ["observer_gain", [200.0, 1.0, 2.0, 200.0]], ["observer_gain", "big"]],
        plant: [["saturation_lower", [30.0, 30.0]], ["saturation_upper", [1.0]], ["plant", "two_link_arm_vertical"]],
    }
    with Processes(logdir=tmp_path) as procs:
        mon = start_monitor(procs, tmp_path)
        start_loop(procs, tmp_path)
        assert wait_for(lambda: "monitor sees every topic" in procs.log("monitor"), 60), procs.log("monitor")
        results = {}
        for node, cs in cases.items():
            out = tmp_path / f"cases{len(results)}.json"
            r = subprocess.run(injector("param-cases", str(out), node, json.dumps(cs)), env=procs.env, capture_output=True,
                               text=True, timeout=90)
            assert r.returncode == 0, r.stderr
            results[node] = json.loads(out.read_text())["results"]
        t_base = time.time()
        time.sleep(2.0)
        t_storm = time.time()
        a = procs.start("storm_a", injector("param-storm", str(tmp_path / "a.json"), ctrl, "50", "4.0", "3.0"))
        b = procs.start("storm_b", injector("param-storm", str(tmp_path / "b.json"), ctrl, "50", "3.5", "5.0"))
        assert wait_for(lambda: a.poll() is not None and b.poll() is not None, 90)
        t_end = time.time()
        final = subprocess.run(injector("param-cases", str(tmp_path / "final.json"), ctrl, json.dumps([["gamma", 0.1]])),
                               env=procs.env, capture_output=True, text=True, timeout=60)
        assert final.returncode == 0
        time.sleep(1.0)
        data = stop_monitor(procs, "monitor", mon)
        ctrl_log = procs.log("adaptive_fuzzy_controller")
    # every refusal has a reason and kept the old value; nothing refused was applied
    for rs in results.values():
        for r in rs:
            assert r["answered"], r
            assert r["ok"] is False, r
            assert r["reason"], r
            assert r["after"] == r["before"], r
    reasons = {(r["name"], str(r["value"])): r["reason"] for rs in results.values() for r in rs}
    assert "Theorem 2" in reasons[("gamma", "0.4")] and "Hurwitz" in reasons[("k", "[-1.0]")]
    assert "read-only" in reasons[("n", "3")] and "read-only" in reasons[("control_rate", "100.0")]
    assert "K - I > 0" in reasons[("observer_gain", "[1.0]")] and "symmetric" in reasons[("observer_gain", "[200.0, 1.0, 2.0, 200.0]")]
    assert "saturation_lower must be <= saturation_upper" in reasons[("saturation_lower", "[30.0, 30.0]")]
    # names a node does not declare are refused by rclpy before any callback of ours runs: its reason is terse
    # ("Invalid access to undeclared parameter(s)"), but it is a reason, and the value does not exist to change
    assert "undeclared" in reasons[("no_such_parameter", "1.0")] and "undeclared" in reasons[("observer_gain", "[300.0]")]
    applied = [m for _, _, _, m in log_lines(ctrl_log) if m.startswith("parameter ") and " applied " in m]
    assert all("gamma" in m for m in applied), applied  # only the storm's accepted gamma values ever reached the loop
    # the storm: every set answered; the final value is the last accepted one; the loop kept its rate
    sa, sb = read_json(tmp_path / "a.json"), read_json(tmp_path / "b.json")
    for s in (sa, sb):
        assert s["unanswered"] == 0 and len(s["answers"]) == s["sent"], s.get("unanswered")
        for ans in s["answers"]:
            assert ans["ok"] == (ans["value"] != 0.1), ans
            assert ans["ok"] or "Theorem 2" in ans["reason"], ans
    last_ok = max((x for x in sa["answers"] + sb["answers"] if x["ok"]), key=lambda x: x["answered"])
    assert sa["answers"][-1]["ok"] is False  # the last set sent was refused: the last accepted one must stay
    got = json.loads((tmp_path / "final.json").read_text())
    gamma = [m for m in applied if m.startswith("parameter gamma")][-1]
    assert f"-> {last_ok['value']} (" in gamma, (gamma, last_ok)  # the log ends with the value in use (held lines: 1/s)
    assert got["results"][0]["before"] == last_ok["value"] and got["results"][0]["ok"] is False
    cmd = np.array([rt for rt, _, _ in data["outputs"]["/dobc/command"]]) * 1e-9
    base = np.sum((cmd > t_base) & (cmd < t_storm)) / (t_storm - t_base)
    storm = np.sum((cmd > t_storm + 1.0) & (cmd < t_end - 1.0)) / (t_end - t_storm - 2.0)
    rate = (sa["sent"] + sb["sent"]) / max(sa["seconds"], sb["seconds"])
    print(f"storm {rate:.0f} sets/s: loop {storm:.1f} Hz vs {base:.1f} Hz before")
    (tmp_path / "storm.json").write_text(json.dumps({"sets_per_s": rate, "base_hz": base, "storm_hz": storm}))
    assert rate >= 90
    # the storm's own cost in the controller is ~0.1 ms a set (live cross_check of the touched conditions only, the
    # applied-change log held to 1 line/s); what remains is the two client processes competing for the 2 cores.
    # Measured 87 % at load ~3; the old defect (full cross_check + a 0.9 ms log line per set) gave 37-61 %.
    # the stated 80 % is asserted by bench/faults_rate.py; here the floor that must hold on any host
    assert storm >= STORM_FLOOR * base, f"a {rate:.0f} sets/s storm slowed the controller to {storm / base:.0%} of its rate"


# ====================================================================== data: the recorder under signals

def _counter_bag(tmp_path: Path, sig: int, n1: int, n2: int, pause: float) -> tuple[Processes, Path, dict]:
    out = tmp_path / "bag"
    with Processes(logdir=tmp_path) as procs:
        rec = procs.start("recorder", [sys.executable, "-m", "msg_tools.cli", "bag", "record", "-o", str(out), "/fi_counter",
                                       "--timeout", "30"])
        res = tmp_path / "counter.json"
        procs.start("counter", injector("counter", str(res), "/fi_counter", str(n1), "200", str(pause), str(n2), str(rec.pid), str(sig)))
        assert wait_for(lambda: rec.poll() is not None, 60), procs.log("recorder") + procs.log("counter")
        info = subprocess.run([sys.executable, "-m", "msg_tools.cli", "bag", "info", str(out)], env=procs.env,
                              capture_output=True, text=True, timeout=60)
        return procs, out, {"rc": rec.returncode, "info": info, "counter": read_json(res)}


def _bag_values(out: Path) -> list[int]:
    from msg_tools.bag import open_reader, typestore

    store = typestore()
    reader = open_reader(out)
    try:
        return [store.deserialize_cdr(raw, c.msgtype).data for c, _, raw in reader.messages()]
    finally:
        reader.close()


@pytest.mark.timeout(90)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_recorder_signalled_keeps_every_message(tmp_path, sig):
    """600 messages over 3 s (so several periodic flushes happen mid-recording), then the signal: all 600, in order,
    in a complete bag (metadata.yaml, MCAP summary) that rosbags and the mcap package both read."""
    from mcap.reader import make_reader

    procs, out, r = _counter_bag(tmp_path, int(sig), 600, 0, 0.0)
    assert r["rc"] == 0, procs.log("recorder")
    assert (out / "metadata.yaml").is_file()
    assert _bag_values(out) == list(range(600))
    with open(next(out.glob("*.mcap")), "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_summary().statistics.message_count == 600
        assert len(reader.get_summary().chunk_indexes) >= 2  # flushed chunk by chunk, not one 1 MiB chunk at the end
    assert "Messages:          600" in r["info"].stdout


@pytest.mark.timeout(90)
def test_recorder_sigkilled_keeps_everything_flushed_and_bag_info_reports_it(tmp_path):
    """400 messages over 2 s, acknowledged, then more than FLUSH_PERIOD of quiet, then 100 more at once and SIGKILL
    right after their acknowledgement: the 400 must all be there (they were flushed); of the last 100, what was
    flushed is there, in order; bag info reports the bag (no metadata.yaml) instead of failing."""
    from msg_tools.bag import FLUSH_PERIOD

    procs, out, r = _counter_bag(tmp_path, int(signal.SIGKILL), 400, 100, FLUSH_PERIOD + 0.5)
    assert r["rc"] == -9
    assert not (out / "metadata.yaml").exists()
    got = _bag_values(out)
    assert got == list(range(len(got))), "the readable part is not a prefix in order"
    assert len(got) >= 400, f"only {len(got)} of the 400 flushed messages survived"
    assert r["info"].returncode == 0, r["info"].stderr
    assert f"Messages:          {len(got)}" in r["info"].stdout and "Recovered:         yes" in r["info"].stdout
    assert "Topic: /fi_counter | Type: std_msgs/msg/Int64" in r["info"].stdout
    (tmp_path / "kept.json").write_text(json.dumps({"kept": len(got), "sent": 500}))
    print(f"SIGKILL: {len(got)} of 500 kept (400 flushed before, 100 in the last second)")


# ====================================================================== soak (60 s in CI; bench/soak.py for >= 10 min)

@pytest.mark.soak
@pytest.mark.timeout(150)
def test_soak_60_seconds(tmp_path):
    """bench/soak.py for 60 s with --floors-only: memory, deaths, ticks and input ages must hold (exit 0). The trend in
    deadline misses is not judged here: 60 s on a shared host cannot separate it from the host's noise (measured:
    per-second miss rates of 0.34 in the first quarter and 0.005 in the last in one run, the reverse in two CI runs);
    the >= 10 min run of bench/soak.py asserts it (docs/RELIABILITY.md)."""
    out = tmp_path / "soak.json"
    p = subprocess.run([sys.executable, str(ROOT / "bench" / "soak.py"), "--duration", "60", "--floors-only", "--out", str(out),
                        "--domain-id", str(fresh_domain_id())], capture_output=True, text=True, timeout=140, cwd=ROOT)
    print(p.stdout[-4000:], p.stderr[-2000:])
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    report = json.loads(out.read_text())
    assert set(report["summary"]["nodes"]) == set(ROLES.values()) and report["summary"]["died"] == {}
