"""AVL models imported into trimopt: vortex-lattice validation (docs/references.md), TOML equivalence, trims of
AVL run cases with both solvers, conversion to a trimopt model file, and the CLI."""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from trimopt.aero.vlm import solve_vlm
from trimopt.avl import AVLWarning
from trimopt.avl.case import avl_case
from trimopt.avl.cli import main
from trimopt.avl.convert import load_avl, write_model_toml
from trimopt.avl.report import avl_report, stability_axis_derivatives
from trimopt.errors import ModelError
from trimopt.io.model_file import load_aircraft

DATA = Path(__file__).resolve().parents[2] / "data" / "avl"


@pytest.fixture(autouse=True)
def _quiet_avl_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AVLWarning)
        yield


@pytest.fixture(scope="module")
def plane():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AVLWarning)
        return load_avl(DATA / "plane.avl", DATA / "plane.mass")


def tuck(A):
    return 2 * np.pi - (np.pi / A) * (np.log(A) + 2.5620) + (1.404 / A**2) * (np.log(A) + 3.645)


# --------------------------------------------------------------------------------------- validation
def test_rectangular_a8_tuck():
    """Reference: Tuck (1993) rectangular flat plate, A = 8: CLalpha = 4.586 /rad; tolerance 1% on the
    imported AVL lattice (8 chordwise, 40 spanwise per side, Sspace -2 = trimopt mirrored cosine).
    Measured 4.5837 (-0.05 %)."""
    ac = load_avl(DATA / "rect_a8.avl").aircraft
    a = math.radians(2.0)
    cla = solve_vlm(ac.aero.lattice, ac.reference, 30.0, a).CL / a
    assert tuck(8.0) == pytest.approx(4.586, abs=6e-4)
    assert cla == pytest.approx(tuck(8.0), rel=0.01)


def test_elliptic_span_efficiency():
    """Reference: flat untwisted elliptic wing, e = CL^2/(pi A CDi) = 1 (Trefftz-plane CDi); tolerance 1%
    on the imported AVL model (41 sections at the strip edges, 4 x 40 per side). The AVL-style report's
    e = CLff^2/(pi A CDff) of a run case at alpha = 4 deg agrees to 3e-3. Measured e = 0.9966 (near-field
    CL), 0.9984 (Trefftz CLff, as AVL's e)."""
    m = load_avl(DATA / "elliptic.avl")
    ac = m.aircraft
    A = ac.reference.b**2 / ac.reference.S
    assert A == pytest.approx(8.0, rel=1e-12)
    L = solve_vlm(ac.aero.lattice, ac.reference, 30.0, math.radians(4.0))
    e = L.CL**2 / (math.pi * A * L.CDi)
    assert e == pytest.approx(1.0, abs=0.01)


def test_elliptic_report_span_efficiency(tmp_path):
    """The AVL-style report of the elliptic wing (run case alpha -> alpha = 4 deg): e = CLff^2/(pi A CDff)
    within 1 % of 1 and within 3e-3 of the near-field-lift value of docs/references.md's definition (CLff and
    CLtot differ by 0.1 % on this lattice). Measured 0.9984."""
    run = tmp_path / "e.run"
    run.write_text(" Run case 1: a4\n alpha -> alpha = 4.0\n velocity = 30.0\n")
    m = load_avl(DATA / "elliptic.avl")
    case = avl_case(m.aircraft, run)
    assert case.problem is None  # nothing to trim: an analysis at the given state
    rep = avl_report(case, dict(case.data["fixed"]), derivatives=False)
    f = rep["forces"]
    assert f["e"] == pytest.approx(1.0, abs=0.01)
    A = m.aircraft.reference.b**2 / m.aircraft.reference.S
    assert f["e"] == pytest.approx(f["CLtot"] ** 2 / (math.pi * A * f["CDff"]), abs=3e-3)
    assert f["CLff"] == pytest.approx(f["CLtot"], rel=2e-3)


