"""A sweep with ``loads = true`` on the transport pull-up: the root loads of every point equal the trimmed
state of the same point evaluated alone, the summary's envelope is the records' extremes, a failed loads
evaluation keeps the trim, and serial and 2-worker sweeps record the same loads."""

import csv
import dataclasses
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

import trimopt.study.loads
from trimopt.case import load_case
from trimopt.errors import ModelError
from trimopt.post.state import trimmed_state
from trimopt.study import load_records, result_paths, run_sweep
from trimopt.study.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "models" / "cases"
SWEEP = """
loads = true
[[parameters]]
name = "n"
key = "condition.load_factor"
range = [1.0, 2.5, 4]
[[parameters]]
key = "condition.altitude"
values = [8000.0, 9000.0, 10000.0]
"""
HALVES = ("wing", "wing_mirror", "htail", "htail_mirror", "vtail")
QUANTITIES = (("shear", "N"), ("bending", "Nm"), ("torsion", "Nm"))


def sweep_file(tmp_path, body=SWEEP, case="transport_pullup.toml"):
    path = tmp_path / "loads.toml"
    path.write_text(f'case = "{(CASES / case).as_posix()}"\n' + body)
    return path


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("loads")
    path = sweep_file(tmp)
    summary = run_sweep(path, tmp / "serial", chunks=2)
    return path, summary, {r["point"]: r for r in load_records(tmp / "serial")}, tmp / "serial"


def test_root_loads_equal_the_trimmed_state_of_the_point_alone(serial):
    path, summary, records, stem = serial
    assert summary.success and len(records) == 12
    with open(result_paths(stem)["csv"], newline="") as fh:
        rows = {int(r["point"]): r for r in csv.DictReader(fh)}
    for i, rec in records.items():
        # a fresh case, where the sweep's was moved from point to point (altitude: the density)
        case = load_case(load_sweep(path).case, overrides=rec["overrides"])
        root = trimmed_state(case, rec["result"]["inputs"]).root_loads()
        assert set(root) == set(HALVES)
        assert rec["load_content"] == "aerodynamic" and rec["loads_error"] is None
        for half in HALVES:
            for q, unit in QUANTITIES:
                col = f"{half}_root_{q}_{unit}"
                assert rec["loads"][col] == pytest.approx(root[half][q], rel=1e-9, abs=1e-9 * abs(rec["loads"][
                    "wing_root_bending_Nm"])), (i, col)
                assert float(rows[i][col]) == rec["loads"][col]
        assert rows[i]["loads_error"] == ""


def test_the_root_loads_follow_the_load_factor(serial):
    _, _, records, _ = serial
    for altitude in (8000.0, 9000.0, 10000.0):
        line = sorted((r for r in records.values() if r["parameters"]["altitude"] == altitude),
                      key=lambda r: r["parameters"]["n"])
        shear = np.array([r["loads"]["wing_root_shear_N"] for r in line])
        assert np.all(np.diff(shear) > 0)  # more lift, more root shear
        assert all(r["loads"]["wing_mirror_root_bending_Nm"] == pytest.approx(r["loads"]["wing_root_bending_Nm"],
                                                                             rel=1e-9) for r in line)  # symmetric


def test_envelope_is_the_extremes_of_the_records(serial):
    _, summary, records, stem = serial
    loads = summary.loads
    written = json.loads(result_paths(stem)["summary"].read_text())["loads"]
    assert written == json.loads(json.dumps(loads))
    assert loads["n_points"] == 12 and loads["n_failed"] == 0 and loads["content"] == ["aerodynamic"]
    cols = [f"{h}_root_{q}_{u}" for h in HALVES for q, u in QUANTITIES]
    assert loads["columns"] == cols
    for col in cols:
        values = {i: r["loads"][col] for i, r in records.items()}
        lo = min(values, key=lambda i: (values[i], i))
        hi = min(values, key=lambda i: (-values[i], i))
        entry = loads["envelope"][col]
        assert (entry["min"], entry["min_point"], entry["min_parameters"]) == (values[lo], lo, records[lo]["parameters"])
        assert (entry["max"], entry["max_point"], entry["max_parameters"]) == (values[hi], hi, records[hi]["parameters"])
    wing = loads["envelope"]["wing_root_bending_Nm"]
    assert wing["max_parameters"]["n"] == 2.5 and wing["min_parameters"]["n"] == 1.0


def test_outcome_stays_small_and_plain(serial):
    _, _, records, _ = serial
    rec = records[0]
    assert all(isinstance(v, float) for v in rec["loads"].values())
    assert len(pickle.dumps(rec["loads"])) < 2000  # a few floats cross the pipes, not the state
    assert "sections" not in json.dumps(rec)


