"""Benchmark: a 10,000-point K x D x subject-mass forward study on 2 cores, process pool vs Dask.

Run: ``python benchmarks/bench_scale.py [--points-k 25 --points-d 20 --points-m 20]``. The base
problem is ``problems/paper_forward.toml`` with its first blade only (each point is one 100 m
sprint); the study is 25 K x 20 D x 20 masses. It runs on a local 2-process pool, then on a
2-worker Dask ``LocalCluster`` on loopback, both through :func:`rspopt.study.run.solve_study` (run
folder, catalogue and all); the two catalogues must agree point by point. An in-process serial
evaluation of a slice gives the per-point cost without any parallel machinery, for reference.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import tomllib
from pathlib import Path

from rspopt.kinds import forward
from rspopt.problem_file import load
from rspopt.study import executor
from rspopt.study import spec as study_spec
from rspopt.study.catalogue import read_points
from rspopt.study.run import solve_study

REPO = Path(__file__).resolve().parents[1]


def _study(nk: int, nd: int, nm: int) -> study_spec.ScaledProblem:
    raw = tomllib.loads((REPO / "problems" / "paper_forward.toml").read_text())
    raw.pop("grid", None)
    raw.pop("stiffness_scales", None)
    raw["name"] = "bench_scale"
    raw["blades"] = raw["blades"][:1]
    raw["study"] = {"method": "grid", "parameters": [
        {"path": "blades[0].K", "min": 1.0e4, "max": 3.0e4, "n": nk},
        {"path": "blades[0].D", "min": 0.0, "max": 600.0, "n": nd},
        {"path": "subject.mass_kg", "min": 55.0, "max": 85.0, "n": nm},
    ]}
    return load.parse_scaled(raw, file=REPO / "problems" / "paper_forward.toml")


def _key(records):
    return [(r.id, r.parameters, r.status, r.objective, r.figures, r.error) for r in records]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points-k", type=int, default=25)
    ap.add_argument("--points-d", type=int, default=20)
    ap.add_argument("--points-m", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    load_before = os.getloadavg()
    problem = _study(args.points_k, args.points_d, args.points_m)
    n = problem.spec.n_points
    points = study_spec.expand_points(problem.spec)

    # Serial reference: 500 points in this process (compiled code warm).
    executor.evaluate_points(forward.evaluate_point, problem.raw, problem.file, problem.spec.paths, [(0, points[0].values)])
    sl = [(p.id, p.values) for p in points[:: max(1, n // 500)]]
    t0 = time.perf_counter()
    executor.evaluate_points(forward.evaluate_point, problem.raw, problem.file, problem.spec.paths, sl)
    serial_per_point = (time.perf_counter() - t0) / len(sl)

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        pool_summary, pool_run = solve_study(problem, results_dir=Path(tmp) / "pool", workers=args.workers)
        t_pool = time.perf_counter() - t0

        from distributed import LocalCluster

        t0 = time.perf_counter()
        with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=":0") as cluster:
            t_cluster = time.perf_counter() - t0
            t1 = time.perf_counter()
            dask_summary, dask_run = solve_study(problem, results_dir=Path(tmp) / "dask",
                                                 scheduler=cluster.scheduler_address)
            t_dask = time.perf_counter() - t1
        a, b = read_points(pool_run / "catalogue.sqlite"), read_points(dask_run / "catalogue.sqlite")
        identical = _key(a) == _key(b)

    print(f"study: {n} points = {args.points_k} K x {args.points_d} D x {args.points_m} masses, "
          f"one 100 m forward sprint each; counts {pool_summary.counts}")
    print(f"serial, in process      : {serial_per_point * 1e3:.3f} ms/point "
          f"({1 / serial_per_point:.0f} points/s, {len(sl)} points)")
    print(f"process pool, {args.workers} workers : {t_pool:.2f} s wall (run folder included), "
          f"{n / t_pool:.0f} points/s; evaluation loop {pool_summary.points_per_second:.0f} points/s")
    print(f"Dask LocalCluster, {args.workers} w: {t_dask:.2f} s wall (+ {t_cluster:.2f} s cluster start), "
          f"{n / t_dask:.0f} points/s; evaluation loop {dask_summary.points_per_second:.0f} points/s")
    print(f"Dask / pool wall time   : {t_dask / t_pool:.2f}")
    print(f"pool speed-up over serial: {serial_per_point * n / t_pool:.2f}x on {args.workers} workers")
    print(f"identical catalogues    : {identical} ({len(a)} vs {len(b)} points)")
    # Other work on the machine slows both runs unevenly: the 1-minute load says how busy it was.
    print(f"load average (1 min)    : {load_before[0]:.2f} before, {os.getloadavg()[0]:.2f} after "
          f"on {os.cpu_count()} cores")
    if not identical:
        raise SystemExit("the process pool and Dask catalogues differ")


if __name__ == "__main__":
    main()