RECT_TOML = """
name = "rect"
[mass]
mass = 1.0
cg = [0.25, 0.0, 0.0]
[mass.inertia]
Ixx = 1.0
Iyy = 1.0
Izz = 1.0
[reference]
S = 8.0
cbar = 1.0
b = 8.0
point = [0.25, 0.0, 0.0]
[aero]
model = "vlm"
controls = []
[[surfaces]]
name = "Wing"
mirror = true
n_chord = 8
n_span = 40
chord_spacing = 0.0
span_spacing = -2.0
twist = "normals"
incidence_axis = "strip"
  [[surfaces.sections]]
  le = [0.0, 0.0, 0.0]
  chord = 1.0
  [[surfaces.sections]]
  le = [0.0, 4.0, 0.0]
  chord = 1.0
"""


def test_same_geometry_from_toml_gives_identical_coefficients(tmp_path):
    """The A = 8 rectangle imported from AVL and written by hand in trimopt's TOML layout (AVL's spacing
    parameters, incidence by normals about the strip axis) give identical coefficients (all six, at alpha,
    beta, body rates): 1e-12."""
    p = tmp_path / "rect.toml"
    p.write_text(RECT_TOML)
    toml_ac = load_aircraft(p)
    avl_ac = load_avl(DATA / "rect_a8.avl").aircraft
    for args in ((0.05, 0.0), (0.04, 0.05, 0.3, -0.2, 0.4)):
        a = solve_vlm(avl_ac.aero.lattice, avl_ac.reference, 30.0, *args)
        b = solve_vlm(toml_ac.aero.lattice, toml_ac.reference, 30.0, *args)
        assert np.allclose(a.coefficients, b.coefficients, rtol=0, atol=1e-12)
        assert a.CDi == pytest.approx(b.CDi, abs=1e-14)


# --------------------------------------------------------------------------------------- trims
def test_plane_import(plane):
    """plane.avl + plane.mass: three surfaces (wing mirrored with aileron, tail with elevator, fin with
    rudder), AFILE camber at the wing tip, SI conversion of the inch geometry, mass 2.08 kg."""
    d = plane.data
    assert [s["name"] for s in d["surfaces"]] == ["Wing", "Horizontal tail", "Fin"]
    assert plane.aircraft.aero.control_names == ("aileron", "elevator", "rudder")
    assert d["reference"]["S"] == pytest.approx(850 * 0.0254**2)
    assert d["reference"]["b"] == pytest.approx(100 * 0.0254)
    assert plane.aircraft.mass.mass == pytest.approx(2.08)
    assert plane.aircraft.aero.CD0 == 0.02
    wing = d["surfaces"][0]
    assert wing["sections"][2]["camber_file"].endswith(".dat")
    assert wing["cd0"] == pytest.approx(0.01) and wing["cd2"] == pytest.approx(0.015625)
    tail = d["surfaces"][1]
    assert tail["sections"][0]["le"] == pytest.approx([30 * 0.0254, 0.0, 0.0254])  # TRANSLATE
    assert tail["sections"][0]["twist_deg"] == -1.0  # ANGLE
    assert "naca" not in tail["sections"][0]  # NACA 0012: flat mean line


@pytest.fixture(scope="module")
def cruise_results(plane):
    case = avl_case(plane.aircraft, DATA / "plane.run", 1)
    return case, case.run("newton"), case.run("ipopt")


def test_cruise_trim_both_solvers(cruise_results):
    """Run case 1 (alpha -> CL = 0.4, aileron/elevator/rudder -> Cl'/Cm/Cn' = 0): both solvers trim;
    targets met to 1e-9 (residual recomputed at the returned point); newton and ipopt agree to 1e-8;
    lateral controls vanish by symmetry (1e-10)."""
    case, rn, ri = cruise_results
    assert case.problem.trim_inputs == ("alpha", "aileron", "elevator", "rudder")
    assert case.data["targets"] == {"CL": 0.4, "Cl_s": 0.0, "Cm": 0.0, "Cn_s": 0.0}
    for r in (rn, ri):
        assert r.success, r.message
        assert r.outputs["CL"] == pytest.approx(0.4, abs=1e-9)
        assert abs(r.outputs["Cm"]) < 1e-9
        assert abs(r.inputs["aileron"]) < 1e-10 and abs(r.inputs["rudder"]) < 1e-10
    for k in ("alpha", "elevator"):
        assert rn.inputs[k] == pytest.approx(ri.inputs[k], abs=1e-8)
    # moment reference = run-case CG (AVL): X_cg = 3.1 in
    assert case.model.aircraft.reference.point_g[0] == pytest.approx(3.1 * 0.0254)


