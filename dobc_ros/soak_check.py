"""The soak's verdict: a summary of a long real-time run and the checks it must pass (pure; no rclpy).

``bench/soak.py`` records a run of the four nodes (RSS every 2 s, every /diagnostics status) and judges it here;
``test/test_soak_check.py`` drives these functions with synthetic records. The checks, the same for any duration:

* memory: RSS growth per node after a warm-up (the first 20 s, or 10 % of the run) <= :data:`GROWTH_MB`;
* misses: no trend, the deadline misses per tick in the last quarter <= 2x those of the first quarter + 1 %,
  each quarter's figure the median over its /diagnostics intervals (~1 s): a burst of load from elsewhere on
  the machine that is shorter than half a quarter does not move it, a trend does. (The quarter means are
  reported too; a CI run of the 60 s soak failed on them once, 0.008 -> 0.047 misses per tick on the plant,
  from a burst in the last 15 s.)
* ages: the largest input age any node saw <= :data:`AGE_LIMIT_S` (the loop never starved), and every node ticked
  at least a quarter of :data:`RATE`.
"""

from __future__ import annotations

import statistics
from typing import Any

NODES = ("plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller", "reference_generator")
#: the soak's real-time rate [Hz]
RATE = 200.0
#: the largest RSS growth [MB] a node may show after the warm-up
GROWTH_MB = 5.0
#: the largest input age [s] a node may see
AGE_LIMIT_S = 1.0


def summarise(duration: float, t0: float, rss: list[tuple[float, dict[str, float | None]]],
              diag: list[tuple[float, str, dict[str, str]]], died: dict[str, int | None]) -> dict[str, Any]:
    """The per-node summary :func:`check` judges.

    Parameters
    ----------
    duration : float
        Length of the run [s].
    t0 : float
        Wall-clock time [s since the epoch] of the run's start.
    rss : list of (float, dict)
        ``(t [s since t0], {node: RSS [MB] or None})``, one entry every ~2 s.
    diag : list of (float, str, dict)
        ``(receive time [s since the epoch], status name "/dobc/<node>", {key: value})`` of every /diagnostics status.
    died : dict of str to int
        Exit code of every node that ended during the run.

    Returns
    -------
    dict
        ``{"summary": {...}, "rss": rss, "diag_count": n}``; ``summary["nodes"][node]`` holds the RSS growth after the
        warm-up, the misses per tick of the first and last quarter (means and medians of ~1 s intervals), ticks,
        misses, the largest input age [s] and the status changes.
    """
    warm = max(20.0, 0.1 * duration)
    summary: dict[str, Any] = {"duration_s": duration, "warmup_s": warm, "died": died, "nodes": {}}
    for name in NODES:
        after = [v for t, r in rss if t >= warm and (v := r.get(name)) is not None]
        node: dict[str, Any] = {"rss_start_mb": after[0] if after else None, "rss_end_mb": after[-1] if after else None,
                                "rss_growth_mb": (max(after[-3:]) - min(after[:3])) if len(after) >= 6 else None}
        d = [(t - t0, v) for t, n, v in diag if n == f"/dobc/{name}" and "ticks" in v]
        if d:
            span = [(t, int(v["ticks"]), int(v["deadline_misses"])) for t, v in d if t >= warm]
            if len(span) >= 8:
                q = len(span) // 4
                first = (span[q][1] - span[0][1], span[q][2] - span[0][2])
                last = (span[-1][1] - span[-1 - q][1], span[-1][2] - span[-1 - q][2])
                node["misses_per_tick_first_quarter"] = first[1] / max(first[0], 1)
                node["misses_per_tick_last_quarter"] = last[1] / max(last[0], 1)
                # per /diagnostics interval (~1 s): the median of each quarter, which a burst of load shorter than
                # half a quarter does not move and a trend does (the check uses these)
                rates = [(b[2] - a[2]) / max(b[1] - a[1], 1) for a, b in zip(span, span[1:])]
                node["median_misses_per_tick_first_quarter"] = statistics.median(rates[:q])
                node["median_misses_per_tick_last_quarter"] = statistics.median(rates[-q:])
            node["ticks"] = int(d[-1][1]["ticks"])
            node["deadline_misses"] = int(d[-1][1]["deadline_misses"])
            ages = [float(x) for _, v in d for k, x in v.items() if k.startswith("age_max_")]
            node["largest_input_age_s"] = max(ages) / 1e3 if ages else None
            node["status_changes"] = int(d[-1][1].get("status_changes", "0"))
        summary["nodes"][name] = node
    return {"summary": summary, "rss": rss, "diag_count": len(diag)}


def miss_trend(name: str, node: dict[str, Any]) -> list[str]:
    """The trend check of one node's summary: last quarter's median misses per tick <= 2x the first's + 0.01."""
    first, last = node.get("median_misses_per_tick_first_quarter"), node.get("median_misses_per_tick_last_quarter")
    if first is None or last is None:
        return [f"{name}: too few /diagnostics to see a trend in deadline misses"]
    if last > 2 * first + 0.01:
        return [f"{name}: deadline misses per tick (median of 1 s intervals) went from {first:.3f} to {last:.3f}"]
    return []


def check(report: dict[str, Any], trend: bool = True) -> list[str]:
    """What violates the soak's goals (empty if none).

    Parameters
    ----------
    report : dict
        What :func:`summarise` returned.
    trend : bool
        Judge the trend in deadline misses too. Only a long run can (``bench/soak.py``, >= 10 min): over 60 s on a
        shared machine the host's noise is as large as any trend, so the 60 s CI run checks the floors alone
        (memory, deaths, ticks, input ages).

    Returns
    -------
    list of str
        One line per problem.
    """
    s = report["summary"]
    problems = [f"{n} died (code {c})" for n, c in s["died"].items()]
    for name, n in s["nodes"].items():
        if n.get("rss_growth_mb") is None:
            problems.append(f"{name}: no memory samples after the warm-up")
        elif n["rss_growth_mb"] > GROWTH_MB:
            problems.append(f"{name}: RSS grew {n['rss_growth_mb']:.1f} MB (> {GROWTH_MB} MB)")
        if name == "reference_generator":
            continue  # no loop timing of its own
        if "ticks" not in n or n["ticks"] < 0.25 * RATE * s["duration_s"]:
            problems.append(f"{name}: only {n.get('ticks')} ticks")
        if trend:
            problems.extend(miss_trend(name, n))
        age = n.get("largest_input_age_s")
        if age is None or age > AGE_LIMIT_S:
            problems.append(f"{name}: largest input age {age} s (> {AGE_LIMIT_S} s)")
    return problems
