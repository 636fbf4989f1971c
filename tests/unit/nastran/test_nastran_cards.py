"""Structural cards through the reader: CBEAM/PBEAM, CBAR/PBAR, CROD/PROD, CONM2 offset and inertia,
RBE2, a GRID displacement system (CD) and SPC1 — against beam formulas and rigid-body mass."""

import numpy as np
import pytest
from calculix_check import require_module

require_module("pyNastran")

from trimopt.errors import ModelError  # noqa: E402
from trimopt.nastran.read import read_frame  # noqa: E402
from trimopt.structure.frame import FrameModel  # noqa: E402

E, NU = 1.0e7, 0.3
DECK = """SOL 144
CEND
SPC = 1
SUBCASE 1
  TRIM = 1
BEGIN BULK
GRID,1,,0.0,0.0,0.0
GRID,2,,0.0,1.0,0.0
GRID,3,,0.0,2.0,0.0,5
GRID,4,,0.3,2.0,0.0
CORD2R,5,0,0.0,0.0,0.0,0.0,0.0,1.0,
,0.0,1.0,0.0
CBEAM,10,1,1,2,0.0,0.0,1.0
PBEAM,1,1,1.0-2,2.0-5,5.0-5,,1.0-5
CBAR,11,2,2,3,0.0,0.0,1.0
PBAR,2,1,1.0-2,2.0-5,5.0-5,1.0-5
CROD,12,3,1,3
PROD,3,1,1.0-4,0.0
MAT1,1,1.0+7,,0.3
CONM2,20,3,0,10.0,0.5,0.0,0.0,
,0.0,0.0,2.0,0.0,0.0,0.0
RBE2,30,3,123456,4
SPC1,1,123456,1
ENDDATA
"""


@pytest.fixture(scope="module")
def fm(tmp_path_factory):
    p = tmp_path_factory.mktemp("cards") / "cards.bdf"
    p.write_text(DECK)
    return FrameModel(read_frame(p))


def _solve(fm, loads):
    f = np.zeros(fm.n_g)
    for dof, v in loads.items():
        f[dof] = v
    return fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))


def test_vertical_tip_load(fm):
    """CBEAM + CBAR in series (EI1 = E I1, plane 1 vertical by v = z), the CROD adds no bending:
    δ = P L³ / (3 E I1) + P L_beam / (K1 A G), L = 2 (1e-9): the CBEAM (length 1) is shear-flexible with
    the PBEAM's default K1 = 1, the CBAR shear-rigid with the PBAR's blank K1 (Nastran's defaults)."""
    i3 = fm.spec.node_index(3)
    u = _solve(fm, {6 * i3 + 2: 100.0})  # CD 5 z = basic z
    G = E / (2 * (1 + NU))
    assert u[6 * i3 + 2] == pytest.approx(100.0 * 8.0 / (3 * E * 2.0e-5) + 100.0 * 1.0 / (1.0e-2 * G), rel=1e-9)


def test_axial_load_in_the_cd_frame(fm):
    """A force along grid 3's CD x (= basic y): beam path (two elements, EA) parallel to the rod (EA_rod),
    δ = P / (EA/2 + EA_rod/2) along CD x (1e-9)."""
    i3 = fm.spec.node_index(3)
    u = _solve(fm, {6 * i3 + 0: 1.0e3})
    k = E * 1.0e-2 / 2.0 + E * 1.0e-4 / 2.0
    assert u[6 * i3 + 0] == pytest.approx(1.0e3 / k, rel=1e-9)
    assert abs(u[6 * i3 + 1]) < 1e-15  # nothing along CD y = -basic x


def test_conm2_offset_and_inertia(fm):
    """Rigid mass about grid 3 (basic axes): m = 10 at x = 0.5, I22 = 2 → pitch inertia 2 + 10·0.25,
    yaw inertia 10·0.25, coupling of z translation and pitch −m x."""
    MO = fm.rigid_mass(fm.spec.xyz[fm.spec.node_index(3)])
    assert MO[2, 2] == pytest.approx(10.0)
    assert MO[4, 4] == pytest.approx(2.0 + 2.5)
    assert MO[5, 5] == pytest.approx(2.5)
    assert MO[2, 4] == pytest.approx(-10.0 * 0.5)
    assert MO[3, 3] == pytest.approx(0.0, abs=1e-12)


