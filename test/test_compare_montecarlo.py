"""dobc-compare and dobc-montecarlo: overrides, tables, CLI error paths, reproducibility from the seed, serial = parallel = Dask."""

import csv
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pty_run import run_on_pty

from dobc_ros import compare, montecarlo
from dobc_ros.batch import load_case, parse_override, run_case
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.errors import ConfigError
from dobc_ros.core.metrics import compute_metrics
from dobc_ros.core.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
THIRD = str(ROOT / "config" / "third_order.yaml")
ARM = str(ROOT / "config" / "manipulator.yaml")
PAPER = str(ROOT / "config" / "paper_sec5_working.yaml")

# Monte-Carlo tests stay small: 0.3 s runs
MC = dict(mode="sampled", duration=0.3, transient=0.1, threshold=0.5)


# --------------------------------------------------------------------------- overrides

@pytest.mark.parametrize("text,expect", [
    ("delta=1e-4", ("delta", 1e-4)),
    ("use_observer=false", ("use_observer", False)),
    ("saturation_lower=[-1e9, -2.0]", ("saturation_lower", [-1e9, -2.0])),
    ("delta=5e-4", ("delta", 5e-4)),  # rcl's typing (PyYAML's YAML 1.1 made it the string '5e-4')
    ("k=[3, 4]", ("k", [3, 4])),
    ("scheme='5'", ("scheme", "5")),
    ("scheme=section4", ("scheme", "section4")),
    ("label=full, W(0) = 0", ("label", "full, W(0) = 0")),
])
def test_parse_override(text, expect):
    assert parse_override(text) == expect


@pytest.mark.parametrize("bad", ["delta", "=3", "k=[1, 2", "saturation_lower=[-1e9, -2]"])  # rcl refuses mixed lists
def test_parse_override_refuses(bad):
    with pytest.raises(ConfigError):
        parse_override(bad)


def test_parse_spec_and_cases():
    path, over, label = compare.parse_spec(f"{THIRD}@delta=0.05@label=paper delta")
    assert path == THIRD and over == {"delta": 0.05} and label == "paper delta"
    cases = compare.build_cases([THIRD], [], ablations=True)
    assert [c.label for c in cases] == [f"third_order: {s}" for s, _ in compare.ABLATIONS]
    assert [c.values["scheme"] for c in cases] == ["section5", "section5", "section5", "section4", "computed_torque"]
    assert [c.values["use_observer"] for c in cases] == [True, False, True, True, True]
    assert [c.values["use_fuzzy"] for c in cases] == [True, True, False, True, True]
    mixed = compare.build_cases([THIRD, f"{THIRD}@delta=0.05"], [], ablations=True)  # a spec with @ runs once, as written
    assert [c.label for c in mixed][5:] == ["third_order [delta=0.05]"] and len(mixed) == 6
    with pytest.raises(ConfigError, match="different numbers of outputs"):
        compare.build_cases([THIRD, str(ROOT / "examples" / "plant_plugin" / "pendulum.yaml")])
    with pytest.raises(ConfigError, match="same label"):
        compare.build_cases([THIRD, THIRD])
    with pytest.raises(ConfigError, match="third_order.yaml with gamma=0.1: gamma must be > 0.5"):
        compare.build_cases([f"{THIRD}@gamma=0.1"])


# --------------------------------------------------------------------------- dobc-compare

def test_compare_writes_tables_and_plots(tmp_path):
    out = tmp_path / "cmp"
    rc = compare.main([f"{THIRD}@label=full", "-o", str(out), "--duration", "0.5", "--transient", "0.2", "--workers", "1",
                       "-q", f"{THIRD}@use_observer=false@label=no obs"])  # a config after the options (intermixed)
    assert rc == 0
    for name in ("metrics.md", "metrics.csv", "errors.png", "inputs.png"):
        assert (out / name).stat().st_size > 0
    md = (out / "metrics.md").read_text()
    assert "| full | completed |" in md and "| no obs | completed |" in md
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [r["run"] for r in rows] == ["full", "no obs"]
    # the CSV holds the metrics of a direct simulation of the same configuration
    values, _ = validate(load_params_file(THIRD))
    r = simulate(values, "sampled", 0.5)
    cols = r.columns
    m = compute_metrics(r.data[:, 0], r.column("e"), r.column("u"), r.column("v"), np.array(values["saturation_lower"]),
                        np.array(values["saturation_upper"]), 0.2)
    assert_allclose([float(rows[0][f"iae_{j}"]) for j in (1, 2)], m.iae, rtol=1e-15)
    assert_allclose([float(rows[0][f"max_after_{j}"]) for j in (1, 2)], m.max_after, rtol=1e-15)
    assert_allclose(float(rows[0]["effort"]), m.effort, rtol=1e-15)
    assert float(rows[0]["saturated_s_2"]) == pytest.approx(m.saturated_fraction[1] * 0.501)
    assert cols[0] == "t"


