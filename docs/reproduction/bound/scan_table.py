"""Markdown table of the band-scale scan (scan/*.json at h = 0.1 s; confirm/*.json at h = 0.05 s).

Run: python docs/reproduction/bound/scan_table.py
"""

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROWS = [("both", "u1 and u2 together (S, S)"), ("u1", "u1 only (S, 1)"), ("u2", "u2 only (1, S)"),
        ("u1_at_u2x2.5", "u1 with u2 x2.5 (S, 2.5)"), ("u2_at_u1x15", "u2 with u1 x15 (15, S)")]


def scale_of(kind: str, band_scale: list[float]) -> float:
    if kind == "both" or len(band_scale) == 1:
        return band_scale[0]
    return band_scale[0] if kind.startswith("u1") else band_scale[1]


runs: dict[str, list[tuple[float, float, str]]] = {}
for folder, tag in (("scan", ""), ("confirm", " (h=0.05)")):
    for f in sorted((HERE / folder).glob("*.json")):
        kind = next(k for k, _ in sorted(ROWS, key=lambda r: -len(r[0])) if f.stem.startswith(k + "_"))
        d = json.loads(f.read_text())
        runs.setdefault(kind, []).append((scale_of(kind, d["band_scale"]), max(d["max_abs_error"]), tag))
for kind, label in ROWS:
    cells = ", ".join(f"x{s:g}: {e:.3g}{tag}" for s, e, tag in sorted(runs.get(kind, [])))
    print(f"| {label} | {cells} |")
