"""``dobc-bound``: the best tracking any controller could achieve under the input band.

Layers: :func:`main` parses arguments, :func:`command` runs and turns the
package's errors into a one-line message and an exit code
(:class:`dobc_ros.exit_codes.ExitCode`), and the core
(:func:`dobc_ros.analysis.tracking_bound.compute_bound`) raises.

Needs the ``analysis`` extra (casadi); without it the command prints one line
and exits with 1. The rest of the package never imports casadi.

Pinned interface (issue 16)::

    dobc-bound --config FILE [--objective {l2,minimax}] [--duration T] [--transient T0]
               [--band-scale S1 [S2 ...]] [--json OUT] [--plot PNG]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .core.config import load_params_file, validate
from .core.errors import DobcError, error_line
from .exit_codes import ExitCode


def parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog="dobc-bound", description=(
        "Input-constrained optimal tracking with the plant, its uncertainty, the disturbance and the reference "
        "known exactly (an omniscient controller): the least tracking error any controller could achieve in the "
        "band (CasADi + IPOPT, direct multiple shooting)."))
    p.add_argument("--config", required=True, help="ROS 2 parameters YAML file (plant, band, reference, x(0))")
    p.add_argument("--objective", choices=("l2", "minimax"), default="minimax",
                   help="l2: minimise int ||e||^2 dt over [T0, T]; minimax: minimise max |e| over [T0, T] (default)")
    p.add_argument("--duration", type=float, default=25.0, help="T [s] (default 25)")
    p.add_argument("--transient", type=float, default=5.0, help="T0 [s]: the cost and the metrics use t >= T0 (default 5)")
    p.add_argument("--band-scale", type=float, nargs="+", default=[1.0], metavar="S",
                   help="multiply the band ends: one value for every input, or one per input (default 1)")
    p.add_argument("--json", metavar="OUT", help="write the report as JSON")
    p.add_argument("--plot", metavar="PNG", help="write y, y_d and u with the band")
    p.add_argument("--interval", type=float, default=0.05, help="input hold interval h [s] of the solver (default 0.05)")
    p.add_argument("--substeps", type=int, default=4, help="RK4 substeps per interval in the solver (default 4)")
    p.add_argument("--starts", type=int, default=3, help="initial guesses (default 3)")
    p.add_argument("--no-halving", action="store_true", help="skip the h/2 discretisation check")
    p.add_argument("--window", type=float, default=2.0, help="windowed-bound length L [s]; 0 disables (default 2)")
    p.add_argument("--window-step", type=float, default=1.0, help="spacing of the windows [s] (default 1)")
    p.add_argument("--window-box", type=float, default=1.0, help="x(a) free in x_d(a) +- this box (default 1)")
    p.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    return p


def table(report: Any) -> str:
    """Markdown table per output/input: optimal RMS and max |e| (re-simulated, solver's), time at saturation."""
    T0 = report.transient
    solver_max = report.best.max_abs_error(T0)
    rows = [f"| output / input | RMS e (t>={T0:g}s) | max \\|e\\| (t>={T0:g}s) | solver's max \\|e\\| | time at saturation [s] |",
            "|---|---|---|---|---|"]
    for j in range(report.lower.size):
        rows.append(f"| e{j + 1} / u{j + 1} | {report.resim.rms_error[j]:.4g} | {report.resim.max_abs_error[j]:.4g} | "
                    f"{solver_max[j]:.4g} | {report.saturated[j] * report.duration:.3g} ({100 * report.saturated[j]:.1f} %) |")
    return "\n".join(rows)


def summary(report: Any, config: str) -> str:
    """Human-readable report: the table, the checks, the windowed bound."""
    lines = [f"dobc-bound {config}: objective {report.objective}, band lower {report.lower.tolist()} "
             f"upper {report.upper.tolist()}, T = {report.duration:g} s, T0 = {report.transient:g} s, "
             f"h = {report.settings.interval:g} s",
             table(report),
             f"solver: {report.best.status} (best of {len(report.starts)} starts: {report.best.guess!r}; "
             f"{report.starts_agreeing()} of {len(report.starts)} agree within {100 * 0.02:g} %), "
             f"objective {report.best.objective:.6g}",
             f"re-simulation: RK4 at {report.resim.step:g} s restarted at every node, largest node defect "
             f"{report.resim.defect:.2g}; open-loop replay leaves the solver's path (> 1e-3) at "
             f"t = {report.resim.open_loop_departure:g} s"]
    if report.halved:
        h = report.halved
        lines.append(f"h/2 = {h['interval']:g} s: {h['status']}, objective {h['solver_objective']:.6g} "
                     f"(change {h['objective_change']:+.3g}), re-simulated max |e| "
                     f"{[round(v, 5) for v in h['max_abs_error']]}")
    wb = report.window_bound()
    if report.windows:
        lines.append(f"windowed bounds ({len(report.windows)} windows of {report.settings.window:g} s, x(a) in "
                     f"x_d(a) +- {report.settings.window_box:g}): largest {wb if wb is None else round(wb, 6)}")
    lines.append(f"symbolic plant vs plant.dynamics: max difference {report.symbolic_check:.2g}; "
                 f"{report.seconds:.1f} s in all")
    return "\n".join(lines)


def plot(report: Any, path: str, title: str) -> None:
    """Figure: per output y and y_d (re-simulated), per input u with the band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r, m = report.resim, report.lower.size
    fig, axes = plt.subplots(2, m, figsize=(5.5 * m, 6.5), sharex=True, squeeze=False)
    for j in range(m):
        ax = axes[0, j]
        ax.plot(r.t, r.yd[:, j], "k--", lw=1.0, label=f"y{j + 1}d")
        ax.plot(r.t, r.y[:, j], lw=1.2, label=f"y{j + 1} (optimal input, RK4 re-simulation)")
        ax.axvline(report.transient, color="0.6", lw=0.8, ls=":")
        ax.set_title(f"output {j + 1}: max |e| after {report.transient:g} s = {r.max_abs_error[j]:.3g}")
        ax.legend(fontsize=8)
        ax = axes[1, j]
        ax.step(r.t, r.u[:, j], where="post", lw=1.0, label=f"u{j + 1}")
        for lim in (report.lower[j], report.upper[j]):
            ax.axhline(lim, color="r", lw=0.8, ls="--")
        ax.set_title(f"input {j + 1}: band [{report.lower[j]:g}, {report.upper[j]:g}], "
                     f"at a limit {100 * report.saturated[j]:.0f} % of the time")
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def command(config: str, objective: str = "minimax", duration: float = 25.0, transient: float = 5.0,
            band_scale: Sequence[float] = (1.0,), json_out: str | None = None, plot_out: str | None = None,
            interval: float = 0.05, substeps: int = 4, starts: int = 3, halving: bool = True, window: float = 2.0,
            window_step: float = 1.0, window_box: float = 1.0, quiet: bool = False) -> int:
    """Compute the bound; print errors as one line; return the exit code."""
    try:
        from .analysis.symbolic import MissingExtraError, require_casadi
        require_casadi()
    except MissingExtraError as exc:
        print(f"dobc-bound: error: {exc}", file=sys.stderr)
        return int(ExitCode.ERROR)
    from .analysis.tracking_bound import BoundSettings, compute_bound
    try:
        params = load_params_file(config)
        values, warnings = validate(params)
        for w in warnings:
            print(f"warning: {w}", file=sys.stderr)
        settings = BoundSettings(interval=interval, substeps=substeps, starts=starts, halving=halving, window=window,
                                 window_step=window_step, window_box=window_box)
        report = compute_bound(values, objective, duration, transient, band_scale, settings,
                               progress=None if quiet else (lambda line: print(line, file=sys.stderr)))
        data = report.as_json()
        data["config"] = config
        if json_out:
            Path(json_out).parent.mkdir(parents=True, exist_ok=True)
            Path(json_out).write_text(json.dumps(data, indent=1) + "\n")
        if plot_out:
            plot(report, plot_out, f"{Path(config).stem}: omniscient {objective} optimum, band x{band_scale}")
    except (DobcError, OSError) as exc:
        print(error_line("dobc-bound", exc), file=sys.stderr)
        return int(ExitCode.ERROR)
    if not quiet:
        print(summary(report, config))
    return int(ExitCode.OK)


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    a = parser().parse_args(argv)
    return command(a.config, a.objective, a.duration, a.transient, a.band_scale, a.json, a.plot, a.interval,
                   a.substeps, a.starts, not a.no_halving, a.window, a.window_step, a.window_box, a.quiet)


if __name__ == "__main__":
    sys.exit(main())
