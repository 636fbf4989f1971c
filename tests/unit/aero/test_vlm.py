"""Vortex-lattice validation against the references of docs/references.md ("Vortex lattice")."""

import numpy as np
import pytest
from scipy.integrate import quad

from trimopt.aero.geometry import AllMoving, ControlSurface, LiftingSurface, Reference, Section
from trimopt.aero.lattice import build_lattice, spacing
from trimopt.aero.vlm import build_system, solve_vlm
from trimopt.errors import ModelError

ALPHA = np.radians(2.0)


def rect(A, n_chord=8, n_span=40, c=1.0, **kw):
    """Rectangular flat plate of aspect ratio A (mirrored), reference point at c/4."""
    s = 0.5 * A * c
    w = LiftingSurface("w", [Section([0, 0, 0], c), Section([0, s, 0], c)], n_chord=n_chord, n_span=n_span, **kw)
    return w, Reference(S=A * c * c, cbar=c, b=2 * s, point_g=(0.25 * c, 0, 0))


def tuck(A):
    return 2 * np.pi - (np.pi / A) * (np.log(A) + 2.5620) + (1.404 / A**2) * (np.log(A) + 3.645)


def cl_alpha(surfaces, ref, mach=0.0):
    lat = build_lattice(surfaces)
    return solve_vlm(lat, ref, 50.0, ALPHA, mach=mach).CL / ALPHA


def aircraft(f=1, controls=True):
    """Swept, tapered, twisted wing with dihedral + all-moving tail (+ fin); lattice refined by f."""
    d = np.radians
    wing = LiftingSurface(
        "wing", [Section([0, 0, 0], 3.0, d(2)), Section([4.0, 12, 0.6], 1.2, d(-2))], n_chord=8 * f, n_span=16 * f,
        controls=[ControlSurface("aileron", 0.75, 0.6, 0.95, 1.0, -1.0), ControlSurface("flap", 0.7, 0.1, 0.5)]
        if controls else [],
        cd0=0.008, cd2=0.01,
    )
    ht = LiftingSurface(
        "htail", [Section([14, 0, 1.5], 2.0), Section([15.5, 4, 1.5], 1.0)], n_chord=8 * f, n_span=16 * f,
        all_moving=AllMoving("eta", 15.0), controls=[ControlSurface("elevator", 0.7)] if controls else [], cd0=0.01,
    )
    fin = LiftingSurface(
        "fin", [Section([13.5, 0, 0.3], 2.5), Section([15.5, 0, 4.0], 1.2)], mirror=False, n_chord=6 * f,
        n_span=8 * f, controls=[ControlSurface("rudder", 0.7)] if controls else [], cd0=0.01,
    )
    ref = Reference(S=50.4, cbar=2.2, b=24.0, point_g=(3.0, 0.0, 0.0))
    return [wing, ht, fin], ref


def test_two_dimensional_limit():
    """Reference: 2-D thin-aerofoil CLalpha = 2 pi for AR = 1000 flat plate; tolerance 1% (lattice 8 x 40
    per side, cosine span spacing). Measured about -0.5%."""
    w, ref = rect(1000.0)
    assert cl_alpha([w], ref) == pytest.approx(2 * np.pi, rel=0.01)


@pytest.mark.parametrize("A, expected", [(4, 3.624), (6, 4.216), (8, 4.586)])
def test_tuck_rectangular(A, expected):
    """Reference: Tuck (1993) fit CLa = 2pi - (pi/A)(ln A + 2.5620) + (1.404/A^2)(ln A + 3.645)
    (A=4: 3.624, 6: 4.216, 8: 4.586 per rad); tolerance 1% on an 8 x 40-per-side lattice (converged:
    8 x 80 gives the same to 0.05%)."""
    assert tuck(A) == pytest.approx(expected, abs=6e-4)
    w, ref = rect(A)
    assert cl_alpha([w], ref) == pytest.approx(tuck(A), rel=0.01)


def test_elliptic_span_efficiency():
    """Reference: elliptic planform, flat, untwisted: e = CL^2/(pi A CDi) = 1 (Trefftz-plane CDi);
    tolerance 1% on 4 x 40-per-side (sections at the strip edges, straight quarter-chord line).
    Measured e = 0.9966 (session 14)."""
    A, c0, n = 8.0, 1.0, 40
    b = A * np.pi / 4 * c0
    eta = spacing(n, "cosine", half=True)
    c = c0 * np.sqrt(np.clip(1 - eta**2, 0, None))
    c[-1] = 1e-3 * c0
    w = LiftingSurface("w", [Section([0.25 * (c0 - ci), e * b / 2, 0], ci) for e, ci in zip(eta, c)], n_chord=4, n_span=n)
    ref = Reference(S=np.pi / 4 * b * c0, cbar=c0, b=b, point_g=(0.25, 0, 0))
    L = solve_vlm(build_lattice([w]), ref, 50.0, np.radians(4.0))
    e = L.CL**2 / (np.pi * A * L.CDi)
    assert e == pytest.approx(1.0, abs=0.01)