def test_compare_reports_divergence_as_a_row(tmp_path):
    out = tmp_path / "cmp"
    rc = compare.command([f"{PAPER}@label=literal band@saturation_lower=[-2.0,-1.5]@saturation_upper=[1.8,1.2]@k=[200.0]@gamma=50.0"],
                         str(out), duration=2.0, transient=0.5, quiet=True)
    assert rc == 0
    assert "| literal band | diverged at t=" in (out / "metrics.md").read_text()


def test_compare_parallel_equals_serial(tmp_path):
    specs = [f"{THIRD}@label=a", f"{THIRD}@delta=0.05@label=b"]
    assert compare.command(specs, str(tmp_path / "s"), duration=0.3, transient=0.1, workers=1, quiet=True) == 0
    assert compare.command(specs, str(tmp_path / "p"), duration=0.3, transient=0.1, workers=2, quiet=True) == 0
    assert (tmp_path / "s" / "metrics.csv").read_text() == (tmp_path / "p" / "metrics.csv").read_text()


@pytest.mark.parametrize("argv,message", [
    (["nope.yaml", "-o", "X"], "cannot read config nope.yaml"),
    ([f"{THIRD}@bogus=1", "-o", "X"], "unknown parameter 'bogus'"),
    ([f"{THIRD}@delta", "-o", "X"], "is not KEY=VALUE"),
    ([THIRD, "-o", "X", "--duration", "0"], "--duration must be > 0"),
    ([THIRD, "-o", "X", "--duration", "1", "--transient", "2"], "--transient must be in"),
    ([THIRD, "-o", "X", "--workers", "0", "--duration", "0.1", "--transient", "0"], "--workers must be >= 1"),
])
def test_compare_error_paths(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert compare.main(argv) == compare.ExitCode.ERROR
    err = capsys.readouterr().err
    assert err.startswith("dobc-compare: error: ") and message in err and "Traceback" not in err


def test_compare_usage_error():
    with pytest.raises(SystemExit) as exc:
        compare.main(["-o", "X"])
    assert exc.value.code == compare.ExitCode.USAGE


# --------------------------------------------------------------------------- Monte-Carlo

def _same(a, b):
    """Records equal, NaN equal to NaN."""
    da, db = asdict(a), asdict(b)
    for k in da:
        x, y = da[k], db[k]
        if isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), k
        else:
            assert x == y, (k, x, y)


def test_run_seeds_are_a_stream():
    assert montecarlo.run_seeds(7, 3) == montecarlo.run_seeds(7, 10)[:3]
    assert montecarlo.run_seeds(7, 3) != montecarlo.run_seeds(8, 3)


def test_perturbation_within_ranges():
    base = load_case(THIRD).values
    for s in montecarlo.run_seeds(3, 20):
        p = montecarlo.perturb(base, s, montecarlo.DEFAULT_RANGES)
        assert np.all(np.abs(np.array(p["initial_state"]) - base["initial_state"]) <= 0.1)
        assert 0.5 <= p["disturbance_gain"] / base["disturbance_gain"] <= 1.5
        assert 0.5 <= p["disturbance_frequency_scale"] <= 2.0
        assert 0.5 <= p["uncertainty_gain"] <= 1.5
        assert np.all((np.array(p["saturation_upper"]) >= 0.8) & (np.array(p["saturation_upper"]) <= 1.2))
        assert np.all((np.array(p["saturation_lower"]) <= -0.8) & (np.array(p["saturation_lower"]) >= -1.2))
        assert p == montecarlo.perturb(base, s, montecarlo.DEFAULT_RANGES)  # a pure function of the seed


def test_perturbation_reaches_the_plant():
    """Each drawn quantity changes the run: the perturbations are not ignored downstream."""
    base = load_case(THIRD).values
    ref = run_case(base, "sampled", 0.3, 0.1)
    for key, value in (("disturbance_gain", 1.5), ("disturbance_frequency_scale", 2.0), ("uncertainty_gain", 1.5),
                       ("initial_state", [0.25, -0.1, 0, 0, 0, 0]), ("saturation_upper", [1.0, 0.5])):
        r = run_case(validate(base | {key: value})[0], "sampled", 0.3, 0.1)
        assert not np.array_equal(r.data[:, 1:], ref.data[:, 1:]), key


