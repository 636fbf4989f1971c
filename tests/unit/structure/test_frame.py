"""Frame FE (trimopt.structure.frame) against beam formulas and the HA144A weight generator."""

import dataclasses
import math

import numpy as np
import pytest
from helpers import HA144A_REFERENCE

from trimopt.errors import ModelError
from trimopt.structure.frame import FrameModel, FrameSpec

E, G = 7.0e10, 2.6e10


def _cantilever(n=8, L=3.0, EI1=2.0e6, EI2=5.0e6, GJ=1.0e6, v=(0.0, 0.0, 1.0), tip_mass=0.0, rigid=None,
                extra_nodes=()):
    x = np.zeros((n + 1 + len(extra_nodes), 3))
    x[: n + 1, 1] = np.linspace(0.0, L, n + 1)  # beam along +y
    for k, p in enumerate(extra_nodes):
        x[n + 1 + k] = p
    nn = len(x)
    ne = n
    spec = FrameSpec(
        node_ids=np.arange(1, nn + 1), xyz=x, cd=np.tile(np.eye(3), (nn, 1, 1)),
        elem_ids=np.arange(1, ne + 1), elem_nodes=np.stack([np.arange(n), np.arange(1, n + 1)], 1),
        EA=np.full(ne, 1e9), GJ=np.full(ne, GJ), EI1=np.full(ne, EI1), EI2=np.full(ne, EI2),
        v=np.tile(v, (ne, 1)), offset_a=np.zeros((ne, 3)), offset_b=np.zeros((ne, 3)),
        elem_mass_per_length=np.zeros(ne), mass_nodes=np.array([n] if tip_mass else [], int),
        mass=np.array([tip_mass] if tip_mass else []), mass_offset=np.zeros((1 if tip_mass else 0, 3)),
        mass_inertia=np.zeros((1 if tip_mass else 0, 3, 3)), rigid=tuple(rigid or ()),
        spc_dofs=np.arange(6), suport_dofs=np.zeros(0, int))
    return spec


def test_cantilever_tip_deflection_both_planes():
    """δ = P L³/(3 EI): plane 1 (along the orientation vector v = z) uses EI1, plane 2 EI2; exact for
    cubic Euler–Bernoulli elements (tolerance 1e-9 relative)."""
    spec = _cantilever()
    fm = FrameModel(spec)
    P, L = 1.0e3, 3.0
    n = spec.n_nodes - 1
    for comp, EI in ((2, 2.0e6), (0, 5.0e6)):
        f = np.zeros(fm.n_g)
        f[6 * n + comp] = P
        u = fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))
        assert u[6 * n + comp] == pytest.approx(P * L**3 / (3 * EI), rel=1e-9)
    # torsion: θ = T L / GJ
    f = np.zeros(fm.n_g)
    f[6 * n + 4] = 500.0
    u = fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))
    assert u[6 * n + 4] == pytest.approx(500.0 * L / 1.0e6, rel=1e-9)


def test_orientation_vector_swaps_planes():
    """v along x makes the element y axis horizontal: vertical bending then uses EI2."""
    spec = _cantilever(v=(1.0, 0.0, 0.0))
    fm = FrameModel(spec)
    n = spec.n_nodes - 1
    f = np.zeros(fm.n_g)
    f[6 * n + 2] = 1.0e3
    u = fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))
    assert u[6 * n + 2] == pytest.approx(1.0e3 * 27.0 / (3 * 5.0e6), rel=1e-9)


def test_tip_mass_frequency():
    """Massless cantilever with a tip mass: f = sqrt(3 EI / (m L³)) / 2π (exact; 1e-9 relative)."""
    m = 250.0
    spec = _cantilever(tip_mass=m, EI2=2.0e6, EI1=2.0e6)  # equal planes: double root
    fm = FrameModel(spec)
    f_hz, _ = fm.modes(2, fixed=np.zeros(0, int))
    expected = math.sqrt(3 * 2.0e6 / (m * 27.0)) / (2 * math.pi)
    assert f_hz[0] == pytest.approx(expected, rel=1e-9)
    assert f_hz[1] == pytest.approx(expected, rel=1e-9)


