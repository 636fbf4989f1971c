"""Horseshoe vortex-lattice method (fully vectorised NumPy).

Model
-----
Each panel carries a horseshoe vortex of strength ``Gamma`` [m^2/s]: bound leg ``A -> B`` on the
panel's quarter-chord line, trailing legs from ``A`` and ``B`` along the strip's side edges on the
surface to the trailing edge and from there to +infinity along +x_g (the wake is fixed along the
geometry x axis, as AVL; see :func:`induced_velocity`). The flow-tangency condition is enforced at the
three-quarter-chord control points::

    sum_j A_ij Gamma_j = -V_loc(cp_i) . n_i,   V_loc(r) = V_inf_g - omega_g x (r - r_ref)

with ``V_inf_g`` the free-stream *flow* velocity (``-(u, v, w)`` of :func:`frames.velocity_body`
mapped to geometry axes) and ``omega_g`` the body rates ``(p, q, r)`` mapped to geometry axes.

Compressibility (Prandtl–Glauert / Göthert)
-------------------------------------------
With ``beta = sqrt(1 - M^2)``, the linearised potential equation becomes Laplace's equation in
``x' = x / beta``. The velocity induced by a vortex of physical strength ``Gamma`` is therefore the
*incompressible* Biot–Savart velocity computed on the geometry stretched by ``1/beta`` in x, with its
x component divided by ``beta`` (y, z components unchanged). The boundary condition, the
Kutta–Joukowski forces and the Trefftz-plane drag then use physical normals, velocities and
circulations. For a planar wing this reproduces Göthert's rule exactly: the circulation equals
the incompressible circulation of the stretched wing, and CL_M = CL_inc(stretched) with the same
reference area (i.e. ``CLalpha = CLalpha_inc(beta A, Lambda') / beta`` per own area).

Forces
------
* Near field: ``F_i = rho Gamma_i (V_loc(m_i) + w_i) x (B_i - A_i)`` at the bound-vortex midpoint
  ``m_i`` with the velocity ``w_i`` induced by all horseshoes (the own bound leg excluded by the
  singular-core mask). CL, CY (wind axes) and the near-field induced drag come from these forces.
* Induced drag (Trefftz plane normal to x_g): ``D_i = rho/2 sum_s Gamma_s (v_T,s x l_s) . x_g``
  with strip circulations ``Gamma_s``, the 2-D velocity ``v_T`` of the trailing vortex pairs at the
  trailing-edge ends of the strips, and ``l_s`` the strip's trailing-edge segment in the y-z plane.
* Profile drag per strip ``qbar S_s (cd0 + cd2 cl_s^2)``, ``cl_s = 2 Gamma_s / (V c_s)``, along the
  local free-stream direction, distributed over the strip's panels by area.
* ``CD = CDi (Trefftz) + CD0 (profile)``; moments (body axes, about ``reference.point_g``) include
  the near-field and profile forces.

Singular cores: a point closer to a vortex line than 1e-6 of the segment length (bound legs) or of
the panel span width (trailing legs) receives no velocity from that line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from trimopt.aero.geometry import validate_reference
from trimopt.aero.lattice import Lattice
from trimopt.errors import ModelError
from trimopt.flight import frames

_FOUR_PI = 4.0 * np.pi
_CORE = 1e-6
_BLOCK_ELEMENTS = 400_000


def _check_mach(mach) -> float:
    try:
        m = float(mach)
    except (TypeError, ValueError) as err:
        raise ModelError(f"mach must be a number, got {mach!r}", key="mach") from err
    if not (0.0 <= m < 1.0):
        raise ModelError(f"the vortex lattice is subsonic only: 0 <= mach < 1, got {m}", key="mach")
    return m


def prandtl_glauert_beta(mach) -> float:
    """``beta = sqrt(1 - M^2)`` for ``0 <= M < 1``."""
    m = _check_mach(mach)
    return float(np.sqrt(1.0 - m * m))


# --------------------------------------------------------------------------------------------
# Biot–Savart kernels, component-wise on (m, n) arrays
# --------------------------------------------------------------------------------------------
def _segment(r1x, r1y, r1z, r2x, r2y, r2z, len2):
    """Velocity of a unit straight vortex A -> B at points with r1 = P - A, r2 = P - B."""
    cx = r1y * r2z - r1z * r2y
    cy = r1z * r2x - r1x * r2z
    cz = r1x * r2y - r1y * r2x
    c2 = cx * cx + cy * cy + cz * cz
    n1 = np.sqrt(r1x * r1x + r1y * r1y + r1z * r1z)
    n2 = np.sqrt(r2x * r2x + r2y * r2y + r2z * r2z)
    ok = c2 > (_CORE * len2) ** 2
    n1 = np.where(ok, n1, 1.0)
    n2 = np.where(ok, n2, 1.0)
    r0x, r0y, r0z = r1x - r2x, r1y - r2y, r1z - r2z
    dot = (r0x * r1x + r0y * r1y + r0z * r1z) / n1 - (r0x * r2x + r0y * r2y + r0z * r2z) / n2
    k = np.where(ok, dot / (_FOUR_PI * np.where(ok, c2, 1.0)), 0.0)
    return k * cx, k * cy, k * cz


def _leg(rx, ry, rz, width2):
    """Velocity of a unit semi-infinite vortex from the point to +infinity along +x (r = P - start)."""
    rho2 = ry * ry + rz * rz
    nr = np.sqrt(rx * rx + rho2)
    ok = rho2 > (_CORE**2) * width2
    rho2s = np.where(ok, rho2, 1.0)
    nrs = np.where(ok, nr, 1.0)
    # |r| (|r| - r_x), written without cancellation on both sides
    den = np.where(rx > 0.0, nrs * rho2s / (nrs + rx), nrs * (nrs - rx))
    k = np.where(ok, 1.0 / (_FOUR_PI * np.where(ok, den, 1.0)), 0.0)
    return 0.0 * rx, -k * rz, k * ry


def _seg3(r1, r2, len2):
    """Stacked (…, 3) velocity of unit straight vortices with r1 = P - start, r2 = P - end."""
    return np.stack(
        _segment(r1[..., 0], r1[..., 1], r1[..., 2], r2[..., 0], r2[..., 1], r2[..., 2], len2), axis=-1
    )


def _leg3(r, width2):
    return np.stack(_leg(r[..., 0], r[..., 1], r[..., 2], width2), axis=-1)


def _suffix_within_strips(F, lattice: Lattice):
    """``S[:, j] = sum of F[:, k]`` over the panels k behind panel j in its strip, (m, n, 3)."""
    out = np.empty_like(F)
    bounds = np.searchsorted(lattice.surface_index, np.arange(len(lattice.surfaces) + 1))
    for k, surf in enumerate(lattice.surfaces):  # loop over surfaces (uniform n_chord in each)
        sl = slice(bounds[k], bounds[k + 1])
        nc = surf.n_chord
        blk = F[:, sl].reshape(F.shape[0], -1, nc, 3)
        rev = np.cumsum(blk[:, :, ::-1], axis=2)[:, :, ::-1]
        out[:, sl] = (rev - blk).reshape(F.shape[0], -1, 3)
    return out


def induced_velocity(points_g, lattice: Lattice, mach: float = 0.0) -> np.ndarray:
    """Velocity induced at ``points_g`` by unit-strength horseshoes of every panel.

    The horseshoe of panel j is the closed path ``inf -> TE_a -> (edge a) -> A -> B -> (edge b) ->
    TE_b -> inf``: bound leg on the quarter-chord line, trailing legs along the strip's side edges
    on the surface to the trailing edge (through the corner nodes of the panels behind), then
    straight to +infinity along +x_g. The legs on the surface keep the horseshoe attached to twisted,
    deflected or deformed panels.

    Parameters
    ----------
    points_g : (m, 3) array
        Field points, geometry axes [m].
    lattice : Lattice
    mach : float
        Free-stream Mach number (Prandtl–Glauert, see the module docstring).

    Returns
    -------
    (m, n, 3) array
        ``V[i, j]`` = velocity at point i per unit circulation of horseshoe j [1/m].
    """
    beta = prandtl_glauert_beta(mach)
    scale = np.array([1.0 / beta, 1.0, 1.0])
    P = np.asarray(points_g, dtype=float) * scale
    c = lattice.corners_g * scale
    nodes = dict(
        A=lattice.vortex_a_g * scale, B=lattice.vortex_b_g * scale,
        LEa=c[:, 0], LEb=c[:, 1], TEb=c[:, 2], TEa=c[:, 3],
    )
    te_a = lattice.strip_te_a_g * scale
    te_b = lattice.strip_te_b_g * scale
    L2 = lambda a, b: np.sum((nodes[b] - nodes[a]) ** 2, axis=1)[None, :]  # noqa: E731
    len_ab, len_bt, len_at = L2("A", "B"), L2("B", "TEb"), L2("A", "TEa")
    len_fa, len_fb = L2("LEa", "TEa"), L2("LEb", "TEb")
    w2 = (lattice.strip_width**2)[None, :]
    strip = lattice.strip_index
    m, n = P.shape[0], c.shape[0]
    out = np.empty((m, n, 3))
    bs = max(1, _BLOCK_ELEMENTS // max(n, 1))
    for i0 in range(0, m, bs):  # blocks of field points (memory bound), not a loop over panels
        p = P[i0 : i0 + bs, None, :]
        r = {k: p - v[None, :, :] for k, v in nodes.items()}
        v = _seg3(r["A"], r["B"], len_ab)
        v += _seg3(r["B"], r["TEb"], len_bt)
        v -= _seg3(r["A"], r["TEa"], len_at)
        v += _suffix_within_strips(_seg3(r["LEb"], r["TEb"], len_fb) - _seg3(r["LEa"], r["TEa"], len_fa), lattice)
        legs = _leg3(p - te_b[None], w2) - _leg3(p - te_a[None], w2)  # (mb, n_s, 3)
        v += legs[:, strip]
        v[..., 0] /= beta
        out[i0 : i0 + bs] = v
    return out


def influence_matrix(lattice: Lattice, mach: float = 0.0) -> np.ndarray:
    """Normal-wash influence matrix ``A[i, j] = v_ij . n_i`` (n, n) [1/m] at the control points."""
    V = induced_velocity(lattice.control_g, lattice, mach)
    return np.einsum("ijk,ik->ij", V, lattice.normal_g)


def trefftz_matrix(lattice: Lattice) -> np.ndarray:
    """Trefftz-plane drag matrix ``M`` (n_s, n_s) [-]: ``D_i = rho/2 Gamma_s^T M Gamma_s`` [N].

    ``M[s, t] = (v_T[s, t] x l_s) . x_g`` with ``v_T[s, t]`` the 2-D velocity at the middle of strip
    s's trailing-edge segment induced by the infinite trailing-vortex pair of strip t (unit Gamma),
    and ``l_s`` the segment projected on the y-z plane. Returned symmetrised (the quadratic form is
    unchanged).
    """
    ta, tb = lattice.strip_te_a_g, lattice.strip_te_b_g
    f = lattice.strip_cp_fraction[:, None]
    mid = ((1.0 - f) * ta + f * tb)[:, 1:]
    l_yz = (tb - ta)[:, 1:]

    def pair(ends):
        d = mid[:, None, :] - ends[None, :, 1:]  # (n_s, n_s, 2): (dy, dz)
        r2 = np.sum(d * d, axis=-1)
        ok = r2 > (_CORE**2) * np.sum(l_yz**2, axis=1)[None, :]
        k = np.where(ok, 1.0 / (2.0 * np.pi * np.where(ok, r2, 1.0)), 0.0)
        # x_hat x (0, dy, dz) = (0, -dz, dy)
        return np.stack([-k * d[..., 1], k * d[..., 0]], axis=-1)

    vT = pair(tb) - pair(ta)  # trailing vortex along +x at TE_b, along -x at TE_a
    # (v x l) . x = v_y l_z - v_z l_y
    M = vT[..., 0] * l_yz[:, None, 1] - vT[..., 1] * l_yz[:, None, 0]
    return 0.5 * (M + M.T)


@dataclass(frozen=True, eq=False)
class VLMSystem:
    """Influence data of one lattice at one Mach number, factored once for repeated solves.

    Attributes
    ----------
    lattice : Lattice
    mach : float
    A : (n, n) influence matrix [1/m]
    lu : LU factors from ``scipy.linalg.lu_factor``
    W_mid : (n, n, 3) velocity at the bound-vortex midpoints per unit circulation [1/m]
    M_trefftz : (n_s, n_s) Trefftz drag matrix (see :func:`trefftz_matrix`)
    W_cp : (n, n, 3) or None
        Velocity at the control points per unit circulation [1/m] (kept on request only).
    """

    lattice: Lattice
    mach: float
    A: np.ndarray
    lu: tuple
    W_mid: np.ndarray
    M_trefftz: np.ndarray
    W_cp: np.ndarray | None = None

    def solve(self, rhs) -> np.ndarray:
        """``A^-1 rhs`` for (n,) or (n, k) right-hand sides."""
        return sla.lu_solve(self.lu, rhs)


def build_system(lattice: Lattice, mach: float = 0.0, keep_cp_velocity: bool = False) -> VLMSystem:
    """Build and LU-factor the influence matrix, the midpoint velocities and the Trefftz matrix.

    ``keep_cp_velocity=True`` also keeps the (n, n, 3) control-point velocities ``W_cp``.
    """
    m = _check_mach(mach)
    W_cp = induced_velocity(lattice.control_g, lattice, m)
    A = np.einsum("ijk,ik->ij", W_cp, lattice.normal_g)
    lu = sla.lu_factor(A, check_finite=True)
    W = induced_velocity(lattice.mid_g, lattice, m)
    return VLMSystem(
        lattice=lattice, mach=m, A=A, lu=lu, W_mid=W, M_trefftz=trefftz_matrix(lattice),
        W_cp=W_cp if keep_cp_velocity else None,
    )


# --------------------------------------------------------------------------------------------
# free stream and results
# --------------------------------------------------------------------------------------------
def freestream_g(V, alpha, beta, p=0.0, q=0.0, r=0.0):
    """Free-stream flow velocity and rotation in geometry axes.

    Returns
    -------
    V_inf_g : (3,) [m/s]
        Velocity of the air relative to the aircraft, ``C (-[u, v, w])`` (x aft at alpha = beta = 0).
    omega_g : (3,) [rad/s]
        Body rates ``(p, q, r)`` in geometry axes; the local flow is ``V_inf_g - omega_g x (r - r_ref)``.
    """
    v_b = frames.velocity_body(V, alpha, beta)
    return frames.body_to_geometry(-v_b), frames.body_to_geometry(np.array([p, q, r], dtype=float))


def lift_direction_g(alpha, beta) -> np.ndarray:
    """Unit lift direction (minus wind z) in geometry axes, shape (3,)."""
    C_wb = frames.dcm_body_to_wind(alpha, beta)
    return frames.body_to_geometry(C_wb.T @ np.array([0.0, 0.0, -1.0]))


@dataclass(frozen=True, eq=False)
class StripLoads:
    """Spanwise load distribution of one surface (both halves, ordered as in the lattice).

    Attributes (k strips)
    ---------------------
    surface : str
    y, eta, chord, width : (k,) strip centre y_g [m], spanwise coordinate [-], chord [m], span width [m]
    center_g : (k, 3) area-weighted quarter-chord centre [m]
    side : (k,) +1 defined half, -1 mirror image
    gamma : (k,) strip circulation [m^2/s]
    cl : (k,) sectional lift coefficient (near-field force along the lift direction / (qbar c))
    cl_c : (k,) ``cl * c`` [m]
    force_normal : (k,) force per unit span along the strip normal [N/m]
    force_vertical : (k,) z_g force per unit span [N/m]
    """

    surface: str
    y: np.ndarray
    eta: np.ndarray
    chord: np.ndarray
    width: np.ndarray
    center_g: np.ndarray
    side: np.ndarray
    gamma: np.ndarray
    cl: np.ndarray
    cl_c: np.ndarray
    force_normal: np.ndarray
    force_vertical: np.ndarray


@dataclass(frozen=True, eq=False)
class AeroLoads:
    """Result of one vortex-lattice solve.

    Attributes
    ----------
    CL, CD, CY : float
        Wind-axis coefficients; ``CD = CDi + CD0``.
    CDi : float
        Induced drag from the Trefftz plane.
    CDi_nearfield : float
        Induced drag from the near-field Kutta–Joukowski forces (for comparison).
    CD0 : float
        Profile drag (``cd0 + cd2 cl^2`` per strip).
    Cl, Cm, Cn : float
        Body-axis moments about the reference point / (qbar S b), (qbar S cbar), (qbar S b).
    gamma : (n,) [m^2/s]
    panel_force_g : (n, 3) [N]
        Near-field plus profile force of each panel, geometry axes (FSI force transfer).
    force_points_g : (n, 3) [m]
        Where ``panel_force_g`` acts (bound-vortex midpoints).
    force_g, moment_g : (3,)
        Totals [N], [N m] (moment about the reference point), geometry axes.
    qbar, V, alpha, beta, p, q, r, mach, rho : float
        The flight condition.
    strips : tuple of StripLoads
        One per surface.
    """

    CL: float
    CD: float
    CDi: float
    CDi_nearfield: float
    CD0: float
    CY: float
    Cl: float
    Cm: float
    Cn: float
    gamma: np.ndarray
    panel_force_g: np.ndarray
    force_points_g: np.ndarray
    force_g: np.ndarray
    moment_g: np.ndarray
    qbar: float
    V: float
    alpha: float
    beta: float
    p: float
    q: float
    r: float
    mach: float
    rho: float
    strips: tuple

    @property
    def coefficients(self) -> np.ndarray:
        """``(CL, CD, CY, Cl, Cm, Cn)`` as in :data:`trimopt.aero.base.COEFFICIENT_NAMES`, shape (6,)."""
        return np.array([self.CL, self.CD, self.CY, self.Cl, self.Cm, self.Cn])

    def strip(self, surface: str) -> StripLoads:
        """Strip loads of the surface called ``surface``."""
        for s in self.strips:
            if s.surface == surface:
                return s
        raise KeyError(surface)


def solve_vlm(
    lattice: Lattice,
    reference,
    V: float,
    alpha: float,
    beta: float = 0.0,
    p: float = 0.0,
    q: float = 0.0,
    r: float = 0.0,
    mach: float = 0.0,
    rho: float = 1.225,
    system: VLMSystem | None = None,
) -> AeroLoads:
    """Solve the vortex lattice for one flight condition.

    Parameters
    ----------
    lattice : Lattice
    reference : trimopt.aircraft.Reference (or any object with these attributes)
        ``S`` [m^2], ``cbar`` [m], ``b`` [m], ``point_g`` (3,) [m] (moment reference, geometry axes).
    V : float
        Air speed [m/s], > 0.
    alpha, beta : float
        Angles of attack and sideslip [rad].
    p, q, r : float
        Body rates [rad/s].
    mach : float
        Mach number for the Prandtl–Glauert transformation, 0 <= mach < 1.
    rho : float
        Air density [kg/m^3] (scales forces only).
    system : VLMSystem, optional
        Pre-built influence data for this lattice and Mach (reused LU factorisation).

    Returns
    -------
    AeroLoads
    """
    vals = dict(V=V, alpha=alpha, beta=beta, p=p, q=q, r=r, rho=rho)
    for k, v in vals.items():
        if not np.isfinite(float(v)):
            raise ModelError(f"{k} must be finite, got {v!r}", key=k)
    if V <= 0.0 or rho <= 0.0:
        raise ModelError("V and rho must be positive", key="V" if V <= 0.0 else "rho")
    mach = _check_mach(mach)
    validate_reference(reference)
    if system is None:
        system = build_system(lattice, mach)
    elif system.lattice is not lattice or abs(system.mach - mach) > 1e-12:
        raise ModelError("the VLMSystem was built for another lattice or Mach number", key="system")
    lat = lattice
    ref = np.asarray(reference.point_g, dtype=float)
    v_inf, omega = freestream_g(V, alpha, beta, p, q, r)

    v_cp = v_inf - np.cross(omega, lat.control_g - ref)
    rhs = -np.einsum("ik,ik->i", v_cp, lat.normal_g)
    gamma = system.solve(rhs)

    v_mid = v_inf - np.cross(omega, lat.mid_g - ref) + np.einsum("ijk,j->ik", system.W_mid, gamma)
    l_g = lat.vortex_b_g - lat.vortex_a_g
    F_kj = rho * gamma[:, None] * np.cross(v_mid, l_g)

    qbar = 0.5 * rho * V * V
    S = float(reference.S)
    n_s = lat.n_strips
    gamma_s = np.bincount(lat.strip_index, gamma, minlength=n_s)
    D_i = 0.5 * rho * gamma_s @ system.M_trefftz @ gamma_s
    cl_s = 2.0 * gamma_s / (V * lat.strip_chord)
    D_s = qbar * lat.strip_area * (lat.strip_cd0 + lat.strip_cd2 * cl_s**2)
    u_hat = v_inf / np.linalg.norm(v_inf)
    F_prof = (D_s[lat.strip_index] * lat.area / lat.strip_area[lat.strip_index])[:, None] * u_hat
    F_panel = F_kj + F_prof

    F_tot = F_panel.sum(axis=0)
    M_tot = np.cross(lat.mid_g - ref, F_panel).sum(axis=0)
    C_b = frames.geometry_to_body(F_kj.sum(axis=0)) / (qbar * S)
    CL, CDnf, CY = frames.body_force_to_wind_coefficients(C_b, alpha, beta)
    Cm_b = frames.geometry_to_body(M_tot) / (qbar * S)
    CDi = D_i / (qbar * S)
    CD0 = float(D_s.sum()) / (qbar * S)

    # strip distributions
    e_L = lift_direction_g(alpha, beta)
    f_s = np.stack([np.bincount(lat.strip_index, F_kj[:, i], n_s) for i in range(3)], -1)
    f_span = f_s / lat.strip_width[:, None]
    cl_c = f_span @ e_L / qbar
    strips = []
    for k, surf in enumerate(lat.surfaces):
        sel = lat.strip_surface == k
        strips.append(
            StripLoads(
                surface=surf.name,
                y=lat.strip_center_g[sel, 1],
                eta=lat.strip_eta[sel],
                chord=lat.strip_chord[sel],
                width=lat.strip_width[sel],
                center_g=lat.strip_center_g[sel],
                side=lat.strip_side[sel],
                gamma=gamma_s[sel],
                cl=cl_c[sel] / lat.strip_chord[sel],
                cl_c=cl_c[sel],
                force_normal=np.einsum("ik,ik->i", f_span[sel], lat.strip_normal_g[sel]),
                force_vertical=f_span[sel, 2],
            )
        )
    return AeroLoads(
        CL=float(CL),
        CD=float(CDi + CD0),
        CDi=float(CDi),
        CDi_nearfield=float(CDnf),
        CD0=CD0,
        CY=float(CY),
        Cl=float(Cm_b[0] / reference.b),
        Cm=float(Cm_b[1] / reference.cbar),
        Cn=float(Cm_b[2] / reference.b),
        gamma=gamma,
        panel_force_g=F_panel,
        force_points_g=lat.mid_g.copy(),
        force_g=F_tot,
        moment_g=M_tot,
        qbar=qbar,
        V=float(V),
        alpha=float(alpha),
        beta=float(beta),
        p=float(p),
        q=float(q),
        r=float(r),
        mach=mach,
        rho=float(rho),
        strips=tuple(strips),
    )

