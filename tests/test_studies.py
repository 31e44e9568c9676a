"""The shipped problems run end to end and their summaries say what the issues ask."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from rspopt.cli import main

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # about 3 s
def test_paper_identify_recovers_table1_like_legs(tmp_path):
    text = (REPO / "problems" / "paper_identify.toml").read_text().replace("bootstrap = 200", "bootstrap = 40")
    problem = tmp_path / "paper_identify.toml"
    problem.write_text(text)
    assert main(["solve", str(problem), "--results-dir", str(tmp_path), "--quiet"]) == 0
    s = json.loads((tmp_path / "paper_identify" / "summary.json").read_text())
    assert s["success"] is True
    for leg in ("prosthetic", "intact"):
        fit = s["legs"][leg]
        assert fit["status"] == "Solve_Succeeded"
        assert fit["closed_form_agrees"] is True
        # The progressive spring is absorbed as a stiffer linear one over the sprint's
        # compression range (tangent stiffness), so K comes out high by a known margin.
        assert 0.0 < s["recovered_vs_true"][leg]["K"] < 0.25
        assert abs(fit["L0"] - s["truth"][leg]["L0"]) < 0.03
        assert fit["K_ci"][0] < fit["K"] < fit["K_ci"][1]
        assert 0 < fit["force_error_pct_mean"] < 10 and math.isfinite(fit["force_error_pct_sd"])
        # The identified SLIP re-run from each measured touchdown follows the measured COM.
        assert 0 < fit["com_error_mm_mean"] < 10
    assert (tmp_path / "paper_identify" / "fig4_com_prosthetic.png").is_file()
    assert (tmp_path / "paper_identify" / "force_fit_prosthetic.png").is_file()


def test_identify_problem_rejects_bad_sections(tmp_path, capsys):
    text = (REPO / "problems" / "paper_identify.toml").read_text()
    for old, new, where in [
        ("com_noise_m = 1e-3", "com_nosie_m = 1e-3", "synthetic.com_nosie_m"),
        ("K = [1.0e3, 1.0e6]", "K = [1.0e6, 1.0e3]", "identify.bounds.K"),
        ("force_rate_hz = 2000.0", "force_rate_hz = 333.0", "synthetic.force_rate_hz = 333.0"),
    ]:
        p = tmp_path / "bad.toml"
        p.write_text(text.replace(old, new))
        assert main(["check", str(p)]) == 2
        err = capsys.readouterr().err
        assert str(p) in err and where in err, err


@pytest.mark.xdist_group("shipped")
def test_sprint_codesign_beats_every_blade_that_meets_the_limit(shipped_run):
    run = shipped_run("codesign_sprint100")
    s = json.loads((run / "summary.json").read_text())
    assert s["solver"]["status"] == "Solve_Succeeded" and s["success"] is True
    opt = s["optimum"]
    # The NLP's own sprint time is what the forward simulator gives for the optimal blade.
    assert abs(opt["sprint_time_s"] - opt["simulated_sprint_time_s"]) < 1e-5 and opt["schedule_matches"]
    # Interior in K and D: the deflection limit is what binds.
    assert opt["active_design"] == ["max_blade_compression"]
    assert 8450.0 < opt["K_n_per_m"] < 33800.0 and 0.0 < opt["D_ns_per_m"] < 100.0
    rows = {r["blade"]: r for r in s["comparison"]}
    assert rows["Sprinter 1E90"]["feasible"] is False  # deflects 0.274 m
    assert rows["Xtreme"]["feasible"] is True and rows["Xtreme"]["sprint_time_s"] > opt["sprint_time_s"]
    # No design on the simulator's map that meets the limit is faster than the optimum.
    import numpy as np

    grid = np.load(run / "design_map.npz")
    feasible = np.where(grid["violates_limits"], np.nan, grid["sprint_time_s"])
    assert np.nanmin(feasible) >= opt["simulated_sprint_time_s"] - 1e-6


@pytest.mark.slow  # about 11 s: the shipped effort co-design in full
def test_codesign_effort_steady_codesign(tmp_path):
    problem = REPO / "problems" / "codesign_effort.toml"
    text = problem.read_text().replace("values = [6.6, 6.8, 7.0, 7.11, 7.3, 7.5]", "values = [7.0, 7.11, 7.2]")
    p = tmp_path / "codesign_effort.toml"
    p.write_text(text)
    assert main(["solve", str(p), "--results-dir", str(tmp_path), "--quiet", "--no-report"]) == 0
    s = json.loads((tmp_path / "codesign_effort" / "summary.json").read_text())
    assert s["solver"]["status"] == "Solve_Succeeded" and s["success"] is True
    opt = s["optimum"]
    # Independent re-integration by the forward simulator repeats the stride.
    assert opt["periodicity_error"] < 1e-6
    # Interior, unique, not flat.
    assert 8.0e3 * 1.05 < opt["K_n_per_m"] < 4.0e4 * 0.95
    assert s["multistart"]["unique"] is True and s["identifiability"]["flat"] is False
    assert min(s["identifiability"]["reduced_hessian_eigenvalues"]) > 0
    rows = {r["blade"]: r for r in s["comparison"]}
    for name in ("Sprinter 1E90", "Xtreme"):
        if rows[name]["feasible"]:
            assert rows[name]["objective"] >= opt["objective"]
        else:
            assert any(name in m for m in s["messages"])
    assert s["optimum_beats_feasible_blades"] is True
    assert all(s["continuation"]["success"])
    assert (tmp_path / "codesign_effort" / "effort_over_stiffness.png").is_file()
    # The shipped problem's optimum, solved again (the full summary is compared with --regenerate).
    committed = json.loads((REPO / "results" / "codesign_effort" / "summary.json").read_text())["optimum"]
    for key in ("K_n_per_m", "D_ns_per_m", "objective"):
        assert opt[key] == pytest.approx(committed[key], rel=1e-5), key
