"""Section loads (cutting forces) against hand integrals of known load distributions."""

import numpy as np
import pytest

from trimopt.aero.geometry import LiftingSurface, Reference, Section
from trimopt.aero.lattice import build_lattice
from trimopt.aero.section_loads import KINK_ANGLE, section_loads
from trimopt.aero.vlm import solve_vlm
from trimopt.errors import ModelError

SEMI_SPAN, CHORD, W = 10.0, 2.0, 1500.0  # m, m, N/m


def straight_wing(n_span=17, n_chord=5, spacing="cosine"):
    wing = LiftingSurface("wing", [Section([0, 0, 0], CHORD), Section([0, SEMI_SPAN, 0], CHORD)],
                          n_chord=n_chord, n_span=n_span, span_spacing=spacing, chord_spacing="cosine")
    fin = LiftingSurface("fin", [Section([6, 0, 0.5], 1.5), Section([6.5, 0, 3.5], 1.0)], mirror=False,
                         n_chord=3, n_span=6)
    return build_lattice([wing, fin])


def uniform_load(lat, w=W):
    """Normal load ``w`` [N/m] on the wing, spread over a strip's panels by area (fin unloaded)."""
    F = np.zeros((lat.n_panels, 3))
    wing = lat.surface_index == 0
    s = lat.strip_index
    F[wing, 2] = w * lat.strip_width[s[wing]] * lat.area[wing] / lat.strip_area[s[wing]]
    return F


@pytest.mark.parametrize("spacing", ["cosine", "uniform"])
def test_uniform_load_gives_the_hand_integrals(spacing):
    """V = w (s − y), M = w (s − y)² / 2 at every cut, both halves; torsion about an axis at x_a:
    T = −w (s − y) (x_load − x_a). Exact (the lumped load is a midpoint rule of linear integrands)."""
    lat = straight_wing(spacing=spacing)
    x_a = 0.4 * CHORD
    axis = {"wing": np.array([[x_a, 0.0, 0.0], [x_a, SEMI_SPAN, 0.0]])}
    loads = section_loads(lat, uniform_load(lat), axis_g=axis, surfaces=["wing"])
    assert [(s.surface, s.side) for s in loads] == [("wing", 1), ("wing", -1)]
    x_load = lat.strip_center_g[lat.strip_surface == 0, 0][0]  # area-weighted quarter-chord line
    for sec in loads:
        y = sec.station
        assert y[0] == pytest.approx(0.0, abs=1e-12) and sec.eta[0] == pytest.approx(0.0, abs=1e-12)
        assert np.all(np.diff(y) > 0) and y.size == 18 and y[-1] == pytest.approx(SEMI_SPAN)
        np.testing.assert_allclose(sec.shear, W * (SEMI_SPAN - y), rtol=0, atol=1e-10 * W * SEMI_SPAN)
        np.testing.assert_allclose(sec.bending, 0.5 * W * (SEMI_SPAN - y) ** 2, rtol=0,
                                   atol=1e-10 * W * SEMI_SPAN**2)
        np.testing.assert_allclose(sec.torsion, -W * (SEMI_SPAN - y) * (x_load - x_a), rtol=0,
                                   atol=1e-10 * W * SEMI_SPAN * CHORD)
        np.testing.assert_allclose(sec.shear_chordwise, 0.0, atol=1e-12)
        np.testing.assert_allclose(sec.point_g[:, 0], x_a, atol=1e-12)
    # the root shear is the half-wing load, the root bending moment its first moment: w s, w s² / 2
    assert loads[0].shear[0] == pytest.approx(W * SEMI_SPAN, rel=1e-12)
    assert loads[0].bending[0] == pytest.approx(0.5 * W * SEMI_SPAN**2, rel=1e-12)


