"""The receding-horizon controller with preview (docs/BEYOND_THE_PAPER.md, last section) on plant (52).

One case per call; ``--table`` writes metrics.md from every case's JSON:

    python docs/ablations/beyond/receding/run.py --band printed --model nominal --horizon 20
    python docs/ablations/beyond/receding/run.py --table
    python docs/ablations/beyond/receding/run.py --band-scale 6 6 --horizon 20   # -> band/u1x6_u2x6_nominal_N20_r1.*
    python docs/ablations/beyond/receding/run.py --table-band                    # -> band/metrics.md

A case writes ``<name>.csv`` (dobc-sim's columns t, x, yd, e, v, u, dhat, every 20 ms; v = u: the plan is inside
the band),
``<name>.json`` (metrics, solver statistics) and ``<name>.png`` (y, y_d, u with the band). The bound numbers
are read from docs/reproduction/bound/*.json (``dobc-bound``, same plant, band, reference and x(0)).
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from dobc_ros.analysis.learned import replayed_fit_from_csv
from dobc_ros.analysis.receding import MODELS, RecedingRun, RecedingSettings, run_receding
from dobc_ros.analysis.tracking_bound import scaled_band
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.labels import state_labels, vector_labels
from dobc_ros.core.records import columns_of, read_csv, write_csv

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[3]
BOUND = ROOT / "docs" / "reproduction" / "bound"
BANDS = {"printed": (1.0, 1.0), "working": (15.0, 2.5)}
TRANSIENT = 5.0
#: cases run with --band-scale (issue 16 §3 goal 3, the narrowest band) go here
BAND_DIR = HERE / "band"
#: the goal of the narrowest band: max |e| after 5 s at most this on every output
GOAL = 0.05
#: the RTI planner's default Levenberg-Marquardt term (RecedingSettings.rti_damping)
RTI_DAMPING = RecedingSettings.rti_damping
#: the CSV keeps every CSV_EVERY-th plant sample (1 ms step): 20 ms; the metrics use every sample
CSV_EVERY = 20


def case_name(a: argparse.Namespace) -> str:
    """File stem of a case, e.g. ``printed_nominal_N20_r1``."""
    obj = ("" if a.objective == "l2" else f"_{a.objective}") + (f"_deg{a.learn_degree}" if getattr(a, "learn_degree", 2) != 2 else "")
    if getattr(a, "learn_from", None):
        obj += f"_from-{Path(a.learn_from).stem}"
    if getattr(a, "solver", "ipopt") == "rti":
        obj += "_rti" + ("" if a.rti_iterations == 1 else f"{a.rti_iterations}")
        obj += "" if a.rti_damping == RTI_DAMPING else f"_damp{a.rti_damping:g}"
    if getattr(a, "compute_delay", 0.0):
        obj += f"_delay{1e3 * a.compute_delay:g}ms" + ("_compensated" if a.compensate_delay else "")
    if getattr(a, "band_scale", None):
        return f"u1x{a.band_scale[0]:g}_u2x{a.band_scale[1]:g}_{a.model}_N{a.horizon}_r{a.replan}{obj}"
    return f"{a.band}_{a.model}_N{a.horizon}_r{a.replan}{obj}"


def write_outputs(run: RecedingRun, lower: np.ndarray, upper: np.ndarray, a: argparse.Namespace,
                  out: Path = HERE) -> dict[str, Any]:
    """CSV, JSON and figure of one case, in ``out``; returns the JSON data."""
    n, m = 2, 2
    name = case_name(a)
    cols = ["t", *state_labels(n, m), *vector_labels("yd", m), *vector_labels("e", m), *vector_labels("v", m),
            *vector_labels("u", m), *vector_labels("dhat", m)]
    rows = np.column_stack([run.t, run.x, run.yd, run.e, run.u, run.u, run.dhat])
    write_csv(out / f"{name}.csv", cols, rows[::CSV_EVERY])  # every 20 ms: the 1 ms record is 7 MB a case
    end = float(run.t[-1])
    met = run.metrics(lower, upper, TRANSIENT) if end > TRANSIENT else None
    secs = np.array([p["seconds"] for p in run.plans])
    data = {"band": "scaled" if getattr(a, "band_scale", None) else a.band, "band_scale": getattr(a, "band_scale", None),
            "lower": lower.tolist(), "upper": upper.tolist(), "model": a.model, "learn_degree": getattr(a, "learn_degree", 2) if a.model == "learned" else None,
            "learn_from": Path(a.learn_from).name if getattr(a, "learn_from", None) else None,
            "objective": a.objective, "solver": getattr(a, "solver", "ipopt"),
            "rti_iterations": a.rti_iterations if getattr(a, "solver", "ipopt") == "rti" else None,
            "rti_damping": a.rti_damping if getattr(a, "solver", "ipopt") == "rti" else None,
            "compute_delay": getattr(a, "compute_delay", 0.0), "compensate_delay": getattr(a, "compensate_delay", False),
            "interval": a.interval, "horizon_intervals": a.horizon, "horizon_s": a.horizon * a.interval,
            "replan_intervals": a.replan, "replan_s": a.replan * a.interval, "duration": a.duration,
            "completed_until": end, "diverged_at": run.diverged_at,
            "max_abs_error_after": None if met is None else met.max_after.tolist(),
            "rms_error_after": None if met is None else met.rms_after.tolist(),
            "at_limit_fraction": run.at_limit_fraction(lower, upper).tolist(),
            "max_abs_error_all": np.max(np.abs(run.e), axis=0).tolist(),
            # a diverged run: the error before the escape (on [5 s, t_div - 1 s])
            "max_abs_error_before_escape": None if run.diverged_at is None or end < TRANSIENT + 1.0 else
            np.max(np.abs(run.e[(run.t >= TRANSIENT) & (run.t <= end - 1.0)]), axis=0).tolist(),
            "solves": len(run.plans), "status_counts": run.status_counts(), "retries": run.retries(), "fallbacks": run.fallbacks(),
            "retried_at": [round(q["t"], 3) for q in run.plans if q.get("retried")],
            "not_used_at": [round(q["t"], 3) for q in run.plans if q.get("fallback")],
            "solve_seconds_mean": float(secs.mean()), "solve_seconds_max": float(secs.max()),
            "solve_seconds_median": float(np.median(secs)), "solve_seconds_p99": float(np.percentile(secs, 99)),
            "iterations_mean": float(np.mean([p["iterations"] for p in run.plans])),
            "wall_seconds": round(run.seconds, 1)}
    (out / f"{name}.json").write_text(json.dumps(data, indent=1) + "\n")
    plot(run, lower, upper, name, data, out)
    return data


def plot(run: RecedingRun, lower: np.ndarray, upper: np.ndarray, name: str, data: dict[str, Any],
         out: Path = HERE, replot: bool = False) -> None:
    """y, y_d per output; u with the band per input (``replot``: drawn again from the case's CSV)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = lower.size
    fig, axes = plt.subplots(3, m, figsize=(5.5 * m, 8.5), sharex=True, squeeze=False)
    for j in range(m):
        ax = axes[0, j]
        ax.plot(run.t, run.yd[:, j], "k--", lw=1.0, label=f"y{j + 1}d")
        ax.plot(run.t, run.x[:, j], lw=1.1, label=f"y{j + 1} (true plant)")
        ax.legend(fontsize=8)
        mx = data["max_abs_error_after"]
        ax.set_title(f"output {j + 1}" + ("" if mx is None else f": max |e| after 5 s = {mx[j]:.3g}"))
        ax = axes[1, j]
        ax.plot(run.t, run.e[:, j], lw=1.0)
        ax.set_ylabel(f"e{j + 1}")
        ax.axvline(TRANSIENT, color="0.6", lw=0.8, ls=":")
        ax = axes[2, j]
        ax.step(run.t, run.u[:, j], where="post", lw=0.9, label=f"u{j + 1}")
        for lim in (lower[j], upper[j]):
            ax.axhline(lim, color="r", lw=0.8, ls="--")
        ax.set_title(f"input {j + 1}: band [{lower[j]:g}, {upper[j]:g}]")
        ax.set_xlabel("t [s]")
    div = data["diverged_at"]
    title = (f"receding horizon {name}:\nH = {data['horizon_s']:g} s, replan every {data['replan_s']:g} s, "
             f"model {data['model']}" + solver_str(data) + delay_str(data) + ("" if div is None else f", diverged at {div:.3f} s")
             + (f"\nfit started from {data['learn_from']}" if data.get("learn_from") else "")
             + (f" (redrawn from the CSV, every {CSV_EVERY} ms)" if replot else ""))
    fig.suptitle("\n".join(textwrap.fill(line, 120) for line in title.split("\n")), fontsize=11)
    fig.tight_layout()
    fig.savefig(out / f"{name}.png", dpi=100)
    plt.close(fig)


def delay_str(data: dict[str, Any]) -> str:
    """", plan 10 ms late (compensated)" for a case with a compute delay (either solver), "" otherwise."""
    if not data.get("compute_delay"):
        return ""
    return f", plan {1e3 * data['compute_delay']:g} ms late" + (" (compensated)" if data.get("compensate_delay") else "")


def solver_str(data: dict[str, Any]) -> str:
    """", solver RTI (...)" for an RTI case's titles, "" for IPOPT's (every case before RTI existed)."""
    if data.get("solver") != "rti":
        return ""
    damping = "" if data.get("rti_damping") in (None, RTI_DAMPING) else f", damping {data['rti_damping']:g}"
    return f", solver RTI ({data['rti_iterations']} Gauss-Newton step{'s' if data['rti_iterations'] > 1 else ''} per plan{damping})"


def bound_numbers() -> dict[str, dict[str, Any]]:
    """The bound per band: minimax max |e| after 5 s, the largest windowed bound, the l2 optimum's RMS."""
    out = {}
    for band in BANDS:
        mm = json.loads((BOUND / f"{band}_minimax.json").read_text())
        l2 = json.loads((BOUND / f"{band}_l2.json").read_text())
        out[band] = {"max": mm["max_abs_error"], "window": mm["window_bound_max"], "rms": l2["rms_error"]}
    return out


def fmt(v: Any) -> str:
    return " / ".join(f"{x:.3g}" for x in v)


def table() -> str:
    """metrics.md from every case JSON in this folder."""
    b = bound_numbers()
    rows = ["# Receding-horizon controller with preview on plant (52): every setting tried", "",
            "Generated by `python docs/ablations/beyond/receding/run.py --table` from the case JSONs beside it. "
            "Errors over t >= 5 s (e1 / e2), the true plant integrated by RK4 at 1 ms. Efficiency = ours / the "
            "bound (`dobc-bound`, docs/reproduction/bound/<band>_minimax.json for max |e| and <band>_l2.json for "
            "RMS). model `nominal`: F, G and the observer's Dhat held over the horizon; `true`: dF and d known "
            "(reference point). The band is known to the controller (an assumption beyond the paper). "
            "A solve whose result is not usable (not converged, nan) is repeated once with the nodes on the reference "
            "(\"retried\"); if that fails too the previous plan, shifted, is applied (\"not used\"). "
            "`before_retry/printed_nominal_N40_r1.json` is the printed-band H = 2 s nominal case run before the retry "
            "existed (36 solves Invalid_Number_Detected, each replaced by the shifted previous plan): it diverged at "
            "23.888 s; with the retry (1 solve retried) the same case stays bounded for 25 s. Also tried: printed band, "
            "model true, H = 2 s, minimax objective over the horizon; stopped by hand at t ~ 8 s (2-10 s per solve), "
            "progress in `printed_true_N40_r1_minimax.partial.txt`. Model `held` (diagnostic): F, G and the exact "
            "dF + d at (x(t_k), t_k), held over the horizon. Model `learned` (realisable, as `nominal`): F, G, the "
            "observer's Dhat and a state-dependent model of dF + d (quadratic monomials of x, recursive least squares "
            "with a 10 s memory on the pairs (x, Dhat)), equal to Dhat at the measured state.", ""]
    for band in BANDS:
        bb = b[band]
        rows += [f"## {band} band: {scaled_band_str(band)}", "",
                 f"Bound: max |e| after 5 s {fmt(bb['max'])} (minimax optimum; largest windowed lower bound "
                 f"{bb['window']:.3g}); RMS of the l2 optimum {fmt(bb['rms'])}.", "",
                 "| model | H [s] | replan [s] | objective | completed | max \\|e\\| after 5 s | eff. (max) | "
                 "RMS e after 5 s | eff. (RMS; of ‖e‖) | at a limit (u1 / u2) | solves: status | solve time mean / max [s] | "
                 "wall [s] |", "|" + "---|" * 13]
        for path in sorted(HERE.glob(f"{band}_*.json")):
            d = json.loads(path.read_text())
            if d["diverged_at"] is not None and "max_abs_error_before_escape" not in d:  # a JSON from before the key
                cols, data = read_csv(path.with_suffix(".csv"))
                t, e = data[:, 0], columns_of(cols, data, "e")
                keep = (t >= TRANSIENT) & (t <= d["completed_until"] - 1.0)
                d["max_abs_error_before_escape"] = np.max(np.abs(e[keep]), axis=0).tolist()
            done = "25 s" if d["diverged_at"] is None else f"diverged at {d['diverged_at']:.3f} s"
            if d.get("max_abs_error_before_escape") is not None:
                done += f" (max \\|e\\| on [5 s, t_div - 1 s]: {fmt(d['max_abs_error_before_escape'])})"
            if d["diverged_at"] is None and d["completed_until"] < 24.99:
                done = f"{d['completed_until']:.3g} s (shorter run)"
            if d["max_abs_error_after"] is None:
                mx = eff_m = rms = eff_r = "—"
            else:
                mx, rms = fmt(d["max_abs_error_after"]), fmt(d["rms_error_after"])
                eff_m = fmt(np.divide(d["max_abs_error_after"], bb["max"]))
                eff_r = fmt(np.divide(d["rms_error_after"], bb["rms"]))
                eff_r += f" (‖e‖: {np.linalg.norm(d['rms_error_after']) / np.linalg.norm(bb['rms']):.3g})"
            sat = fmt(100 * np.asarray(d["at_limit_fraction"])) + " %"
            status = ", ".join(f"{k} {v}" for k, v in d["status_counts"].items()) + f"; {retries(d)} retried, {d['fallbacks']} not used"
            model = d["model"] + (f" (degree {d['learn_degree']})" if d.get("learn_degree") not in (None, 2) else "")
            if d.get("learn_from"):
                model += f", fit started from the log {d['learn_from']}"
            model += delay_str(d) + solver_str(d)
            rows.append(f"| {model} | {d['horizon_s']:g} | {d['replan_s']:g} | {d['objective']} | {done} | {mx} | "
                        f"{eff_m} | {rms} | {eff_r} | {sat} | {d['solves']}: {status} | "
                        f"{d['solve_seconds_mean']:.3f} / {d['solve_seconds_max']:.2f} | {d['wall_seconds']:g} |")
        rows.append("")
    return "\n".join(rows)


def rti_table() -> str:
    """rti.md: every RTI case next to the IPOPT case of the same settings (docs/BEYOND_THE_PAPER.md §6.6)."""
    b = bound_numbers()
    rows = ["# Real-time iteration against IPOPT: the same receding-horizon cases", "",
            "Generated by `python docs/ablations/beyond/receding/run.py --table-rti` from the case JSONs. Each RTI case "
            "(`<case>_rti*.json`, `run.py ... --solver rti`) next to the IPOPT case of the same settings (`<case>.json`), "
            "where one exists. Errors over t >= 5 s (e1 / e2); efficiency = ours / the bound (minimax max |e|; the "
            "printed band's 0.296 / 0.296, the working band's 0.00242 / 0.00241; scaled bands: none). Plan time: "
            "in-process wall time per plan, median / p99 / max (the max is the first plan, IPOPT's in both); "
            "`rti_timing.txt` has the cost per plan measured from outside the process.", "",
            "| case | solver | end of the run | max \\|e\\| after 5 s | eff. (max) | RMS e after 5 s | plans: status | "
            "not used | plan time median / p99 / max [ms] |", "|" + "---|" * 9]
    groups: dict[Path, list[Path]] = {}
    for path in sorted(list(HERE.glob("*_rti*.json")) + list(BAND_DIR.glob("*_rti*.json"))):
        groups.setdefault(path.with_name(path.name.split("_rti")[0] + ".json"), []).append(path)
    for base, variants in groups.items():
        cases = [("IPOPT", json.loads(base.read_text()))] if base.exists() else []
        cases += [(solver_str(d)[len(", solver "):] + delay_str(d), d) for d in (json.loads(v.read_text()) for v in variants)]
        for solver, d in cases:
            done = "25 s" if d["diverged_at"] is None else f"diverged at {d['diverged_at']:.2f} s"
            mx = d["max_abs_error_after"] if d["diverged_at"] is None else None
            band = d["band"] if d["band"] in b else None
            eff = "—" if mx is None or band is None else fmt(np.divide(mx, b[band]["max"]))
            if "solve_seconds_median" in d:
                times = f"{1e3 * d['solve_seconds_median']:.3g} / {1e3 * d['solve_seconds_p99']:.3g} / {1e3 * d['solve_seconds_max']:.3g}"
            else:  # a case run before the median and p99 were kept
                times = f"mean {1e3 * d['solve_seconds_mean']:.3g}, max {1e3 * d['solve_seconds_max']:.3g}"
            status = ", ".join(f"{k} {v}" for k, v in d["status_counts"].items())
            rows.append(f"| {base.stem} | {solver} | {done} | {'—' if mx is None else fmt(mx)} | {eff} | "
                        f"{'—' if mx is None else fmt(d['rms_error_after'])} | {d['solves']}: {status} | "
                        f"{d['fallbacks']} | {times} |")
    return "\n".join(rows)


def retries(d: dict[str, Any]) -> str:
    """Retried solves; a case run before retries existed and in which every solve converged had none."""
    if "retries" in d:
        return str(d["retries"])
    return "0" if d["fallbacks"] == 0 and set(d["status_counts"]) <= {"Solve_Succeeded"} else "?"


def band_table() -> str:
    """band/metrics.md from every case JSON in band/ (issue 16 §3 goal 3)."""
    rows = ["# Receding-horizon controller with preview: the narrowest band (issue 16 §3 goal 3)", "",
            "Generated by `python docs/ablations/beyond/receding/run.py --table-band` from the case JSONs beside it "
            "(each written by `run.py --band-scale S1 S2 ...`, commands in ../run.sh). The printed band's u1 end "
            "[-2, 1.8] is multiplied by S1, u2's [-1.5, 1.2] by S2; plant (52), x(0) and reference of "
            "config/paper_sec5.yaml, the true plant integrated by RK4 at 1 ms, 25 s. Errors over t >= 5 s (e1 / e2). "
            f"Goal: max |e| <= {GOAL:g} after 5 s on both outputs. The band is known to the controller. "
            "The bound's thresholds (`dobc-bound`, docs/BEYOND_THE_PAPER.md §4.3): together x4 (x3.75 not); "
            "u1 with u2 x2.5 between x3 and x5; u2 with u1 x15 between x1 and x1.25.", "",
            "| band scaled | u1 scale | u2 scale | model | H [s] | replan [s] | completed | max \\|e\\| after 5 s | "
            f"<= {GOAL:g}? | RMS e after 5 s | at a limit (u1 / u2) | solves: status | retried / not used | wall [s] |",
            "|" + "---|" * 14]
    cases = [json.loads(p.read_text()) for p in BAND_DIR.glob("u1x*.json")]
    for d in sorted(cases, key=lambda d: (band_row(*d["band_scale"]), *d["band_scale"], d["horizon_s"])):
        s1, s2 = d["band_scale"]
        done = "25 s" if d["diverged_at"] is None else f"diverged at {d['diverged_at']:.3f} s"
        if d["diverged_at"] is None and d["completed_until"] < d["duration"] - 0.01:
            done = f"{d['completed_until']:.3g} s (shorter run)"
        mx = d["max_abs_error_after"]
        ok = "—" if mx is None else ("yes" if d["diverged_at"] is None and max(mx) <= GOAL else "no")
        status = ", ".join(f"{k} {v}" for k, v in d["status_counts"].items())
        model = d["model"] + (f", RTI ({d['rti_iterations']})" if d.get("solver") == "rti" else "") + delay_str(d)
        model += f", damping {d['rti_damping']:g}" if d.get("rti_damping") not in (None, RTI_DAMPING) else ""
        rows.append(f"| {band_row(s1, s2)[2:]} | {s1:g} | {s2:g} | {model} | {d['horizon_s']:g} | {d['replan_s']:g} | {done} | "
                    f"{'—' if mx is None else fmt(mx)} | {ok} | "
                    f"{'—' if d['rms_error_after'] is None else fmt(d['rms_error_after'])} | "
                    f"{fmt(100 * np.asarray(d['at_limit_fraction']))} % | {d['solves']}: {status} | "
                    f"{retries(d)} / {d['fallbacks']} | {d['wall_seconds']:g} |")
    rows += ["", "Bound runs in this folder (`dobc-bound ... --band-scale S1 S2 --starts 3 --no-halving --window 0`, "
             "h = 0.05 s, commands in ../run.sh), narrowing the bound's bracket for u1 with u2 x2.5:", ""]
    for path in sorted(BAND_DIR.glob("bound_*.json")):
        b = json.loads(path.read_text())
        rows.append(f"- `{path.name}`: band {b['band'][0]} / {b['band'][1]} (lower / upper), {b['solver_status']}, "
                    f"max |e| after 5 s {fmt(b['max_abs_error'])} (re-simulated), "
                    f"{'<=' if max(b['max_abs_error']) <= GOAL else '>'} {GOAL:g}")
    return "\n".join(rows)


def band_row(s1: float, s2: float) -> str:
    """Which of the issue's three scalings a case belongs to (sort key and label)."""
    if s1 == s2:
        return "0 together"
    if s2 == 2.5:
        return "1 u1, with u2 x2.5"
    return "2 u2, with u1 x15" if s1 == 15 else f"3 u1 x{s1:g}, u2 x{s2:g}"


def scaled_band_str(band: str) -> str:
    s = BANDS[band]
    return f"u1 x{s[0]:g}, u2 x{s[1]:g} of the printed [-2, 1.8] / [-1.5, 1.2]"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--band", choices=sorted(BANDS), default="printed")
    ap.add_argument("--model", choices=MODELS, default="nominal")
    ap.add_argument("--objective", choices=("l2", "minimax"), default="l2")
    ap.add_argument("--horizon", type=int, default=20, help="N intervals per plan")
    ap.add_argument("--replan", type=int, default=1, help="intervals applied per plan")
    ap.add_argument("--interval", type=float, default=0.05, help="h [s]")
    ap.add_argument("--duration", type=float, default=25.0)
    ap.add_argument("--learn-degree", type=int, default=2, help="model learned: highest degree of the monomials (2: quadratic)")
    ap.add_argument("--learn-from", metavar="CSV", default=None,
                    help="model learned: start the fit from an earlier case's log (its x and dhat columns, replayed "
                         "through the same least squares), as a controller that has run the task once before")
    ap.add_argument("--band-scale", type=float, nargs=2, metavar=("S1", "S2"), default=None,
                    help="scale u1's and u2's ends of the printed band (as dobc-bound --band-scale); "
                         "overrides --band, writes to band/")
    ap.add_argument("--solver", choices=("ipopt", "rti"), default="ipopt",
                    help="ipopt: every plan to convergence; rti: real-time iteration (dobc_ros.analysis.rti)")
    ap.add_argument("--rti-iterations", type=int, default=1, help="solver rti: Gauss-Newton steps per plan")
    ap.add_argument("--rti-damping", type=float, default=RTI_DAMPING,
                    help="solver rti: Levenberg-Marquardt term of the planner (dobc_ros.analysis.rti.RTIPlanner)")
    ap.add_argument("--compute-delay", type=float, default=0.0, metavar="SECONDS",
                    help="a plan reaches the plant this long after the state it was made from (the previous input "
                         "stays applied meanwhile); 0: at once")
    ap.add_argument("--compensate-delay", action="store_true",
                    help="with --compute-delay: plan from the state predicted at the time the plan will act")
    ap.add_argument("--output-dir", type=Path, default=None,
                    help="write the case's CSV, JSON and figure there instead of beside this file (e.g. timing runs)")
    ap.add_argument("--table", action="store_true", help="write metrics.md from the case JSONs")
    ap.add_argument("--replot", metavar="CASE", help="draw CASE.png again from CASE.csv and CASE.json (20 ms rows)")
    ap.add_argument("--table-rti", action="store_true", help="write rti.md: every RTI case next to its IPOPT case")
    ap.add_argument("--table-band", action="store_true", help="write band/metrics.md from band/*.json")
    a = ap.parse_args(argv)
    if a.table:
        (HERE / "metrics.md").write_text(table() + "\n")
        return 0
    if a.replot:
        case = Path(a.replot)  # a stem: band cases have dots in it (u1x5.5_...), so no with_suffix
        data = json.loads(case.with_name(case.name + ".json").read_text())
        cols, rows = read_csv(case.with_name(case.name + ".csv"))
        run = RecedingRun(t=rows[:, 0], x=rows[:, [cols.index(c) for c in state_labels(2, 2)]],
                          yd=columns_of(cols, rows, "yd"), u=columns_of(cols, rows, "u"), dhat=columns_of(cols, rows, "dhat"))
        plot(run, np.asarray(data["lower"]), np.asarray(data["upper"]), case.name, data, case.parent, replot=True)
        return 0
    if a.table_rti:
        (HERE / "rti.md").write_text(rti_table() + "\n")
        return 0
    if a.table_band:
        (BAND_DIR / "metrics.md").write_text(band_table() + "\n")
        return 0
    values = validate(load_params_file(ROOT / "config" / "paper_sec5.yaml"))[0]
    lower, upper = scaled_band(values, a.band_scale if a.band_scale else BANDS[a.band])
    st = RecedingSettings(interval=a.interval, horizon=a.horizon, replan=a.replan, objective=a.objective,
                          model=a.model, learn_degree=a.learn_degree, solver=a.solver,
                          rti_iterations=a.rti_iterations, rti_damping=a.rti_damping, compute_delay=a.compute_delay,
                          compensate_delay=a.compensate_delay)
    prior = None
    if a.learn_from:
        if a.model != "learned":
            ap.error("--learn-from needs --model learned")
        prior = replayed_fit_from_csv(a.learn_from, st.learn_memory, st.learn_degree)
    run = run_receding(values, lower, upper, a.duration, st, progress=lambda s: print(s, flush=True),
                       initial_fit=prior)
    out = a.output_dir or (BAND_DIR if a.band_scale else HERE)
    out.mkdir(parents=True, exist_ok=True)
    data = write_outputs(run, lower, upper, a, out)
    print(json.dumps(data), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
