"""Where a node's time goes: py-spy samples of each of the four nodes during a lockstep or real-time run.

Starts the suite (``dobc-launch``'s :class:`~dobc_ros.launcher.Launch`), waits
``--settle`` seconds, records every node with ``py-spy record`` for
``--seconds`` and prints, per node, the share of samples (non-idle, so of the
node's busy time) that fall inside each function, largest first.

Usage::

    python bench/profile_nodes.py --mode realtime --rate 1000 --executor events [--seconds 5] [--out DIR] [--composed]

``--composed`` profiles the one process of all four nodes (``dobc-launch --composed``).

``--perf`` samples each node's main thread (where its callbacks run) with Linux perf instead (``cpu-clock``,
:func:`_common.perf_record`: the process is not stopped, and native code is seen) and prints its CPU per
nominal sample split by library (:data:`_common.LIBRARY_GROUPS`) beside the thread's CPU from /proc; with
``--chrt PRIO`` every node process is switched to SCHED_FIFO PRIO once started (``chrt -a -f -p``, root),
``--haltpoll NS`` sets the guest's halt polling during the run, ``--transport`` is dobc-launch's (these three
apply to the py-spy profile too)::

    python bench/profile_nodes.py --mode realtime --rate 500 --executor events --perf --chrt 20 --haltpoll 1000000 \
        --transport udp-loopback
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from _common import CONFIG, LIBRARY_GROUPS, NODES, PERF_HZ, config_with, cpu_seconds, guest_halt_poll, header, perf_record, perf_split, ros_env

from dobc_ros.launcher import COMPOSED, Launch


def summarise(raw: Path, top: int) -> list[str]:
    """Inclusive share of samples per frame of py-spy's raw (collapsed) output."""
    incl: collections.Counter[str] = collections.Counter()
    total = 0
    for line in raw.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not count.isdigit():
            continue
        n = int(count)
        total += n
        for frame in set(stack.split(";")):
            incl[frame.replace(str(Path(sys.prefix)), "<venv>")] += n
    out = [f"{raw.stem}: {total} samples"]
    out += [f"  {100 * v / total:5.1f}%  {k[:140]}" for k, v in incl.most_common(top)] if total else []
    return out


@contextlib.contextmanager
def running(a: argparse.Namespace, tmp: Path) -> Iterator[tuple[Launch, list[str], Path]]:
    """The suite as ``a`` asks (``--rate``, ``--composed``, ``--transport``, ``--executor``; ``--chrt`` on every node
    process once started, ``--haltpoll`` for the run), ``--settle`` s after its start: (launch, process names, the
    folder for the profiles). Stopped on exit."""
    out = a.out or tmp
    out.mkdir(parents=True, exist_ok=True)
    config = config_with(a.config, tmp / "rate.yaml", control_rate=float(a.rate), realtime_trigger="sample") if a.rate else a.config
    launch = Launch(str(config), a.mode, a.settle + a.seconds + 60.0, domain_id=a.domain_id, logdir=str(out),
                    composed=a.composed, transport=a.transport)
    names = [COMPOSED] if a.composed else list(NODES)
    launch.env.update(ros_env(a.domain_id, a.executor))
    with guest_halt_poll(a.haltpoll):
        try:
            launch.start()
            if a.chrt:
                for n in names:
                    subprocess.run(["chrt", "-a", "-f", "-p", str(a.chrt), str(launch.procs[n].pid)], check=True)
            time.sleep(a.settle)
            yield launch, names, out
        finally:
            launch.stop()


