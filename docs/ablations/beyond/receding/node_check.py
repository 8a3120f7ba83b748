"""The receding controller node in the suite (BEYOND_THE_PAPER section 6.8): a recorded run against the offline loop
and the bound.

Reads a bag of ``dobc-launch --controller receding --record BAG`` and prints, per output, max |e| and RMS e after
``--transient`` s (from the recorded states and the reference y_d(t) of the config), their ratios to the bound
(``docs/reproduction/bound/working_minimax.json`` and ``working_l2.json``: the working band's), and, for a
lockstep run, the largest difference of the recorded states and commands from ``run_receding`` of the same
settings (what the lockstep suite must equal, to 1e-9).

Usage (from the repository root)::

    dobc-launch --controller receding --config config/receding_working.yaml --duration 25 --record /tmp/rbag
    python docs/ablations/beyond/receding/node_check.py /tmp/rbag --config config/receding_working.yaml --offline
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from dobc_ros.analysis.receding import run_receding, settings_from_values
from dobc_ros.core.build import build_reference
from dobc_ros.core.config import load_params_file, validate
from msg_tools.bag import read_series

ROOT = Path(__file__).resolve().parents[4]
BOUND = ROOT / "docs" / "reproduction" / "bound"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag", type=Path)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--transient", type=float, default=5.0)
    ap.add_argument("--offline", action="store_true", help="compare with run_receding (a lockstep run)")
    a = ap.parse_args(argv)
    values = validate(load_params_file(a.config))[0]
    series = read_series(a.bag)[0]
    stamps = sorted(series["state"])
    x = np.array([series["state"][s] for s in stamps])
    t0 = stamps[0]
    t = np.array([(s - t0) * 1e-9 for s in stamps])
    m = int(values["m"])
    ref = build_reference(values)
    yd = np.array([ref(tk, 0)[0] for tk in t]).reshape(len(t), m)
    e = (yd - x[:, :m])[t >= a.transient]
    max_e, rms = np.max(np.abs(e), axis=0), np.sqrt(np.mean(e ** 2, axis=0))
    bound_max = np.asarray(json.loads((BOUND / "working_minimax.json").read_text())["max_abs_error"])
    bound_rms = np.asarray(json.loads((BOUND / "working_l2.json").read_text())["rms_error"])
    answered = sum(1 for s in stamps if s in series.get("command", {}))
    out = {"samples": len(stamps), "answered": answered, "duration_s": float(t[-1]),
           "max_abs_error": max_e.tolist(), "rms_error": rms.tolist(),
           "efficiency_max": (max_e / bound_max).tolist(), "efficiency_rms": (rms / bound_rms).tolist()}
    if a.offline:
        run = run_receding(values, np.asarray(values["saturation_lower"]), np.asarray(values["saturation_upper"]),
                           float(t[-1]), settings_from_values(values))
        k = min(len(x), len(run.x))
        u = np.array([series["command"][s] for s in stamps[:k - 1]])
        out["offline_max_state_difference"] = float(np.max(np.abs(x[:k] - run.x[:k])))
        out["offline_max_command_difference"] = float(np.max(np.abs(u - run.u[:k - 1])))
        run_e = run.e[run.t >= a.transient]
        out["offline_max_abs_error"] = np.max(np.abs(run_e), axis=0).tolist()
    for key, value in out.items():
        print(f"{key}: {np.round(value, 6).tolist() if isinstance(value, list) else value}")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
