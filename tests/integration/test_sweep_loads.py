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
from trimopt.study.runner import format_summary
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


# --------------------------------------------------------------------------- monitor stations
EXAMPLE = ROOT / "models" / "sweeps" / "transport_pullup_loads.toml"
#: The example's monitor stations ([loads.stations]: the wing at 0, 0.25, 0.5, 0.75 of its span, the tails'
#: roots).
STATIONS = {"wing": (0.0, 0.25, 0.5, 0.75), "htail": (0.0,), "vtail": (0.0,)}
#: Regression: the torsion [N m] at eta 0.25 at the point of its highest bending (2.5 g, Mach 0.80); moved by the
#: control model (AVL's linear one in the symbolic VLM: -742 693.24 before, 2.9e-6 relative).
TORSION_AT_MAX_BENDING = -742691.07429


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    stem = tmp_path_factory.mktemp("stations") / "pullup"
    summary = run_sweep(EXAMPLE, stem)
    return summary, {r["point"]: r for r in load_records(stem)}, stem


def test_the_example_monitors_its_stations_in_named_columns(example):
    summary, records, stem = example
    assert summary.success and len(records) == 14
    halves = [("wing", "wing"), ("wing_mirror", "wing"), ("htail", "htail"), ("htail_mirror", "htail"),
              ("vtail", "vtail")]
    cols = [f"{h}_{'root' if e == 0.0 else f'eta{e}'}_{q}_{u}" for h, s in halves for e in STATIONS[s]
            for q, u in QUANTITIES]
    assert summary.loads["columns"] == cols and len(cols) == 33
    with open(result_paths(stem)["csv"], newline="") as fh:
        header = next(csv.reader(fh))
    assert header[header.index("qbar") + 1:header.index("message")] == [*cols, "loads_error"]
    assert all(set(r["loads"]) == set(cols) for r in records.values())


def test_station_loads_equal_the_trimmed_state_of_the_point_alone(example):
    _, records, _ = example
    spec = load_sweep(EXAMPLE)
    for i in (0, 6, 13):
        rec = records[i]
        state = trimmed_state(load_case(spec.case, overrides=rec["overrides"]), rec["result"]["inputs"])
        for cut in state.station_loads(STATIONS):
            half = cut.surface + ("" if cut.side == 1 else "_mirror")
            for k, eta in enumerate(STATIONS[cut.surface]):
                for q, unit in QUANTITIES:
                    col = f"{half}_{'root' if eta == 0.0 else f'eta{eta}'}_{q}_{unit}"
                    assert rec["loads"][col] == pytest.approx(float(getattr(cut, q)[k]), rel=1e-9, abs=1e-3), col


def test_a_station_cut_of_a_trimmed_point_equals_a_direct_sum_of_its_panel_forces():
    """The transport at 2.5 g, Mach 0.85 (the point of the highest root bending): the loads at the wing's
    stations against a loop over the panels of the half whose force points lie outboard of the station's plane,
    about the point of the wing's elastic axis on it, bending and torsion about the direction of the axis segment
    the station lies in (the outboard one at the crank, eta 0.35 lying 0.03 mm outboard of it); to 1e-9 of the
    root loads. Regression values of the trimmed state at eta = 0.35 and 0.7 (this code, 2e-6: the trim's
    tolerance; moved by the control model, AVL's linear one in the symbolic VLM: shear -1.1e-6, bending -1.3e-6 at
    eta 0.35). At eta 0.35 the torsion was -174 702 N m and the bending 12 891 921 N m while the axis direction
    was blended over the strips either side of the crank (eta 0.26-0.44); about the outboard segment's axis they
    are +432 241 and 12 885 857 N m (eta 0.7, in the outboard segment, unchanged)."""
    case = load_case(CASES / "transport_pullup.toml", overrides={"condition.load_factor": 2.5, "condition.mach": 0.85})
    result = case.run()
    assert result.success
    state = trimmed_state(case, result)
    lattice = state.section_inputs["lattice"]
    F, r = state.panel_force_g, state.force_points_g
    k = lattice.surface_names.index("wing")
    root = state.section("wing", 1)
    axis = state.section_inputs["axis_g"]["wing"]  # the elastic axis's nodes, starboard
    for cut in state.station_loads({"wing": [0.0, 0.35, 0.7]}):
        sel = [i for i in range(lattice.n_panels) if lattice.surface_index[i] == k and lattice.side[i] == cut.side]
        semi = max(abs(lattice.corners_g[sel, :, 1]).max(), 1.0)
        for j, eta in enumerate((0.0, 0.35, 0.7)):
            s = cut.station[j]
            assert s == pytest.approx(eta * semi, abs=1e-9 * semi)  # the wing's root cut is y = 0
            force, moment = np.zeros(3), np.zeros(3)
            for i in sel:
                if r[i] @ cut.e_s > s:
                    force += F[i]
                    moment += np.cross(r[i] - cut.point_g[j], F[i])
            np.testing.assert_allclose(cut.force_g[j], force, rtol=0, atol=1e-9 * abs(root.shear[0]))
            np.testing.assert_allclose(cut.moment_g[j], moment, rtol=0, atol=1e-9 * abs(root.bending[0]))
            assert cut.shear[j] == pytest.approx(force[2], abs=1e-9 * abs(root.shear[0]))
            assert cut.bending[j] ** 2 + cut.torsion[j] ** 2 + cut.bending_inplane[j] ** 2 == pytest.approx(
                moment @ moment, rel=1e-9)
            # about the direction of the elastic-axis segment the station lies in (its planform part)
            nodes = axis * [1.0, cut.side, 1.0]
            i = min(int(np.searchsorted(nodes[:, 1] * cut.side, s, side="right")) - 1, len(nodes) - 2)
            t = (nodes[i + 1] - nodes[i]) * [1.0, 1.0, 0.0]
            t /= np.linalg.norm(t)
            np.testing.assert_allclose(cut.direction_g[j], t, atol=1e-12)
            assert cut.bending[j] == pytest.approx(moment @ np.cross(t, [0.0, 0.0, 1.0]), abs=1e-9 * abs(root.bending[0]))
            assert cut.torsion[j] == pytest.approx(moment @ t * cut.side, abs=1e-9 * abs(root.bending[0]))
        assert (cut.shear[0], cut.bending[0], cut.torsion[0]) == (root.shear[0], root.bending[0], root.torsion[0])
        # regression: shear [N], bending, torsion [N m] at eta = 0.35 and 0.7
        np.testing.assert_allclose([cut.shear[1], cut.bending[1], cut.torsion[1]],
                                   [1539591.8565, 12885857.057, 432241.18819], rtol=2e-6)
        np.testing.assert_allclose([cut.shear[2], cut.bending[2], cut.torsion[2]],
                                   [435281.69628, 1875345.0339, 111660.71136], rtol=2e-6)


