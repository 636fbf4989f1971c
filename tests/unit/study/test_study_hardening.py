"""Issue 13 items 3 and 8 on sweeps: a resume refuses changed input files (naming the file) and
another trimopt version, two sweeps cannot write the same results at once, CSV rows in point order."""

import csv
import shutil
from pathlib import Path

import pytest
from helpers import MODELS

from trimopt.errors import ModelError
from trimopt.study import run_sweep
from trimopt.study.store import ResultStore, result_paths

COLUMNS = ["point", "mach", "success", "status", "message"]


def meta(**extra):
    return {"case": "c.toml", "parameters": [{"name": "mach", "key": "condition.mach", "values": [0.5, 0.6, 0.7]}],
            "points": [{"point": i, "parameters": {"mach": 0.5 + 0.1 * i}} for i in range(3)],
            "chunks": [[0, 1, 2]], "columns": COLUMNS, "angular": [], **extra}


def test_second_store_on_the_same_results_is_refused(tmp_path):
    stem = tmp_path / "run"
    first = ResultStore(stem, meta())
    try:
        with pytest.raises(ModelError, match="another sweep") as info:
            ResultStore(stem, meta(), resume=True)
        assert str(result_paths(stem)["lock"]) in str(info.value)
    finally:
        first.close()
    assert not result_paths(stem)["lock"].exists()
    ResultStore(stem, meta(), resume=True).close()  # released on close


def test_csv_rows_in_point_order(tmp_path):
    stem = tmp_path / "run"
    with ResultStore(stem, meta()) as store:
        for i in (2, 0, 1):  # solve order
            store.append({"point": i, "parameters": {"mach": 0.5 + 0.1 * i}, "success": True, "status": "ok",
                          "message": ""})
    with open(result_paths(stem)["csv"], newline="") as fh:
        assert [int(r["point"]) for r in csv.DictReader(fh)] == [0, 1, 2]


def test_resume_refuses_another_version(tmp_path):
    stem = tmp_path / "run"
    ResultStore(stem, meta(trimopt_version="0.0.1")).close()
    with pytest.raises(ModelError, match="0.0.1"):
        ResultStore(stem, meta(trimopt_version="9.9"), resume=True)


@pytest.fixture
def sweep_copy(tmp_path):
    """A 3-point Mach sweep of the linear cruise case, case and aircraft copied so they can be edited."""
    shutil.copy(MODELS / "linear_demo.toml", tmp_path / "aircraft.toml")
    case = (MODELS / "cases" / "linear_cruise.toml").read_text().replace('"../linear_demo.toml"', '"aircraft.toml"')
    (tmp_path / "case.toml").write_text(case)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('case = "case.toml"\n[[parameters]]\nkey = "condition.mach"\nrange = [0.5, 0.7, 3]\n')
    return sweep


def test_resume_refuses_an_edited_aircraft(sweep_copy, tmp_path):
    """The issue: the aircraft edited between a kill and the resume mixed 60 t and 70 t points."""
    out = tmp_path / "out" / "s"
    summary = run_sweep(sweep_copy, out)
    assert summary.n_ok == 3
    stored = Path(result_paths(out)["meta"]).read_text()
    assert "aircraft.toml" in stored and "trimopt_version" in stored
    ac = tmp_path / "aircraft.toml"
    text = ac.read_text()
    ac.write_text(text + "\n# edited after the kill\n")
    with pytest.raises(ModelError, match="changed since") as info:
        run_sweep(sweep_copy, out, resume=True)
    assert str(ac.resolve()) in str(info.value)
    ac.write_text(text)  # restored: the resume goes through
    assert run_sweep(sweep_copy, out, resume=True).n_resumed == 3


def test_point_warnings_are_recorded_and_shown_once(tmp_path):
    """A warning raised while a point is set up (here: Mach 0.95, outside the linear model's stated
    range, reached by retargeting a reused case) is kept in the point's record and re-issued once by
    the driver instead of being printed by the worker."""
    import warnings

    from trimopt.study import load_records

    sweep = tmp_path / "s.toml"
    sweep.write_text(f'case = "{(MODELS / "cases" / "linear_cruise.toml").as_posix()}"\n[[parameters]]\n'
                     'key = "condition.mach"\nvalues = [0.6, 0.95]\n')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_sweep(sweep, tmp_path / "out" / "s")
    recs = {r["parameters"]["mach"]: r for r in load_records(tmp_path / "out" / "s")}
    assert recs[0.6]["warnings"] == []
    assert any("Mach 0.95" in w for w in recs[0.95]["warnings"])
    assert any("Mach 0.95" in str(w.message) for w in caught)


