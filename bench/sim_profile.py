"""Where the time of ``dobc-sim --mode sampled`` goes: cProfile of :func:`dobc_ros.core.simulate.simulate`.

Prints the cProfile table (by cumulative and by own time) and a short summary:
the share of the run spent in each part of one control step (reference, law,
weight update, plant RK4, observer, loop glue), from the cumulative times of
the functions the sampled loop calls. cProfile adds a fixed cost per Python
call, so the shares overstate the parts made of many small calls; the wall time
without the profiler is printed beside it.

Usage::

    python bench/sim_profile.py [--config config/paper_sec5_working.yaml] [--duration 5]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from pathlib import Path

from _common import CONFIG, ROOT, header

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.simulate import simulate

#: part of the step -> (file, function) whose cumulative time is that part
PARTS = {
    "reference (blocks of SumOfSines.table)": ("reference.py", "table"),
    "control law (eq. 28-31, basis, F, G, eq. 41, 48)": ("controller.py", "law"),
    "  of which error signals (28), (29), (31)": ("controller.py", "error_signals"),
    "  of which fuzzy basis (5)": ("fuzzy.py", "basis"),
    "  of which eq. (41) regularised_solve": ("controller.py", "regularised_solve"),
    "weight update, exact ZOH of (51)": ("controller.py", "update_weights"),
    "plant: RK4 of (52) over one period": ("step.py", "advance"),
    "observer update (46)-(47)": ("observer.py", "update"),
    "observer estimate (47)": ("observer.py", "estimate"),
    "CSV row": ("sampled.py", "sample_row"),
    "divergence check": ("step.py", "check"),
    "saturation (40)": ("step.py", "apply"),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--duration", type=float, default=5.0)
    a = ap.parse_args(argv)
    header(f"sim_profile: {a.config.name}, sampled, {a.duration:g} s")
    values, _ = validate(load_params_file(a.config))
    simulate(values, "sampled", min(a.duration, 0.1))  # warm-up (imports, caches)
    t0 = time.perf_counter()
    simulate(values, "sampled", a.duration)
    wall = time.perf_counter() - t0
    prof = cProfile.Profile()
    prof.enable()
    simulate(values, "sampled", a.duration)
    prof.disable()
    steps = int(round(a.duration * float(values["control_rate"])))
    buf = io.StringIO()
    st = pstats.Stats(prof, stream=buf)
    total = st.total_tt  # type: ignore[attr-defined]
    cum: dict[tuple[str, str], float] = {}
    for (file, _line, func), (_cc, _nc, _tt, ct, _callers) in st.stats.items():  # type: ignore[attr-defined]
        key = (Path(file).name, func)
        cum[key] = cum.get(key, 0.0) + ct
    print(f"\nwall time without profiler: {wall:.3f} s = {1e6 * wall / steps:.1f} us/step; with cProfile: {total:.3f} s")
    print("\n| part of the step | share of the profiled run | us/step (profiled) |")
    print("|---|---|---|")
    for label, key in PARTS.items():
        ct = cum.get(key, 0.0)
        print(f"| {label} | {100 * ct / total:.0f} % | {1e6 * ct / steps:.1f} |")
    st.sort_stats("cumulative").print_stats(30)
    st.sort_stats("tottime").print_stats(25)
    print(buf.getvalue().replace(str(ROOT) + "/", ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
