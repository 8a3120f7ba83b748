"""``dobc-compare``: several configurations on the same scenario, overlaid.

Each positional argument is a ROS 2 parameters file, optionally followed by
``@KEY=VALUE`` overrides (``config/near_singular.yaml@delta=0.05@label=paper delta``;
the pseudo-key ``label`` names the row). ``--ablations`` expands every plain file
(one without ``@``) into the standard set (:data:`ABLATIONS`): the full Section 5
scheme, no observer, no fuzzy system, Section 4 and the computed-torque
baseline (``--beyond`` adds the beyond-the-paper options of :data:`BEYOND`); specs with ``@`` parts run once, as written. All runs share the
duration, mode and after-transient window; ``--set`` applies overrides to all.

Writes into ``-o DIR``: ``errors.png`` (``|e_j|`` on a log scale, every run),
``inputs.png`` (applied ``u_i`` with the band), ``metrics.md`` and ``metrics.csv``
(IAE, ISE, ITAE, RMS and max ``|e|`` after the transient, ``int ||u||^2 dt``,
saturation time), and with ``--save-runs`` each run's CSV record.

Layers as in :mod:`dobc_ros.sim`: :func:`main` parses, :func:`command` runs and
turns errors into a one-line message and an exit code. Exit codes
(:class:`dobc_ros.exit_codes.ExitCode`): 0 done (diverged runs are results:
their row says so), 1 bad input, 2 usage. On a terminal a bar counts the runs
as they finish (unless ``--quiet``).
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .batch import Case, CaseResult, default_workers, fmt_num, fmt_overrides, fmt_vec, load_case, parse_override, run_case, run_jobs
from .core.errors import ConfigError, DobcError, error_line
from .core.records import columns_of, write_csv
from .core.simulate import MODES
from .exit_codes import ExitCode
from .progress import Bar, wanted

#: ``--ablations``: (suffix, overrides) applied to each configuration
ABLATIONS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("full", {}),
    ("no observer", {"use_observer": False}),
    ("no fuzzy", {"use_fuzzy": False}),
    ("section4", {"scheme": "section4"}),
    ("computed torque", {"scheme": "computed_torque"}),
)

#: ``--beyond``: the beyond-the-paper options (docs/BEYOND_THE_PAPER.md), each alone, applied to each configuration
BEYOND: tuple[tuple[str, dict[str, Any]], ...] = (
    ("applied-input observer", {"observer_drive": "applied_input"}),
    ("no double counting", {"observer_fuzzy_drive": True}),
    ("weight projection", {"weight_bound": 1.0}),
)


def parse_spec(spec: str) -> tuple[str, dict[str, Any], str | None]:
    """``"path@k=v@k2=v2"`` -> ``(path, {k: v, k2: v2}, label)``; the key ``label`` is taken out."""
    path, *parts = spec.split("@")
    over: dict[str, Any] = {}
    label = None
    for part in parts:
        key, value = parse_override(part)
        if key == "label":
            label = str(value)
        else:
            over[key] = value
    if not path:
        raise ConfigError(f"{spec!r}: no parameter file before '@'")
    return path, over, label


def build_cases(specs: Sequence[str], common: Sequence[str] = (), ablations: bool = False, beyond: bool = False) -> list[Case]:
    """The cases to run, in order.

    With ``ablations``, each plain file (no ``@`` part) becomes the five runs of
    :data:`ABLATIONS`; with ``beyond``, it becomes the full scheme (unless ``ablations`` gives it already) and
    the runs of :data:`BEYOND`. A spec with overrides or a label runs once, as given.

    Raises
    ------
    ConfigError
        A bad spec, file or parameter; cases whose ``m`` differ (they cannot be overlaid).
    """
    shared = dict(parse_override(s) for s in common)
    cases: list[Case] = []
    for spec in specs:
        path, over, label = parse_spec(spec)
        base = label or Path(path).stem + (f" [{fmt_overrides(over)}]" if over else "")
        plain = not over and label is None
        variants = ABLATIONS if ablations and plain else (("", {}),)
        if beyond and plain:
            variants = (ABLATIONS if ablations else ABLATIONS[:1]) + BEYOND
        for suffix, extra in variants:
            name = f"{base}: {suffix}" if suffix else base
            cases.append(load_case(path, shared | over | extra, name))
    ms = {int(c.values["m"]) for c in cases}
    if len(ms) > 1:
        raise ConfigError(f"the configurations have different numbers of outputs m ({sorted(ms)}); they cannot be compared")
    if len({c.label for c in cases}) < len(cases):
        raise ConfigError("two runs have the same label; give one a different @label=...")
    return cases


def _job(case: Case, mode: str, duration: float, transient: float) -> CaseResult:
    return run_case(case.values, mode, duration, transient, case.label)


# --------------------------------------------------------------------------- outputs

TABLE_HEAD = ["run", "status", "IAE", "ISE", "ITAE", "RMS e (t>=T0)", r"max \|e\| (t>=T0)", "∫‖u‖² dt", "saturated [s]"]


def _cell(text: str) -> str:
    """Escape ``|`` for a Markdown table cell."""
    return text.replace("|", "\\|")


def table_rows(results: Sequence[CaseResult]) -> list[list[str]]:
    """Markdown cells of each run (per-output values joined by `` / ``)."""
    rows = []
    for r in results:
        mt = r.metrics
        if mt is None:
            rows.append([_cell(r.label), r.status] + ["n/a"] * 7)
            continue
        rows.append([_cell(r.label), r.status, fmt_vec(mt.iae), fmt_vec(mt.ise), fmt_vec(mt.itae), fmt_vec(mt.rms_after),
                     fmt_vec(mt.max_after), fmt_num(mt.effort), fmt_vec(r.saturation_time)])
    return rows


def metrics_markdown(results: Sequence[CaseResult], duration: float, transient: float, mode: str) -> str:
    """The comparison table as Markdown."""
    head = [h.replace("T0", f"{transient:g}s") for h in TABLE_HEAD]
    lines = [f"Duration {duration:g} s, {mode} mode; per-output (per-input) values separated by ' / '; "
             f"RMS and max |e| over t >= {transient:g} s; saturated = time the demand v_i was outside the band.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in table_rows(results)]
    return "\n".join(lines) + "\n"


def write_metrics_csv(path: Path, results: Sequence[CaseResult], cases: Sequence[Case]) -> None:
    """One row per run, one column per metric and output."""
    m = int(cases[0].values["m"])
    per = ["iae", "ise", "itae", "rms_after", "max_after"]
    header = ["run", "config", "overrides", "status", "t_end"] + [f"{p}_{j + 1}" for p in per for j in range(m)]
    header += ["effort"] + [f"saturated_s_{i + 1}" for i in range(m)] + [f"saturated_fraction_{i + 1}" for i in range(m)]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r, c in zip(results, cases):
            mt = r.metrics
            row: list[Any] = [r.label, c.config, fmt_overrides(c.overrides), r.status, repr(r.t_end)]
            if mt is None:
                row += ["nan"] * (len(header) - len(row))
            else:
                for p in per:
                    row += [repr(float(v)) for v in getattr(mt, p)]
                row += [repr(mt.effort)] + [repr(float(v)) for v in r.saturation_time]
                row += [repr(float(v)) for v in mt.saturated_fraction]
            w.writerow(row)


def write_plots(results: Sequence[CaseResult], outdir: Path, title: str) -> list[Path]:
    """``errors.png`` (``|e_j|``, log scale) and ``inputs.png`` (applied ``u_i`` and the band)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = columns_of(results[0].columns, results[0].data, "e").shape[1]
    paths = []
    for kind in ("errors", "inputs"):
        fig, axes = plt.subplots(m, 1, figsize=(8.0, 2.6 * m + 1.0), sharex=True, layout="constrained", squeeze=False)
        for j in range(m):
            ax = axes[j, 0]
            for k, r in enumerate(results):
                t = r.data[:, 0]
                style = dict(lw=1.0, color=f"C{k % 10}", ls="-" if k < 10 else "--")
                if kind == "errors":
                    e = np.abs(columns_of(r.columns, r.data, "e")[:, j])
                    ax.semilogy(t, np.maximum(e, 1e-12), label=r.label + ("" if r.completed else f" ({r.status})"), **style)
                else:
                    ax.plot(t, columns_of(r.columns, r.data, "u")[:, j], label=r.label, **style)
            if kind == "errors":
                ax.set(ylabel=f"|e{j + 1}|")
                lo = min(float(np.min(np.abs(columns_of(r.columns, r.data, "e")[:, j]))) for r in results)
                ax.set_ylim(bottom=max(lo, 1e-7))
            else:
                for level in {float(results[0].lower[j]), float(results[0].upper[j])}:
                    if np.isfinite(level):
                        ax.axhline(level, color="k", ls=":", lw=0.8)
                ax.set(ylabel=f"u{j + 1} (applied)")
            ax.grid(alpha=0.3, which="both")
        axes[-1, 0].set_xlabel("Time [s]")
        axes[0, 0].set_title(f"{'Tracking errors |y_d - y|' if kind == 'errors' else 'Applied inputs (dotted: band of the first run)'}: {title}")
        axes[0, 0].legend(fontsize=7, loc="upper right", ncol=1 + len(results) // 6)
        path = outdir / f"{kind}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- CLI

def parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog="dobc-compare", description="Run several configurations on the same scenario; write overlay plots and a metrics table.")
    p.add_argument("configs", nargs="+", metavar="CONFIG[@KEY=VALUE...]", help="parameter files, each with optional @KEY=VALUE overrides (@label=NAME names the row)")
    p.add_argument("--output", "-o", required=True, metavar="DIR", help="output directory")
    p.add_argument("--duration", type=float, default=25.0, help="simulated time [s] (default 25)")
    p.add_argument("--mode", choices=MODES, default="sampled", help="simulation mode (default sampled)")
    p.add_argument("--transient", type=float, default=5.0, help="start of the after-transient window [s] (default 5)")
    p.add_argument("--ablations", action="store_true", help="run each plain config (no @) as: full, no observer, no fuzzy, section4, computed torque")
    p.add_argument("--beyond", action="store_true", help="also run each plain config with each beyond-the-paper option: "
                   "applied-input observer, no double counting, weight projection (docs/BEYOND_THE_PAPER.md)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a parameter in every run (repeatable)")
    p.add_argument("--workers", type=int, default=default_workers(), help="local worker processes (default: all cores)")
    p.add_argument("--save-runs", action="store_true", help="also write each run's CSV record")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing on success (and no progress bar)")
    return p