def test_two_workers_record_the_same_loads(serial, tmp_path):
    path, summary, records, _ = serial
    local = run_sweep(path, tmp_path / "local", workers=2)
    assert local.executor == "local" and local.workers == 2 and local.success
    other = {r["point"]: r for r in load_records(tmp_path / "local")}
    assert other.keys() == records.keys()
    for i, rec in records.items():
        assert other[i]["warm_from"] == rec["warm_from"]
        assert other[i]["loads"].keys() == rec["loads"].keys()
        for col, value in rec["loads"].items():
            assert other[i]["loads"][col] == pytest.approx(value, rel=1e-12, abs=1e-6), (i, col)
    for col, entry in summary.loads["envelope"].items():
        assert (local.loads["envelope"][col]["min_point"], local.loads["envelope"][col]["max_point"]) == (
            entry["min_point"], entry["max_point"])


def test_a_failed_loads_evaluation_keeps_the_trim(serial, tmp_path, monkeypatch):
    path, _, records, _ = serial
    real = trimopt.study.loads.trimmed_state

    def flaky(case, result, *args, **kwargs):
        if abs(case.condition.altitude - 10000.0) < 1e-6 and abs(result.inputs["thrust"] - records[5]["result"]["inputs"][
                "thrust"]) < 1e-3 * records[5]["result"]["inputs"]["thrust"]:
            raise RuntimeError("no loads here")
        return real(case, result, *args, **kwargs)

    monkeypatch.setattr(trimopt.study.loads, "trimmed_state", flaky)
    summary = run_sweep(path, tmp_path / "flaky", chunks=2)
    got = {r["point"]: r for r in load_records(tmp_path / "flaky")}
    assert summary.success and summary.n_ok == 12  # the trims stand
    bad = got[5]
    assert bad["success"] and bad["status"] == records[5]["status"] and bad["error"] is None
    assert bad["result"]["inputs"] == pytest.approx(records[5]["result"]["inputs"], rel=1e-9)
    assert bad["loads"] is None and bad["loads_error"] == "RuntimeError: no loads here"
    assert all(got[i]["loads"] is not None for i in got if i != 5)
    assert summary.loads["n_failed"] == 1 and summary.loads["failed"][0]["point"] == 5
    assert summary.loads["n_points"] == 11
    assert all(e["min_point"] != 5 and e["max_point"] != 5 for e in summary.loads["envelope"].values())
    with open(result_paths(tmp_path / "flaky")["csv"], newline="") as fh:
        row = next(r for r in csv.DictReader(fh) if r["point"] == "5")
    assert row["loads_error"] == "RuntimeError: no loads here" and row["wing_root_shear_N"] == ""
    assert row["success"] == "true" and float(row["alpha"]) == bad["result"]["inputs"]["alpha"]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_case_without_a_lattice_is_refused_before_any_point(tmp_path, workers):
    body = 'loads = true\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5, 0.6]\n'
    path = sweep_file(tmp_path, body, case="linear_cruise.toml")
    with pytest.raises(ModelError) as info:
        run_sweep(path, tmp_path / "out", workers=workers)
    assert info.value.key == "loads"
    assert not any(p.exists() for p in result_paths(tmp_path / "out").values())


@pytest.mark.parametrize("workers", [1, 2])
def test_the_loaded_case_is_checked_too(tmp_path, workers):
    """A spec that passed no file check (an aircraft the files do not tell): the check of the loaded case
    refuses it, naming the key, and nothing is written."""
    body = '[[parameters]]\nkey = "condition.mach"\nvalues = [0.5, 0.6]\n'
    spec = dataclasses.replace(load_sweep(sweep_file(tmp_path, body, case="linear_cruise.toml")), loads=True)
    with pytest.raises(ModelError) as info:
        run_sweep(spec, tmp_path / "out", workers=workers)
    assert info.value.key == "loads" and info.value.file == str(spec.path)
    assert not result_paths(tmp_path / "out")["jsonl"].exists()


def test_a_resumed_sweep_keeps_the_envelope_of_every_stored_point(serial, tmp_path):
    path, summary, _, _ = serial
    first = run_sweep(path, tmp_path / "r", chunks=2)  # the plan of the fixture: the same starts
    again = run_sweep(path, tmp_path / "r", resume=True)
    assert again.n_resumed == 12 and again.n_run == 0
    assert again.loads == first.loads and again.loads["envelope"] == summary.loads["envelope"]


def test_resuming_with_loads_switched_is_refused(tmp_path):
    path = sweep_file(tmp_path, SWEEP.replace("range = [1.0, 2.5, 4]", "values = [1.0]").replace(
        "[8000.0, 9000.0, 10000.0]", "[10000.0]"))
    spec = load_sweep(path)
    run_sweep(dataclasses.replace(spec, loads=False), tmp_path / "r")
    with pytest.raises(ModelError) as info:
        run_sweep(spec, tmp_path / "r", resume=True)
    assert info.value.key == "loads"
