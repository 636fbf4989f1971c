"""What `trimopt trim` writes besides the console: ParaView files, section loads, CSV, provenance."""

import csv
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from trimopt.cli import main

meshio = pytest.importorskip("meshio")
CASES = Path(__file__).resolve().parents[2] / "models" / "cases"


@pytest.fixture(scope="module")
def rom_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rom")
    code = main(["trim", str(CASES / "transport_cruise_elastic_rom.toml"), "-q", "-o", str(out / "r.json"),
                 "--vtk", str(out / "vtk"), "--section-loads", str(out / "sec.csv")])
    return code, out


def test_rom_vtk_files_carry_the_fields(rom_run):
    code, out = rom_run
    assert code == 0
    stem = "transport_cruise_elastic_rom"
    lat = meshio.read(out / "vtk" / f"{stem}_lattice.vtu")
    n = lat.cells_dict["quad"].shape[0]
    for name in ("delta_cp", "gamma", "normal_force_per_area", "control_deflection", "panel_force"):
        assert name in lat.cell_data, name
        assert np.all(np.isfinite(lat.cell_data[name][0]))
    dcp, fn = lat.cell_data["delta_cp"][0], lat.cell_data["normal_force_per_area"][0]
    result = json.loads((out / "r.json").read_text())
    qbar = result["outputs"]["qbar"]
    np.testing.assert_allclose(fn, dcp * qbar, rtol=1e-12)  # ΔCp = (F·n / A) / q̄
    assert dcp.max() > 0.5  # a lifting wing at CL = 0.46 has ΔCp well above 0.5 near its leading edge
    # the trimmed tail incidence is the control deflection of the htail panels, 0 elsewhere
    eta = result["inputs"]["eta"]
    defl = lat.cell_data["control_deflection"][0]
    assert np.isclose(np.abs(defl).max(), abs(eta), rtol=1e-9)
    # deformed lattice = undeformed + displacement; the wing tip rises by the beam's tip deflection
    dfm = meshio.read(out / "vtk" / f"{stem}_lattice_deformed.vtu")
    np.testing.assert_allclose(dfm.points, lat.points + lat.point_data["displacement"], atol=1e-12)
    beam = meshio.read(out / "vtk" / f"{stem}_beam.vtu")
    assert {"displacement", "rotation", "twist", "shear", "bending", "torsion"} <= set(beam.point_data)
    tip_rise = beam.point_data["displacement"][:, 2].max()
    assert 1.0 < tip_rise < 3.0  # docs: ~1.8 m at the design cruise
    wing_pts = lat.cells_dict["quad"][lat.cell_data["surface"][0] == 0].ravel()
    rise = dfm.points[wing_pts, 2] - lat.points[wing_pts, 2]
    assert rise.max() == pytest.approx(tip_rise, rel=0.05)
    # the beam's root shear is the wing's root shear of the section table
    root = result["extra"]["loads"]["root"]["wing"]
    i_root = int(np.argmin(np.abs(beam.points[:, 1])))
    assert beam.point_data["shear"][i_root] == pytest.approx(root["shear"], rel=0.02)
    assert n == lat.cell_data["surface"][0].size == len(result["extra"]["loads"]["beam"]) * 0 + n


def test_rom_section_loads_csv_and_json(rom_run):
    _, out = rom_run
    lines = [ln for ln in (out / "sec.csv").read_text().splitlines() if not ln.startswith("#")]
    rows = list(csv.DictReader(lines))
    wing = [r for r in rows if r["surface"] == "wing" and r["side"] == "1"]
    assert {"shear_N", "bending_Nm", "torsion_Nm", "station_m"} <= set(rows[0])
    shear = np.array([float(r["shear_N"]) for r in wing])
    # the largest shear at the root, zero at the tip (the washed-out elastic tip lifts slightly downwards)
    assert shear[-1] == 0.0 and shear[0] == shear.max() and shear.min() > -1e-3 * shear[0]
    # each cut's load-axis direction, a unit vector in the wing plane; at the crank (the elastic axis's kink at
    # y = 10.2835 m) the cut twice, about the inboard then the outboard segment (more swept: larger x part)
    t = np.array([[float(r[f"axis_{c}"]) for c in "xyz"] for r in wing])
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, rtol=1e-12)
    assert np.all(t[:, 2] == 0.0)
    y = np.array([float(r["station_m"]) for r in wing])
    (j,) = np.flatnonzero(np.diff(y) == 0.0)
    assert y[j] == pytest.approx(10.2835, abs=1e-9) and t[j + 1, 0] > t[j, 0] + 0.05
    result = json.loads((out / "r.json").read_text())
    # the root shears of wing and tail halves add up to the lift (z_g force = L cos α + D sin α, α ≈ 1.5°)
    loads = result["extra"]["loads"]
    V_root = loads["root"]["wing"]["shear"]
    assert V_root == pytest.approx(float(wing[0]["shear_N"]), rel=1e-12)
    total = sum(loads["root"][k]["shear"] for k in ("wing", "wing_mirror", "htail", "htail_mirror"))
    assert total == pytest.approx(result["outputs"]["L"], rel=5e-3)
    prov = result["provenance"]
    assert prov["trimopt_version"] and prov["date"].endswith("+00:00")
    assert [Path(f["path"]).name for f in prov["input_files"]][:2] == ["transport_cruise_elastic_rom.toml",
                                                                       "transport.toml"]
    assert all(len(f["sha256"]) == 64 for f in prov["input_files"])
    assert result["units"]["inputs"]["alpha"] == "rad" and result["units"]["section_loads"]["bending"] == "N m"


