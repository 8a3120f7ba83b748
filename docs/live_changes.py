"""Which live parameter changes the default scenario tolerates: the table of docs/PARAMETERS.md.

Runs the default scenario (config/paper_sec5_working.yaml, sampled loop, 25 s)
with one parameter changed at t = 5 s, as ``msg-tools param set`` (or
``ros2 param set``) changes it on a running node: through
:meth:`dobc_ros.core.sampled.SampledLoop.set_params`, the function the nodes'
parameter callbacks apply. Prints a Markdown table: the outcome, and
``max_j |e_j|`` over 5-25 s and over the last 5 s (the unchanged run's
values in the first row).

    python docs/live_changes.py > /tmp/live.md
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.errors import DivergenceError
from dobc_ros.core.sampled import SampledLoop

CONFIG = Path(__file__).resolve().parents[1] / "config" / "paper_sec5_working.yaml"
DURATION, T_CHANGE = 25.0, 5.0

#: parameter -> values tried (the scenario's own value is among them where it is one)
TRIES: dict[str, list[Any]] = {
    "gamma": [1.0, 3.0, 10.0, 30.0, 60.0, 200.0],
    "k": [[1.0], [3.0], [10.0], [30.0], [100.0], [200.0]],
    "beta": [0.0002, 0.002, 0.02, 0.2, 2.0],
    "observer_gain": [[2.0], [20.0], [200.0], [1000.0], [5000.0]],
    "delta": [0.0001, 0.0005, 0.002, 0.005, 0.05],
    "adaptation_gain": [[0.001], [0.01], [0.1], [1.0], [10.0]],
}


def run(values: dict[str, Any], change: dict[str, Any]) -> tuple[str, float, float]:
    """Outcome, max |e| over [T_CHANGE, DURATION] and over the last 5 s (NaN when not reached)."""
    loop = SampledLoop(values)
    steps, k_change = round(DURATION / loop.T), round(T_CHANGE / loop.T)
    x = loop.x0
    t_e: list[tuple[float, float]] = []
    status = "completed"
    try:
        with np.errstate(all="ignore"):
            for k in range(steps + 1):
                if k == k_change and change:
                    loop.set_params(change, x)
                s = loop.output(k, x)
                t_e.append((s.t, float(np.max(np.abs(s.out.signals.E[0])))))
                if k < steps:
                    x = loop.update(s)
    except DivergenceError as exc:
        status = f"diverged at t = {exc.t:.3g} s"
    t, e = np.array(t_e).T
    after = e[t >= T_CHANGE]
    last = e[t >= DURATION - 5.0] if status == "completed" else np.array([])
    return status, float(after.max()) if after.size and np.all(np.isfinite(after)) else float("nan"), \
        float(last.max()) if last.size else float("nan")


def main() -> int:
    values, _ = validate(load_params_file(CONFIG))
    print(f"Default scenario ({CONFIG.name}), sampled, {DURATION:g} s; one parameter set at t = {T_CHANGE:g} s.\n")
    print("| parameter | value set at 5 s | outcome | max \\|e\\| over 5-25 s | max \\|e\\| over 20-25 s |")
    print("|---|---|---|---|---|")
    status, a, b = run(values, {})
    print(f"| (none) | | {status} | {a:.3g} | {b:.3g} |")
    for name, tries in TRIES.items():
        for value in tries:
            status, a, b = run(values, {name: value})
            own = " (scenario)" if value == values[name] else ""
            shown = value[0] if isinstance(value, list) and len(value) == 1 else value
            print(f"| `{name}` | {shown:g}{own} | {status} | {a:.3g} | {b:.3g} |")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
