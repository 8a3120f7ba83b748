"""Timeline of the literal case (config/paper_sec5.yaml) with the paper's observer drive and with the
applied-input drive (observer anti-windup, docs/BEYOND_THE_PAPER.md §1).

    python docs/ablations/beyond/literal/timeline.py     # writes timeline.png and timeline.txt beside this file
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dobc_ros.core.config import load_params_file, validate  # noqa: E402
from dobc_ros.core.simulate import simulate  # noqa: E402

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parents[3] / "config" / "paper_sec5.yaml"
RUNS = (("eq. (46): driven by u_r (paper)", {}), ("applied_input: driven by G(x) sat(v)", {"observer_drive": "applied_input"}))


def first_time(t: np.ndarray, above: np.ndarray) -> str:
    return f"{t[np.argmax(above)]:.3f} s" if above.any() else "never"


def main() -> None:
    base = load_params_file(CONFIG)
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    lines = ["config/paper_sec5.yaml, sampled 1 kHz, 0-25 s (each run ends where it diverges)"]
    for (label, over), style in zip(RUNS, ("-", "--")):
        r = simulate(validate({**base, **over})[0], "sampled", 25.0)
        t = r.data[:, 0]
        dh = np.abs(r.column("dhat")).max(axis=1)
        e = np.abs(r.column("e")).max(axis=1)
        u, lo, up = r.column("u"), r.values["saturation_lower"], r.values["saturation_upper"]
        pinned = np.any((u <= np.asarray(lo) + 1e-12) | (u >= np.asarray(up) - 1e-12), axis=1)
        lines.append(f"{label}: {r.divergence or 'bounded for 25 s'}; max |Dhat| passes 1e3 at {first_time(t, dh > 1e3)}, "
                     f"1e5 at {first_time(t, dh > 1e5)}; max |Dhat| on [0, 1 s] = {dh[t <= 1].max():.3g}; "
                     f"max |e| on [0, 1 s] = {e[t <= 1].max():.3g}; an input at a limit in {pinned.mean():.1%} of samples")
        ax[0].semilogy(t, np.maximum(dh, 1e-6), style, label=label)
        ax[1].plot(t, e, style, label=label)
        for j, c in enumerate(("C0", "C1")):
            ax[2 + j].plot(t, u[:, j], style, color=c, label=label)
    for j in range(2):
        ax[2 + j].axhline(base["saturation_lower"][j] if "saturation_lower" in base else -2.0, color="k", lw=0.6)
        ax[2 + j].axhline(base["saturation_upper"][j] if "saturation_upper" in base else 1.8, color="k", lw=0.6)
        ax[2 + j].set_ylabel(f"applied u{j + 1}")
    ax[0].set_ylabel("max_j |Dhat_j|")
    ax[1].set_ylabel("max_j |e_j|")
    ax[3].set_xlabel("t [s]")
    ax[0].legend(fontsize=8)
    ax[2].legend(["paper (solid)", "applied_input (dashed)"], fontsize=8)
    ax[0].set_title("Literal settings: observer wind-up with eq. (46), none with the applied-input drive")
    ax[3].set_xlim(0, 2.0)
    fig.tight_layout()
    fig.savefig(HERE / "timeline.png", dpi=110)
    (HERE / "timeline.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