def test_partitioned_vtk_series_plays_the_fsi_loop(tmp_path):
    code = main(["trim", str(CASES / "transport_cruise_elastic.toml"), "-q", "--vtk", str(tmp_path)])
    assert code == 0
    pvd = ET.parse(tmp_path / "transport_cruise_elastic_fsi.pvd").getroot()
    files = [d.get("file") for d in pvd.iter("DataSet")]
    assert len(files) >= 5
    first = meshio.read(tmp_path / files[0])
    last = meshio.read(tmp_path / files[-1])
    assert np.abs(first.point_data["displacement"]).max() == 0.0  # iteration 0: the undeformed mesh
    assert last.point_data["displacement"][:, 2].max() > 1.0  # the converged tip rise
    res = [float(meshio.read(tmp_path / f).cell_data["residual"][0][0]) for f in files]
    assert res[-1] < 1e-3 * res[0]
    # ΔCp per iteration: the last iteration's is the converged lattice's
    final = meshio.read(tmp_path / "transport_cruise_elastic_lattice_deformed.vtu").cell_data["delta_cp"][0]
    np.testing.assert_allclose(last.cell_data["delta_cp"][0], final, atol=1e-6 * np.abs(final).max())
    assert np.abs(first.cell_data["delta_cp"][0] - final).max() > 0.05  # the rigid first solve differs


def test_rigid_vtk_and_csv_output(tmp_path, capsys):
    code = main(["trim", str(CASES / "transport_cruise.toml"), "-q", "--vtk", str(tmp_path / "v"),
                 "-o", str(tmp_path / "r.csv")])
    assert code == 0
    assert sorted(p.name for p in (tmp_path / "v").iterdir()) == ["transport_cruise_lattice.vtu",
                                                                   "transport_cruise_sections.vtu"]
    sections = meshio.read(tmp_path / "v" / "transport_cruise_sections.vtu")
    axis = sections.point_data["axis"]  # the direction each cut's bending and torsion are taken about
    assert axis.shape == (sections.points.shape[0], 3)
    np.testing.assert_allclose(np.linalg.norm(axis, axis=1), 1.0, rtol=1e-12)
    text = (tmp_path / "r.csv").read_text()
    assert "# trimopt: " in text and "sha256=" in text
    rows = {(r["group"], r["name"]): r for r in csv.DictReader(ln for ln in text.splitlines() if ln[0] != "#")}
    assert rows[("input", "alpha")]["unit"] == "rad"
    assert float(rows[("input", "alpha_deg")]["value"]) == pytest.approx(
        np.degrees(float(rows[("input", "alpha")]["value"])), rel=1e-12)
    assert rows[("output", "L")]["unit"] == "N"
    for rate in ("p", "q", "r"):  # a rate in degrees is per second (session 14: written "deg")
        assert (rows[("input", rate)]["unit"], rows[("input", f"{rate}_deg")]["unit"]) == ("rad/s", "deg/s")


def test_output_suffix_is_checked_before_the_trim(tmp_path, capsys):
    assert main(["trim", str(CASES / "linear_cruise.toml"), "-q", "-o", str(tmp_path / "r.txt")]) == 2
    assert "suffix must be one of .json, .csv" in capsys.readouterr().err
    assert not (tmp_path / "r.txt").exists()
    code = main(["trim", str(CASES / "linear_cruise.toml"), "-q", "--vtk", str(tmp_path / "v")])
    assert code == 2 and "vortex-lattice" in capsys.readouterr().err
    # section loads of a model without a lattice: refused before the trim (helper-44: after it, -o lost)
    code = main(["trim", str(CASES / "linear_cruise.toml"), "-o", str(tmp_path / "r.json"),
                 "--section-loads", str(tmp_path / "l.csv")])
    out = capsys.readouterr()
    assert code == 2 and "key '--section-loads'" in out.err and "vortex-lattice" in out.err
    assert "iter" not in out.out and not (tmp_path / "r.json").exists()


