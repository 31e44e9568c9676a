"""The forward simulator against physics and against an independent scipy implementation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from rspopt.errors import InputError
from rspopt.params import GRAVITY_M_PER_S2 as G
from rspopt.params import Biped, LegParams
from rspopt.slip import dynamics
from rspopt.slip.simulate import (
    InitialState,
    SimulationSettings,
    simulate_sprint,
    sprint_time_grid,
)
from rspopt.slip.simulate_scipy import sprint_time_scipy

SHARED_FIXTURES = False  # its tests are spread over the xdist workers one by one (tests/conftest.py)


def test_paper_times_within_5_percent_and_xtreme_slower(sprinter, xtreme_on_sprinter, paper_start):
    t_s = simulate_sprint(sprinter, paper_start).sprint_time_s
    t_x = simulate_sprint(xtreme_on_sprinter, paper_start).sprint_time_s
    assert abs(t_s - 8.53) / 8.53 < 0.05
    assert abs(t_x - 9.33) / 9.33 < 0.05
    assert t_x > t_s


def test_lower_damping_is_faster_and_large_damping_falls(sprinter, paper_start):
    times = [simulate_sprint(sprinter.with_blade(D=d), paper_start).sprint_time_s for d in (0.0, 50.0, 100.0, 300.0)]
    assert np.all(np.diff(times) > 0)
    heavy = simulate_sprint(sprinter.with_blade(D=1000.0), paper_start)
    assert heavy.fell and math.isnan(heavy.sprint_time_s)


@pytest.mark.parametrize("k_scale, d", [(1.0, 8.77), (1.5, 8.77), (1.2, 92.3), (0.8, 300.0)])
def test_agrees_with_independent_solve_ivp(sprinter, paper_start, k_scale, d):
    biped = sprinter.with_blade(K=sprinter.prosthetic.K * k_scale, D=d)
    ref, ref_fell, ref_steps = sprint_time_scipy(biped, paper_start)
    res = simulate_sprint(biped, paper_start)
    assert not ref_fell and res.finished
    assert len(res.steps) == ref_steps
    assert abs(res.sprint_time_s - ref) < 1e-6


def test_sprint_time_does_not_depend_on_step_size(sprinter, paper_start):
    coarse = simulate_sprint(sprinter, paper_start, SimulationSettings(dt_s=1e-3)).sprint_time_s
    fine = simulate_sprint(sprinter, paper_start, SimulationSettings(dt_s=1e-4)).sprint_time_s
    assert abs(coarse - fine) < 1e-6


def test_liftoff_is_located_where_the_leg_force_vanishes(sprinter, paper_start):
    res = simulate_sprint(sprinter, paper_start)
    st = res.steps
    for i in range(len(st) - 1):
        leg = sprinter.leg(st.leg[i])
        x, y, vx, vy = st.liftoff_state[i]
        _, _, F, _, _ = dynamics.stance_terms(x, y, vx, vy, st.cop_x_m[i], leg.L0, leg.K, leg.D, sprinter.mass_kg, G)
        # F crosses zero from below with slope ~ K dL/dt ~ 1e5 N/s: 1e-12 s of time is ~1e-7 N.
        assert 0 < F < 1e-5
        assert st.leg[i] != st.leg[i + 1]


def test_touchdown_rule_places_the_foot_by_theta0(sprinter, paper_start):
    res = simulate_sprint(sprinter, paper_start)
    st = res.steps
    for i in range(len(st)):
        leg = sprinter.leg(st.leg[i])
        x, y = st.touchdown_state[i, :2]
        assert y <= leg.H0 + 1e-12
        assert st.cop_x_m[i] == pytest.approx(x + y / math.tan(leg.theta0), abs=1e-12)


def test_immediate_touchdown_when_liftoff_is_below_h0():
    # A low touchdown height on the second leg: the COM lifts off below it and the next leg
    # lands at once, at the liftoff state (the paper's rule, "also when already below H0").
    a = LegParams(1.05, 1.69e4, 8.77, 0.941, 1.34)
    b = LegParams(1.06, 2.14e4, 29.2, 1.03, 1.37)
    res = simulate_sprint(Biped(66.5, a, b), InitialState(0.0, 0.941, 7.11, 0.0), SimulationSettings(max_steps=6))
    st = res.steps
    below = np.flatnonzero(st.liftoff_state[:-1, 1] < np.array([1.03 if leg == "prosthetic" else 0.941 for leg in st.leg[:-1]]))
    assert below.size > 0
    i = below[0]
    assert st.t_touchdown_s[i + 1] == st.t_liftoff_s[i]
    np.testing.assert_array_equal(st.touchdown_state[i + 1], st.liftoff_state[i])


def _standard_slip(theta: float) -> tuple[Biped, float]:
    leg = LegParams(1.0, 2.0e4, 0.0, math.sin(theta), theta)
    m = 80.0
    return Biped(m, leg, leg), m * G * 1.0 + 0.5 * m * 5.0**2


def _apex_fixed_point(biped: Biped, energy: float, theta: float) -> float:
    settings = SimulationSettings(finish_distance_m=1e4, max_steps=1)

    def next_apex(y: float) -> float:
        vx = math.sqrt(2 * (energy - biped.mass_kg * G * y) / biped.mass_kg)
        s = simulate_sprint(biped, InitialState(0.0, y, vx, 0.0), settings).steps.liftoff_state[0]
        return s[1] + s[3] ** 2 / (2 * G) - y

    return brentq(next_apex, math.sin(theta) + 0.005, math.sin(theta) + 0.03, xtol=1e-15)


def test_energy_is_conserved_without_damping_over_50_steps():
    # D = 0 and H0 = L0 sin(theta0): no touchdown pre-compression and no dissipation. From an
    # apex fixed point every liftoff is at or above H0, so the pseudo-code adds no energy.
    theta = math.radians(68.0)
    biped, energy = _standard_slip(theta)
    y = _apex_fixed_point(biped, energy, theta)
    vx = math.sqrt(2 * (energy - biped.mass_kg * G * y) / biped.mass_kg)
    res = simulate_sprint(biped, InitialState(0.0, y, vx, 0.0), SimulationSettings(finish_distance_m=1e4, max_steps=50))
    assert len(res.steps) == 50
    assert np.all(res.steps.liftoff_state[:, 1] >= biped.prosthetic.H0 - 1e-9)
    tr = res.trajectory(sample_dt_s=1e-3)
    leg = biped.prosthetic
    stance = tr.leg >= 0
    e = 0.5 * biped.mass_kg * (tr.state[:, 2] ** 2 + tr.state[:, 3] ** 2) + biped.mass_kg * G * tr.state[:, 1]
    e[stance] = dynamics.stance_energy(*tr.state[stance].T, tr.cop_x_m[stance], leg.L0, leg.K, biped.mass_kg, G)
    assert np.max(np.abs(e - energy)) / energy < 1e-8


def test_grid_matches_single_runs(sprinter, paper_start):
    K = [1.2e4, 1.69e4, 2.5e4]
    D = [0.0, 8.77, 400.0, 1200.0]
    times, codes = sprint_time_grid(sprinter, paper_start, K, D)
    for i, k in enumerate(K):
        for j, d in enumerate(D):
            r = simulate_sprint(sprinter.with_blade(K=k, D=d), paper_start)
            assert codes[i, j] == r.outcome_code
            if r.finished:
                assert times[i, j] == r.sprint_time_s
            else:
                assert math.isnan(times[i, j])


def test_trajectory_resamples_the_same_motion(sprinter, paper_start):
    res = simulate_sprint(sprinter, paper_start)
    tr = res.trajectory()
    assert np.all(np.diff(tr.t_s) >= 0)
    assert tr.state[-1, 0] == pytest.approx(paper_start.x_m + 100.0, abs=1e-9)
    # Every stance sample has the leg in compression (F <= 0), and flight samples have F = 0.
    stance = tr.leg >= 0
    assert np.all(tr.force_n[stance] <= 1e-5)
    assert np.all(tr.force_n[~stance] == 0)
    for i in range(len(res.steps)):
        k = np.searchsorted(tr.t_s, res.steps.t_liftoff_s[i])
        np.testing.assert_allclose(tr.state[k], res.steps.liftoff_state[i], atol=1e-9)


# --------------------------------------------------------------------------------------------
# The regulated sprint (each touchdown placed to hold speed and apex)


@pytest.mark.parametrize("scale", [0.75, 1.0, 1.25])
def test_regulated_sprint_is_steady_where_the_fixed_rule_is_not(sprinter, scale):
    from rspopt.slip.regulated import simulate_regulated

    athlete = sprinter.with_blade(K=sprinter.prosthetic.K * scale)
    reg = simulate_regulated(athlete, 7.11, 1.0, 7)
    st = reg.steps
    assert reg.target_error < 1e-9
    # Every flight has the flight speed; each leg repeats its touchdown and its step length.
    assert np.allclose(st.liftoff_state[:, 2], reg.flight_speed_m_per_s, atol=1e-9)
    for leg in ("prosthetic", "intact"):
        i = [k for k, l in enumerate(st.leg) if l == leg]
        assert np.allclose(st.touchdown_state[i, 1:], st.touchdown_state[i[0], 1:], atol=1e-8)
    steps = np.diff(st.cop_x_m)
    assert np.allclose(steps[2:], steps[:-2], atol=1e-7)
    assert 1.5 < steps.min() and steps.max() < 2.6  # a sprint's steps
    # The measured speed is the mean over a stride.
    mean = (st.touchdown_state[2, 0] - st.touchdown_state[0, 0]) / (st.t_touchdown_s[2] - st.t_touchdown_s[0])
    assert mean == pytest.approx(7.11, rel=1e-8)
    # The same blade under the paper's fixed rule (the regulated first touchdown held) does not
    # repeat its steps at 75 % and 125 % of the Sprinter's K.
    if scale != 1.0:
        fixed = replace_legs(athlete, reg)
        res = simulate_sprint(fixed, InitialState(*reg.start_state, "prosthetic"), SimulationSettings(max_steps=7))
        assert np.ptp(np.diff(res.steps.cop_x_m)) > 1.0


def replace_legs(athlete: Biped, reg) -> Biped:
    """The athlete with each leg's touchdown rule fixed at its first regulated touchdown."""
    legs = {}
    for leg in ("prosthetic", "intact"):
        k = reg.steps.leg.index(leg)
        legs[leg] = athlete.leg(leg).with_(H0=float(reg.touchdown_height_m[k]), theta0=float(reg.touchdown_angle_rad[k]))
    return Biped(athlete.mass_kg, legs["prosthetic"], legs["intact"])


