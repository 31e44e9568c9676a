"""The athlete's limits (issue 11): physics of the limited stride, its calibration, the race.

Oracles: the forward simulator re-runs every returned gait; the co-design NLP without limits is
the minimum-effort NLP of before; limits hold at every RK4 step and on the simulator's finer
grid; KKT sensitivities against central differences; doubling the swing time lowers top speed.
"""

from __future__ import annotations

import numpy as np
import pytest

from rspopt.gait.athlete import AthleteLimits, fatigue_capacity
from rspopt.gait.periodic import default_codesign_problem, solve_codesign
from rspopt.gait.problems import BladeDesign
from rspopt.gait.race import RaceNLP, RaceProblem, RaceSettings, solve_race
from rspopt.gait.topspeed import (
    AthleteStrideNLP,
    artificial_bounds,
    calibrate,
    codesign_top_speed,
    limit_sensitivity,
    robust_codesign,
    stride_ladder,
    top_speed,
)
from rspopt.gait.transcription import GaitTranscription
from rspopt.params import GRAVITY_M_PER_S2, Biped
from rspopt.slip.simulate import InitialState, SimulationSettings, simulate_sprint

WEIGHT = 66.5 * GRAVITY_M_PER_S2


@pytest.fixture(scope="module")
def nlp() -> AthleteStrideNLP:
    return AthleteStrideNLP()


@pytest.fixture(scope="module")
def calibrated(sprinter, nlp):
    """The Table 1 athlete calibrated on the Sprinter 1E90's measured 7.11 m/s."""
    return calibrate(sprinter, AthleteLimits(), 7.11, nlp=nlp)


def test_without_limits_the_athlete_nlp_is_the_minimum_effort_codesign():
    """Limits far away (none given), the athlete transcription solves the co-design of before."""
    prob = default_codesign_problem()
    plain = solve_codesign(prob).require_success()
    athlete_nlp = GaitTranscription(prob.gait.schedule, athlete=True)
    with_rows = athlete_nlp.solve(prob.gait, design=prob.design).require_success()
    assert with_rows.objective == pytest.approx(plain.objective, rel=1e-7)
    assert with_rows.K == pytest.approx(plain.K, rel=1e-6)
    assert with_rows.D == pytest.approx(plain.D, rel=1e-6)


@pytest.mark.slow  # about 2 s
def test_calibration_reproduces_the_measured_speed(calibrated):
    assert calibrated.success
    assert abs(calibrated.speed_error_m_per_s) < 1e-6
    F = calibrated.athlete.intact_force_limit_n
    assert 2.0 * WEIGHT < F < 8.0 * WEIGHT
    # At the calibrated optimum the prosthetic leg works at its (weaker) limit.
    assert "force_limit:prosthetic" in calibrated.check.active
    assert artificial_bounds(calibrated.check) == ()


def test_top_speed_stride_repeats_in_the_forward_simulator(calibrated):
    err = np.max(np.abs(calibrated.check.periodicity_error()))
    assert err < 1e-6


def test_force_and_friction_limits_hold_on_the_simulators_finer_grid(calibrated):
    """The NLP checks limits at its RK4 steps (2.5 ms); the simulator (0.5 ms, exact events) agrees."""
    sol, ath = calibrated.check, calibrated.athlete
    biped = sol.biped
    res = simulate_sprint(biped, InitialState(*sol.initial_state, first_leg=sol.phases[0].leg),
                          SimulationSettings(finish_distance_m=1e3, max_steps=3), touchdown="descending")
    tr = res.trajectory(sample_dt_s=5e-4)
    stance = tr.leg >= 0
    for code, leg in enumerate(("prosthetic", "intact")):
        on = stance & (tr.leg == code)
        assert -tr.force_n[on].min() <= ath.force_limit_n(leg) * (1 + 1e-4)
    ratio = np.abs(tr.cop_x_m[stance] - tr.state[stance, 0]) / tr.state[stance, 1]
    assert ratio.max() <= ath.friction_coefficient * (1 + 1e-4)
    assert sol.limit_use.friction_ratio <= ath.friction_coefficient + 1e-9


