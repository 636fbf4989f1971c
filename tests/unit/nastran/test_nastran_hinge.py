"""AESURF hinge moments of the published AEROBEAM deck (tests/data/nastran/aerobeam.bdf) against NX Nastran
8.5 MP1's models/aero/aerobeam.f06, subcase 1 (symmetric pull-out, M 0.9, q 1200, URDD3 = -6 g).

The f06 prints, per AESURF, the "NON-DIMENSIONAL HINGE MOMENT DERIVATIVE COEFFICIENTS" (page 37: rigid,
restrained, unrestrained; CREFC = CREFS = 1) and at the trim the "CONTROL SURFACE POSITION AND HINGE MOMENT
RESULTS" (page 41) with the HINGE MOMENT monitor points (page 44: RIGID AIR, ELASTIC REST.). trimopt's hinge
moment (:func:`trimopt.nastran.case.hinge_matrix`): the moment about the y axis of CID1 through its origin of
the ALID1 boxes' normal forces at their quarter-chord points, ``CH = H / (q CREFS CREFC)``.

Tolerances (7 printed digits; the trim and the stability tables match to <= 6.1e-7):

* 2e-6 relative for every entry whose box contributions do not cancel (measured <= 1.8e-6; the AILERON
  entries run 1.1e-6 to 1.8e-6, the ELEV ones <= 1.0e-6) and for the trim's hinge moments (ELEV -1.0e-6 /
  -1.9e-7 rigid, AILERON +1.4e-6 / +1.4e-6);
* two entries are differences of much larger terms and get the absolute tolerance 2e-6 x the surface's own
  rigid deflection derivative (the size of a non-cancelling entry of that surface): ELEV's CH_ANGLEA (its
  canard boxes' contributions cancel 9.4 : 1; rigid -3.5e-6, restrained -1.2e-5, unrestrained +1.1e-5 relative)
  and AILERON's CH_ELEV elastic (0.179 and 0.0293 left of -0.763 rigid: +1.2e-5, +6.7e-5 relative).
"""

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from calculix_check import require_module

require_module("pyNastran")

from trimopt.errors import ModelError  # noqa: E402
from trimopt.nastran.case import build_case, hinge_matrix  # noqa: E402
from trimopt.nastran.model import Frame  # noqa: E402
from trimopt.nastran.read import read_bdf  # noqa: E402
from trimopt.trim.newton import solve_newton  # noqa: E402

DECK = Path(__file__).parents[2] / "data" / "nastran" / "aerobeam.bdf"
VARIANTS = ("rigid", "restrained", "unrestrained")
#: aerobeam.f06 page 37: {surface: {variable: (rigid, restrained, unrestrained)}}
F06_CH = {
    "ELEV": {"0": (-1.541221e-01, -1.863353e-01, -2.190977e-01), "ANGLEA": (3.103154e+01, 8.301254e+00, -1.013818e+01),
             "PITCH": (-6.124346e+02, -6.291538e+02, -6.748878e+02), "URDD3": (0.0, 7.550295e-02, 0.0),
             "URDD5": (0.0, 1.103827e+00, 0.0), "ELEV": (1.193385e+02, 1.150653e+02, 1.153977e+02),
             "AILERON": (1.268611e+01, 1.391713e+01, 1.869295e+01)},
    "AILERON": {"0": (3.358216e-02, 3.764948e-02, 4.582548e-02), "ANGLEA": (1.847822e+01, 2.175101e+01, 2.628582e+01),
                "PITCH": (8.614953e+01, 8.621321e+01, 9.809777e+01), "URDD3": (0.0, -1.912826e-02, 0.0),
                "URDD5": (0.0, -3.357127e-01, 0.0), "ELEV": (-7.632635e-01, 1.790842e-01, 2.930591e-02),
                "AILERON": (-5.146253e+01, -5.137836e+01, -5.267192e+01)},
}
#: entries that are differences of larger terms (see the module docstring): absolute tolerance 2e-6 x the
#: surface's own rigid deflection derivative
CANCELLING = {("ELEV", "ANGLEA", "rigid"), ("ELEV", "ANGLEA", "restrained"), ("ELEV", "ANGLEA", "unrestrained"),
              ("AILERON", "ELEV", "restrained"), ("AILERON", "ELEV", "unrestrained")}
#: pages 41 and 44: the trim's hinge moments (ELASTIC REST. = the trim's value) and RIGID AIR [lb ft]
F06_H = {"ELEV": 1.171915e+04, "AILERON": 8.329642e+02}
F06_H_RIGID = {"ELEV": 1.341559e+04, "AILERON": 4.951283e+02}
REL = 2e-6
#: the restrained stability derivatives per unit URDD3 / URDD5 (page 34-35), the same inertial-load columns
F06_URDD = {"CZ_URDD3": 2.379928e-03, "CMY_URDD3": 1.690692e-03, "CZ_URDD5": 4.282390e-02, "CMY_URDD5": 2.813801e-02}


