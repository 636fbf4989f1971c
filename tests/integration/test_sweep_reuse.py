"""Case reuse and the sensitivity predictors inside whole sweeps: the same numbers as fresh loads."""

from pathlib import Path

import pytest

from trimopt.study import load_records, run_sweep

CASES = Path(__file__).resolve().parents[2] / "models" / "cases"

GRID = """
[[parameters]]
key = "condition.altitude"
range = [4000.0, 11000.0, 5]
[[parameters]]
key = "condition.mach"
range = [0.45, 0.75, 4]
"""


def sweep(tmp_path, body=GRID, case="linear_cruise.toml"):
    path = tmp_path / "s.toml"
    path.write_text(f'case = "{(CASES / case).as_posix()}"\n' + body)
    return path


def by_point(stem):
    return {r["point"]: r for r in load_records(stem)}


@pytest.mark.parametrize("workers", [1, 2])
def test_reused_cases_give_the_fresh_results(tmp_path, workers):
    path = sweep(tmp_path)
    run_sweep(path, tmp_path / "fresh", workers=workers, chunks=2, predictor="secant", reuse=False, fsync=False)
    run_sweep(path, tmp_path / "reused", workers=workers, chunks=2, predictor="secant", fsync=False)
    fresh, reused = by_point(tmp_path / "fresh"), by_point(tmp_path / "reused")
    assert fresh.keys() == reused.keys() and len(fresh) == 20
    assert not any(r["reused"] for r in fresh.values())
    assert sum(r["reused"] for r in reused.values()) >= 20 - 2 * workers  # at most one load per chunk/worker
    for i, a in fresh.items():
        b = reused[i]
        assert (a["success"], a["iterations"], a["start"], a["warm_from"]) == \
            (b["success"], b["iterations"], b["start"], b["warm_from"])
        for part in ("inputs", "outputs", "residual"):
            va, vb = a["result"][part], b["result"][part]
            for k in (va if isinstance(va, dict) else range(len(va))):
                assert vb[k] == pytest.approx(va[k], rel=1e-12, abs=1e-12), (i, part, k)


def test_hermite_default_saves_iterations(tmp_path):
    path = sweep(tmp_path)
    cold = run_sweep(path, tmp_path / "cold", chunks=2, warm_start=False, fsync=False)
    secant = run_sweep(path, tmp_path / "secant", chunks=2, predictor="secant", fsync=False)
    best = run_sweep(path, tmp_path / "hermite", chunks=2, fsync=False)  # the default predictor
    assert cold.success and secant.success and best.success
    assert best.iterations < secant.iterations < cold.iterations
    records = by_point(tmp_path / "hermite")
    assert any(r["start"] == "hermite" for r in records.values())
    assert all(r["sensitivity"] and set(r["sensitivity"]) == {"altitude"} for r in records.values())
    for i, r in by_point(tmp_path / "cold").items():  # the same trimmed states
        for name, value in r["result"]["inputs"].items():
            assert records[i]["result"]["inputs"][name] == pytest.approx(value, rel=1e-7, abs=1e-9)


def test_structural_sweep_still_loads_every_point(tmp_path):
    path = sweep(tmp_path, """
[[parameters]]
name = "cg_x"
key = "aircraft.mass.cg[0]"
range = [15.0, 16.0, 3]
""")
    summary = run_sweep(path, tmp_path / "cg", fsync=False)
    assert summary.success
    records = by_point(tmp_path / "cg")
    # no point is moved to another structure: each loads its own case, except the first, whose case (cg 15.0)
    # the check of the sweep's key loaded (a serial sweep's points are solved from the check's cache)
    assert [records[i]["reused"] for i in sorted(records)] == [True, False, False]
    assert all(r["sensitivity"] is None for r in records.values())  # not retargetable: value fits only
