"""Splines from structural grids to the aerodynamic k-set (box centres): SPLINE1 and SPLINE2.

Both give the matrix ``G_kg`` (2 n_k, 6 n_grid) with ``u_k = G_kg u_g``: per box the displacement along
the box normal and the rotation about the box pitch axis (:mod:`trimopt.nastran.aero`), and by virtual
work the structural loads ``F_g = G_kgᵀ F_k`` (MSC Nastran Aeroelastic Analysis User's Guide §2.2,
Eq. 2-25: the same matrix both ways).

SPLINE1 (surface spline)
    Nastran's infinite-plate spline ``w = Σ λ r² ln r² + a₀ + a₁ x + a₂ y`` in the plane of the panel is
    the thin-plate spline of :class:`trimopt.fsi.transfer.VolumeSpline` on the grids projected on the
    CAERO1 panel's plane: ``w`` from the grids' translations along the panel normal, the box rotation from
    the spline slope (``θ_p = −∂w/∂s`` along the streamwise direction). DZ is the smoothing. The plane is the
    panel's, not one fitted to the grids: ILC-8's wing splines to the upper and lower corners of its box
    (z from 476 to 670 mm), whose fitted plane tilts; through it the box normal forces gave the structure a
    spurious axial force (URDD1 4.7e-3 g at trim) and a pitching moment (ANGLEA +1.4 %).

SPLINE2 (beam spline, Rodden & Johnson 1994 §2.2.3)
    A beam along the y axis of the spline's coordinate system (bending ``EI = 1``, torsion
    ``GJ = 1/DTOR``), with rigid arms along its x axis: a point at spline coordinates ``(x, y)`` has
    the deflection ``w = w_b(y) − x ψ(y)`` and the rotations ``φ_x = w_b'(y)`` (about spline x) and
    ``ψ`` (about spline y). The beam carries forces at the grids (and couples about x / torques about
    y where DTHX / DTHY ≥ 0: attached, with that flexibility), fundamental solutions of the infinite
    beam (``|Δy|³/12``, ``Δy|Δy|/4``, ``|Δy|/2`` and the torsion ``|Δy| DTOR/2``) plus the rigid
    terms ``a₀ + a₁ y − a₂ x``; self-equilibrated loads; DZ adds flexibility to the deflection rows.
    The box rotation is the component of ``φ_x e_x + ψ e_y`` along the box pitch axis.
"""

from __future__ import annotations

import numpy as np

from trimopt.errors import ModelError
from trimopt.fsi.transfer import VolumeSpline
from trimopt.nastran.aero import SteadyAero
from trimopt.nastran.model import Frame, NastranModel, Spline


def _grid_rows(model: NastranModel, gids, direction_g, rotation: bool) -> np.ndarray:
    """(n, 6 n_grid) rows picking ``direction_g (n, 3)`` of each grid's translation (or rotation)."""
    spec = model.frame
    out = np.zeros((len(gids), 6 * spec.n_nodes))
    for r, (g, d) in enumerate(zip(gids, direction_g)):
        i = spec.node_index(int(g))
        c0 = 6 * i + (3 if rotation else 0)
        out[r, c0:c0 + 3] = spec.cd[i].T @ d  # u_basic . d = (R u_cd) . d
    return out