def test_root_columns_are_the_values_loads_true_recorded_before_stations(example):
    """The example's root columns (regression to 1e-9). Monitor stations left them bit for bit as loads = true wrote
    them; the trim model's own loads (its first-order control model instead of exactly turned normals) then moved
    them by the second-order terms of the deflections: wing root shear -1.7e-6, bending -2.2e-6, the tail's root
    shear -1.3 % at n = 1 (eta 1.8 deg); then AVL's linear control model in the trim model (without the induced
    velocity along the normals' change): wing root shear -9.7e-7, bending -1.2e-6, the tail's root shear +2.0e-4
    at n = 1 (+2.6e-4 and +3.8e-4 at 2.5 g)."""
    _, records, _ = example
    before = {0: (1170795.5107805212, 13350056.699708577, -347767.83628715295, 5823.273992531947),
              12: (2891507.083603387, 37705989.205667436, -428505.76407003216, 20290.680769865212),
              13: (2917841.715587771, 37797699.88379033, -565514.212450549, 6277.02675812622)}
    for i, (shear, bending, torsion, htail) in before.items():
        got = records[i]["loads"]
        np.testing.assert_allclose([got["wing_root_shear_N"], got["wing_root_bending_Nm"],
                                    got["wing_root_torsion_Nm"], got["htail_root_shear_N"]],
                                   [shear, bending, torsion, htail], rtol=1e-9)


def test_loads_true_records_are_the_root_stations_bit_for_bit(serial, tmp_path):
    """loads = true and { stations = [0.0] } are one thing: the same columns and values."""
    path, summary, records, _ = serial
    one = tmp_path / "one.toml"
    one.write_text(path.read_text().replace("loads = true", "loads = { stations = [0.0] }"))
    again = run_sweep(one, tmp_path / "one", chunks=2)  # the fixture's plan: the same trims
    assert again.loads["columns"] == summary.loads["columns"]
    assert again.loads["envelope"] == summary.loads["envelope"]
    for rec in load_records(tmp_path / "one"):
        assert rec["result"]["inputs"] == records[rec["point"]]["result"]["inputs"]
        assert rec["loads"] == records[rec["point"]]["loads"]


