"""Parameter files, validation with the paper's conditions, dobc-sim CLI layers, metrics."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from dobc_ros import sim
from dobc_ros.core.config import SCHEMA, cross_check, dump_params, load_params_file, monitor_every, validate
from dobc_ros.core.errors import ConfigError
from dobc_ros.core.metrics import compute_metrics
from dobc_ros.core.records import read_csv
from dobc_ros.core.simulate import csv_columns, simulate

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "config").glob("*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_load_and_validate(path):
    values, _ = validate(load_params_file(path))
    assert values["n"] * values["m"] == len(values["initial_state"])


def test_paper_config_is_the_printed_settings():
    v, _ = validate(load_params_file(ROOT / "config" / "paper_sec5.yaml"))
    assert v["observer_gain"] == [200.0] and v["k"] == [200.0] and v["gamma"] == 50.0
    assert v["beta"] == 0.002 and v["delta"] == 0.05 and v["adaptation_gain"] == [0.01]
    assert v["initial_state"] == [0.0, 0.1, -0.1, 0.1] and v["initial_disturbance_estimate"] == [0.0, 0.1]
    assert v["saturation_lower"] == [-2.0, -1.5] and v["saturation_upper"] == [1.8, 1.2]


@pytest.mark.parametrize("override,message", [
    ({"observer_gain": [1.0]}, "K - I > 0"),
    ({"observer_gain": [300.0, 250.0, 10.0, 300.0]}, "symmetric"),
    ({"observer_gain": [1.0, 2.0, 3.0]}, "length 1, 2 or 4"),
    ({"k": [-3.0]}, "Hurwitz"),
    ({"k": [1.0, 2.0]}, "length n-1"),
    ({"gamma": 0.5}, "gamma must be > 0.5"),
    ({"beta": 0.0}, "beta must be > 0"),
    ({"delta": -1.0}, "delta must be > 0"),
    ({"adaptation_gain": [0.01, -0.01, 0.01, 0.01, 0.01, 0.01, 0.01]}, "Lambda > 0"),
    ({"initial_state": [0.0, 0.1, 0.2]}, "initial_state must have length n\\*m = 4"),
    ({"saturation_lower": [2.0, -1.0], "saturation_upper": [1.0, 1.0]}, "saturation_lower must be <="),
    ({"integration_step": 0.0003}, "whole number"),
    ({"gamma": "fast"}, "gamma must be a number"),
    ({"scheme": "section6"}, "scheme must be one of"),
    ({"bogus": 1.0}, "unknown parameter 'bogus'"),
    ({"initial_weights": [0.1, 0.2]}, "r\\*m = 14"),
    ({"time_mode": "realtime", "control_rate": 1000.0, "monitor_rate": 300.0}, "monitor_rate must divide control_rate"),
    ({"time_mode": "realtime", "control_rate": 1000.0, "monitor_rate": 2000.0}, "monitor_rate must divide control_rate"),
    ({"time_mode": "lockstep", "monitor_rate": 100.0}, "refused in lockstep"),
])
def test_validation_names_the_condition(override, message):
    with pytest.raises(ConfigError, match=message):
        validate(override)


def test_monitor_rate_that_divides_the_control_rate_is_accepted():
    v, _ = validate({"time_mode": "realtime", "control_rate": 1000.0, "monitor_rate": 125.0})
    assert monitor_every(v) == 8
    assert monitor_every(validate({"time_mode": "lockstep"})[0]) == 1  # 0, the default: every sample


def test_integer_literal_is_a_valid_double():
    v, _ = validate({"gamma": 60})
    assert v["gamma"] == 60.0 and isinstance(v["gamma"], float)


def test_weak_observer_gain_warns_but_passes():
    _, warnings = validate({"observer_gain": [1.2]})
    assert any("K - 1.5 I" in w for w in warnings)


def test_dump_then_load_round_trips(tmp_path):
    v, _ = validate({"gamma": 7.0, "k": [3.0]})
    p = tmp_path / "p.yaml"
    p.write_text(dump_params(v))
    assert load_params_file(p) == v


def _write(tmp_path, text):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    return p


def test_nodes_that_would_disagree_are_refused(tmp_path):
    # n is declared by all four nodes: the controller's section gives it 3, the others get 2 from /**
    p = _write(tmp_path, "/**:\n  ros__parameters:\n    n: 2\n/**/adaptive_fuzzy_controller:\n  ros__parameters:\n    n: 3\n")
    with pytest.raises(ConfigError, match="'n' is 2 for /dobc/plant_simulator but 3 for /dobc/adaptive_fuzzy_controller"):
        load_params_file(p)


def test_later_section_wins_as_in_rcl(tmp_path):
    # rcl applies matching sections in file order: /** after the exact name replaces its gamma
    p = _write(tmp_path, "/dobc/adaptive_fuzzy_controller:\n  ros__parameters:\n    gamma: 6.0\n"
                         "/**:\n  ros__parameters:\n    gamma: 5.0\n")
    assert load_params_file(p)["gamma"] == 5.0
    p = _write(tmp_path, "/**:\n  ros__parameters:\n    gamma: 5.0\n"
                         "/dobc/adaptive_fuzzy_controller:\n  ros__parameters:\n    gamma: 6.0\n")
    assert load_params_file(p)["gamma"] == 6.0


@pytest.mark.parametrize("text,message", [
    ("adaptive_fuzzy_controller:\n  ros__parameters:\n    gamma: 6.0\n", "applies to none of /dobc/plant_simulator"),
    ("/**/plant_simulator:\n  ros__parameters:\n    gamma: 6.0\n", "'gamma' is given only to /dobc/plant_simulator"),
    ("/**:\n  ros__parameters:\n    k: [3, 4.0]\n", "one type"),
    ("/**:\n  ros__parameters:\n    gamma:\n", "no value"),
])
def test_files_the_nodes_would_not_read_as_meant_are_refused(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_params_file(_write(tmp_path, text))


def test_exponent_literals_are_doubles(tmp_path):
    p = _write(tmp_path, "/**/adaptive_fuzzy_controller:\n  ros__parameters:\n    delta: 5e-4\n    gamma: 3\n    beta: 2e-3\n")
    v, _ = validate(load_params_file(p))
    assert v["delta"] == 0.0005 and v["beta"] == 0.002 and v["gamma"] == 3.0 and isinstance(v["gamma"], float)


@pytest.mark.parametrize("text,message", [("[1, 2]", "not a ROS 2 parameters file"), ("a: {b: 1}", "no 'ros__parameters'"),
                                          ("a: &x {ros__parameters: {gamma: 3.0}}\nb: *x\n", "aliases"),
                                          ("a: [", "not valid YAML")])
def test_malformed_files_are_refused(tmp_path, text, message):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_params_file(p)


def test_every_parameter_is_documented():
    for spec in SCHEMA.values():
        assert spec.description and spec.nodes


# ---- CLI layers
def _cfg(tmp_path, body):
    p = tmp_path / "cfg.yaml"
    p.write_text("/**:\n  ros__parameters:\n" + "".join(f"    {line}\n" for line in body))
    return str(p)


def test_command_writes_exact_columns(tmp_path):
    out = tmp_path / "run.csv"
    rc = sim.command(str(ROOT / "config" / "paper_sec5.yaml"), "sampled", 0.05, str(out), quiet=True)
    assert rc == sim.ExitCode.OK
    cols, data = read_csv(out)
    assert cols == ["t", "x1_1", "x1_2", "x2_1", "x2_2", "yd_1", "yd_2", "e_1", "e_2", "v_1", "v_2", "u_1", "u_2",
                    "ur_1", "ur_2", "dhat_1", "dhat_2", "w_norm"]
    assert cols == csv_columns(2, 2)
    assert data.shape == (51, 18)
    assert_allclose(data[:, 0], np.arange(51) * 1e-3, atol=1e-15)


@pytest.mark.parametrize("body,message", [
    (["bogus: 3"], "unknown parameter 'bogus'"),
    (["k: [-5.0]"], "Hurwitz"),
    (["observer_gain: [0.5]"], "K - I > 0"),
    (["initial_state: [1.0]"], "initial_state must have length"),
])
def test_command_reports_bad_input_in_one_line(tmp_path, capsys, body, message):
    rc = sim.command(_cfg(tmp_path, body), "sampled", 0.01, str(tmp_path / "o.csv"))
    err = capsys.readouterr().err
    assert rc == sim.ExitCode.ERROR
    assert message.replace("\\", "") in err and err.count("\n") == 1 and "Traceback" not in err


def test_command_missing_file(tmp_path, capsys):
    assert sim.command(str(tmp_path / "none.yaml"), "sampled", 1.0, str(tmp_path / "o.csv")) == sim.ExitCode.ERROR
    assert "cannot read config" in capsys.readouterr().err


def test_literal_paper_settings_diverge_and_keep_the_csv(tmp_path, capsys):
    out = tmp_path / "lit.csv"
    rc = sim.command(str(ROOT / "config" / "paper_sec5.yaml"), "sampled", 5.0, str(out))
    err = capsys.readouterr().err
    assert rc == sim.ExitCode.DIVERGED
    assert err.startswith("diverged at t=")
    _, data = read_csv(out)
    assert np.all(np.isfinite(data)) and 0.5 < data[-1, 0] < 5.0


def test_main_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        sim.main(["--config", "x.yaml", "--mode", "warp"])
    assert exc.value.code == 2


def test_console_script_runs(tmp_path):
    out = tmp_path / "o.csv"
    p = subprocess.run([sys.executable, "-m", "dobc_ros.sim", "--config", str(ROOT / "config" / "paper_sec5.yaml"),
                        "--duration", "0.01", "-o", str(out)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert "completed" in p.stdout and out.exists()


# ---- metrics
def test_metrics_on_known_signals():
    t = np.linspace(0, 10, 10001)
    e = np.column_stack((np.full_like(t, 0.5), np.where(t < 5, 1.0, 0.0)))
    u = np.column_stack((np.full_like(t, 2.0), np.zeros_like(t)))
    v = np.column_stack((np.where(t < 2.5, 5.0, 0.0), np.zeros_like(t)))
    m = compute_metrics(t, e, u, v, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), transient=6.0)
    assert_allclose(m.iae, [5.0, 5.0], rtol=1e-3)
    assert_allclose(m.ise, [2.5, 5.0], rtol=1e-3)
    assert_allclose(m.itae[0], 0.5 * 50.0, rtol=1e-6)
    assert_allclose(m.rms_after, [0.5, 0.0], atol=1e-12)
    assert_allclose(m.max_after, [0.5, 0.0], atol=1e-12)
    assert_allclose(m.effort, 40.0, rtol=1e-9)
    assert_allclose(m.saturated_fraction, [0.25, 0.0], atol=1e-3)


def test_parameter_reference_is_in_sync():
    from dobc_ros.core.config import HANDWRITTEN_MARK, schema_markdown

    text = (ROOT / "docs" / "PARAMETERS.md").read_text()
    assert text.split(HANDWRITTEN_MARK)[0] == schema_markdown() + "\n", "run: python -m dobc_ros.core.config --update docs/PARAMETERS.md"
    assert "## Live changes the default scenario tolerates" in text.split(HANDWRITTEN_MARK)[1]


def test_reference_update_keeps_the_handwritten_part(tmp_path):
    from dobc_ros.core.config import HANDWRITTEN_MARK, schema_markdown, update_reference

    p = tmp_path / "P.md"
    p.write_text("# stale table\n" + HANDWRITTEN_MARK + "\nmeasured by hand\n")
    update_reference(p)
    assert p.read_text() == schema_markdown() + "\n" + HANDWRITTEN_MARK + "\nmeasured by hand\n"


@pytest.mark.parametrize("changed,bad,message", [
    (["saturation_upper"], {"saturation_lower": [5.0, 5.0]}, "saturation_lower must be <= saturation_upper"),
    (["k"], {"k": [-1.0]}, "Hurwitz"),
    (["observer_gain"], {"observer_gain": [0.5]}, "K - I > 0"),
    (["fuzzy_centres"], {"initial_weights": [0.1, 0.2]}, "initial_weights must have length"),  # r changed under W0
    (["m"], {"saturation_lower": [0.0]}, "saturation_lower must have length m"),
])
def test_live_cross_check_checks_every_condition_the_change_takes_part_in(changed, bad, message):
    """cross_check(..., changed) re-checks each condition that involves a changed name, also through n, m or r."""
    values = validate({})[0] | bad
    with pytest.raises(ConfigError, match=message):
        cross_check(values, list(SCHEMA), changed)
    with pytest.raises(ConfigError, match=message):
        cross_check(values, list(SCHEMA))  # and the full check agrees


def test_live_cross_check_skips_conditions_the_change_does_not_touch():
    """A violated condition that no changed name takes part in is not re-evaluated (it held when it was accepted)."""
    values = validate({})[0] | {"k": [-1.0]}
    assert cross_check(values, list(SCHEMA), ["gamma"]) == []
    _, warnings = validate({"observer_gain": [1.2]})
    assert any("K - 1.5 I" in w for w in warnings)
    assert cross_check(validate({"observer_gain": [1.2]})[0], list(SCHEMA), ["gamma"]) == []  # warned once, not per set


@pytest.mark.live
def test_launch_with_an_exponent_literal_draws_its_bar_and_equals_dobc_sim(tmp_path):
    """Live: the nodes (rcl) read ``delta: 5e-4`` as 0.0005 -- the lockstep run equals ``dobc-sim`` of the
    ``0.0005`` file to 1e-9 -- and on a terminal ``dobc-launch`` draws the lockstep bar from ``/clock``."""
    from pty_run import run_on_pty

    from ros_helpers import fresh_domain_id

    text = (ROOT / "config" / "paper_sec5_working.yaml").read_text()
    assert "    delta: 0.0005 " in text
    cfg = tmp_path / "exp.yaml"
    cfg.write_text(text.replace("    delta: 0.0005 ", "    delta: 5e-4 "))
    csv = tmp_path / "launch.csv"
    rc, out, term = run_on_pty(["dobc_ros.launcher", "--config", str(cfg), "--duration", "0.5", "--csv", str(csv),
                                "--domain-id", str(fresh_domain_id())], timeout=180)
    assert rc == 0, term[-2000:]
    assert "dobc-launch lockstep" in term and "500/500" in term and "step/s" in term
    ref = tmp_path / "sim.csv"
    assert sim.command(str(ROOT / "config" / "paper_sec5_working.yaml"), "sampled", 0.5, str(ref), quiet=True) == sim.ExitCode.OK
    (cols, data), (ref_cols, ref_data) = read_csv(csv), read_csv(ref)
    assert cols == ref_cols and data.shape == ref_data.shape == (501, 18)
    assert_allclose(data, ref_data, rtol=0, atol=1e-9)


def test_default_scenario_without_config(tmp_path, capsys):
    out = tmp_path / "d.csv"
    assert sim.command(None, "sampled", 0.2, str(out)) == sim.ExitCode.OK
    err = capsys.readouterr().err
    assert "using config " in err and "paper_sec5_working.yaml (the default scenario" in err
    ref = tmp_path / "r.csv"
    assert sim.command(str(ROOT / "config" / "paper_sec5_working.yaml"), "sampled", 0.2, str(ref), quiet=True) == sim.ExitCode.OK
    assert out.read_bytes() == ref.read_bytes() and read_csv(out)[1].shape == (201, 18)


def test_dobc_sim_prints_nothing_extra_when_piped(tmp_path):
    p = subprocess.run([sys.executable, "-m", "dobc_ros.sim", "--config", str(ROOT / "config" / "paper_sec5_working.yaml"),
                        "--duration", "0.3", "-o", str(tmp_path / "o.csv")], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0 and p.stderr == "" and p.stdout.startswith("completed 0.3 s")


@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_progress_callback_reports_rising_time_and_does_not_change_the_run(mode):
    values, _ = validate(load_params_file(ROOT / "config" / "paper_sec5_working.yaml"))
    seen: list[float] = []
    with_bar = simulate(values, mode, 1.2, progress=seen.append)
    plain = simulate(values, mode, 1.2)
    assert np.array_equal(with_bar.data, plain.data)
    assert len(seen) >= 2 and seen == sorted(seen) and 0.0 <= seen[0] and seen[-1] <= 1.2


def test_dobc_sim_draws_its_bar_on_a_terminal(tmp_path):
    from pty_run import run_on_pty

    rc, out, term = run_on_pty(["dobc_ros.sim", "--duration", "2", "-o", str(tmp_path / "o.csv")])
    assert rc == 0 and "dobc-sim sampled" in term and "2000/2000" in term and "step/s" in term
    rc, out, term = run_on_pty(["dobc_ros.sim", "--duration", "2", "-o", str(tmp_path / "o.csv"), "--quiet"])
    assert rc == 0 and out == "" and term == ""
