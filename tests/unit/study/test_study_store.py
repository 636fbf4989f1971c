"""Resumable results store: atomic appends, torn last lines, duplicates, plan checks, CSV from JSON lines."""

import csv
import json

import pytest

from trimopt.errors import ModelError
from trimopt.study.store import ResultStore, csv_row, load_records, read_jsonl, result_paths, results_stem

COLUMNS = ["point", "mach", "success", "status", "alpha", "alpha_deg", "D", "message"]


def meta(n=4):
    return {"case": "c.toml", "parameters": [{"name": "mach", "key": "condition.mach", "values": [0.5] * n}],
            "points": [{"point": i, "parameters": {"mach": 0.5 + 0.1 * i}} for i in range(n)],
            "chunks": [[0, 1], [3, 2]], "columns": COLUMNS, "angular": ["alpha"]}


def record(i, success=True):
    return {"point": i, "parameters": {"mach": 0.5 + 0.1 * i}, "success": success,
            "status": "quality_tolerance" if success else "bound_blocked", "message": "a, \"quoted\" message",
            "result": {"inputs": {"alpha": 0.01 * i, "V": 200.0}, "outputs": {"D": 1000.0 + i},
                       "trim_inputs": ["alpha"]}}


def csv_points(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [int(r["point"]) for r in rows], rows


def test_append_and_read_back(tmp_path):
    stem = tmp_path / "run"
    with ResultStore(stem, meta()) as store:
        store.append(record(0))
        store.append(record(1, success=False))
        store.append(record(1))  # a point is stored once
    recs = load_records(stem)
    assert [r["point"] for r in recs] == [0, 1] and recs[1]["success"] is False
    points, rows = csv_points(result_paths(stem)["csv"])
    assert points == [0, 1]
    assert float(rows[1]["alpha_deg"]) == pytest.approx(0.57295779513, rel=1e-10)
    assert rows[0]["message"] == 'a, "quoted" message' and rows[0]["success"] == "true"


def test_existing_results_need_resume_or_overwrite(tmp_path):
    stem = tmp_path / "run"
    ResultStore(stem, meta()).close()
    with pytest.raises(ModelError, match="--resume"):
        ResultStore(stem, meta())
    ResultStore(stem, meta(), overwrite=True).close()


def test_resume_cuts_torn_line_drops_duplicates_and_rebuilds_csv(tmp_path):
    stem = tmp_path / "run"
    paths = result_paths(stem)
    with ResultStore(stem, meta()) as store:
        for i in (0, 1, 3):
            store.append(record(i))
    with open(paths["jsonl"], "ab") as fh:  # a duplicate and a torn write, as after a kill mid-line
        fh.write((json.dumps(record(1)) + "\n").encode() + b'{"point": 2, "success": tr')
    with open(paths["csv"], "ab") as fh:
        fh.write(b"2,0.7,tr")
    with ResultStore(stem, meta(), resume=True) as store:
        assert sorted(store.done) == [0, 1, 3]
        store.append(record(2))
    recs, _ = read_jsonl(paths["jsonl"])
    assert sorted(r["point"] for r in recs) == [0, 1, 2, 3]
    points, _ = csv_points(paths["csv"])
    assert sorted(points) == [0, 1, 2, 3] and len(points) == 4


def test_garbled_final_line_counts_as_torn_but_not_in_the_middle(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps(record(0)) + "\n" + "{not json\n")
    recs, valid = read_jsonl(path)
    assert [r["point"] for r in recs] == [0] and valid == len(json.dumps(record(0))) + 1
    path.write_text("{not json\n" + json.dumps(record(0)) + "\n")
    with pytest.raises(ModelError) as info:
        read_jsonl(path)
    assert info.value.key == "line 1"


def test_resume_refuses_results_of_another_sweep(tmp_path):
    stem = tmp_path / "run"
    ResultStore(stem, meta()).close()
    other = meta()
    other["points"][0]["parameters"]["mach"] = 0.45
    with pytest.raises(ModelError, match="different sweep") as info:
        ResultStore(stem, other, resume=True)
    assert info.value.key == "points"


def test_resume_keeps_the_stored_plan(tmp_path):
    stem = tmp_path / "run"
    ResultStore(stem, meta()).close()
    changed = dict(meta(), chunks=[[0, 1, 2, 3]])
    with ResultStore(stem, changed, resume=True) as store:
        assert store.meta["chunks"] == [[0, 1], [3, 2]]


def test_results_stem_rules(tmp_path):
    assert results_stem(None, "mach") == results_stem("out/mach", "x")
    assert results_stem(tmp_path, "mach") == tmp_path / "mach"
    assert results_stem(str(tmp_path / "new") + "/", "mach") == tmp_path / "new" / "mach"
    assert results_stem(tmp_path / "a.csv", "m") == tmp_path / "a"
    assert results_stem(tmp_path / "a.jsonl", "m") == tmp_path / "a"


def test_csv_row_for_a_failed_point_without_result():
    rec = {"point": 5, "parameters": {"mach": 0.9}, "success": False, "status": "bad_input", "message": "m",
           "result": None}
    assert csv_row(rec, COLUMNS, {"alpha"}) == ["5", "0.9", "false", "bad_input", "", "", "", "m"]


def test_appended_results_are_synced_in_groups_and_at_the_close(tmp_path, monkeypatch):
    """Fast points share an fsync (at most one per SYNC_INTERVAL, the files' descriptors only), a point slower
    than the interval is synced when it is recorded, and the close syncs what is left; ``fsync=False``
    never syncs the appended lines."""
    import trimopt.study.store as store_mod

    synced = []
    real = store_mod.os.fsync
    monkeypatch.setattr(store_mod.os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    clock = [100.0]
    monkeypatch.setattr(store_mod.time, "monotonic", lambda: clock[0])
    store = ResultStore(tmp_path / "run", meta())
    appended = {store._fd_jsonl, store._fd_csv}
    synced.clear()
    store.append(record(0))
    store.append(record(1))
    assert synced == []  # within the interval: written, not synced
    clock[0] += store_mod.SYNC_INTERVAL
    store.append(record(2))
    assert sorted(synced) == sorted(appended)  # both files, once
    synced.clear()
    clock[0] += 0.1
    store.append(record(3))
    assert synced == []
    store.close()
    assert appended <= set(synced)  # the close syncs the appended lines (and writes the CSV atomically)
    assert [r["point"] for r in load_records(tmp_path / "run")] == [0, 1, 2, 3]
    with ResultStore(tmp_path / "fast", meta(), fsync=False) as fast:
        synced.clear()  # (the files written atomically when the store opened are synced)
        clock[0] += 10 * store_mod.SYNC_INTERVAL
        fast.append(record(0))
        assert synced == []


def test_a_slow_point_is_synced_when_recorded_and_a_failed_sync_at_the_close_is_raised(tmp_path, monkeypatch):
    """A record whose point took SYNC_INTERVAL or longer is fsync-ed at once, inside the interval; an fsync that
    fails at the close raises an OSError naming the results file, after the files are closed and the lock
    released (a second sweep can take the results)."""
    import errno

    import trimopt.study.store as store_mod

    synced = []
    real = store_mod.os.fsync
    monkeypatch.setattr(store_mod.os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    monkeypatch.setattr(store_mod.time, "monotonic", lambda: 100.0)  # no time passes
    store = ResultStore(tmp_path / "run", meta())
    appended = {store._fd_jsonl, store._fd_csv}
    synced.clear()
    store.append({**record(0), "wall_time": 0.5 * store_mod.SYNC_INTERVAL})
    assert synced == []
    store.append({**record(1), "wall_time": store_mod.SYNC_INTERVAL})
    assert sorted(synced) == sorted(appended)
    store.append(record(2))

    def failing(fd):
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(store_mod.os, "fsync", failing)
    with pytest.raises(OSError) as info:
        store.close()
    assert info.value.filename == str(result_paths(tmp_path / "run")["jsonl"])
    assert store._fd_jsonl is None and store._fd_lock is None and not result_paths(tmp_path / "run")["lock"].exists()
    monkeypatch.setattr(store_mod.os, "fsync", real)
    assert [r["point"] for r in load_records(tmp_path / "run")] == [0, 1, 2]
