"""Layer C end to end on digital-twin C3D files, and the wholebody problem kind."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import ezc3d
import numpy as np
import pytest

from rspopt.errors import InputError
from rspopt.inverse_dynamics import ExternalWrench, contact_bodies, inverse_dynamics
from rspopt.problem import parse_biped, parse_subject, read_toml
from rspopt.runfolder import RunFolder
from rspopt.tomlcheck import Table
from rspopt.twin import TwinSettings, make_twin, write_twin_c3d
from rspopt.wholebody import analyse_trial, away_from_touchdowns, parse_wholebody, run_wholebody

REPO = Path(__file__).resolve().parents[1]
PROBLEM = REPO / "problems" / "wholebody_sprinter.toml"


@pytest.fixture(scope="module")
def twin():
    return make_twin(TwinSettings(recording="xtreme", n_stances=4, seed=2))


@pytest.fixture(scope="module")
def exact(twin, tmp_path_factory):
    """Layers A and C on the noise-free C3D (no filter before differentiation)."""
    path = write_twin_c3d(twin, tmp_path_factory.mktemp("c3d") / "exact.c3d", noisy=False)
    return analyse_trial(path, twin.human, cutoff_hz=None, forms=())


def test_floating_base_residual_below_one_percent_without_noise(exact):
    # Away from touchdowns, where the SLIP's pre-compressed spring makes the force step (see
    # away_from_touchdowns); over all stance frames the median is also below 1 %.
    away = away_from_touchdowns(exact.stance_leg)
    assert away.sum() > 50
    assert exact.residual_pct_bw[away].mean() < 1.0
    assert np.median(exact.residual_pct_bw[exact.stance_leg != ""]) < 1.0
    assert exact.residual_pct_bw[away].max() < 5.0


def test_pinocchio_id_matches_the_twins_known_torques(twin, exact):
    # The twin's torques: RNEA on the true motion with the true plate wrenches.
    k = twin.frame_samples()
    bodies = contact_bodies(twin.human, "prosthetic") + contact_bodies(twin.human, "intact")
    wrenches = [ExternalWrench(twin.plate_force_true_n[k, i], np.nan_to_num(twin.plate_cop_m[k, i]), bodies, label=f"p{i}")
                for i in range(twin.plate_force_true_n.shape[1])]
    truth = inverse_dynamics(twin.human, twin.motion, wrenches)
    assert truth.residual_force_pct_bw.max() < 1e-6  # the twin's force is m (a_COM + g) exactly
    away = away_from_touchdowns(exact.stance_leg)
    hip = truth.hip_torque("prosthetic")[:, 0]
    assert np.ptp(hip[away]) > 100.0
    assert np.abs(exact.hip_torque_n_m[away] - hip[away]).max() < 1.0  # N m
    pst = away & (exact.stance_leg == "prosthetic")
    assert np.abs(exact.bending_n_m[pst] - truth.blade_bending_moment_n_m[pst]).max() < 1.0


def test_layer_a_on_the_twin_c3d(exact, twin):
    for leg in ("prosthetic", "intact"):
        assert abs(exact.legs[leg].K / twin.biped.leg(leg).K - 1) < 0.02


def test_reconstruction_quadratic_no_worse_than_paper(twin, tmp_path):
    path = write_twin_c3d(twin, tmp_path / "noisy.c3d")
    an = analyse_trial(path, twin.human, forms=("paper", "quadratic"), features=("position",))
    paper, quad = an.fits["paper"], an.fits["quadratic"]
    assert quad.success
    assert quad.stance_errors.mean_mm <= paper.stance_errors.mean_mm
    assert quad.stance_errors.mean_mm < 15.0
    assert np.median(an.ik_rms_mm) < 2.5  # 1 mm marker noise per coordinate


def test_c3d_with_other_labels_names_the_missing_markers(twin, tmp_path):
    path = write_twin_c3d(twin, tmp_path / "renamed.c3d")
    c = ezc3d.c3d(str(path))
    labels = list(c["parameters"]["POINT"]["LABELS"]["value"])
    labels[labels.index("RTRAG")] = "R_TRAGUS"
    labels[labels.index("RBL05")] = "BLADE5"
    c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c.write(str(path))
    with pytest.raises(InputError) as e:
        analyse_trial(path, twin.human, forms=())
    assert "RTRAG" in str(e.value) and "RBL05" in str(e.value)


def _study(raw: dict, file: str = "test.toml"):
    top = Table(raw, file=file)
    name, desc = top.str("name"), top.str("description", "")
    top.str("kind")
    subject = parse_subject(top.table("subject", None))
    biped = parse_biped(top, subject)
    study = parse_wholebody(top, name, desc, subject, biped)
    top.done()
    return study


def test_parser_rejects_unknown_keys_and_bad_values():
    raw = read_toml(PROBLEM)
    bad = copy.deepcopy(raw)
    bad["twin"]["noise"]["marker_m"] = 1.0
    with pytest.raises(InputError) as e:
        _study(bad)
    assert "twin.noise" in str(e.value) and "marker_m" in str(e.value)
    bad = copy.deepcopy(raw)
    bad["reconstruction"]["forms"] = ["cubic"]
    with pytest.raises(InputError) as e:
        _study(bad)
    assert e.value.field == "reconstruction.forms"


def test_study_end_to_end(tmp_path):
    raw = read_toml(PROBLEM)
    raw["twin"]["n_stances"] = 4
    raw["simulation"]["n_stances"] = 3
    raw["blades"] = raw["blades"][:2]
    study = _study(raw, str(PROBLEM))
    assert study.resolved["kind"] == "wholebody" and len(study.twins) == 2
    with RunFolder(tmp_path, study.name) as out:
        summary = run_wholebody(study, out, progress=lambda _: None)
        out.write_json("summary.json", summary)  # allow_nan=False: no NaN as a number
    folder = tmp_path / study.name
    for name in ("twin_sprinter_1e90.c3d", "twin_xtreme.c3d", "fig7_hip_torque.png", "fig5_blade_bending.png",
                 "marker_error.png", "ik_residual.png", "summary.json"):
        assert (folder / name).is_file(), name
    s = json.loads((folder / "summary.json").read_text())
    assert isinstance(s["success"], bool)
    for rec, tw in s["twins"].items():
        assert tw["newton_residual_n"] < 1e-6
        assert abs(tw["K_relative_error"]["prosthetic"]) < 0.03
    assert s["reconstruction"]["quadratic"]["statuses"]
    assert s["quadratic_no_worse"] is True
    assert set(s["blades"]) == {"sprinter_1e90", "xtreme"}
    for b in s["blades"].values():
        assert b["peak_hip_extensor_n_m"] is None or np.isfinite(b["peak_hip_extensor_n_m"])
