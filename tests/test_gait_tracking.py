"""Tracking identification recovers known SLIP parameters from simulated stances."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from rspopt.errors import InputError, SolverFailure
from rspopt.gait.integrators import stance_interval
from rspopt.gait.tracking import TrackingSettings, fit_tracking, simulated_stances
from rspopt.params import Biped, table1_recording
from rspopt.slip.simulate import InitialState, SimulationSettings, simulate_sprint


@pytest.fixture(scope="module")
def truth():
    rec = table1_recording("sprinter_1e90")
    athlete = Biped(66.5, rec.prosthetic, rec.intact)
    res = simulate_sprint(athlete, InitialState.at_touchdown(athlete, 7.11), SimulationSettings(finish_distance_m=40.0))
    stances = simulated_stances(res)  # 200 Hz, like the study's motion capture
    assert {s.leg for s in stances} == {"prosthetic", "intact"} and len(stances) >= 6
    return athlete, stances


@pytest.mark.slow  # about 2 s
def test_noise_free_stances_give_back_the_true_legs(truth):
    athlete, stances = truth
    # 2 RK4 steps per 5 ms sample against the simulator's 5e-4 s steps: the models differ by
    # the RK4 error only (micrometres), so the fit must give back the truth almost exactly.
    fit = fit_tracking(stances, 66.5).require_success()
    for leg, lp in fit.legs.items():
        true = athlete.leg(leg)
        for name in ("L0", "K", "H0", "theta0"):
            assert getattr(lp, name) == pytest.approx(getattr(true, name), rel=1e-5), (leg, name)
        assert lp.D == pytest.approx(true.D, abs=1e-3)
    assert fit.com_error_mean_mm < 1e-3


@pytest.mark.slow  # about 3 s
def test_noisy_stances_recover_the_legs_within_the_noise(truth):
    athlete, stances = truth
    rng = np.random.default_rng(7)
    noisy = [dataclasses.replace(s, com_m=s.com_m + rng.normal(0.0, 0.002, s.com_m.shape),
                                 force_n=s.force_n + rng.normal(0.0, 30.0, s.force_n.shape)) for s in stances]
    fit = fit_tracking(noisy, 66.5, settings=TrackingSettings(force_weight=1.0)).require_success()
    for leg, lp in fit.legs.items():
        true = athlete.leg(leg)
        assert lp.K == pytest.approx(true.K, rel=0.03)
        assert lp.L0 == pytest.approx(true.L0, abs=0.005)
        assert lp.H0 == pytest.approx(true.H0, abs=0.003)
        assert lp.theta0 == pytest.approx(true.theta0, abs=0.01)
    # 2 mm per axis: the Euclidean error of pure noise would average 2.5 mm; the fit sits there.
    assert 1.5 < fit.com_error_mean_mm < 3.0
    assert fit.force_rms_error_n < 40.0


def test_failed_fit_is_reported(truth):
    _, stances = truth
    fit = fit_tracking(stances[:2], 66.5, settings=TrackingSettings(max_iter=1))
    assert not fit.success
    with pytest.raises(SolverFailure):
        fit.require_success()


def test_bad_input():
    with pytest.raises(InputError, match="no stances"):
        fit_tracking([], 66.5)
    with pytest.raises(InputError, match="force_weight"):
        TrackingSettings(force_weight=-1.0)


DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
FUKUCHI = DATA / "fukuchi2017-rbds001" / "RBDS001runT35.c3d"


@pytest.mark.slow  # about 2 s
@pytest.mark.skipif(not FUKUCHI.exists(), reason=f"real running data not found at {FUKUCHI}")
def test_real_treadmill_stances_fit_within_centimetres():
    # Fukuchi et al. 2017 (CC BY 4.0): subject RBDS001, 62 kg, treadmill at 3.5 m/s.
    from rspopt.identification.measured import (
        ComFromMarkers,
        read_c3d,
        stances_from_trial,
    )

    trial = read_c3d(FUKUCHI)
    stances = stances_from_trial(
        trial, com=ComFromMarkers(("L.ASIS", "R.ASIS", "L.PSIS", "R.PSIS")),
        foot_markers={"right": ("R.Heel.Bottom", "R.MT1"), "left": ("L.Heel.Bottom", "L.MT1")},
        belt_speed_m_per_s=3.5)[:4]
    fit = fit_tracking(stances, 62.0, settings=TrackingSettings(force_weight=1.0, rk4_steps_per_sample=1))
    fit.require_success()
    assert fit.com_error_mean_mm < 15.0  # measured 6.2 +/- 2.9 mm (pelvis-marker COM)
    peak = max(float(-s.force_n.min()) for s in stances)
    assert fit.force_rms_error_n < 0.1 * peak
    for lp in fit.legs.values():
        assert 5e3 < lp.K < 4e4 and 0.9 < lp.L0 < 1.3
    # The model COM is a forward integration of each stance from its fitted touchdown state:
    # re-integrate with ten times finer RK4 steps and compare.
    fine = stance_interval(10)
    for st, com, td in zip(stances, fit.model_com_m, fit.touchdown_states):
        lp = fit.legs[st.leg]
        par = [td[0] + lp.H0 / np.tan(lp.theta0), lp.L0, lp.K, lp.D, 62.0, 9.81]
        s = td.copy()
        for j, dt in enumerate(np.diff(st.t_s)):
            s = np.array(fine(s, par, dt)[0]).ravel()
            assert np.hypot(*(s[:2] - com[j + 1])) < 1e-4