def test_vectorised_cut_equals_a_direct_sum_for_random_forces():
    """Every component against the brute-force definition Σ_{s_i > s} (r_i − r_c) × F_i."""
    lat = straight_wing(n_span=7, n_chord=3)
    rng = np.random.default_rng(3)
    F = rng.normal(size=(lat.n_panels, 3)) * 100.0
    for sec in section_loads(lat, F):
        k = lat.surface_names.index(sec.surface)
        sel = np.flatnonzero((lat.surface_index == k) & (lat.side == sec.side))
        for j, s in enumerate(sec.station):
            out = sel[lat.mid_g[sel] @ sec.e_s > s]
            f = F[out].sum(axis=0)
            m = np.cross(lat.mid_g[out] - sec.point_g[j], F[out]).sum(axis=0)
            np.testing.assert_allclose(sec.force_g[j], f, atol=1e-9)
            np.testing.assert_allclose(sec.moment_g[j], m, atol=1e-9)
            assert sec.shear[j] == pytest.approx(f @ sec.e_n, abs=1e-9)
            if sec.surface != "wing":
                continue  # the fin is swept: its local axis is not the span direction
            # the straight wing: the local axis is the span direction
            assert sec.torsion[j] == pytest.approx(m @ np.cross(sec.e_n, [1.0, 0, 0]), abs=1e-9)
            assert sec.bending[j] == pytest.approx(m @ np.cross(sec.e_s, sec.e_n), abs=1e-9)
        np.testing.assert_allclose(sec.force_g[-1], 0.0, atol=0)  # the tip carries nothing


def test_swept_wing_is_cut_about_its_swept_axis():
    """Uniform load w per unit y on the quarter-chord line of a 30°-swept wing, axis = that line: the
    torsion about the swept axis vanishes and the bending is w (s − y)² / (2 cos Λ) (arm along the axis)."""
    sweep = np.radians(30.0)
    wing = LiftingSurface("wing", [Section([0, 0, 0], CHORD), Section([SEMI_SPAN * np.tan(sweep), SEMI_SPAN, 0],
                                                                        CHORD)], n_chord=4, n_span=12)
    lat = build_lattice([wing])
    star, port = section_loads(lat, uniform_load(lat))
    y = star.station
    for sec in (star, port):
        np.testing.assert_allclose(sec.shear, W * (SEMI_SPAN - y), atol=1e-9 * W * SEMI_SPAN)
        np.testing.assert_allclose(sec.bending, 0.5 * W * (SEMI_SPAN - y) ** 2 / np.cos(sweep),
                                   atol=1e-9 * W * SEMI_SPAN**2)
        np.testing.assert_allclose(sec.torsion, 0.0, atol=1e-9 * W * SEMI_SPAN**2)


def test_fin_is_cut_along_z_and_mirror_halves_agree_for_a_symmetric_vlm_load():
    lat = straight_wing(n_span=12, n_chord=4)
    ref = Reference(S=2 * SEMI_SPAN * CHORD, cbar=CHORD, b=2 * SEMI_SPAN, point_g=(0.5, 0, 0))
    res = solve_vlm(lat, ref, 60.0, np.radians(4.0), rho=1.0)
    star, port, fin = section_loads(lat, res.panel_force_g, res.force_points_g)
    assert fin.surface == "fin" and np.allclose(fin.e_s, [0, 0, 1]) and fin.station[0] == pytest.approx(0.5)
    np.testing.assert_allclose(port.shear, star.shear, rtol=1e-9)
    np.testing.assert_allclose(port.bending, star.bending, rtol=1e-9)
    np.testing.assert_allclose(port.torsion, star.torsion, rtol=1e-9, atol=1e-9 * abs(star.torsion).max())
    # the root shear of both halves is the wing's vertical force; lift bends the wing up
    wing = lat.surface_index == 0
    assert star.shear[0] + port.shear[0] == pytest.approx(res.panel_force_g[wing, 2].sum(), rel=1e-12)
    assert np.all(star.bending[:-1] > 0) and np.all(np.diff(star.bending) < 0)
    # strip loads integrate to the same shear: V(y_c) = Σ_{strips outboard} f_z w
    strips = res.strip("wing")
    outboard = (strips.y[None, :] > star.station[:, None]) & (strips.side[None, :] == 1)
    np.testing.assert_allclose(star.shear, (outboard * (strips.force_vertical * strips.width)).sum(axis=1),
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fin.shear, 0.0, atol=1e-6 * star.shear[0])  # no sideslip: no fin load


def test_bad_input_is_refused():
    lat = straight_wing(n_span=4, n_chord=2)
    with pytest.raises(ModelError, match="panel forces"):
        section_loads(lat, np.zeros((3, 3)))
    with pytest.raises(ModelError, match="unknown surface"):
        section_loads(lat, np.zeros((lat.n_panels, 3)), surfaces=["tail"])