@pytest.fixture(scope="module")
def trimmed():
    with pytest.warns(UserWarning):
        case = build_case(read_bdf(DECK), 1)
    r = solve_newton(case.problem)
    assert r.success
    x = np.array([r.inputs.get(lab, case.trim.fixed.get(lab, 0.0)) for lab in case.sol.labels])
    return case, x


def _tolerance(surface, var, variant):
    ref = F06_CH[surface][var][VARIANTS.index(variant)]
    if (surface, var, variant) in CANCELLING:
        return 2e-6 * abs(F06_CH[surface][surface][0])
    return max(REL * abs(ref), 1e-12)


def _table_errors(sol, q):
    """(surface, variable, variant, got, ref, tol) of every printed entry."""
    rows = []
    for variant in VARIANTS:
        d = sol.hinge_moment_derivatives(q, variant)
        for surface, entries in F06_CH.items():
            for var, refs in entries.items():
                ref = refs[VARIANTS.index(variant)]
                rows.append((surface, var, variant, d[surface][f"CH_{var}"], ref, _tolerance(surface, var, variant)))
    return rows


def test_hinge_moment_derivative_tables_match_nx(trimmed):
    case, _ = trimmed
    for surface, var, variant, got, ref, tol in _table_errors(case.sol, case.trim.q):
        assert got == pytest.approx(ref, abs=tol), (surface, var, variant)
    # the fin lies in the plane of symmetry: no symmetric load in trimopt, f06 ~1e-15 for every variable but its
    # own deflection (CH_RUDDER: f06 -11.72 rigid, -11.70 elastic; not reproduced, see docs/nastran.md)
    rud = case.sol.hinge_moment_derivatives(case.trim.q, "rigid")["RUDDER"]
    assert all(v == 0.0 for v in rud.values())


def test_trim_hinge_moments_match_nx(trimmed):
    case, x = trimmed
    h = case.hinge_moment_results(x)
    for surface in F06_H:
        assert h[surface]["H"] == pytest.approx(F06_H[surface], rel=REL), surface
        assert h[surface]["H_rigid"] == pytest.approx(F06_H_RIGID[surface], rel=REL), surface
        assert h[surface]["CH"] == pytest.approx(h[surface]["H"] / case.trim.q)  # CREFC = CREFS = 1
    assert h["RUDDER"]["H"] == 0.0  # f06 7.57e-12: in the plane of symmetry
    assert h["ELEV"]["position"] == pytest.approx(8.868548e-02, rel=REL)


def test_restrained_acceleration_columns_match_nx(trimmed):
    """The restrained table's URDD columns (the deformation under the inertial loads): URDD5 per unit
    rad/s^2 x AUNITS, as NX scales it (per rad/s^2 it would be 1/32.174 of the f06)."""
    case, _ = trimmed
    d = case.sol.derivatives(case.trim.q, "restrained", accelerations=True)
    for key, ref in F06_URDD.items():
        assert d[key] == pytest.approx(ref, rel=REL), key
    assert "CZ_URDD3" not in case.sol.derivatives(case.trim.q, "restrained")  # the default table unchanged


def _perturbed(case, how):
    """The hinge matrix with one element of the formula changed."""
    m, aero = case.model, case.sol.aero
    if how == "sign":
        ctl = tuple(replace(c, frame=Frame(c.frame.cid, c.frame.origin, c.frame.axes * [1, -1, 1])) for c in m.controls)
        return hinge_matrix(replace(m, controls=ctl), aero)
    if how == "origin":  # the hinge line 1 % of the canard chord aft
        ctl = tuple(replace(c, frame=Frame(c.frame.cid, c.frame.origin + [0.1, 0.0, 0.0], c.frame.axes))
                    for c in m.controls)
        return hinge_matrix(replace(m, controls=ctl), aero)
    if how == "box centre":  # the force at the box centre instead of its quarter chord
        return hinge_matrix(m, replace(aero, force_point=aero.center))
    raise ValueError(how)


@pytest.mark.parametrize("how", ["sign", "origin", "box centre", "chord"])
def test_the_tests_catch_a_perturbed_formula(trimmed, how):
    """Each perturbation of the formula puts the table outside its tolerances, and (all but the reference
    chord, which only scales CH) the trim's hinge moments too."""
    case, x = trimmed
    sol, q = case.sol, case.trim.q
    saved = sol.H_box, sol.hinge_ref
    try:
        if how == "chord":  # CREFC read as 1.01: the coefficients (the table) change, the moment H does not
            sol.hinge_ref = saved[1] * 1.01
        else:
            sol.H_box = _perturbed(case, how)
        h = case.hinge_moment_results(x)
        trim_ok = all(h[s]["H"] == pytest.approx(F06_H[s], rel=REL) for s in F06_H)
        table_ok = all(got == pytest.approx(ref, abs=tol) for *_, got, ref, tol in _table_errors(sol, q))
    finally:
        sol.H_box, sol.hinge_ref = saved
    assert not table_ok, how
    assert trim_ok == (how == "chord"), how