def test_nearfield_and_trefftz_drag_agree_rectangle():
    """Reference: near-field Kutta–Joukowski induced drag tends to the Trefftz-plane drag for a planar wing
    (momentum theorem); the near-field value converges slowly (-1.7% at 40, -0.9% at 80 strips per side,
    A = 8); tolerance 1.5% on 4 x 80 per side."""
    w, ref = rect(8.0, n_chord=4, n_span=80)
    L = solve_vlm(build_lattice([w]), ref, 50.0, np.radians(4.0))
    assert L.CDi_nearfield == pytest.approx(L.CDi, rel=0.015)
    assert L.CD == pytest.approx(L.CDi)  # no profile drag given


@pytest.mark.parametrize("mach", [0.5, 0.7])
def test_prandtl_glauert_2d(mach):
    """Reference: Prandtl–Glauert, CLa(M) = CLa(0)/sqrt(1 - M^2) in the 2-D limit (AR = 1000);
    tolerance 1%. Measured 0.07% (M=0.5), 0.17% (M=0.7)."""
    w, ref = rect(1000.0)
    ratio = cl_alpha([w], ref, mach) / cl_alpha([w], ref, 0.0)
    assert ratio == pytest.approx(1 / np.sqrt(1 - mach**2), rel=0.01)


def test_gothert_3d_stretched_geometry():
    """Reference: Göthert rule — the compressible solution equals the incompressible one on the geometry
    stretched by 1/beta in x: same circulation (rtol 1e-9), same Trefftz CDi (rtol 1e-9), same CL with the
    same reference area (rtol 2e-3: only the near-field u-perturbation term differs)."""
    mach = 0.6
    beta = np.sqrt(1 - mach**2)

    def wing(k):
        return LiftingSurface("w", [Section([0, 0, 0], 3.0 * k), Section([4.0 * k, 10, 0], 1.2 * k)], n_chord=6, n_span=20)

    ref = Reference(S=42.0, cbar=2.2, b=20.0, point_g=(0, 0, 0))
    Lc = solve_vlm(build_lattice([wing(1.0)]), ref, 100.0, ALPHA, mach=mach)
    Li = solve_vlm(build_lattice([wing(1.0 / beta)]), ref, 100.0, ALPHA, mach=0.0)
    assert np.allclose(Lc.gamma, Li.gamma, rtol=1e-9, atol=1e-12)
    assert Lc.CDi == pytest.approx(Li.CDi, rel=1e-9)
    assert Lc.CL == pytest.approx(Li.CL, rel=2e-3)


def test_mesh_convergence_wing_tail():
    """Reference: docs/references.md mesh convergence — CL and Cm change < 0.5% between the default lattice
    (8 x 16 per side on wing and tail) and the 2x finer one (16 x 32), swept tapered twisted wing with
    dihedral + tail, Cm about the wing root leading edge region. Measured 0.03% (CL), 0.40% (Cm) (session 14)."""
    d = np.radians

    def conf(f):
        wing = LiftingSurface("wing", [Section([0, 0, 0], 3.0, d(2)), Section([4.0, 12, 0.6], 1.2, d(-2))],
                              n_chord=8 * f, n_span=16 * f)
        ht = LiftingSurface("htail", [Section([14, 0, 1.5], 2.0), Section([15.5, 4, 1.5], 1.0)], n_chord=8 * f,
                            n_span=16 * f, all_moving=AllMoving("eta", 15.0))
        return [wing, ht]

    ref = Reference(S=50.4, cbar=2.2, b=24, point_g=(2.0, 0, 0))
    L1 = solve_vlm(build_lattice(conf(1)), ref, 70.0, d(3))
    L2 = solve_vlm(build_lattice(conf(2)), ref, 70.0, d(3))
    assert L2.CL == pytest.approx(L1.CL, rel=0.005)
    assert L2.Cm == pytest.approx(L1.Cm, rel=0.005)


def test_symmetry():
    """Reference: beta = p = r = 0 with symmetric controls (flap, elevator, eta) gives CY = Cl = Cn = 0 to
    round-off (|C| < 1e-12), also with pitch rate and a fin in the plane of symmetry."""
    surfaces, ref = aircraft()
    lat = build_lattice(surfaces, {"flap": 0.1, "elevator": -0.05, "eta": 0.03})
    L = solve_vlm(lat, ref, 70.0, np.radians(4.0), q=0.1)
    assert abs(L.CY) < 1e-12 and abs(L.Cl) < 1e-12 and abs(L.Cn) < 1e-12
    assert L.CL > 0.1


