"""SUPORT1 and per-subcase constraint selection (case-control SPC and SUPORT1, MSC/NX Quick Reference Guide).

The r-set of a subcase is the union of every bulk SUPORT and the bulk SUPORT1 set its case-control
``SUPORT1 = n`` selects (global or in the subcase; pyNastran reads the abbreviation ``SUPORT = n`` the
original AEROBEAM deck uses as SUPORT1). Each subcase is constrained by its own SPC set. Checked on
tests/data/nastran/aerobeam_sc1.bdf (SUPORT 90 35 written there for the original's SUPORT1 201): the same
deck with SUPORT1 trims identically (to 1e-12), and the f06 trim of NX Nastran 8.5 (ANGLEA 2.417523e-2).
"""

from pathlib import Path

import numpy as np
import pytest
from calculix_check import require_module
from helpers import edited_copy

require_module("pyNastran")

from trimopt.errors import ModelError  # noqa: E402
from trimopt.nastran.case import Sol144, build_case, subcase_model  # noqa: E402
from trimopt.nastran.read import read_bdf, read_frame  # noqa: E402
from trimopt.trim.newton import solve_newton  # noqa: E402

DECK = Path(__file__).parents[2] / "data" / "nastran" / "aerobeam_sc1.bdf"
ANGLEA_F06 = 2.417523e-02
SUPORT = "SUPORT  90      35\n"
CC_SUB1 = "  TRIM    = 1 $\n"


def _edit(tmp_path, *pairs, name="deck.bdf"):
    return edited_copy(DECK, tmp_path / name, *pairs)


def _anglea(path, sub=1):
    with pytest.warns(UserWarning):
        case = build_case(read_bdf(path), sub)
    r = solve_newton(case.problem)
    assert r.success
    return r.inputs["ANGLEA"], case


@pytest.fixture(scope="module")
def reference():
    with pytest.warns(UserWarning):
        case = build_case(read_bdf(DECK), 1)
    r = solve_newton(case.problem)
    return r.inputs["ANGLEA"], case


@pytest.mark.parametrize("cc", ["  SUPORT1 = 201\n", "  suport  = 201   $ symmetry\n"])
def test_suport1_selected_in_the_subcase(tmp_path, reference, cc):
    """SUPORT1 201 (90 35) selected by the subcase (or by the abbreviation SUPORT, as the original deck
    writes it) is the r-set SUPORT 90 35 was: the same trim; an unselected SUPORT1 set is a note."""
    p = _edit(tmp_path, (SUPORT, "SUPORT1 201     90      35\nSUPORT1 101     90      246\n"),
              (CC_SUB1, CC_SUB1 + cc))
    with pytest.warns(UserWarning, match=r"SUPORT1 101 ignored \(selected by no subcase"):
        m = read_bdf(p)
    assert m.subcases[1].suport1 == 201 and m.frame.suport_dofs.size == 2
    a, case = _anglea(p)
    assert np.array_equal(case.sol.fem.r, reference[1].sol.fem.r)
    assert a == pytest.approx(reference[0], rel=1e-12)
    assert a == pytest.approx(ANGLEA_F06, rel=2e-4)


def test_global_suport1_and_union_with_suport(tmp_path, reference):
    """A global SUPORT1 applies to every subcase; SUPORT (90 3) and SUPORT1 (90 5) make the r-set 90 35."""
    p = _edit(tmp_path, (SUPORT, "SUPORT  90      3\nSUPORT1 7       90      5\n"),
              ("SPC     = 101\n", "SPC     = 101\nSUPORT1 = 7\n"))
    m = read_bdf(p)
    assert m.subcases[1].suport1 == 7
    a, case = _anglea(p)
    assert np.array_equal(case.sol.fem.r, reference[1].sol.fem.r)
    assert a == pytest.approx(reference[0], rel=1e-12)


def test_unselected_suport1_is_not_the_r_set(tmp_path):
    """Without a case-control SUPORT1 the bulk SUPORT1 set is not used (a note): no SUPORT, refused."""
    p = _edit(tmp_path, (SUPORT, "SUPORT1 201     90      35\n"))
    with pytest.warns(UserWarning, match="SUPORT1 201 ignored"):
        m = read_bdf(p)
    assert m.frame.suport_dofs.size == 0
    with pytest.raises(ModelError, match="no SUPORT"):
        with pytest.warns(UserWarning):
            build_case(m, 1)