def test_converted_toml_trims_to_the_same_result(plane, cruise_results, tmp_path):
    """`convert` output (TOML + camber file) loaded by load_aircraft trims run case 1 to the same inputs
    and outputs as the AVL import (1e-8; the same model data so in fact to round-off)."""
    case, rn, _ = cruise_results
    path = write_model_toml(plane, tmp_path / "plane.toml")
    assert (tmp_path / "plane_airfoils").is_dir()
    ac = load_aircraft(path)
    case2 = avl_case(ac, DATA / "plane.run", 1)
    for solver in ("newton", "ipopt"):
        r2 = case2.run(solver)
        assert r2.success
        for k in case.problem.trim_inputs:
            assert r2.inputs[k] == pytest.approx(rn.inputs[k], abs=1e-8)
        for k in ("CL", "CD", "Cm", "Cl", "Cn"):
            assert r2.outputs[k] == pytest.approx(rn.outputs[k], abs=1e-8)


def test_c1_banked_turn(plane):
    """Run case 2 with AVL's C1 set-up (bank 30 deg, V = 15 m/s): CL = W/(qbar S cos phi); stability-axis
    rates of the steady turn: q = Omega sin phi, r_s = Omega cos phi with Omega = g tan phi / V
    (docs/references.md turn rates at theta = 0); the trim meets them to 1e-9 with both solvers and the
    moments vanish."""
    case = avl_case(plane.aircraft, DATA / "plane.run", 2, setup="C1")
    W = 2.08 * 9.81
    S = 850 * 0.0254**2
    qbar = 0.5 * 1.225 * 15.0**2
    phi = math.radians(30.0)
    assert case.data["targets"]["CL"] == pytest.approx(W / (qbar * S * math.cos(phi)), rel=1e-12)
    om = 9.81 * math.tan(phi) / 15.0
    assert case.data["fixed"]["q"] == pytest.approx(om * math.sin(phi), rel=1e-12)
    assert case.data["targets"]["r_s"] == pytest.approx(om * math.cos(phi), rel=1e-12)
    res = {s: case.run(s) for s in ("newton", "ipopt")}
    for r in res.values():
        assert r.success
        a = r.inputs["alpha"]
        r_s = r.inputs["r"] * math.cos(a) - r.inputs["p"] * math.sin(a)
        assert r_s == pytest.approx(om * math.cos(phi), abs=1e-9)
        assert abs(r.outputs["Cl_s"]) < 1e-9 and abs(r.outputs["Cn_s"]) < 1e-9
    for k in case.problem.trim_inputs:
        assert res["newton"].inputs[k] == pytest.approx(res["ipopt"].inputs[k], abs=1e-8)
    assert res["newton"].inputs["rudder"] != 0.0  # a coordinated turn needs rudder and aileron


def test_c2_loop(plane):
    """Run case 3 with AVL's C2 set-up (load factor 2, V = 15 m/s): CL = n W / (qbar S), loop radius
    R = m / (rho/2 S CL), pitch rate q = V / R (AVL's looping approximation); trimmed with Cm = 0."""
    case = avl_case(plane.aircraft, DATA / "plane.run", 3, setup="C2")
    W, S = 2.08 * 9.81, 850 * 0.0254**2
    CL = 2.0 * W / (0.5 * 1.225 * 15.0**2 * S)
    R = 2.08 / (0.5 * 1.225 * S * CL)
    assert case.data["targets"]["CL"] == pytest.approx(CL, rel=1e-12)
    assert case.data["fixed"]["q"] == pytest.approx(15.0 / R, rel=1e-12)
    r = case.run()
    assert r.success and abs(r.outputs["Cm"]) < 1e-9


def test_avl_case_is_a_runnable_case(plane):
    """AVLCase shares trimopt.case.RunnableCase with Case (name, problem, solver, run through trim.solve);
    an unknown solver is bad input naming the run file."""
    from trimopt.case import RunnableCase

    case = avl_case(plane.aircraft, DATA / "plane.run", 1)
    assert isinstance(case, RunnableCase)
    assert case.run("ipopt").success
    with pytest.raises(ModelError, match="unknown solver"):
        case.run("bfgs")


