"""Node timeline probe (issue 15, goal 3): copy as ``sitecustomize.py`` into a source tree put first on PYTHONPATH.

In every process started as ``python -m dobc_ros.nodes.<name>`` (what dobc-launch runs) with
``DOBC_STALL_PROBE_DIR`` set, it records each ``Publisher.publish`` (monotonic start, duration, topic), each
subscription callback (start, duration, topic), and every ~1 ms the main thread's four innermost frames (from a
daemon thread); at exit it writes them to ``$DOBC_STALL_PROBE_DIR/<name>-<pid>.txt`` (lines ``P t d topic``,
``S t d topic``, ``F t frames``); ``DOBC_PROBE_THREADS=1`` adds snapshots of the process's threads from /proc during
a reception gap (``_thread_shots``), ``DOBC_PROBE_GDB=<node name>`` native stacks of that node's first gap
(``_freeze_for_gdb``). ``DOBC_PROBE_BE=1`` also makes the loop's depth-100 subscriptions best effort
(the experiment of docs/PERFORMANCE.md "What a join does to one process per node"). Not for production: it
patches rclpy. Used as::

    git archive HEAD dobc_ros msg_tools | tar -x -C /tmp/tree_probe
    cp bench/prototypes/node_timeline_sitecustomize.py /tmp/tree_probe/sitecustomize.py
    DOBC_STALL_PROBE_DIR=/tmp/probe python bench/rt_joiners.py --layout processes --rate 500 --repeats 1 \\
        --chrt 20 --no-baseline --tree /tmp/tree_probe --json /tmp/probe.json
    python bench/prototypes/node_timeline_report.py /tmp/probe.json /tmp/probe
"""

from __future__ import annotations

import os
import sys

_argv = " ".join(getattr(sys, "orig_argv", sys.argv))
if os.environ.get("DOBC_STALL_PROBE_DIR") and "dobc_ros.nodes." in _argv:
    import atexit
    import threading
    import time
    from typing import Any

    import rclpy.node
    import rclpy.publisher
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    _name = _argv.split("dobc_ros.nodes.")[1].split()[0]
    _main = threading.main_thread().ident
    PUB: list[tuple[float, float, str]] = []
    SUB: list[tuple[float, float, str]] = []
    SAMPLES: list[tuple[float, str]] = []
    _pub = rclpy.publisher.Publisher.publish
    _cs = rclpy.node.Node.create_subscription

    def _publish(self: Any, msg: Any) -> None:
        t = time.monotonic()
        _pub(self, msg)
        PUB.append((t, time.monotonic() - t, self.topic_name))

    def _create_subscription(self: Any, msg_type: Any, topic: str, callback: Any, qos: Any, **kw: Any) -> Any:
        def wrapped(msg: Any, _cb: Any = callback, _n: str = topic) -> None:
            t = time.monotonic()
            _cb(msg)
            SUB.append((t, time.monotonic() - t, _n))

        if os.environ.get("DOBC_PROBE_BE") and getattr(qos, "depth", 0) == 100:
            qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=100)
        return _cs(self, msg_type, topic, wrapped, qos, **kw)

    _shots: list[float] = []
    _t_start = time.monotonic()

    def _read(path: str) -> str:
        try:
            with open(path) as f:
                return f.read().strip()
        except OSError as exc:
            return f"<{exc.errno}>"

    def _thread_shots() -> None:
        """``DOBC_PROBE_THREADS=1``: once no subscription callback came for 80 ms (at most 12 times, 1 s apart),
        write every thread's name, state, wchan and current syscall (number, first two arguments: for a futex its
        address and op) from /proc, 4 times 60 ms apart, to ``threads-<name>-<pid>-<n>.txt``."""
        now = time.monotonic()
        if (not SUB or len(_shots) >= 12 or not os.environ.get("DOBC_PROBE_THREADS") or now - _t_start < 5
                or now - SUB[-1][0] <= 0.08 or (_shots and now - _shots[-1] <= 1.0)):
            return
        _shots.append(now)
        if os.environ.get("DOBC_PROBE_GDB") == _name and len(_shots) == 1:
            _freeze_for_gdb(now)
        base = f"/proc/{os.getpid()}/task"
        out = os.path.join(os.environ["DOBC_STALL_PROBE_DIR"], f"threads-{_name}-{os.getpid()}-{len(_shots)}.txt")
        with open(out, "w") as fh:
            for shot in range(4):
                fh.write(f"# shot {shot} at monotonic {time.monotonic():.6f}, "
                         f"{1e3 * (time.monotonic() - SUB[-1][0]):.1f} ms after the last callback\n")
                for tid in sorted(os.listdir(base), key=int):
                    stat = _read(f"{base}/{tid}/stat").rsplit(")", 1)[-1].split()
                    fh.write(f"{tid} {_read(f'{base}/{tid}/comm')!r} state={stat[0] if stat else '?'} "
                             f"wchan={_read(f'{base}/{tid}/wchan')} syscall={_read(f'{base}/{tid}/syscall').split()[:3]}\n")
                fh.flush()
                time.sleep(0.06)

    def _freeze_for_gdb(now: float) -> None:
        """``DOBC_PROBE_GDB=<node name>``: at that node's first gap, start gdb on this process (all threads' native
        stacks to ``gdb-<name>-<pid>.txt``) and SIGSTOP the process at once: gdb needs ~0.6 s to attach, longer than
        a window, and reads the state frozen inside it; it then detaches and sends SIGCONT (the run is disturbed)."""
        import signal
        import subprocess
        pid = str(os.getpid())
        path = os.path.join(os.environ["DOBC_STALL_PROBE_DIR"], f"gdb-{_name}-{pid}.txt")
        fh = open(path, "w")  # noqa: SIM115 - handed to gdb, which outlives this call
        fh.write(f"# gdb started at monotonic {time.monotonic():.6f}, {1e3 * (now - SUB[-1][0]):.1f} ms after the last callback\n")
        fh.flush()
        subprocess.Popen(["gdb", "-p", pid, "-batch", "-nx", "-ex", "set pagination off",
                          "-ex", "python import time; print('# attached at monotonic %.6f' % time.monotonic())",
                          "-ex", "thread apply all bt 25", "-ex", "detach", "-ex", f"shell kill -CONT {pid}"],
                         stdout=fh, stderr=subprocess.STDOUT)
        fh.write(f"# SIGSTOP at monotonic {time.monotonic():.6f}\n")
        fh.flush()
        os.kill(os.getpid(), signal.SIGSTOP)

    def _sampler() -> None:
        frames = sys._current_frames
        while True:
            time.sleep(0.001)
            _thread_shots()
            f = frames().get(_main)
            chain = []
            while f is not None and len(chain) < 4:
                chain.append(f"{f.f_code.co_name}:{f.f_lineno}")
                f = f.f_back
            SAMPLES.append((time.monotonic(), "<".join(chain)))

    def _dump() -> None:
        path = os.path.join(os.environ["DOBC_STALL_PROBE_DIR"], f"{_name}-{os.getpid()}.txt")
        with open(path, "w") as fh:
            fh.writelines(f"P {t:.6f} {d:.6f} {topic}\n" for t, d, topic in PUB)
            fh.writelines(f"S {t:.6f} {d:.6f} {topic}\n" for t, d, topic in SUB)
            fh.writelines(f"F {t:.6f} {c}\n" for t, c in SAMPLES)

    rclpy.publisher.Publisher.publish = _publish
    rclpy.node.Node.create_subscription = _create_subscription
    threading.Thread(target=_sampler, daemon=True).start()
    atexit.register(_dump)
