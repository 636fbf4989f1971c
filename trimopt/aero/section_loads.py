"""Section loads (cutting forces) along the span of each lifting surface from its panel forces.

The equivalent of Nastran's monitor points or the Loads Kernel's cutting forces: at a cut of a surface
half at span station ``s`` the load outboard of the cut is reduced to the cut's reference point,

    F(s) = Σ_{s_i > s} F_i,      M(s) = Σ_{s_i > s} (r_i − r_c(s)) × F_i
         = Σ_{s_i > s} r_i × F_i − r_c(s) × F(s),

with ``F_i`` the panel forces acting at ``r_i`` (the bound-vortex midpoints) and ``s_i = r_i · e_s``.
Both sums are reverse cumulative sums over the panels sorted by ``s_i``, so every cut of every surface
costs one sort and two ``cumsum`` (no loop over panels or cuts).

Local axes of a cut (geometry axes x aft, y starboard, z up; the mirror half uses the mirror image,
so both halves of a symmetric load give the same values):

* ``e_s`` span direction, root → tip (``±y_g`` on a wing or tail, ``±z_g`` on a fin);
* ``e_n`` the surface normal: ``z_g`` on a wing or tail, ``side · y_g`` on a fin;
* ``e_x = x_g`` (aft);
* ``t`` the direction of the load reference axis at the cut (root → tip, its ``e_n`` part removed): on a swept
  wing bending and torsion are taken about the swept axis, as a structure carries them.

The load reference axis is a polyline: the points given (the ``[structure]`` wing's elastic-axis nodes, straight
between its defining sections, so kinked only at a planform break such as a crank), or the strips' area-weighted
quarter-chord centres. It is piecewise straight, and a cut takes the direction of the segment it lies in, with no
blending across a vertex; beyond the ends, the end segments extended. A cut on a vertex (within 1e-9 of the span)
takes the segment outboard of it: the axes of the part outboard of the cut, whose loads the cut carries (the root
cut of that segment). Where the axis kinks (turns in the surface plane by more than :data:`KINK_ANGLE`) the
table of cuts has the cut there twice, at the same station, point, force and moment: first about the inboard
segment, then about the outboard one; bending and torsion jump there by the moment turned through the kink
angle ``Δ`` (on a wing, positive where the outboard segment is swept further aft): ``T_out = T_in cos Δ + B_in sin Δ``, ``B_out = B_in cos Δ − T_in sin Δ`` (the moment reference
point, on both segments, is the vertex). A monitor station is one cut and takes the segment rule (outboard on a
kink). Every cut carries its own point and direction (:attr:`SectionLoads.point_g`, :attr:`SectionLoads.direction_g`),
as a Nastran monitor point (MONPNT1) carries its own point and coordinate system.

Reported components: ``shear = F · e_n`` [N] (lift-wise shear), ``shear_chordwise = F · e_x`` [N]
(drag-wise, aft positive), ``bending = M · (t × e_n)`` [N m] (positive when a positive normal load
bends the tip towards ``+e_n``: "up" on a wing), ``torsion = ±M · t`` [N m], the sign of ``e_n × e_x``
(positive leading edge towards ``+e_n``: nose-up on a wing), ``bending_inplane = M · e_n`` [N m] (chordwise bending).
For a uniform normal load ``w`` [N/m] on a straight half-wing of span ``b/2``: shear ``w (b/2 − y)``,
bending ``w (b/2 − y)² / 2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trimopt.aero.lattice import Lattice
from trimopt.errors import ModelError

#: Column names and units of :meth:`SectionLoads.rows` (CSV and JSON).
SECTION_COLUMNS = (("surface", ""), ("side", ""), ("station", "m"), ("eta", "-"), ("x", "m"), ("y", "m"),
                   ("z", "m"), ("shear", "N"), ("shear_chordwise", "N"), ("bending", "N m"),
                   ("bending_inplane", "N m"), ("torsion", "N m"), ("axis_x", "-"), ("axis_y", "-"), ("axis_z", "-"))

#: A vertex of the load reference axis where its direction in the surface plane turns by more than this [rad]
#: (0.1°) is a kink: the section-load table has the cut there twice, about the inboard and the outboard segment.
#: (A deformed beam's nodes turn by 0.003° on the transport at 1 g: a cut still takes its own segment's
#: direction there, but without a second row.)
KINK_ANGLE = float(np.radians(0.1))


def half_name(surface: str, side: int) -> str:
    """The name of one surface half in result files and columns: the surface's for the defined half (``side``
    +1), ``<surface>_mirror`` for its mirror image (−1)."""
    return f"{surface}{'' if side == 1 else '_mirror'}"


@dataclass(frozen=True, eq=False)
class SectionLoads:
    """Cutting loads of one surface half at ``k`` stations, root first.

    Attributes
    ----------
    surface : str
    side : int
        +1 the defined half, −1 its mirror image.
    station : (k,) [m]
        Span coordinate ``r_c · e_s`` of each cut (|y| on a wing, z on a fin).
    eta : (k,) [-]
        ``(station − root) / (tip − root)``: 0 at the root, 1 at the tip.
    point_g : (k, 3) [m]
        Cut reference point (on the load reference axis) the moments are taken about.
    e_s, e_n : (3,)
        Span and normal directions of the half (see the module docstring).
    force_g, moment_g : (k, 3) [N], [N m]
        Resultant of the load outboard of each cut, geometry axes, moment about ``point_g``.
    direction_g : (k, 3) [-]
        Unit direction ``t`` of the load reference axis at each cut, root → tip in the surface plane (that of the
        axis segment the cut lies in): bending about ``t × e_n``, torsion about ``±t``.
    shear, shear_chordwise, bending, bending_inplane, torsion : (k,) [N], [N], [N m], [N m], [N m]
        The components of the module docstring.
    """

    surface: str
    side: int
    station: np.ndarray
    eta: np.ndarray
    point_g: np.ndarray
    e_s: np.ndarray
    e_n: np.ndarray
    force_g: np.ndarray
    moment_g: np.ndarray
    direction_g: np.ndarray
    shear: np.ndarray
    shear_chordwise: np.ndarray
    bending: np.ndarray
    bending_inplane: np.ndarray
    torsion: np.ndarray

    @property
    def half(self) -> str:
        """:func:`half_name` of this surface half."""
        return half_name(self.surface, self.side)

    def to_dict(self) -> dict:
        """JSON-ready: the component arrays as lists (SI; keys as in :data:`SECTION_COLUMNS`)."""
        return {"surface": self.surface, "side": int(self.side),
                "station": self.station.tolist(), "eta": self.eta.tolist(),
                "x": self.point_g[:, 0].tolist(), "y": self.point_g[:, 1].tolist(), "z": self.point_g[:, 2].tolist(),
                **{k: getattr(self, k).tolist()
                   for k in ("shear", "shear_chordwise", "bending", "bending_inplane", "torsion")},
                "axis_x": self.direction_g[:, 0].tolist(), "axis_y": self.direction_g[:, 1].tolist(),
                "axis_z": self.direction_g[:, 2].tolist()}

    def rows(self) -> list[tuple]:
        """One tuple per station in the order of :data:`SECTION_COLUMNS`."""
        d = self.to_dict()
        return [(self.surface, int(self.side), *(d[c][i] for c, _ in SECTION_COLUMNS[2:]))
                for i in range(self.station.size)]

    def at(self, station) -> dict:
        """The components interpolated (linearly) at span stations ``station`` [m], dict of arrays (at the station
        of a kink's two cuts, the outboard one's; 0 beyond the tip)."""
        s = np.asarray(station, dtype=float)
        return {k: np.interp(s, self.station, getattr(self, k), right=0.0)
                for k in ("shear", "shear_chordwise", "bending", "bending_inplane", "torsion")}


def _half_axes(lattice: Lattice, k: int, side: int, strips: np.ndarray):
    """Span and normal directions (3,) of half ``side`` of surface ``k``."""
    c = lattice.strip_center_g[strips]
    pts = lattice.corners_g[np.isin(lattice.strip_index, strips)].reshape(-1, 3)
    extent = np.ptp(pts, axis=0)
    vertical = extent[2] > extent[1]
    e_s = np.zeros(3)
    e_n = np.zeros(3)
    if vertical:
        tip_minus_root = c[-1, 2] - c[0, 2] if c.shape[0] > 1 else 1.0
        e_s[2] = 1.0 if tip_minus_root >= 0 else -1.0
        e_n[1] = float(side)
    else:
        e_s[1] = 1.0 if (side > 0 if lattice.surfaces[k].mirror else pts[:, 1].mean() >= 0) else -1.0
        e_n[2] = 1.0
    return e_s, e_n


def _axis_polyline(ax, e_s, e_n, name):
    """The load reference axis ``ax`` (p, 3) ordered root to tip: its vertices, their span stations (p,), the
    direction of each segment (p − 1, 3) (per unit span, ``e_s`` component 1) and the interior vertices where its
    planform direction (``e_n`` part removed) turns by more than :data:`KINK_ANGLE` (the kinks).

    Raises
    ------
    ModelError
        When two points of the axis lie at one span station (the axis must advance along the span).
    """
    s_ax = ax @ e_s
    o = np.argsort(s_ax, kind="stable")
    s_ax, ax = s_ax[o], ax[o]
    ds = np.diff(s_ax)
    if np.any(ds <= 0.0):
        raise ModelError(f"the load reference axis of {name!r} must advance along the span: two of its points lie "
                         f"at one span station ({s_ax[np.flatnonzero(ds <= 0.0)[0]]:.6g} m)", key="axis_g")
    seg = np.diff(ax, axis=0) / ds[:, None]
    plan = seg - (seg @ e_n)[:, None] * e_n
    plan /= np.linalg.norm(plan, axis=1, keepdims=True)
    cos_turn = np.einsum("ic,ic->i", plan[:-1], plan[1:])  # (unit vectors: the cosine of the turn at each vertex)
    return ax, s_ax, seg, 1 + np.flatnonzero(cos_turn < np.cos(KINK_ANGLE))


def _axis_at(ax, s_ax, seg, e_s, cut):
    """Points of the polyline ``ax`` (p, 3) (ordered, span stations ``s_ax``, segment directions ``seg``) at span
    stations ``cut`` (k,), extended linearly beyond its ends (the strip centres stop half a strip short of root
    and tip), exactly on the cut planes."""
    point = np.stack([np.interp(cut, s_ax, ax[:, i]) for i in range(3)], axis=-1)
    if s_ax.size > 1:
        lo, hi = cut < s_ax[0], cut > s_ax[-1]
        point[lo] = ax[0] + (cut[lo] - s_ax[0])[:, None] * seg[0]
        point[hi] = ax[-1] + (cut[hi] - s_ax[-1])[:, None] * seg[-1]
    return point + (cut - point @ e_s)[:, None] * e_s


def _segment_of(s_ax, cut, tol):
    """The segment (0 .. p − 2) of the axis each cut (k,) lies in: the one outboard of a vertex the cut is on
    (within ``tol`` [m]), the end segments beyond the ends."""
    j = np.searchsorted(s_ax, cut + tol, side="right") - 1
    return np.clip(j, 0, max(s_ax.size - 2, 0))


def _per_side(value, side: int, axial: bool = False):
    """The actual-side array of ``value``: a ``{+1: a, -1: b}`` dict's entry for ``side`` (None if absent), or
    an array given for the defined half, mirrored in y for side −1 (an axial vector as (−x, y, −z))."""
    if isinstance(value, dict):
        got = value.get(side)
        return None if got is None else np.asarray(got, dtype=float)
    a = np.asarray(value, dtype=float)
    if side == -1:
        a = a * (np.array([-1.0, 1.0, -1.0]) if axial else np.array([1.0, -1.0, 1.0]))
    return a


def section_loads(lattice: Lattice, panel_force_g, force_points_g=None, axis_g=None,
                  surfaces=None, point_loads=None, eta=None) -> tuple[SectionLoads, ...]:
    """Shear, bending and torsion along the span of each surface half, cut at every strip's inboard edge, at
    every kink of the load reference axis (twice: about the inboard, then the outboard segment) and at the tip
    (zero), or at given monitor stations ``eta``.

    Parameters
    ----------
    lattice : Lattice
        The lattice the forces belong to (strips, corners, surfaces).
    panel_force_g : (n, 3) [N]
        Force on each panel, geometry axes (e.g. :attr:`trimopt.aero.vlm.AeroLoads.panel_force_g`).
    force_points_g : (n, 3) [m], optional
        Where the forces act; default the bound-vortex midpoints ``lattice.mid_g``.
    axis_g : dict of str to (p, 3) array, optional
        Load reference axis per surface name (points root to tip of the defined half, e.g. the beam's
        elastic axis; mirrored for the other half), or per surface a dict ``{+1: (p, 3), -1: (p, 3)}`` of
        both halves in actual coordinates (a deformed axis in asymmetric flight). Default: the strips'
        quarter-chord centres.
    surfaces : sequence of str, optional
        Only these surfaces (default all).
    point_loads : dict of str to tuple, optional
        Further loads on a surface besides its panel forces (the wing's inertia on its beam nodes): per
        surface name ``(points_g (p, 3) [m], force_g (p, 3) [N], moment_g (p, 3) [N m])`` of the defined half
        (mirrored for the other half), or a dict ``{+1: (...), -1: (...)}`` of both halves in actual
        coordinates. A load counts at every cut inboard of its point and at a cut through it; one at or inboard of
        the root cut at the root cut only (a lumped root node's load: the root holds the whole half's inertia).
    eta : (k,) array_like or dict of str to (k,) array_like, optional
        Monitor stations: cut every half only at these fractions of its span, ``s = s_root + eta (s_tip −
        s_root)`` from its root cut (``eta = 0``: the first cut of the default, bit for bit) to its tip (1), in
        [0, 1]; per surface name, only the surfaces named. The same sums as the default cuts: the panels whose
        force points lie outboard of the station, about the point of the load reference axis on it and the
        direction of the axis segment it lies in (the outboard one on a kink; a station on a strip edge gives that
        cut's loads exactly). A station inside a strip holds the strip's load while it lies inboard of the strip's
        force points: the loads are resolved strip by strip.

    Returns
    -------
    tuple of SectionLoads
        One per surface half, in lattice order (defined half first); with ``eta``, its cuts at its stations,
        in the order given.

    Raises
    ------
    ModelError
        For forces of the wrong shape or non-finite values, an unknown surface name, stations outside [0, 1],
        or a load reference axis two of whose points lie at one span station (key ``axis_g``).
    """
    sections, stations = section_and_station_loads(lattice, panel_force_g, force_points_g, axis_g, surfaces,
                                                   point_loads, eta)
    return sections if eta is None else stations


def _stations_of(eta, names) -> dict:
    """``{surface: (k,) array}`` of the requested stations (see :func:`section_loads`), checked."""
    if eta is None:
        return {}
    given = eta if isinstance(eta, dict) else {n: eta for n in names}
    unknown = set(given) - set(names)
    if unknown:
        raise ModelError(f"stations for unknown surface(s) {sorted(unknown)}; the lattice has {list(names)}",
                         key="eta")
    out = {}
    for name, value in given.items():
        e = np.asarray(value, dtype=float).reshape(-1)
        if not np.all(np.isfinite(e)) or np.any(e < 0.0) or np.any(e > 1.0):
            raise ModelError(f"monitor stations must be fractions of the span in [0, 1], got {e.tolist()}", key="eta")
        out[name] = e
    return out


def _components(name, side, cut, root, tip, point, e_s, e_n, force, moment, t) -> SectionLoads:
    """The section loads of cuts ``cut`` (k,) from their resultants, bending and torsion about ``t`` (k, 3) (the
    axis direction, its ``e_n`` part removed here)."""
    t = t - (t @ e_n)[:, None] * e_n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    e_b = np.cross(t, e_n)
    e_t = t * np.sign(t @ np.cross(e_n, np.array([1.0, 0.0, 0.0])))[:, None]
    return SectionLoads(
        surface=name, side=side, station=cut, eta=(cut - root) / (tip - root), point_g=point,
        e_s=e_s, e_n=e_n, force_g=force, moment_g=moment, direction_g=t, shear=force @ e_n,
        shear_chordwise=force[:, 0], bending=np.einsum("ic,ic->i", moment, e_b),
        bending_inplane=moment @ e_n, torsion=np.einsum("ic,ic->i", moment, e_t))


def section_and_station_loads(lattice: Lattice, panel_force_g, force_points_g=None, axis_g=None, surfaces=None,
                              point_loads=None, eta=None) -> tuple[tuple[SectionLoads, ...], tuple[SectionLoads, ...]]:
    """The section loads of :func:`section_loads` at the strip edges and at monitor stations ``eta``, from one
    sort and sum per half (the parameters of :func:`section_loads`).

    Returns
    -------
    sections : tuple of SectionLoads
        The default cuts of every surface half (lattice order, defined half first; the kinks' pairs included).
    stations : tuple of SectionLoads
        The cuts at the stations of every half that has them (empty without ``eta``).
    """
    F = np.asarray(panel_force_g, dtype=float)
    n = lattice.n_panels
    if F.shape != (n, 3) or not np.all(np.isfinite(F)):
        raise ModelError(f"panel forces must be a finite ({n}, 3) array, got shape {F.shape}", key="panel_force_g")
    r = lattice.mid_g if force_points_g is None else np.asarray(force_points_g, dtype=float)
    if r.shape != (n, 3):
        raise ModelError(f"force points must have shape ({n}, 3), got {r.shape}", key="force_points_g")
    names = lattice.surface_names
    wanted = names if surfaces is None else tuple(surfaces)
    unknown = set(wanted) - set(names)
    if unknown:
        raise ModelError(f"unknown surface(s) {sorted(unknown)}; the lattice has {list(names)}", key="surfaces")
    axis_g = axis_g or {}
    point_loads = point_loads or {}
    unknown = (set(axis_g) | set(point_loads)) - set(names)
    if unknown:
        raise ModelError(f"axis or point loads for unknown surface(s) {sorted(unknown)}; the lattice has "
                         f"{list(names)}", key="surfaces")
    at = _stations_of(eta, names)
    rxF = np.cross(r, F)
    strip_panel = lattice.strip_index
    out, out_stations = [], []
    for k, name in enumerate(names):
        if name not in wanted:
            continue
        for side in (1, -1):
            strips = np.flatnonzero((lattice.strip_surface == k) & (lattice.strip_side == side))
            if strips.size == 0:
                continue
            e_s, e_n = _half_axes(lattice, k, side, strips)
            sel = np.flatnonzero(np.isin(strip_panel, strips))
            pos, force_i, moment_i = r[sel], F[sel], rxF[sel]
            extra = point_loads.get(name)
            if isinstance(extra, dict):
                extra = extra.get(side)
            if extra is not None:  # point loads join the panel forces: position, force, moment about the origin
                if isinstance(point_loads[name], dict):
                    p_x, f_x, m_x = (np.asarray(a, dtype=float).reshape(-1, 3) for a in extra)
                else:
                    p_x, f_x = (_per_side(np.asarray(a, dtype=float).reshape(-1, 3), side) for a in extra[:2])
                    m_x = _per_side(np.asarray(extra[2], dtype=float).reshape(-1, 3), side, axial=True)
                if not (p_x.shape == f_x.shape == m_x.shape) or not np.all(np.isfinite([p_x, f_x, m_x])):
                    raise ModelError(f"point loads of {name!r} must be finite (p, 3) arrays of one shape",
                                     key="point_loads")
                pos = np.concatenate([pos, p_x])
                force_i = np.concatenate([force_i, f_x])
                moment_i = np.concatenate([moment_i, np.cross(p_x, f_x) + m_x])
            ends = np.concatenate([lattice.vortex_a_g[sel], lattice.vortex_b_g[sel]]) @ e_s
            edge_in = np.minimum(lattice.vortex_a_g[sel] @ e_s, lattice.vortex_b_g[sel] @ e_s)
            local = np.searchsorted(strips, strip_panel[sel])  # strip of each panel, 0 .. len(strips) - 1
            cut = np.sort(np.bincount(local, edge_in, strips.size) / np.bincount(local, minlength=strips.size))
            root, tip = float(ends.min()), float(ends.max())
            cut = np.append(cut, tip)  # the free tip: no load outboard
            s_i = pos @ e_s
            if extra is not None:
                # a point load on a cut counts at that cut, one inboard of the root cut at the root (the half's
                # beam nodes are the half's: a lumped root node's load is in the root loads)
                s_x = np.maximum(s_i[sel.size:], cut[0])
                s_i[sel.size:] = s_x + 1e-9 * max(tip - root, 1e-300)
            order = np.argsort(s_i, kind="stable")
            s_sorted = s_i[order]
            # reverse cumulative sums with a trailing zero: R[j] = Σ_{i >= j}
            RF = np.vstack([np.cumsum(force_i[order][::-1], axis=0)[::-1], np.zeros((1, 3))])
            RM = np.vstack([np.cumsum(moment_i[order][::-1], axis=0)[::-1], np.zeros((1, 3))])
            # reference axis: given polyline (mirrored for side −1) or the strip quarter-chord centres
            ax = _per_side(axis_g[name], side) if name in axis_g else None
            ax = lattice.strip_center_g[strips] if ax is None else ax.reshape(-1, 3)
            tol = 1e-9 * max(tip - root, 1e-300)  # a cut this close to a vertex is on it
            if ax.shape[0] > 1:
                ax, s_ax, seg, kinks = _axis_polyline(ax, e_s, e_n, name)
                s_k = s_ax[kinks]
                kinks = kinks[(s_k > cut[0] + tol) & (s_k < tip - tol)]
            else:  # one point: no direction of its own, the span direction
                s_ax, seg, kinks = ax @ e_s, e_s[None, :], np.zeros(0, dtype=int)
            # each cut about the segment it lies in (the outboard one on a vertex); at a kink the cut twice:
            # about the inboard segment, then the outboard one (a strip edge on a kink becomes that pair)
            if kinks.size:
                on = np.abs(cut[:, None] - s_ax[kinks][None, :]) <= tol  # (cuts, kinks)
                at_kink = np.where(on.any(axis=0), cut[np.argmax(on, axis=0)], s_ax[kinks])
                keep = ~on.any(axis=1)
                cut = np.concatenate([cut[keep], at_kink, at_kink])
                segment = np.concatenate([_segment_of(s_ax, cut[:keep.sum()], tol), kinks - 1, kinks])
                rank = np.concatenate([np.ones(keep.sum()), np.zeros(kinks.size), np.ones(kinks.size)])
                rows = np.lexsort((rank, cut))
                cut, segment = cut[rows], segment[rows]
            else:
                segment = _segment_of(s_ax, cut, tol)
            m = cut.size
            if name in at:  # the monitor stations after the default cuts
                stations = cut[0] + at[name] * (tip - cut[0])
                cut = np.concatenate([cut, stations])
                segment = np.concatenate([segment, _segment_of(s_ax, stations, tol)])
            point = _axis_at(ax, s_ax, seg, e_s, cut)
            idx = np.searchsorted(s_sorted, cut, side="right")
            force = RF[idx]
            both = _components(name, side, cut, root, tip, point, e_s, e_n, force, RM[idx] - np.cross(point, force),
                               seg[segment])
            out.append(_part(both, slice(0, m)) if cut.size > m else both)
            if cut.size > m:
                out_stations.append(_part(both, slice(m, None)))
    return tuple(out), tuple(out_stations)


def _part(s: SectionLoads, cuts: slice) -> SectionLoads:
    """The cuts ``cuts`` of ``s``."""
    return SectionLoads(surface=s.surface, side=s.side, station=s.station[cuts], eta=s.eta[cuts], point_g=s.point_g[cuts],
                        e_s=s.e_s, e_n=s.e_n, force_g=s.force_g[cuts], moment_g=s.moment_g[cuts],
                        direction_g=s.direction_g[cuts], shear=s.shear[cuts],
                        shear_chordwise=s.shear_chordwise[cuts], bending=s.bending[cuts],
                        bending_inplane=s.bending_inplane[cuts], torsion=s.torsion[cuts])


def section_loads_dict(loads: tuple[SectionLoads, ...]) -> dict:
    """``{surface: {"defined"|"mirror": {...}}}`` for result files (SI)."""
    out: dict = {}
    for s in loads:
        key = "defined" if s.side == 1 else "mirror"
        out.setdefault(s.surface, {})[key] = s.to_dict()
    return out


__all__ = ["KINK_ANGLE", "SECTION_COLUMNS", "SectionLoads", "half_name", "section_and_station_loads", "section_loads",
           "section_loads_dict"]