def test_rectangular_wing_centre_of_pressure_between_elliptic_and_schrenk():
    """A = 10 rectangular wing, VLM at α = 4°: the half-wing's spanwise centre of pressure M_root / V_root
    lies between the elliptic load's 4 s / (3 π) = 0.4244 s and Schrenk's approximation (mean of the
    elliptic and the rectangular planform load: (0.4244 + 0.5) / 2 = 0.4622 s), which overstates the tip
    load of a rectangular wing. Regression value 0.45315 s (2e-4)."""
    wing = LiftingSurface("wing", [Section([0, 0, 0], CHORD), Section([0, SEMI_SPAN, 0], CHORD)], n_chord=6,
                          n_span=24, span_spacing="cosine")
    lat = build_lattice([wing])
    ref = Reference(S=2 * SEMI_SPAN * CHORD, cbar=CHORD, b=2 * SEMI_SPAN, point_g=(0.5, 0, 0))
    res = solve_vlm(lat, ref, 60.0, np.radians(4.0), rho=1.0)
    star = section_loads(lat, res.panel_force_g, res.force_points_g)[0]
    y_cp = star.bending[0] / star.shear[0] / SEMI_SPAN
    elliptic = 4 / (3 * np.pi)
    assert elliptic < y_cp < 0.5 * (elliptic + 0.5)
    assert y_cp == pytest.approx(0.45315, rel=2e-4)
    # the chordwise load peaks at the leading edge: centre of pressure ahead of the strips' quarter-chord
    # centres, so the root torsion about them is nose-up
    assert star.torsion[0] > 0


def test_point_loads_join_the_cuts_and_mirror():
    """Point loads (a beam's inertia) against the direct sum: a load at s_p counts at every cut inboard of it
    and at a cut through it (a root node's own load is in the root loads); given for the defined half they are
    mirrored (forces in y, moments as axial vectors); a per-side dict is taken as given."""
    lat = straight_wing(n_span=7, n_chord=3)
    rng = np.random.default_rng(5)
    F = rng.normal(size=(lat.n_panels, 3)) * 100.0
    p = np.array([[0.8, 0.0, 0.1], [0.7, 3.0, 0.1], [0.6, 7.5, 0.2]])  # the first on the root cut
    f = np.array([[0.0, 0.0, -50.0], [3.0, 1.0, -40.0], [0.0, 2.0, -30.0]])
    m = np.array([[1.0, 2.0, 3.0], [0.0, -5.0, 0.0], [4.0, 0.0, 1.0]])
    base = {s.side: s for s in section_loads(lat, F, surfaces=["wing"])}
    for given in ((p, f, m), {1: (p, f, m), -1: (p * [1, -1, 1], f * [1, -1, 1], m * [-1, 1, -1])}):
        for sec in section_loads(lat, F, surfaces=["wing"], point_loads={"wing": given}):
            mir = np.array([1.0, -1.0, 1.0]) if sec.side == -1 else np.ones(3)
            ax = np.array([-1.0, 1.0, -1.0]) if sec.side == -1 else np.ones(3)
            pp, ff, mm = p * mir, f * mir, m * ax
            for j, s in enumerate(sec.station):
                out = pp @ sec.e_s >= s - 1e-12
                df = ff[out].sum(axis=0)
                dm = (np.cross(pp[out] - sec.point_g[j], ff[out]) + mm[out]).sum(axis=0)
                np.testing.assert_allclose(sec.force_g[j] - base[sec.side].force_g[j], df, atol=1e-9)
                np.testing.assert_allclose(sec.moment_g[j] - base[sec.side].moment_g[j], dm, atol=1e-9)
            assert sec.force_g[0, 2] - base[sec.side].force_g[0, 2] == pytest.approx(-120.0, abs=1e-9)
    with pytest.raises(ModelError, match="unknown surface"):
        section_loads(lat, F, point_loads={"canard": (p, f, m)})
    with pytest.raises(ModelError, match="finite"):
        section_loads(lat, F, point_loads={"wing": (p, f[:2], m)})