def test_regulated_stance_energy_balance_reintegrated_independently(sprinter):
    # Each stance, integrated again with solve_ivp (rspopt.wholebody.twin.slip_samples, DOP853), ends in
    # the simulator's liftoff state, and the spring energy injected at touchdown equals what the
    # damper dissipates plus the spring energy left at liftoff plus the COM's energy change.
    from rspopt.slip.regulated import simulate_regulated
    from rspopt.wholebody.twin import slip_samples

    reg = simulate_regulated(sprinter, 7.11, 1.0, 4)
    st, m = reg.steps, sprinter.mass_kg
    for i, leg_name in enumerate(st.leg):
        leg = sprinter.leg(leg_name)
        t = np.linspace(st.t_touchdown_s[i], st.t_liftoff_s[i] - 1e-12, 20001)
        s = slip_samples(sprinter, st, t, reg.start_state)["state"]
        assert np.abs(s[-1] - st.liftoff_state[i]).max() < 1e-7
        dx, dy = s[:, 0] - st.cop_x_m[i], s[:, 1]
        L = np.hypot(dx, dy)
        Ld = (dx * s[:, 2] + dy * s[:, 3]) / L
        com = 0.5 * m * (s[:, 2] ** 2 + s[:, 3] ** 2) + m * G * s[:, 1]
        spring = 0.5 * leg.K * (L - leg.L0) ** 2
        dissipated = float(np.sum(0.5 * (Ld[1:] ** 2 + Ld[:-1] ** 2) * np.diff(t))) * leg.D
        assert 0.5 * leg.K * reg.precompression_m[i] ** 2 == pytest.approx(spring[0], rel=1e-9)
        balance = (com[-1] + spring[-1] + dissipated) - (com[0] + spring[0])
        assert abs(balance) < 1e-4 * spring[0]


def test_regulated_sprint_names_the_step_it_cannot_hold(sprinter):
    from rspopt.errors import SolverFailure
    from rspopt.slip.regulated import simulate_regulated

    with pytest.raises(SolverFailure, match="step 1 \\(prosthetic leg\\)"):
        simulate_regulated(sprinter, 7.11, 0.8, 3)  # an apex below every liftoff
    with pytest.raises(InputError):
        simulate_regulated(sprinter, -1.0, 1.0, 3)