def test_missing_suport1_set_is_refused(tmp_path):
    p = _edit(tmp_path, (SUPORT, "SUPORT1 201     90      35\n"), (CC_SUB1, CC_SUB1 + "  SUPORT1 = 202\n"))
    with pytest.raises(ModelError, match="SUPORT1 set 202 selected in the case control is not in the bulk") as err:
        read_bdf(p)
    assert err.value.key == "SUBCASE 1 SUPORT1" and "deck.bdf" in str(err.value)
    q = _edit(tmp_path, (SUPORT, "SUPORT1 201     90      35\n"), ("SPC     = 101\n", "SPC     = 101\nSUPORT1 = 9\n"),
              name="global.bdf")
    with pytest.raises(ModelError, match="SUPORT1 set 9 selected") as err:
        read_bdf(q)
    assert err.value.key == "SUBCASE 1 SUPORT1"  # inherited by subcase 1


def test_suport1_grid_not_defined_is_refused(tmp_path):
    p = _edit(tmp_path, (SUPORT, "SUPORT1 201     91      35\n"), (CC_SUB1, CC_SUB1 + "  SUPORT1 = 201\n"))
    with pytest.raises(ModelError, match=r"nids=\[91\] are not a GRID.*required by SUPORT1") as err:
        read_bdf(p)  # pyNastran's cross-reference names the card
    assert err.value.key == "bulk data"


def test_each_subcase_has_its_own_suport1_and_spc(tmp_path, reference):
    """Two subcases with different SPC and SUPORT1 sets (as the original AEROBEAM's 1 and 3): each is
    analysed with its own."""
    sub2 = ("SUBCASE 2\n  aesymxz = symmetric\n  SPC = 1\n  SUPORT1 = 301\n  TRIM = 1\n")
    p = _edit(tmp_path, (SUPORT, "SUPORT1 201     90      35\nSUPORT1 301     90      3\n"),
              (CC_SUB1, CC_SUB1 + "  SUPORT1 = 201\n  SPC = 101\n" + sub2))
    m = read_bdf(p)
    assert (m.subcases[1].spc, m.subcases[2].spc) == (101, 1)
    m1, _ = subcase_model(m, 1)
    with pytest.warns(UserWarning):
        m2, _ = subcase_model(m, 2)
    assert m1.frame.suport_dofs.size == 2 and m2.frame.suport_dofs.size == 1
    i90 = int(np.nonzero(m.frame.node_ids == 90)[0][0])
    assert 6 * i90 + 2 not in set(m1.frame.spc_dofs.tolist())  # SPC 101: 1246 at GRID 90
    assert 6 * i90 + 2 in set(m2.frame.spc_dofs.tolist())  # SPC 1: 135
    a1, _ = _anglea(p, 1)
    assert a1 == pytest.approx(reference[0], rel=1e-12)
    # the deck's frame is the first subcase's
    assert np.array_equal(m.frame.suport_dofs, m1.frame.suport_dofs)


def test_structure_only_with_different_spc_sets_needs_a_choice(tmp_path):
    sub2 = "SUBCASE 2\n  SPC = 1\n  TRIM = 1\n"
    p = _edit(tmp_path, (CC_SUB1, CC_SUB1 + sub2))
    with pytest.raises(ModelError, match=r"different SPC sets \[1, 101\]") as err:
        read_frame(p)
    assert err.value.key == "SPC"
    spec = read_frame(p, spc=1)
    i90 = int(np.nonzero(spec.node_ids == 90)[0][0])
    assert {6 * i90 + 0, 6 * i90 + 2, 6 * i90 + 4} <= set(spec.spc_dofs.tolist())


def test_rigid_body_mass_of_the_suport1_r_set(tmp_path, reference):
    """The SUPORT1 r-set's rigid-body mass is the SUPORT one's (the weight 8979.667 lb x WTMASS in z)."""
    p = _edit(tmp_path, (SUPORT, "SUPORT1 201     90      35\n"), (CC_SUB1, CC_SUB1 + "  SUPORT1 = 201\n"))
    with pytest.warns(UserWarning):
        m, trim = subcase_model(read_bdf(p), 1)
    s = Sol144(m, trim.mach)
    assert np.allclose(s.M_r, reference[1].sol.M_r, rtol=1e-12)
