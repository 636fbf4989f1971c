"""Influence-system solvers (trimopt.aero.vlm.solvers): GMRES gives the LU's answers; auto picks by size."""

import numpy as np
import pytest

from trimopt.aero.geometry import LiftingSurface, Reference, Section
from trimopt.aero.lattice import build_lattice
from trimopt.aero.vlm import build_system, solve_vlm
from trimopt.aero.vlm import solvers as vlm_solvers
from trimopt.aero.vlm.solvers import BlockJacobiGMRES, DenseLU, make_solver


def _wing(dihedral=0.0, n_span=24, n_chord=8):
    w = LiftingSurface("wing", [Section([0, 0, 0], 2.0), Section([1.0, 8.0, dihedral], 1.0, twist=-0.04)],
                       n_chord=n_chord, n_span=n_span, span_spacing="cosine", chord_spacing="cosine")
    fin = LiftingSurface("fin", [Section([4, 0, 0], 1.5), Section([5, 0, 3.0], 1.0)], mirror=False, n_chord=4,
                         n_span=6)
    return build_lattice([w, fin]), Reference(S=24.0, cbar=1.6, b=16.0, point_g=(0.8, 0.0, 0.0))


@pytest.mark.parametrize("symmetry", [True, False])
def test_gmres_equals_lu_on_symmetric_and_sideslip_states(symmetry):
    """Reference: the dense LU. GMRES (rtol 1e-12) gives the same circulation to 1e-10 relative and the
    same six coefficients to 1e-10, at sideslip and roll rate too (antisymmetric half system)."""
    lat, ref = _wing(dihedral=1.0)
    lu = build_system(lat, mach=0.5, symmetry=symmetry, solver="lu")
    it = build_system(lat, mach=0.5, symmetry=symmetry, solver="gmres")
    for state in ((0.08, 0.0, 0.0, 0.0, 0.0), (0.05, 0.1, 0.2, 0.05, -0.1)):
        a = solve_vlm(lat, ref, 60.0, *state, mach=0.5, system=lu)
        b = solve_vlm(lat, ref, 60.0, *state, mach=0.5, system=it)
        assert np.allclose(b.gamma, a.gamma, rtol=1e-10, atol=1e-10 * np.abs(a.gamma).max())
        assert np.allclose(b.coefficients, a.coefficients, rtol=1e-10, atol=1e-12)


def test_auto_uses_lu_up_to_the_limit_and_gmres_beyond(monkeypatch):
    """``solver="auto"``: dense LU for systems up to DIRECT_LIMIT unknowns, GMRES above (limit lowered here)."""
    M = np.eye(10) * 4.0 + np.random.default_rng(3).normal(scale=0.1, size=(10, 10))
    assert isinstance(make_solver(M), DenseLU)
    monkeypatch.setattr(vlm_solvers, "DIRECT_LIMIT", 5)
    g = make_solver(M)
    assert isinstance(g, BlockJacobiGMRES)
    b = np.arange(10.0)
    assert np.allclose(g.solve(b), np.linalg.solve(M, b), rtol=1e-11)
    assert np.allclose(g.solve(np.stack([b, 2 * b], 1)), np.linalg.solve(M, np.stack([b, 2 * b], 1)), rtol=1e-11)
    with pytest.raises(ValueError, match="unknown solver"):
        make_solver(M, "cholesky")


def _diagonally_dominant(m, seed=5):
    rng = np.random.default_rng(seed)
    return np.eye(m) * 4.0 + rng.normal(scale=0.5 / np.sqrt(m), size=(m, m))


def test_gmres_factors_once_its_products_would_pay_for_the_lu(monkeypatch):
    """Rent or buy: repeated one-column solves switch to the LU once the products, with those of one more
    solve, reach LU_PRODUCTS_PER_UNKNOWN * n (lowered here so a small system gets there); the answers are
    those of numpy's solve to 1e-11 before and after the switch."""
    monkeypatch.setattr(vlm_solvers, "LU_PRODUCTS_PER_UNKNOWN", 0.2)  # 40 products for 200 unknowns
    M = _diagonally_dominant(200)
    g = BlockJacobiGMRES(M, block=32)
    rng = np.random.default_rng(1)
    solved_by_gmres = []
    for _ in range(12):
        b = rng.normal(size=200)
        solved_by_gmres.append(g._fallback is None)
        assert np.allclose(g.solve(b), np.linalg.solve(M, b), rtol=1e-11, atol=1e-12)
    assert solved_by_gmres[0] and not solved_by_gmres[-1]
    # switched when the products so far and one more solve at the mean rate reach the budget, not before
    assert g.products < 40 <= g.products + max(g.iterations) + 1
    assert g.M is None  # the products' matrix is dropped once factored


def test_many_right_hand_sides_at_once_are_factored_after_the_first_columns(monkeypatch):
    """A block of k columns whose predicted products exceed the LU's cost is factored after the first
    column (whose iterations give the rate); one column alone stays with GMRES."""
    monkeypatch.setattr(vlm_solvers, "LU_PRODUCTS_PER_UNKNOWN", 0.2)
    M = _diagonally_dominant(200)
    B = np.random.default_rng(2).normal(size=(200, 30))
    g = BlockJacobiGMRES(M.copy(), block=32, in_place=True)
    X = g.solve(B)
    assert np.allclose(X, np.linalg.solve(M, B), rtol=1e-11, atol=1e-12)
    assert len(g.iterations) == 1 and g._fallback is not None
    one = BlockJacobiGMRES(M, block=32)
    one.solve(B[:, :1])
    assert one._fallback is None
