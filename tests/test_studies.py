"""The shipped problems run end to end and their summaries say what the issues ask."""

from __future__ import annotations

import json
import math
from pathlib import Path

from rspopt.cli import main

REPO = Path(__file__).resolve().parents[1]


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
