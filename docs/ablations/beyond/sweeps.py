"""The exploratory sweeps of docs/BEYOND_THE_PAPER.md §4.1-§4.2, with the options as shipped.

    python docs/ablations/beyond/sweeps.py      # writes sweeps.txt beside this file (a few minutes on 2 cores)

1. Working band (paper_sec5_working.yaml): faster error poles k0 = gamma with the applied-input observer,
   with and without the no-double-counting fix, and with eq. (46)'s drive plus the fix.
2. Printed band (paper_sec5.yaml's band, the working file's other settings): k0, gamma, delta, K, both drives,
   all with the fix; which runs stay bounded for 25 s, and the longest.
"""

from __future__ import annotations

import itertools
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.simulate import simulate

HERE = Path(__file__).resolve().parent
WORKING = HERE.parents[2] / "config" / "paper_sec5_working.yaml"
PRINTED = {"saturation_lower": [-2.0, -1.5], "saturation_upper": [1.8, 1.2]}


def one(over: dict[str, Any]) -> str:
    r = simulate(validate({**load_params_file(WORKING), **over})[0], "sampled", 25.0)
    t = r.data[:, 0]
    late = t >= 5.0
    desc = " ".join(f"{k}={v}" for k, v in over.items() if k not in PRINTED)
    if r.divergence is not None:
        return f"{desc}: diverged at t={r.divergence.t:.3f}"
    e = np.abs(r.column("e")[late])
    rms = np.sqrt((r.column("e")[late] ** 2).mean(axis=0))
    return (f"{desc}: bounded; max |e| after 5 s {e.max(axis=0).round(5).tolist()}, RMS {rms.round(5).tolist()}, "
            f"max |Dhat| {np.abs(r.column('dhat')).max():.3g}")


def main() -> None:
    working = [{"k": [float(g)], "gamma": float(g), "delta": d, "observer_drive": drive, "observer_fuzzy_drive": fix}
               for g, d, (drive, fix) in itertools.product((5, 10, 20, 40), (5e-4, 1e-4),
                                                           (("applied_input", False), ("applied_input", True),
                                                            ("virtual_control", True)))]
    printed = [{**PRINTED, "k": [k0], "gamma": g, "delta": d, "observer_gain": [K], "observer_drive": drive,
                "observer_fuzzy_drive": True}
               for g, k0, d, K, drive in itertools.product((0.6, 1.0, 2.0), (0.5, 1.0, 2.0), (1e-4, 5e-4, 5e-3),
                                                           (20.0, 200.0), ("applied_input", "virtual_control"))]
    with ProcessPoolExecutor(2) as pool:
        w = list(pool.map(one, working))
        p = list(pool.map(one, printed))
    bounded = [s for s in p if "bounded" in s]
    times = [float(s.rsplit("t=", 1)[1]) for s in p if "diverged" in s]
    lines = ["1. working band (u1 x15, u2 x2.5), 25 s sampled:", *w, "",
             f"2. printed band, 25 s sampled, {len(p)} runs (all with observer_fuzzy_drive): {len(bounded)} bounded; "
             f"longest diverging run {max(times):.3f} s:", *p]
    (HERE / "sweeps.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:len(w) + 3]))


if __name__ == "__main__":
    main()
