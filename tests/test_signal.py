"""rspopt.signal against oracles: a filter's gain at its cut-off, a sine's derivatives, known runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rspopt.errors import InputError
from rspopt.signal import (
    Run,
    butterworth,
    pad_length,
    runs,
    savgol_derivative,
    smoothing_spline,
    true_runs,
)

SHARED_FIXTURES = False  # its tests are spread over the xdist workers one by one (tests/conftest.py)

RATE = 200.0


def _amplitude(freq_hz: float, filtered) -> float:
    """Steady amplitude of a unit sine at ``freq_hz`` after ``filtered`` (middle of a 10 s record)."""
    t = np.arange(int(10 * RATE)) / RATE
    y = filtered(np.sin(2 * np.pi * freq_hz * t))
    return float(np.max(np.abs(y[len(t) // 4: 3 * len(t) // 4])))


@pytest.mark.parametrize("order", [2, 4, 8])
def test_lowpass_and_highpass_gain_is_half_at_the_cutoff(order):
    # A Butterworth design has |H(f_c)| = 1/sqrt(2); forwards and backwards squares it: 0.5.
    assert _amplitude(10.0, lambda x: butterworth(x, RATE, 10.0, order=order)) == pytest.approx(0.5, abs=2e-3)
    assert _amplitude(10.0, lambda x: butterworth(x, RATE, 10.0, btype="highpass", order=order, padtype="even")) == pytest.approx(0.5, abs=2e-3)


def test_lowpass_passes_low_and_stops_high_frequencies_without_lag():
    t = np.arange(2000) / RATE
    slow = np.sin(2 * np.pi * 1.0 * t)
    y = butterworth(slow + 0.3 * np.sin(2 * np.pi * 60.0 * t), RATE, 10.0)
    # Zero lag: the 1 Hz sine comes back in phase (a one-pass filter would delay it by ~20 ms).
    np.testing.assert_allclose(y[100:-100], slow[100:-100], atol=2e-3)
    # A progressing position keeps its slope at the ends (odd padding), so the ends are exact too.
    ramp = 3.0 + 7.0 * t
    np.testing.assert_allclose(butterworth(ramp, RATE, 10.0), ramp, atol=1e-9)


def test_filters_work_along_axis_0_of_several_columns():
    t = np.arange(500) / RATE
    x = np.column_stack([np.sin(t), np.cos(t), t])
    y = butterworth(x, RATE, 20.0)
    for j in range(3):
        np.testing.assert_array_equal(y[:, j], butterworth(x[:, j], RATE, 20.0))


def test_pad_length_is_three_periods_of_the_cutoff_within_the_record():
    assert pad_length(1000, 200.0, 20.0) == 30
    assert pad_length(1000, 200.0, 13.0) == math.ceil(600 / 13)
    assert pad_length(10, 200.0, 1.0) == 9


@pytest.mark.parametrize("cutoff", [0.0, -1.0, 100.0, 150.0])
def test_a_cutoff_outside_zero_to_nyquist_names_the_field(cutoff):
    with pytest.raises(InputError, match="cutoff_hz"):
        butterworth(np.zeros(100), RATE, cutoff)


def test_an_odd_order_is_refused():
    with pytest.raises(InputError, match="order = 3"):
        butterworth(np.zeros(100), RATE, 10.0, order=3)


def test_savgol_derivatives_of_a_sine():
    dt = 1.0 / RATE
    t = np.arange(200) * dt
    w = 2 * np.pi * 3.0
    x = np.sin(w * t)
    # Five-point stencils (window 5, degree 4): error O(dt^4) inside, also at the ends.
    v = savgol_derivative(x, dt, deriv=1, window=5, polyorder=4)
    a = savgol_derivative(x, dt, deriv=2, window=5, polyorder=4)
    np.testing.assert_allclose(v, w * np.cos(w * t), atol=1e-4 * w)
    np.testing.assert_allclose(a, -w * w * np.sin(w * t), atol=1e-3 * w * w)
    # Inside, they are exactly the central stencils.
    np.testing.assert_allclose(v[2:-2], (x[:-4] - 8 * x[1:-3] + 8 * x[3:-1] - x[4:]) / (12 * dt), rtol=1e-10, atol=1e-9)
    # A cubic over a longer window differentiates a cubic polynomial exactly.
    p = 1.0 - 2.0 * t + 0.5 * t**2 + 4.0 * t**3
    np.testing.assert_allclose(savgol_derivative(p, dt, deriv=1, window=21, polyorder=3),
                               -2.0 + t + 12.0 * t**2, atol=1e-9)


def test_smoothing_spline_gives_a_sine_and_its_derivative_between_the_samples():
    t = np.arange(200) / RATE
    w = 2 * np.pi * 2.0
    x = np.column_stack([np.sin(w * t), 5.0 * t + np.cos(w * t)])
    te = np.linspace(0.2, 0.8, 601)  # between and on the samples, away from the ends
    value, rate = smoothing_spline(t, x, te)
    np.testing.assert_allclose(value, np.column_stack([np.sin(w * te), 5.0 * te + np.cos(w * te)]), atol=1e-5)
    np.testing.assert_allclose(rate, np.column_stack([w * np.cos(w * te), 5.0 - w * np.sin(w * te)]), atol=1e-3)


def test_runs_of_a_known_mask_and_of_labels():
    mask = np.array([1, 1, 0, 0, 0, 1, 0, 1, 1, 1], bool)
    assert true_runs(mask) == [(0, 2), (5, 6), (7, 10)]
    assert true_runs(mask, min_length=2) == [(0, 2), (7, 10)]
    assert true_runs(~mask) == [(2, 5), (6, 7)]
    assert true_runs(np.zeros(4, bool)) == []
    assert true_runs(np.zeros(0, bool)) == []
    labels = ("stance:a", "stance:a", "flight:a", "flight:a", "stance:b")
    assert runs(labels) == (Run(0, 2, "stance:a"), Run(2, 4, "flight:a"), Run(4, 5, "stance:b"))
    # A break ends a run where the label does not change (two records joined into one).
    assert [(r.start, r.stop) for r in runs(labels, breaks=np.array([False, False, True, False]))] == [
        (0, 2), (2, 3), (3, 4), (4, 5)]
    r = runs(np.array([3, 3, 3]))[0]
    assert len(r) == 3 and r.value == 3 and type(r.value) is int
    np.testing.assert_array_equal(r.indices, [0, 1, 2])