def test_rbe2_follows_rigidly(fm):
    i3, i4 = fm.spec.node_index(3), fm.spec.node_index(4)
    u = _solve(fm, {6 * i3 + 2: 100.0, 6 * i3 + 5: 30.0})
    R3 = fm.spec.cd[i3]
    t3, r3 = R3 @ u[6 * i3:6 * i3 + 3], R3 @ u[6 * i3 + 3:6 * i3 + 6]
    r = fm.spec.xyz[i4] - fm.spec.xyz[i3]
    assert np.allclose(u[6 * i4:6 * i4 + 3], t3 + np.cross(r3, r), rtol=1e-12, atol=1e-15)
    assert np.allclose(u[6 * i4 + 3:6 * i4 + 6], r3, rtol=1e-12, atol=1e-15)


def _cantilever_deck(pbeam: str, rho: float = 0.0) -> str:
    """One CBEAM of length 2 along y, clamped at grid 1, plane 1 vertical (v = z)."""
    return ("SOL 144\nCEND\nSPC = 1\nSUBCASE 1\n  TRIM = 1\nBEGIN BULK\nGRID,1,,0.0,0.0,0.0\nGRID,2,,0.0,2.0,0.0\n"
            f"CBEAM,10,1,1,2,0.0,0.0,1.0\n{pbeam}MAT1,1,1.0+7,,0.3,{rho}\nSPC1,1,123456,1\nENDDATA\n")


def test_pbeam_shear_factors_and_polar_inertia(tmp_path):
    """PBEAM K1 = 0 is shear-rigid in plane 1 (Nastran: 0 means no shear flexibility), K2 = 0.5 gives
    δ = P L³/(3 E I2) + P L/(K2 A G) in plane 2 (1e-9); the lumped polar inertia is (rho (I1 + I2) + NSIA) L/2 at
    each end about the beam axis (1e-12)."""
    # fields as pyNastran writes them: K1, K2 on the second continuation, NSIA in its field 6
    pbeam = ("PBEAM          1       1     .01  .00002  .00005          .00001\n+\n"
             "              0.      .5                      3.\n")
    p = tmp_path / "k.bdf"
    p.write_text(_cantilever_deck(pbeam, rho=2.0))
    fm = FrameModel(read_frame(p))
    u_z = _solve(fm, {6 * 1 + 2: 100.0})[6 * 1 + 2]
    u_x = _solve(fm, {6 * 1 + 0: 100.0})[6 * 1 + 0]
    G = E / (2 * (1 + NU))
    assert u_z == pytest.approx(100.0 * 8.0 / (3 * E * 2.0e-5), rel=1e-9)
    assert u_x == pytest.approx(100.0 * 8.0 / (3 * E * 5.0e-5) + 100.0 * 2.0 / (0.5 * 1.0e-2 * G), rel=1e-9)
    M = fm.M_g.toarray()
    polar = (2.0 * (2.0e-5 + 5.0e-5) + 3.0) * 2.0 / 2
    assert M[6 * 1 + 4, 6 * 1 + 4] == pytest.approx(polar, rel=1e-12)  # about y, the beam axis
    assert M[6 * 1 + 3, 6 * 1 + 3] == 0.0 and M[6 * 1 + 5, 6 * 1 + 5] == 0.0


def test_pbeam_offsets_are_refused(tmp_path):
    """N1A (neutral axis off the shear centre) changes the element: refused, naming the PBEAM and the field."""
    pbeam = ("PBEAM          1       1     .01  .00002  .00005          .00001\n+\n+\n"
             "                                              .1\n")
    p = tmp_path / "n.bdf"
    p.write_text(_cantilever_deck(pbeam))
    with pytest.raises(ModelError, match="N1A") as err:
        read_frame(p)
    assert err.value.key == "PBEAM 1" and "n.bdf" in str(err.value)
