"""Parameter types reject non-physical values and name the field."""

from __future__ import annotations

import math

import pytest

from rspopt.errors import InputError
from rspopt.params import (
    Biped,
    LegParams,
    Subject,
    paper_subject,
    table1,
    table1_recording,
)

SHARED_FIXTURES = False  # its tests are spread over the xdist workers one by one (tests/conftest.py)

GOOD = dict(L0=1.05, K=1.69e4, D=8.77, H0=0.941, theta0=1.34)


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("K", 0.0, "stiffness must be > 0"),
        ("K", -3.0, "stiffness must be > 0"),
        ("L0", 0.0, "rest length"),
        ("theta0", 0.0, "(0, pi/2)"),
        ("theta0", math.pi / 2, "(0, pi/2)"),
        ("H0", 1.04, "land in tension"),
        ("H0", -0.1, "> 0"),
        ("D", float("nan"), "finite"),
        ("K", "stiff", "number"),
    ],
)
def test_leg_rejects_nonphysical_values(field, value, words):
    with pytest.raises(InputError) as err:
        LegParams(**{**GOOD, field: value})
    assert err.value.field == field
    assert words in str(err.value)


def test_negative_damping_is_allowed():
    assert LegParams(**{**GOOD, "D": -40.0}).D == -40.0


def test_rest_length_touchdown_is_allowed():
    leg = LegParams(1.0, 2e4, 0.0, math.sin(1.2), 1.2)
    assert leg.touchdown_compression_m == pytest.approx(0.0, abs=1e-15)


def test_subject_and_biped_validation():
    with pytest.raises(InputError, match="mass_kg"):
        Subject(0.0, 1.68)
    with pytest.raises(InputError, match="height_m"):
        Subject(66.5, -1.0)
    with pytest.raises(InputError, match="prosthetic_side"):
        Subject(66.5, 1.68, "middle")
    leg = LegParams(**GOOD)
    with pytest.raises(InputError, match="mass_kg"):
        Biped(-1.0, leg, leg)


def test_table1_presets_match_the_paper():
    recs = table1()
    s, x = recs["sprinter_1e90"], recs["xtreme"]
    assert (s.prosthetic.K, s.prosthetic.D, s.prosthetic.L0) == (1.69e4, 8.77, 1.05)
    assert (x.prosthetic.K, x.prosthetic.D, x.prosthetic.H0) == (2.04e4, 92.3, 0.981)
    assert (s.intact.K, x.intact.K) == (2.14e4, 2.25e4)
    assert s.paper_sprint_time_s == 8.53 and x.paper_sprint_time_s == 9.33
    # The spring is already compressed at touchdown by about 8 cm (the gait NLP issue's fact).
    assert 0.07 < s.prosthetic.touchdown_compression_m < 0.09
    assert paper_subject().mass_kg == 66.5 and paper_subject(able_bodied=True).mass_kg == 70.1
    with pytest.raises(InputError, match="known: sprinter_1e90, xtreme"):
        table1_recording("cheetah")


def test_error_line_names_file_field_and_value():
    err = InputError("must be > 0", file="problems/a.toml", field="design.K.max", value=-3.0)
    assert err.one_line() == "problems/a.toml: design.K.max = -3.0: must be > 0"
