"""Where a node's time goes: py-spy samples of each of the four nodes during a lockstep or real-time run.

Starts the suite (``dobc-launch``'s :class:`~dobc_ros.launcher.Launch`), waits
``--settle`` seconds, records every node with ``py-spy record`` for
``--seconds`` and prints, per node, the share of samples (non-idle, so of the
node's busy time) that fall inside each function, largest first.

Usage::

    python bench/profile_nodes.py --mode realtime --rate 1000 --executor events [--seconds 5] [--out DIR] [--composed]

``--composed`` profiles the one process of all four nodes (``dobc-launch --composed``).
"""

from __future__ import annotations

import argparse
import collections
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import CONFIG, NODES, config_with, header, ros_env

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
    a = ap.parse_args(argv)
    header(f"profile_nodes: {a.mode}, rate {a.rate or 'as configured'}, executor {a.executor}, {a.seconds:g} s of samples")
    pyspy = shutil.which("py-spy") or str(Path(sys.executable).parent / "py-spy")
    if not Path(pyspy).exists():
        print("py-spy not installed: nothing to profile")
        return 0
    with tempfile.TemporaryDirectory(prefix="dobc-bench-prof-") as tmp:
        out = a.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        config = config_with(a.config, Path(tmp) / "rate.yaml", control_rate=float(a.rate), realtime_trigger="sample") if a.rate else a.config
        launch = Launch(str(config), a.mode, a.settle + a.seconds + 60.0, domain_id=a.domain_id, logdir=str(out),
                        composed=a.composed)
        names = [COMPOSED] if a.composed else list(NODES)
        launch.env.update(ros_env(a.domain_id, a.executor))
        try:
            launch.start()
            time.sleep(a.settle)
            spies = [subprocess.Popen([pyspy, "record", "--pid", str(launch.procs[n].pid), "-d", str(int(a.seconds)), "-r", "250",
                                       "-f", "raw", "-o", str(out / f"{n}.raw"), "--nonblocking"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for n in names]
            for s in spies:
                s.wait(a.seconds + 60)
        finally:
            launch.stop()
        for n in names:
            raw = out / f"{n}.raw"
            print("\n".join(summarise(raw, a.top)) if raw.exists() else f"{n}: no samples (py-spy could not attach)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
