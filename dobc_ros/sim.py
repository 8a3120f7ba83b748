"""``dobc-sim``: the monolithic closed-loop simulator (no ROS).

Layers: :func:`main` parses arguments, :func:`command` runs and turns the
package's errors into a one-line message and an exit code, and the core
(:func:`dobc_ros.core.simulate.simulate`) raises.

Exit codes: 0 completed, 1 bad input (config, arguments' values, files),
2 usage error (argparse), 3 diverged (the CSV holds every sample up to the last
finite one).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .core.config import load_params_file, validate
from .core.errors import DobcError, error_line
from .core.records import write_csv
from .core.simulate import ENGINES, MODES, simulate

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_DIVERGED = 0, 1, 2, 3


def parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog="dobc-sim", description="Simulate the Chen-Chen-Wu (2014) DOBC adaptive fuzzy closed loop without ROS.")
    p.add_argument("--config", required=True, help="ROS 2 parameters YAML file (the one the nodes load with --params-file)")
    p.add_argument("--mode", choices=MODES, default="sampled", help="continuous: laws inside the ODE (the paper); sampled: the node suite's discrete loop (default)")
    p.add_argument("--duration", type=float, default=25.0, help="simulated time [s] (default 25)")
    p.add_argument("--step", type=float, help="RK4 step H [s]; overrides integration_step")
    p.add_argument("--rate", type=float, help="control/record rate [Hz]; overrides control_rate")
    p.add_argument("--output", "-o", default="run.csv", help="CSV output path (default run.csv)")
    p.add_argument("--plots", metavar="DIR", help="write Figures 1-6 and metrics.md into DIR")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing on success")
    p.add_argument("--engine", choices=ENGINES, default="python",
                   help="numba: the sampled loop compiled (needs numba; falls back to python where it does not cover "
                        "the configuration, and says so)")
    return p


def command(config: str, mode: str, duration: float, output: str, step: float | None = None,
            rate: float | None = None, plots: str | None = None, quiet: bool = False, engine: str = "python") -> int:
    """Run one simulation; print errors as one line; return the exit code."""
    try:
        if not duration > 0:
            raise DobcError(f"--duration must be > 0, got {duration}")
        params = load_params_file(config)
        if step is not None:
            params["integration_step"] = step
        if rate is not None:
            params["control_rate"] = rate
        values, warnings = validate(params)
        for w in warnings:
            print(f"warning: {w}", file=sys.stderr)
        result = simulate(values, mode, duration, engine)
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
        return EXIT_ERROR
    if result.divergence is not None:
        print(f"{result.divergence} (CSV keeps {len(result.data)} samples up to t={result.data[-1, 0]:.6g})", file=sys.stderr)
        return EXIT_DIVERGED
    if not quiet:
        print(f"completed {duration:g} s in {mode} mode: {len(result.data)} samples -> {output}")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    a = parser().parse_args(argv)
    return command(a.config, a.mode, a.duration, a.output, a.step, a.rate, a.plots, a.quiet, a.engine)


if __name__ == "__main__":
    sys.exit(main())
