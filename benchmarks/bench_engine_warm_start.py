"""Benchmark: the main job's muscle-engine design with and without multiplier warm starts, and
with either globalization of Ipopt's adaptive barrier on the solves that start without multipliers.

Run: ``.venv/bin/python benchmarks/bench_engine_warm_start.py [--problem problems/codesign_sprinter.toml]``

Issue 18's "fewer iterations": every warm solve of the engine stride NLP (calibration checks,
predictions, scans, robust scenarios) starts from the previous stride's ``x`` and multipliers
(:attr:`rspopt.gait.engine_stride.EngineStrideSettings.warm_start`). The baseline, in the same
run and on the same machine, starts from ``x`` alone. Both designs run serially, one after the
other (the main job puts the earlier models and the preload validation on the second core; this
measures the design alone). Prints the wall time, the solves and Ipopt iterations of each, their
ratio, and the largest relative difference between their numbers (they must agree: the warm start
changes the path, not the answer).

The third row is this stop's cold solves
(:attr:`~rspopt.gait.engine_stride.EngineStrideSettings.cold_globalization`,
``"never-monotone-mode"``) against the second row's Ipopt default (``"kkt-error"``), both with
the multiplier warm starts. A different path can end at another local optimum of this nonconvex
NLP, so the printed difference says whether it did.

Wall-clock numbers depend on the machine's load (2 shared cores): the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from rspopt.gait import engine_design
from rspopt.gait.engine_stride import EngineStrideNLP, EngineStrideSettings
from rspopt.problem_file import load


def _numbers(res) -> np.ndarray:
    """The design's answers, flat: calibration, predictions, tops, optimum, scans, robust blade."""
    out = [res.calibrated_value, *(c.solution.speed_m_per_s for c in res.cases),
           *(t.speed_m_per_s for t in res.tops.values()), res.optimum.speed_m_per_s, *res.optimum.blade,
           *(s.speed_m_per_s for _, s in res.damping_scan),
           *(s.speed_m_per_s for rows in res.stiffness_scan.values() for _, s in rows)]
    if res.robust is not None:
        out += [*res.robust.design.blade, res.robust.design.mean_speed_m_per_s]
    return np.array(out, dtype=float)


def _design(study, settings: EngineStrideSettings) -> tuple[float, int, int, np.ndarray]:
    """One serial design: wall time (s), solves, Ipopt iterations, its numbers."""
    nlp = EngineStrideNLP(settings)
    count = [0, 0]
    solve = nlp.solve

    def counted(*a, **k):
        r = solve(*a, **k)
        count[0] += 1
        count[1] += r.result.iterations
        return r

    nlp.solve = counted  # type: ignore[method-assign]  (this instance only)
    t0 = time.perf_counter()
    res = engine_design.design_with_engine(study.config, study.engine_limits, height_m=study.subject.height_m,
                                           design=study.engine_design, nlp=nlp, dampings_ns_per_m=study.dampings,
                                           sensitivities=study.sensitivities)
    return time.perf_counter() - t0, count[0], count[1], _numbers(res)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--problem", default="problems/codesign_sprinter.toml")
    args = ap.parse_args()
    study = load.load_problem(args.problem)
    print(f"load average {os.getloadavg()[0]:.2f}; {args.problem}, the muscle engine's design, serially")
    rows = {}
    default = "kkt-error"  # Ipopt's own adaptive_mu_globalization
    for label, settings in (("x only (baseline)", EngineStrideSettings(warm_start=False, cold_globalization=default)),
                            ("x and multipliers", EngineStrideSettings(cold_globalization=default)),
                            ("and never-monotone", EngineStrideSettings())):
        rows[label] = _design(study, settings)
        t, n, it, _ = rows[label]
        print(f"{label:<20} {t:7.1f} s  {n:3d} solves  {it:6d} Ipopt iterations", flush=True)
    (t0, _, i0, a), (t1, _, i1, b), (t2, _, i2, c) = rows.values()

    def differ(u: np.ndarray, v: np.ndarray) -> float:
        return float(np.max(np.abs(u - v) / np.maximum(np.abs(u), 1e-3)))

    print(f"ratio (multipliers / baseline): time {t1 / t0:.2f}, iterations {i1 / i0:.2f}; "
          f"largest relative difference of the numbers {differ(a, b):.1e} (target: <= 1e-6)")
    print(f"ratio (never-monotone cold solves / multipliers): time {t2 / t1:.2f}, iterations {i2 / i1:.2f}; "
          f"largest relative difference of the numbers {differ(b, c):.1e} (target: <= 1e-6)")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
