"""The kind registry: one record per kind, typed summaries that are their summary.json, and a new
kind added with one module and one registry entry, solved and reported end to end."""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from rspopt.cli import main
from rspopt.kinds.base import Kind, Summary, Verdict
from rspopt.kinds.registry import KINDS
from rspopt.params import GRAVITY_M_PER_S2, Biped
from rspopt.progress import QUIET
from rspopt.report.blocks import Paragraph, Section, fmt
from rspopt.report.build import read_summary
from rspopt.runfolder import load_run
from rspopt.study.summary import StudySummary

SHARED_FIXTURES = False  # its tests are spread over the xdist workers one by one (tests/conftest.py)

REPO = Path(__file__).resolve().parents[1]


# The example kind of ARCHITECTURE.md ("Adding a kind"), as it would sit in rspopt/kinds/sag.py.
@dataclass(frozen=True)
class SagStudy:  # kind = "sag": how far the blade gives under the athlete's body weight
    kind: str
    name: str
    description: str
    resolved: dict
    biped: Biped


@dataclass(frozen=True, kw_only=True)
class SagSummary(Summary):
    sag_m: float | None = None  # m g / K of the prosthetic leg


def parse(top, header):
    return SagStudy("sag", header.name, header.description, header.resolved(), header.biped)


def run(study, out, *, progress=QUIET):
    sag = study.biped.mass_kg * GRAVITY_M_PER_S2 / study.biped.prosthetic.K
    return SagSummary(kind="sag", name=study.name, description=study.description, success=True, sag_m=sag)


def sections(data, summary):
    return [Section("Findings", (Paragraph(f"The blade gives {fmt(summary.sag_m, 4)} m under body weight."),))]


SAG = Kind(name="sag", parse=parse, run=run, summary=SagSummary, sections=sections)


def test_a_new_kind_is_one_module_and_one_registry_entry(tmp_path, monkeypatch):
    monkeypatch.setitem(KINDS, "sag", SAG)  # the registry line: KINDS["sag"] = sag.KIND
    problem = tmp_path / "sag.toml"
    problem.write_text('name = "blade_sag"\nkind = "sag"\n[legs.prosthetic]\npreset = "table1.sprinter_1e90.prosthetic"\n'
                       '[legs.intact]\npreset = "table1.sprinter_1e90.intact"\n')
    assert main(["check", str(problem)]) == 0
    assert main(["solve", str(problem), "--results-dir", str(tmp_path / "res"), "--quiet"]) == 0
    run_dir = tmp_path / "res" / "blade_sag"
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["sag_m"] == pytest.approx(66.5 * GRAVITY_M_PER_S2 / 16900.0)
    assert tomllib.loads((run_dir / "problem.toml").read_text())["kind"] == "sag"
    md = (run_dir / "report.md").read_text()
    assert "> **Status: OK**" in md and f"The blade gives {summary['sag_m']:.4f} m under body weight." in md


def test_every_registered_kind_is_complete_and_every_shipped_problem_has_one():
    for name, kind in KINDS.items():
        assert kind.name == name and issubclass(kind.summary, Summary)
        assert callable(kind.parse) and callable(kind.run) and callable(kind.sections)
    for problem in (REPO / "problems").glob("*.toml"):
        assert tomllib.loads(problem.read_text())["kind"] in KINDS, problem


COMMITTED = sorted((REPO / "results").glob("*/summary.json"))


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.parent.name)
def test_typed_summaries_are_their_summary_json(path):
    raw = json.loads(path.read_text())
    summary = read_summary(load_run(path.parent))
    assert type(summary) is (StudySummary if "study" in raw else KINDS[raw["kind"]].summary)
    assert summary.to_json() == raw  # every key and value: nothing lost, nothing added
    assert type(summary).from_json(summary.to_json()) == summary
    assert all(v.converged for v in summary.verdicts()) and summary.success is True


def test_verdicts_follow_ipopt_statuses_not_words():
    assert Verdict.of_ipopt("solver", "Solve_Succeeded").converged
    acceptable = Verdict.of_ipopt("solver", "Solved_To_Acceptable_Level", True)
    assert not acceptable.converged and acceptable.describe() == "solver: solver status Solved_To_Acceptable_Level"
    assert Verdict("maps.x", None, False).describe() == "maps.x: success = false"