def test_control_and_rate_derivative_signs():
    """Reference: docs/conventions.md sign conventions. Expected signs and why:
    * dCm/deta < 0: eta is tail incidence, leading edge up -> more tail lift behind the CG -> nose down;
    * dCm/delevator < 0: trailing edge down -> more tail lift -> nose down;
    * dCl/daileron < 0: the defined (starboard) aileron goes trailing edge down, the mirrored one up
      (mirror_gain -1) -> starboard wing lifts -> roll to port, Cl < 0 (body x forward);
    * rudder, classical (Etkin/Stevens) convention as in docs/conventions.md and models/linear_demo.toml: positive
      deflection = trailing edge to port (-y) on a fin (unmirrored surface, hinge along z), whichever way its
      sections march -> fin force to starboard: dCY/drudder > 0; aft of the CG -> nose to port:
      dCn/drudder < 0; above the CG -> roll to starboard: dCl/drudder > 0;
    * dCl/dp < 0, dCm/dq < 0: roll and pitch damping. Magnitudes are not tested here."""
    surfaces, ref = aircraft()
    lat = build_lattice(surfaces)
    system = build_system(lat)
    base = solve_vlm(lat, ref, 70.0, np.radians(3.0), system=system)
    h = np.radians(1.0)

    def dC(name):
        L = solve_vlm(build_lattice(surfaces, {name: h}), ref, 70.0, np.radians(3.0))
        return (L.coefficients - base.coefficients) / h

    assert dC("eta")[4] < 0
    assert dC("elevator")[4] < 0
    assert dC("flap")[0] > 0
    assert dC("aileron")[3] < 0
    rud = dC("rudder")
    assert rud[5] < 0 and rud[2] > 0 and rud[3] > 0
    Lp = solve_vlm(lat, ref, 70.0, np.radians(3.0), p=0.1, system=system)
    Lq = solve_vlm(lat, ref, 70.0, np.radians(3.0), q=0.1, system=system)
    assert Lp.Cl < base.Cl and Lq.Cm < base.Cm


def test_camber_zero_lift_angle_naca2412():
    """Reference: thin-aerofoil theory, alpha_L0 = -(1/pi) int_0^pi dz/dx (cos t - 1) dt = -2.077 deg for
    the NACA 2412 mean line, here on an AR = 1000 plate with 16 cosine chordwise panels (3-D effect on a
    ratio of lifts is < 0.5%); tolerance 2%."""
    from trimopt.aero.geometry import naca4_camber_slope

    ref_aL0 = -quad(lambda t: naca4_camber_slope("2412", 0.5 * (1 - np.cos(t))) * (np.cos(t) - 1), 0, np.pi,
                    points=[np.arccos(1 - 2 * 0.4)])[0] / np.pi
    s = 500.0
    w = LiftingSurface("w", [Section([0, 0, 0], 1.0, 0, "2412"), Section([0, s, 0], 1.0, 0, "2412")], n_chord=16,
                       n_span=30, chord_spacing="cosine")
    ref = Reference(S=2 * s, cbar=1.0, b=2 * s, point_g=(0.25, 0, 0))
    lat = build_lattice([w])
    sysm = build_system(lat)
    L0 = solve_vlm(lat, ref, 50.0, 0.0, system=sysm).CL
    L1 = solve_vlm(lat, ref, 50.0, ALPHA, system=sysm).CL
    aL0 = -L0 / ((L1 - L0) / ALPHA)
    assert np.degrees(ref_aL0) == pytest.approx(-2.077, abs=0.01)
    assert aL0 == pytest.approx(ref_aL0, rel=0.02)


def test_profile_drag_and_strip_loads():
    """Reference: definitions — with cd2 = 0, CD0 = cd0 * (panel area)/S exactly (1e-12); the strip loads
    integrate to the total near-field vertical force (1e-9 relative); sum of panel forces = force_g."""
    w, ref = rect(6.0, n_chord=4, n_span=12, cd0=0.01)
    lat = build_lattice([w])
    L = solve_vlm(lat, ref, 50.0, ALPHA, rho=1.1)
    assert L.CD0 == pytest.approx(0.01 * lat.area.sum() / ref.S, rel=1e-12)
    s = L.strip("w")
    fz_kj = np.sum(s.force_vertical * s.width)
    assert np.allclose(L.panel_force_g.sum(0), L.force_g)
    assert fz_kj == pytest.approx(L.force_g[2] - L.CD0 * L.qbar * ref.S * np.sin(ALPHA), rel=1e-9)
    assert np.all(s.cl > 0) and s.cl.shape == (24,)


def test_system_reuse_and_bad_input():
    """Reference: contract — a reused LU factorisation gives identical results (1e-14); wrong system, Mach >= 1,
    non-finite angles raise ModelError."""
    w, ref = rect(6.0, n_chord=4, n_span=10)
    lat = build_lattice([w])
    sysm = build_system(lat, 0.3)
    a = solve_vlm(lat, ref, 50.0, ALPHA, mach=0.3, system=sysm)
    b = solve_vlm(lat, ref, 50.0, ALPHA, mach=0.3)
    assert np.allclose(a.coefficients, b.coefficients, rtol=1e-14, atol=1e-15)
    with pytest.raises(ModelError):
        solve_vlm(lat, ref, 50.0, ALPHA, mach=0.0, system=sysm)
    with pytest.raises(ModelError):
        solve_vlm(lat, ref, 50.0, ALPHA, mach=1.0)
    with pytest.raises(ModelError):
        solve_vlm(lat, ref, 50.0, float("nan"))
