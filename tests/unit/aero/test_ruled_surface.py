"""Ruled-surface (lofted) interpolation between sections, incidence by normals, the incidence axis per
surface and AVL's spacing functions in the general lattice (used by TOML models and AVL imports)."""

import math

import numpy as np
import pytest

from trimopt.aero.geometry import ControlSurface, LiftingSurface, Section
from trimopt.aero.lattice import build_lattice
from trimopt.aero.spacing import avl_chord_fractions, avl_spacing, blend_weights, snap_to_sections
from trimopt.aero.vlm import solve_vlm
from trimopt.aircraft import Reference
from trimopt.errors import ModelError

ROOT = Section([0.0, 0.0, 0.0], 2.0, math.radians(6.0))
TIP = Section([1.0, 5.0, 1.0], 0.8, math.radians(-3.0))


def _wing(**kw):
    args = dict(name="wing", sections=[ROOT, TIP], n_chord=4, n_span=10, span_spacing="uniform")
    args.update(kw)
    return LiftingSurface(**args)


def _te(sec):
    t = sec.twist
    return sec.le + sec.chord * np.array([math.cos(t), 0.0, -math.sin(t)])


def _distance_to_line(p, a, b):
    d = (b - a) / np.linalg.norm(b - a)
    r = p - a
    return np.linalg.norm(r - np.outer(r @ d, d), axis=1)


def test_lofted_leading_and_trailing_edges_are_straight_lines():
    """Geometric twist: every strip edge's leading and trailing edge points lie on the straight lines
    between the sections' leading and trailing edges (a ruled loft, as CAD/OpenVSP), 1e-12 m; the
    incidence of a station is the angle of the interpolated chord vector, atan2(sum w c sin t, sum w c cos t)
    (AVL's AINC), not the linear interpolation of the angles (which differs by 0.95 deg here)."""
    lat = build_lattice([_wing(mirror=False)])
    c = lat.corners_g
    first = lat.chord_index == 0
    le = np.concatenate([c[first, 0], c[first, 1]])
    last = lat.chord_index == lat.chord_index.max()
    te = np.concatenate([c[last, 3], c[last, 2]])
    assert np.max(_distance_to_line(le, ROOT.le, TIP.le)) < 1e-12
    assert np.max(_distance_to_line(te, _te(ROOT), _te(TIP))) < 1e-12
    # incidence at the half-span station
    w = 0.5
    cs = (1 - w) * ROOT.chord * math.sin(ROOT.twist) + w * TIP.chord * math.sin(TIP.twist)
    cc = (1 - w) * ROOT.chord * math.cos(ROOT.twist) + w * TIP.chord * math.cos(TIP.twist)
    expected = math.atan2(cs, cc)
    strip = 5  # edges a of strip 5 lie at eta = 0.5 (uniform, 10 strips)
    first = np.nonzero((lat.strip_index == strip) & (lat.chord_index == 0))[0][0]
    lastp = np.nonzero((lat.strip_index == strip) & last)[0][0]
    chord = c[lastp, 3] - c[first, 0]
    got = -math.atan2(chord[2], chord[0])
    assert got == pytest.approx(expected, abs=1e-12)
    assert abs(math.degrees(expected - 0.5 * (ROOT.twist + TIP.twist))) > 0.9