def test_per_side_axis_is_taken_as_given():
    """An axis per half in actual coordinates (a deformed wing in asymmetric flight): each half about its own."""
    lat = straight_wing(n_span=7, n_chord=3)
    F = uniform_load(lat)
    up = np.array([[0.8, 0.0, 0.0], [0.8, SEMI_SPAN, 2.0]])
    loads = {s.side: s for s in section_loads(lat, F, surfaces=["wing"],
                                              axis_g={"wing": {1: up, -1: up * [1, -1, 1] * [1, 1, 0]}})}
    assert loads[1].point_g[-1, 2] == pytest.approx(2.0) and loads[-1].point_g[-1, 2] == pytest.approx(0.0)


def _swept_tapered_wing_and_fin():
    sweep = np.radians(25.0)
    wing = LiftingSurface("wing", [Section([0, 0, 0], 3.0), Section([SEMI_SPAN * np.tan(sweep), SEMI_SPAN, 0.0], 1.2)],
                          n_chord=4, n_span=11, span_spacing="cosine")
    fin = LiftingSurface("fin", [Section([6, 0, 0.5], 1.5), Section([6.5, 0, 3.5], 1.0)], mirror=False,
                         n_chord=3, n_span=6)
    return build_lattice([wing, fin]), sweep


def test_station_cuts_equal_a_direct_sum_of_the_loads_outboard():
    """Monitor stations anywhere along the span (inside strips too) against the brute-force definition: the
    panel forces whose points lie outboard of the plane s = s_root + eta (s_tip − s_root), plus the point loads
    at or outboard of it, reduced to the point of the load axis on that plane; bending and torsion about the
    axis (a straight swept line given here, so its direction is known: t), bending about t × e_n, torsion about
    ±t, positive nose-up (towards +y on both halves). A loop over the panels, to 1e-9."""
    lat, _ = _swept_tapered_wing_and_fin()
    rng = np.random.default_rng(11)
    F = rng.normal(size=(lat.n_panels, 3)) * 250.0
    a0, a1 = np.array([0.9, 0.0, 0.05]), np.array([0.9 + 4.3, SEMI_SPAN, 0.05])  # a swept elastic axis
    p = np.array([[1.0, 0.0, 0.0], [2.2, 3.1, 0.0], [3.9, 7.7, 0.1]])  # beam nodes: one on the root cut
    f = np.array([[0.0, 0.0, -80.0], [5.0, 1.0, -60.0], [0.0, -2.0, -35.0]])
    m = np.array([[10.0, 0.0, 3.0], [0.0, -25.0, 1.0], [4.0, 2.0, 0.0]])
    eta = np.array([0.0, 0.13, 0.35, 0.5, 0.7, 0.999])
    cuts = section_loads(lat, F, axis_g={"wing": np.array([a0, a1])}, point_loads={"wing": (p, f, m)}, eta=eta)
    assert [(c.surface, c.side) for c in cuts] == [("wing", 1), ("wing", -1), ("fin", 1)]
    for sec in cuts:
        k = lat.surface_names.index(sec.surface)
        root, tip = (0.0, SEMI_SPAN) if sec.surface == "wing" else (0.5, 3.5)
        np.testing.assert_allclose(sec.station, root + eta * (tip - root), atol=1e-12)
        np.testing.assert_allclose(sec.eta, eta, atol=1e-12)
        mirror = np.array([1.0, float(sec.side), 1.0])
        for j, s in enumerate(sec.station):
            force, moment = np.zeros(3), np.zeros(3)
            if sec.surface == "wing":
                r_c = (a0 + (a1 - a0) * s / SEMI_SPAN) * mirror
                np.testing.assert_allclose(sec.point_g[j], r_c, atol=1e-12)
            else:
                r_c = sec.point_g[j]
                assert r_c[2] == pytest.approx(s, abs=1e-12)
            for i in range(lat.n_panels):  # brute force: every panel of the half, one at a time
                if lat.surface_index[i] == k and lat.side[i] == sec.side and lat.mid_g[i] @ sec.e_s > s:
                    force += F[i]
                    moment += np.cross(lat.mid_g[i] - r_c, F[i])
            if sec.surface == "wing":
                for pk, fk, mk in zip(p * mirror, f * mirror, m * np.array([-1.0, 1.0, -1.0]) ** (sec.side == -1)):
                    if abs(pk[1]) >= s or (j == 0 and abs(pk[1]) <= s):
                        force += fk
                        moment += np.cross(pk - r_c, fk) + mk
            np.testing.assert_allclose(sec.force_g[j], force, rtol=0, atol=1e-9 * 250.0 * lat.n_panels)
            np.testing.assert_allclose(sec.moment_g[j], moment, rtol=0, atol=1e-9 * 250.0 * lat.n_panels * SEMI_SPAN)
            assert sec.shear[j] == pytest.approx(force @ sec.e_n, abs=1e-9 * 250.0 * lat.n_panels)
            scale = 1e-9 * 250.0 * lat.n_panels * SEMI_SPAN
            if sec.surface == "wing":
                t = (a1 - a0) * mirror / np.linalg.norm(a1 - a0)
                assert sec.bending[j] == pytest.approx(moment @ np.cross(t, [0.0, 0.0, 1.0]), abs=scale)
                assert sec.torsion[j] == pytest.approx(moment @ (t * np.sign(t[1])), abs=scale)
            # bending, torsion and in-plane bending are the moment's components on three orthonormal axes
            assert sec.bending[j] ** 2 + sec.torsion[j] ** 2 + sec.bending_inplane[j] ** 2 == pytest.approx(
                moment @ moment, rel=1e-9, abs=scale**2)