def test_rigid_link_offset_load_twists_the_beam():
    """A vertical force at a point rigidly linked (RBE2/RBAR) 0.5 aft of the tip: twist = P r L / GJ."""
    spec = _cantilever(extra_nodes=[(0.5, 3.0, 0.0)], rigid=[(8, 9, tuple(range(6)), 1)])
    fm = FrameModel(spec)
    f = np.zeros(fm.n_g)
    f[6 * 9 + 2] = 100.0
    u = fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))
    # moment about +y of a +z force at +x offset: (r x F)_y = -x F
    assert u[6 * 8 + 4] == pytest.approx(-0.5 * 100.0 * 3.0 / 1.0e6, rel=1e-9)
    # the dependent point follows rigidly: w_p = w_tip - x θ_y
    assert u[6 * 9 + 2] == pytest.approx(u[6 * 8 + 2] - 0.5 * u[6 * 8 + 4], rel=1e-12)


def test_offset_element_equals_moved_element():
    """An element with end offsets behaves as the element between the offset points tied rigidly."""
    spec = _cantilever(n=1)
    moved = dataclasses.replace(spec, offset_a=np.array([[0.0, 0.0, 0.2]]), offset_b=np.array([[0.0, 0.0, 0.2]]))
    fm = FrameModel(moved)
    f = np.zeros(fm.n_g)
    f[6 + 2] = 1.0e3
    u = fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))
    assert u[6 + 2] == pytest.approx(1.0e3 * 27.0 / (3 * 2.0e6), rel=1e-9)
    f = np.zeros(fm.n_g)
    f[6 + 1] = 1.0e5  # axial force at the grid, 0.2 below the axis: bending moment 0.2 P
    u = fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))
    assert u[6 + 3] == pytest.approx((1.0e5 * 0.2) * 3.0 / 2.0e6, rel=1e-9)


def test_spc_on_dependent_dof_is_an_error():
    spec = _cantilever(extra_nodes=[(0.5, 3.0, 0.0)], rigid=[(8, 9, tuple(range(6)), 7)])
    bad = dataclasses.replace(spec, spc_dofs=np.array(list(range(6)) + [6 * 9 + 2]))
    with pytest.raises(ModelError, match="dependent"):
        FrameModel(bad)


@pytest.fixture(scope="session")
def ha144a(ha144a_model):
    return ha144a_model


def test_ha144a_weight_generator(ha144a):
    """Rigid mass about GRID 90 (CONM2 weights x WTMASS, RBAR dumbbells) vs the published grid point
    weight generator of HA144A (Listing 7-3): printed to 7 digits, tolerance 1e-6 relative."""


    ref = HA144A_REFERENCE
    w = ref["weight_generator"]
    fm = FrameModel(ha144a.frame)
    MO = fm.rigid_mass([15.0, 0.0, 0.0]) / ha144a.frame.wtmass
    assert MO[0, 0] == pytest.approx(w["mass"], rel=1e-12)
    assert MO[2, 3] == pytest.approx(w["MO_z_roll"], rel=1e-9)
    assert MO[2, 4] == pytest.approx(w["MO_z_pitch"], rel=1e-9)
    assert MO[3, 4] == pytest.approx(w["MO_roll_pitch"], rel=1e-9)
    assert MO[4, 4] == pytest.approx(w["MO_pitch_pitch"], rel=1e-6)
    assert -MO[2, 4] / MO[2, 2] == pytest.approx(w["x_cg_from_grid90"], rel=1e-9)


def test_ha144a_support_modes_are_rigid(ha144a):
    """D = -K_ll^-1 K_lr of the SUPORT (GRID 90, T3 and R2) is the geometric heave/pitch (1e-12)."""
    fm = FrameModel(ha144a.frame)
    D = fm.support_modes()
    Dg = fm.geometric_modes([15.0, 0.0, 0.0])[:, [2, 4]]
    assert np.abs(D - Dg).max() < 1e-12