def test_normals_twist_keeps_the_untwisted_surface_and_matches_geometric_twist_for_small_angles():
    """twist = "normals": the panels stay on the untwisted loft (trailing edges at the leading-edge z,
    1e-12), and at small incidences (0.5 deg root, -0.5 deg tip) the coefficients equal the geometric
    twist's to 2e-4 of CL (the linearised model); with zero twist the two lattices are identical."""
    small = [Section(ROOT.le, ROOT.chord, math.radians(0.5)), Section(TIP.le, TIP.chord, math.radians(-0.5))]
    ref = Reference(S=7.0, cbar=1.4, b=10.0, point_g=np.zeros(3))
    geo = build_lattice([_wing(sections=small)])
    nrm = build_lattice([_wing(sections=small, twist="normals")])
    c = nrm.corners_g
    le_z = np.abs(c[:, :, 1]) / 5.0  # the leading edge rises 1 m over the 5 m half-span
    assert np.max(np.abs(c[:, :, 2] - le_z)) < 1e-12
    a = solve_vlm(geo, ref, 50.0, math.radians(3.0))
    b = solve_vlm(nrm, ref, 50.0, math.radians(3.0))
    assert b.CL == pytest.approx(a.CL, abs=2e-4 * a.CL)
    flat = [Section(s.le, s.chord) for s in small]
    assert np.array_equal(build_lattice([_wing(sections=flat)]).corners_g,
                          build_lattice([_wing(sections=flat, twist="normals")]).corners_g)


def test_incidence_axis_strip_on_a_dihedral_wing():
    """On a 45-deg dihedral wing, incidence_axis = "strip" turns the chord about the dihedral line: the
    normals-only incidence of 4 deg tilts the normals by 4 deg in the plane of x and the strip normal
    (n . x = sin 4 deg, aft), whereas about y the streamwise tilt is only 4 deg x cos 45 deg."""
    secs = [Section([0.0, 0.0, 0.0], 1.0, math.radians(4.0)), Section([0.0, 3.0, 3.0], 1.0, math.radians(4.0))]
    strip = build_lattice([_wing(sections=secs, twist="normals", incidence_axis="strip")])
    about_y = build_lattice([_wing(sections=secs, twist="normals", incidence_axis="y")])
    assert np.allclose(strip.normal_g[:, 0], math.sin(math.radians(4.0)), atol=1e-12)
    assert np.allclose(about_y.normal_g[:, 0], math.sin(math.radians(4.0)) * math.cos(math.pi / 4), atol=1e-12)


def test_avl_spacing_functions():
    """AVL's SPACER blends: 0 equal, 1 cosine, 2 sine (bunched at 1), -2 -sine (bunched at 0), 1.5 half
    cosine half sine; CSPACER with Cspace 0 is 1/4-3/4 of equal panels and CLAF moves the control point to
    1/4 + CLAF/2; snapping puts strip edges on interior sections (and refuses too few strips)."""
    s = np.linspace(0.0, 1.0, 5)
    assert np.allclose(avl_spacing(5, 0.0), s)
    assert np.allclose(avl_spacing(5, 1.0), 0.5 * (1 - np.cos(np.pi * s)))
    assert np.allclose(avl_spacing(5, 2.0), 1 - np.cos(0.5 * np.pi * s))
    assert np.allclose(avl_spacing(5, -2.0), np.sin(0.5 * np.pi * s))
    assert np.allclose(avl_spacing(5, 1.5), 0.25 * (1 - np.cos(np.pi * s)) + 0.5 * (1 - np.cos(0.5 * np.pi * s)))
    assert blend_weights(-2.5) == (0.5, 0.0, 0.5)
    nodes, xv, xc = avl_chord_fractions(4, 0.0, 1.2)
    assert np.allclose(nodes, np.linspace(0, 1, 5)) and np.allclose(xv, nodes[:-1] + 0.0625)
    assert np.allclose(xc, nodes[:-1] + 0.25 * (0.25 + 0.6))
    y, c = snap_to_sections(np.linspace(0, 1, 6), np.linspace(0.1, 0.9, 5), [0.0, 0.5, 1.0])
    assert 0.5 in y and np.all(np.diff(y) > 0) and np.all((c > y[:-1]) & (c < y[1:]))
    with pytest.raises(ModelError, match="too few spanwise strips"):
        snap_to_sections(np.array([0.0, 1.0]), np.array([0.5]), [0.0, 0.4, 0.6, 1.0])


