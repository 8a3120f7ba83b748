"""Report of node_timeline_sitecustomize.py's dumps for one rt_joiners run (issue 15, goal 3).

``python bench/prototypes/node_timeline_report.py RT_JOINERS.json DUMP_DIR [RUN_INDEX]``: the joins, and per
node process its callbacks over 4 ms, publishes over 2 ms, the sampler's own gaps over 4 ms (the process or its
GIL held elsewhere), the gaps over 8 ms between ``state`` publications (plant) or ``state`` callbacks (the
others), and what the main thread was doing during each state gap of 100 ms or more; times in s after the first
join (the dumps' monotonic clock mapped to the JSON's epoch times by the offset at report time: same boot).
"""

from __future__ import annotations

import collections
import glob
import json
import sys
import time


def main(argv: list[str]) -> int:
    off = time.time() - time.monotonic()
    run = json.load(open(argv[0]))["runs"]["with"][int(argv[2]) if len(argv) > 2 else 0]
    joins = [(t - off, kind) for t, kind in run["joins"]]
    first = joins[0][0]
    print("joins [s after the first]:", [(round(t - first, 2), kind) for t, kind in joins])
    for path in sorted(p for p in glob.glob(f"{argv[1]}/*.txt") if not p.rsplit("/", 1)[-1].startswith("threads-")):
        name = path.rsplit("/", 1)[-1].split("-")[0]
        pubs, subs, frames = [], [], []
        for line in open(path):
            part = line.rstrip("\n").split(" ", 3)
            t = float(part[1]) - first
            if part[0] == "F":
                frames.append((t, part[2] if len(part) > 2 else ""))
            else:
                (pubs if part[0] == "P" else subs).append((t, float(part[2]), part[3].rsplit("/", 1)[-1]))
        print(f"== {name}: {len(pubs)} publishes, {len(subs)} callbacks, {len(frames)} samples")
        print("  callbacks > 4 ms:", [(round(t, 3), round(d * 1e3, 1), tp) for t, d, tp in subs if d > 0.004 and t > -5][:30])
        print("  publishes > 2 ms:", [(round(t, 3), round(d * 1e3, 1), tp) for t, d, tp in pubs if d > 0.002 and t > -5][:30])
        gaps = [(round(a[0], 3), round((b[0] - a[0]) * 1e3, 1)) for a, b in zip(frames, frames[1:]) if b[0] - a[0] > 0.004 and a[0] > -5]
        print("  sampler gaps > 4 ms:", gaps[:30])
        state = sorted(t for t, _, tp in (pubs if name == "plant_simulator" else subs) if tp == "state")
        long = [(a, b) for a, b in zip(state, state[1:]) if b - a > 0.008 and a > -5]
        print("  state gaps > 8 ms:", [(round(a, 3), round((b - a) * 1e3, 1)) for a, b in long][:30])
        for a, b in long:
            if b - a >= 0.1:
                doing = collections.Counter(c for t, c in frames if a < t < b).most_common(2)
                others = collections.Counter(tp for t, _, tp in subs if a < t < b)
                print(f"    {round(a, 3)} .. {round(b, 3)} s: main thread {doing}; other callbacks {dict(others)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
