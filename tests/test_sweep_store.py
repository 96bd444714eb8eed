"""The results folder (torn lines, another study, reuse) and one point's outcomes, in-process."""

from __future__ import annotations

import copy

import pytest

from cdr_design.errors import OutputError
from cdr_design.sweep.columns import MEASURED, PointOutcome
from cdr_design.sweep.store import Store, columns_of, read_rows, study_id
from cdr_design.sweep.worker import run_point

COLUMNS = columns_of(("design.c",))


def row(key: str, outcome: str = "ok", c_min: float | None = 1.25) -> dict:
    r = {name: None for name, _ in MEASURED}
    r.update(key=key, outcome=outcome, c_min=c_min, N=5, message='a "quoted", comma')
    r["design.c"] = "10"
    return r


def store(tmp_path, ident="study-a") -> Store:
    s = Store(tmp_path / "r", COLUMNS, ident)
    s.check()
    s.open()
    return s


def test_rows_round_trip_with_their_types(tmp_path):
    s = store(tmp_path)
    s.append([row("a"), row("b", c_min=0.1 + 0.2)])
    back = read_rows(s.csv_path, COLUMNS)
    assert [r["key"] for r in back] == ["a", "b"]
    assert back[1]["c_min"] == 0.1 + 0.2 and back[0]["N"] == 5 and back[0]["seconds"] is None
    assert back[0]["message"] == 'a "quoted", comma'


def test_a_row_is_one_line_whatever_its_text(tmp_path):
    s = store(tmp_path)
    s.append([row("a") | {"message": "two\nlines\r\nhere"}])
    assert s.csv_path.read_text().count("\n") == 2  # the header and the row: a torn row is always the last line
    assert read_rows(s.csv_path, COLUMNS)[0]["message"] == "two lines here"


def test_a_torn_last_line_is_not_a_result_and_is_cut_before_the_next_append(tmp_path):
    s = store(tmp_path)
    s.append([row("a"), row("b")])
    data = s.csv_path.read_bytes()
    s.csv_path.write_bytes(data[:-7])  # killed in the middle of writing b
    assert set(s.done()) == {"a"}
    s.close()  # the killed run's lock went with its process
    s2 = store(tmp_path)
    s2.append([row("c")])
    assert [r["key"] for r in read_rows(s2.csv_path, COLUMNS)] == ["a", "c"]


def test_errors_and_lost_points_are_run_again(tmp_path):
    s = store(tmp_path)
    s.append([row("a", PointOutcome.ERROR.value), row("b", PointOutcome.LOST.value), row("c", PointOutcome.ASSUMPTION.value),
              row("a", PointOutcome.OK.value)])
    assert sorted(s.done()) == ["a", "c"]


def test_a_folder_of_another_study_is_refused(tmp_path):
    s = store(tmp_path)
    s.write_study({})
    with pytest.raises(OutputError, match="another study"):
        Store(tmp_path / "r", COLUMNS, "study-b").check()
    Store(tmp_path / "r", COLUMNS, "study-a").check()  # the same study goes on
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        Store(tmp_path / "f", COLUMNS, "study-a").check()


def test_a_csv_with_other_columns_is_refused(tmp_path):
    s = store(tmp_path)
    with pytest.raises(OutputError, match="other columns"):
        Store(s.folder, columns_of(("design.coupling",)), "study-a").check()


def test_study_id_depends_on_keys_order_and_columns():
    assert study_id(["a", "b"], COLUMNS) != study_id(["b", "a"], COLUMNS)
    assert study_id(["a"], COLUMNS) != study_id(["a"], columns_of(()))
    assert study_id(["a", "b"], COLUMNS) == study_id(iter(["a", "b"]), COLUMNS)


# ------------------------------------------------------------------ one point


def payload(doc: dict, *measures: str) -> dict:
    return {"document": doc, "measures": ["design", *measures], "source": "test point"}


