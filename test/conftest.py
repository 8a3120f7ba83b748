"""Shared fixtures and small test plants."""

from __future__ import annotations

import numpy as np
import pytest

from dobc_ros.core.plants import Plant


class ConstantGainPlant(Plant):
    """Well-posed test plant of any order: F(x) = -a x_n - b x_1, constant invertible G, optional constant d."""

    name = "test_constant_gain"

    def __init__(self, n: int = 2, m: int = 2, d_const=None, **kw):
        super().__init__(**kw)
        self.n, self.m = n, m
        rng = np.random.default_rng(7)
        self._G = np.eye(m) * 1.5 + 0.3 * rng.standard_normal((m, m))
        self._d = np.zeros(m) if d_const is None else np.asarray(d_const, dtype=float)

    def F(self, x):
        return -0.5 * x[-self.m:] - np.sin(x[:self.m])

    def G(self, x):
        return self._G

    def d(self, x, t):
        return self._d


def eq52_terms(x, t):
    """F(x), G(x), dF(x), d(x, t) of the paper's eq. (52), transcribed from /work/shared/PAPER_NOTES.md independently of
    dobc_ros.core.plants (shapes (2,), (2, 2), (2,), (2,))."""
    x11, x12, x21, x22 = x
    F = np.array([(1 + x11 ** 2) * x21 + x12 * np.exp(-0.5 * x22), np.sin(x11 * x22) + x21 * x12 ** 2])
    G = np.array([[-1 + np.cos(x12 * x22) + np.sin(x11 * x22), 1.0], [1 - np.exp(x12 * x22), 1 - x12 * x22 * np.exp(-x11 * x21)]])
    dF = np.array([0.2 * np.sin(0.1 * x11 * x21) + 0.3 * np.sin(0.2 * x12 * x22), 0.2 * np.sin(0.1 * x12 * x21) + 0.3 * np.sin(0.2 * x11 * x22)])
    d = np.array([0.2 * np.sin(0.5 * x11 * x22) + 0.3 * np.sin(0.2 * np.sqrt(t) * x12 * x21),
                  0.3 * np.sin(0.25 * x12 * x21) + 0.2 * np.sin(0.2 * np.sqrt(t + 1) * x11 * x22)])
    return F, G, dF, d


def pytest_report_header(config):
    """Which rclpy the run uses (the Kilted or the Jazzy wheels), read from the installed distributions."""
    from importlib.metadata import PackageNotFoundError, version

    for dist in ("ros-jazzy-rclpy", "ros-rclpy"):
        try:
            return f"rclpy: {dist} {version(dist)}"
        except PackageNotFoundError:
            continue
    return "rclpy: not installed"


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


#: the multi-process tests over real DDS: their wall-clock bounds (a rate, a deadline, a discovery) depend on how a
#: shared 2-core host schedules 4-6 processes (elsewhere a multi-process test is marked ``@pytest.mark.live``)
LIVE_FILES = ("_live.py", "test_jazzy_smoke.py")


def pytest_collection_modifyitems(config, items):
    """A multi-process test that fails is run once more (pytest-rerunfailures; in a new domain, tmp dir and
    processes), and the run's summary counts it as ``rerun``: a defect fails both runs, one descheduled second
    of the host does not sink CI (docs/RELIABILITY.md, "Reruns"). The in-process tests never rerun.

    With pytest-xdist (``-n 2 --dist loadgroup``, as ``.ci/run``) these multi-process tests are one group, so they
    run one at a time on one worker, as without xdist, while the other worker takes the in-process tests and the
    benchmarks' smoke runs (which assert no time): no two of them run at once."""
    reruns = config.pluginmanager.hasplugin("rerunfailures")
    for item in items:
        if item.path.name.endswith(LIVE_FILES) or item.get_closest_marker("live"):
            item.add_marker(pytest.mark.xdist_group("live"))
            if reruns:
                item.add_marker(pytest.mark.flaky(reruns=1, reruns_delay=2))


#: the failed first attempts of rerun tests: (test id, phase, report text), printed at the end of the run
_RERUN_CAUSES: list[tuple[str, str, str]] = []
#: lines of each failed attempt's report kept in the summary (its end: the assertion and the captured output)
RERUN_CAUSE_LINES = 80


def pytest_runtest_logreport(report):
    """Keep why a rerun test's first attempt failed: pytest-rerunfailures reports it as ``rerun`` and prints only
    its name, so a rerun that then passes left no cause in the CI log (docs/RELIABILITY.md, "Reruns"). With xdist
    the workers' reports reach this hook in the controller, their text intact."""
    if report.outcome == "rerun":
        text = report.longreprtext
        for title, content in report.sections:
            text += f"\n--- {title} ---\n{content}"
        _RERUN_CAUSES.append((report.nodeid, report.when, text))


def pytest_terminal_summary(terminalreporter):
    """After the summary: the failed first attempt of every rerun test, the last lines of its report."""
    if not _RERUN_CAUSES:
        return
    terminalreporter.section("why the reruns ran: the failed first attempts")
    for nodeid, when, text in _RERUN_CAUSES:
        lines = text.splitlines()
        terminalreporter.write_line(f"{nodeid} ({when}; last {min(len(lines), RERUN_CAUSE_LINES)} of {len(lines)} lines):")
        for line in lines[-RERUN_CAUSE_LINES:]:
            terminalreporter.write_line(f"    {line}")
