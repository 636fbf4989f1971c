"""Unique-segment influence machinery of the VLM: against a direct per-horseshoe Biot–Savart sum,
segment counts, mirror symmetry, Trefftz matrix, memory layout of the symbolic model."""

import dataclasses

import numpy as np
import pytest

from trimopt.aero.geometry import AllMoving, ControlSurface, LiftingSurface, Reference, Section
from trimopt.aero.lattice import build_lattice
from trimopt.aero.vlm import (
    build_system,
    horseshoe_field,
    induced_velocity,
    mirror_map,
    solve_vlm,
    trefftz_matrix,
    wake_topology,
)
from trimopt.aero.vlm_model import SymbolicVLM

d = np.radians


def small_aircraft(controls=True):
    """Swept tapered twisted wing with dihedral and camber (aileron, flap), all-moving tail, fin (rudder)."""
    wing = LiftingSurface("wing", [Section([0, 0, 0], 2.0, d(2), "2412"), Section([1.0, 5, 0.4], 1.0, d(-2), "2412")],
                          n_chord=5, n_span=7, controls=[ControlSurface("aileron", 0.75, 0.6, 1.0, 1.0, -1.0),
                                                         ControlSurface("flap", 0.7, 0.0, 0.5)] if controls else [])
    ht = LiftingSurface("htail", [Section([6, 0, 0.8], 1.0), Section([6.5, 2, 0.8], 0.6)], n_chord=3, n_span=4,
                        all_moving=AllMoving("eta", 6.25))
    fin = LiftingSurface("fin", [Section([6, 0, 0.2], 1.2), Section([6.6, 0, 2.0], 0.7)], mirror=False, n_chord=3,
                         n_span=3, controls=[ControlSurface("rudder", 0.7)] if controls else [])
    return [wing, ht, fin], Reference(S=15.0, cbar=1.5, b=10.0, point_g=(0.8, 0, 0))


def _bs(P, a, b, core=1e-6):
    """Direct Biot–Savart of unit segments a -> b (k, 3) at points P (m, 3): (m, k, 3)."""
    r1 = P[:, None, :] - a[None]
    r2 = P[:, None, :] - b[None]
    c = np.cross(r1, r2)
    c2 = np.sum(c * c, axis=-1)
    n1, n2 = np.linalg.norm(r1, axis=-1), np.linalg.norm(r2, axis=-1)
    l2 = np.sum((b - a) ** 2, axis=-1)[None]
    ok = c2 > (core * l2) ** 2
    dot = np.einsum("jk,ijk->ij", b - a, r1 / np.where(ok, n1, 1)[..., None] - r2 / np.where(ok, n2, 1)[..., None])
    return np.where(ok[..., None], c * (dot / (4 * np.pi * np.where(ok, c2, 1)))[..., None], 0.0)


def _leg(P, a):
    """Semi-infinite unit vortex from a (k, 3) to +infinity along +x at P (m, 3)."""
    r = P[:, None, :] - a[None]
    rho2 = r[..., 1] ** 2 + r[..., 2] ** 2
    nr = np.linalg.norm(r, axis=-1)
    k = (1 + r[..., 0] / nr) / (4 * np.pi * rho2)
    return np.stack([0 * k, -k * r[..., 2], k * r[..., 1]], axis=-1)


def reference_velocity(P, lat, beta=1.0):
    """Per-horseshoe sum over its own path (bound leg, strip edges to the TE, legs): (m, n, 3)."""
    s = np.array([1 / beta, 1, 1])
    P = P * s
    c = lat.corners_g * s
    A, B = lat.vortex_a_g * s, lat.vortex_b_g * s
    out = np.zeros((P.shape[0], lat.n_panels, 3))
    for j in range(lat.n_panels):  # reference: explicit loop over horseshoes
        behind = np.flatnonzero((lat.strip_index == lat.strip_index[j]) & (lat.chord_index > lat.chord_index[j]))
        v = _bs(P, A[j:j + 1], B[j:j + 1])[:, 0]
        for q, le, te, sign in ((B, 1, 2, 1.0), (A, 0, 3, -1.0)):
            v += sign * _bs(P, q[j:j + 1], c[j:j + 1, te])[:, 0]
            if behind.size:
                v += sign * _bs(P, c[behind, le], c[behind, te]).sum(axis=1)
            last = behind[-1] if behind.size else j
            v += sign * _leg(P, c[last:last + 1, te])[:, 0]
        out[:, j] = v
    out[..., 0] /= beta
    return out


