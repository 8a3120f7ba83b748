"""Fault injection with real DDS on loopback: bad input, node kills, parameter abuse, recorder kills, a soak.

Every test runs in its own ROS_DOMAIN_ID with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ends every
process it started by PID (test/ros_helpers.Processes). The injector, monitor and parameter clients are
the modes of test/fault_injector.py. docs/RELIABILITY.md tabulates the cases and what was measured.

Stated bounds (asserted, not tuned):

* DETECT_PERIODS: a node notices a dead peer within ``stale_after_periods`` (5) + 3 periods of its
  last message (5 to go stale, 1 for the timer phase, 2 of scheduling slack on a loaded 2-core machine);
* RATE_TOLERANCE: under a flood or a parameter storm the loop keeps >= 80 % of its rate;
* a log line per cause at most once a second (RateLimitedLogger), measured from the log's own stamps.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_helpers import ROOT, Processes, node_cmd, wait_for

INJECTOR = ROOT / "test" / "fault_injector.py"
WORKING = ROOT / "config" / "paper_sec5_working.yaml"
ARM = ROOT / "config" / "manipulator.yaml"
PAPER = ROOT / "config" / "paper_sec5.yaml"
RT_RATE = 200.0       # Hz: the real-time rate four Python processes sustain here (docs/PERFORMANCE.md)
BAD_INPUT_RATE = 50.0  # Hz: the isolated nodes of the bad-input test, so that a 100x flood (5 kHz) is real
STALE = 5             # stale_after_periods, the default
DETECT_PERIODS = STALE + 3
RATE_TOLERANCE = 0.8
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

    ov = overlay(tmp_path, BAD_INPUT_RATE)
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"rate": BAD_INPUT_RATE, "namespaces": NS}))
    out = tmp_path / "bad.json"
    with Processes(logdir=tmp_path) as procs:
        for role, node in ROLES.items():
            procs.start(role, node_cmd(node, "--params-file", str(ARM), "--params-file", str(ov), namespace=NS[role]))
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

    # the loop kept its rate under every flood that leaves it an input to work with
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
        assert n >= RATE_TOLERANCE * expected_n - 1, f"flood on {flooded}: {n} of {expected_n:.1f} outputs on {beat}"

    # at most one log line per second per cause
    for role, text in logs.items():
        lines = assert_rate_limited(text, role)
        assert lines, f"{role} logged no refusal"
    (tmp_path / "bad_summary.json").write_text(json.dumps(res["targets"], indent=1))
    print(json.dumps(res["targets"], indent=1))