@pytest.mark.slow  # about 3 s
def test_doubling_the_minimum_swing_time_lowers_top_speed(sprinter, calibrated, nlp):
    slow = top_speed(sprinter, calibrated.athlete.with_(min_swing_time_s=0.72), nlp=nlp)
    assert slow.success
    assert slow.speed_m_per_s < calibrated.check.speed_m_per_s - 0.5
    assert "swing_time" in slow.active


def test_a_lower_force_limit_lowers_top_speed_and_is_never_exceeded(sprinter, calibrated, nlp):
    weaker = calibrated.athlete.with_(intact_force_limit_n=0.9 * calibrated.athlete.intact_force_limit_n)
    sol = top_speed(sprinter, weaker, nlp=nlp, warm_start=calibrated.check)
    assert sol.success and sol.speed_m_per_s < calibrated.check.speed_m_per_s
    for leg, ls in sol.legs.items():
        assert ls.peak_force_n <= weaker.force_limit_n(leg) * (1 + 1e-6)


def test_limit_sensitivities_match_central_differences(sprinter, calibrated, nlp):
    """KKT derivatives of top speed to every limit against re-solved optima (1e-4 relative)."""
    sol, ath = calibrated.check, calibrated.athlete
    sens = limit_sensitivity(nlp.problem(sprinter, ath), sol, nlp=nlp)
    for name, value in zip(sens.limits, sens.values):
        h = 1e-4 * value
        speeds = [top_speed(sprinter, ath.with_(**{name: value + s * h}), nlp=nlp, warm_start=sol).speed_m_per_s
                  for s in (1, -1)]
        fd = (speeds[0] - speeds[1]) / (2 * h)
        k = sens.speed[sens.limits.index(name)]
        assert abs(k - fd) <= 1e-4 * max(abs(fd), 1e-3), (name, k, fd)
    # Non-binding limits are worth nothing; the binding ones are.
    assert sens.elasticity("friction_coefficient") == pytest.approx(0.0, abs=1e-6)
    assert sens.elasticity("intact_force_limit_n") > 0.5


def test_codesign_frees_the_blade_and_respects_its_bounds(sprinter, calibrated, nlp):
    design = BladeDesign((8e3, 6e4), (0.0, 200.0), None, (1.04, 1.10))
    opt = codesign_top_speed(sprinter, calibrated.athlete, design, nlp=nlp, warm_start=calibrated.check)
    assert opt.success
    assert opt.speed_m_per_s >= calibrated.check.speed_m_per_s - 1e-9  # the measured blade is a candidate
    assert 1.04 - 1e-9 <= opt.blade_height_m <= 1.10 + 1e-9
    assert np.max(np.abs(opt.periodicity_error())) < 1e-6


@pytest.mark.slow  # about 3 s
def test_robust_codesign_shares_one_blade_and_beats_the_nominal_blade_on_average(sprinter, calibrated, nlp):
    design = BladeDesign((8e3, 6e4), (0.0, 200.0), None, (1.04, 1.10))
    opt = codesign_top_speed(sprinter, calibrated.athlete, design, nlp=nlp, warm_start=calibrated.check)
    # Two athletes: the calibrated one and one 5 % weaker.
    weaker = calibrated.athlete.with_(intact_force_limit_n=0.95 * calibrated.athlete.intact_force_limit_n)
    scen = [(sprinter, calibrated.athlete), (sprinter, weaker)]
    starts = [opt, codesign_top_speed(sprinter, weaker, design, nlp=nlp, warm_start=opt)]
    fixed = BladeDesign((opt.K, opt.K), (max(opt.D, 0.0), max(opt.D, 0.0) + 1e-9), None,
                        (opt.blade_height_m, opt.blade_height_m + 1e-9))
    nominal = [codesign_top_speed(b, a, fixed, nlp=nlp, warm_start=opt).speed_m_per_s for b, a in scen]
    rob = robust_codesign(scen, design, nlp=nlp, starts=starts)
    assert rob.success
    Ks = {round(s.K, 6) for s in rob.scenarios}
    assert len(Ks) == 1
    assert rob.mean_speed_m_per_s >= np.mean(nominal) - 1e-6