def test_fixed_state_case_and_rate_conversion(plane):
    """Run case 4: alpha, beta, rudder, elevator fixed (deg → rad), pb/2V = 0.01 in stability axes at the
    fixed alpha → body rates p = p_s cos(alpha), r = p_s sin(alpha); aileron trimmed to Cl' = 0."""
    case = avl_case(plane.aircraft, DATA / "plane.run", 4)
    a = math.radians(3.0)
    ps = 0.01 * 2 * 12.0 / (100 * 0.0254)
    assert case.data["fixed"]["alpha"] == pytest.approx(a)
    # plane.avl's rudder (gain +1 about the upward hinge line: trailing edge to starboard) is the negative
    # of trimopt's classical rudder (trailing edge to port)
    assert case.data["fixed"]["rudder"] == pytest.approx(-math.radians(2.0))
    assert case.data["fixed"]["p"] == pytest.approx(ps * math.cos(a))
    assert case.data["fixed"]["r"] == pytest.approx(ps * math.sin(a))
    r = case.run()
    assert r.success and abs(r.outputs["Cl_s"]) < 1e-9
    rep = avl_report(case, r.inputs, derivatives=False)
    assert rep["state"]["pb/2V"] == pytest.approx(0.01, abs=1e-12)
    assert rep["controls"]["rudder"] == pytest.approx(2.0)


def test_report_in_avl_terms(plane, cruise_results):
    """AVL-style results: CLtot = target, CDtot = CDvis + CDind (AVL's near-field drag, stability axes; within
    3 % of trimopt's CD = CDff + CDvis in this symmetric trim), CLff ≈ CLtot (Trefftz, 1 %), e within
    [0.8, 1.1], control settings in degrees; stability-axis derivatives: Cm_alpha < 0 (CG ahead of the
    neutral point), Cl'_p' < 0 (roll damping), Cn'_beta > 0 (weathercock), CL_alpha within 20 % of the
    lifting-line estimate 2 pi A/(A + 2); control derivatives per AVL control (AVL's sign)."""
    case, rn, _ = cruise_results
    rep = avl_report(case, rn.inputs)
    f = rep["forces"]
    assert f["CLtot"] == pytest.approx(0.4, abs=1e-9)
    assert f["CDtot"] == pytest.approx(f["CDvis"] + f["CDind"], rel=1e-12)
    assert f["CD"] == pytest.approx(f["CDff"] + f["CDvis"], rel=1e-6)
    assert f["CDind"] == pytest.approx(f["CDff"], rel=0.03) and f["CDtot"] == pytest.approx(f["CD"], rel=0.03)
    assert f["CLff"] == pytest.approx(f["CLtot"], rel=0.01)
    assert 0.8 < f["e"] < 1.1
    assert rep["controls"]["elevator"] == pytest.approx(math.degrees(rn.inputs["elevator"]))
    d = rep["derivatives"]
    assert d["Cm_alpha"] < 0 and d["Cl'_p'"] < 0 and d["Cn'_beta"] > 0
    # AVL's rudder here deflects the trailing edge to starboard: CY < 0, Cn > 0 per AVL rudder degree,
    # the opposite of trimopt's classical rudder input
    assert d["CY_rudder"] < 0 and d["Cn'_rudder"] > 0
    assert plane.data["sources"]["avl"]["signs"]["rudder"] == -1.0
    A = (100 * 0.0254) ** 2 / (850 * 0.0254**2)
    assert d["CL_alpha"] == pytest.approx(2 * math.pi * A / (A + 2), rel=0.2)


def test_stability_axis_transformation(plane, cruise_results):
    """Stability-axis derivatives are the body-axis ones rotated by alpha: Cl' = Cl cos a + Cn sin a,
    p' rates likewise (checked against trimopt's body-axis derivatives at a nonzero alpha)."""
    from trimopt.flight.derivatives import stability_derivatives

    case, rn, _ = cruise_results
    inputs = dict(rn.inputs, alpha=0.2)
    d = stability_derivatives(case.model, inputs, case.condition)
    s = stability_axis_derivatives(d, 0.2)
    c, sn = math.cos(0.2), math.sin(0.2)
    v = d.values
    assert s["Cl'_beta"] == pytest.approx(v["Cl_beta"] * c + v["Cn_beta"] * sn, rel=1e-12)
    assert s["Cn'_beta"] == pytest.approx(v["Cn_beta"] * c - v["Cl_beta"] * sn, rel=1e-12)
    clp_s = (v["Cl_p"] * c + v["Cl_r"] * sn) * c + (v["Cn_p"] * c + v["Cn_r"] * sn) * sn
    assert s["Cl'_p'"] == pytest.approx(clp_s, rel=1e-12)