def _spline2(model: NastranModel, sp: Spline, aero: SteadyAero, rows_k: np.ndarray) -> np.ndarray:
    fr = sp.frame if sp.frame is not None else Frame(0, np.zeros(3), np.eye(3))
    ex, ey, ez = fr.axes[:, 0], fr.axes[:, 1], fr.axes[:, 2]
    spec = model.frame
    xyz = np.array([spec.xyz[spec.node_index(int(g))] for g in sp.grid_ids])
    loc = fr.to_local(xyz)
    kinds_l: list[int] = []
    flex_l: list[float] = []
    gidx_l: list[int] = []
    for i in range(len(sp.grid_ids)):
        kinds_l.append(0)
        flex_l.append(sp.dz)
        gidx_l.append(i)
        if sp.dthx >= 0:
            kinds_l.append(1)
            flex_l.append(sp.dthx)
            gidx_l.append(i)
        if sp.dthy >= 0:
            kinds_l.append(2)
            flex_l.append(sp.dthy)
            gidx_l.append(i)
    kinds, flex, gidx = np.array(kinds_l), np.array(flex_l), np.array(gidx_l)
    xs, ys = loc[gidx, 0], loc[gidx, 1]
    dtor = sp.dtor

    def rigid(x, y, k):
        R = np.zeros((len(k), 3))
        R[k == 0] = np.stack([np.ones(np.sum(k == 0)), y[k == 0], -x[k == 0]], axis=1)
        R[k == 1, 1] = 1.0
        R[k == 2, 2] = 1.0
        return R

    def kernel(xi, yi, ki, xj, yj, kj):
        d = yi[:, None] - yj[None, :]
        ad = np.abs(d)
        KJ = kj[None, :]
        wb = np.where(KJ == 0, ad**3 / 12.0, np.where(KJ == 1, -d * ad / 4.0, 0.0))
        ph = np.where(KJ == 0, d * ad / 4.0, np.where(KJ == 1, -ad / 2.0, 0.0))
        ps = np.where(KJ == 0, xj[None, :] * ad * dtor / 2.0, np.where(KJ == 2, -ad * dtor / 2.0, 0.0))
        KI = ki[:, None]
        return np.where(KI == 0, wb - xi[:, None] * ps, np.where(KI == 1, ph, ps))

    n = len(kinds)
    Rg = rigid(xs, ys, kinds)
    S = np.zeros((n + 3, n + 3))
    S[:3, 3:] = Rg.T
    S[3:, :3] = Rg
    S[3:, 3:] = kernel(xs, ys, kinds, xs, ys, kinds) + np.diag(flex)
    try:
        Sinv = np.linalg.solve(S, np.vstack([np.zeros((3, n)), np.eye(n)]))
    except np.linalg.LinAlgError as err:
        raise ModelError("the beam spline is singular (grids do not fix its heave, slope and twist: attach "
                         "rotations with DTHX/DTHY or add grids off the spline axis)", model.source,
                         f"SPLINE2 {sp.eid}") from err
    # conditioning after symmetric equilibration (a long beam's kernel |dy|^3/12 against the unit rigid rows gives
    # the raw matrix a condition number ~ span^6 that says nothing of the solve: BAH's 458 in beam, 1.1e14)
    d = 1.0 / np.sqrt(np.maximum(np.abs(S).max(axis=1), 1e-300))
    if not np.all(np.isfinite(Sinv)) or np.linalg.cond(d[:, None] * S * d[None, :]) > 1e14:
        raise ModelError("the beam spline is singular (grids do not fix its heave, slope and twist)",
                         model.source, f"SPLINE2 {sp.eid}")
    # structural values of the spline rows: w along ez, rotations along ex / ey
    dirs = np.where((kinds == 0)[:, None], ez, np.where((kinds == 1)[:, None], ex, ey))
    U = _grid_rows(model, sp.grid_ids[gidx], dirs, rotation=False)
    Urot = _grid_rows(model, sp.grid_ids[gidx], dirs, rotation=True)
    U = np.where((kinds == 0)[:, None], U, Urot)
    tl = fr.to_local(aero.center[rows_k])
    nt = len(rows_k)
    out = np.zeros((2 * nt, 6 * spec.n_nodes))
    for kk in range(3):
        kt = np.full(nt, kk)
        H = np.hstack([rigid(tl[:, 0], tl[:, 1], kt), kernel(tl[:, 0], tl[:, 1], kt, xs, ys, kinds)]) @ Sinv
        V = H @ U  # (nt, 6 n_grid): w, phi_x or psi at the box centres
        if kk == 0:
            out[0::2] += (aero.normal[rows_k] @ ez)[:, None] * V
        else:
            axis = ex if kk == 1 else ey
            out[1::2] += (aero.pitch_axis[rows_k] @ axis)[:, None] * V
    return out


