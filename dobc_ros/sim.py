"""``dobc-sim``: the monolithic closed-loop simulator (no ROS).

Layers: :func:`main` parses arguments, :func:`command` runs and turns the
package's errors into a one-line message and an exit code, and the core
(:func:`dobc_ros.core.simulate.simulate`) raises.

Without ``--config`` it runs the default scenario (:func:`dobc_ros.configs.default_config`,
``paper_sec5_working.yaml`` as installed) and says so; on a terminal it draws a
progress bar (:mod:`dobc_ros.progress`) unless ``--quiet``.

Exit codes (:class:`dobc_ros.exit_codes.ExitCode`): 0 completed, 1 bad input
(config, arguments' values, files), 2 usage error (argparse), 3 diverged (the
CSV holds every sample up to the last finite one).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .configs import DEFAULT_CONFIG, config_or_default
from .core.config import load_params_file, validate
from .core.errors import DobcError, error_line
from .core.records import write_csv
from .core.simulate import ENGINES, MODES, SimResult, simulate
from .exit_codes import ExitCode
from .progress import Bar, wanted


def parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog="dobc-sim", description="Simulate the Chen-Chen-Wu (2014) DOBC adaptive fuzzy closed loop without ROS.")
    p.add_argument("--config", help="ROS 2 parameters YAML file (the one the nodes load with --params-file); "
                                    f"default: the installed {DEFAULT_CONFIG}")
    p.add_argument("--mode", choices=MODES, default="sampled", help="continuous: laws inside the ODE (the paper); sampled: the node suite's discrete loop (default)")
    p.add_argument("--duration", type=float, default=25.0, help="simulated time [s] (default 25)")
    p.add_argument("--step", type=float, help="RK4 step H [s]; overrides integration_step")
    p.add_argument("--rate", type=float, help="control/record rate [Hz]; overrides control_rate")
    p.add_argument("--output", "-o", default="run.csv", help="CSV output path (default run.csv)")
    p.add_argument("--plots", metavar="DIR", help="write Figures 1-6 and metrics.md into DIR")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing on success (and no progress bar)")
    p.add_argument("--engine", choices=ENGINES, default="python",
                   help="numba: the sampled loop compiled (needs numba; falls back to python where it does not cover "
                        "the configuration, and says so)")
    return p


def _simulate_with_bar(values: Mapping[str, Any], mode: str, duration: float, engine: str, show: bool) -> SimResult:
    """:func:`simulate`, with a bar of the simulated time when ``show`` (the core calls back every few samples)."""
    rate = float(values["control_rate"])
    steps = int(round(duration * rate))
    with Bar(steps, f"dobc-sim {mode}", "step", show) as bar:
        if not bar.active:
            return simulate(values, mode, duration, engine)

        def progress(t: float) -> None:
            bar.update_to(round(t * rate), f"t={t:.2f}/{duration:g} s")

        result = simulate(values, mode, duration, engine, progress=progress)
        bar.update_to(len(result.data) - 1, f"t={result.data[-1, 0] if len(result.data) else 0:.2f}/{duration:g} s")
        return result


def command(config: str | None, mode: str, duration: float, output: str, step: float | None = None,
            rate: float | None = None, plots: str | None = None, quiet: bool = False, engine: str = "python") -> int:
    """Run one simulation (``config`` None: the default scenario); print errors as one line; return the exit code."""
    try:
        if not duration > 0:
            raise DobcError(f"--duration must be > 0, got {duration}")
        config = config_or_default(config, "dobc-sim", quiet)
        params = load_params_file(config)
        if step is not None:
            params["integration_step"] = step
        if rate is not None:
            params["control_rate"] = rate
        values, warnings = validate(params)
        for w in warnings:
            print(f"warning: {w}", file=sys.stderr)
        result = _simulate_with_bar(values, mode, duration, engine, wanted(quiet))
        if result.engine.startswith("python ("):
            print(f"note: engine {result.engine}", file=sys.stderr)
        write_csv(output, result.columns, result.data)
        if plots:
            import numpy as np

            from .plots import metrics_markdown, run_metrics, write_figures

            lower, upper = np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"])
            write_figures(result.columns, result.data, lower, upper, plots, title=f"{Path(config).stem}, {mode}")
            if len(result.data) > 1:
                md = metrics_markdown(run_metrics(result.columns, result.data, lower, upper))
                (Path(plots) / "metrics.md").write_text(md)
    except (DobcError, OSError) as exc:
        print(error_line("dobc-sim", exc), file=sys.stderr)
        return ExitCode.ERROR
    if result.divergence is not None:
        print(f"{result.divergence} (CSV keeps {len(result.data)} samples up to t={result.data[-1, 0]:.6g})", file=sys.stderr)
        return ExitCode.DIVERGED
    if not quiet:
        print(f"completed {duration:g} s in {mode} mode: {len(result.data)} samples -> {output}")
    return ExitCode.OK


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    a = parser().parse_args(argv)
    return command(a.config, a.mode, a.duration, a.output, a.step, a.rate, a.plots, a.quiet, a.engine)


if __name__ == "__main__":
    sys.exit(main())