def test_unknown_control_in_run_case(plane, tmp_path):
    """A run case naming a control the geometry does not have → ModelError naming the run file's line."""
    p = tmp_path / "bad.run"
    p.write_text(" Run case 1: x\n alpha -> CL = 0.4\n flap -> Cm pitchmom = 0\n")
    with pytest.raises(ModelError) as exc:
        avl_case(plane.aircraft, p)
    assert exc.value.file == str(p) and exc.value.key == "line 3" and "flap" in str(exc.value)
    with pytest.raises(ModelError, match="run case 7 not found"):
        avl_case(plane.aircraft, DATA / "plane.run", 7)


# --------------------------------------------------------------------------------------- CLI
def test_cli_trim_and_convert(tmp_path, capsys):
    """`trimopt trim MODEL.avl` (mass and run files found beside the model, as AVL) and `trimopt convert`:
    exit 0, AVL terms printed, JSON with the AVL report; bad input exits 2."""
    out = tmp_path / "r.json"
    rc = main(["trim", str(DATA / "plane.avl"), "--case", "2", "--setup", "C1", "-d", "-o", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "CLtot" in text and "CDff" in text and "e =" in text and "Cn'" in text
    payload = json.loads(out.read_text())
    assert payload["success"] and payload["avl"]["forces"]["CLtot"] > 0.3
    assert "derivatives" in payload["avl"]
    rc = main(["trim", str(DATA / "plane.avl"), "--solver", "ipopt", "-q"])
    assert rc == 0
    toml = tmp_path / "conv.toml"
    assert main(["convert", str(DATA / "plane.avl"), "--to", "toml", "-o", str(toml)]) == 0
    assert load_aircraft(toml).aero.control_names == ("aileron", "elevator", "rudder")
    assert main(["trim", str(DATA / "rect_a8.avl")]) == 2  # no run file
    assert "no run-case file" in capsys.readouterr().err


@pytest.mark.parametrize("line, value, message", [
    (25, " velocity  =   -12.0000     m/s", "velocity = -12 m/s is not a physical value"),
    (26, " density   =   0.00000     kg/m^3", "density = 0 kg/m^3 is not a physical value"),
])
def test_unphysical_run_parameters_are_errors_naming_the_line(tmp_path, line, value, message):
    """A negative speed or a zero density in a .run file is bad input naming the file and the line (it
    used to become 'not given' / 1.225 kg/m^3 silently); velocity 0 stays AVL's 'not given'."""
    root = Path(__file__).resolve().parents[3] / "models" / "avl"
    lines = (root / "uav.run").read_text().splitlines()
    lines[line - 1] = value
    run = tmp_path / "uav.run"
    run.write_text("\n".join(lines) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_avl(root / "uav.avl", root / "uav.mass")
        with pytest.raises(ModelError, match=re.escape(message)) as info:
            avl_case(model.aircraft, run, 1)
    assert info.value.key == f"line {line}" and str(run) in str(info.value)


def test_saved_c1_c2_cases_say_how_to_fly_them():
    """uav.run cases 2 (30° bank, CL = 0) and 3 (load factor 2, CL = 0) were saved from AVL's C1/C2
    set-ups: trimmed with the default set-up they carry a note naming --setup C1 / C2; case 1 none."""
    root = Path(__file__).resolve().parents[3] / "models" / "avl"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_avl(root / "uav.avl", root / "uav.mass")
        notes = {i: " ".join(avl_case(model.aircraft, root / "uav.run", i).notes) for i in (1, 2, 3)}
        c1 = avl_case(model.aircraft, root / "uav.run", 2, setup="C1")
    assert "--setup C1" in notes[2] and "--setup C2" in notes[3]
    assert "--setup" not in notes[1] and "--setup" not in " ".join(c1.notes)