def test_fatigue_capacity_is_one_before_the_onset_and_falls_after():
    assert fatigue_capacity(0.0, 6.0, 0.01, 0.5) == pytest.approx(1.0, abs=1e-7)
    assert fatigue_capacity(16.0, 6.0, 0.01, 0.5) == pytest.approx(0.9, abs=1e-4)
    t = np.linspace(0, 20, 41)
    assert np.all(np.diff([fatigue_capacity(x, 6.0, 0.01, 0.5) for x in t]) <= 0)


def test_descending_touchdown_flies_a_liftoff_below_the_next_height(sprinter):
    """Paper rule: a liftoff below the next H0 lands at once; the athlete's rule flies up and down."""
    start = InitialState(0.0, sprinter.prosthetic.H0, 7.11, -0.3, "prosthetic")
    first = simulate_sprint(sprinter, start, SimulationSettings(max_steps=1)).steps.liftoff_state[0]
    assert first[3] > 0
    apex = first[1] + first[3] ** 2 / (2 * GRAVITY_M_PER_S2)
    h_next = 0.5 * (first[1] + apex)  # above the liftoff, below the apex
    b = Biped(sprinter.mass_kg, sprinter.prosthetic, sprinter.intact.with_(H0=h_next))
    paper = simulate_sprint(b, start, SimulationSettings(max_steps=2))
    athlete = simulate_sprint(b, start, SimulationSettings(max_steps=2), touchdown="descending")
    assert paper.steps.t_touchdown_s[1] == pytest.approx(paper.steps.t_liftoff_s[0])
    assert athlete.steps.t_touchdown_s[1] > athlete.steps.t_liftoff_s[0] + 1e-3
    assert athlete.steps.touchdown_state[1][1] == pytest.approx(h_next)
    assert athlete.steps.touchdown_state[1][3] < 0


@pytest.fixture(scope="module")
def short_race(sprinter, calibrated, nlp):
    ath = calibrated.athlete
    ladder = stride_ladder(sprinter, ath, calibrated.check, nlp=nlp, speeds_m_per_s=np.arange(3.0, 7.1, 0.4))
    rn = RaceNLP(RaceSettings(distances_m=()))
    problem = RaceProblem(sprinter, ath, finish_distance_m=12.0)
    return problem, solve_race(problem, ladder, nlp=rn), rn, ladder


@pytest.mark.slow  # about 4 s: a race NLP
def test_short_race_converges_and_the_simulator_repeats_it(short_race):
    problem, race, _, _ = short_race
    assert race.success, race.result.message
    assert abs(race.simulated_race_time_s - race.race_time_s) < 1e-6
    assert race.simulated_step_error < 1e-5  # each stance re-run from the NLP's touchdown
    # It accelerates from the block exit and its limits hold at every RK4 step.
    assert race.step_speed_m_per_s[-1] > race.step_speed_m_per_s[0] + 1.0
    ath = problem.athlete
    for leg, F, cap in zip(race.legs, race.peak_force_n, race.capacity):
        assert F <= ath.force_limit_n(leg) * (1 + 1e-6)
    assert race.friction_ratio.max() <= ath.friction_coefficient + 1e-9
    assert race.touchdown_time_s[0] == pytest.approx(problem.start.time_s)


@pytest.mark.slow  # about 4 s: a second race NLP
def test_fatigue_slows_the_race(short_race, sprinter):
    problem, race, rn, ladder = short_race
    # A capacity falling from the start (onset 0.5 s, 3 %/s) must cost time on 12 m.
    tired = RaceProblem(sprinter, problem.athlete.with_(fatigue_onset_s=0.5, fatigue_rate_per_s=0.03),
                        finish_distance_m=12.0)
    slow = solve_race(tired, ladder, nlp=rn, warm_start=race)
    assert slow.success
    assert slow.race_time_s > race.race_time_s + 1e-3
