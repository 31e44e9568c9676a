"""What a ``[study]``'s run folder says: its typed summary and its report sections.

A study summarises many points of one kind: counts per status, the objective's distribution
over the ``ok`` points, the best point; the points themselves are in ``catalogue.csv``, the
catalogue's export (:mod:`rspopt.study.catalogue`), which the report reads: a fresh clone has
only that, not the database. The report reads the summary through :class:`StudySummary`
and shows it with :func:`study_sections`, labelled as the base problem's kind says
(:attr:`rspopt.kinds.base.Kind.objective_label`, :attr:`rspopt.kinds.base.Kind.design_figures`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from ..kinds.base import Summary, keep_null
from ..kinds.registry import KINDS
from ..report.blocks import (
    Bullets,
    Section,
    TableBlock,
    figures_section,
    fmt,
    generic_sections,
)
from ..runfolder import RunData
from .catalogue import CATALOGUE_EXPORT, read_export

__all__ = ["StudySummary", "objective_label", "design_figures", "study_sections"]


@dataclass(frozen=True, kw_only=True)
class StudySummary(Summary):
    """``summary.json`` of a ``[study]`` (``kind`` is its base problem's kind).

    Attributes
    ----------
    study : {method, parameters, n_points, seed}
    counts : {status: number of points}
    objective : {n, mean, sd, min, max, p05, p50, p95} over the ``ok`` points (only ``n`` when none)
    best : {id, parameters, objective, figures} of the ``ok`` point of least objective, or None
    catalogue : the file name of the catalogue's export in the run folder (``catalogue.csv``)
    resumed_points, evaluated_points : points found in the catalogue at the start, evaluated now
    backend, workers, restarts : ``"process_pool"`` or the Dask scheduler; worker processes;
        restarts of the pool after a worker died
    points_per_second : evaluated points per second of wall time

    ``success`` is true when every point is in and none is ``invalid``, ``failed`` or
    ``crashed``; ``messages`` give the counts of such points and their first few errors. The
    points are the study's solves: their statuses are the counts, not verdicts of this summary.
    """

    study: Mapping[str, Any] | None = None
    counts: Mapping[str, int] | None = None
    objective: Mapping[str, Any] | None = None
    best: Mapping[str, Any] | None = keep_null()
    catalogue: str | None = None
    resumed_points: int | None = None
    evaluated_points: int | None = None
    backend: str | None = None
    workers: int | None = None
    restarts: int | None = None
    points_per_second: float | None = None


def objective_label(kind: str) -> str:
    """What a study point's objective is for a problem kind (``"objective"`` for an unknown one)."""
    return KINDS[kind].objective_label if kind in KINDS else "objective"


def design_figures(kind: str) -> tuple[tuple[str, str], ...]:
    """The point figures that are the designed blade for a problem kind, ``(key, label)`` pairs."""
    return KINDS[kind].design_figures if kind in KINDS else ()


def study_sections(data: RunData, summary: StudySummary) -> list[Section]:
    """Sections of a ``[study]``: how many points came out, the best one, the best ten from the
    catalogue's export (``catalogue.csv``, read with :func:`rspopt.study.catalogue.read_export`) and the
    study figures (``study_*.png``)."""
    spec = summary.study or {}
    paths = [str(p) for p in spec.get("parameters") or []]
    label, design = objective_label(summary.kind), design_figures(summary.kind)
    counts = summary.counts or {}
    obj = summary.objective or {}
    bullets = [f"{fmt(counts.get('ok', 0))} of {fmt(spec.get('n_points'))} points ok ("
               + ", ".join(f"{k}: {fmt(v)}" for k, v in sorted(counts.items())) + f"); {spec.get('method', '?')} over "
               + ", ".join(paths) + "."]
    if obj.get("n"):
        bullets.append(f"{label}: {fmt(obj.get('min'))} to {fmt(obj.get('max'))} (median {fmt(obj.get('p50'))}).")
    best = summary.best
    if isinstance(best, Mapping):
        where = ", ".join(f"{k} = {fmt(v)}" for k, v in (best.get("parameters") or {}).items())
        extra = "".join(f"; {lab} {fmt((best.get('figures') or {}).get(key))}" for key, lab in design)
        bullets.append(f"Best point ({where}): {label} {fmt(best.get('objective'))}{extra}.")
    sections = [Section("Findings", (Bullets(tuple(bullets)),))]
    # Always the export, never the database: the report of a committed folder must be what a
    # fresh clone (which has no database) builds from it.
    cat = data.run_dir / CATALOGUE_EXPORT
    if cat.is_file():
        ok = sorted((r for r in read_export(cat) if r.status == "ok" and r.objective is not None),
                    key=lambda r: (r.objective, r.id))
        rows = tuple((str(r.id), *(fmt(r.parameters.get(p)) for p in paths), fmt(r.objective),
                      *(fmt(r.figures.get(key)) for key, _ in design)) for r in ok[:10])
        if rows:
            sections.append(Section("Best points", (TableBlock(("point", *paths, label, *(lab for _, lab in design)),
                                                               rows, caption=f"The {len(rows)} best of {len(ok)} ok points"),)))
    sections += figures_section(data, [(f, f"Over the study: {lab}.") for f, lab in
                                       [("study_objective.png", label)] + [(f"study_{key}.png", lab) for key, lab in design]])
    return sections + generic_sections(data, skip=("best", "objective", "counts", "study"))
