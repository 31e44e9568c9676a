"""One policy for reading Ipopt's verdict, shared by every NLP in rspopt.

A solve counts as converged only when Ipopt says ``Solve_Succeeded``. ``Solved_To_Acceptable_Level``
means Ipopt stopped at its looser "acceptable" tolerances after failing to reach the requested
ones: it is reported with its own status and treated as not converged, so that nobody builds a
blade on it without seeing that.
"""

from __future__ import annotations

__all__ = ["CONVERGED_STATUSES", "converged"]

CONVERGED_STATUSES = ("Solve_Succeeded",)
"""Ipopt ``return_status`` values that count as a converged solve."""


def converged(status: str) -> bool:
    """True when Ipopt's ``return_status`` is one of :data:`CONVERGED_STATUSES`."""
    return status in CONVERGED_STATUSES
