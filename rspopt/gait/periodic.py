"""Periodic gaits and steady-running blade co-design: the entry points.

``solve_periodic_gait`` finds a periodic stride; ``solve_codesign`` adds the blade's K and D as
decision variables; ``compare_blades`` solves the *same* NLP with K, D fixed to measured blades;
``multistart_codesign`` says whether the optimum is unique within bounds; ``identifiability``
reports the reduced Hessian and the active bounds at a solution. Each takes a
:class:`~rspopt.gait.transcription.GaitTranscription` to reuse (built on first use otherwise).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from ..params import Biped, paper_subject, table1_recording
from .problems import (
    BladeDesign,
    CodesignProblem,
    GaitObjective,
    PeriodicGaitProblem,
    TouchdownControl,
)
from .schedule import StrideSchedule
from .solution import GaitSolution
from .transcription import GaitTranscription, TranscriptionSettings

__all__ = [
    "codesign_sensitivity",
    "solve_periodic_gait",
    "solve_codesign",
    "BladeComparison",
    "compare_blades",
    "Identifiability",
    "identifiability",
    "MultistartResult",
    "multistart_codesign",
    "default_codesign_problem",
    "CodesignStudy",
    "codesign_study",
    "FlatOptimumWarning",
]


class FlatOptimumWarning(UserWarning):
    """The optimum is flat in some direction: the design is not identifiable there."""


def _nlp_for(problem: PeriodicGaitProblem, transcription: GaitTranscription | None,
             settings: TranscriptionSettings | None) -> GaitTranscription:
    if transcription is not None:
        return transcription
    return GaitTranscription(problem.schedule, settings)


def solve_periodic_gait(
    problem: PeriodicGaitProblem,
    *,
    transcription: GaitTranscription | None = None,
    settings: TranscriptionSettings | None = None,
    warm_start: GaitSolution | None = None,
) -> GaitSolution:
    """A periodic stride of ``problem`` (blade K, D as in its biped).

    With fixed control and the Table 1 parameters no periodic gait exists (the pre-compressed
    spring injects more energy than damping removes): the solution then has ``success=False``,
    Ipopt's status (typically ``Infeasible_Problem_Detected``) and names the violated family.

    Examples
    --------
    >>> from rspopt.params import Biped, table1_recording
    >>> rec = table1_recording("sprinter_1e90")
    >>> sol = solve_periodic_gait(PeriodicGaitProblem(Biped(66.5, rec.prosthetic, rec.intact)))
    >>> round(sol.speed_m_per_s, 2)
    7.11
    """
    return _nlp_for(problem, transcription, settings).solve(problem, warm_start=warm_start)


def solve_codesign(
    problem: CodesignProblem,
    *,
    transcription: GaitTranscription | None = None,
    settings: TranscriptionSettings | None = None,
    warm_start: GaitSolution | None = None,
    initial_guess: np.ndarray | None = None,
) -> GaitSolution:
    """The blade (K, D) and periodic gait that minimise the gait objective jointly."""
    nlp = _nlp_for(problem.gait, transcription, settings)
    return nlp.solve(problem.gait, design=problem.design, warm_start=warm_start, initial_guess=initial_guess)


@dataclass(frozen=True)
class BladeComparison:
    """The co-design optimum beside measured blades, all on the same objective.

    Attributes
    ----------
    optimum:
        The co-design solution.
    blades:
        ``{name: solution}`` of the same NLP with K, D fixed to each blade (no coupling);
        ``success=False`` where that blade cannot satisfy the constraints.
    """

    optimum: GaitSolution
    blades: Mapping[str, GaitSolution]

    def table(self) -> str:
        """Plain-text table: K, D, objective, status per row."""
        rows = [("co-design optimum", self.optimum)] + list(self.blades.items())
        out = [f"{'blade':<20} {'K N/m':>10} {'D Ns/m':>9} {'objective':>11} {'effort J/m':>11}  status"]
        for name, s in rows:
            obj = f"{s.objective:11.5f}" if s.success else f"{'--':>11}"
            eff = f"{s.effort_j_per_m:11.5f}" if s.success else f"{'--':>11}"
            out.append(f"{name:<20} {s.K:10.1f} {s.D:9.3f} {obj} {eff}  "
                       + ("ok" if s.success else f"infeasible: {s.worst_family or s.status}"))
        return "\n".join(out)


def compare_blades(
    problem: CodesignProblem,
    blades: Mapping[str, tuple[float, float]] | None = None,
    *,
    transcription: GaitTranscription | None = None,
    optimum: GaitSolution | None = None,
) -> BladeComparison:
    """Solve the co-design and the same NLP with K, D fixed to each blade in ``blades``.

    ``blades`` maps a name to ``(K N/m, D Ns/m)``; default: the measured Sprinter 1E90 and
    Xtreme of Table 1. Each fixed blade is warm-started from the optimum and, failing that,
    cold-started from the simulator.
    """
    if blades is None:
        blades = {rec: (table1_recording(rec).prosthetic.K, table1_recording(rec).prosthetic.D)
                  for rec in ("sprinter_1e90", "xtreme")}
    nlp = _nlp_for(problem.gait, transcription, None)
    opt = optimum or solve_codesign(problem, transcription=nlp)
    out: dict[str, GaitSolution] = {}
    for name, (K, D) in blades.items():
        gait = problem.gait.with_(biped=problem.gait.biped.with_blade(K=K, D=D))
        fixed = BladeDesign((K, K), (D, D), None)
        sol = nlp.solve(gait, design=fixed, warm_start=opt) if opt.success else None
        if sol is None or not sol.success:
            cold = nlp.solve(gait, design=fixed)
            sol = cold if (sol is None or cold.success or cold.constraint_violation < sol.constraint_violation) else sol
        out[name] = sol
    return BladeComparison(opt, out)


@dataclass(frozen=True)
class Identifiability:
    """Second-order picture of a solution.

    Attributes
    ----------
    reduced_hessian_eigenvalues:
        Eigenvalues of the Hessian of the Lagrangian on the null space of the active
        constraints and bounds (raw scaled variables), ascending. All clearly positive: a strict,
        locally unique minimum.
    active_bounds:
        Names of the design and control variables at a bound (``"K:prosthetic@upper"``).
    active_constraints:
        Inequality families with an active row.
    degrees_of_freedom:
        Dimension of that null space.
    flat:
        True when the smallest eigenvalue is below ``rtol`` times the largest (or negative).
    """

    reduced_hessian_eigenvalues: np.ndarray
    active_bounds: tuple[str, ...]
    active_constraints: tuple[str, ...]
    degrees_of_freedom: int
    flat: bool


def identifiability(
    solution: GaitSolution,
    problem: PeriodicGaitProblem,
    *,
    transcription: GaitTranscription,
    design: BladeDesign | None = None,
    rtol: float = 1e-8,
    warn: bool = True,
) -> Identifiability:
    """Reduced-Hessian eigenvalues and active sets at ``solution``; warns when flat.

    Parameters
    ----------
    rtol:
        Relative threshold below which an eigenvalue counts as flat.
    warn:
        Emit :class:`FlatOptimumWarning` when the optimum is flat.
    """
    nlp = transcription
    # The stride solvers' own Hessian (upper triangle) and Jacobian: nothing differentiated again.
    fns = nlp.derivative_functions()
    pv = nlp.parameters(problem, design)
    gval, J = fns["jac_g"](solution.x, pv)
    H_upper = np.array(ca.densify(fns["hess_lag"](solution.x, pv, 1.0, solution.lam_g)))
    H = H_upper + np.triu(H_upper, 1).T
    J, gval = np.array(ca.densify(J)), np.array(gval).ravel()
    lbx, ubx, lbg, ubg = nlp.bounds(problem, design)
    tol = 1e-7
    rows, act_fam = [], set()
    for family, sl in nlp.constraint_rows():
        for r in range(sl.start, sl.stop):
            eq = lbg[r] == ubg[r]
            at = (abs(gval[r] - lbg[r]) < tol or abs(gval[r] - ubg[r]) < tol)
            if eq or (at and abs(solution.lam_g[r]) > 1e-10):
                rows.append(J[r])
                if not eq:
                    act_fam.add(family)
    names = {}
    for name, sl in nlp.variable_slices().items():
        for k in range(sl.start, sl.stop):
            names[k] = name
    act_b = []
    n_x = J.shape[1]
    for k in range(n_x):
        fixed = lbx[k] == ubx[k]
        at_lo = abs(solution.x[k] - lbx[k]) < 1e-7
        at_hi = abs(solution.x[k] - ubx[k]) < 1e-7
        if fixed or at_lo or at_hi:
            e = np.zeros(n_x)
            e[k] = 1.0
            rows.append(e)
            if not fixed and not names[k].startswith("S:"):
                act_b.append(f"{names[k]}@{'lower' if at_lo else 'upper'}")
    A = np.array(rows) if rows else np.zeros((0, n_x))
    _, sv, vt = np.linalg.svd(A)
    rank = int((sv > 1e-9 * max(sv.max(initial=1.0), 1.0)).sum())
    Z = vt[rank:].T
    eig = np.linalg.eigvalsh(Z.T @ H @ Z) if Z.shape[1] else np.zeros(0)
    flat = bool(eig.size and (eig[0] <= rtol * max(abs(eig[-1]), 1.0)))
    if flat and warn:
        warnings.warn(f"flat optimum: smallest reduced-Hessian eigenvalue {eig[0]:.3g} "
                      f"(largest {eig[-1]:.3g}); the design is not identifiable in that direction",
                      FlatOptimumWarning, stacklevel=2)
    return Identifiability(eig, tuple(act_b), tuple(sorted(act_fam)), int(Z.shape[1]), flat)


@dataclass(frozen=True)
class MultistartResult:
    """Co-design solved from several initial blades.

    Attributes
    ----------
    solutions:
        One solution per start.
    starts:
        ``(K, D)`` initial guesses.
    best:
        The successful solution with the lowest objective (``None`` if none succeeded).
    unique:
        True when every successful start reached the same optimum (objective to ``rtol`` and
        K, D to ``rtol`` relative) and at least two succeeded.
    spread:
        Largest relative difference in (objective, K, D) among successful starts.
    """

    solutions: tuple[GaitSolution, ...]
    starts: tuple[tuple[float, float], ...]
    best: GaitSolution | None
    unique: bool
    spread: tuple[float, float, float]


def multistart_codesign(
    problem: CodesignProblem,
    *,
    n_starts: int = 5,
    transcription: GaitTranscription | None = None,
    rtol: float = 1e-5,
) -> MultistartResult:
    """Solve the co-design from ``n_starts`` blades spread over the K (and D) bounds.

    Starts are evenly spaced in K between 10 % and 90 % of the bound range (D alike, or on the
    loss-factor curve when coupled); each gait guess comes from the forward simulator.
    """
    nlp = _nlp_for(problem.gait, transcription, None)
    (k_lo, k_hi), (d_lo, d_hi) = problem.design.stiffness_bounds_n_per_m, problem.design.damping_bounds_ns_per_m
    fr = np.linspace(0.1, 0.9, n_starts)
    m = problem.gait.biped.mass_kg
    starts = []
    for i, f in enumerate(fr):
        K = k_lo + f * (k_hi - k_lo)
        if problem.design.loss_factor is not None:
            D = problem.design.loss_factor * math.sqrt(K * m)
        else:
            D = d_lo + fr[(i + n_starts // 2) % n_starts] * (d_hi - d_lo)
        starts.append((float(K), float(D)))
    sols = []
    for K, D in starts:
        gait = problem.gait.with_(biped=problem.gait.biped.with_blade(K=K, D=D))
        sols.append(nlp.solve(problem.gait, design=problem.design, initial_guess=nlp.initial_guess(gait)))
    ok = [s for s in sols if s.success]
    best = min(ok, key=lambda s: s.objective) if ok else None
    spread = (math.nan, math.nan, math.nan)
    unique = False
    if best is not None:
        def rel(a: float, b: float) -> float:
            return abs(a - b) / max(abs(b), 1e-12)
        spread = tuple(max(rel(getattr(s, a), getattr(best, a)) for s in ok) for a in ("objective", "K", "D"))
        unique = len(ok) >= 2 and max(spread) <= rtol
    return MultistartResult(tuple(sols), tuple(starts), best, unique, spread)  # type: ignore[arg-type]


def default_codesign_problem(*, speed_m_per_s: float = 7.11, loss_factor: float | None = None) -> CodesignProblem:
    """The shipped co-design: the Table 1 Sprinter subject, a blade for steady running at 7.11 m/s.

    * Subject: 66.5 kg; intact leg and blade rest length from the Sprinter 1E90 recording.
    * Gait: periodic two-step stride (prosthetic stance, flight, intact stance, flight), touchdown
      height in [0.80, 1.06] m and angle in [1.10, 1.50] rad free per leg, stance times in
      [0.10, 0.30] s and flights in [0.10, 0.50] s (sprint-like contact and flight times).
    * Design: K in [8, 40] kN/m; D coupled to K by the Sprinter blade's own loss factor
      ``eta = D / sqrt(K m) = 8.77 / sqrt(16900 * 66.5)`` (a carbon-fibre material constant).
    * Liftoff at least 1 mm above the next leg's touchdown height (``liftoff_clearance_m``), so
      the optimum stays on the smooth side of the paper's touchdown rule.
    * Objective: effort per metre (J/m). The contact-time floor and the liftoff clearance make
      the trade-off: a stiffer blade shortens stance (less energy lost per step) until the
      contact-time floor forces longer, costlier steps; the optimum is interior in K
      (about 23.9 kN/m, D about 10.4 Ns/m), unique in a multi-start, with a positive reduced
      Hessian.
    """
    rec = table1_recording("sprinter_1e90")
    m = paper_subject().mass_kg
    eta = loss_factor if loss_factor is not None else rec.prosthetic.D / math.sqrt(rec.prosthetic.K * m)
    schedule = StrideSchedule.biped(stance_bounds_s=(0.10, 0.30), flight_bounds_s=(0.10, 0.50))
    gait = PeriodicGaitProblem(
        Biped(m, rec.prosthetic, rec.intact),
        schedule=schedule,
        speed_m_per_s=speed_m_per_s,
        control=TouchdownControl(free=True, height_bounds_m=(0.80, 1.06), angle_bounds_rad=(1.10, 1.50)),
        objective=GaitObjective(effort_weight=1.0),
        liftoff_clearance_m=1e-3,
    )
    return CodesignProblem(gait, BladeDesign((8.0e3, 4.0e4), (0.0, 200.0), eta))



@dataclass(frozen=True)
class CodesignStudy:
    """Everything a co-design report needs, from one call.

    Attributes
    ----------
    comparison:
        The optimum beside the measured blades on the same objective.
    identifiability:
        Reduced Hessian and active sets at the optimum (``None`` if the solve failed).
    multistart:
        The multi-start check of uniqueness (``None`` when ``n_starts < 2``).
    """

    comparison: BladeComparison
    identifiability: Identifiability | None
    multistart: MultistartResult | None

    @property
    def optimum(self) -> GaitSolution:
        """The co-design solution."""
        return self.comparison.optimum

    def summary(self) -> str:
        """Lines for a terminal or a report."""
        lines = [self.optimum.summary(), self.comparison.table()]
        if self.identifiability is not None:
            idf = self.identifiability
            lines.append(f"reduced Hessian eigenvalues {np.array2string(idf.reduced_hessian_eigenvalues, precision=4)} "
                         f"({idf.degrees_of_freedom} free directions){' FLAT' if idf.flat else ''}; active bounds: "
                         f"{', '.join(idf.active_bounds) or 'none'}; active constraints: {', '.join(idf.active_constraints) or 'none'}")
        if self.multistart is not None:
            ms = self.multistart
            ok = sum(s.success for s in ms.solutions)
            lines.append(f"multi-start: {ok}/{len(ms.solutions)} converged, "
                         f"{'unique optimum' if ms.unique else 'NOT unique'} (spread objective {ms.spread[0]:.1e}, "
                         f"K {ms.spread[1]:.1e}, D {ms.spread[2]:.1e})")
        return "\n".join(lines)


# Parameters of the gait NLP whose sensitivities a report shows, by their names in the NLP.
_SENSITIVITY_PARAMETERS = {
    "mass_kg": "m",
    "loss_factor": "eta",
    "prosthetic_L0_m": "L0:prosthetic",
    "intact_L0_m": "L0:intact",
}


def codesign_sensitivity(
    problem: CodesignProblem,
    solution: GaitSolution,
    *,
    transcription: GaitTranscription,
) -> dict[str, dict[str, float]]:
    """Derivatives of a co-design optimum: objective, K* and D* per unit of a problem parameter.

    From the KKT system at the solution (:func:`rspopt.gait.sensitivity.optimum_sensitivity`),
    for the body mass, the loss factor, both rest lengths and the intact leg's stiffness (a
    variable fixed by its bounds, so its sensitivity is that of the bound). Returns
    ``{name: {"objective": d f*/dp, "K": d K*/dp (N/m per unit), "D": d D*/dp (N s/m per unit)}}``.
    """
    from .sensitivity import ParametricNLP, ParametricSolver, optimum_sensitivity

    solution.require_success()
    nlp_sym = transcription.nlp
    nlp = ParametricNLP(nlp_sym["x"], nlp_sym["p"], nlp_sym["f"], nlp_sym["g"],
                        *transcription.bounds(problem.gait, problem.design), x0=solution.x)
    p0 = transcription.parameters(problem.gait, problem.design)
    # Re-solve tightly from the optimum so the KKT system holds to high accuracy, with the stride
    # solvers' own derivative functions (none generated again).
    derivs = transcription.sensitivity_derivatives()
    tight = ParametricSolver(nlp, warm_start=True, derivatives=derivs).solve(
        p0, x0=solution.x, lam_g0=solution.lam_g, lam_x0=solution.lam_x).require_success()
    xs = transcription.variable_slices()
    scales = transcription.variable_scales()
    k, d, k_int = xs["K:prosthetic"].start, xs["D:prosthetic"].start, xs["K:intact"].start
    sens = optimum_sensitivity(nlp, tight, bounds=[("x", k_int)], derivatives=derivs)
    p_slices = transcription.parameter_slices()
    out = {}
    for name, p_name in _SENSITIVITY_PARAMETERS.items():
        if p_name not in p_slices:
            continue
        i = p_slices[p_name].start
        out[name] = {"objective": float(sens.df_dp[i]),
                     "K": float(sens.dx_dp[k, i] * scales["K:prosthetic"]),
                     "D": float(sens.dx_dp[d, i] * scales["D:prosthetic"])}
    # The intact K is a variable held by equal bounds (raw units): moving both moves the value.
    k_scale = scales["K:intact"]
    out["intact_K_n_per_m"] = {"objective": float(sens.df_dbound_x[k_int] / k_scale),
                               "K": float(sens.dx_dbounds[k, 0] * scales["K:prosthetic"] / k_scale),
                               "D": float(sens.dx_dbounds[d, 0] * scales["D:prosthetic"] / k_scale)}
    return out


def codesign_study(
    problem: CodesignProblem,
    *,
    n_starts: int = 5,
    blades: Mapping[str, tuple[float, float]] | None = None,
    transcription: GaitTranscription | None = None,
) -> CodesignStudy:
    """Solve a co-design, compare with the measured blades, check identifiability and uniqueness.

    The entry point for a problem file: ``problem`` is plain frozen configuration.
    """
    nlp = _nlp_for(problem.gait, transcription, None)
    comparison = compare_blades(problem, blades, transcription=nlp)
    idf = None
    if comparison.optimum.success:
        idf = identifiability(comparison.optimum, problem.gait, transcription=nlp, design=problem.design)
    ms = multistart_codesign(problem, n_starts=n_starts, transcription=nlp) if n_starts >= 2 else None
    return CodesignStudy(comparison, idf, ms)
