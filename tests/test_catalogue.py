"""The SQLite results catalogue: schema, atomic batches, NaN as null, identity of a study, readers;
its deterministic export (``catalogue.csv``)."""

from __future__ import annotations

import json
import math
import sqlite3

import pytest

from rspopt.errors import InputError
from rspopt.study.catalogue import Catalogue, PointRecord, export_text, read_export, read_points, write_export

SHARED_FIXTURES = False  # its tests are spread over the xdist workers one by one (tests/conftest.py)

PATHS = ("blades[0].K", "subject.mass_kg")


def _rec(i: int, status: str = "ok", objective: float | None = 8.5, **figures) -> PointRecord:
    return PointRecord(i, {"blades[0].K": 1.0e4 + i, "subject.mass_kg": 66.5}, status, objective,
                       figures or {"sprint_time_s": {"b": objective}}, None, 1e-3, "host:1")


def _open(path, fingerprint="abc", n=10) -> Catalogue:
    return Catalogue(path, parameters=PATHS, fingerprint=fingerprint, n_points=n)


def test_rows_round_trip_with_one_column_per_parameter(tmp_path):
    path = tmp_path / "c.sqlite"
    with _open(path) as cat:
        assert cat.done_ids() == set()
        assert cat.add([_rec(0), _rec(1, "fell", None), _rec(2)]) == 3
        assert cat.done_ids() == {0, 1, 2}
        assert cat.counts() == {"fell": 1, "ok": 2}
        assert cat.records()[1] == _rec(1, "fell", None)
    con = sqlite3.connect(path)
    meta = dict(con.execute("SELECT key, value FROM meta"))
    assert meta["fingerprint"] == "abc" and json.loads(meta["parameters"]) == list(PATHS) and meta["n_points"] == "10"
    assert con.execute('SELECT "p.blades[0].K", "p.subject.mass_kg" FROM points WHERE id = 2').fetchone() == (10002.0, 66.5)
    con.close()


def test_nan_is_stored_as_null_never_as_a_number(tmp_path):
    path = tmp_path / "c.sqlite"
    with _open(path) as cat:
        cat.add([_rec(0, "stopped", float("nan"), sprint_time_s={"b": float("nan")}, peak=[1.0, float("inf")])])
    con = sqlite3.connect(path)
    objective, figures = con.execute("SELECT objective, figures FROM points").fetchone()
    con.close()
    assert objective is None
    assert "NaN" not in figures and "Infinity" not in figures
    assert json.loads(figures) == {"peak": [1.0, None], "sprint_time_s": {"b": None}}


def test_a_batch_is_all_or_nothing(tmp_path):
    with _open(tmp_path / "c.sqlite") as cat:
        cat.add([_rec(0)])
        with pytest.raises(sqlite3.IntegrityError):
            cat.add([_rec(1), _rec(0)])  # 0 is already there: the whole batch is refused
        assert cat.done_ids() == {0}


def test_reopening_checks_the_study_fingerprint(tmp_path):
    path = tmp_path / "c.sqlite"
    with _open(path) as cat:
        cat.add([_rec(0)])
    with _open(path) as cat:  # same study: resumes with what is there
        assert cat.done_ids() == {0}
    with pytest.raises(InputError, match="different study") as info:
        _open(path, fingerprint="other")
    assert info.value.file == str(path)


def test_not_a_catalogue_is_an_input_error(tmp_path):
    path = tmp_path / "c.sqlite"
    path.write_bytes(b"this is not a database at all" * 100)
    with pytest.raises(InputError, match="not an SQLite catalogue"):
        _open(path)
    with pytest.raises(InputError, match="no such catalogue"):
        read_points(tmp_path / "missing.sqlite")


def test_a_reader_sees_committed_points_while_the_writer_is_open(tmp_path):
    path = tmp_path / "c.sqlite"
    cat = _open(path)
    try:
        assert cat._con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        cat.add([_rec(0), _rec(1)])
        assert [r.id for r in read_points(path)] == [0, 1]  # WAL: readers do not block, nor wait
        cat.add([_rec(2)])
        assert [r.id for r in read_points(path)] == [0, 1, 2]
    finally:
        cat.close(finalize=True)
    assert not (tmp_path / "c.sqlite-wal").exists()
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    con.close()
    rec = read_points(path)[2]
    assert math.isclose(rec.parameters["blades[0].K"], 10002.0) and rec.worker == "host:1"


# ------------------------------------------------------------------------------------------
# The export
# ------------------------------------------------------------------------------------------


def _awkward(i: int, worker: str, elapsed_s: float) -> PointRecord:
    # Floats whose 10-digit text would not read back, an int beside a float, text with a comma,
    # a quote and a newline-free error, NaN, a nested mapping and a timing among the figures.
    return PointRecord(i, {"blades[0].K": 0.1 + 0.2 * i, "subject.mass_kg": 60 + i}, "ok" if i % 2 else "fell",
                       (1 / 3 + i) if i % 2 else float("nan"),
                       {"K": 1e-300 * (i + 1), "n": i, "message": 'apex 1.02, "low"', "by_blade": {"b": 2 ** 0.5},
                        "solve_time_s": elapsed_s, "ok": bool(i % 2)}, None if i % 2 else "fell at step 3, x = 2 m",
                       elapsed_s, worker)


def test_the_export_depends_on_the_points_only_and_reads_back_exactly(tmp_path):
    first = [_awkward(i, "host:1", 0.1 * i) for i in range(5)]
    again = [_awkward(i, f"other:{i}", 9.0 + i) for i in (3, 0, 4, 2, 1)]  # other workers, times, order
    text = export_text(first, PATHS)
    assert export_text(again, PATHS) == text
    assert text.splitlines()[0] == "id,p.blades[0].K,p.subject.mass_kg,status,objective,error,figures"
    assert "host" not in text and "solve_time_s" not in text and "NaN" not in text
    back = read_export(write_export(tmp_path / "catalogue.csv", again, PATHS))
    assert [r.id for r in back] == [0, 1, 2, 3, 4]
    for r, o in zip(back, first):
        figures = {k: v for k, v in o.figures.items() if k != "solve_time_s"}
        assert (r.parameters, r.status, r.figures, r.error) == (o.parameters, o.status, figures, o.error)
        assert r.objective == (None if math.isnan(o.objective) else o.objective)  # exactly: == on floats
        assert type(r.parameters["subject.mass_kg"]) is int and r.worker == "" and r.elapsed_s == 0.0


def test_the_export_of_a_catalogue_equals_the_export_of_its_records(tmp_path):
    with _open(tmp_path / "c.sqlite") as cat:
        cat.add([_awkward(2, "host:1", 1.0), _awkward(0, "host:2", 2.0)])
        cat.add([_awkward(1, "host:1", 3.0)])
        stored = cat.records()
    assert export_text(stored, PATHS) == export_text([_awkward(i, "x", 0.0) for i in range(3)], PATHS)


def test_a_cut_or_foreign_export_is_an_input_error_naming_the_line(tmp_path):
    path = write_export(tmp_path / "catalogue.csv", [_awkward(i, "h", 0.0) for i in range(3)], PATHS)
    text = path.read_text()
    path.write_text(text[: text.rindex(",") ])  # cut inside the last row's figures
    with pytest.raises(InputError, match="line 4 is not a point") as info:
        read_export(path)
    assert info.value.file == str(path)
    path.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="not a study catalogue export"):
        read_export(path)
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff" * 50)
    with pytest.raises(InputError, match="not a study catalogue export"):
        read_export(path)
    with pytest.raises(InputError, match="no such catalogue export"):
        read_export(tmp_path / "missing.csv")
