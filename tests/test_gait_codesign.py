"""Steady-running blade co-design: interior unique optimum, better than the measured blades."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from rspopt.gait.periodic import (
    FlatOptimumWarning,
    compare_blades,
    default_codesign_problem,
    identifiability,
    multistart_codesign,
    solve_codesign,
)
from rspopt.gait.problems import BladeDesign, CodesignProblem, GaitLimits, GaitObjective
from rspopt.gait.transcription import GaitTranscription


@pytest.fixture(scope="module")
def problem() -> CodesignProblem:
    return default_codesign_problem()


@pytest.fixture(scope="module")
def nlp(problem) -> GaitTranscription:
    return GaitTranscription(problem.gait.schedule)


@pytest.fixture(scope="module")
def comparison(problem, nlp):
    return compare_blades(problem, transcription=nlp)


@pytest.mark.slow  # about 4 s
def test_optimum_is_interior_and_repeats_in_the_simulator(problem, comparison) -> None:
    opt = comparison.optimum.require_success()
    k_lo, k_hi = problem.design.stiffness_bounds_n_per_m
    assert k_lo * 1.05 < opt.K < k_hi * 0.95
    assert opt.D == pytest.approx(problem.design.loss_factor * math.sqrt(opt.K * problem.gait.biped.mass_kg), rel=1e-7)
    assert np.max(np.abs(opt.periodicity_error())) < 1e-6


def test_optimum_beats_every_feasible_measured_blade(comparison) -> None:
    opt = comparison.optimum
    assert set(comparison.blades) == {"sprinter_1e90", "xtreme"}
    feasible = [s for s in comparison.blades.values() if s.success]
    assert feasible, comparison.table()
    for s in feasible:
        assert opt.objective <= s.objective + 1e-9
    for s in comparison.blades.values():
        if not s.success:
            assert s.worst_family and "infeasible" in comparison.table()


def test_optimum_is_unique_and_identifiable(problem, nlp, comparison) -> None:
    ms = multistart_codesign(problem, n_starts=4, transcription=nlp)
    assert ms.unique, ms.spread
    assert ms.best.K == pytest.approx(comparison.optimum.K, rel=1e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FlatOptimumWarning)
        idf = identifiability(comparison.optimum, problem.gait, transcription=nlp, design=problem.design)
    assert idf.degrees_of_freedom >= 1 and not idf.flat
    assert np.all(idf.reduced_hessian_eigenvalues > 0)
    assert not any(b.startswith(("K:", "D:")) for b in idf.active_bounds)


def test_flat_optimum_is_flagged(problem, nlp) -> None:
    # Nothing to minimise and K, D both free: every feasible blade is "optimal" (a continuum of
    # gaits at zero cost); the identifiability check must say so rather than stay silent.
    free = CodesignProblem(problem.gait.with_(objective=GaitObjective(effort_weight=0.0)),
                           BladeDesign(problem.design.stiffness_bounds_n_per_m, (0.0, 200.0), None))
    sol = solve_codesign(free, transcription=nlp).require_success()
    with pytest.warns(FlatOptimumWarning):
        idf = identifiability(sol, free.gait, transcription=nlp, design=free.design)
    assert idf.flat


def test_contradictory_limit_is_reported_not_returned(problem, nlp) -> None:
    # A peak-force limit below body weight (652 N) cannot carry the runner.
    bad = CodesignProblem(problem.gait.with_(limits=GaitLimits(peak_force_n=500.0)), problem.design)
    sol = solve_codesign(bad, transcription=nlp)
    assert not sol.success and sol.status != "Solve_Succeeded"
    assert sol.worst_family and sol.worst_family in sol.message


def test_codesign_continuation_over_speed(problem, nlp, comparison) -> None:
    from rspopt.gait.stability import continuation

    speeds = [6.9, 7.0, 7.11, 7.2]
    res = continuation(lambda v: problem.gait.with_(speed_m_per_s=v), speeds, transcription=nlp, design=problem.design)
    assert res.all_succeeded
    K = [s.K for s in res.solutions]
    assert all(a > b for a, b in zip(K, K[1:]))  # faster running wants a softer blade here
    assert K[2] == pytest.approx(comparison.optimum.K, rel=1e-6)  # the warm-started branch is the optimum
