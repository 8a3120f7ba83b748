"""The ``udp-loopback`` transport with real DDS: the nodes run without shared memory, and the loop is the same.

The shipped Fast DDS profile (``config/fastdds_udp_loopback.xml``) is only worth having if rmw_fastrtps applies it:
under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` it does not (it sets its own transports), and Fast DDS 2 (Jazzy)
and 3 (Kilted) read the profile from differently named variables; :func:`dobc_ros.launch_table.transport_variables`
(what ``dobc-launch --transport udp-loopback`` and the launch file give the nodes) handles both. CI runs this file
on the Kilted and on the Jazzy wheels. Checked from outside the node processes:

- while the loop runs, every node process has Fast DDS's UDP receive threads (``dds.udp.*``) and no
  shared-memory thread (``dds.shm.*``); a node started with the default settings in the same test has them, so
  the check can fail;
- the four nodes in lockstep over UDP equal ``dobc-sim --mode sampled`` to 1e-9, as collected by a participant
  with the default settings (``test/collector.py`` under ``LOCALHOST``, shared memory and UDP, as a user's tool).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.records import read_csv
from dobc_ros.core.simulate import simulate
from dobc_ros.launch_table import transport_variables

from ros_helpers import NODES, ROOT, Processes, node_cmd, wait_for

PAPER = ROOT / "config" / "paper_sec5.yaml"
pytestmark = pytest.mark.timeout(180)


def dds_threads(pid: int) -> set[str]:
    """The kinds of Fast DDS threads of process ``pid``: ``dds.shm.7000`` -> ``shm``, ``dds.udp.7001`` -> ``udp``."""
    names = set()
    for comm in Path(f"/proc/{pid}/task").glob("*/comm"):
        try:
            name = comm.read_text().strip()
        except OSError:
            continue
        if name.startswith("dds."):
            names.add(name.split(".")[1])
    return names


def test_udp_loopback_nodes_have_no_shared_memory_and_the_loop_is_unchanged(tmp_path):
    out = tmp_path / "lockstep.csv"
    with Processes(logdir=tmp_path) as procs:
        default_env = dict(procs.env)
        col = procs.start("collector", [sys.executable, str(ROOT / "test" / "collector.py"), str(out), "120"])
        procs.env.update(transport_variables("udp-loopback", procs.env))
        for name in NODES:
            args = ["--params-file", str(PAPER)]
            if name == "plant_simulator":
                args += ["-p", "stop_time:=1.0", "-p", "start_after_subscribers:=4"]
            procs.start(name, node_cmd(name, *args))
        procs.env = default_env
        pids = {n: procs.procs[n].pid for n in NODES}
        # the transports exist from each participant's creation on, but a participant starts its threads one after
        # the other: Fast DDS 2.14 (Jazzy) had the event thread 1-3 ms before the first UDP receive thread in 1 of 5
        # starts (polled every 0.5 ms), and the first version of this check, which took its snapshot as soon as every
        # process had any dds thread, failed once in CI that way. So: wait for every process's UDP receive threads.
        assert wait_for(lambda: all("udp" in dds_threads(p) for p in pids.values()), 60), [procs.log(n) for n in NODES]
        threads = {n: dds_threads(p) for n, p in pids.items()}
        assert all("shm" not in t for t in threads.values()), threads
        # the control: a node with the default settings has the shared-memory threads in the same check
        ctl = procs.start("control", node_cmd("reference_generator", "--params-file", str(PAPER), namespace="/control"))
        assert wait_for(lambda: "shm" in dds_threads(ctl.pid), 60), (dds_threads(ctl.pid), procs.log("control"))
        # and once more, later (the nodes still running): no shared-memory thread came after the first look either
        later = {n: dds_threads(p) for n, p in pids.items() if procs.procs[n].poll() is None}
        assert all("udp" in t and "shm" not in t for t in later.values()), later
        assert wait_for(lambda: procs.procs["plant_simulator"].poll() is not None, 150), procs.log("plant_simulator")
        assert procs.procs["plant_simulator"].returncode == 0, procs.log("plant_simulator")
        col.wait(30)
    values, _ = validate(load_params_file(PAPER))
    sim = simulate(values, "sampled", 1.0)
    cols, data = read_csv(out)
    assert cols == sim.columns and data.shape == sim.data.shape == (1001, 18), (cols, data.shape)
    assert_allclose(data, sim.data, rtol=0, atol=1e-9)
