"""Fast paths of the VLM against the stored-field paths they replace: the weighted segment pass
(``horseshoe_field(..., weights=G)``) against ``F @ G``, direct midpoint velocities against the stored
``W_mid_perp``, the one-off ``solve_vlm`` against a solve with a pre-built system, the transposed
half-size LUs against a dense solve, and blocked/threaded evaluation against one block."""

import numpy as np
import pytest
from test_vlm_segments import small_aircraft

from trimopt.aero.geometry import LiftingSurface, Section
from trimopt.aero.lattice import build_lattice
from trimopt.aero.vlm import build_system, horseshoe_field, solve_vlm
from trimopt.aero.vlm import segments as vlm_segments
from trimopt.aero.vlm.system import _perp_basis


def lattices():
    """Plain, deflected (kinked, non-contiguous chains), deformed (no symmetry) small aircraft with a fin."""
    surfaces, ref = small_aircraft()
    lat = build_lattice(surfaces)
    return {
        "plain": (lat, ref),
        "deflected": (build_lattice(surfaces, {"aileron": 0.2, "flap": 0.15, "eta": -0.1, "rudder": 0.1}), ref),
        "deformed": (lat.deformed(1e-3 * np.random.default_rng(3).standard_normal(lat.corners_g.shape)), ref),
    }


CASES = ["plain", "deflected", "deformed"]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("mach", [0.0, 0.6])
def test_weighted_field_equals_field_times_weights(case, mach):
    """Reference: the stored projected field F (n_proj, m, n) times the circulations, for 1-D and 2-D
    weights, at midpoints, control points and random points (1e-12 of the largest entry)."""
    lat, _ = lattices()[case]
    rng = np.random.default_rng(1)
    P = np.concatenate([lat.mid_g, lat.control_g, rng.normal(scale=2.0, size=(40, 3))])
    E = rng.standard_normal((P.shape[0], 2, 3))
    G = rng.standard_normal((lat.n_panels, 3))
    ref = horseshoe_field(P, E, lat, mach) @ G
    got = horseshoe_field(P, E, lat, mach, weights=G)
    assert got.shape == ref.shape
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
    got1 = horseshoe_field(P, E, lat, mach, weights=G[:, 1])
    assert got1.shape == ref.shape[:2]
    assert np.max(np.abs(got1 - ref[..., 1])) <= 1e-12 * np.max(np.abs(ref[..., 1]))


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("symmetry", [True, False])
def test_direct_midpoint_velocity_equals_stored(case, symmetry):
    """Reference: the stored W_mid_perp products (built lazily, timed); direct passes for one and for
    several circulation distributions, and mid_cross_l's default batch route."""
    lat, _ = lattices()[case]
    s = build_system(lat, 0.3, symmetry=symmetry)
    assert "W_mid_perp" not in s._store and "midpoint" not in s.timings  # lazy
    G = np.random.default_rng(2).standard_normal((lat.n_panels, 4))
    d1 = s.mid_velocity_perp(G[:, 0], direct=True)
    dk = s.mid_velocity_perp(G, direct=True)
    c_auto = s.mid_cross_l(G)  # batch, field not built: direct
    assert "W_mid_perp" not in s._store
    ref1 = s.mid_velocity_perp(G[:, 0], direct=False)
    refk = s.mid_velocity_perp(G, direct=False)
    assert s.W_mid_perp.shape == (2, s.rows.size, lat.n_panels) and s.timings["midpoint"] > 0.0
    tol = 1e-12 * np.max(np.abs(refk))
    assert np.max(np.abs(d1 - ref1)) <= tol and np.max(np.abs(dk - refk)) <= tol
    c_ref = s.mid_cross_l(G)  # field built now: stored route
    assert np.max(np.abs(c_auto - c_ref)) <= 1e-12 * np.max(np.abs(c_ref))


