"""The paper's Figures 1-6 and a metrics table, from a run record.

Used by ``dobc-sim --plots`` and ``msg-tools bag plot`` alike, so the two give
the same figures for the same data. Matplotlib runs on the Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .core.metrics import Metrics, compute_metrics
from .core.records import columns_of

Array = NDArray[np.float64]


def figure_names(m: int) -> list[str]:
    """File names in paper order: y_j per output, errors, u_i per input, ||W||."""
    names = [f"y{j + 1}" for j in range(m)] + ["errors"] + [f"u{i + 1}" for i in range(m)] + ["w_norm"]
    return [f"fig{k + 1}_{name}.png" for k, name in enumerate(names)]


def write_figures(columns: list[str], data: Array, lower: Array, upper: Array, outdir: str | Path,
                  title: str = "") -> list[Path]:
    """Write Figures 1-6 (generalised to m outputs) as PNGs into ``outdir``; return the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    t = data[:, columns.index("t")]
    y = columns_of(columns, data, "x1")
    yd = columns_of(columns, data, "yd")
    e = columns_of(columns, data, "e")
    u = columns_of(columns, data, "u")
    v = columns_of(columns, data, "v")
    w = columns_of(columns, data, "w_norm")[:, 0]
    m = y.shape[1]
    names = figure_names(m)
    paths: list[Path] = []
    suffix = f" ({title})" if title else ""

    def save(fig: object, name: str) -> None:
        path = out / name
        fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
        plt.close(fig)  # type: ignore[arg-type]
        paths.append(path)

    for j in range(m):
        fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
        ax.plot(t, y[:, j], label=f"y{j + 1}")
        ax.plot(t, yd[:, j], "--", label=f"y{j + 1}d")
        ax.set(xlabel="Time [s]", ylabel=f"y{j + 1}", title=f"Figure {j + 1}: tracking of y{j + 1}{suffix}")
        ax.legend()
        ax.grid(alpha=0.3)
        save(fig, names[j])
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    for j in range(m):
        ax.plot(t, e[:, j], label=f"e{j + 1}")
    ax.set(xlabel="Time [s]", ylabel="Tracking error", title=f"Figure {m + 1}: tracking errors{suffix}")
    ax.legend()
    ax.grid(alpha=0.3)
    save(fig, names[m])
    for i in range(m):
        fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
        ax.plot(t, u[:, i], label=f"u{i + 1} (applied)")
        for level, lab in ((lower[i], "lower limit"), (upper[i], "upper limit")):
            if np.isfinite(level):
                ax.axhline(level, color="r", ls=":", lw=1, label=lab)
        finite = [b for b in (lower[i], upper[i]) if np.isfinite(b)]
        lo, hi = min([float(np.min(u[:, i]))] + finite), max([float(np.max(u[:, i]))] + finite)
        pad = 0.1 * (hi - lo) + 1e-9
        ax.set_ylim(lo - pad, hi + pad)
        sat = np.mean((v[:, i] > upper[i]) | (v[:, i] < lower[i]))
        ax.set(xlabel="Time [s]", ylabel=f"u{i + 1}",
               title=f"Figure {m + 2 + i}: control input u{i + 1}{suffix}\n(demand v{i + 1} outside the band {100 * sat:.1f}% of samples)")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
        save(fig, names[m + 1 + i])
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    ax.plot(t, w)
    ax.set(xlabel="Time [s]", ylabel="||W||_F", title=f"Figure {2 * m + 2}: norm of the fuzzy weights{suffix}")
    ax.grid(alpha=0.3)
    save(fig, names[-1])
    return paths


def run_metrics(columns: list[str], data: Array, lower: Array, upper: Array, transient: float = 5.0) -> Metrics:
    """Metrics of a run record."""
    return compute_metrics(data[:, columns.index("t")], columns_of(columns, data, "e"), columns_of(columns, data, "u"),
                           columns_of(columns, data, "v"), lower, upper, transient)


def metrics_markdown(metrics: Metrics) -> str:
    """A Markdown table of the metrics, one column per output/input."""
    m = metrics.iae.size
    head = "| metric | " + " | ".join(f"output/input {j + 1}" for j in range(m)) + " |\n"
    head += "|---|" + "---|" * m + "\n"
    lines = []
    for name, vals in metrics.as_rows():
        cells = [f"{v:.4g}" for v in vals] + [""] * (m - len(vals))
        lines.append(f"| {name.replace('|', chr(92) + '|')} | " + " | ".join(cells) + " |")  # a literal | would split the cell
    return head + "\n".join(lines) + "\n"
