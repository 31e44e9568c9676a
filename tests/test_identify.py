"""Eq. 1 identification: recovery of known legs from synthetic data, the Ipopt/closed-form
cross-check, the bootstrap, bounds and bad input.

Tolerances (measured on seeds 0-5 of the default noise, no mismatch, 10 stances per leg:
K within 1.2 %, L0 within 0.8 mm, D within 4.0 N s/m of the truth) are set with margin:
K 3 %, L0 2 mm, D 8 N s/m. D is the weakest: its force D dL/dt is ~10-30 N against a
~2 kN peak, and the COM smoothing (1 mm marker noise) errs on dL/dt by a few cm/s.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rspopt.errors import InputError, SolverFailure
from rspopt.identification.eq1 import (
    IdentifyBounds,
    closed_form_fit,
    identify_leg,
    identify_legs,
)
from rspopt.identification.stance import Stance
from rspopt.identification.synthetic import (
    SyntheticConfig,
    synthetic_dataset,
    truth_biped,
)
from rspopt.params import Biped, LegParams

NO_MISMATCH = dict(k3_over_k_per_m2=0.0, com_offset_m=(0.0, 0.0))
EXACT = dict(NO_MISMATCH, com_noise_m=0.0, force_noise_n=0.0, cop_noise_m=0.0)


@pytest.fixture(scope="module")
def exact():
    return synthetic_dataset(SyntheticConfig(n_stances_per_leg=5, **EXACT))


@pytest.fixture(scope="module")
def noisy():
    return synthetic_dataset(SyntheticConfig(**NO_MISMATCH))


@pytest.fixture(scope="module")
def mismatched():
    return synthetic_dataset(SyntheticConfig())


def _true(data, leg: str) -> LegParams:
    return data.biped.leg(leg)


def test_exact_data_recovers_the_truth(exact):
    for leg, fit in identify_legs(exact.stances).items():
        t = _true(exact, leg)
        fit.require_success()
        assert fit.L0 == pytest.approx(t.L0, abs=1e-5)
        assert fit.K == pytest.approx(t.K, rel=1e-4)
        assert fit.D == pytest.approx(t.D, abs=0.05)
        assert fit.force_error_pct_mean < 0.02
        assert fit.n_stances == 5


def test_noisy_data_recovers_the_truth(noisy):
    for leg, fit in identify_legs(noisy.stances).items():
        t = _true(noisy, leg)
        assert fit.success
        assert fit.K == pytest.approx(t.K, rel=0.03)
        assert fit.L0 == pytest.approx(t.L0, abs=2e-3)
        assert fit.D == pytest.approx(t.D, abs=8.0)
        # Sensor noise alone: the fit explains the force to well under a percent.
        assert fit.force_error_pct_mean < 1.0


def test_nlp_agrees_with_closed_form(noisy, mismatched):
    for data in (noisy, mismatched):
        for leg, fit in identify_legs(data.stances, bootstrap=0).items():
            assert fit.bounds_active == ()
            assert fit.closed_form_agrees is True
            assert fit.closed_form_rel_diff <= 1e-6
            assert (fit.L0, fit.K, fit.D) == pytest.approx(closed_form_fit(data.stances_of(leg)), rel=1e-6)
            # Started from a data-only guess, Ipopt really iterates.
            assert fit.iterations >= 3 and fit.status == "Solve_Succeeded"


def test_bootstrap_matches_the_scatter_of_repeated_experiments(exact):
    # The bootstrap's own oracle: repeat the experiment with fresh plate noise on the exact
    # signals (exact model, so no bias) and compare the scatter of the estimates with the
    # bootstrap SD of each experiment and the coverage of its 95 % interval.
    stances = exact.stances_of("intact")
    true = _true(exact, "intact")
    est, sds, covered = [], [], 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        noisy = [replace(s, force_n=s.force_n + rng.normal(0.0, 20.0, s.force_n.size)) for s in stances]
        fit = identify_leg(noisy, bootstrap=200, seed=seed)
        est.append([fit.L0, fit.K, fit.D])
        sds.append([fit.L0_sd, fit.K_sd, fit.D_sd])
        covered += sum(lo <= getattr(true, p) <= hi for p, (lo, hi) in
                       (("L0", fit.L0_ci), ("K", fit.K_ci), ("D", fit.D_ci)))
    ratio = np.mean(sds, axis=0) / np.std(est, axis=0, ddof=1)
    assert np.all((0.5 < ratio) & (ratio < 1.5)), ratio
    # Percentile intervals from 5 stances under-cover somewhat; 95 % nominal, >= 75 % here.
    assert covered >= 0.75 * 60


@pytest.mark.slow  # about 3 s: a bootstrap through the lab processing
def test_bootstrap_interval_on_the_measurement_chain():
    # Through the whole chain (plate noise, exact COM): intervals bracket the estimate and
    # mostly cover the truth; what they miss is the small bias of the spline at touchdown,
    # which no resampling of stances can see (14 of these 18 intervals cover, measured).
    covered, total = 0, 0
    for seed in range(3):
        data = synthetic_dataset(SyntheticConfig(**NO_MISMATCH, com_noise_m=0.0, seed=seed))
        for leg, fit in identify_legs(data.stances, bootstrap=300, seed=seed).items():
            t = _true(data, leg)
            for name in ("L0", "K", "D"):
                lo, hi = getattr(fit, f"{name}_ci")
                assert lo < getattr(fit, name) < hi
                # Any miss is a near miss: a few bootstrap SDs, not a broken interval.
                assert abs(getattr(fit, name) - getattr(t, name)) < 5 * getattr(fit, f"{name}_sd")
                covered += lo <= getattr(t, name) <= hi
                total += 1
    assert covered >= total // 2


def test_bootstrap_is_seeded(noisy):
    a = identify_leg(noisy.stances_of("intact"), bootstrap=50, seed=3)
    b = identify_leg(noisy.stances_of("intact"), bootstrap=50, seed=3)
    c = identify_leg(noisy.stances_of("intact"), bootstrap=50, seed=4)
    assert a.K_ci == b.K_ci and a.K_ci != c.K_ci
    assert a.n_bootstrap == 50
    off = identify_leg(noisy.stances_of("intact"), bootstrap=0)
    assert math.isnan(off.K_sd) and off.n_bootstrap == 0


def test_negative_damping_is_recovered_not_clamped():
    cfg = SyntheticConfig(n_stances_per_leg=6, **NO_MISMATCH)
    b = truth_biped(cfg)
    pushing = Biped(b.mass_kg, b.prosthetic.with_(D=-150.0), b.intact.with_(D=-80.0))
    data = synthetic_dataset(cfg, biped=pushing)
    fits = identify_legs(data.stances)
    for leg, D in (("prosthetic", -150.0), ("intact", -80.0)):
        fit = fits[leg]
        assert fit.D < 0 and fit.D_ci[1] < 0
        assert fit.D == pytest.approx(D, abs=4.0)
        assert fit.bounds_active == ()
        assert fit.to_leg_params().D == fit.D


def test_active_bound_is_reported(exact):
    stances = exact.stances_of("prosthetic")
    fit = identify_leg(stances, bounds=IdentifyBounds(K_n_per_m=(1e3, 1.5e4)), bootstrap=0)
    assert fit.success
    assert fit.bounds_active == ("K",)
    assert fit.K == pytest.approx(1.5e4, rel=1e-9) and fit.K <= 1.5e4
    assert fit.closed_form_agrees is None  # different problems: no agreement expected
    assert fit.closed_form_K == pytest.approx(_true(exact, "prosthetic").K, rel=1e-4)
    assert fit.force_error_pct_mean > 1.0  # the bound costs fit quality
    fit = identify_leg(stances, bounds=IdentifyBounds(D_ns_per_m=(20.0, 100.0)), bootstrap=0)
    assert fit.bounds_active == ("D",) and fit.D == pytest.approx(20.0, abs=1e-6)


def test_force_error_definition(mismatched):
    stances = mismatched.stances_of("prosthetic")
    fit = identify_leg(stances, bootstrap=0)
    s = stances[2]
    r = s.force_n - (fit.K * (s.length_m - fit.L0) + fit.D * s.length_rate_m_per_s)
    assert fit.force_error_pct[2] == pytest.approx(100 * np.sqrt(np.mean(r**2)) / np.max(np.abs(s.force_n)))
    assert fit.force_error_pct_mean == pytest.approx(np.mean(fit.force_error_pct))
    assert fit.force_error_pct_sd == pytest.approx(np.std(fit.force_error_pct, ddof=1))
    assert fit.objective_n2 == pytest.approx(sum(
        np.sum((x.force_n - (fit.K * (x.length_m - fit.L0) + fit.D * x.length_rate_m_per_s)) ** 2) for x in stances))


def test_touchdown_height_and_angle_are_stance_means(noisy):
    stances = noisy.stances_of("intact")
    fit = identify_leg(stances, bootstrap=0)
    assert fit.H0 == pytest.approx(np.mean([s.touchdown_height_m for s in stances]))
    assert fit.theta0_sd == pytest.approx(np.std([s.touchdown_angle_rad for s in stances], ddof=1))
    # The measured touchdown is the first plate sample above the threshold (<= 0.5 ms late).
    true_h, true_theta = noisy.realized_touchdown("intact")
    assert fit.H0 == pytest.approx(true_h, abs=2e-3)
    assert fit.theta0 == pytest.approx(true_theta, abs=0.01)


def test_progressive_truth_biases_stiffness_up(mismatched):
    # A stiffening spring seen through a linear one: the fit returns a tangent stiffness of the
    # compressed range, above K; more K3, more bias and misfit.
    # The true signals (no noise, no COM bias) isolate the model mismatch.
    stiffer = synthetic_dataset(SyntheticConfig(k3_over_k_per_m2=10.0))
    mild = identify_legs([t.stance for t in mismatched.truth], bootstrap=0)
    strong = identify_legs([t.stance for t in stiffer.truth], bootstrap=0)
    measured = identify_legs(mismatched.stances, bootstrap=0)
    for leg in ("prosthetic", "intact"):
        t = _true(mismatched, leg)
        assert t.K < mild[leg].K < strong[leg].K
        assert 0.1 < mild[leg].force_error_pct_mean
        assert strong[leg].force_error_pct_mean > 2 * mild[leg].force_error_pct_mean
        # The measured data of the shipped problem: K within 3 % of the truth-signal fit.
        assert measured[leg].K == pytest.approx(mild[leg].K, rel=0.03)


def test_identify_legs_groups_by_leg(noisy):
    fits = identify_legs(noisy.stances, bootstrap=20)
    assert list(fits) == ["prosthetic", "intact"]
    alone = identify_leg(noisy.stances_of("intact"), bootstrap=20)
    assert fits["intact"].K == alone.K and fits["intact"].K_ci == alone.K_ci
    assert fits["intact"].sources == tuple(s.source for s in noisy.stances_of("intact"))


def test_to_leg_params_and_failures(noisy):
    fit = identify_leg(noisy.stances_of("prosthetic"), bootstrap=0)
    p = fit.to_leg_params()
    assert (p.L0, p.K, p.D, p.H0, p.theta0) == (fit.L0, fit.K, fit.D, fit.H0, fit.theta0)
    with pytest.raises(InputError, match="identified.prosthetic.H0"):
        replace(fit, H0=1.2).to_leg_params()
    # A genuinely unconverged solve is reported as failed, never as an optimum.
    failed = identify_leg(noisy.stances_of("prosthetic"), bootstrap=0, max_iter=2)
    assert not failed.success and failed.iterations == 2
    assert failed.status == "Maximum_Iterations_Exceeded"
    assert failed.closed_form_agrees is False
    with pytest.raises(SolverFailure) as err:
        failed.require_success()
    assert err.value.status == "Maximum_Iterations_Exceeded"
    with pytest.raises(SolverFailure):
        failed.to_leg_params()
    with pytest.raises(InputError, match="max_iter"):
        identify_leg(noisy.stances_of("prosthetic"), max_iter=0)
    assert fit.as_dict()["bounds"]["K_n_per_m"] == [1e3, 1e6]


def _stance(leg="intact", L=None, F=None, n=50):
    t = np.linspace(0.0, 0.1, n)
    L = 1.0 - 0.1 * np.sin(np.pi * t / 0.1) if L is None else L
    Ld = np.gradient(L, t)
    F = 2e4 * (L - 1.0) + 10 * Ld if F is None else F
    z = np.zeros((n, 2))
    return Stance(leg, t, L, Ld, F, z + [0.0, 0.9], z, z, source=f"test:{leg}")


def test_bad_input():
    with pytest.raises(InputError, match="no stance"):
        identify_leg([])
    with pytest.raises(InputError, match="no stance"):
        identify_legs([])
    with pytest.raises(InputError, match="same leg"):
        identify_leg([_stance("intact"), _stance("prosthetic")])
    with pytest.raises(InputError, match="constant"):
        identify_leg([_stance(L=np.full(50, 0.95))])
    with pytest.raises(InputError, match="compression"):
        s = _stance()
        identify_leg([replace(s, force_n=-s.force_n)])
    with pytest.raises(InputError, match="bootstrap"):
        identify_leg([_stance()], bootstrap=-1)
    with pytest.raises(InputError, match="bounds.K_n_per_m"):
        IdentifyBounds(K_n_per_m=(0.0, 1e5))
    with pytest.raises(InputError, match="bounds.D_ns_per_m"):
        IdentifyBounds(D_ns_per_m=(10.0, -10.0))


def test_single_stance_has_no_spread():
    fit = identify_leg([_stance()])
    assert fit.success and fit.K == pytest.approx(2e4, rel=1e-6) and fit.D == pytest.approx(10.0, abs=1e-4)
    assert math.isnan(fit.K_sd) and math.isnan(fit.H0_sd) and math.isnan(fit.force_error_pct_sd)


DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
FUKUCHI = DATA / "fukuchi2017-rbds001" / "RBDS001runT35.c3d"


@pytest.mark.skipif(not FUKUCHI.exists(), reason=f"shared running data not found at {FUKUCHI}")
def test_real_treadmill_running():
    # Fukuchi et al. (2017), PeerJ 5:e3298, CC BY 4.0: subject RBDS001 (62 kg) at 3.5 m/s,
    # ~85 stances. Leg stiffness of runners at this speed is ~10-12 kN/m in the literature.
    from rspopt.identification.measured import (
        ComFromMarkers,
        read_c3d,
        stances_from_trial,
    )

    stances = stances_from_trial(
        read_c3d(FUKUCHI),
        com=ComFromMarkers(("L.ASIS", "R.ASIS", "L.PSIS", "R.PSIS")),
        foot_markers={"right": ("R.Heel.Bottom", "R.MT1"), "left": ("L.Heel.Bottom", "L.MT1")},
        belt_speed_m_per_s=3.5,
    )
    fits = identify_legs(stances, bootstrap=100)
    assert set(fits) == {"left", "right"}
    for fit in fits.values():
        fit.require_success()
        assert fit.closed_form_agrees is True
        assert fit.n_stances > 30
        assert 7e3 < fit.K < 2e4
        assert 0.9 < fit.L0 < 1.3
        assert fit.K_sd < 0.05 * fit.K
        # The paper reports 10.4 +/- 6.5 % on its sprinter; a linear leg fits running as well.
        assert fit.force_error_pct_mean < 20.0
        fit.to_leg_params()
    # Left and right legs of a healthy runner agree within a few percent.
    assert fits["left"].K == pytest.approx(fits["right"].K, rel=0.1)