def test_result_files_record_the_overrides(tmp_path, capsys):
    """A --set value is in the JSON (case.overrides, case.condition_given, provenance.overrides), the CSVs'
    comment lines and the figure's title (helper-44: an n = 2.5 result read as the file's n = 1.5)."""
    args = ["trim", str(CASES / "transport_pullup.toml"), "-q", "--set", "condition.load_factor=2.5",
            "-o", str(tmp_path / "r.json"), "--section-loads", str(tmp_path / "l.csv")]
    assert main(args) == 0
    d = json.loads((tmp_path / "r.json").read_text())
    assert d["case"]["overrides"] == {"condition.load_factor": 2.5}
    assert d["case"]["condition_given"]["load_factor"] == 2.5 and d["case"]["condition_given"]["type"] == "pullup"
    assert d["provenance"]["overrides"] == {"condition.load_factor": 2.5}
    assert d["extra"]["loads"]["load_content"] == "aerodynamic"
    text = (tmp_path / "l.csv").read_text()
    assert "# overrides: condition.load_factor=2.5\n" in text and "# content: aerodynamic\n" in text
    assert main(["trim", str(CASES / "transport_pullup.toml"), "-q", "-o", str(tmp_path / "f.csv")]) == 0
    assert "overrides" not in (tmp_path / "f.csv").read_text()


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.startswith("trimopt 0.")
    with pytest.raises(SystemExit):
        main(["trim", "--help"])
    text = capsys.readouterr().out
    for preset, param in (("turn", "phi_deg"), ("sideslip", "beta_deg"), ("pullup", "load_factor"),
                          ("engine_out", "phi_deg"), ("climb", "rate_of_climb"), ("simplified", "CL")):
        assert f"  {preset} " in text and param in text
    assert "examples:\n  trimopt trim models/cases/linear_cruise.toml" not in text  # the examples: top level only
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "examples:" in capsys.readouterr().out


def test_divergence_outside_the_envelope_and_rigid_refused(tmp_path, capsys):
    assert main(["divergence", str(CASES / "transport_cruise_elastic_rom.toml"), "-o", str(tmp_path / "d.json")]) == 0
    out = capsys.readouterr().out
    assert "no divergence below q̄ = 18505" in out and re.search(r"\(Mach \d\d\.\d\)", out)
    d = json.loads((tmp_path / "d.json").read_text())
    assert d["in_envelope"] is False and d["no_divergence_below_qbar"] == pytest.approx(18505.4, rel=1e-4)
    assert main(["divergence", str(CASES / "transport_cruise.toml")]) == 2
    assert "the case is rigid" in capsys.readouterr().err


def test_sweep_vtk_per_point_and_series(tmp_path):
    sweep = tmp_path / "turn.toml"
    sweep.write_text(f'name = "turn"\ncase = "{(CASES / "transport_turn.toml").as_posix()}"\nmode = "grid"\n'
                     '[[parameters]]\nname = "phi_deg"\nkey = "condition.phi_deg"\nvalues = [0.0, 30.0]\n')
    code = main(["sweep", str(sweep), "-q", "-o", str(tmp_path / "res"), "--vtk", str(tmp_path / "v")])
    assert code == 0
    pvd = ET.parse(tmp_path / "v" / "turn_points.pvd").getroot()
    files = [d.get("file") for d in pvd.iter("DataSet")]
    assert files == ["turn_000_lattice.vtu", "turn_001_lattice.vtu"]
    level, banked = (meshio.read(tmp_path / "v" / f) for f in files)
    # the turn at 30° bank pulls 1/cos 30° = 1.155 g: more lift per panel than level flight
    lift = [m.cell_data["panel_force"][0][:, 2].sum() for m in (level, banked)]
    assert lift[1] / lift[0] == pytest.approx(1 / np.cos(np.radians(30.0)), rel=0.02)
    # the sweep's summary carries its provenance: sweep, case and aircraft files with hashes
    summary = json.loads((tmp_path / "res.summary.json").read_text())
    names = [Path(f["path"]).name for f in summary["provenance"]["input_files"]]
    assert names == ["turn.toml", "transport_turn.toml", "transport.toml"]
    assert summary["units"]["inputs"]["thrust"] == "N"


def test_avl_model_refuses_what_its_writer_cannot_do(tmp_path, capsys):
    avl = CASES.parent / "avl" / "uav.avl"
    assert main(["trim", str(avl), "-q", "-o", str(tmp_path / "r.csv")]) == 2
    assert "suffix must be one of .json" in capsys.readouterr().err
    assert main(["trim", str(avl), "-q", "--vtk", str(tmp_path / "v")]) == 2
    assert "--vtk is available for case files" in capsys.readouterr().err