def test_a_station_at_the_root_or_on_a_strip_edge_is_that_cut_bit_for_bit():
    """eta = 0 is the default root cut, a station on a strip edge the default cut there, exactly (the same
    sums, point and axis direction); the tip (eta = 1) carries nothing."""
    lat, _ = _swept_tapered_wing_and_fin()
    F = np.random.default_rng(2).normal(size=(lat.n_panels, 3)) * 100.0
    full = section_loads(lat, F)
    edges = [0.0, float(full[0].eta[4]), float(full[0].eta[7]), 1.0]
    at = section_loads(lat, F, surfaces=["wing"], eta=edges)
    for sec, ref in zip(at, full[:2]):
        for j, i in enumerate((0, 4, 7, ref.eta.size - 1)):
            for q in ("shear", "shear_chordwise", "bending", "bending_inplane", "torsion"):
                assert getattr(sec, q)[j] == getattr(ref, q)[i], (sec.side, j, q)
            assert np.array_equal(sec.point_g[j], ref.point_g[i])
        np.testing.assert_array_equal(sec.force_g[-1], 0.0)


@pytest.mark.parametrize("eta", [[1.2], [-0.1], [0.2, np.nan]])
def test_stations_outside_the_span_are_refused(eta):
    lat, _ = _swept_tapered_wing_and_fin()
    with pytest.raises(ModelError, match="monitor stations") as info:
        section_loads(lat, np.zeros((lat.n_panels, 3)), eta=eta)
    assert info.value.key == "eta"


# --------------------------------------------------------------------------- a cranked wing: the axis kinks
Y_KINK, SWEEP_IN, SWEEP_OUT = 4.0, np.radians(10.0), np.radians(35.0)  # m, rad, rad (leading edges)
KINK_SECTIONS = ((0.0, 0.0, 3.0), (Y_KINK * np.tan(SWEEP_IN), Y_KINK, 2.0),
                 (Y_KINK * np.tan(SWEEP_IN) + (SEMI_SPAN - Y_KINK) * np.tan(SWEEP_OUT), SEMI_SPAN, 0.8))  # x_le, y, c
X_AXIS = 0.4  # the load reference axis at 40 % chord of the defining sections


def cranked_wing(spacing="uniform", n_span=10):
    """A flat, untwisted wing with a crank at y = 4 m (leading-edge sweep 10° inboard, 35° outboard), its load
    reference axis the polyline through the sections' 40 % chord points (kinked at the crank)."""
    wing = LiftingSurface("wing", [Section([x, y, 0.0], c) for x, y, c in KINK_SECTIONS], n_chord=4, n_span=n_span,
                          span_spacing=spacing, chord_spacing="cosine")
    axis = np.array([[x + X_AXIS * c, y, 0.0] for x, y, c in KINK_SECTIONS])
    return build_lattice([wing]), {"wing": axis}


