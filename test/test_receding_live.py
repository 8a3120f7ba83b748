"""Live: the receding controller node in the suite (``dobc-launch --controller receding``), real DDS.

Lockstep equals the offline loop (``run_receding`` of the same settings) to the bit; a real-time run at 200 Hz,
where its plans are made by a child process, completes and tracks. Timing figures are the bench's
(``bench/rt_external.py --controller receding``), not asserted here.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from ros_helpers import ROOT, fresh_domain_id, ros_env

pytest.importorskip("casadi")

from dobc_ros.analysis.receding import run_receding, settings_from_values  # noqa: E402
from dobc_ros.core.config import load_params_file, validate  # noqa: E402
from msg_tools.bag import open_reader, read_series, typestore  # noqa: E402

CONFIG = ROOT / "config" / "receding_working.yaml"


def launch(tmp_path, config, mode: str, duration: float, *extra: str) -> tuple[subprocess.CompletedProcess, dict]:
    bag = tmp_path / "bag"
    cmd = [sys.executable, "-m", "dobc_ros.launcher", "--controller", "receding", "--config", str(config), "--mode", mode,
           "--duration", str(duration), "--record", str(bag), "--quiet", "--log-dir", str(tmp_path / "logs"), *extra]
    p = subprocess.run(cmd, env=ros_env(fresh_domain_id()), capture_output=True, text=True, timeout=240)
    series = read_series(bag)[0] if bag.exists() else {}
    return p, series


def config_copy(tmp_path, **shared):
    """receding_working.yaml with ``shared`` parameters set in its ``/**`` section."""
    doc = yaml.safe_load(CONFIG.read_text())
    doc["/**"]["ros__parameters"].update(shared)
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def offline(values, duration):
    return run_receding(values, np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"]),
                        duration, settings_from_values(values))


def diagnostics(bag) -> dict[str, str]:
    """The receding controller's last /diagnostics values."""
    reader, store, last = open_reader(bag), typestore(), {}
    try:
        for conn, _, raw in reader.messages(connections=[c for c in reader.connections if c.topic == "/diagnostics"]):
            for status in store.deserialize_cdr(raw, conn.msgtype).status:
                if status.name.endswith("receding_controller"):
                    last = {kv.key: kv.value for kv in status.values}
    finally:
        reader.close()
    return last


@pytest.mark.parametrize("interface, layout", [("dobc", "processes"), ("joint_states", "processes"), ("dobc", "composed")])
def test_lockstep_suite_equals_the_offline_receding_loop(tmp_path, interface, layout):
    # joint_states: the plant simulator plays a robot (JointState in, Float64MultiArray torques out) and the
    # controller mirrors the state it used and the input it sent on the suite's topics (the observer's drive);
    # composed: the four nodes in one process (composed_receding)
    config = CONFIG if interface == "dobc" else config_copy(tmp_path, robot_interface="joint_states", joints=["a", "b"])
    p, series = launch(tmp_path, config, "lockstep", 1.0, *(["--composed"] if layout == "composed" else []))
    assert p.returncode == 0, p.stdout + p.stderr
    values = validate(load_params_file(CONFIG))[0]
    run = offline(values, 1.0)
    stamps = sorted(series["state"])
    assert len(stamps) == len(run.t) == 1001
    x = np.array([series["state"][s] for s in stamps])
    u = np.array([series["command"][s] for s in stamps[:-1]])  # every sample answered, x_K too
    assert len(series["command"]) >= 1000
    # to the bit: the same step code on the same numbers (lockstep makes the first plan at the first sample, from
    # the observer's D^_0, as the offline loop; the messages carry float64 unchanged)
    assert np.array_equal(x, run.x) and np.array_equal(u, run.u[:-1]), (np.abs(x - run.x).max(), np.abs(u - run.u[:-1]).max())
    # the first plan (IPOPT), one real-time iteration every 50 ms, and one at x_K (t = 1 s: the plant's last state
    # is answered too, the offline loop stops before it): 21
    diag = diagnostics(tmp_path / "bag")
    assert diag["plans"] == "21" and diag["plan_fallbacks"] == "0", diag


def test_realtime_suite_at_200_hz_completes_and_tracks(tmp_path):
    # a start-up divergence happens in about 1 of 15 real-time bench runs (BEYOND_THE_PAPER section 6.8, cause not
    # found): then this fails with the plant's and the controller's log tails (the live tests' one rerun applies)
    config = config_copy(tmp_path, control_rate=200.0)
    p, series = launch(tmp_path, config, "realtime", 4.0)
    logs = "".join(f"\n--- {name}:\n" + (tmp_path / "logs" / f"{name}.log").read_text(errors="replace")[-1500:]
                   for name in ("plant_simulator", "receding_controller") if (tmp_path / "logs" / f"{name}.log").exists())
    assert p.returncode == 0, p.stdout + p.stderr + logs
    values = validate(load_params_file(config))[0]
    run = offline(values, 4.0)
    stamps = sorted(series["state"])
    t0 = stamps[0]
    t = np.array([(s - t0) * 1e-9 for s in stamps])
    y = np.array([series["state"][s][:2] for s in stamps])
    yd = np.array([series["reference"][s][:2] for s in stamps if s in series["reference"]])
    assert len(yd) == len(y)
    rms = np.sqrt(np.mean((yd - y)[t >= 1.0] ** 2, axis=0))
    rms_offline = np.sqrt(np.mean(run.e[run.t >= 1.0] ** 2, axis=0))
    # tracking within 3x of the offline loop's (measured by the bench: 0.95-1.0x at 200 Hz, load ~1.7)
    assert np.all(rms < 3.0 * rms_offline), (rms, rms_offline, logs)
    diag = diagnostics(tmp_path / "bag")
    assert int(diag["plans"]) >= 60 and diag["plan_fallbacks"] == "0", diag  # 80 due in 4 s
