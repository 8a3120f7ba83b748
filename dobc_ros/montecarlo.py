"""``dobc-montecarlo``: robustness of one configuration under random perturbations.

Run ``i`` of ``N`` draws its perturbation from ``numpy.random.default_rng(seed_i)``
where ``seed_i = SeedSequence(S).generate_state(N)[i]`` (a 32-bit integer printed
with every result), so the set is reproducible from ``--seed S``, a larger ``N``
only adds runs, and any single run is rerun alone with ``--only-seed seed_i``.
The perturbation (:data:`DEFAULT_RANGES`, each changeable with ``--range``):

=============================  =====================================================
``x0_offset``                  every entry of ``initial_state`` + U(-0.1, 0.1)
``disturbance_gain``           the configured value x U(0.5, 1.5)
``disturbance_frequency_scale``  the configured value x U(0.5, 2)
``uncertainty_gain``           (model error: scales dF and dG) x U(0.5, 1.5)
``saturation_scale``           each end of each band x U(0.8, 1.2), independently
=============================  =====================================================

A run succeeds when it completes without diverging (state within
``divergence_bound``, every signal finite) and ``max_j max_t |e_j(t)| <
--threshold`` over ``t >= --transient``. Runs go to a local process pool
(``--workers``, default all cores) or, with ``--engine dask``, to a Dask cluster
(``--scheduler ADDRESS``, or a LocalCluster of ``--workers`` processes); every run
is a pure function of its seed, so the engine and the worker count do not change
any number.

Without a config it runs the default scenario (:func:`dobc_ros.configs.default_config`).
On a terminal a bar counts the runs of the batch as they finish (unless ``--quiet``).

Exit codes (:class:`dobc_ros.exit_codes.ExitCode`): 0 done, 1 bad input, 2 usage.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .batch import ENGINES, default_workers, fmt_num, load_case, parse_override, run_case, run_jobs
from .configs import DEFAULT_CONFIG, config_or_default
from .core.config import validate
from .core.errors import ConfigError, DobcError, error_line
from .core.simulate import MODES
from .exit_codes import ExitCode
from .progress import Bar, wanted

#: name -> (low, high) of each perturbation factor (``x0_offset``: additive)
DEFAULT_RANGES: dict[str, tuple[float, float]] = {
    "x0_offset": (-0.1, 0.1),
    "disturbance_gain": (0.5, 1.5),
    "disturbance_frequency_scale": (0.5, 2.0),
    "uncertainty_gain": (0.5, 1.5),
    "saturation_scale": (0.8, 1.2),
}


def run_seeds(seed: int, runs: int) -> list[int]:
    """The per-run seeds derived from ``seed`` (the first ``k`` do not depend on ``runs``)."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(runs, dtype=np.uint32)]


def perturb(values: Mapping[str, Any], run_seed: int, ranges: Mapping[str, tuple[float, float]]) -> dict[str, Any]:
    """The parameter overrides of one run, drawn from ``default_rng(run_seed)`` in a fixed order.

    Parameters
    ----------
    values : mapping
        The validated base configuration.
    run_seed : int
        The run's seed.
    ranges : mapping
        :data:`DEFAULT_RANGES` with any replacements.

    Returns
    -------
    dict
        ``initial_state``, ``disturbance_gain``, ``disturbance_frequency_scale``,
        ``uncertainty_gain``, ``saturation_lower``, ``saturation_upper``.
    """
    rng = np.random.default_rng(run_seed)

    def u(name: str, size: int | None = None) -> Any:
        lo, hi = ranges[name]
        return rng.uniform(lo, hi, size)

    x0 = np.asarray(values["initial_state"], dtype=float)
    lower = np.asarray(values["saturation_lower"], dtype=float)
    upper = np.asarray(values["saturation_upper"], dtype=float)
    return {
        "initial_state": (x0 + u("x0_offset", x0.size)).tolist(),
        "disturbance_gain": float(values["disturbance_gain"]) * float(u("disturbance_gain")),
        "disturbance_frequency_scale": float(values["disturbance_frequency_scale"]) * float(u("disturbance_frequency_scale")),
        "uncertainty_gain": float(values["uncertainty_gain"]) * float(u("uncertainty_gain")),
        "saturation_lower": (lower * u("saturation_scale", lower.size)).tolist(),
        "saturation_upper": (upper * u("saturation_scale", upper.size)).tolist(),
    }