def _planform_outboard(y_c):
    """Area A [m²] and first moments ∫∫ x dA, ∫∫ y dA [m³] of the cranked planform outboard of y = y_c (each
    segment a trapezoid: x_le and c linear in y, so the integrands c, c (x_le + c/2), y c are at most quadratic
    in y and two-point Gauss–Legendre is exact)."""
    A = Sx = Sy = 0.0
    g, w = np.polynomial.legendre.leggauss(2)
    for (x0, y0, c0), (x1, y1, c1) in zip(KINK_SECTIONS[:-1], KINK_SECTIONS[1:]):
        a, b = max(y0, y_c), y1
        if b <= a:
            continue
        y = 0.5 * (a + b) + 0.5 * (b - a) * g
        f = (y - y0) / (y1 - y0)
        x_le, c = x0 + f * (x1 - x0), c0 + f * (c1 - c0)
        A += 0.5 * (b - a) * np.sum(w * c)
        Sx += 0.5 * (b - a) * np.sum(w * c * (x_le + 0.5 * c))
        Sy += 0.5 * (b - a) * np.sum(w * c * y)
    return A, Sx, Sy


def _axis_direction(y):
    """Unit direction (3,) of the starboard axis segment at span station y (the outboard one at the crank)."""
    axis = np.array([[x + X_AXIS * c, yy, 0.0] for x, yy, c in KINK_SECTIONS])
    i = 0 if y < Y_KINK else 1
    d = axis[i + 1] - axis[i]
    return d / np.linalg.norm(d)


def _panel_pressure(lat, p):
    """Forces p A_i z_g at the panel centroids (a uniform pressure p [Pa] on the flat planform, exactly)."""
    c = lat.corners_g
    t1, t2 = (c[:, 0], c[:, 1], c[:, 2]), (c[:, 0], c[:, 2], c[:, 3])
    area = [0.5 * np.linalg.norm(np.cross(b - a, d - a), axis=1) for a, b, d in (t1, t2)]
    centroid = sum(ar[:, None] * (a + b + d) / 3.0 for ar, (a, b, d) in zip(area, (t1, t2))) / (area[0] + area[1])[:, None]
    F = np.zeros((lat.n_panels, 3))
    F[:, 2] = p * (area[0] + area[1])
    return F, centroid


def test_cranked_wing_under_uniform_pressure_gives_the_planform_integrals_about_each_segment():
    """Uniform pressure p on a flat cranked wing (forces p A_i at the panel centroids: the panels tile the
    planform, whose strip edges include the crank): at every cut y_c the shear p A_out, and about the axis point
    r_c = (x_a(y_c), y_c, 0) the moment M = p (S_y − y_c A, −(S_x − x_a A), 0) of the planform outboard of the cut;
    bending M · (t × z) and torsion M · t about the direction t of the axis segment the cut lies in (no blending
    across the crank). At the crank the table holds the cut twice, about the inboard then the outboard segment:
    the same moment, turned by the kink angle Δ = Λ_out − Λ_in of the axis, T_out = T_in cos Δ + B_in sin Δ,
    B_out = B_in cos Δ − T_in sin Δ. Both halves (mirror images). Exact to round-off: 1e-12 of p A s."""
    p = 2500.0  # Pa
    lat, axis = cranked_wing()
    F, points = _panel_pressure(lat, p)
    A_half = _planform_outboard(0.0)[0]
    scale = p * A_half * SEMI_SPAN
    x_axis = axis["wing"][:, 0]
    sweep = np.arctan2(np.diff(x_axis), np.diff(axis["wing"][:, 1]))  # of the axis segments
    kink = sweep[1] - sweep[0]
    for sec in section_loads(lat, F, points, axis_g=axis):
        y = sec.station
        assert y.size == 10 + 1 + 1  # strip edges, the tip, and the crank's second row
        (j_in, j_out), = [np.flatnonzero(np.abs(y - Y_KINK) < 1e-9)]
        assert j_out == j_in + 1 and sec.eta[j_in] == sec.eta[j_out] == pytest.approx(0.4, abs=1e-12)
        for j, y_c in enumerate(y):
            A, Sx, Sy = _planform_outboard(y_c)
            x_a = np.interp(y_c, axis["wing"][:, 1], x_axis)
            M = p * np.array([Sy - y_c * A, -(Sx - x_a * A), 0.0])
            t = _axis_direction(y_c - (1e-6 if j == j_in else 0.0))
            np.testing.assert_allclose(sec.direction_g[j], t * [1.0, sec.side, 1.0], atol=1e-14)
            assert sec.shear[j] == pytest.approx(p * A, abs=1e-12 * p * A_half)
            assert sec.bending[j] == pytest.approx(M @ np.cross(t, [0.0, 0.0, 1.0]), abs=1e-12 * scale)
            assert sec.torsion[j] == pytest.approx(M @ t, abs=1e-12 * scale)
            assert sec.bending_inplane[j] == pytest.approx(0.0, abs=1e-12 * scale)
        T_in, B_in, T_out, B_out = sec.torsion[j_in], sec.bending[j_in], sec.torsion[j_out], sec.bending[j_out]
        assert T_out == pytest.approx(T_in * np.cos(kink) + B_in * np.sin(kink), abs=1e-12 * scale)
        assert B_out == pytest.approx(B_in * np.cos(kink) - T_in * np.sin(kink), abs=1e-12 * scale)
        # the jump is the bending turned into torsion: large against the torsion either side (25° of kink)
        assert T_out - T_in > 0.3 * B_in and np.array_equal(sec.point_g[j_in], sec.point_g[j_out])


