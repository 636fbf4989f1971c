"""AVL's finite vortex core between COMPONENTs (trimopt.aero.vlm.core)."""

import numpy as np

from trimopt.aero.geometry import LiftingSurface, Section
from trimopt.aero.lattice import build_lattice
from trimopt.aero.vlm import build_system, induced_velocity
from trimopt.aero.vlm.core import _horseshoe, core_correction, has_core_pairs


def _lattice(components=(1, 2)):
    wing = LiftingSurface("wing", [Section([0, 0, 0], 1.0), Section([0.2, 4, 0], 0.6)], n_chord=4, n_span=8,
                          chord_spacing=0.0, span_spacing=-2.0, twist="normals", incidence_axis="strip",
                          component=components[0])
    tail = LiftingSurface("tail", [Section([3, 0, 0.1], 0.6), Section([3.1, 1.5, 0.1], 0.4)], n_chord=3,
                          n_span=4, chord_spacing=0.0, span_spacing=-2.0, twist="normals", incidence_axis="strip",
                          component=components[1])
    return build_lattice([wing, tail])


def test_singular_horseshoe_equals_the_lattice_kernel():
    """Without core the AVL horseshoe (bound leg, legs along +x from A and B) is trimopt's horseshoe on a
    flat lattice: the velocities at points off the vortex lines agree to 1e-12 [1/m], at Mach 0 and 0.6."""
    lat = _lattice()
    rng = np.random.default_rng(1)
    P = rng.uniform([-1, -5, 0.3], [5, 5, 1.0], size=(20, 3))
    for mach in (0.0, 0.6):
        beta = np.sqrt(1 - mach**2)
        v = _horseshoe(P, lat.vortex_a_g, lat.vortex_b_g, beta, np.zeros(lat.n_panels))
        assert np.max(np.abs(v - induced_velocity(P, lat, mach))) < 1e-12


def test_core_only_between_components_and_vanishing_far_away():
    """The correction is zero within a component, non-zero between the wing and the tail, decays far
    from the vortices (1e-4 of the near value at 50 spans), and changes the influence matrix only in the
    cross-component blocks; without components (-1) there is no core."""
    lat = _lattice()
    assert has_core_pairs(lat) and not has_core_pairs(_lattice((None, None)))
    wing = lat.surface_index == 0
    d = core_correction(lat.control_g, lat.component, lat)
    assert np.all(d[np.ix_(wing, wing)] == 0.0) and np.all(d[np.ix_(~wing, ~wing)] == 0.0)
    assert np.max(np.abs(d[np.ix_(~wing, wing)])) > 1e-3
    far = core_correction(np.array([[3.0, 0.5, 200.0]]), np.array([2]), lat)
    near = core_correction(np.array([[3.0, 0.5, 0.3]]), np.array([2]), lat)
    assert np.max(np.abs(far)) < 1e-4 * np.max(np.abs(near))
    A1 = build_system(lat, symmetry=False).A_rows
    A0 = build_system(_lattice((None, None)), symmetry=False).A_rows
    same = np.equal.outer(lat.surface_index, lat.surface_index)
    assert np.allclose(A1[same], A0[same], rtol=0, atol=1e-14) and not np.allclose(A1, A0)


def test_symbolic_control_derivatives_with_vortex_cores():
    """Reference: CallbackVLM with exact normal rotation (rotate_geometry=False), the same first order as
    the symbolic model, on AVL models whose tail and fin are components of their own (the deflected panels'
    control points see the other components' horseshoes through their cores): every control derivative
    (central differences, h = 1e-5 rad) to 1e-8 of its largest entry, the rudder of the UAV included (4.6e-3
    off when the control-point field left the cores out), on the mirrored and the full lattice."""
    import warnings

    from helpers import MODELS

    from trimopt.aero.vlm import system as vlm_system
    from trimopt.aero.vlm_model import CallbackVLM, SymbolicVLM
    from trimopt.avl.convert import load_avl

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ac = load_avl(MODELS / "avl" / "uav.avl").aircraft
    lat, names = ac.aero.lattice, ac.aero.control_names
    assert has_core_pairs(lat) and vlm_system.mirror_map(lat) is not None
    sym = SymbolicVLM(lat, ac.reference, mach=0.0, control_names=names).function()
    cb = CallbackVLM(lat, ac.reference, control_names=names, rotate_geometry=False).function()
    state, V, h = np.array([0.08, 0.02, 0.0, 0.0, 0.0]), 20.0, 1e-5
    for k in range(len(names)):
        e = np.zeros(len(names))
        e[k] = h
        slope = [(np.array(f(state, e, V, 0.0)) - np.array(f(state, -e, V, 0.0))).ravel() / (2 * h) for f in (sym, cb)]
        assert np.abs(slope[0] - slope[1]).max() <= 1e-8 * np.abs(slope[1]).max(), names[k]
    system = build_system(lat, 0.0)
    G = np.random.default_rng(4).standard_normal((lat.n_panels, 3))
    rows = np.arange(0, lat.n_panels, 5)
    exact = np.einsum("rjc,jk->rck", induced_velocity(lat.control_g[rows], lat, 0.0)
                      + core_correction(lat.control_g[rows], lat.component[rows], lat, 0.0), G)
    for s in (system, build_system(lat, 0.0, symmetry=False), build_system(lat, 0.0, keep_cp_velocity=True)):
        w = s.control_point_velocity(G, rows)
        assert np.allclose(w, exact, rtol=0, atol=1e-12 * np.abs(exact).max())