@dataclass
class RunRecord:
    """One Monte-Carlo run, reduced to scalars.

    Attributes
    ----------
    index, seed : int
        Position in the set and the seed that reproduces it.
    status : str
        ``"completed"`` or ``"diverged at t=..."``.
    max_error, rms_error : float
        ``max_j max |e_j|`` and ``sqrt(mean_j RMS_j^2)`` over ``t >= transient`` (NaN if not reached).
    iae : float
        ``sum_j int |e_j| dt`` over the run.
    effort : float
        ``int ||u||^2 dt``.
    saturated_fraction : float
        Mean over inputs of the fraction of samples with ``v_i`` outside the band.
    success : bool
    perturbation : dict
        The overrides of :func:`perturb`.
    """

    index: int
    seed: int
    status: str
    max_error: float
    rms_error: float
    iae: float
    effort: float
    saturated_fraction: float
    success: bool
    perturbation: dict[str, Any]


def run_one(base: Mapping[str, Any], index: int, seed: int, ranges: Mapping[str, tuple[float, float]], mode: str,
            duration: float, transient: float, threshold: float) -> RunRecord:
    """Perturb, validate, simulate and score one run (a pure function of its arguments)."""
    over = perturb(base, seed, ranges)
    values, _ = validate(dict(base) | over)
    res = run_case(values, mode, duration, transient, keep_record=False)
    mt = res.metrics
    nan = float("nan")
    if mt is None:
        return RunRecord(index, seed, res.status, nan, nan, nan, nan, nan, False, over)
    max_err = float(np.max(mt.max_after))
    success = res.completed and bool(np.isfinite(max_err)) and max_err < threshold
    return RunRecord(index, seed, res.status, max_err, float(np.sqrt(np.mean(mt.rms_after**2))), float(np.sum(mt.iae)),
                     mt.effort, float(np.mean(mt.saturated_fraction)), success, over)


