"""Running a study's points: chunks on a local process pool or a Dask cluster, one code path.

Points run in chunks on a local process pool (all cores by default) or on a Dask distributed
cluster (``scheduler="tcp://..."``): the same loop drives both, through ``submit`` and a wait for
the first finished task. The coordinating process is the only writer of the catalogue
(:mod:`rspopt.study.catalogue`): it commits each chunk as it arrives, so an interrupted study
keeps every finished point and a resumed one solves only the missing ones.

Each point is the base problem with its overrides, validated as a whole by
:func:`rspopt.problem_file.load.parse_problem` and evaluated by its kind's point evaluator
(:attr:`rspopt.kinds.base.Kind.evaluate_point`), which returns scalars only.

Point status
------------
``ok``, or the evaluator's reason (forward: ``fell``, ``stopped``); ``invalid`` (the point is not
a valid problem: the error names the field and value); ``failed`` (the evaluator raised);
``crashed`` (the worker process died on it, even when it ran alone).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import os
import pickle
import signal
import socket
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as _wait_futures
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .. import accounting
from ..errors import InputError
from ..kinds.base import PointEvaluator
from ..kinds.registry import KINDS
from ..problem_file.load import parse_problem
from ..runfolder import to_jsonable
from .catalogue import Catalogue, PointRecord
from .spec import Point, ScaledProblem, apply_overrides, expand_points

__all__ = ["StudyProgress", "StudyRun", "evaluate_points", "default_evaluators", "run_points"]


@dataclass(frozen=True)
class _PointResult:
    record: PointRecord
    trajectories: Mapping[str, np.ndarray] | None
    # What the point cost in its worker, by accounting category (accounting.since): added to
    # the coordinator's ledger, which alone is written at exit. None for a crashed point.
    ledger: Mapping[str, Mapping[str, float]] | None = None


def evaluate_points(
    evaluator: PointEvaluator,
    raw: Mapping[str, Any],
    file: str,
    paths: Sequence[str],
    points: Sequence[tuple[int, tuple[Any, ...]]],
    save_trajectories: bool = False,
) -> list[_PointResult]:
    """Evaluate a chunk of points (runs in a worker); every point gives a record, never an exception.

    Each point is ``raw`` with its overrides, validated by :func:`rspopt.problem_file.load.parse_problem`
    (an :class:`InputError` makes it ``invalid``) and then evaluated (an exception makes it
    ``failed``, with the exception's type and message). Each result carries the point's
    accounting (:func:`rspopt.accounting.since`), for the coordinator's ledger.
    """
    worker = f"{socket.gethostname()}:{os.getpid()}"
    out = []
    for pid, values in points:
        t0 = time.perf_counter()
        before = accounting.ledger()
        params = dict(zip(paths, values))
        trajs = None
        try:
            study = parse_problem(apply_overrides(raw, params), file=file)
        except InputError as err:
            rec = PointRecord(pid, params, "invalid", None, {}, err.one_line(), time.perf_counter() - t0, worker)
        else:
            try:
                outcome = evaluator(study, trajectories=save_trajectories)
            except Exception as err:  # a point's failure is that point's result, not the study's
                rec = PointRecord(pid, params, "failed", None, {}, f"{type(err).__name__}: {err}".splitlines()[0],
                                  time.perf_counter() - t0, worker)
            else:
                objective = outcome.objective
                if objective is not None and not math.isfinite(objective):
                    objective = None
                rec = PointRecord(pid, params, outcome.status, objective, to_jsonable(dict(outcome.figures)), None,
                                  time.perf_counter() - t0, worker)
                trajs = outcome.trajectories
        out.append(_PointResult(rec, trajs, accounting.since(before)))
    return out


def _merge_ledgers(results: Sequence[_PointResult], here: str) -> None:
    """Add the points' worker accounting to this process's ledger, except points evaluated here
    (a Dask worker thread in the coordinator's own process), which it holds already."""
    for r in results:
        if r.ledger is not None and r.record.worker != here:
            accounting.merge(r.ledger)


# --------------------------------------------------------------------------------------------
# Execution
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StudyProgress:
    """Progress of a running study, given to the progress callback after every chunk.

    Attributes
    ----------
    done:
        Points in the catalogue (including those found there on resume).
    total:
        Points of the study.
    not_ok:
        Points done whose status is not ``ok``.
    new:
        Points evaluated by this run.
    elapsed_s:
        Wall time of this run so far, s.
    """

    done: int
    total: int
    not_ok: int
    new: int
    elapsed_s: float

    @property
    def points_per_second(self) -> float:
        """Points evaluated by this run per second of wall time."""
        return self.new / self.elapsed_s if self.elapsed_s > 0 else 0.0

    def __str__(self) -> str:
        return (f"{self.done}/{self.total} points ({self.not_ok} not ok), "
                f"{self.points_per_second:.0f} points/s")


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_points` did.

    Attributes
    ----------
    total, resumed, evaluated:
        Points of the study, found in the catalogue at the start, evaluated now.
    workers:
        Worker processes used.
    backend:
        ``"process_pool"`` or the Dask scheduler address.
    wall_time_s:
        Wall time of this run, s.
    restarts:
        Times the process pool was restarted after a worker died.
    """

    total: int
    resumed: int
    evaluated: int
    workers: int
    backend: str
    wall_time_s: float
    restarts: int

    @property
    def points_per_second(self) -> float:
        """Points evaluated per second of wall time."""
        return self.evaluated / self.wall_time_s if self.wall_time_s > 0 else 0.0


_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with(parent_pid: int) -> None:
    """Initializer of a pool worker: it must not outlive the study that started it.

    A coordinator killed with SIGKILL cannot stop its workers, and an idle worker waits for work
    for ever. So each worker asks the kernel for a SIGKILL when its parent dies (Linux's
    ``PR_SET_PDEATHSIG``; elsewhere a thread polls the parent every second), and exits at once
    if the parent is already gone. Interrupts are the coordinator's: a worker ignores Ctrl-C
    (which the terminal sends to the whole group) and dies of SIGTERM, which the coordinator
    sends when it stops (:meth:`_ProcessPool.cancel`).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    libc = ctypes.util.find_library("c")
    armed = False
    if libc and os.uname().sysname == "Linux":
        armed = ctypes.CDLL(libc, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    if os.getppid() != parent_pid:  # the parent died before the request was in place
        os._exit(1)
    if not armed:
        def watch() -> None:
            while os.getppid() == parent_pid:
                time.sleep(1.0)
            os._exit(1)

        threading.Thread(target=watch, name="rspopt-parent-watch", daemon=True).start()


class _ProcessPool:
    """A local pool; a dead worker breaks it, so it can be restarted. Its workers die with the
    coordinator (:func:`_die_with`)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.name = "process_pool"
        self.generation = 0
        self._ex = self._new()

    def _new(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=self.workers, initializer=_die_with, initargs=(os.getpid(),))

    def submit(self, fn: Callable, *args: Any) -> Any:
        try:
            return self._ex.submit(fn, *args)
        except BrokenProcessPool:
            # A worker died after the last wait: this generation's futures report it as they are
            # collected; the new task goes to a fresh pool.
            self.restart()
            return self._ex.submit(fn, *args)

    def wait(self, futures: Sequence[Any]) -> set:
        return _wait_futures(futures, return_when=FIRST_COMPLETED).done

    def lost(self, exc: BaseException) -> bool:
        return isinstance(exc, BrokenProcessPool)

    def restart(self) -> None:
        self._ex.shutdown(wait=False, cancel_futures=True)
        self._ex = self._new()
        self.generation += 1

    def close(self) -> None:
        self._ex.shutdown(wait=True, cancel_futures=True)

    def cancel(self) -> None:
        """Stop now (the study was interrupted): the points being evaluated are lost anyway, and
        waiting for them would keep the user waiting for as long as a point takes."""
        # The executor keeps its workers in a private mapping; there is no public way to stop
        # a running task.
        procs = list(getattr(self._ex, "_processes", {}).values())
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
        self._ex.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.join(timeout=5)


def _probe() -> str:
    """Run on a Dask worker: importing this module there is what a point needs."""
    return parse_problem.__module__


class _DaskPool:
    """A Dask distributed cluster reached through its scheduler (it reschedules lost tasks itself).

    Its workers are the cluster's, not this process's children: they serve other clients too
    and must outlive a coordinator that dies. When one does (even by SIGKILL), the scheduler
    sees its connection close and forgets its tasks; a point already running finishes and is
    dropped. A LocalCluster started in the coordinator's own process is its child, and Dask's
    nanny kills those workers when their parent goes (``tests/test_scale.py`` checks both).
    """

    def __init__(self, address: str) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise InputError("a scheduler address needs dask.distributed (pip install 'dask[distributed]')",
                             field="scheduler", value=address) from None
        try:
            self.client = Client(address, timeout="20s")
        except (OSError, TimeoutError, ValueError) as err:
            raise InputError(f"cannot reach the Dask scheduler ({err})", field="scheduler", value=address) from None
        self.workers = max(1, sum(self.client.nthreads().values()))
        self.name = address
        self.generation = 0
        # A cluster whose workers cannot import rspopt would fail every point, one by one.
        try:
            self.client.submit(_probe, pure=False).result(timeout=120)
        except Exception as err:
            self.client.close()
            raise InputError(f"the Dask workers cannot run rspopt ({type(err).__name__}: {err})".splitlines()[0],
                             field="scheduler", value=address) from None

    def submit(self, fn: Callable, *args: Any) -> Any:
        return self.client.submit(fn, *args, pure=False)

    def wait(self, futures: Sequence[Any]) -> set:
        from distributed import wait

        return set(wait(list(futures), return_when="FIRST_COMPLETED").done)

    def lost(self, exc: BaseException) -> bool:
        return False

    def restart(self) -> None:
        self.generation += 1

    def close(self) -> None:
        self.client.close()

    cancel = close


_ALONE = 2
"""Attempts after which a lost point is retried with nothing else running."""


def default_evaluators() -> dict[str, PointEvaluator]:
    """The point evaluator of every registered kind that has one."""
    return {name: kind.evaluate_point for name, kind in KINDS.items() if kind.evaluate_point is not None}


def _submit(pool: Any, queue: list, in_flight: dict, submit: Callable[[list[Point]], Any]) -> None:
    """Fill the pool: chunks normally, single points after a loss, a twice-lost point alone."""
    if any(a >= _ALONE for _, a, _ in in_flight.values()):
        return
    alone = [i for i, (_, a) in enumerate(queue) if a >= _ALONE]
    if alone:
        if not in_flight:
            chunk, attempts = queue.pop(alone[-1])
            fut = submit(chunk)  # first: a submit may restart the pool, which starts a generation
            in_flight[fut] = (chunk, attempts, pool.generation)
        return
    retrying = any(a > 0 for _, a in queue) or any(a > 0 for _, a, _ in in_flight.values())
    limit = pool.workers if retrying else 2 * pool.workers
    while queue and len(in_flight) < limit:
        chunk, attempts = queue.pop()
        fut = submit(chunk)
        in_flight[fut] = (chunk, attempts, pool.generation)


def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def run_points(
    problem: ScaledProblem,
    catalogue: Catalogue,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    chunk_size: int | None = None,
    progress: Callable[[StudyProgress], None] | None = None,
    evaluators: Mapping[str, PointEvaluator] | None = None,
    trajectory_dir: str | Path | None = None,
    progress_every_s: float = 1.0,
) -> StudyRun:
    """Evaluate the study's points that are not in the catalogue yet, committing as they arrive.

    Parameters
    ----------
    problem:
        The study.
    catalogue:
        Where points go (already holding those of an interrupted run).
    workers:
        Local worker processes (default: every core this process may use); ignored with a scheduler.
    scheduler:
        Address of a Dask scheduler (``"tcp://127.0.0.1:8786"``); default: a local process pool.
    chunk_size:
        Points per task (default: the study's, else about 8 tasks per worker, at most 64 points).
    progress:
        Called with a :class:`StudyProgress` after a committed chunk, at most every
        ``progress_every_s`` seconds (0: after every chunk), and after the last one.
    evaluators:
        Point evaluator of each kind (default: each registered kind's
        :attr:`rspopt.kinds.base.Kind.evaluate_point`).
    trajectory_dir:
        Where ``<id>.npz`` trajectories go when the study saves them.

    Notes
    -----
    A worker that dies (a segfault, the kernel's OOM killer) takes every unfinished task of the
    pool with it, but never a committed point. Its points are retried one per task; a point
    lost again is then retried alone, with nothing else running, and recorded as ``crashed``
    only if it kills its worker even so: the point that kills a worker takes only itself down.
    On Dask the scheduler first reruns a task whose worker died on other workers (its
    ``distributed.scheduler.allowed-failures``, 3 by default) and then raises ``KilledWorker``,
    which is handled the same way.

    Returns
    -------
    StudyRun
        Counts and timing of this run.
    """
    spec = problem.spec
    evaluator = (evaluators or default_evaluators()).get(problem.kind)
    if evaluator is None:
        raise InputError(f"no point evaluator for kind {problem.kind!r}", file=problem.file, field="kind")
    if scheduler is None:
        try:
            pickle.dumps(evaluator)
        except (pickle.PicklingError, AttributeError, TypeError) as err:
            raise TypeError(f"a point evaluator must be a module-level function ({err})") from None
    points = expand_points(spec)
    done_before = catalogue.done_ids()
    todo = [p for p in points if p.id not in done_before]
    counts = catalogue.counts()
    not_ok = sum(n for s, n in counts.items() if s != "ok")
    t0 = time.perf_counter()
    if not todo:
        return StudyRun(len(points), len(done_before), 0, 0, "none", 0.0, 0)
    pool: _ProcessPool | _DaskPool = _DaskPool(scheduler) if scheduler else _ProcessPool(workers or _default_workers())
    size = chunk_size or spec.chunk_size or max(1, min(64, len(todo) // (pool.workers * 8)))
    queue: list[tuple[list[Point], int]] = [(todo[i:i + size], 0) for i in range(0, len(todo), size)]
    queue.reverse()  # pop() from the end keeps the study's order
    in_flight: dict[Any, tuple[list[Point], int, int]] = {}
    new, last_report = 0, -math.inf
    raw = dict(problem.raw)
    traj_dir = Path(trajectory_dir) if trajectory_dir is not None else None
    here = f"{socket.gethostname()}:{os.getpid()}"
    try:
        while queue or in_flight:
            _submit(pool, queue, in_flight, lambda chunk: pool.submit(
                evaluate_points, evaluator, raw, problem.file, spec.paths, [(p.id, p.values) for p in chunk],
                spec.save_trajectories))
            for fut in pool.wait(list(in_flight)):
                chunk, attempts, generation = in_flight.pop(fut)
                try:
                    results = fut.result()
                except Exception as err:  # the task, not a point, failed: its worker was lost
                    if pool.lost(err) and generation == pool.generation:
                        pool.restart()
                    if attempts < _ALONE:
                        queue.extend(([p], attempts + 1) for p in chunk)
                        continue
                    results = [_PointResult(PointRecord(
                        p.id, dict(zip(spec.paths, p.values)), "crashed", None, {},
                        f"the worker died while evaluating this point alone ({type(err).__name__}: "
                        f"{err})".splitlines()[0]), None) for p in chunk]
                if traj_dir is not None:
                    for r in results:
                        if r.trajectories:
                            traj_dir.mkdir(parents=True, exist_ok=True)
                            np.savez_compressed(traj_dir / f"{r.record.id}.npz", **r.trajectories)
                catalogue.add(r.record for r in results)
                _merge_ledgers(results, here)
                new += len(results)
                not_ok += sum(r.record.status != "ok" for r in results)
                now = time.perf_counter()
                if progress is not None and (now - last_report >= progress_every_s or not (queue or in_flight)):
                    last_report = now
                    progress(StudyProgress(len(done_before) + new, len(points), not_ok, new, now - t0))
    except BaseException:
        pool.cancel()
        raise
    pool.close()
    # Every restart starts a generation, also those that a submit to a broken pool made.
    return StudyRun(len(points), len(done_before), new, pool.workers, pool.name, time.perf_counter() - t0,
                    pool.generation)


