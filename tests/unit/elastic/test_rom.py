"""Reduced-order aeroelastic model on the straight check wing: classical strip-theory closed forms and the
VLM divergence (the transport cases are in tests/integration/test_rom_transport.py)."""

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from helpers import Proxy

from trimopt.case import make_aero_model
from trimopt.elastic.rom import _pair_products, _pair_sums, flexibility_basis, strip_theory_wing
from trimopt.errors import ModelError
from trimopt.io.model_file import load_aircraft
from trimopt.structure.beam import BeamModel, BeamSpec

MODELS = Path(__file__).resolve().parents[3] / "models"


def _straight_wing_with(tmp_path, old: str, new: str):
    """The straight wing (models/straight_wing.toml) with its one line ``old`` replaced by ``new``, loaded."""
    text = (MODELS / "straight_wing.toml").read_text()
    assert text.count(old) == 1
    path = tmp_path / "straight_wing_variant.toml"
    path.write_text(text.replace(old, new))
    return load_aircraft(path)


def test_strip_theory_closed_form():
    """docs/references.md: uniform straight wing, strip theory, bending ignored: q_D = π² GJ / (4 a e c² s²)
    and the elastic/rigid lift ratio at fixed α0 is tan(λs)/(λs), λ² = q a e c²/GJ — both to 1 %."""
    GJ, c, s, a, e = 2.0e6, 2.0, 10.0, 2 * math.pi, 0.15
    n = 81
    nodes = np.column_stack([np.zeros(n), np.linspace(0.0, s, n), np.zeros(n)])
    beam = BeamModel(BeamSpec(nodes_g=nodes, EI_flap=1e8, EI_lag=1e9, GJ=GJ, EA=1e10))
    st = strip_theory_wing(beam, c, a, e)
    q_D = math.pi**2 * GJ / (4 * a * e * c**2 * s**2)
    assert st.divergence_qbar == pytest.approx(q_D, rel=0.01)
    for frac in (0.3, 0.6, 0.9):
        q = frac * q_D
        lam_s = math.sqrt(q * a * e * c**2 / GJ) * s
        assert st.lift_ratio(q) == pytest.approx(math.tan(lam_s) / lam_s, rel=0.01)


def test_flexibility_basis_caps_only_its_default_count():
    """Φ holds the most flexible eigenvectors per side: all of the rank by default, at most ``max_modes`` of
    them when that is given (a Jacobian surrogate), and exactly a given ``n_modes`` whatever the cap; the
    port side's columns are the starboard ones mirrored in y."""
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.normal(size=(9, 9)))
    w = np.array([5.0, 4.0, 3.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0])  # rank 5
    C = (Q * w) @ Q.T
    sides = (1, -1)
    assert flexibility_basis(C, sides).shape == (18, 10)
    assert flexibility_basis(C, sides, max_modes=8).shape == (18, 10)  # the cap above the rank: the rank
    Phi = flexibility_basis(C, sides, max_modes=3)
    assert Phi.shape == (18, 6)
    U = Phi[:9, :3]
    np.testing.assert_allclose(U.T @ U, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.diag(U.T @ C @ U), w[:3], rtol=1e-12)  # the three most flexible
    np.testing.assert_allclose(Phi[9:, 3:], np.tile([1.0, -1.0, 1.0], 3)[:, None] * U, atol=0)
    assert not Phi[:9, 3:].any() and not Phi[9:, :3].any()
    assert flexibility_basis(C, sides, n_modes=7, max_modes=3).shape == (18, 14)  # a given count wins
    with pytest.raises(ModelError) as err:
        flexibility_basis(C, sides, n_modes=10)
    assert err.value.key == "model.n_modes"
    for cap in (0, -3, 2.7):
        with pytest.raises(ValueError, match="max_modes"):
            flexibility_basis(C, sides, max_modes=cap)


