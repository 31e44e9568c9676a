"""Periodic gaits of the multiple-shooting NLP, checked against the forward simulator."""

from __future__ import annotations

import numpy as np
import pytest

from rspopt.errors import InputError, SolverFailure
from rspopt.gait.periodic import solve_periodic_gait
from rspopt.gait.problems import GaitObjective, PeriodicGaitProblem, TouchdownControl
from rspopt.gait.schedule import Phase, StrideSchedule
from rspopt.gait.transcription import GaitTranscription
from rspopt.params import Biped, table1_recording

SCHEDULE = StrideSchedule.biped(stance_bounds_s=(0.10, 0.30), flight_bounds_s=(0.10, 0.50))


@pytest.fixture(scope="module")
def sprinter() -> Biped:
    """The Table 1 subject (Sprinter recording) wearing the Xtreme blade's K, D."""
    rec = table1_recording("sprinter_1e90")
    xt = table1_recording("xtreme").prosthetic
    return Biped(66.5, rec.prosthetic, rec.intact).with_blade(K=xt.K, D=xt.D)


@pytest.fixture(scope="module")
def nlp() -> GaitTranscription:
    return GaitTranscription(SCHEDULE)


def test_schedule_constructors() -> None:
    assert [p.leg for p in StrideSchedule.biped().phases] == ["prosthetic", None, "intact", None]
    assert StrideSchedule.biped(first_leg="intact").first_leg == "intact"
    assert StrideSchedule.biped(n_strides=2).n_steps == 4
    assert [p.kind for p in StrideSchedule.one_leg().phases] == ["stance", "flight"]
    with pytest.raises(InputError, match="alternate"):
        StrideSchedule((Phase.flight(), Phase.stance("intact")))
    with pytest.raises(InputError, match="max_duration_s"):
        Phase.stance("intact", min_duration_s=0.3, max_duration_s=0.2)


def test_control_free_gait_repeats_in_the_simulator(sprinter, nlp) -> None:
    problem = PeriodicGaitProblem(sprinter, schedule=SCHEDULE, speed_m_per_s=7.11,
                                  objective=GaitObjective(effort_weight=1.0, control_weight=0.01))
    sol = solve_periodic_gait(problem, transcription=nlp).require_success()
    assert sol.speed_m_per_s == pytest.approx(7.11, abs=1e-8)
    err = sol.periodicity_error()
    assert np.max(np.abs(err[:2])) < 1e-6  # m
    assert np.max(np.abs(err[2:])) < 1e-6  # m/s
    # Effort is the touchdown elastic energy, and in a periodic gait it pays for the losses.
    e = sum(0.5 * sprinter.leg(l).K * sol.legs[l].touchdown_compression_m ** 2 for l in ("prosthetic", "intact"))
    assert sol.effort_j == pytest.approx(e, rel=1e-9)
    assert sol.effort_j > 0
    # A warm start from the solution converges at once to the same gait.
    again = solve_periodic_gait(problem, transcription=nlp, warm_start=sol).require_success()
    assert again.iterations <= 10
    assert again.objective == pytest.approx(sol.objective, rel=1e-7)


def test_fixed_paper_control_has_no_periodic_gait(nlp) -> None:
    # Table 1 control: the pre-compressed spring injects more energy than damping removes.
    rec = table1_recording("sprinter_1e90")
    problem = PeriodicGaitProblem(Biped(66.5, rec.prosthetic, rec.intact), schedule=SCHEDULE, speed_m_per_s=None,
                                  control=TouchdownControl(free=False), objective=GaitObjective(effort_weight=0.0))
    sol = solve_periodic_gait(problem, transcription=nlp)
    assert not sol.success
    assert sol.worst_family != ""
    assert sol.worst_family in sol.message
    with pytest.raises(SolverFailure) as err:
        sol.require_success()
    assert err.value.status == sol.status


def test_intact_first_schedule(sprinter) -> None:
    sch = StrideSchedule.biped(first_leg="intact", stance_bounds_s=(0.10, 0.30), flight_bounds_s=(0.10, 0.50))
    problem = PeriodicGaitProblem(sprinter, schedule=sch, speed_m_per_s=7.0,
                                  objective=GaitObjective(effort_weight=1.0, control_weight=0.01))
    sol = solve_periodic_gait(problem).require_success()
    assert sol.phases[0].leg == "intact"
    err = sol.periodicity_error()
    assert np.max(np.abs(err)) < 1e-6


def test_per_leg_control_bounds_hold(sprinter, nlp) -> None:
    control = TouchdownControl(intact_angle_bounds_rad=(1.30, 1.32))
    problem = PeriodicGaitProblem(sprinter, schedule=SCHEDULE, control=control)
    sol = solve_periodic_gait(problem, transcription=nlp)
    if sol.success:
        assert 1.30 - 1e-9 <= sol.legs["intact"].theta0 <= 1.32 + 1e-9
        assert np.max(np.abs(sol.periodicity_error())) < 1e-6
    else:
        assert sol.worst_family
    with pytest.raises(InputError, match="intact_angle_bounds_rad"):
        TouchdownControl(intact_angle_bounds_rad=(1.3, 1.6))


def test_schedule_mismatch_is_an_input_error(sprinter, nlp) -> None:
    with pytest.raises(InputError, match="schedule"):
        nlp.solve(PeriodicGaitProblem(sprinter))


def test_two_strides_repeat_after_four_steps(sprinter) -> None:
    sch = StrideSchedule.biped(n_strides=2, stance_bounds_s=(0.10, 0.30), flight_bounds_s=(0.10, 0.50))
    problem = PeriodicGaitProblem(sprinter, schedule=sch, objective=GaitObjective(effort_weight=1.0))
    sol = solve_periodic_gait(problem).require_success()
    assert [p.leg for p in sol.phases if p.kind == "stance"] == ["prosthetic", "intact"] * 2
    assert np.max(np.abs(sol.periodicity_error())) < 1e-6