def test_crefc_crefs_scale_the_coefficient_only(tmp_path, trimmed):
    case, x = trimmed
    text = DECK.read_text()
    old = "AESURF  517     AILERON 110     2000\n"
    assert old in text
    p = tmp_path / "cref.bdf"
    p.write_text(text.replace(old, "AESURF,517,AILERON,110,2000,,,1.0,LDW,\n,2.5,4.0\n"))
    with pytest.warns(UserWarning):
        c2 = build_case(read_bdf(p), 1)
    ail = [c for c in c2.model.controls if c.label == "AILERON"][0]
    assert (ail.crefc, ail.crefs) == (2.5, 4.0)
    h1, h2 = case.hinge_moment_results(x)["AILERON"], c2.hinge_moment_results(x)["AILERON"]
    assert h2["H"] == pytest.approx(h1["H"], rel=1e-12)
    assert h2["CH"] == pytest.approx(h1["CH"] / 10.0, rel=1e-12)
    d1 = case.sol.hinge_moment_derivatives(case.trim.q, "rigid")["AILERON"]
    d2 = c2.sol.hinge_moment_derivatives(case.trim.q, "rigid")["AILERON"]
    assert d2["CH_ANGLEA"] == pytest.approx(d1["CH_ANGLEA"] / 10.0, rel=1e-12)


def _deck(tmp_path, old, new):
    text = DECK.read_text()
    assert old in text, old
    p = tmp_path / "bad.bdf"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize("old,new,match,key", [
    ("CORD2R  110     0", "CORD2C  110     0", r"AESURF 517 AILERON: CID1 110 \(CORD2C\) is not a rectangular",
     "AESURF 517"),
    ("AELIST  2000    1119", "AELIST  2000    9119", r"AESURF 517 AILERON: AELIST 2000 names boxes \[9119\]",
     "AESURF 517"),
    ("AESURF  517     AILERON 110     2000\n", "AESURF,517,AILERON,110,2000,,,1.0,LDW,\n,-1.0\n",
     r"AESURF 517 AILERON: CREFC = -1 and CREFS = 1 must be positive", "AESURF 517"),
    # an undefined CID1 is refused by pyNastran's cross-reference already (its message names the AESURF)
    ("AESURF  517     AILERON 110     2000", "AESURF  517     AILERON 111     2000",
     r"cid=111 not found, which is required by AESURF eid=AILERON", "bulk data"),
])
def test_bad_hinge_input_is_a_model_error(tmp_path, old, new, match, key):
    p = _deck(tmp_path, old, new)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ModelError, match=match) as err:
            read_bdf(p)
    assert err.value.key == key and "bad.bdf" in str(err.value)


def test_hinge_matrix_refuses_boxes_not_in_the_model(trimmed):
    case, _ = trimmed
    m = case.model
    ctl = tuple(replace(c, box_ids=np.append(c.box_ids, 99999)) if c.label == "ELEV" else c for c in m.controls)
    with pytest.raises(ModelError, match=r"AESURF 505 ELEV: its boxes \[99999\] are not boxes of the model") as err:
        hinge_matrix(replace(m, controls=ctl), case.sol.aero)
    assert err.value.key == "AESURF 505"


def test_cli_reports_hinge_moments(tmp_path, capsys):
    import json

    from trimopt.cli import main

    out, der = tmp_path / "r.json", tmp_path / "d.json"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["trim", str(DECK), "--subcase", "1", "--output", str(out)]) == 0
        assert main(["derivatives", str(DECK), "--subcase", "1", "--output", str(der)]) == 0
    text = capsys.readouterr().out
    assert "HINGE MOMENT RESULTS" in text and "HINGE MOMENT DERIVATIVE" in text
    h = json.loads(out.read_text())["monitor"]["hinge_moment"]
    assert h["ELEV"]["H"] == pytest.approx(F06_H["ELEV"], rel=REL)
    assert h["AILERON"]["H_rigid"] == pytest.approx(F06_H_RIGID["AILERON"], rel=REL)
    d = json.loads(der.read_text())["hinge_moment"]
    assert d["restrained"]["ELEV"]["CH_URDD3"] == pytest.approx(F06_CH["ELEV"]["URDD3"][1], rel=REL)
