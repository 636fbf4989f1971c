"""HA144A rigid aerodynamics: the CAERO1 boxes as trimopt's vortex lattice vs the published MSC rigid
derivatives (3e-4: their printed digits) and vs the real AVL (optvl) on the same boxes (1e-4); splines
reproduce rigid motion."""


import numpy as np
import pytest
from calculix_check import require_module
from helpers import HA144A_DECK, HA144A_REFERENCE, ROOT

require_module("pyNastran")

from trimopt.nastran.aero import steady_aero  # noqa: E402
from trimopt.nastran.case import Sol144  # noqa: E402
from trimopt.nastran.splines import spline_matrix  # noqa: E402
from trimopt.structure.frame import rigid_body_modes  # noqa: E402

DECK, REF = HA144A_DECK, HA144A_REFERENCE


@pytest.fixture(scope="session")
def model(ha144a_model):
    return ha144a_model


@pytest.fixture(scope="module")
def rigid(model):
    return Sol144(model, 0.9).derivatives(40.0, "rigid")


def test_lattice_is_nastran_box_geometry(model):
    a = steady_aero(model, 0.9)
    lat = a.lattice
    assert lat.n_panels == 80  # 40 boxes + mirror images (SYMXZ = 1)
    # box 1100: root strip of the wing, LE (25, 0) .. (23.557, 2.5), chord 10 / 4
    j = list(model.box_ids).index(1100)
    c = lat.corners_g[a.j_index[j]]
    assert np.allclose(c[0], [25.0, 0.0, 0.0]) and np.allclose(c[3], [27.5, 0.0, 0.0])
    assert np.allclose(lat.control_g[a.j_index[j]], [25.0 - 1.443375 / 2 + 1.875, 1.25, 0.0], atol=1e-5)


@pytest.mark.parametrize("key", sorted(REF["rigid"]))
def test_rigid_derivatives_match_msc(rigid, key):
    """Published HA144A rigid derivatives (Table 7-1) within 3e-4, above the rounding of their 4-5 printed
    digits (up to 2.0e-4, CZδ -0.2461); measured <= 1.6e-4 (CZδ), the rest <= 5.3e-5."""
    assert rigid[key] == pytest.approx(REF["rigid"][key], rel=3e-4)


def test_rigid_regression(rigid):
    """Regression values (measured 2026-12-15): 6 digits."""
    assert rigid["CZ_ANGLEA"] == pytest.approx(-5.070975, rel=1e-6)
    assert rigid["CMY_PITCH"] == pytest.approx(-9.953998, rel=1e-6)
    assert rigid["CMY_ELEV"] == pytest.approx(0.5715301, rel=1e-6)


def test_same_boxes_in_avl(model):
    """The same boxes written as an AVL file (tests/data/nastran/ha144a.avl) and run by the real AVL (optvl)
    at Mach 0.9: CL0 (W2GJ as AINC), Cm0, CLα, Cmα, CLδ, Cmδ within 1e-4 (measured <= 5.1e-5, Cmα). AVL's
    finite vortex core between different surfaces (VRCOREW = 2 strip widths by default) is switched off:
    Nastran's lattice has none (with it every entry is >= 2.5e-3 off: CL0 0.25 %, CLδ 6.8 %)."""
    optvl = require_module("optvl")
    s = optvl.OVLSolver(geo_file=str(ROOT / "tests" / "data" / "nastran" / "ha144a.avl"))
    s.set_avl_fort_arr("CASE_R", "VRCOREW", 0.0)
    s.set_parameter("Mach", 0.9)

    def run(alpha_deg, elev_deg=0.0):
        s.set_constraint("alpha", "alpha", alpha_deg)
        s.set_constraint("ELEV", "ELEV", elev_deg)
        s.execute_run()
        return s.get_total_forces()

    f0, fp, fm, fd = run(0.0), run(0.5), run(-0.5), run(0.0, 1.0)
    d1 = np.radians(1.0)
    avl = dict(CL0=f0["CL"], Cm0=f0["Cm"], CLa=(fp["CL"] - fm["CL"]) / d1, Cma=(fp["Cm"] - fm["Cm"]) / d1,
               CLd=(fd["CL"] - f0["CL"]) / d1, Cmd=(fd["Cm"] - f0["Cm"]) / d1)
    d = Sol144(model, 0.9).derivatives(1.0, "rigid")
    # RCSID z points down: CL = -CZ; CMY (about y = basic y, nose up) = AVL Cm about Xref = 15
    ours = dict(CL0=-d["CZ_0"], Cm0=d["CMY_0"], CLa=-d["CZ_ANGLEA"], Cma=d["CMY_ANGLEA"], CLd=-d["CZ_ELEV"],
                Cmd=d["CMY_ELEV"])
    for k in avl:
        assert ours[k] == pytest.approx(avl[k], rel=1e-4), k


def test_splines_reproduce_rigid_motion(model):
    """SPLINE2 1501/1601: heave and pitch of the whole aircraft give uniform box heave / incidence (1e-12)."""
    a = steady_aero(model, 0.9)
    G = spline_matrix(model, a)
    D = rigid_body_modes(model.frame.xyz, [15.0, 0.0, 0.0], model.frame.cd)
    uk = G @ D
    assert np.allclose(uk[1::2, 4], 1.0, atol=1e-12)  # pitch → incidence 1
    assert np.allclose(uk[0::2, 2], 1.0, atol=1e-12)  # heave → w 1
    assert np.allclose(uk[0::2, 4], -(a.center[:, 0] - 15.0), atol=1e-12)
    assert np.allclose(uk[1::2, 2], 0.0, atol=1e-12)


def test_spline1_on_a_plate(model):
    """SPLINE1 (thin-plate spline) in place of the wing SPLINE2 on the same SET1 grids (a plane): rigid
    heave and pitch of the aircraft are reproduced at the wing boxes (1e-9)."""
    import dataclasses

    from trimopt.nastran.model import Spline

    sp = [s for s in model.splines if s.eid == 1601][0]
    s1 = Spline(1601, "SPLINE1", sp.caero, sp.box_ids, sp.grid_ids)
    m = dataclasses.replace(model, splines=(model.splines[0], s1))
    a = steady_aero(m, 0.9)
    G = spline_matrix(m, a)
    D = rigid_body_modes(m.frame.xyz, [15.0, 0.0, 0.0], m.frame.cd)
    uk = G @ D
    assert np.allclose(uk[1::2, 4], 1.0, atol=1e-9)
    assert np.allclose(uk[0::2, 4], -(a.center[:, 0] - 15.0), atol=1e-9)
