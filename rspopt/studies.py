"""Run a validated study and fill its run folder: the step between problem files and reports.

Each ``run_<kind>`` takes a study from :mod:`rspopt.problem` and a :class:`RunFolder`, writes its
arrays, tables and figures, and returns the summary dictionary (written as ``summary.json``).
Keys of each summary are documented on its function. Every summary has ``kind``, ``name``,
``success`` (false when any solve failed or any requested figure could not be made) and
``messages`` (what a reader should know, in words).
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from . import plots
from .identify import identify_legs
from .params import table1
from .progress import progress_bar
from .problem import ForwardStudy, IdentifyStudy, Study
from .runfolder import RunFolder
from .report import comparison_row_from_steps
from .simulate import OUTCOMES, simulate_sprint, sprint_time_grid
from .synthetic import synthetic_dataset

__all__ = ["run_study", "run_forward", "run_identify", "Progress", "quiet"]

Progress = Callable[[str], None]
"""A callable that receives one line of progress text."""


def quiet(_: str) -> None:
    """The progress callback that shows nothing (``--quiet``)."""


def run_forward(study: ForwardStudy, out: RunFolder, *, progress: Progress = quiet) -> dict:
    """The paper's forward simulation for each blade, the K x D map and the stiffness scan.

    Summary keys
    ------------
    sprint_time_s : {blade: float | null}
        100 m time per blade (null when the model fell).
    fell, outcome, n_steps : {blade: ...}
        Fall flag, what ended the run, number of stances.
    mean_speed_m_per_s : {blade: float | null}
        Finish distance / sprint time.
    paper : {blade: {paper_sprint_time_s, relative_difference}}
        For blades named like a Table 1 recording.
    stiffness_scan : {blade: {"scales": [...], "K_n_per_m": [...], "sprint_time_s": [...]}}
        Sprint time with the blade's K scaled (D kept), the paper's Fig. 6/8 question.
    higher_K_is_faster : {blade: bool}
        Whether sprint time decreases monotonically with K over the scanned scales.
    damping_scan : {blade: {"D_ns_per_m": [...], "sprint_time_s": [...], "first_fall_D_ns_per_m": float | null}}
        Sprint time along the grid's D values at the blade's K.
    grid : {"K_n_per_m", "D_ns_per_m", "sprint_time_s" (rows K, columns D, null = fell), "outcome_code"}
    comparison : [{blade, K_n_per_m, D_ns_per_m, sprint_time_s, outcome, final_speed_m_per_s,
                   peak_force_n, step_asymmetry_pct}]
        One row per blade (see :func:`rspopt.report.comparison_row_from_steps`).
    """
    summary: dict = {"sprint_time_s": {}, "fell": {}, "outcome": {}, "n_steps": {}, "mean_speed_m_per_s": {},
                     "paper": {}, "stiffness_scan": {}, "higher_K_is_faster": {}, "damping_scan": {},
                     "comparison": [], "messages": []}
    recordings = table1()
    trajectories = {}
    for blade in study.blades:
        progress(f"simulating {blade.label}")
        biped = study.biped.with_blade(K=blade.K, D=blade.D)
        res = simulate_sprint(biped, study.initial, study.settings)
        summary["sprint_time_s"][blade.name] = res.sprint_time_s
        summary["fell"][blade.name] = res.fell
        summary["outcome"][blade.name] = res.outcome
        summary["n_steps"][blade.name] = len(res.steps)
        summary["mean_speed_m_per_s"][blade.name] = study.settings.finish_distance_m / res.sprint_time_s
        if blade.name in recordings:
            paper_t = recordings[blade.name].paper_sprint_time_s
            summary["paper"][blade.name] = {
                "paper_sprint_time_s": paper_t,
                "relative_difference": (res.sprint_time_s - paper_t) / paper_t,
            }
        tr = res.trajectory()
        trajectories[blade.label] = tr
        out.write_npz(f"trajectories/{blade.name}.npz", **tr.as_columns())
        out.write_csv(f"trajectories/{blade.name}.csv", tr.as_columns())
        out.write_csv(f"steps/{blade.name}.csv", res.steps.as_columns())
        summary["comparison"].append(comparison_row_from_steps(
            blade.label, K_n_per_m=blade.K, D_ns_per_m=blade.D, sprint_time_s=res.sprint_time_s,
            steps=res.steps.as_columns(), outcome=res.outcome))
        if not res.finished:
            summary["messages"].append(f"{blade.label}: {res.outcome} after {len(res.steps)} steps")

        scan_times, scan_trajs = [], {}
        for scale in study.stiffness_scales:
            r = simulate_sprint(study.biped.with_blade(K=blade.K * scale, D=blade.D), study.initial, study.settings)
            scan_times.append(r.sprint_time_s)
            scan_trajs[f"K x {scale:g} ({blade.K * scale / 1e3:.1f} kN/m)"] = r.trajectory()
        summary["stiffness_scan"][blade.name] = {
            "scales": list(study.stiffness_scales),
            "K_n_per_m": [blade.K * s for s in study.stiffness_scales],
            "sprint_time_s": scan_times,
        }
        order = np.argsort(study.stiffness_scales)
        t_sorted = np.asarray(scan_times)[order]
        summary["higher_K_is_faster"][blade.name] = bool(np.all(np.diff(t_sorted) < 0))
        out.save_figure(plots.com_paths(scan_trajs, title=f"COM path with scaled blade stiffness: {blade.label} (Fig. 6)"),
                        f"fig6_com_stiffness_{blade.name}.png")

    out.save_figure(plots.com_height_over_time(trajectories, title="COM height and stance phases"),
                    "com_height_over_time.png")
    out.save_figure(plots.com_paths(trajectories, title="COM path per blade"), "com_paths.png")
    out.save_figure(
        plots.parameter_trend(
            {b.label: (summary["stiffness_scan"][b.name]["scales"], summary["stiffness_scan"][b.name]["sprint_time_s"])
             for b in study.blades},
            xlabel="blade stiffness / measured stiffness", title="Sprint time over blade stiffness (D kept)"),
        "stiffness_trend.png")

    if study.grid is not None:
        K, D = np.array(study.grid.K), np.array(study.grid.D)
        t0 = time.perf_counter()
        times = np.empty((K.size, D.size))
        codes = np.empty((K.size, D.size), dtype=int)
        # Chunks of >= 2000 sprints keep both cores busy (each chunk runs in parallel) while
        # still ticking the bar on large maps.
        rows = max(1, 2000 // D.size)
        with progress_bar(K.size, f"sweeping {K.size} x {D.size} blades", enabled=progress is not quiet) as tick:
            for i in range(0, K.size, rows):
                sl = slice(i, min(i + rows, K.size))
                times[sl], codes[sl] = sprint_time_grid(study.biped, study.initial, K[sl], D, study.settings)
                tick(sl.stop - sl.start)
        elapsed = time.perf_counter() - t0
        summary["grid"] = {"K_n_per_m": K, "D_ns_per_m": D, "sprint_time_s": times, "outcome_code": codes,
                           "outcomes": list(OUTCOMES), "wall_time_s": elapsed}
        out.write_npz("grid.npz", K_n_per_m=K, D_ns_per_m=D, sprint_time_s=times, outcome_code=codes)
        out.save_figure(plots.sprint_time_map(K, D, times, marks={b.label: (b.K, b.D) for b in study.blades},
                                              title="100 m time over blade K and D (Fig. 8)"),
                        "fig8_sprint_time_map.png")
        series = {}
        for blade in study.blades:
            dt, dc = sprint_time_grid(study.biped, study.initial, [blade.K], D, study.settings)
            falls = D[~np.isfinite(dt[0])]
            summary["damping_scan"][blade.name] = {
                "D_ns_per_m": D, "sprint_time_s": dt[0],
                "first_fall_D_ns_per_m": float(falls.min()) if falls.size else None,
            }
            series[blade.label] = (D, dt[0])
        out.save_figure(plots.parameter_trend(series, xlabel="blade damping D (N s/m)",
                                              title="Sprint time over blade damping (K kept)"),
                        "damping_trend.png")
    summary["success"] = True
    return summary


def run_identify(study: IdentifyStudy, out: RunFolder, *, progress: Progress = quiet) -> dict:
    """Eq. 1 identification per leg, on measured stances or on synthetic ones with a known truth.

    Summary keys
    ------------
    legs : {leg: LegFit fields}
        Identified L0 (m), K (N/m), D (N s/m), H0 (m), theta0 (rad), bootstrap SD and 95 % CI,
        per-stance force error (%) mean and SD, Ipopt status, closed-form cross-check.
    truth : {leg: {L0, K, D, H0, theta0}} or null
        Synthetic data only: the legs the data were made from (before noise and model
        mismatch); H0 and theta0 are the mean true touchdown state of the data.
    recovered_vs_true : {leg: {param: relative error}}
        Synthetic data only: (identified - true) / |true|.
    paper_force_error_pct : [mean, SD]
        What the paper reports for the Sprinter 1E90 recording, for comparison.
    data : {"source": "synthetic" | path, "n_stances": {leg: n}}
    """
    truth_of = {}
    if study.measured is not None:
        progress(f"reading {study.measured.path}")
        stances = study.measured.load()
        source = str(study.measured.path)
    else:
        progress(f"making {2 * study.synthetic.n_stances_per_leg} synthetic stances")
        data = synthetic_dataset(study.synthetic, biped=study.biped)
        stances = list(data.stances)
        source = "synthetic"
        for leg in data.legs():
            truth = study.biped.leg(leg).as_dict()
            # The simulated gait lands at H0 only after a flight (lower when a liftoff ends below
            # H0), so the truth of a measured touchdown is where the data really touched down.
            truth["H0"], truth["theta0"] = data.realized_touchdown(leg)
            truth_of[leg] = truth
    progress(f"identifying L0, K, D per leg over {len(stances)} stances (Ipopt) with a bootstrap over stances")
    fits = identify_legs(stances, bounds=study.bounds, bootstrap=study.bootstrap, seed=study.seed)
    summary: dict = {"legs": {}, "truth": truth_of or None, "recovered_vs_true": {}, "messages": [],
                     "data": {"source": source, "n_stances": {}}}
    for leg, fit in fits.items():
        found = fit.as_dict()
        summary["legs"][leg] = found
        if leg in truth_of:
            summary["recovered_vs_true"][leg] = {k: (found[k] - v) / abs(v) for k, v in truth_of[leg].items()}
        if not fit.success:
            summary["messages"].append(f"{leg} leg: Ipopt did not converge ({fit.status})")
        mine = [s for s in stances if s.leg == leg]
        summary["data"]["n_stances"][leg] = len(mine)
        out.save_figure(plots.force_fit(mine, fit.L0, fit.K, fit.D,
                                        title=f"Eq. 1 fit, {leg} leg: K {fit.K / 1e3:.2f} kN/m, D {fit.D:.1f} N s/m, "
                                              f"L0 {fit.L0:.3f} m"),
                        f"force_fit_{leg}.png")
        out.write_npz(f"stances/{leg}.npz", **{
            f"{i}_{name}": getattr(s, name) for i, s in enumerate(mine)
            for name in ("t_s", "length_m", "length_rate_m_per_s", "force_n", "com_m", "cop_m", "grf_n")})
    summary["paper_force_error_pct"] = list(table1()["sprinter_1e90"].paper_force_error_pct)
    summary["success"] = all(f.success for f in fits.values())
    return summary


RUNNERS = {"forward": run_forward, "identify": run_identify}


def run_study(study: Study, out: RunFolder, *, progress: Progress = quiet) -> dict:
    """Run any study kind; returns the summary (with ``kind`` and ``name`` filled in)."""
    summary = RUNNERS[study.kind](study, out, progress=progress)
    summary = {"kind": study.kind, "name": study.name, "description": study.description, **summary}
    return summary
