"""Live: a controller whose law ignores D̂ (``scheme: computed_torque``) never waits for it (issue 12, item 7).

Lockstep without an observer node: with computed_torque the loop runs to ``stop_time``; with the Section 5 law
(which uses D̂) the same loop stalls, the plant re-sending its state. Before the fix the controller waited for
D̂ whenever ``use_observer`` was true, whatever the scheme.
"""

from __future__ import annotations

from ros_helpers import ROOT, Processes, node_cmd, wait_for

PAPER = ROOT / "config" / "paper_sec5.yaml"


def _run_without_observer(tmp_path, scheme: str, seconds: float) -> tuple[int | None, str]:
    tmp_path.mkdir(parents=True, exist_ok=True)
    overlay = tmp_path / "scheme.yaml"  # a later params file wins over PAPER's scheme (a -p would not)
    overlay.write_text(f"/dobc/adaptive_fuzzy_controller:\n  ros__parameters:\n    scheme: {scheme}\n")
    with Processes(logdir=tmp_path) as procs:
        plant = procs.start("plant_simulator", node_cmd("plant_simulator", "--params-file", str(PAPER), "-p", "stop_time:=0.2",
                                                        "-p", "start_after_subscribers:=2"))
        procs.start("adaptive_fuzzy_controller", node_cmd("adaptive_fuzzy_controller", "--params-file", str(PAPER),
                                                          "--params-file", str(overlay)))
        procs.start("reference_generator", node_cmd("reference_generator", "--params-file", str(PAPER)))
        wait_for(lambda: plant.poll() is not None, seconds)
        return plant.poll(), procs.log("plant_simulator")


def test_computed_torque_runs_without_an_observer(tmp_path):
    code, log = _run_without_observer(tmp_path / "ct", "computed_torque", 90)
    assert code == 0 and "stop_time reached at t=0.2 s after 200 steps" in log, log


def test_section5_without_an_observer_waits_for_dhat(tmp_path):
    code, log = _run_without_observer(tmp_path / "s5", "section5", 12)
    assert code is None and "peers matched" in log and "stop_time reached" not in log, log
