"""The small forward problem that end-to-end tests solve: the Table 1 athlete, one blade, a short
sprint (shared by tests/test_faults.py, tests/test_scale.py and tests/test_accounting.py)."""

from __future__ import annotations

from pathlib import Path

FORWARD = """
name = "{name}"
kind = "forward"
{top}
[subject]
preset = "paper"
[legs.prosthetic]
preset = "table1.sprinter_1e90.prosthetic"
[legs.intact]
preset = "table1.sprinter_1e90.intact"
[initial]
x_m = 0.0
y_m = 0.941
vx_m_per_s = 7.11
vy_m_per_s = 0.0
first_leg = "prosthetic"
[simulation]
finish_distance_m = {distance}
{simulation}
[[blades]]
name = "blade"
K = 1.69e4
D = 8.77
"""


def forward_text(*, name: str = "fw", distance: float = 30.0, simulation: str = "", top: str = "") -> str:
    """The problem file's text; ``simulation`` and ``top`` are extra lines for those places."""
    return FORWARD.format(name=name, distance=distance, simulation=simulation, top=top)


def forward_problem(tmp_path: Path, *, name: str = "fw", distance: float = 30.0, simulation: str = "",
                    study: str = "", top: str = "") -> Path:
    """A forward problem file that solves in about a second (a 30 m sprint, one blade)."""
    path = tmp_path / f"{name[:40]}.toml"
    path.write_text(forward_text(name=name, distance=distance, simulation=simulation, top=top) + study)
    return path