def command(configs: Sequence[str], output: str, duration: float = 25.0, mode: str = "sampled", transient: float = 5.0,
            ablations: bool = False, common: Sequence[str] = (), workers: int = 1, save_runs: bool = False,
            quiet: bool = False, beyond: bool = False) -> int:
    """Run the comparison; print errors as one line; return the exit code."""
    try:
        if not duration > 0:
            raise DobcError(f"--duration must be > 0, got {duration}")
        if not 0 <= transient < duration:
            raise DobcError(f"--transient must be in [0, duration), got {transient}")
        cases = build_cases(configs, common, ablations, beyond)
        with Bar(len(cases), "dobc-compare", "run", wanted(quiet)) as bar:
            results = run_jobs(_job, [(c, mode, duration, transient) for c in cases], workers,
                               done=lambda r: bar.advance(1, f"{r.label}: {r.status}"))
        out = Path(output)
        out.mkdir(parents=True, exist_ok=True)
        md = metrics_markdown(results, duration, transient, mode)
        (out / "metrics.md").write_text(md)
        write_metrics_csv(out / "metrics.csv", results, cases)
        title = ", ".join(sorted({Path(c.config).stem for c in cases}))
        if all(len(r.data) > 1 for r in results):
            write_plots(results, out, title)
        if save_runs:
            for k, r in enumerate(results):
                write_csv(out / f"run_{k + 1:02d}.csv", r.columns, r.data)
    except (DobcError, OSError) as exc:
        print(error_line("dobc-compare", exc), file=sys.stderr)
        return ExitCode.ERROR
    if not quiet:
        print(md, end="")
        print(f"-> {out}/metrics.md, metrics.csv, errors.png, inputs.png")
    return ExitCode.OK


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    a = parser().parse_intermixed_args(argv)  # configs may come after options
    return command(a.configs, a.output, a.duration, a.mode, a.transient, a.ablations, a.set, a.workers, a.save_runs, a.quiet,
                   a.beyond)


if __name__ == "__main__":
    sys.exit(main())