def test_ha144a_wing_beam_tip_deflection(ha144a):
    """The HA144A wing beam (CBAR 110, 120 along the 30° forward-swept elastic axis, PBAR 101) clamped at
    GRID 100, vertical tip force at GRID 120 (y = 15 ft) on the axis: δ = P L³ / (3 E I1), L = 15/cos 30° (1e-9)."""
    spec = ha144a.frame
    i100 = spec.node_index(100)
    fm = FrameModel(dataclasses.replace(spec, spc_dofs=np.concatenate([spec.spc_dofs, 6 * i100 + np.arange(6)]),
                                        suport_dofs=np.zeros(0, int)))
    f = np.zeros(fm.n_g)
    i120 = spec.node_index(120)
    f[6 * i120 + 2] = 1.0e3
    u = fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))
    L = np.linalg.norm(spec.xyz[i120] - spec.xyz[i100])  # 15/cos 30° to the printed digits
    assert L == pytest.approx(15.0 / math.cos(math.radians(30.0)), rel=1e-6)
    assert u[6 * i120 + 2] == pytest.approx(1.0e3 * L**3 / (3 * 1.44e9 * 0.173611), rel=1e-9)


def test_shear_flexible_cantilever_tip_deflection():
    """Timoshenko elements (GAs = K A G per plane): δ = P L³/(3 EI) + P L/(K A G), exact for any number of
    elements (1e-9); plane 1 (along v = z) takes GAs1, plane 2 GAs2; GAs = inf is Euler–Bernoulli."""
    P, L = 1.0e3, 3.0
    GAs1, GAs2 = 4.0e6, 9.0e6
    for n in (1, 8):
        base = _cantilever(n=n)
        spec = dataclasses.replace(base, GAs1=np.full(n, GAs1), GAs2=np.full(n, GAs2))
        fm = FrameModel(spec)
        for comp, EI, GAs in ((2, 2.0e6, GAs1), (0, 5.0e6, GAs2)):
            f = np.zeros(fm.n_g)
            f[6 * n + comp] = P
            u = fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))
            assert u[6 * n + comp] == pytest.approx(P * L**3 / (3 * EI) + P * L / GAs, rel=1e-9)
        # a tip moment bends the same as without shear (pure bending has no shear force): θ = M L / EI
        f = np.zeros(fm.n_g)
        f[6 * n + 3] = 200.0  # about basic x = the element z axis: plane 1 (EI1)
        u = fm.expand(fm.solve_clamped(fm.reduce_loads(f), fixed=np.zeros(0, int)))
        assert u[6 * n + 3] == pytest.approx(200.0 * L / 2.0e6, rel=1e-9)
    rigid = dataclasses.replace(_cantilever(n=4), GAs1=np.full(4, np.inf), GAs2=np.full(4, np.inf))
    fm0, fm1 = FrameModel(_cantilever(n=4)), FrameModel(rigid)
    assert abs(fm1.K_g - fm0.K_g).max() == 0.0


def test_polar_inertia_lumped_about_the_element_axis():
    """``elem_polar_inertia_per_length`` J_p: half of J_p L at each end about the element axis (a CBEAM's
    lumped mass in Nastran), nothing about the other axes, times wtmass; the translations unchanged."""
    n, L, Jp = 4, 3.0, 7.5
    base = dataclasses.replace(_cantilever(n=n), elem_mass_per_length=np.full(n, 2.0), wtmass=0.5)
    spec = dataclasses.replace(base, elem_polar_inertia_per_length=np.full(n, Jp))
    M0, M1 = FrameModel(base).M_g.toarray(), FrameModel(spec).M_g.toarray()
    dM = M1 - M0
    le = L / n
    # the beam runs along basic y: rotary inertia on theta_y only, half an element at the ends, one inside
    for node, share in ((0, 0.5), (1, 1.0), (n, 0.5)):
        blk = dM[6 * node:6 * node + 6, 6 * node:6 * node + 6]
        assert blk[4, 4] == pytest.approx(0.5 * share * Jp * le, rel=1e-12)  # wtmass 0.5
        blk[4, 4] = 0.0
        assert np.abs(blk).max() == 0.0
    assert np.trace(M0[0:3, 0:3]) == pytest.approx(3 * 0.5 * 2.0 * 0.5 * le, rel=1e-12)
