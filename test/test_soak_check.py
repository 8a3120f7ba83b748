"""The soak's summary and checks (dobc_ros.soak_check, which bench/soak.py applies) on synthetic records:
what they must flag, and what they must not."""

from __future__ import annotations

from collections.abc import Callable

from dobc_ros import soak_check as soak

NAMES = soak.NODES
LOOPS = [n for n in NAMES if n != "reference_generator"]


def records(duration: float, misses_in: Callable[[int], int], rss_growth: float = 0.0) -> dict:
    """A run of ``duration`` s: /diagnostics every second from every node (RATE ticks a second, ``misses_in(t)``
    misses in the second ending at t), RSS every 2 s growing linearly by ``rss_growth`` MB."""
    t0 = 1000.0
    diag, rss = [], []
    ticks = {n: 0 for n in NAMES}
    misses = {n: 0 for n in NAMES}
    for sec in range(1, int(duration) + 1):
        for n in NAMES:
            ticks[n] += int(soak.RATE)
            misses[n] += misses_in(sec)
            diag.append((t0 + sec, f"/dobc/{n}", {"ticks": str(ticks[n]), "deadline_misses": str(misses[n]),
                                                  "age_max_state_ms": "20.0"}))
    for t in range(0, int(duration), 2):
        rss.append((float(t), {n: 70.0 + rss_growth * t / duration for n in NAMES}))
    return soak.summarise(duration, t0, rss, diag, {})


def test_a_clean_run_passes():
    assert soak.check(records(60, lambda t: 1)) == []


def test_a_burst_of_load_in_the_last_quarter_is_not_a_trend():
    # 4 bad seconds of the last quarter's 10 (what a burst from elsewhere does) move its mean, not its median
    rep = records(60, lambda t: 40 if t in (50, 53, 56, 59) else 1)
    s = rep["summary"]["nodes"]["plant_simulator"]
    assert s["misses_per_tick_last_quarter"] > 2 * s["misses_per_tick_first_quarter"] + 0.01  # the mean would flag it
    assert soak.check(rep) == []


def test_misses_that_keep_rising_are_a_trend():
    problems = soak.check(records(60, lambda t: int(t * 0.5)))
    assert sorted(p.split(":")[0] for p in problems) == sorted(LOOPS), problems
    assert all("went from" in p for p in problems)


def test_the_floors_only_check_ignores_the_trend_but_not_the_floors():
    rising = records(60, lambda t: int(t * 0.5))
    assert soak.check(rising, trend=False) == []
    rising["summary"]["died"] = {"disturbance_observer": -9}
    rising["summary"]["nodes"]["plant_simulator"]["largest_input_age_s"] = 2 * soak.AGE_LIMIT_S
    assert soak.check(rising, trend=False) == ["disturbance_observer died (code -9)",
                                               f"plant_simulator: largest input age 2.0 s (> {soak.AGE_LIMIT_S} s)"]


def test_memory_growth_and_a_dead_node_are_flagged():
    rep = records(60, lambda t: 1, rss_growth=3 * soak.GROWTH_MB)
    assert len([p for p in soak.check(rep) if "RSS grew" in p]) == len(NAMES)
    rep["summary"]["died"] = {"plant_simulator": -9}
    assert "plant_simulator died (code -9)" in soak.check(rep)
