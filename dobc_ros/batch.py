"""Shared pieces of ``dobc-compare`` and ``dobc-montecarlo``.

* ``KEY=VALUE`` parameter overrides (:func:`parse_override`, :func:`load_case`);
* one closed-loop run reduced to its metrics (:func:`run_case`, :class:`CaseResult`);
* running many such jobs on local processes or on a Dask cluster
  (:func:`map_local`, :func:`map_dask`), results always in input order.

Every job is a pure function of its arguments (the simulator is deterministic),
so the engine and the number of workers never change a result.
"""

from __future__ import annotations

import math
import multiprocessing
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from .core.config import load_params_file, validate
from .core.errors import ConfigError, DobcError
from .core.metrics import Metrics, compute_metrics
from .core.params_file import parse_value_text
from .core.records import columns_of
from .core.simulate import MODES, simulate

Array = NDArray[np.float64]
T = TypeVar("T")
R = TypeVar("R")

ENGINES = ("local", "dask")


# --------------------------------------------------------------------------- overrides

def parse_override(text: str) -> tuple[str, Any]:
    """``"KEY=VALUE"`` -> ``(KEY, value)``; VALUE is typed as rcl types ``-p KEY:=VALUE`` (``false``, ``[1, 2]``, ``1e-4``).

    Raises
    ------
    ConfigError
        No ``=``, an empty key, or a value rcl would refuse (``[1, 2.0]``).
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"override {text!r} is not KEY=VALUE")
    try:
        return key, parse_value_text(raw)
    except ConfigError as exc:
        raise ConfigError(f"override {text!r}: {exc}") from None


@dataclass
class Case:
    """One configuration to run: a parameter file plus overrides.

    Attributes
    ----------
    label : str
        Name in tables and legends.
    config : str
        The parameter file.
    overrides : dict
        Parameters replaced after loading the file.
    values : dict
        The validated parameter set.
    """

    label: str
    config: str
    overrides: dict[str, Any]
    values: dict[str, Any]


def load_case(config: str, overrides: Mapping[str, Any] | None = None, label: str | None = None) -> Case:
    """Load ``config``, apply ``overrides`` and validate.

    Raises
    ------
    ConfigError
        Unreadable file, unknown parameter, violated condition.
    """
    over = dict(overrides or {})
    params = load_params_file(config)
    params.update(over)
    try:
        values, _ = validate(params)
    except ConfigError as exc:
        raise ConfigError(f"{config}{' with ' + fmt_overrides(over) if over else ''}: {exc}") from None
    if label is None:
        label = Path(config).stem + (f" [{fmt_overrides(over)}]" if over else "")
    return Case(label, config, over, values)


def fmt_overrides(over: Mapping[str, Any]) -> str:
    """``{"delta": 0.05}`` -> ``"delta=0.05"`` (comma-separated)."""
    return ", ".join(f"{k}={_fmt_value(v)}" for k, v in over.items())


def _fmt_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ",".join(_fmt_value(e) for e in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


# --------------------------------------------------------------------------- one run

@dataclass
class CaseResult:
    """A finished run and its metrics.

    Attributes
    ----------
    label : str
    status : str
        ``"completed"`` or ``"diverged at t=..."``.
    t_end : float
        Last recorded time [s].
    metrics : Metrics or None
        ``None`` if fewer than two samples were recorded.
    saturation_time : ndarray, shape (m,)
        Time [s] during which the demand ``v_i`` was outside the band.
    columns, data : list of str, ndarray
        The run record (empty when ``keep_record`` was false).
    """

    label: str
    status: str
    t_end: float
    metrics: Metrics | None
    saturation_time: Array
    lower: Array
    upper: Array
    columns: list[str] = field(default_factory=list)
    data: Array = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def completed(self) -> bool:
        """True when the run reached its duration without diverging."""
        return self.status == "completed"


def run_case(values: Mapping[str, Any], mode: str, duration: float, transient: float, label: str = "",
             keep_record: bool = True) -> CaseResult:
    """Simulate ``values`` and compute the metrics (:func:`dobc_ros.core.metrics.compute_metrics`).

    Parameters
    ----------
    values : mapping
        Validated parameters.
    mode : {"continuous", "sampled"}
    duration, transient : float
        Simulated time and start of the after-transient window [s].
    keep_record : bool
        Keep the full run record (for plots); Monte-Carlo drops it.
    """
    if mode not in MODES:
        raise ConfigError(f"mode must be one of {MODES}, got {mode!r}")
    res = simulate(values, mode, duration)
    lower = np.asarray(values["saturation_lower"], dtype=float)
    upper = np.asarray(values["saturation_upper"], dtype=float)
    data = res.data
    t = data[:, 0] if data.size else np.zeros(0)
    status = "completed" if res.divergence is None else f"diverged at t={res.divergence.t:.4g} s"
    metrics = None
    sat_time = np.full(lower.size, np.nan)
    if len(t) > 1:
        metrics = compute_metrics(t, columns_of(res.columns, data, "e"), columns_of(res.columns, data, "u"),
                                  columns_of(res.columns, data, "v"), lower, upper, transient)
        sat_time = metrics.saturated_fraction * (t[-1] - t[0] + (t[1] - t[0]))
    return CaseResult(label, status, float(t[-1]) if len(t) else 0.0, metrics, sat_time, lower, upper,
                      res.columns if keep_record else [], data if keep_record else np.zeros((0, 0)))


# --------------------------------------------------------------------------- engines

def _star(args: tuple[Callable[..., R], tuple[Any, ...]]) -> R:
    fn, a = args
    return fn(*a)


#: ``done(result)``: called in the caller's process as each job finishes (a progress bar)
Done = Callable[[Any], None]


def _each(results: Iterable[R], done: Done | None) -> list[R]:
    out = []
    for r in results:
        out.append(r)
        if done is not None:
            done(r)
    return out


def map_local(fn: Callable[..., R], jobs: Sequence[tuple[Any, ...]], workers: int, done: Done | None = None) -> list[R]:
    """``[fn(*job) for job in jobs]`` on ``workers`` local processes (``1``: in this process).

    The pool uses the ``spawn`` start method, so workers import dobc_ros afresh
    (entry-point plants included) and no state of the caller leaks in. ``done``
    is called with each result, in input order, as soon as it and those before it are in.
    """
    if workers < 1:
        raise DobcError(f"--workers must be >= 1, got {workers}")
    if workers == 1 or len(jobs) <= 1:
        return _each((fn(*job) for job in jobs), done)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
        return _each(pool.map(_star, [(fn, job) for job in jobs]), done)


def map_dask(fn: Callable[..., R], jobs: Sequence[tuple[Any, ...]], workers: int, address: str | None = None,
             done: Done | None = None) -> list[R]:
    """The same as :func:`map_local` on a Dask cluster (``dask.distributed``).

    Parameters
    ----------
    address : str, optional
        Scheduler address of an existing cluster (``tcp://host:8786``). Without
        it a ``LocalCluster`` of ``workers`` single-threaded worker processes is
        started for the call and closed afterwards.

    Raises
    ------
    DobcError
        ``dask.distributed`` is not installed (``pip install dobc_ros[dask]``).
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise DobcError("--engine dask needs dask.distributed: pip install 'dobc_ros[dask]'") from None
    if address:
        with Client(address) as client:
            return _dask_gather(client, fn, jobs, done)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        return _dask_gather(client, fn, jobs, done)


def _dask_gather(client: Any, fn: Callable[..., R], jobs: Sequence[tuple[Any, ...]], done: Done | None) -> list[R]:
    futures = client.map(_star, [(fn, job) for job in jobs], pure=False)
    return _each((f.result() for f in futures), done)


def run_jobs(fn: Callable[..., R], jobs: Sequence[tuple[Any, ...]], workers: int, engine: str = "local",
             address: str | None = None, done: Done | None = None) -> list[R]:
    """Dispatch to :func:`map_local` or :func:`map_dask`; ``done(result)`` after each job, in input order."""
    if engine == "local":
        return map_local(fn, jobs, workers, done)
    if engine == "dask":
        return map_dask(fn, jobs, workers, address, done)
    raise DobcError(f"engine must be one of {ENGINES}, got {engine!r}")


def default_workers() -> int:
    """The number of local cores."""
    return max(1, multiprocessing.cpu_count())


def fmt_num(v: float) -> str:
    """A table cell: 4 significant digits, ``n/a`` for NaN."""
    return "n/a" if not math.isfinite(v) else f"{v:.4g}"


def fmt_vec(vals: Iterable[float]) -> str:
    """Per-output values joined by `` / ``."""
    return " / ".join(fmt_num(float(v)) for v in vals)