def test_montecarlo_serial_equals_parallel_and_only_seed_reruns():
    base = load_case(THIRD).values
    seeds = montecarlo.run_seeds(11, 4)
    serial = montecarlo.run_set(base, seeds, montecarlo.DEFAULT_RANGES, workers=1, **MC)
    parallel = montecarlo.run_set(base, seeds, montecarlo.DEFAULT_RANGES, workers=2, **MC)
    for a, b in zip(serial, parallel, strict=True):
        _same(a, b)
    assert [r.index for r in parallel] == [0, 1, 2, 3] and [r.seed for r in parallel] == seeds
    assert len({r.max_error for r in serial}) == 4  # the runs differ
    again = montecarlo.run_set(base, [seeds[2]], montecarlo.DEFAULT_RANGES, workers=1, **MC)[0]  # what --only-seed runs
    _same(again, montecarlo.RunRecord(**(asdict(serial[2]) | {"index": 0})))


def test_montecarlo_dask_local_cluster_equals_serial():
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    base = load_case(THIRD).values
    seeds = montecarlo.run_seeds(5, 3)
    serial = montecarlo.run_set(base, seeds, montecarlo.DEFAULT_RANGES, workers=1, **MC)
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        dask_runs = montecarlo.run_set(base, seeds, montecarlo.DEFAULT_RANGES, workers=2, engine="dask",
                                       address=cluster.scheduler_address, **MC)
        with Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 2
    for a, b in zip(serial, dask_runs, strict=True):
        _same(a, b)


def test_montecarlo_cli_dask_engine_starts_its_own_cluster(tmp_path, capsys):
    """--engine dask without --scheduler: a LocalCluster of --workers processes; the same table as the process pool."""
    pytest.importorskip("dask.distributed")
    args = [THIRD, "--runs", "2", "--seed", "4", "--duration", "0.3", "--transient", "0.1", "--threshold", "0.5", "--workers", "2"]
    assert montecarlo.main(args + ["-o", str(tmp_path / "local")]) == 0
    assert montecarlo.main(args + ["--engine", "dask", "-o", str(tmp_path / "dask")]) == 0
    assert (tmp_path / "local" / "runs.csv").read_text() == (tmp_path / "dask" / "runs.csv").read_text()
    assert (tmp_path / "local" / "summary.md").read_text() == (tmp_path / "dask" / "summary.md").read_text()


def test_montecarlo_cli_outputs_and_worst_cases(tmp_path, capsys):
    out = tmp_path / "mc"
    rc = montecarlo.main([THIRD, "--runs", "3", "--seed", "2", "--workers", "1", "--duration", "0.3", "--transient", "0.1",
                          "--threshold", "0.5", "--range", "uncertainty_gain=0.9,1.1", "-o", str(out)])
    assert rc == 0
    md = capsys.readouterr().out
    assert "runs, --seed 2" in md and "**Success:" in md and "- uncertainty_gain: [0.9, 1.1]" in md
    seeds = montecarlo.run_seeds(2, 3)
    assert all(str(s) in md for s in seeds)  # the worst-case table lists the seeds
    rows = list(csv.DictReader(open(out / "runs.csv")))
    assert [int(r["seed"]) for r in rows] == seeds
    assert all(0.9 <= float(r["uncertainty_gain"]) <= 1.1 for r in rows)
    assert (out / "summary.md").read_text() == md and (out / "max_error_hist.png").stat().st_size > 0
    # rerun one alone: the same numbers, plus its record and figures
    rc = montecarlo.main([THIRD, "--only-seed", str(seeds[1]), "--duration", "0.3", "--transient", "0.1", "--threshold", "0.5",
                          "--range", "uncertainty_gain=0.9,1.1", "-o", str(out)])
    assert rc == 0
    line = capsys.readouterr().out
    assert f"seed {seeds[1]}: completed, max |e| after 0.1 s = {float(rows[1]['max_error']):.4g}" in line
    assert (out / f"seed_{seeds[1]}.csv").exists() and (out / f"seed_{seeds[1]}" / "fig3_errors.png").exists()


def test_montecarlo_success_threshold():
    base = load_case(THIRD).values
    seeds = montecarlo.run_seeds(1, 2)
    loose = montecarlo.run_set(base, seeds, montecarlo.DEFAULT_RANGES, workers=1, **(MC | {"threshold": 10.0}))
    tight = montecarlo.run_set(base, seeds, montecarlo.DEFAULT_RANGES, workers=1, **(MC | {"threshold": 1e-6}))
    assert all(r.success for r in loose) and not any(r.success for r in tight)