def perf_profile(a: argparse.Namespace) -> int:
    """``--perf``: each node's main thread over ``--seconds``, by library, in us per nominal sample."""
    header(f"profile_nodes --perf: {a.mode}, rate {a.rate or 'as configured'}, {'composed' if a.composed else 'processes'}, "
           f"transport {a.transport}{f', SCHED_FIFO {a.chrt}' if a.chrt else ''}"
           f"{f', halt polling {a.haltpoll} ns' if a.haltpoll else ''}, {a.seconds:g} s after {a.settle:g} s")
    if shutil.which("perf") is None:
        print("profile_nodes: --perf needs Linux perf on PATH (linux-perf / linux-tools)", file=sys.stderr)
        return 2
    rate = float(a.rate) if a.rate else 1000.0
    rows: dict[str, tuple[dict[str, int], float]] = {}
    with tempfile.TemporaryDirectory(prefix="dobc-bench-perf-") as tmp:
        with running(a, Path(tmp)) as (launch, names, out):
            pids = {n: launch.procs[n].pid for n in names}
            recs = {n: perf_record(pid, out / f"{n}.perf.data", a.seconds, a.chrt + 1 if a.chrt else 0) for n, pid in pids.items()}
            before = {n: cpu_seconds(pid, pid) for n, pid in pids.items()}  # the main thread's, from /proc
            for rec in recs.values():
                rec.wait(a.seconds + 60)
            cpu = {n: cpu_seconds(pid, pid) - before[n] for n, pid in pids.items()}
            alive = {n: launch.procs[n].poll() is None for n in names}
        for n in names:
            rows[n] = (perf_split(out / f"{n}.perf.data"), cpu[n])
    per_sample = 1e6 / (rate * a.seconds)
    groups = [g for g, _ in LIBRARY_GROUPS] + ["other"]
    # shares, not perf's own microseconds: for a thread that runs in short bursts (one process per node) perf's
    # cpu-clock counted 15-20 % less CPU than /proc over the same window (the composed thread, busy most of the time:
    # within 5 % in 21 of 22 runs), so the split is perf's and the total is /proc's
    print("\n| node, main thread: share of its CPU by library (perf) | " + " | ".join(groups)
          + " | CPU [us/sample] (/proc) | perf / proc | note |")
    print("|---" * (len(groups) + 4) + "|")
    for n, (samples, proc_cpu) in rows.items():
        total = sum(samples.values())
        share = {g: samples.get(g, 0) / total if total else 0.0 for g in groups}
        note = "" if alive[n] else "ended during the window"
        ratio = total / PERF_HZ / proc_cpu if proc_cpu else float("nan")
        print(f"| {n} | " + " | ".join(f"{100 * share[g]:.0f} %" for g in groups)
              + f" | {proc_cpu * per_sample:.0f} | {ratio:.2f} | {note} |")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--rate", type=float, help="control_rate override [Hz]")
    ap.add_argument("--executor", choices=("single", "events"), default="single")
    ap.add_argument("--settle", type=float, default=4.0)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--domain-id", type=int, default=218)
    ap.add_argument("--out", type=Path, help="keep the raw py-spy files here")
    ap.add_argument("--composed", action="store_true", help="the four nodes in one process")
    ap.add_argument("--perf", action="store_true", help="Linux perf (cpu-clock) of each main thread, by library, not py-spy")
    ap.add_argument("--chrt", type=int, default=0, metavar="PRIO", help="SCHED_FIFO PRIO for every node process (root)")
    ap.add_argument("--haltpoll", type=int, default=None, metavar="NS", help="guest halt polling during the run (root)")
    ap.add_argument("--transport", choices=("default", "udp-loopback"), default="default")
    a = ap.parse_args(argv)
    if a.perf:
        return perf_profile(a)
    header(f"profile_nodes: {a.mode}, rate {a.rate or 'as configured'}, executor {a.executor}, {a.seconds:g} s of samples")
    pyspy = shutil.which("py-spy") or str(Path(sys.executable).parent / "py-spy")
    if not Path(pyspy).exists():
        print("py-spy not installed: nothing to profile")
        return 0
    with tempfile.TemporaryDirectory(prefix="dobc-bench-prof-") as tmp:
        with running(a, Path(tmp)) as (launch, names, out):
            spies = [subprocess.Popen([pyspy, "record", "--pid", str(launch.procs[n].pid), "-d", str(int(a.seconds)), "-r", "250",
                                       "-f", "raw", "-o", str(out / f"{n}.raw"), "--nonblocking"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for n in names]
            for spy in spies:
                spy.wait(a.seconds + 60)
        for n in names:
            raw = out / f"{n}.raw"
            print("\n".join(summarise(raw, a.top)) if raw.exists() else f"{n}: no samples (py-spy could not attach)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
