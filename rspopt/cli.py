"""The ``rspopt`` command line.

``rspopt solve PROBLEM.toml`` validates the problem, runs it and writes ``results/<name>/``;
``rspopt check PROBLEM.toml`` only validates. Bad input is one line on stderr and exit status 2
(``--debug`` shows the traceback); a failed solve exits with status 1 after writing its run
folder, which says so.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Sequence

from . import __version__
from .errors import InputError, SolverFailure

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rspopt", description="Design running-specific prostheses with a SLIP model.")
    p.add_argument("--version", action="version", version=f"rspopt {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("solve", help="run a problem file and write its run folder")
    s.add_argument("problem", type=Path, help="problem file (TOML)")
    s.add_argument("--results-dir", type=Path, default=Path("results"), help="parent of run folders (default: results)")
    s.add_argument("--overwrite", action="store_true", help="replace an existing run folder once the new one is complete")
    s.add_argument("--debug", action="store_true", help="show tracebacks")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    c = sub.add_parser("check", help="validate a problem file without solving")
    c.add_argument("problem", type=Path)
    c.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _solve(args: argparse.Namespace) -> int:
    from .problem import load_problem
    from .runfolder import RunFolder
    from .studies import run_study

    study = load_problem(args.problem)

    def progress(line: str) -> None:
        if not args.quiet:
            print(f"[rspopt] {line}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    with RunFolder(args.results_dir, study.name, overwrite=args.overwrite) as out:
        progress(f"{study.kind} study '{study.name}' -> {out.final}")
        out.write_toml("problem.toml", study.resolved)
        summary = run_study(study, out, progress=progress)
        summary["wall_time_s"] = time.perf_counter() - t0
        out.write_json("summary.json", summary)
    print(f"{'ok' if summary.get('success') else 'FAILED'}: {study.name} -> {out.final}")
    for line in summary.get("messages", []):
        print(f"  {line}")
    if "sprint_time_s" in summary and isinstance(summary["sprint_time_s"], dict):
        print("  sprint_time_s: " + json.dumps({k: (round(v, 4) if v == v else None) for k, v in summary["sprint_time_s"].items()}))
    return 0 if summary.get("success") else 1


def _check(args: argparse.Namespace) -> int:
    from .problem import load_problem

    study = load_problem(args.problem)
    print(f"ok: {args.problem} is a valid {study.kind} problem named '{study.name}'")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rspopt`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return {"solve": _solve, "check": _check}[args.command](args)
    except InputError as err:
        if args.debug:
            raise
        print(f"rspopt: error: {err.one_line()}", file=sys.stderr)
        return 2
    except SolverFailure as err:
        if args.debug:
            raise
        print(f"rspopt: solve failed: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("rspopt: interrupted; nothing was written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
