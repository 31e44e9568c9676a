"""The run's own accounting (rspopt.accounting): what it counts is what happened."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rspopt import accounting
from rspopt.slip.simulate import InitialState, simulate_sprint

from forward_problems import forward_text  # noqa: E402  (tests/)

SHARED_FIXTURES = False  # its tests are spread over the xdist workers one by one (tests/conftest.py)

REPO = Path(__file__).resolve().parents[1]


def test_timed_adds_wall_time_once_for_nested_blocks():
    before = accounting.ledger()["figures"]
    with accounting.timed("figures"):
        with accounting.timed("figures"):
            time.sleep(0.05)
    after = accounting.ledger()["figures"]
    assert after["count"] == before["count"] + 1
    assert 0.05 <= after["seconds"] - before["seconds"] < 0.5
    with pytest.raises(ValueError, match="unknown accounting category"):
        with accounting.timed("lunch"):
            pass


def test_a_sprint_and_an_nlp_solve_are_counted_where_they_run(sprinter):
    import casadi as ca

    from rspopt.ipopt import build_solver, ipopt_options, solve_nlp

    before = accounting.ledger()
    simulate_sprint(sprinter, InitialState.at_touchdown(sprinter, 7.11))
    x = ca.SX.sym("x", 2)
    solver = build_solver("t", {"x": x, "f": (x[0] - 1) ** 2 + (x[1] - 2) ** 2}, ipopt_options(tol=1e-10, max_iter=50))
    res = solve_nlp(solver, x0=[0.0, 0.0], tolerance=1e-8)
    after = accounting.ledger()
    assert res.success
    for cat in ("integrator", "derivatives", "solver"):
        assert after[cat]["count"] == before[cat]["count"] + 1, cat
        assert after[cat]["seconds"] > before[cat]["seconds"], cat
    assert after["solver"]["seconds"] - before["solver"]["seconds"] <= res.solve_time_s + 1e-3


def test_the_ledger_is_written_at_exit_only_when_asked(tmp_path):
    out = tmp_path / "acc.json"
    code = ("from rspopt.accounting import timed\n"
            "with timed('integrator'):\n    sum(range(1000))\n")
    env = dict(os.environ, RSPOPT_ACCOUNTING=str(out))
    subprocess.run([sys.executable, "-c", code], env=env, check=True, cwd=REPO)
    ledger = json.loads(out.read_text())
    assert ledger["integrator"]["count"] == 1 and set(ledger) == set(accounting.CATEGORIES)
    env.pop("RSPOPT_ACCOUNTING")
    out.unlink()
    subprocess.run([sys.executable, "-c", code], env=env, check=True, cwd=REPO)
    assert not out.exists()


STUDY = forward_text(name="acc_study") + """
[study]
method = "grid"
chunk_size = 2
[[study.parameters]]
path = "blades[0].K"
values = [1.5e4, 1.7e4, 1.9e4, 2.1e4, 2.3e4, 2.5e4]
"""


@pytest.mark.slow  # about 2 s
def test_a_studys_worker_processes_are_in_the_ledger_written_at_exit(tmp_path):
    """Six points, each one sprint, on two worker processes: the coordinator simulates nothing
    itself, so every integrator second and count in its ledger came back from a worker."""
    problem, out = tmp_path / "acc_study.toml", tmp_path / "acc.json"
    problem.write_text(STUDY)
    env = dict(os.environ, RSPOPT_ACCOUNTING=str(out))
    rspopt = Path(sys.executable).with_name("rspopt")
    proc = subprocess.run([str(rspopt), "solve", str(problem), "--results-dir", str(tmp_path / "res"), "--workers",
                           "2", "--quiet", "--no-report"], env=env, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    ledger = json.loads(out.read_text())
    assert ledger["integrator"]["count"] == 6
    assert ledger["integrator"]["seconds"] == ledger["integrator"]["worker_seconds"] > 0


def test_merge_adds_another_processs_ledger_and_refuses_unknown_categories():
    before = accounting.ledger()
    delta = {c: {"seconds": 0.0, "count": 0} for c in accounting.CATEGORIES}
    delta["solver"] = {"seconds": 1.5, "count": 3}
    accounting.merge(delta)
    after = accounting.ledger()
    assert after["solver"]["count"] == before["solver"]["count"] + 3
    assert after["solver"]["seconds"] == pytest.approx(before["solver"]["seconds"] + 1.5)
    assert after["solver"]["worker_seconds"] == pytest.approx(before["solver"]["worker_seconds"] + 1.5)
    assert accounting.since(before)["solver"] == {"seconds": pytest.approx(1.5), "count": 3}
    with pytest.raises(ValueError, match="unknown accounting categories"):
        accounting.merge({"lunch": {"seconds": 1.0, "count": 1}})


# The CI's install runs `rspopt warm-up` itself (README); this check that it leaves nothing to
# compile starts from an empty cache, which costs a quarter of the suite's 150 s budget.
@pytest.mark.slow
@pytest.mark.regenerate(reason="compiles the simulator and the inverse kinematics from an empty cache (about 25 s)")
def test_warm_up_leaves_nothing_for_the_first_solve_to_compile(tmp_path):
    """After ``rspopt warm-up`` into an empty Numba cache, a process that runs every compiled
    path of the simulator (one sprint, a K x D grid, a trajectory) compiles nothing."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    rspopt = Path(sys.executable).with_name("rspopt")
    done = subprocess.run([str(rspopt), "warm-up"], env=env, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"ok: the simulator's machine code is in {tmp_path / 'numba'}")
    code = ("from rspopt.params import Biped, table1_recording\n"
            "from rspopt.slip import simulate as S\n"
            "rec = table1_recording('sprinter_1e90'); b = Biped(66.5, rec.prosthetic, rec.intact)\n"
            "start = S.InitialState.at_touchdown(b, 7.0)\n"
            "S.simulate_sprint(b, start, touchdown='descending').trajectory(sample_dt_s=1e-3)\n"
            "S.sprint_time_grid(b, start, [1.5e4, 2.0e4], [5.0, 50.0])\n"
            "misses = {n: sum(getattr(S, n).stats.cache_misses.values()) for n in ('_run', '_grid', '_stance_samples')}\n"
            "hits = {n: sum(getattr(S, n).stats.cache_hits.values()) for n in ('_run', '_grid', '_stance_samples')}\n"
            "print(misses, hits)\n"
            "assert not any(misses.values()) and all(hits.values()), (misses, hits)\n")
    run = subprocess.run([sys.executable, "-c", code], env=env, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    # The inverse kinematics too: a whole-body run's first IK would compile for about 12 s.
    assert f"ok: the inverse kinematics' machine code is in {tmp_path / 'numba'}" in done.stdout
    code = ("import numpy as np\n"
            "from rspopt.params import paper_subject\n"
            "from rspopt.wholebody import kinematics as K\n"
            "from rspopt.wholebody.human import build_human\n"
            "h = build_human(paper_subject())\n"
            "m = K.synthetic_motion(h, np.arange(4) * 0.005, speed_m_per_s=7.0, amplitude_rad=0.2, seed=4)\n"
            "K.solve_ik(h, K.body_trajectory(h, m.q, m.v, m.a).marker_positions_m)\n"
            "f = K._fit_frame_compiled\n"
            "print(f.stats.cache_misses, f.stats.cache_hits)\n"
            "assert not sum(f.stats.cache_misses.values()) and sum(f.stats.cache_hits.values())\n")
    run = subprocess.run([sys.executable, "-c", code], env=env, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