def _spline1(model: NastranModel, sp: Spline, aero: SteadyAero, rows_k: np.ndarray) -> np.ndarray:
    spec = model.frame
    xyz = np.array([spec.xyz[spec.node_index(int(g))] for g in sp.grid_ids])
    # the plane of the panel (every box of one CAERO1 has its normal), the grids projected on it (as Nastran's)
    n_pan = aero.normal[rows_k[0]] / np.linalg.norm(aero.normal[rows_k[0]])
    if not np.allclose(np.abs(aero.normal[rows_k] @ n_pan), 1.0, atol=1e-9):
        raise ModelError("its boxes are not in one plane", model.source, f"SPLINE1 {sp.eid}")
    o = aero.center[rows_k].mean(axis=0)
    xyz = xyz - ((xyz - o) @ n_pan)[:, None] * n_pan[None, :]
    try:
        vs = VolumeSpline(xyz, smoothing=sp.dz)
    except (ModelError, np.linalg.LinAlgError) as err:
        raise ModelError(f"surface spline on SET1 grids failed: {err}", model.source, f"SPLINE1 {sp.eid}") from err
    if vs.dim < 2:
        raise ModelError("SPLINE1 needs grids that span a plane (at least three non-collinear)", model.source,
                         f"SPLINE1 {sp.eid}")
    n_plane = n_pan * np.sign(n_pan[2] if abs(n_pan[2]) > 1e-12 else 1.0)
    xi_t, _ = vs._local(aero.center[rows_k])  # local plane coordinates of the targets
    h, grad = vs._rows(xi_t, True)  # (nt, ns), (d, nt, ns)
    Uw = _grid_rows(model, sp.grid_ids, np.broadcast_to(n_plane, (len(sp.grid_ids), 3)), rotation=False)
    nt = len(rows_k)
    out = np.zeros((2 * nt, 6 * spec.n_nodes))
    s = (aero.normal[rows_k] @ n_plane)[:, None]  # +1, or -1 for a panel whose normal points down (P4 at -y)
    out[0::2] = s * (h @ Uw)  # along the box normal
    # streamwise slope: d w / d s along the flow (ACSID x in basic) = sum_k grad_k (basis_k . x_acs); rotation about
    # the box pitch axis p = n x x_acs: -d(s w)/ds. Both signs matter: a box normal pointing down reverses p (ILC-8's
    # left wing and tail: their splined pitching moment was 50 % off without s), and so does a flow along -x basic
    # (HA144B's ACSID); together they cancel
    x_acs = model.aero.acsid.axes[:, 0]
    dwds = np.einsum("k,kts->ts", vs.basis @ x_acs, grad)
    out[1::2] = -s * (dwds @ Uw)
    return out


def spline_matrix(model: NastranModel, aero: SteadyAero) -> np.ndarray:
    """``G_kg`` (2 n_j, 6 n_grid) of all splines; ModelError if a box is unattached or attached twice."""
    pos = {int(b): i for i, b in enumerate(model.box_ids)}
    G = np.zeros((2 * len(pos), 6 * model.frame.n_nodes))
    owner = np.full(len(pos), -1)
    for sp in model.splines:
        rows = np.array([pos[int(b)] for b in sp.box_ids])
        twice = rows[owner[rows] >= 0]
        if twice.size:
            raise ModelError(f"box {model.box_ids[twice[0]]} is already attached by spline {owner[twice[0]]}",
                             model.source, f"{sp.kind} {sp.eid}")
        owner[rows] = sp.eid
        block = _spline2(model, sp, aero, rows) if sp.kind == "SPLINE2" else _spline1(model, sp, aero, rows)
        G[np.concatenate([2 * rows, 2 * rows + 1])] = np.concatenate([block[0::2], block[1::2]])
    free = np.nonzero(owner < 0)[0]
    if free.size:
        ids = model.box_ids[free]
        raise ModelError(f"{free.size} aerodynamic boxes are attached to no spline (first: box {ids[0]}); every "
                         "box needs a SPLINE1/SPLINE2", model.source, f"CAERO1 box {ids[0]}")
    return G