def test_the_summary_holds_the_correlated_loads_of_every_station(example):
    summary, records, stem = example
    loads = summary.loads
    written = json.loads(result_paths(stem)["summary"].read_text())["loads"]
    assert written == json.loads(json.dumps(loads))
    assert [(m["half"], m["station"]) for m in loads["monitors"]] == [
        *(("wing", e) for e in STATIONS["wing"]), *(("wing_mirror", e) for e in STATIONS["wing"]), ("htail", 0.0),
        ("htail_mirror", 0.0), ("vtail", 0.0)]
    for m in loads["monitors"]:
        assert len(m["extremes"]) == 6
        for e in m["extremes"]:
            values = {i: r["loads"][m["columns"][e["load"]]] for i, r in records.items()}
            pick = (max if e["extreme"] == "max" else min)(values.values())
            assert values[e["point"]] == pick and e["point"] == min(i for i, v in values.items() if v == pick)
            assert e["parameters"] == records[e["point"]]["parameters"]
            for q, _ in QUANTITIES:  # the other loads at that point and station
                assert e[q] == records[e["point"]]["loads"][m["columns"][q]]
    wing = {(e["extreme"], e["load"]): e for e in loads["monitors"][1]["extremes"]}  # eta 0.25
    top = wing[("max", "bending")]
    assert top["parameters"] == {"n": 2.5, "mach": 0.8}  # outboard the Mach 0.80 pull-up bends most
    assert top["torsion"] == pytest.approx(TORSION_AT_MAX_BENDING, rel=2e-6)
    assert wing[("min", "torsion")]["parameters"] == {"n": 2.5, "mach": 0.85}  # the most nose-down: Mach 0.85
    assert loads["monitors"][0]["extremes"][2]["parameters"] == {"n": 2.5, "mach": 0.85}  # the root: Mach 0.85


def test_the_cli_prints_the_correlated_loads_and_plots_the_potato(example, tmp_path, capsys):
    from trimopt.cli.study import main

    summary, _, stem = example
    text = format_summary(summary)
    assert "  wing eta 0.5 [MN, MN m]" in text and "    max bending" in text
    assert "  wing_mirror eta 0.5: the same as wing eta 0.5 to the digits shown" in text
    assert main(["plot", str(stem), "--potato", "wing@0.5"]) == 0
    out = stem.parent / f"{stem.name}_wing_eta0.5.png"
    assert out.stat().st_size > 20000 and str(out) in capsys.readouterr().out
    assert main(["plot", str(stem), "--potato", "wing@0.35", "-o", str(tmp_path / "p.png")]) == 2
    assert "wing@0.25, wing@0.5" in capsys.readouterr().err  # the stations it has


def test_two_workers_record_the_same_station_loads(example, tmp_path):
    """The stations travel with every task to the worker processes."""
    summary, records, _ = example
    local = run_sweep(EXAMPLE, tmp_path / "local", workers=2, chunks=1)  # the example's plan: one chunk
    assert local.executor == "local" and local.success
    for rec in load_records(tmp_path / "local"):
        assert rec["loads"].keys() == records[rec["point"]]["loads"].keys()
        for col, value in records[rec["point"]]["loads"].items():
            assert rec["loads"][col] == pytest.approx(value, rel=1e-12, abs=1e-6), (rec["point"], col)
    for a, b in zip(local.loads["monitors"], summary.loads["monitors"], strict=True):
        assert [(e["extreme"], e["load"], e["point"]) for e in a["extremes"]] == [
            (e["extreme"], e["load"], e["point"]) for e in b["extremes"]]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_station_on_a_surface_the_aircraft_lacks_is_refused_before_any_point(tmp_path, workers):
    body = '[loads.stations]\nwing = [0.0, 0.5]\ncanard = [0.0]\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.8]\n'
    path = sweep_file(tmp_path, body)
    with pytest.raises(ModelError, match="no surface 'canard'") as info:
        run_sweep(path, tmp_path / "out", workers=workers)
    assert info.value.key == "loads.stations.canard" and info.value.file == str(path.resolve())
    assert "'wing', 'htail', 'vtail'" in str(info.value)
    assert not result_paths(tmp_path / "out")["jsonl"].exists()


def test_the_summary_names_the_points_beyond_the_validity_limits(example):
    """The transport's [limits] CL_max (0.86 at Mach 0.8, 0.78 at 0.85) is exceeded from n = 1.75 on: those 8 of
    the 14 points trimmed (their targets are met) and the summary, its JSON and its printed lines name them with
    the result's ``extra.validity``."""
    summary, records, stem = example
    out = summary.outside_validity
    assert [o["point"] for o in out] == list(range(6, 14)) and summary.success
    for o in out:
        assert o["validity"] == records[o["point"]]["result"]["extra"]["validity"]
        assert o["validity"][0].startswith(f"CL {records[o['point']]['result']['outputs']['CL']:.4g} exceeds")
    assert json.loads(result_paths(stem)["summary"].read_text())["outside_validity"] == out
    text = format_summary(summary)
    assert "8 trimmed point(s) lie beyond the aircraft's validity limits" in text
    assert "point 13 [n=2.5 mach=0.85]: CL 1.14 exceeds the model's CL_max 0.78 at Mach 0.85" in text