def test_a_point_that_designs_reports_its_numbers(yf22_doc):
    r = run_point(payload(yf22_doc, "certificates", "exact"))
    assert r["outcome"] == "ok", r["message"]
    assert r["mode"] == "leader-follower" and r["N"] == 5 and r["edges"] == 5
    # c = 10 is certified by the exact route; its c_min is the grid threshold (not a certificate)
    assert r["route"] == "exact" and r["c_min"] is None and 0 < r["grid_threshold_exact"] < 1e-2
    assert r["c_min_lemma3"] == pytest.approx(9.312952, rel=1e-6) and r["c"] == 10
    assert r["c_min_spectral"] < r["c_min_lemma3"] and r["decay_rate"] > 0 and r["proof"] == "proven"
    assert "pid" in r["worker"] and r["seconds"] > 0


def test_point_outcomes_name_what_failed(yf22_doc):
    cut = copy.deepcopy(yf22_doc)
    cut["graph"]["edges"] = [[3, 2], [5, 3], [2, 4], [4, 5]]  # the leader reaches no one
    r = run_point(payload(cut))
    assert (r["outcome"], r["assumption"]) == ("assumption", "6") and "Assumption 6" in r["message"]
    low = copy.deepcopy(yf22_doc)
    low["design"]["c"] = 1
    low["design"]["coupling"] = "lemma3"
    r = run_point(payload(low))
    # infeasible, but the bounds are still measured: c = 1 is below Lemma 3's c_min = 9.31
    assert r["outcome"] == "infeasible" and "design.c" in r["message"]
    assert r["route"] == "lemma3" and r["c_min"] == pytest.approx(9.312952, rel=1e-6) and r["decay_rate"] is None
    bad = copy.deepcopy(yf22_doc)
    bad["design"]["c"] = "ten"
    r = run_point(payload(bad))
    assert r["outcome"] == "bad input" and r["message"].startswith("design.c:") and r["N"] is None
    r = run_point(payload(yf22_doc | {"system": "oops"}, "simulate"))
    assert r["outcome"] == "bad input"


def test_a_simulated_point_records_its_consensus_ratio(yf22_doc):
    r = run_point(payload(yf22_doc, "simulate"))
    assert r["outcome"] == "ok" and 0 <= r["consensus_ratio"] <= 1e-3


def test_an_unexpected_exception_is_an_error_outcome_not_a_crash(yf22_doc):
    r = run_point({"document": yf22_doc, "measures": ["design"]})  # no source: a bug in the caller
    assert r["outcome"] == "error" and r["message"].startswith("internal error (KeyError")


def test_the_progress_line_counts_done_failed_rate_eta_and_lost_workers(monkeypatch):
    import io

    from cdr_design.cli.progress import TerminalProgress
    from cdr_design.sweep import engine, session

    monkeypatch.setattr(engine.time, "monotonic", lambda: 110.0)
    stats = engine.RunStats(total=200, done=50, failed=3, seen={"a", "b", "c"}, lost={"a"}, start=100.0)
    text = session._status(stats)  # 50 points in 10 s: 5/s, 150 left: 30 s
    assert text == "50/200 points, 3 failed, 5/s, ETA 30s, 2 workers, 1 lost (their points run again)"
    stream = io.StringIO()
    bar = TerminalProgress(stream, "cdr-sweep", delay=0, interval=0)
    bar.show("a long status line")
    bar.show("short")
    # the shorter line is padded over the longer one it replaces
    assert stream.getvalue() == "\rcdr-sweep: a long status line" + "\r" + "cdr-sweep: short".ljust(29)


def test_two_runs_cannot_write_one_folder_at_once(tmp_path):
    first = store(tmp_path)  # holds the folder's lock
    second = Store(tmp_path / "r", COLUMNS, "study-a")
    second.check()  # nothing on disk tells them apart yet: the lock does
    with pytest.raises(OutputError, match="another cdr-sweep run is writing"):
        second.open()
    first.close()
    second.open()  # free again
    second.close()