@pytest.mark.parametrize("workers", [1, 2])
def test_points_beyond_the_validity_limits_give_one_warning_for_the_sweep(tmp_path, workers):
    """The transport's [limits] CL_max is 0.78 at Mach 0.85 [ASSUMED]: of CL = 0.5, 0.9, 1.0 and 1.1 the last three
    trim beyond it. A single trim warns per point; the sweep records each point's warning and lists the points in
    its summary, and shows one warning for all of them (their count, where they are listed, the first one),
    beside its other warnings (shown as before)."""
    import json
    import warnings

    from trimopt.case import load_case
    from trimopt.errors import TrimoptWarning
    from trimopt.study import load_records
    from trimopt.study.runner import format_summary

    case = MODELS / "cases" / "transport_cruise.toml"
    with pytest.warns(TrimoptWarning, match="CL 1.1 exceeds the model's CL_max 0.78 at Mach 0.85"):
        load_case(case, overrides={"condition.CL": 1.1}).run()  # `trimopt trim`: its own warning
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'case = "{case.as_posix()}"\n[[parameters]]\nkey = "condition.CL"\n'
                     'values = [0.5, 0.9, 1.0, 1.1]\n')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        summary = run_sweep(sweep, tmp_path / "out" / "s", workers=workers, chunks=2)
    records = {r["point"]: r for r in load_records(tmp_path / "out" / "s")}
    assert summary.success and [o["point"] for o in summary.outside_validity] == [1, 2, 3]
    for p in (1, 2, 3):  # each point's record keeps its own warning
        (note,) = records[p]["result"]["extra"]["validity"]
        assert [w for w in records[p]["warnings"] if w.endswith(note)] == [w for w in records[p]["warnings"]
                                                                           if "CL_max" in w] != []
    assert not any("CL_max" in w for w in records[0]["warnings"])
    shown = [str(w.message) for w in caught if issubclass(w.category, TrimoptWarning)]
    limits = [w for w in shown if "CL_max" in w]
    assert len(limits) == 1, shown
    (one,) = limits
    assert one.startswith(f"{summary.paths['summary']}, key 'outside_validity': 3 trimmed point(s) lie beyond "
                          "the aircraft's validity limits, listed under this key; the first: point 1 [CL=0.9]: ")
    assert one.endswith(records[1]["result"]["extra"]["validity"][0])
    assert json.loads(Path(summary.paths["summary"]).read_text())["outside_validity"] == summary.outside_validity
    assert "3 trimmed point(s) lie beyond the aircraft's validity limits" in format_summary(summary)


def test_a_resumed_sweep_counts_every_point_beyond_the_validity_limits(tmp_path):
    """The one warning counts the points of the summary, those solved before the resume included, and says how
    many of them this run solved."""
    import warnings

    from trimopt.errors import TrimoptWarning

    case = MODELS / "cases" / "transport_cruise.toml"
    sweep = tmp_path / "s.toml"
    body = f'case = "{case.as_posix()}"\n[[parameters]]\nkey = "condition.CL"\nvalues = [0.9, 1.0, 1.1]\n'
    sweep.write_text(body)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_sweep(sweep, tmp_path / "out" / "s")
    first = [str(w.message) for w in caught if "CL_max" in str(w.message)]
    assert len(first) == 1 and ": 3 trimmed point(s) lie beyond" in first[0]
    jsonl = result_paths(tmp_path / "out" / "s")["jsonl"]
    lines = jsonl.read_text().splitlines(keepends=True)
    jsonl.write_text("".join(lines[:2]))  # the last point lost: resumed
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        summary = run_sweep(sweep, tmp_path / "out" / "s", resume=True)
    again = [str(w.message) for w in caught if issubclass(w.category, TrimoptWarning) and "CL_max" in str(w.message)]
    assert summary.n_resumed == 2 and len(summary.outside_validity) == 3
    assert len(again) == 1 and ": 3 trimmed point(s) lie beyond the aircraft's validity limits (1 solved in this " \
        "run), listed under this key; the first: point 2 [CL=1.1]: " in again[0]


def test_results_folder_blocked_by_a_file(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ModelError, match="is a file, not a folder") as info:
        ResultStore(tmp_path / "afile" / "sub" / "run", meta())
    assert str(tmp_path / "afile") in str(info.value)


def test_full_disk_during_a_sweep_names_the_file(tmp_path, monkeypatch):
    """Appending a point on a full disk: the OSError names the results file; atomic rewrites leave no
    temporary behind."""
    import errno

    import trimopt.study.store as store_mod

    stem = tmp_path / "run"
    store = ResultStore(stem, meta())

    def full(fd, line, fsync):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store_mod, "_append_line", full)
    with pytest.raises(OSError) as info:
        store.append({"point": 0, "parameters": {"mach": 0.5}, "success": True, "status": "ok", "message": ""})
    assert info.value.filename == str(result_paths(stem)["jsonl"])

    def no_replace(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store_mod.os, "replace", no_replace)
    with pytest.raises(OSError) as info:
        store_mod.write_atomic(tmp_path / "x.json", "{}")
    assert info.value.filename == str(tmp_path / "x.json")
    assert not list(tmp_path.glob("*.tmp"))
    monkeypatch.undo()
    store.close()


def test_input_files_include_files_named_in_the_model(tmp_path):
    """Camber tables, AVL or external model files named anywhere in the case or aircraft are hashed."""
    from trimopt.study.check import _referenced_files

    (tmp_path / "root.dat").write_text("0 0\n1 0\n")
    (tmp_path / "tip.dat").write_text("0 0\n1 0\n")
    data = {"surfaces": [{"sections": [{"camber_file": "root.dat"}, {"camber_file": "tip.dat"}]}],
            "coupling": {"external": {"loads": ["{python}", "-m", "x"]}}, "name": "not a file"}
    found = set()
    _referenced_files(data, tmp_path, found)
    assert found == {(tmp_path / "root.dat").resolve(), (tmp_path / "tip.dat").resolve()}


def test_append_after_close_names_the_results(tmp_path):
    """A record appended to closed results is a ModelError naming the JSON-lines file (was a TypeError on the
    closed descriptor); the results written before stay as they were."""
    stem = tmp_path / "run"
    store = ResultStore(stem, meta())
    store.append({"point": 0, "parameters": {"mach": 0.5}, "success": True, "status": "ok", "message": ""})
    store.close()
    with pytest.raises(ModelError, match="results are closed") as info:
        store.append({"point": 1, "parameters": {"mach": 0.6}, "success": True, "status": "ok", "message": ""})
    assert str(result_paths(stem)["jsonl"]) in str(info.value)
    assert len(result_paths(stem)["jsonl"].read_text().splitlines()) == 1
