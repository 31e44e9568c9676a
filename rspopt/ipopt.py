"""One policy for reading Ipopt's verdict, shared by every NLP in rspopt.

A solve counts as converged only when Ipopt says ``Solve_Succeeded``. ``Solved_To_Acceptable_Level``
means Ipopt stopped at its looser "acceptable" tolerances after failing to reach the requested
ones: it is reported with its own status and treated as not converged, so that nobody builds a
blade on it without seeing that.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

__all__ = ["CONVERGED_STATUSES", "converged", "iteration_log"]

CONVERGED_STATUSES = ("Solve_Succeeded",)
"""Ipopt ``return_status`` values that count as a converged solve."""


def converged(status: str) -> bool:
    """True when Ipopt's ``return_status`` is one of :data:`CONVERGED_STATUSES`."""
    return status in CONVERGED_STATUSES


def iteration_log(stats: Mapping[str, Any], *, title: str = "") -> str:
    """Ipopt's iteration table, rebuilt from CasADi's solver ``stats()``, for a run folder's log.

    The solvers run Ipopt silently (``print_level 0``) so that tests and sweeps stay quiet;
    CasADi still records every iteration, and this turns that record back into the familiar
    table (objective, primal and dual infeasibility, log10 mu, step norm, step sizes) ending with
    Ipopt's return status.
    """
    it = stats.get("iterations") or {}
    lines = [f"== {title}"] if title else []
    lines.append(f"{'iter':>4} {'objective':>15} {'inf_pr':>9} {'inf_du':>9} {'lg(mu)':>6} {'||d||':>9} "
                 f"{'alpha_du':>9} {'alpha_pr':>9}")
    obj = list(it.get("obj", []))
    for k in range(len(obj)):
        def col(name: str) -> float:
            vals = it.get(name, [])
            return float(vals[k]) if k < len(vals) else math.nan

        mu = col("mu")
        lg = math.log10(mu) if mu > 0 else math.nan
        lines.append(f"{k:4d} {col('obj'):15.8e} {col('inf_pr'):9.2e} {col('inf_du'):9.2e} {lg:6.1f} "
                     f"{col('d_norm'):9.2e} {col('alpha_du'):9.2e} {col('alpha_pr'):9.2e}")
    lines.append(f"return status: {stats.get('return_status', 'unknown')}, {stats.get('iter_count', len(obj))} iterations")
    return "\n".join(lines) + "\n"