def test_numeric_spacing_fractional_controls_and_leading_edge_controls():
    """With AVL's numeric Cspace no node is moved onto the hinge: the panel the hinge cuts deflects in
    proportion to its part aft of the hinge (AVL's DCONTROL); a leading-edge control acts ahead of its
    hinge; the two partial coverages of one panel add up to the whole panel; bad hinges name the key."""
    flap = ControlSurface("flap", 0.7)
    slat = ControlSurface("slat", 0.7, leading_edge=True)
    lat = build_lattice([_wing(chord_spacing=0.0, n_chord=4, controls=[flap, slat])])
    cover = np.linalg.norm(lat.input_axis_g, axis=2)  # (2, n)
    by_chord = [cover[:, lat.chord_index == i].max(axis=1) for i in range(4)]
    assert np.allclose(by_chord[2], [0.05 / 0.25, 0.2 / 0.25]) and np.allclose(by_chord[3], [1.0, 0.0])
    assert np.allclose(cover.sum(axis=0), 1.0)
    with pytest.raises(ModelError, match="hinge_xc"):
        ControlSurface("slat", 0.0, leading_edge=True)
    with pytest.raises(ModelError, match="twist"):
        _wing(twist="linear")


def test_closed_ring_surface_is_valid_and_backtracking_is_not():
    """A closed loop of sections (the last repeating the first: a nacelle) is a surface whose spanwise
    coordinate is the arc length around the ring (equal steps on a regular 8-gon, 1e-12); sections that
    turn back without closing the ring are still refused, naming the section."""
    t = np.linspace(0.0, 2 * np.pi, 9)
    secs = [Section([0.0, 2.0 + 0.5 * math.cos(a), 0.5 * math.sin(a)], 1.0) for a in t]
    secs[-1] = Section(secs[0].le, 1.0)
    ring = LiftingSurface("ring", secs, mirror=False, n_chord=2, n_span=16, span_spacing="uniform",
                          incidence_axis="strip")
    assert np.allclose(np.diff(ring.section_eta()), 1.0 / 8, atol=1e-12)
    lat = build_lattice([ring])
    assert lat.n_strips == 16 and np.all(lat.area > 0.0)
    back = [Section([0, 0, 0], 1.0), Section([0, 2, 0], 1.0), Section([0, 1, 0.1], 1.0)]
    with pytest.raises(ModelError, match=r"sections\[2\]"):
        LiftingSurface("w", back)


def test_avl_section_nodes_follow_avl_arithmetic():
    """AVL's edge for a section halfway between two: its own rounding decides (first of equal distances, SPACER's
    pi 3.1415926535, in the arc lengths as written) -- inboard at 2.5 of 6 with 6 equal strips, outboard at 3 of
    6 with 7, outboard at mid-span with 5 cosine strips (measured with AVL, tests/integration); the nearest edge
    in the normalised coordinate took the other one at 2.5 of 6 and on the cosine spacing."""
    from trimopt.aero.spacing import avl_section_nodes, avl_spacer, avl_spacing, nearest_nodes
    assert avl_section_nodes([0.0, 2.5, 6.0], 6, 0.0).tolist() == [0, 2, 6]
    assert avl_section_nodes([0.0, 3.0, 6.0], 7, 0.0).tolist() == [0, 4, 7]
    assert avl_section_nodes([0.0, 0.3, 0.6], 5, 1.0).tolist() == [0, 3, 5]
    assert nearest_nodes(avl_spacing(13, 0.0)[0::2], [0.0, 2.5 / 6.0, 1.0]).tolist() == [0, 3, 6]
    assert nearest_nodes(avl_spacing(11, 1.0)[0::2], [0.0, 0.5, 1.0]).tolist() == [0, 2, 5]
    # AVL's SPACER is the same distribution to 1e-10 (its pi)
    for p in (0.0, 1.0, -1.5, 2.0, 2.5, -3.0):
        assert np.allclose(avl_spacer(17, p), avl_spacing(17, p), atol=1e-10)