def test_pair_forms_equal_the_full_bilinear_forms():
    """The ROM's graph sums its bilinear forms in ``s`` over the 21 pairs ``j <= l``: ``Σ_p ss_p X_p`` equals
    ``Σ_jl s_j s_l X_jl`` to round-off, for the pair sums of any (6, 6, ...) array and for the modal stiffness
    pairs ``K_jl = R_l AB_j`` (one product a pair)."""
    rng = np.random.default_rng(7)
    s = rng.normal(size=6)
    j, k = np.triu_indices(6)
    ss = s[j] * s[k]
    X = rng.normal(size=(6, 6, 4, 3))
    np.testing.assert_allclose(np.tensordot(ss, _pair_sums(X), axes=1), np.einsum("j,l,jlab->ab", s, s, X),
                               rtol=1e-13, atol=1e-13)
    R, AB = rng.normal(size=(6, 5, 8)), rng.normal(size=(6, 8, 5))
    K = np.einsum("lNi,jiM->jlNM", R, AB)
    np.testing.assert_allclose(_pair_products(R, AB), _pair_sums(K), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(_pair_products(R, AB)[0], R[0] @ AB[0], rtol=1e-13)  # pair (0, 0) is K_00


def _dense_R(coupling, C):
    """The dense points <- panel forces map through the flexibility (n_u, 3 n), side by side: ``C T`` with the
    port side mirrored (the definition :func:`~trimopt.elastic.rom.modal_loads` contracts)."""
    from trimopt.fsi.coupling import MIRROR

    m, n = coupling.n_points, coupling.vlm.lattice.n_panels
    R = np.zeros((len(coupling.sides) * 3 * m, 3 * n))
    for i, s in enumerate(coupling.sides):
        T = coupling.force_maps[s].matrix().toarray()
        panels = coupling.panels[s]
        block = C @ T
        if s == -1:
            block = np.tile(MIRROR, m)[:, None] * block * np.tile(MIRROR, panels.size)[None, :]
        R[i * 3 * m:(i + 1) * 3 * m, (3 * panels[:, None] + np.arange(3)).ravel()] = block
    return R


def test_modal_loads_and_normal_modes_per_side_equal_the_dense_products(straight_rom):
    """``modal_loads`` (per side, the force map sparse, each side's own modes) equals ``Φᵀ R`` of the dense map,
    and ``normal_modes`` skips no mode that moves a side, for the per-side basis and for its symmetric /
    antisymmetric combinations (``_mirrored`` equals the product with ``T = [[I, I], [I, -I]] / √2``), to
    round-off."""
    from trimopt.elastic.rom import _mirrored, modal_loads, normal_modes

    def _mirrored_modes(k):  # the definition _mirrored forms without the product
        I = np.eye(k) / np.sqrt(2.0)
        return np.block([[I, I], [I, -I]])

    coupling, D = straight_rom.coupling, straight_rom.linear.D_blocks
    C = coupling.beam.flexibility_matrix_points()
    side_basis = flexibility_basis(C, coupling.sides)
    k = side_basis.shape[1] // 2
    R = _dense_R(coupling, C)
    assert len(coupling.sides) == 2 and np.count_nonzero(side_basis[: side_basis.shape[0] // 2, k:]) == 0
    for Phi in (side_basis, side_basis @ _mirrored_modes(k)):
        scale = np.abs(Phi.T @ R).max()
        np.testing.assert_allclose(modal_loads(coupling, C, Phi), Phi.T @ R, rtol=0, atol=1e-13 * scale)
    dense_normals = normal_modes(coupling, D, side_basis @ _mirrored_modes(k))  # every column on both sides
    np.testing.assert_allclose(_mirrored(normal_modes(coupling, D, side_basis), k, 1), dense_normals, rtol=0,
                               atol=1e-13 * np.abs(dense_normals).max())
    np.testing.assert_allclose(_mirrored(side_basis, k, 1), side_basis @ _mirrored_modes(k), rtol=0, atol=1e-15)
    loads = modal_loads(coupling, C, side_basis)
    np.testing.assert_allclose(_mirrored(loads, k, 0), _mirrored_modes(k) @ loads, rtol=0,
                               atol=1e-13 * np.abs(loads).max())


def test_modal_loads_of_a_one_sided_elastic_wing_equal_the_dense_product(tmp_path):
    """The same on a wing that is not mirrored (one side elastic, no symmetric / antisymmetric basis)."""
    from trimopt.elastic.rom import modal_loads

    rom = make_aero_model(_straight_wing_with(tmp_path, "mirror = true", "mirror = false"), mach=0.0, rho=1.225,
                          route="rom")
    coupling = rom.coupling
    assert tuple(coupling.sides) == (1,) and not rom.parity
    C = coupling.beam.flexibility_matrix_points()
    Phi = flexibility_basis(C, coupling.sides)
    dense = Phi.T @ _dense_R(coupling, C)
    np.testing.assert_allclose(modal_loads(coupling, C, Phi), dense, rtol=0, atol=1e-13 * np.abs(dense).max())


@pytest.fixture(scope="module")
def straight_rom():
    ac = load_aircraft(MODELS / "straight_wing.toml")
    return make_aero_model(ac, mach=0.0, rho=1.225, route="rom")


def test_vlm_divergence_above_strip_theory(straight_rom):
    """docs/references.md: the VLM-based model diverges later than strip theory (3-D relief near the tip):
    q_D,VLM / q_D,strip > 1 for A = 10, and the ratio is the measured one to 0.01."""
    q_strip = math.pi**2 * 2.0e6 / (4 * 2 * math.pi * 0.15 * 4.0 * 100.0)
    ratio = straight_rom.divergence_qbar() / q_strip
    assert ratio > 1.0
    # regression value, measured 2026-12-16: 1.380397 (n_chord 6, n_span 20 cosine, 41 beam nodes)
    assert ratio == pytest.approx(1.3804, abs=0.01)


def test_production_rom_with_strip_theory_aerodynamics_gives_the_closed_forms(tmp_path):
    """The trims' model itself (``ReducedOrderAeroelastic`` over the straight wing's coupling: its force maps,
    splines, beam, flexibility modes and symmetric / antisymmetric stiffness blocks) with strip-theory
    aerodynamics in place of the vortex lattice reproduces the closed forms of docs/references.md to 1 %:
    q_D = π² GJ / (4 a e c² s²) and the elastic/rigid lift ratio tan(λs)/(λs) at 0.3, 0.6, 0.9 q_D.

    Strip theory: one chordwise panel per strip (vortex at c/4, control point at 3c/4), each panel's
    circulation from its own normal wash only, the 2-D lumped vortex ``Γ/V = -π c (rhs)`` (``rhs = -v·n``): the
    influence matrix diagonal, a = 2π. Checked by the rigid lift CL = 2π sin α (to 1e-12). Measured: q_D
    ratio 0.99964, lift ratios / closed form 1.0015, 1.0032, 1.0049. (With the vortex lattice:
    test_vlm_divergence_above_strip_theory.)"""
    from trimopt.elastic.rom import ReducedOrderAeroelastic

    vlm_rom = make_aero_model(_straight_wing_with(tmp_path, "n_chord = 6", "n_chord = 1"), mach=0.0, rho=1.225,
                              route="rom")
    lin = vlm_rom.linear
    chord = lin.lattice.strip_chord[lin.lattice.strip_index]  # (n,): one panel a strip

    def strip_solve(rhs):  # Γ/V per panel of the 2-D lumped vortex, for (n,) or (n, k) right-hand sides
        rhs = np.asarray(rhs, dtype=float)
        return -math.pi * (chord if rhs.ndim == 1 else chord[:, None]) * rhs

    linear = Proxy(lin, system=Proxy(lin.system, solve=strip_solve),
                    G0=strip_solve(-np.einsum("icj,ic->ij", lin.E0, lin.n0)))
    rom = ReducedOrderAeroelastic(linear, vlm_rom.coupling, body_terms=vlm_rom.body_terms)
    assert rom.parity  # the trims' symmetric / antisymmetric path
    GJ, c, s, a, e = 2.0e6, 2.0, 10.0, 2 * math.pi, 0.15  # models/straight_wing.toml
    q_D = math.pi**2 * GJ / (4 * a * e * c**2 * s**2)
    assert rom.divergence_qbar() == pytest.approx(q_D, rel=0.01)
    ela, rig = rom.function(), rom.variant("rigid").function()
    alpha = 0.02

    def CL(fn, V):
        return float(fn([alpha, 0, 0, 0, 0], ca.DM(0, 1), V, 0)[0])

    assert CL(rig, 50.0) == pytest.approx(2 * math.pi * math.sin(alpha), rel=1e-12)
    for frac in (0.3, 0.6, 0.9):
        V = math.sqrt(2 * frac * q_D / 1.225)
        lam_s = math.sqrt(frac * q_D * a * e * c**2 / GJ) * s
        assert CL(ela, V) / CL(rig, V) == pytest.approx(math.tan(lam_s) / lam_s, rel=0.01)


@pytest.mark.slow
def test_lift_ratio_grows_towards_divergence(straight_rom):
    """At fixed α the elastic/rigid lift ratio rises monotonically and blows up near q_D (VLM ROM)."""
    q_D = straight_rom.divergence_qbar()
    rig = straight_rom.variant("rigid").function()
    ela = straight_rom.variant("restrained").function()
    st = [0.02, 0, 0, 0, 0]
    ratios = []
    for frac in (0.1, 0.4, 0.7, 0.95):
        V = math.sqrt(2 * frac * q_D / 1.225)
        ratios.append(float(ela(st, ca.DM(0, 1), V, 0)[0]) / float(rig(st, ca.DM(0, 1), V, 0)[0]))
    assert all(b > a for a, b in zip(ratios, ratios[1:])) and ratios[0] > 1.0 and ratios[-1] > 5.0


def test_rom_without_controls_is_odd_in_alpha_with_an_elastic_lift_ratio(straight_rom):
    """A model without controls (the graph's n_c = 0 branch), at half its divergence pressure: the restrained lift
    is odd in α (to 1e-12 relative), above the rigid one (an unswept wing's bending-torsion washes in), and the
    elastic/rigid ratio is the same at α = 0.01 and 0.02 to 1e-3 (a linear structure; measured 1.2710 and 1.2709,
    apart by 7e-5: the forces are quadratic in the unit free stream)."""
    f, rig = straight_rom.function(), straight_rom.variant("rigid").function()
    V = 0.5 * math.sqrt(2 * straight_rom.divergence_qbar() / 1.225)

    def CL(fn, a):
        return float(fn([a, 0, 0, 0, 0], ca.DM(0, 1), V, 0)[0])

    assert CL(f, -0.02) == pytest.approx(-CL(f, 0.02), rel=1e-12)
    ratios = [CL(f, a) / CL(rig, a) for a in (0.01, 0.02)]
    assert ratios[0] > 1.1 and ratios[1] == pytest.approx(ratios[0], rel=1e-3)