@pytest.mark.parametrize("argv,message", [
    ([THIRD, "--runs", "0"], "--runs must be >= 1"),
    ([THIRD, "--range", "bogus=1,2"], "unknown name 'bogus'"),
    ([THIRD, "--range", "uncertainty_gain=2,1"], "need finite LOW <= HIGH"),
    ([THIRD, "--range", "uncertainty_gain=a,b"], "expected NAME=LOW,HIGH"),
    ([THIRD, "--threshold", "0"], "--threshold must be > 0"),
    ([THIRD, "--seed", "-1"], "seeds must be non-negative"),
    ([THIRD, "--set", "gamma=0.1"], "gamma must be > 0.5"),
    (["nope.yaml"], "cannot read config nope.yaml"),
])
def test_montecarlo_error_paths(argv, message, capsys):
    assert montecarlo.main(argv + ["--duration", "0.2", "--transient", "0.1"]) == montecarlo.ExitCode.ERROR
    err = capsys.readouterr().err
    assert err.startswith("dobc-montecarlo: error: ") and message in err


def test_montecarlo_dask_missing_is_a_clear_error(monkeypatch, capsys):
    import builtins

    real = builtins.__import__

    def no_dask(name, *a, **kw):
        if name.startswith("dask"):
            raise ImportError(name)
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    assert montecarlo.main([THIRD, "--runs", "2", "--engine", "dask", "--duration", "0.2", "--transient", "0.1"]) == 1
    assert "--engine dask needs dask.distributed" in capsys.readouterr().err


def test_montecarlo_usage_error():
    with pytest.raises(SystemExit) as exc:
        montecarlo.main([THIRD, "--engine", "ray"])
    assert exc.value.code == montecarlo.ExitCode.USAGE


def test_markdown_cells_escape_pipes(tmp_path):
    out = tmp_path / "cmp"
    assert compare.command([f"{THIRD}@label=a|b"], str(out), duration=0.2, transient=0.1, quiet=True) == 0
    md = (out / "metrics.md").read_text()
    assert "| a\\|b | completed |" in md and r"max \|e\|" in md
    assert all(line.count("|") - line.count("\\|") == 10 for line in md.splitlines() if line.startswith("|"))


def test_ablations_doc_tables_are_the_generated_files():
    """docs/ABLATIONS.md quotes every table that docs/ablations/run_all.sh wrote, unchanged."""
    doc = (ROOT / "docs" / "ABLATIONS.md").read_text()
    files = sorted((ROOT / "docs" / "ablations").glob("*/metrics.md")) + sorted((ROOT / "docs" / "ablations").glob("*/summary.md"))
    assert len(files) >= 9
    for f in files:
        tables = [t for t in "\n".join(line if line.startswith("|") else "" for line in f.read_text().splitlines()).split("\n\n") if t.strip()]
        assert tables
        for table in tables:
            assert table.strip("\n") in doc, f"docs/ABLATIONS.md does not quote {f.relative_to(ROOT)}"
    script = (ROOT / "docs" / "ablations" / "run_all.sh").read_text()
    for f in files:
        assert f"$O/{f.parent.name} " in script, f.parent.name


# --------------------------------------------------------------------------- progress bars

MC_ARGV = ["dobc_ros.montecarlo", THIRD, "--runs", "3", "--duration", "0.2", "--transient", "0.1", "--workers", "1"]


@pytest.mark.skipif(pytest.importorskip("tqdm") is None, reason="tqdm not installed")
def test_montecarlo_draws_one_bar_per_batch_on_a_terminal():
    rc, out, term = run_on_pty(MC_ARGV)
    assert rc == 0 and "Success:" in out
    assert "dobc-montecarlo" in term and "3/3" in term and "run/s" in term  # tqdm's count and rate
    rc, out, term = run_on_pty(MC_ARGV + ["--quiet"])
    assert rc == 0 and out == "" and term == ""


def test_no_bar_when_stderr_is_not_a_terminal():
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", *MC_ARGV], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0 and p.stderr == "" and "Success:" in p.stdout
    argv = ["dobc_ros.compare", THIRD, "--duration", "0.2", "--transient", "0.1", "--workers", "1", "-o", "/dev/null/x"]
    p = subprocess.run([sys.executable, "-m", *argv[:-2]], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 2  # -o is required: argparse's usage error, nothing else


def test_compare_counts_its_runs_on_a_terminal(tmp_path):
    rc, out, term = run_on_pty(["dobc_ros.compare", THIRD, f"{THIRD}@delta=0.05", "--duration", "0.2", "--transient", "0.1",
                                "--workers", "1", "-o", str(tmp_path / "cmp")])
    assert rc == 0 and "2/2" in term and "dobc-compare" in term and "| run |" in out