def parse_ranges(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``["uncertainty_gain=0.8,1.2"]`` -> :data:`DEFAULT_RANGES` with those replaced.

    Raises
    ------
    ConfigError
        Unknown name, not two numbers, or low > high.
    """
    ranges = dict(DEFAULT_RANGES)
    for item in items:
        name, value = parse_override(item)
        if name not in ranges:
            raise ConfigError(f"--range {item!r}: unknown name {name!r}; one of {', '.join(ranges)}")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value, value]
        if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            raise ConfigError(f"--range {item!r}: expected NAME=LOW,HIGH")
        lo, hi = float(value[0]), float(value[1])
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
            raise ConfigError(f"--range {item!r}: need finite LOW <= HIGH")
        ranges[name] = (lo, hi)
    return ranges


def _parse_range_value(item: str) -> str:
    """Let ``NAME=LOW,HIGH`` be written without brackets."""
    name, sep, rest = item.partition("=")
    return f"{name}=[{rest}]" if sep and "," in rest and not rest.strip().startswith("[") else item


def run_set(base: Mapping[str, Any], seeds: Sequence[int], ranges: Mapping[str, tuple[float, float]], mode: str,
            duration: float, transient: float, threshold: float, workers: int = 1, engine: str = "local",
            address: str | None = None, show_progress: bool = False) -> list[RunRecord]:
    """Every run of ``seeds``, in order, on the chosen engine (with one progress bar for the batch if ``show_progress``)."""
    jobs = [(dict(base), i, s, dict(ranges), mode, duration, transient, threshold) for i, s in enumerate(seeds)]
    ok = 0

    with Bar(len(jobs), "dobc-montecarlo", "run", show_progress) as bar:
        def done(r: RunRecord) -> None:
            nonlocal ok
            ok += r.success
            bar.advance(1, f"{ok} succeeded")

        return run_jobs(run_one, jobs, workers, engine, address, done)


# --------------------------------------------------------------------------- reports

def _percentiles(x: np.ndarray) -> list[str]:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return ["n/a"] * 6
    return [fmt_num(float(v)) for v in (x.min(), *np.percentile(x, [5, 50, 95]), x.max(), x.mean())]


def summary_markdown(records: Sequence[RunRecord], config: str, seed: int, ranges: Mapping[str, tuple[float, float]],
                     duration: float, transient: float, threshold: float, mode: str, worst: int = 5) -> str:
    """Success rate, distributions and the worst cases (with their seeds) as Markdown."""
    n = len(records)
    ok = sum(r.success for r in records)
    div = sum(not r.status.startswith("completed") for r in records)
    lines = [f"Monte-Carlo of `{config}`: {n} runs, --seed {seed}, {duration:g} s {mode}, transient {transient:g} s.", "",
             f"**Success: {ok}/{n} = {100.0 * ok / max(n, 1):.1f} %** (completed, max |e| after the transient < {threshold:g}); "
             f"{div} diverged.", "", "Perturbation ranges (x0_offset additive, the others factors on the configured value):", ""]
    lines += [f"- {name}: [{lo:g}, {hi:g}]" for name, (lo, hi) in ranges.items()]
    lines += ["", "| metric | min | p5 | median | p95 | max | mean |", "|---|---|---|---|---|---|---|"]
    for label, attr in ((r"max \|e\| after transient", "max_error"), ("RMS e after transient", "rms_error"), ("IAE (sum)", "iae"),
                        ("∫‖u‖² dt", "effort"), ("saturated fraction", "saturated_fraction")):
        lines.append(f"| {label} | " + " | ".join(_percentiles(np.array([getattr(r, attr) for r in records], dtype=float))) + " |")
    ranked = sorted(records, key=lambda r: (r.success, -(r.max_error if np.isfinite(r.max_error) else np.inf)))
    lines += ["", f"Worst {min(worst, n)} runs (rerun one alone with `--only-seed SEED`):", "",
              r"| run | seed | status | max \|e\| | disturbance_gain | freq scale | uncertainty_gain | band (lower / upper) |",
              "|---|---|---|---|---|---|---|---|"]
    for r in ranked[:worst]:
        p = r.perturbation
        band = " ".join(f"{v:.3g}" for v in p["saturation_lower"]) + " / " + " ".join(f"{v:.3g}" for v in p["saturation_upper"])
        lines.append(f"| {r.index} | {r.seed} | {r.status} | {fmt_num(r.max_error)} | {p['disturbance_gain']:.3g} | "
                     f"{p['disturbance_frequency_scale']:.3g} | {p['uncertainty_gain']:.3g} | {band} |")
    return "\n".join(lines) + "\n"


def write_runs_csv(path: Path, records: Sequence[RunRecord]) -> None:
    """Every run: index, seed, outcome, metrics and its perturbation."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        keys = [k for k in asdict(records[0]) if k != "perturbation"]
        pkeys = list(records[0].perturbation)
        w.writerow(keys + pkeys)
        for r in records:
            d = asdict(r)
            w.writerow([repr(d[k]) if isinstance(d[k], float) else d[k] for k in keys]
                       + [" ".join(repr(float(v)) for v in r.perturbation[k]) if isinstance(r.perturbation[k], list)
                          else repr(r.perturbation[k]) for k in pkeys])


def write_histogram(path: Path, records: Sequence[RunRecord], threshold: float, title: str) -> None:
    """Histogram of ``max |e|`` after the transient (log bins), with the threshold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.array([r.max_error for r in records], dtype=float)
    x = x[np.isfinite(x) & (x > 0)]
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    if x.size:
        bins = np.logspace(np.log10(x.min()) - 0.05, np.log10(x.max()) + 0.05, 30)
        ax.hist(x, bins=bins.tolist(), color="C0", alpha=0.8)
        ax.set_xscale("log")
    missing = len(records) - int(x.size)
    if missing:  # diverged (or never past the transient): no max |e| to show, said on the figure
        ax.text(0.5, 0.9, f"{missing} of {len(records)} runs have no max |e| after the transient (diverged)",
                transform=ax.transAxes, ha="center", va="top", fontsize=9, color="C3")
    ax.axvline(threshold, color="r", ls="--", label=f"threshold {threshold:g}")
    ax.set(xlabel="max |e| after the transient", ylabel="runs", title=title)
    ax.legend()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- CLI

def parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog="dobc-montecarlo", description="Monte-Carlo robustness of one configuration (reproducible from --seed).")
    p.add_argument("config", nargs="?", help=f"ROS 2 parameters file (default: the installed {DEFAULT_CONFIG})")
    p.add_argument("--runs", type=int, default=20, help="number of runs (default 20)")
    p.add_argument("--seed", type=int, default=0, help="master seed S (default 0)")
    p.add_argument("--only-seed", type=int, metavar="SEED", help="run only the run with this per-run seed (as printed), and with -o write its record and figures")
    p.add_argument("--workers", type=int, default=default_workers(), help="worker processes (default: all local cores)")
    p.add_argument("--engine", choices=ENGINES, default="local", help="local process pool (default) or dask.distributed")
    p.add_argument("--scheduler", metavar="ADDRESS", help="--engine dask: address of an existing scheduler (default: start a LocalCluster)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    p.add_argument("--mode", choices=MODES, default="sampled", help="simulation mode (default sampled)")
    p.add_argument("--transient", type=float, default=5.0, help="start of the after-transient window [s] (default 5)")
    p.add_argument("--threshold", type=float, default=0.05, help="success: max |e| after the transient below this (default 0.05)")
    p.add_argument("--range", action="append", default=[], metavar="NAME=LOW,HIGH", help=f"change a perturbation range; names: {', '.join(DEFAULT_RANGES)}")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter of the base configuration")
    p.add_argument("--worst", type=int, default=5, help="how many worst cases to list (default 5)")
    p.add_argument("--output", "-o", metavar="DIR", help="write summary.md, runs.csv and max_error_hist.png here")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing on success (and no progress bar)")
    return p


def command(config: str | None, runs: int = 20, seed: int = 0, only_seed: int | None = None, workers: int = 1, engine: str = "local",
            scheduler: str | None = None, duration: float = 10.0, mode: str = "sampled", transient: float = 5.0,
            threshold: float = 0.05, ranges: Sequence[str] = (), common: Sequence[str] = (), worst: int = 5,
            output: str | None = None, quiet: bool = False) -> int:
    """Run the Monte-Carlo set; print errors as one line; return the exit code."""
    try:
        if runs < 1:
            raise DobcError(f"--runs must be >= 1, got {runs}")
        if not duration > 0:
            raise DobcError(f"--duration must be > 0, got {duration}")
        if not 0 <= transient < duration:
            raise DobcError(f"--transient must be in [0, duration), got {transient}")
        if not threshold > 0:
            raise DobcError(f"--threshold must be > 0, got {threshold}")
        if not 0 <= seed < 2**63 or (only_seed is not None and not 0 <= only_seed < 2**63):
            raise DobcError("seeds must be non-negative integers")
        rng_ranges = parse_ranges([_parse_range_value(r) for r in ranges])
        config = config_or_default(config, "dobc-montecarlo", quiet)
        base = load_case(config, dict(parse_override(s) for s in common)).values
        seeds = [only_seed] if only_seed is not None else run_seeds(seed, runs)
        records = run_set(base, seeds, rng_ranges, mode, duration, transient, threshold, workers, engine, scheduler,
                          wanted(quiet))
        md = summary_markdown(records, config, seed, rng_ranges, duration, transient, threshold, mode, worst)
        if output:
            out = Path(output)
            out.mkdir(parents=True, exist_ok=True)
            if only_seed is not None:
                _write_single(out, base, records[0], mode, duration, transient)
            else:
                (out / "summary.md").write_text(md)
                write_runs_csv(out / "runs.csv", records)
                write_histogram(out / "max_error_hist.png", records, threshold, f"{Path(config).stem}: {len(records)} runs, seed {seed}")
    except (DobcError, OSError) as exc:
        print(error_line("dobc-montecarlo", exc), file=sys.stderr)
        return ExitCode.ERROR
    if not quiet:
        if only_seed is not None:
            r = records[0]
            print(f"seed {r.seed}: {r.status}, max |e| after {transient:g} s = {fmt_num(r.max_error)}, "
                  f"{'success' if r.success else 'FAILURE'}; perturbation {r.perturbation}")
        else:
            print(md, end="")
    return ExitCode.OK


def _write_single(out: Path, base: Mapping[str, Any], record: RunRecord, mode: str, duration: float, transient: float) -> None:
    """The record and Figures 1-6 of one rerun run."""
    from .core.records import write_csv
    from .plots import write_figures

    values, _ = validate(dict(base) | record.perturbation)
    res = run_case(values, mode, duration, transient)
    write_csv(out / f"seed_{record.seed}.csv", res.columns, res.data)
    if len(res.data) > 1:
        write_figures(res.columns, res.data, res.lower, res.upper, out / f"seed_{record.seed}", title=f"seed {record.seed}")


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    a = parser().parse_args(argv)
    return command(a.config, a.runs, a.seed, a.only_seed, a.workers, a.engine, a.scheduler, a.duration, a.mode, a.transient,
                   a.threshold, a.range, a.set, a.worst, a.output, a.quiet)


if __name__ == "__main__":
    sys.exit(main())
