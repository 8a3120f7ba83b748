"""Run records: the CSV format shared by ``dobc-sim`` and ``msg-tools bag export``.

Columns are ``t, x1_1.., yd_j, e_j, v_j, u_j, ur_j, dhat_j, w_norm``
(:func:`dobc_ros.core.simulate.csv_columns`). Values are written with
``repr`` precision (17 significant digits) so a CSV round trip is exact.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .errors import DobcError

Array = NDArray[np.float64]


def write_csv(path: str | Path, columns: list[str], data: Array) -> None:
    """Write ``data`` (shape (N, len(columns))) with a header row."""
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerow(columns)
        # one join per row: repr of a Python float is what csv.writer wrote for repr(float(v))
        fh.writelines(",".join(map(repr, row)) + "\r\n" for row in np.asarray(data, dtype=float).tolist())


def read_csv(path: str | Path) -> tuple[list[str], Array]:
    """Read a CSV written by :func:`write_csv`; returns ``(columns, data)``."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise DobcError(f"cannot read {path}: {exc.strerror}") from None
    if not rows:
        raise DobcError(f"{path} is empty")
    data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=float).reshape(len(rows) - 1, len(rows[0]))
    return rows[0], data


def columns_of(columns: list[str], data: Array, prefix: str) -> Array:
    """All columns named ``prefix_<j>`` (or exactly ``prefix``), shape (N, k), in the order of ``j`` (1, 2, ...),
    whatever their order in the file."""
    idx = [i for i, c in enumerate(columns) if c == prefix or c.rsplit("_", 1)[0] == prefix]

    def j(i: int) -> int:
        tail = columns[i].rsplit("_", 1)[-1]
        return int(tail) if columns[i] != prefix and tail.isdigit() else 0

    return data[:, sorted(idx, key=lambda i: (j(i), i))]