@pytest.mark.parametrize("case", ["plain", "deflected", "deformed"])
def test_field_equals_direct_horseshoe_sum(case):
    """Reference: the classical Biot–Savart law summed over each horseshoe's own path (loop over panels),
    at random field points and the control points; also compressible (M = 0.6, Prandtl–Glauert stretch).
    Tolerance 1e-10 of the largest entry (the unique-segment sums differ by round-off only)."""
    surfaces, _ = small_aircraft()
    lat = build_lattice(surfaces)
    if case == "deflected":
        lat = build_lattice(surfaces, {"aileron": 0.2, "flap": 0.15, "eta": -0.1, "rudder": 0.1})
    if case == "deformed":
        lat = lat.deformed(1e-3 * np.random.default_rng(3).standard_normal(lat.corners_g.shape))
    rng = np.random.default_rng(0)
    P = np.concatenate([lat.control_g, lat.control_g[::7] + rng.normal(scale=0.5, size=(lat.n_panels // 7 + 1, 3))])
    for mach in (0.0, 0.6):
        ref = reference_velocity(P, lat, np.sqrt(1 - mach**2))
        V = induced_velocity(P, lat, mach)
        assert np.max(np.abs(V - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_unique_segment_counts():
    """Reference: topology of a connected rectangular wing, n_s strips per side x n_c rows: 2 n_s + 1 strip
    edges (shared, the root shared by both halves), chains of n_c + 1 nodes (quarter-chord points + TE):
    (2 n_s + 1) n_c chordwise + 2 n_s n_c bound segments + 2 n_s + 1 legs = 2 N + n_c + n_strips + 1.
    A deflected flap adds the kink node at the hinge and splits the edges at the flap's span ends."""
    w = LiftingSurface("w", [Section([0, 0, 0], 1.0), Section([0, 4, 0], 1.0)], n_chord=6, n_span=10,
                       controls=[ControlSurface("flap", 0.7, 0.2, 0.6)])
    lat = build_lattice([w])
    (blk,) = wake_topology(lat)
    N, n_strips = lat.n_panels, lat.n_strips
    assert blk.nodes_g.shape == (2 * 10 + 1, 6 + 1, 3) and blk.straight and blk.contiguous
    assert blk.n_segments == 2 * N + 6 + n_strips + 1
    (bd,) = wake_topology(build_lattice([w], {"flap": 0.2}))
    assert bd.nodes_g.shape[1] == 6 + 2  # the hinge node (trailing edge of the row ahead of it)
    assert bd.nodes_g.shape[0] == 2 * 10 + 1 + 4  # flap span ends: 2 per side get their own edge
    assert not bd.contiguous


def test_mirror_symmetric_system_equals_full():
    """Reference: the full system (one LU of all rows); the symmetric/antisymmetric split must give the same
    A, circulation and loads (1e-12 relative), also at beta, p, r != 0 (antisymmetric part), with the fin;
    asymmetric controls switch the split off."""
    surfaces, ref = small_aircraft()
    lat = build_lattice(surfaces, {"flap": 0.1, "eta": 0.05})
    assert mirror_map(lat) is not None
    s1, s0 = build_system(lat, 0.4), build_system(lat, 0.4, symmetry=False)
    assert s1.mirror is not None and s1.A_rows.shape[0] < lat.n_panels and s0.mirror is None
    assert np.allclose(s1.A, s0.A, rtol=0, atol=1e-12 * np.abs(s0.A).max())
    st = (60.0, 0.06, 0.04, 0.1, 0.05, -0.08)
    L1 = solve_vlm(lat, ref, *st, mach=0.4, system=s1)
    L0 = solve_vlm(lat, ref, *st, mach=0.4, system=s0)
    assert np.allclose(L1.gamma, L0.gamma, rtol=1e-12, atol=1e-12 * np.abs(L0.gamma).max())
    assert np.allclose(L1.coefficients, L0.coefficients, rtol=1e-12, atol=1e-14)
    assert np.allclose(L1.panel_force_g, L0.panel_force_g, rtol=0, atol=1e-12 * np.abs(L0.panel_force_g).max())
    assert mirror_map(build_lattice(surfaces, {"aileron": 0.1})) is None
    assert mirror_map(build_lattice(surfaces, {"rudder": 0.1})) is None


def test_fin_rows_wait_for_the_antisymmetric_system():
    """With a fin in the plane of symmetry, symmetric flight evaluates only the rows of the defined halves
    against the mirrored surfaces: the fin carries no circulation (exactly 0), its rows and columns are not
    evaluated, and the loads equal those of the full system (1e-12). The first sideslip case then completes
    the rows, which are those of an evaluation of all rows at once, bit for bit; its loads again equal the
    full system's. The direct midpoint pass leaves out the fin's zero-circulation midpoints only on request
    (the other midpoints' velocities to round-off: fewer points per block)."""
    from trimopt.aero.vlm.system import _normalwash_rows

    surfaces, ref = small_aircraft(controls=False)
    lat = build_lattice(surfaces)
    full = build_system(lat, 0.4, symmetry=False)
    s = build_system(lat, 0.4)
    fin = s.mirror.self_
    assert fin.size and s.deferred_pending and s.lu[1].solver is None
    sym = solve_vlm(lat, ref, 60.0, 0.06, mach=0.4, system=s)
    ref_sym = solve_vlm(lat, ref, 60.0, 0.06, mach=0.4, system=full)
    assert s.deferred_pending and s.lu[1].solver is None and not np.any(sym.gamma[fin])
    assert np.allclose(sym.gamma, ref_sym.gamma, rtol=0, atol=1e-12 * np.abs(ref_sym.gamma).max())
    assert np.allclose(sym.panel_force_g, ref_sym.panel_force_g, rtol=0,
                       atol=1e-12 * np.abs(ref_sym.panel_force_g).max())
    assert np.allclose(sym.coefficients, ref_sym.coefficients, rtol=1e-12, atol=1e-14)
    w_all = s.mid_velocity_perp(sym.gamma, direct=True)
    w_loaded = s.mid_velocity_perp(sym.gamma, direct=True, loaded_only=True)
    assert np.any(w_all[:, fin]) and not np.any(w_loaded[:, fin])
    others = np.setdiff1d(np.arange(lat.n_panels), fin)
    assert np.allclose(w_loaded[:, others], w_all[:, others], rtol=0, atol=1e-14 * np.abs(w_all).max())
    side = solve_vlm(lat, ref, 60.0, 0.06, 0.05, 0.1, 0.0, -0.08, mach=0.4, system=s)
    ref_side = solve_vlm(lat, ref, 60.0, 0.06, 0.05, 0.1, 0.0, -0.08, mach=0.4, system=full)
    assert not s.deferred_pending and np.any(side.gamma[fin])
    assert np.array_equal(s.rows_A, _normalwash_rows(lat, s.rows, 0.4))
    assert np.allclose(side.gamma, ref_side.gamma, rtol=0, atol=1e-12 * np.abs(ref_side.gamma).max())
    assert np.allclose(side.coefficients, ref_side.coefficients, rtol=1e-12, atol=1e-14)
    # reading the rows completes them too, and a wing alone defers nothing
    assert np.array_equal(build_system(lat, 0.4).A_rows, s.rows_A)
    assert not build_system(build_lattice(surfaces[:2]), 0.4).deferred_pending


def _fin_aircraft(order=(0, 1, 2), **fin):
    """small_aircraft without controls, its surfaces in ``order`` (2: the fin), the fin with ``fin`` set."""
    surfaces, ref = small_aircraft(controls=False)
    surfaces[2] = LiftingSurface(**{**surfaces[2].__dict__, **fin})
    return [surfaces[k] for k in order], ref


def test_symmetric_flight_evaluates_no_fin_influence(monkeypatch):
    """What symmetric flight evaluates, counted at the Biot–Savart field: building the system takes the
    defined halves' control points against the mirrored surfaces only, and a symmetric solve_vlm the
    midpoints of those panels only, against the surfaces that carry circulation (the fin's are skipped);
    building a coupling loop's next system from a pending one leaves the pending one pending."""
    from trimopt.aero.vlm import segments
    from trimopt.aero.vlm import system as vlm_system

    surfaces, ref = _fin_aircraft()
    lat = build_lattice(surfaces)
    fin_panels = np.flatnonzero(lat.surface_index == 2)
    pairs = []
    real_field, real_strengths = segments.horseshoe_field, segments._block_strengths

    def field(points_g, *args, **kw):
        pairs.append((len(points_g), kw.get("blocks")))
        return real_field(points_g, *args, **kw)

    strengths_of = []

    def strengths(sb, G):
        strengths_of.append(sb.block.panels)
        return real_strengths(sb, G)

    monkeypatch.setattr(vlm_system, "horseshoe_field", field)
    monkeypatch.setattr(segments, "_block_strengths", strengths)
    s = build_system(lat, 0.4)
    n_p = s.mirror.pair.size
    assert pairs == [(n_p, [0, 1])]  # the pair rows, once, against the wing and the tail
    assert s.deferred_pending
    pairs.clear()
    loads = solve_vlm(lat, ref, 60.0, 0.06, mach=0.4, system=s)
    assert pairs == [(n_p, None)] and s.deferred_pending  # the loaded midpoints: no fin row
    assert slice(fin_panels[0], fin_panels[-1] + 1) not in strengths_of and not np.any(loads.gamma[fin_panels])
    dx = np.zeros_like(lat.corners_g)
    dx[lat.surface_index == 0, :, 2] = 0.01 * lat.corners_g[lat.surface_index == 0, :, 1] ** 2
    s1 = build_system(lat.deformed(dx), 0.4, previous=s)
    assert s.deferred_pending and s1.deferred_pending and s1.kept_fraction > 0.0


@pytest.mark.parametrize("order", [(2, 0, 1), (0, 2, 1)])
def test_a_fin_before_the_mirrored_surfaces_defers_and_keeps_alike(order):
    """The fin first or between the mirrored surfaces: the same loads as the full system (1e-12) in symmetric
    and in sideslip flight, also for a coupling loop's next system built from a pending one."""
    surfaces, ref = _fin_aircraft(order)
    lat = build_lattice(surfaces)
    wing = lat.surface_index == order.index(0)
    dx = np.zeros_like(lat.corners_g)
    dx[wing, :, 2] = 0.01 * lat.corners_g[wing, :, 1] ** 2
    s0 = build_system(lat, 0.4)
    assert s0.deferred_pending
    s1 = build_system(lat.deformed(dx), 0.4, previous=s0)
    full = build_system(lat.deformed(dx), 0.4, symmetry=False)
    for state in ((0.06, 0.0, 0.0, 0.0, 0.0), (0.06, 0.05, 0.1, 0.0, -0.08)):
        a = solve_vlm(s1.lattice, ref, 60.0, *state, mach=0.4, system=s1)
        b = solve_vlm(full.lattice, ref, 60.0, *state, mach=0.4, system=full)
        assert np.allclose(a.gamma, b.gamma, rtol=0, atol=1e-12 * np.abs(b.gamma).max())
        assert np.allclose(a.coefficients, b.coefficients, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("fin", [{"wake": False}, {"component": 1}])
def test_no_wake_and_vortex_cores_take_the_whole_rows(fin):
    """AVL's NOWAKE strips (a strip-sum row instead of flow tangency) and vortex cores between COMPONENTs
    (a correction of every row) are not deferred: the sideslip loads equal the full system's (1e-12)."""
    surfaces, ref = _fin_aircraft()
    if "component" in fin:
        surfaces = [LiftingSurface(**{**sf.__dict__, "component": 2}) for sf in surfaces[:2]] + surfaces[2:]
    surfaces[2] = LiftingSurface(**{**surfaces[2].__dict__, **fin})
    lat = build_lattice(surfaces)
    s, full = build_system(lat, 0.4), build_system(lat, 0.4, symmetry=False)
    assert s.mirror is not None and not s.deferred_pending
    a = solve_vlm(lat, ref, 60.0, 0.06, 0.05, 0.1, 0.0, -0.08, mach=0.4, system=s)
    b = solve_vlm(lat, ref, 60.0, 0.06, 0.05, 0.1, 0.0, -0.08, mach=0.4, system=full)
    assert np.allclose(a.gamma, b.gamma, rtol=0, atol=1e-12 * np.abs(b.gamma).max())


def test_loaded_midpoints_and_zero_weight_surfaces():
    """loaded_only keeps a fin midpoint where any distribution loads the fin; a surface block is skipped
    only when all of its weights are zero (one non-zero weight on an inner fin panel counts)."""
    surfaces, ref = _fin_aircraft()
    lat = build_lattice(surfaces)
    s = build_system(lat, 0.4)
    fin = s.mirror.self_
    sym = solve_vlm(lat, ref, 60.0, 0.06, mach=0.4, system=s).gamma
    anti = solve_vlm(lat, ref, 60.0, 0.0, 0.05, mach=0.4, system=s).gamma
    G = np.column_stack([sym, anti])
    both = s.mid_velocity_perp(G, direct=True, loaded_only=True)
    assert np.allclose(both, s.mid_velocity_perp(G, direct=True), rtol=0, atol=1e-14 * np.abs(both).max())
    assert np.all(np.any(both[:, fin, 1] != 0.0, axis=0))
    one = np.zeros(lat.n_panels)
    one[fin[len(fin) // 2]] = 1.0
    w = horseshoe_field(lat.mid_g[:20], s.mid_basis_g[:20], lat, 0.4, weights=one)
    ref_w = horseshoe_field(lat.mid_g[:20], s.mid_basis_g[:20], lat, 0.4)[..., fin[len(fin) // 2]]
    assert np.any(w) and np.allclose(w, ref_w, rtol=0, atol=1e-14 * np.abs(ref_w).max())


def test_a_system_pickles():
    """A system with its antisymmetric part still waiting pickles, and solves alike after the round trip."""
    import pickle

    surfaces, ref = _fin_aircraft()
    lat = build_lattice(surfaces)
    s = build_system(lat, 0.4)
    t = pickle.loads(pickle.dumps(s))
    assert t.deferred_pending
    a = solve_vlm(lat, ref, 60.0, 0.06, 0.05, mach=0.4, system=s)
    b = solve_vlm(t.lattice, ref, 60.0, 0.06, 0.05, mach=0.4, system=t)
    assert np.array_equal(a.gamma, b.gamma)


@pytest.mark.parametrize("project_first", [False, True])
def test_both_orders_of_the_weighted_field(monkeypatch, project_first):
    """Reference: definitions — horseshoe_field(weights=G) equals F @ G (1e-13 of the largest) in either order
    of the weighted pass (segment moments weighted first, or segments projected first), for one to three
    projections and one to 20 distributions, in several blocks of points; the choice by cost picks the
    projections first for many distributions only."""
    from trimopt.aero.vlm import segments

    assert not segments._projects_first(2, 12) and segments._projects_first(2, 13)
    assert segments._projects_first(1, 4) and not segments._projects_first(3, 48)
    monkeypatch.setattr(segments, "_projects_first", lambda n_proj, k: project_first)
    monkeypatch.setattr(segments, "_BLOCK_ELEMENTS", 4000)  # blocks of points that do not divide them
    surfaces, _ = small_aircraft()
    lat = build_lattice(surfaces)
    G = np.random.default_rng(2).standard_normal((lat.n_panels, 20))
    rng = np.random.default_rng(3)
    for E in (lat.normal_g[:, None, :], rng.standard_normal((lat.n_panels, 2, 3)), np.eye(3)):
        F = horseshoe_field(lat.mid_g, E, lat, 0.3)
        for k in (1, 5, 20):
            FW = horseshoe_field(lat.mid_g, E, lat, 0.3, weights=G[:, :k])
            assert np.allclose(FW, F @ G[:, :k], rtol=0, atol=1e-13 * np.abs(F @ G[:, :k]).max())


@pytest.mark.parametrize("block_elements", [1, 700, 10**9])
def test_blocks_of_points_leave_the_field_as_it_is(monkeypatch, block_elements):
    """Reference: the field in one block of points per surface (10^9 kernels a block) and the direct
    horseshoe sum. On a bent lattice (kinked strip edges: the bound kernels at the quarter-chord nodes only)
    and a deflected one (kinks at some rows only), every surface cut into its own blocks of points (one point,
    a few, all): the field to 1e-13 of its largest entry, the weighted pass to 1e-13 of the largest ``F G``; rows known
    for a surface are left as they are, the others filled."""
    from trimopt.aero.vlm import segments

    surfaces, _ = small_aircraft()
    bent = build_lattice(surfaces)
    y = bent.corners_g[..., 1]
    dx = np.zeros_like(bent.corners_g)
    dx[..., 2] = 0.02 * y**2 + 1e-3 * bent.corners_g[..., 0] ** 2 * y  # bending, chord curving: a kink at every row edge
    lattices = [bent.deformed(dx), build_lattice(surfaces, {"aileron": 0.2, "flap": 0.15, "eta": -0.1})]
    assert not wake_topology(lattices[0])[0].straight and not wake_topology(lattices[1])[0].straight
    G = np.random.default_rng(5).standard_normal((bent.n_panels, 3))
    for lat in lattices:
        P = np.concatenate([lat.control_g, lat.mid_g[::5]])
        E = np.random.default_rng(6).standard_normal((P.shape[0], 2, 3))
        monkeypatch.setattr(segments, "_BLOCK_ELEMENTS", 10**9)
        F_one = horseshoe_field(P, E, lat, 0.6)
        ref = np.einsum("inc,ipc->pin", reference_velocity(P, lat, 0.8), E)
        assert np.max(np.abs(F_one - ref)) <= 1e-10 * np.max(np.abs(ref))
        monkeypatch.setattr(segments, "_BLOCK_ELEMENTS", block_elements)
        monkeypatch.setattr(segments, "_BLOCK_POINTS_MIN", 1)  # blocks of one point too (a large surface's floor)
        F = horseshoe_field(P, E, lat, 0.6)
        assert np.max(np.abs(F - F_one)) <= 1e-13 * np.max(np.abs(F_one))
        FW = horseshoe_field(P, E, lat, 0.6, weights=G)
        assert np.max(np.abs(FW - F_one @ G)) <= 1e-13 * np.max(np.abs(F_one @ G))
        known_rows = np.zeros(P.shape[0], dtype=bool)
        known_rows[3:40] = known_rows[60:] = True
        tail = np.zeros(lat.n_panels, dtype=bool)
        tail[wake_topology(lat)[1].panels] = True
        keep = known_rows[:, None] & tail[None, :]
        out = np.full(F.shape, np.nan)
        out[:, keep] = -7.0
        horseshoe_field(P, E, lat, 0.6, known=(out, known_rows, [1]))
        assert np.all(out[:, keep] == -7.0)
        assert np.max(np.abs(out[:, ~keep] - F_one[:, ~keep])) <= 1e-13 * np.max(np.abs(F_one))
        monkeypatch.undo()


def test_weights_and_trefftz():
    """Reference: definitions — horseshoe_field(weights=G) equals F @ G (1e-13); the Trefftz matrix equals the
    per-strip trailing-pair formula (2-D point vortices at both trailing-edge ends of each strip, 1e-13)."""
    surfaces, _ = small_aircraft()
    lat = build_lattice(surfaces)
    G = np.random.default_rng(1).standard_normal((lat.n_panels, 4))
    E = lat.normal_g[:, None, :]
    F = horseshoe_field(lat.control_g, E, lat, 0.3)
    FW = horseshoe_field(lat.control_g, E, lat, 0.3, weights=G)
    assert np.allclose(FW, F @ G, rtol=0, atol=1e-13 * np.abs(F @ G).max())
    ta, tb = lat.strip_te_a_g, lat.strip_te_b_g
    f = lat.strip_cp_fraction[:, None]
    mid = ((1 - f) * ta + f * tb)[:, 1:]
    l_yz = (tb - ta)[:, 1:]

    def v(ends):
        dd = mid[:, None, :] - ends[None, :, 1:]
        k = 1 / (2 * np.pi * np.sum(dd * dd, axis=-1))
        return np.stack([-k * dd[..., 1], k * dd[..., 0]], axis=-1)

    vT = v(tb) - v(ta)
    M = vT[..., 0] * l_yz[:, None, 1] - vT[..., 1] * l_yz[:, None, 0]
    assert np.allclose(trefftz_matrix(lat), 0.5 * (M + M.T), rtol=0, atol=1e-13 * np.abs(M).max())


def test_symbolic_model_keeps_no_n_by_n_by_3_arrays():
    """Reference: memory contract — SymbolicVLM keeps only the projected midpoint velocities (2 x rows x n) and
    no (n, n, 3) velocity field, in the system's fields or its lazily built store."""
    surfaces, ref = small_aircraft()
    lat = build_lattice(surfaces)
    sym = SymbolicVLM(lat, ref, mach=0.3)
    n = lat.n_panels
    assert sym.system.W_mid_perp.shape == (2, sym.system.rows.size, n)
    held = [getattr(sym.system, f.name) for f in dataclasses.fields(sym.system)] + list(sym.system._store.values())
    arrays = [a for a in held if isinstance(a, np.ndarray)]
    assert arrays  # the check looks at something
    assert not [a.shape for a in arrays if a.ndim == 3 and a.shape[-1] == 3 and a.size >= n * n * 3]


def test_surfaces_that_did_not_move_keep_their_blocks():
    """A lattice deformed on the wing only shares the tail's and fin's segment blocks (and their scaled
    forms) with the undeformed one, builds the wing's anew, and gives the same influence rows as a build
    without any kept block (bit for bit: the same arithmetic)."""
    from trimopt.aero.vlm import segments

    surfaces, _ = small_aircraft(controls=False)
    lat = build_lattice(surfaces)
    rng = np.random.default_rng(3)
    dx = np.zeros_like(lat.corners_g)
    wing = lat.surface_index == 0
    dx[wing] = 0.05 * rng.normal(size=dx[wing].shape)
    moved = lat.deformed(dx)
    b0, b1 = wake_topology(lat), wake_topology(moved)
    assert b1[0] is not b0[0] and b1[1] is b0[1] and b1[2] is b0[2]
    A_kept = build_system(moved, mach=0.5).A
    assert segments._build_scaled_blocks(moved, np.array([1 / np.sqrt(0.75), 1, 1]))[1] is \
        segments._build_scaled_blocks(lat, np.array([1 / np.sqrt(0.75), 1, 1]))[1]
    segments._SURFACE_BLOCKS.clear()
    fresh = lat.deformed(dx)  # a new lattice object: nothing kept
    assert wake_topology(fresh)[1] is not b0[1]
    assert np.array_equal(build_system(fresh, mach=0.5).A, A_kept)


def test_a_system_keeps_the_influence_of_what_did_not_move():
    """build_system(..., previous=...) on a wing deformed symmetrically (a coupling loop's next lattice)
    copies the tail part of the influence rows (on this aircraft 5 %: those rows times those columns; the
    fin's rows and columns wait for the antisymmetric system), and gives the rows of a build from scratch
    bit for bit; the midpoint velocities of a
    circulation, with the unmoved part through its small stored field, agree to 1e-12 (summation order),
    also one lattice further on (the stored part carried along). When then only the tail rotates, the wing
    and the fin are kept instead; at another Mach number nothing."""
    surfaces, _ = small_aircraft(controls=False)
    lat = build_lattice(surfaces)
    wing = lat.surface_index == 0
    dx = np.zeros_like(lat.corners_g)
    dx[wing, :, 2] = 0.01 * lat.corners_g[wing, :, 1] ** 2  # bending, mirror-symmetric
    s0 = build_system(lat, mach=0.5)
    s1 = build_system(lat.deformed(dx), mach=0.5, previous=s0)
    fresh = build_system(lat.deformed(dx), mach=0.5)
    assert s1.kept_fraction > 0.04 and fresh.kept_fraction == 0.0
    assert np.array_equal(s1.A_rows, fresh.A_rows)
    G = np.random.default_rng(2).normal(size=lat.n_panels)
    ref = fresh.mid_velocity_perp(G, direct=True)
    assert np.allclose(s1.mid_velocity_perp(G, direct=True), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    s2 = build_system(lat.deformed(2 * dx), mach=0.5, previous=s1)
    ref2 = build_system(lat.deformed(2 * dx), mach=0.5).mid_velocity_perp(G, direct=True)
    assert s2._store["kept_mid"]["field"] is s1._store["kept_mid"]["field"]
    assert np.allclose(s2.mid_velocity_perp(G, direct=True), ref2, rtol=0, atol=1e-12 * np.abs(ref2).max())
    tail_too = lat.deformed(dx).deflect({"eta": 0.02})
    s3 = build_system(tail_too, mach=0.5, previous=s1)
    assert np.array_equal(s3.A_rows, build_system(tail_too, mach=0.5).A_rows)
    assert s3.kept_fraction > s1.kept_fraction  # the wing (most of it) did not move this time
    assert build_system(lat.deformed(dx), mach=0.6, previous=s0).kept_fraction == 0.0  # another Mach number


def test_large_mirrored_lattices_fold_their_rows_as_computed(monkeypatch):
    """Above FOLD_DIRECT_ROWS rows (patched down to 10 here) the influence rows are folded into the half
    systems block by block and not kept: the half systems, hence the circulations, are bit for bit those
    of the kept rows, and the full matrix is evaluated again on request (the same to 1e-15)."""
    from trimopt.aero.vlm import system as vlm_system

    surfaces, ref = small_aircraft(controls=False)
    lat = build_lattice(surfaces)
    kept = build_system(lat, mach=0.3)
    monkeypatch.setattr(vlm_system, "FOLD_DIRECT_ROWS", 10)
    monkeypatch.setattr(vlm_system, "FOLD_ROWS", 7)  # blocks that do not divide the rows
    folded = build_system(lat, mach=0.3)
    assert kept.A_rows is not None and folded.A_rows is None
    for state in ((0.07, 0.0, 0.0, 0.0, 0.0), (0.05, 0.08, 0.1, 0.02, -0.05)):
        a = solve_vlm(lat, ref, 50.0, *state, mach=0.3, system=kept)
        b = solve_vlm(lat, ref, 50.0, *state, mach=0.3, system=folded)
        assert np.array_equal(a.gamma, b.gamma)
    assert np.allclose(folded.A, kept.A, rtol=0, atol=1e-15 * np.abs(kept.A).max())
    assert build_system(lat.deformed(np.zeros_like(lat.corners_g)), mach=0.3, previous=folded).kept_fraction == 0.0
