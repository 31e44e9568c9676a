"""The committed results/ are not stale: solving every shipped problem again gives the same numbers.

Regenerate them with ``rspopt regenerate`` (README) after any change that moves a number.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from rspopt.cli import main

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((REPO / "problems").glob("*.toml"))
# Wall-clock figures and solver effort differ between runs and machines; physics does not.
NOT_COMPARED = re.compile(r"(wall|solve|build|cpu)_time|elapsed|per_second|iterations|^worker|points_per")


def _name(problem: Path) -> str:
    import tomllib

    return tomllib.loads(problem.read_text()).get("name", problem.stem)


def _diff(a, b, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if NOT_COMPARED.search(k):
                continue
            if k not in a or k not in b:
                out.append(f"{where}.{k}: only in {'committed' if k in a else 'regenerated'}")
            else:
                out += _diff(a[k], b[k], f"{where}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _diff(x, y, f"{where}[{i}]")]
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return [] if math.isclose(a, b, rel_tol=1e-5, abs_tol=1e-8) else [f"{where}: {a!r} != {b!r}"]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("results")
    main(["regenerate", "--problems", str(REPO / "problems"), "--results-dir", str(out), "--quiet"])
    return out


@pytest.mark.parametrize("problem", PROBLEMS, ids=lambda p: p.stem)
def test_committed_results_are_not_stale(problem, regenerated):
    name = _name(problem)
    committed = REPO / "results" / name
    assert (committed / "summary.json").is_file(), f"results/{name} is missing: run `rspopt regenerate`"
    assert (committed / "report.html").is_file() and (committed / "report.md").is_file()
    old = json.loads((committed / "summary.json").read_text())
    new = json.loads((regenerated / name / "summary.json").read_text())
    diffs = _diff(old, new)
    assert not diffs, f"results/{name} is stale (run `rspopt regenerate`): " + "; ".join(diffs[:10])