def test_loads_on_the_outboard_axis_are_bending_outboard_and_turned_torsion_inboard():
    """Point loads f_k on the outboard axis segment at distances l_k along it from the crank (no panel forces):
    at the crank's outboard row torsion 0 and bending Σ f_k l_k; its inboard row the same moment about the inboard
    axis, torsion −Σ f_k l_k sin Δ and bending Σ f_k l_k cos Δ (Δ the kink angle). A cut inside the outboard
    segment: torsion 0, bending Σ_{outboard} f_k (l_k − l_c). To 1e-12."""
    lat, axis = cranked_wing()
    a = axis["wing"]
    t_out = (a[2] - a[1]) / np.linalg.norm(a[2] - a[1])
    l = np.array([1.0, 2.5, 4.0, 6.0])  # m along the outboard axis from the crank
    f = np.array([-300.0, 800.0, 500.0, 200.0])  # N, up
    pts = a[1] + l[:, None] * t_out
    loads = (pts, np.outer(f, [0.0, 0.0, 1.0]), np.zeros((4, 3)))
    kink = np.arccos(np.dot(a[1] - a[0], a[2] - a[1]) / np.linalg.norm(a[1] - a[0]) / np.linalg.norm(a[2] - a[1]))
    B = float(f @ l)
    for sec in section_loads(lat, np.zeros((lat.n_panels, 3)), axis_g=axis, point_loads={"wing": loads}):
        j_in, j_out = np.flatnonzero(np.abs(sec.station - Y_KINK) < 1e-9)
        assert sec.torsion[j_out] == pytest.approx(0.0, abs=1e-12 * B)
        assert sec.bending[j_out] == pytest.approx(B, rel=1e-12)
        assert sec.torsion[j_in] == pytest.approx(-B * np.sin(kink), rel=1e-12)
        assert sec.bending[j_in] == pytest.approx(B * np.cos(kink), rel=1e-12)
        for j in np.flatnonzero(sec.station > Y_KINK + 1e-9):
            l_c = (sec.station[j] - Y_KINK) / t_out[1]
            out = l > l_c
            assert sec.torsion[j] == pytest.approx(0.0, abs=1e-12 * B)
            assert sec.bending[j] == pytest.approx(float(f[out] @ (l[out] - l_c)), abs=1e-12 * B)