def test_direct_midpoint_pass_needs_no_image_weight_for_symmetric_or_antisymmetric_distributions(monkeypatch):
    """With a mirror image, a symmetric or antisymmetric circulation (``P G = ±G`` bit for bit, as solve
    returns them) takes one weight, a mixed one two; the velocities equal the stored field's (1e-12)."""
    lat, _ = lattices()["plain"]
    s = build_system(lat, 0.3)
    assert s.mirror is not None
    n0 = lat.normal_g
    sym = s.solve(-n0 @ np.array([0.99, 0.0, 0.1]))
    anti = s.solve(-n0 @ np.array([0.0, 1.0, 0.0]))
    assert np.array_equal(s.mirror.P(sym), sym) and np.array_equal(s.mirror.P(anti), -anti)
    G = np.column_stack([sym, anti, 0.3 * sym + anti, -2.0 * anti])
    seen = []
    real = type(s)._mid_direct

    def counting(self, Wk, keep=None):
        seen.append(Wk.shape[1])
        return real(self, Wk, keep)

    monkeypatch.setattr(type(s), "_mid_direct", counting)
    direct = s.mid_velocity_perp(G, direct=True)
    stored = s.mid_velocity_perp(G, direct=False)
    assert seen == [5]  # four distributions, one of them mixed
    assert np.max(np.abs(direct - stored)) <= 1e-12 * np.max(np.abs(stored))


@pytest.mark.parametrize("case", CASES)
def test_one_off_solve_equals_solve_with_system(case):
    """Reference: solve_vlm with a pre-built system (stored midpoint field); the one-off solve (direct
    midpoint pass) gives the same circulation, coefficients and panel forces (1e-12), at beta, p, q, r != 0."""
    lat, ref = lattices()[case]
    st = (60.0, 0.06, 0.04, 0.1, 0.05, -0.08)
    L1 = solve_vlm(lat, ref, *st, mach=0.4)
    L0 = solve_vlm(lat, ref, *st, mach=0.4, system=build_system(lat, 0.4))
    assert np.allclose(L1.gamma, L0.gamma, rtol=1e-12, atol=1e-12 * np.abs(L0.gamma).max())
    assert np.allclose(L1.coefficients, L0.coefficients, rtol=1e-12, atol=1e-14)
    assert np.allclose(L1.panel_force_g, L0.panel_force_g, rtol=0, atol=1e-12 * np.abs(L0.panel_force_g).max())


def test_symmetric_transposed_lu_equals_dense_solve():
    """Reference: numpy.linalg.solve with the full influence matrix (several right-hand sides)."""
    surfaces, _ = small_aircraft()
    lat = build_lattice(surfaces, {"flap": 0.1, "eta": 0.05})  # symmetric deflections, kinked chains, fin
    s = build_system(lat, 0.2)
    assert s.mirror is not None
    b = np.random.default_rng(4).standard_normal((lat.n_panels, 3))
    x = s.solve(b)
    ref = np.linalg.solve(s.A, b)
    assert np.allclose(x, ref, rtol=0, atol=1e-11 * np.abs(ref).max())
    assert np.allclose(s.solve(b[:, 0]), ref[:, 0], rtol=0, atol=1e-11 * np.abs(ref).max())


def test_blocks_and_threads_equal_one_block(monkeypatch):
    """Reference: the field and the weighted pass evaluated as one block of points on one thread;
    tiny blocks (many, on the thread pool) must give the same numbers to round-off."""
    w = LiftingSurface("w", [Section([0, 0, 0], 2.0), Section([0.5, 6, 0.3], 1.0)], n_chord=6, n_span=12)
    lat = build_lattice([w])
    P = np.concatenate([lat.mid_g, lat.control_g])
    E = _perp_basis(lat.vortex_b_g - lat.vortex_a_g)
    E = np.concatenate([E, E])
    G = np.random.default_rng(5).standard_normal((lat.n_panels, 2))
    monkeypatch.setattr(vlm_segments, "_BLOCK_ELEMENTS", 10**9)
    monkeypatch.setattr(vlm_segments, "_n_workers", lambda: 1)
    F1, W1 = horseshoe_field(P, E, lat), horseshoe_field(P, E, lat, weights=G)
    monkeypatch.setattr(vlm_segments, "_BLOCK_ELEMENTS", 500)
    monkeypatch.setattr(vlm_segments, "_n_workers", lambda: 3)
    F2, W2 = horseshoe_field(P, E, lat), horseshoe_field(P, E, lat, weights=G)
    assert np.max(np.abs(F2 - F1)) <= 1e-13 * np.max(np.abs(F1))
    assert np.max(np.abs(W2 - W1)) <= 1e-13 * np.max(np.abs(W1))
