"""ILC-8 lift+cruise (rigid, AEQR = 0) against MSC Nastran 2016's print of the same deck.

Deck: ``tests/data/nastran/ilc8_rigid.bdf`` (NastAero ``ilc8_msc_sol144_v6_rigid.bdf``: CQUAD4/PSHELL shells read for
their mass, CBAR, RBE2, CONM2, SUPORT 101519 123456, two AELINKed ruddervators on AEPARMs ELEV and RUD). Reference:
``ilc8_msc_sol144_v6_rigid_MSC.f06`` of the same folder; the page of each value is noted. Tolerances: one unit of the
7th printed digit (1.5 where MSC's last digit is off by one: ROLL CMX, ANGLEA of subcases 2 and 7), except where docs/nastran.md states a gap (the ruddervators' own derivatives 1.5e-6, their hinge
moments 5.5e-6, and the lateral trim, where MSC's inertia differs from its own weight generator).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyNastran")

from trimopt.errors import ModelError  # noqa: E402
from trimopt.nastran.case import build_case  # noqa: E402
from trimopt.nastran.read import _quad_lumping, read_bdf  # noqa: E402
from trimopt.structure.frame import FrameModel  # noqa: E402

DECK = Path(__file__).resolve().parents[2] / "data" / "nastran" / "ilc8_rigid.bdf"

#: GRID POINT WEIGHT GENERATOR, reference point 0 (page 5): MO, CG, I(S) (products as printed), I(Q)
MO_F06 = np.array([
    [1.900001E+00, 0.0, 0.0, 0.0, -2.170228E+02, 1.172428E-07],
    [0.0, 1.900001E+00, 0.0, 2.170228E+02, 0.0, 8.454708E+03],
    [0.0, 0.0, 1.900001E+00, -1.172427E-07, -8.454708E+03, 0.0],
    [0.0, 2.170228E+02, -1.172427E-07, 7.201094E+06, 1.072770E-03, 6.743309E+05],
    [-2.170228E+02, 0.0, -8.454708E+03, 1.072770E-03, 4.368375E+07, -1.489298E-10],
    [1.172428E-07, 8.454708E+03, 0.0, 6.743309E+05, -1.489298E-10, 4.907552E+07]])
CG_F06 = (4.449845E+03, -6.170671E-08, -1.142225E+02)
IS_F06 = np.array([[7.176306E+06, -5.510585E-04, 2.913869E+05],
                   [-5.510585E-04, 6.036826E+06, -1.339162E-05],
                   [2.913869E+05, -1.339162E-05, 1.145338E+07]])
IQ_F06 = (6.036826E+06, 7.156545E+06, 1.147314E+07)

#: subcase 1 (q = 9.8e-4, Mach 0.117543), rigid UNSPLINED column (pages 81-82)
RIGID_F06 = {
    ("ANGLEA", "CZ"): 5.194728E+00, ("ANGLEA", "CMY"): -1.682749E+01,
    ("SIDES", "CY"): -2.208994E-01, ("SIDES", "CMX"): 3.992434E-02, ("SIDES", "CMZ"): -1.534231E-01,
    ("ROLL", "CY"): 2.518845E-02, ("ROLL", "CMX"): -5.509571E-01, ("ROLL", "CMZ"): 1.730559E-02,
    ("YAW", "CY"): -3.197236E-01, ("YAW", "CMX"): 5.802378E-02, ("YAW", "CMZ"): -2.222794E-01,
}
SURFACE_F06 = {  # ELEVR; ELEVL has CY, CMX, CMZ of the opposite sign
    "CY": -9.029703E-02, "CZ": 1.294596E-01, "CMX": 1.736194E-02, "CMY": -7.871912E-01, "CMZ": -6.451284E-02}
#: ELEVR hinge moment derivatives, rigid (page 84); CREFC = CREFS = 1
HINGE_F06 = {"ELEVR": -2.426334E+08, "ELEVL": -3.461285E+06, "ANGLEA": -6.050987E+07, "SIDES": -6.323168E+07,
             "ROLL": 1.859971E+06, "YAW": -9.755890E+07}
#: AEROELASTIC TRIM VARIABLES, hinge moments, total-vehicle CZ, CMY (pages 88-89, 115-116, 142-143, 169-170, 196-197,
#: 223-224): subcase -> (ANGLEA, ELEVR = ELEVL, ELEVR hinge moment [N mm], CZ, CMY)
TRIM_F06 = {
    1: (2.215641E-01, 9.074501E-02, -3.502391E+04, 1.174461E+00, -3.871235E+00),
    2: (9.781422E-02, 4.058503E-02, -3.527314E+04, 5.219825E-01, -1.720549E+00),
    3: (5.449633E-02, 2.303289E-02, -3.563305E+04, 2.936152E-01, -9.678088E-01),
    4: (2.641465E-01, 1.106413E-01, -1.347356E+05, 1.416534E+00, -4.669154E+00),
    5: (-1.056586E-01, -4.425652E-02, 5.389424E+04, -5.666138E-01, 1.867662E+00),
    6: (1.308725E-01, 5.667014E-02, -1.372401E+05, 7.140721E-01, -2.353711E+00),
}
#: subcase 7 (5 deg sideslip, page 250-251): ANGLEA, ELEVR, ELEVL, CZ, CMY
TRIM7_F06 = (9.781422E-02, -5.520434E-02, 1.363744E-01, 5.219825E-01, -1.720549E+00)


def unit7(v: float) -> float:
    """One unit of the 7th significant digit of ``v`` (the f06's E-format: d.dddddd)."""
    return 10.0 ** (np.floor(np.log10(abs(v))) - 6)


@pytest.fixture(scope="module")
def model():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_bdf(DECK)


@pytest.fixture(scope="module")
def cases(model):
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for sc in range(1, 8):
            case = build_case(model, sc)
            r = case.run()
            assert r.success, (sc, r.status, r.message)
            x = np.array([r.inputs[lab] if lab in r.inputs else case.trim.fixed.get(lab, 0.0)
                          for lab in case.sol.labels])
            out[sc] = (case, r, x)
    return out


def test_deck_cards(model):
    assert model.mass_only == ("CQUAD4 1", "2592 CQUAD4")
    assert model.aeparm == ("ELEV", "RUD")
    assert [(lk.sid, lk.dependent, lk.terms) for lk in model.aelinks] == [
        (0, "ELEVR", (("ELEV", 1.0), ("RUD", 1.0))), (0, "ELEVL", (("ELEV", 1.0), ("RUD", -1.0)))]
    assert len(model.frame.node_ids) == 2644 and len(model.frame.elem_ids) == 1397


def test_weight_generator_to_every_printed_digit(model):
    MO = FrameModel(model.frame).rigid_mass(np.zeros(3))
    scale = np.sqrt(np.outer(np.diag(MO_F06), np.diag(MO_F06)))
    for i in range(6):
        for j in range(6):
            ref = MO_F06[i, j]
            if abs(ref) > 1e-9 * scale[i, j]:
                assert MO[i, j] == pytest.approx(ref, rel=0, abs=0.5 * unit7(ref)), (i, j)
            else:  # the print's roundoff terms (1e-7 ... 1e-10 in a matrix of 1e7)
                assert abs(MO[i, j]) <= 1e-9 * scale[i, j], (i, j)
    m = MO[0, 0]
    cg = np.array([MO[1, 5], -MO[0, 5], MO[0, 4]]) / m
    assert cg[0] == pytest.approx(CG_F06[0], rel=0, abs=0.5 * unit7(CG_F06[0]))
    assert cg[2] == pytest.approx(CG_F06[2], rel=0, abs=0.5 * unit7(CG_F06[2]))
    # y: the deck's roundoff coordinates (GRID y = 1.54-14 ...): 6.2e-8 mm, to 1e-13 mm
    assert cg[1] == pytest.approx(CG_F06[1], rel=0, abs=1e-13)
    J = MO[3:, 3:] - m * (cg @ cg * np.eye(3) - np.outer(cg, cg))  # inertia tensor about the CG
    I_s = np.diag(np.diag(J)) - (J - np.diag(np.diag(J)))  # the f06 prints the products of inertia
    for i, j in ((0, 0), (1, 1), (2, 2), (0, 2)):
        assert I_s[i, j] == pytest.approx(IS_F06[i, j], rel=0, abs=unit7(IS_F06[i, j])), (i, j)
    for got, ref in zip(np.linalg.eigvalsh(J), IQ_F06):
        assert got == pytest.approx(ref, rel=0, abs=0.5 * unit7(ref))


def test_shell_lumping_against_closed_forms():
    # a flat trapezoid: bottom a (grids 1-2) at y = 0, top b (3-4) at y = h: Nastran's lumped mass (row sums of the
    # bilinear element) is h (2a + b) / 12 at each bottom grid, h (a + 2b) / 12 at each top grid
    a, b, h = 4.0, 2.0, 3.0
    P = np.array([[[0, 0, 0], [a, 0, 0], [a - (a - b) / 2, h, 0], [(a - b) / 2, h, 0]]], float)
    area, share = _quad_lumping(P)
    assert area[0] == pytest.approx((a + b) * h / 2, rel=1e-14)
    expected = np.array([2 * a + b, 2 * a + b, a + 2 * b, a + 2 * b]) * h / 12 / ((a + b) * h / 2)
    assert share[0] == pytest.approx(expected, rel=1e-13)
    # a parallelogram: equal quarters; a warped quad: the mean plane's area |d13 x d24| / 2
    P2 = np.array([[[0, 0, 0], [2, 0, 0], [3, 1, 0], [1, 1, 0]], [[0, 0, 0.1], [1, 0, -0.1], [1, 1, 0.1], [0, 1, -0.1]]])
    area2, share2 = _quad_lumping(P2.astype(float))
    assert share2[0] == pytest.approx(np.full(4, 0.25), rel=1e-13)
    assert area2[1] == pytest.approx(1.0, rel=1e-14)
    assert share2[1] == pytest.approx(np.full(4, 0.25), rel=1e-13)


def test_rigid_derivatives_to_the_printed_digits(cases):
    case = cases[1][0]
    d = case.sol.derivatives(case.trim.q, "rigid")
    for (lab, c), ref in RIGID_F06.items():
        assert d[f"{c}_{lab}"] == pytest.approx(ref, rel=0, abs=1.5 * unit7(ref)), (lab, c)
    for c, ref in SURFACE_F06.items():
        sign = -1.0 if c in ("CY", "CMX", "CMZ") else 1.0
        assert d[f"{c}_ELEVR"] == pytest.approx(ref, rel=1.5e-6), c  # the ruddervators' gap (docs/nastran.md)
        assert d[f"{c}_ELEVL"] == pytest.approx(sign * ref, rel=1.5e-6), c
    # the AEPARM rows are their linked surfaces' sums (MSC prints 0 there: it applies the links in the trim only)
    for c in SURFACE_F06:
        assert d[f"{c}_ELEV"] == pytest.approx(d[f"{c}_ELEVR"] + d[f"{c}_ELEVL"], rel=1e-12, abs=1e-15)
        assert d[f"{c}_RUD"] == pytest.approx(d[f"{c}_ELEVR"] - d[f"{c}_ELEVL"], rel=1e-12, abs=1e-15)


def test_hinge_moment_derivatives(cases):
    case = cases[1][0]
    h = case.sol.hinge_moment_derivatives(case.trim.q, "rigid")
    for lab, ref in HINGE_F06.items():
        assert h["ELEVR"][f"CH_{lab}"] == pytest.approx(ref, rel=6e-6), lab  # the gap of docs/nastran.md
    assert h["ELEVL"]["CH_ELEVL"] == pytest.approx(h["ELEVR"]["CH_ELEVR"], rel=1e-9)
    assert h["ELEVL"]["CH_SIDES"] == pytest.approx(-h["ELEVR"]["CH_SIDES"], rel=1e-9)


@pytest.mark.parametrize("sc", sorted(TRIM_F06))
def test_symmetric_trims(cases, sc):
    case, r, x = cases[sc]
    alpha, elev, hinge, cz, cmy = TRIM_F06[sc]
    assert r.inputs["ANGLEA"] == pytest.approx(alpha, rel=0, abs=1.5 * unit7(alpha))
    pos = case.sol.control_positions(x)
    # ELEV = ELEVR by the AELINK (QRG: u_D = sum C_i u_Ii); MSC prints its AEPARM ELEV as -ELEVR
    assert r.inputs["ELEV"] == pytest.approx(pos["ELEVR"], rel=1e-14)
    assert pos["ELEVR"] == pytest.approx(elev, rel=2e-6) and pos["ELEVL"] == pytest.approx(elev, rel=2e-6)
    assert r.outputs["CZ"] == pytest.approx(cz, rel=0, abs=unit7(cz))
    assert r.outputs["CMY"] == pytest.approx(cmy, rel=0, abs=unit7(cmy))
    h = case.hinge_moment_results(x)
    assert h["ELEVR"]["H"] == pytest.approx(hinge, rel=6e-6)
    # the rigid body's lateral balance: no side force, no lateral acceleration (MSC prints URDD2 = 1.0145 URDD3, from
    # inertia coefficients that are not its weight generator's, docs/nastran.md)
    assert abs(r.outputs["URDD2"]) < 1e-9 * abs(r.outputs["URDD3"])
    assert r.outputs["URDD5"] == pytest.approx(0.0, abs=1e-12)  # held at 0: SUPORT dof 5 has no AESTAT


def test_sideslip_trim_longitudinal(cases):
    case, r, x = cases[7]
    alpha, elevr, elevl, cz, cmy = TRIM7_F06
    pos = case.sol.control_positions(x)
    assert r.inputs["ANGLEA"] == pytest.approx(alpha, rel=0, abs=1.5 * unit7(alpha))
    assert (pos["ELEVR"] + pos["ELEVL"]) / 2 == pytest.approx((elevr + elevl) / 2, rel=2e-6)
    assert r.outputs["CZ"] == pytest.approx(cz, rel=0, abs=unit7(cz))
    assert r.outputs["CMY"] == pytest.approx(cmy, rel=0, abs=unit7(cmy))
    # the rudder balances the yaw moment (URDD6 = 0): -0.1005 against MSC's -0.0958, whose yaw equation has its
    # inertia coupling (docs/nastran.md); within 5 %
    assert (pos["ELEVR"] - pos["ELEVL"]) / 2 == pytest.approx((elevr - elevl) / 2, rel=0.06)
    assert r.outputs["URDD6"] == pytest.approx(0.0, abs=1e-12)


def test_splined_loads_are_the_box_resultants(cases):
    # the rigid-body equations take the splined loads D^T G^T S_k f: they must be the boxes' resultant about the
    # SUPORT point (the spline in each panel's plane; a downward box normal reverses the box pitch axis)
    case = cases[1][0]
    sol = case.sol
    spec = sol.fem.spec
    F, M = sol.aero.box_loads(spec.xyz[spec.node_index(101519)])
    f = sol.aero.Q @ sol.Theta
    box = np.vstack([F.T @ f, M.T @ f])
    splined = sol.D.T @ sol.Q_ax
    scale = np.abs(box).max(axis=1, keepdims=True)
    assert np.abs(splined - box).max() <= 1e-9 * scale.max()
    assert np.all(np.abs(splined - box) <= 1e-9 * scale + 1e-6)


def test_elastic_variants_refused_naming_the_shells(model, tmp_path):
    elastic = _edited(tmp_path, "TRIM    1       0.1175430.00098 ROLL    0.0     YAW     0.0     0.0",
                      "TRIM    1       0.1175430.00098 ROLL    0.0     YAW     0.0     1.0")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = read_bdf(elastic)
        for variant in (None, "restrained"):
            with pytest.raises(ModelError, match="CQUAD4 1.*stiffness of the 2592 CQUAD4 shells is not modelled"):
                build_case(m, 1, variant=variant)
        case = build_case(model, 1)
    with pytest.raises(ModelError, match="CQUAD4 1"):
        case.sol.divergence_pressures(1)
    with pytest.raises(ModelError, match="CQUAD4 1"):
        case.sol.derivatives(case.trim.q, "unrestrained")
    assert case.sol.solve(np.zeros(len(case.sol.labels)), case.trim.q, "rigid")["u_a"] is None


def _edited(tmp_path, old: str, new: str) -> Path:
    text = DECK.read_text()
    assert text.count(old) == 1, old
    p = tmp_path / "ilc8_edit.bdf"
    p.write_text(text.replace(old, new))
    return p


def test_aelink_checks(tmp_path):
    fixing_dependent = _edited(tmp_path, "+       SIDES   0.0     RUD     0.0     URDD3   3.8\nTRIM    5",
                               "+       SIDES   0.0     ELEVR   0.0     URDD3   3.8\nTRIM    5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = read_bdf(fixing_dependent)
        with pytest.raises(ModelError, match="TRIM 4.*ELEVR is the dependent of an AELINK"):
            build_case(m, 4)
        bad_independent = _edited(tmp_path, "AELINK  ALWAYS  ELEVL   ELEV    1.0     RUD     -1.0",
                                  "AELINK  ALWAYS  ELEVL   ELEV    1.0     FLAP    -1.0")
        with pytest.raises(ModelError, match="AELINK ALWAYS ELEVL.*FLAP is none of"):
            read_bdf(bad_independent)
        chained = _edited(tmp_path, "AELINK  ALWAYS  ELEVL   ELEV    1.0     RUD     -1.0",
                          "AELINK  ALWAYS  ELEVL   ELEVR   1.0")
        with pytest.raises(ModelError, match="chained links are not supported"):
            build_case(read_bdf(chained), 1)