def test_a_kink_inside_a_strip_gets_its_own_pair_of_cuts_and_stations_take_their_own_segment():
    """Cosine spacing puts no strip edge on the crank: the table gains the pair at the crank's station (inboard,
    outboard axis) between the strip edges; each strip edge keeps its own segment's direction. A monitor station
    on the crank (eta 0.4) is the pair's outboard row bit for bit; one 1e-7 of the span inboard of it the inboard
    row to 1e-6 of the root bending (its reference point 1 µm away). Random panel forces."""
    lat, axis = cranked_wing(spacing="cosine", n_span=9)
    F = np.random.default_rng(7).normal(size=(lat.n_panels, 3)) * 100.0
    star, port = section_loads(lat, F, axis_g=axis)
    for sec in (star, port):
        j_in, j_out = np.flatnonzero(sec.station == Y_KINK)
        assert j_out == j_in + 1 and sec.station.size == 9 + 1 + 2  # strip edges, tip, the crank's pair
        assert np.all(np.diff(sec.station) >= 0.0) and np.count_nonzero(np.diff(sec.station) == 0.0) == 1
        in_seg = sec.station < Y_KINK
        np.testing.assert_allclose(sec.direction_g[in_seg], np.tile(_axis_direction(0.0) * [1, sec.side, 1],
                                                                    (in_seg.sum(), 1)), atol=1e-14)
        np.testing.assert_allclose(sec.direction_g[j_in], _axis_direction(0.0) * [1, sec.side, 1], atol=1e-14)
        np.testing.assert_allclose(sec.direction_g[j_out:], np.tile(_axis_direction(SEMI_SPAN) * [1, sec.side, 1],
                                                                    (sec.station.size - j_out, 1)), atol=1e-14)
    # the default axis, the strip centres, cuts the corner over the strip across the crank: it turns at the centres
    # of that strip and of its neighbours, each a pair of cuts there
    plain = section_loads(lat, F)[0]
    pairs = plain.station[1:][np.diff(plain.station) == 0.0]
    centres = lat.strip_center_g[lat.strip_side == 1, 1]
    assert pairs.size == 3 and np.all(np.isin(pairs, centres)) and pairs[0] < Y_KINK < pairs[-1]
    at = section_loads(lat, F, axis_g=axis, eta=[Y_KINK / SEMI_SPAN, Y_KINK / SEMI_SPAN - 1e-7])
    for cut, sec in zip(at, (star, port)):
        j_in, j_out = np.flatnonzero(sec.station == Y_KINK)
        for q in ("shear", "bending", "torsion", "bending_inplane"):
            assert getattr(cut, q)[0] == getattr(sec, q)[j_out], q
            assert getattr(cut, q)[1] == pytest.approx(getattr(sec, q)[j_in], abs=1e-6 * abs(sec.bending[0])), q


def test_small_turns_take_their_own_segment_without_a_second_row():
    """An axis whose vertices turn by less than KINK_ANGLE (a deformed beam's nodes): no rows are added, and every
    cut is taken about its own segment's direction (against the direct sum of the moment on that direction)."""
    lat = straight_wing(n_span=7, n_chord=3)
    F = uniform_load(lat)
    y = np.linspace(0.0, SEMI_SPAN, 6)
    x = 0.8 + 0.5 * np.radians(0.05) * (y / SEMI_SPAN) ** 2 * SEMI_SPAN  # turns by 0.02° at each vertex
    assert np.degrees(np.abs(np.diff(np.arctan(np.diff(x) / np.diff(y))))).max() < np.degrees(KINK_ANGLE)
    axis = np.stack([x, y, np.zeros_like(y)], axis=1)
    star = section_loads(lat, F, axis_g={"wing": axis}, surfaces=["wing"])[0]
    assert star.station.size == 8
    for j, s in enumerate(star.station):
        i = min(int(np.searchsorted(y, s, side="right")) - 1, 4)
        t = (axis[i + 1] - axis[i]) / np.linalg.norm(axis[i + 1] - axis[i])
        np.testing.assert_allclose(star.direction_g[j], t, atol=1e-14)
        assert star.torsion[j] == pytest.approx(star.moment_g[j] @ t, abs=1e-9 * W * SEMI_SPAN**2)


def test_an_axis_that_does_not_advance_along_the_span_is_refused():
    lat = straight_wing(n_span=4, n_chord=2)
    bad = np.array([[0.8, 0.0, 0.0], [0.8, 5.0, 0.0], [1.2, 5.0, 0.0], [0.8, SEMI_SPAN, 0.0]])
    with pytest.raises(ModelError, match="advance along the span") as info:
        section_loads(lat, uniform_load(lat), axis_g={"wing": bad})
    assert info.value.key == "axis_g"
