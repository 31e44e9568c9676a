"""Where a run's time goes: one process-wide ledger of seconds per kind of work.

What a user waits for is the wall time of ``rspopt solve``; what the science needs is the time
inside the solvers and integrators. The ledger keeps both apart so that
``benchmarks/bench_end_to_end.py`` can print their ratio and a breakdown from the run's own
accounting (not from a profiler, which would slow the Python parts it measures).

Categories (each a sum of wall seconds; they do not nest):

``solver``
    inside Ipopt solves (its own linear algebra and the NLP's function and derivative
    evaluations), :func:`rspopt.ipopt.solve_nlp`, the evaluation of a sensitivity's KKT
    matrices (:func:`rspopt.gait.sensitivity.optimum_sensitivity`) and the whole body's inverse
    kinematics (a Levenberg-Marquardt solve per frame, :func:`rspopt.wholebody.kinematics.solve_ik`);
``derivatives``
    building NLP solvers and KKT functions: CasADi's symbolic derivatives and their code,
    :func:`rspopt.ipopt.build_solver`;
``integrator``
    the compiled forward simulator (:func:`rspopt.slip.simulate.simulate_sprint`), Numba's first
    compilation included, and the regulated sprints of the digital twins that call it
    (:func:`rspopt.slip.regulated.simulate_regulated`);
``processing``
    measured data to stances: filtering, differentiation, the centre of mass
    (:func:`rspopt.identification.measured.stances.stances_from_trial`), the identification's
    counterpart of an integrator; and the whole body's inverse dynamics
    (:func:`rspopt.wholebody.inverse_dynamics.inverse_dynamics`);
``figures``
    rendering and saving figures (:meth:`rspopt.runfolder.RunFolder.save_figure`).

The ledger is written as JSON at exit when the environment variable ``RSPOPT_ACCOUNTING`` names a
file (the benchmark sets it); nothing is written otherwise.

Work done in other processes (a study's points, on a process pool or a Dask cluster) is counted
where it runs and sent back: the worker takes :func:`ledger` before a point and returns
:func:`since` of it with the point's result, and the coordinator adds it with :func:`merge`, so
the ledger written at exit covers the whole run. Worker seconds are summed, so on several
workers they can exceed the run's wall time; ``worker_seconds`` says how much of each category
came from them.
"""

from __future__ import annotations

import atexit
import json
import os
import time
from collections import defaultdict
from contextlib import contextmanager
from typing import Iterator, Mapping

CATEGORIES = ("solver", "derivatives", "integrator", "processing", "figures")

_seconds: dict[str, float] = defaultdict(float)
_counts: dict[str, int] = defaultdict(int)
_depth: dict[str, int] = defaultdict(int)
_worker_seconds: dict[str, float] = defaultdict(float)  # the part of _seconds that merge() added


@contextmanager
def timed(category: str) -> Iterator[None]:
    """Add the wall time of the ``with`` body (or of a decorated function) to ``category``
    (re-entrant: an inner block of the same category is not counted twice)."""
    if category not in CATEGORIES:
        raise ValueError(f"unknown accounting category {category!r} (one of {CATEGORIES})")
    _depth[category] += 1
    t0 = time.perf_counter()
    try:
        yield
    finally:
        _depth[category] -= 1
        if _depth[category] == 0:
            _seconds[category] += time.perf_counter() - t0
            _counts[category] += 1


def ledger() -> dict[str, dict[str, float]]:
    """Seconds and number of timed blocks per category so far in this process, and
    ``worker_seconds``, the part of the seconds that other processes counted (:func:`merge`)."""
    return {c: {"seconds": _seconds[c], "count": _counts[c], "worker_seconds": _worker_seconds[c]}
            for c in CATEGORIES}


def since(before: Mapping[str, Mapping[str, float]]) -> dict[str, dict[str, float]]:
    """The ledger's growth since ``before`` (an earlier :func:`ledger`): what one piece of work cost."""
    now = ledger()
    return {c: {k: now[c][k] - before.get(c, {}).get(k, 0) for k in ("seconds", "count")} for c in CATEGORIES}


def merge(other: Mapping[str, Mapping[str, float]]) -> None:
    """Add a ledger counted in another process (a study worker's :func:`since`) to this one's.

    Unknown categories are an error (a worker of another version would be miscounted).
    """
    unknown = set(other) - set(CATEGORIES)
    if unknown:
        raise ValueError(f"unknown accounting categories {sorted(unknown)} (one of {CATEGORIES})")
    for c, entry in other.items():
        _seconds[c] += float(entry.get("seconds", 0.0))
        _worker_seconds[c] += float(entry.get("seconds", 0.0))
        _counts[c] += int(entry.get("count", 0))


def _write_at_exit() -> None:
    path = os.environ.get("RSPOPT_ACCOUNTING")
    if not path:
        return
    try:
        with open(path, "w") as fh:
            json.dump(ledger(), fh)
    except OSError:  # an accounting file that cannot be written must not turn a run into a failure
        pass


atexit.register(_write_at_exit)
