"""Prototype (measured, not kept): Fast DDS's discovery threads below a SCHED_FIFO loop.

Hypothesis tested (docs/PERFORMANCE.md, "Joiners: discovery threads below the loop"): when a tool joins the
graph, every node process's discovery threads, which inherit ``chrt -f 20`` from dobc-launch, run at the
loop's priority and take the CPU from the loop on a 2-core host. This module, put first on PYTHONPATH as a
source-tree variant (``python bench/rt_joiners.py ... --tree bench/prototypes/demote_dds_threads``; Python
imports ``sitecustomize`` at start-up), starts a daemon thread in every dobc_ros node process that, for its
first 10 s, sets SCHED_OTHER on the Fast DDS threads that carry discovery: the metatraffic receive threads
(``dds.udp.PORT``/``dds.shm.PORT`` with PORT - (7400 + 250 * domain) even and below 250: the discovery
multicast port and each participant's metatraffic unicast port; RTPS port mapping), the TypeLookup threads
(``dds.tls.*``) and the asynchronous builtin writers (``dds.asyn.*``). It leaves the user-data receive threads
(odd offsets), the event thread (``dds.ev.*``: it also runs the user writers' heartbeats) and the shared-memory
watchdog (``dds.shm.wdog``: a first version demoted both, and one of its runs lost state samples to the
controller every 3 s, the heartbeat period) at the loop's priority. Linux only; nothing happens in a process
that is not SCHED_FIFO/RR or is not a dobc_ros node.
"""

import os
import re
import sys
import threading
import time

_META = re.compile(r"dds\.(udp|shm)\.(\d+)")


def _is_discovery(comm: str, base: int) -> bool:
    m = _META.fullmatch(comm)
    if m:
        offset = int(m.group(2)) - base
        return 0 <= offset < 250 and offset % 2 == 0
    return comm.startswith(("dds.tls.", "dds.asyn."))


def _demote_for(seconds: float) -> None:
    base = 7400 + 250 * int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    done: set[int] = set()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for tid in os.listdir("/proc/self/task"):
            try:
                comm = open(f"/proc/self/task/{tid}/comm").read().strip()
                if int(tid) not in done and _is_discovery(comm, base):
                    os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
                    done.add(int(tid))
                    print(f"demote_dds_threads: {comm} -> SCHED_OTHER", file=sys.stderr, flush=True)
            except OSError:
                continue
        time.sleep(0.25)


if (hasattr(os, "sched_getscheduler") and os.sched_getscheduler(0) in (os.SCHED_FIFO, os.SCHED_RR)
        and any("dobc_ros" in a or "dobc_ros.nodes" in a for a in sys.orig_argv)):
    threading.Thread(target=_demote_for, args=(10.0,), daemon=True, name="demote_dds").start()
