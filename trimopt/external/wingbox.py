"""A shell wing box for CalculiX whose bending and torsion stiffness match a wing beam, meshed with gmsh.

The box of a lifting surface: upper and lower skins, front and rear spars, and a rib at every node of
the ``[structure]`` beam (:func:`trimopt.structure.wing.build_wing_beam`), as 8-node shells (S8R,
CalculiX expands them to C3D20R) or 4-node shells (S4, expanded to C3D8I), meshed as a structured quad
mesh by gmsh. S4R is not offered: CalculiX 2.20 expands it to C3D8R, and this thin box (skin
thickness about 1/300 of the element size) then comes out about ten times too stiff (measured:
tip deflection 0.11 of the beam's, where S8R and S4 give 0.98–1.00).

Geometry (streamwise ribs at the beam nodes' ``y``; chord and jig twist interpolated linearly in
``y`` between the surface's sections, chord direction ``d = (cos t, 0, −sin t)`` and up direction
``n = (sin t, 0, cos t)`` as the beam's; each rib's chord line passes through its beam node, as the
beam's rib points do): spar webs at the chord fractions ``front_spar_xc`` and ``rear_spar_xc``, skins
at ``± depth_tc · c / 2`` about the chord line.

Thickness matching (per bay, i.e. per beam element): in the plane normal to the beam axis ``a`` the
box is a thin-walled rectangle of width ``w = (x_r − x_f) c |d × a|`` and depth ``h = depth_tc c |n × a|``
(midline dimensions) with skins ``t_s`` and spar webs ``t_w``:

* bending (Steiner terms of the skins, the webs' own bending):
  ``EI = E (t_s w h² / 2 + t_w h³ / 6)``;
* torsion (Bredt–Batho, one closed cell):
  ``GJ = 4 G (w h)² / (2 w / t_s + 2 h / t_w)``.

Given the beam's ``EI_flap`` and ``GJ`` of the bay, the first gives ``t_s(t_w)``; the second, zero
without webs and without skins, is solved for ``t_w`` on the thin-web branch below its maximum (the
skins carry the bending) (:func:`box_thicknesses`). In-plane bending, extension and
the webs' shear flexibility follow from the geometry and are *not* matched (the Euler–Bernoulli beam
has no shear flexibility; for the transport the box's is a few per cent of its tip deflection).

Structural points: at every rib, nodes on the chord line at the beam's rib-point chord fractions
(``[structure] point_xc``, leading edge, axis, trailing edge), each tied by ``*EQUATION`` to the
rib's front and rear spar mid-depth nodes, ``u = (1 − s) u_f + s u_r`` with ``s = (xc − x_f)/(x_r − x_f)``
— for points on the line through two nodes that is exactly a rigid chord (small rotations), and a
force on such a node reaches the spars by the same lever. The force and displacement transfer of the
partitioned loop then sees the points of the beam (with points inside the box only, the volume
spline extrapolates to the leading and trailing edges, and the trim moves by 0.3° in α). The root rib
is clamped (all six DOFs of its nodes).
"""

from __future__ import annotations

import signal
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trimopt.errors import ModelError


def _gmsh_initialize(gmsh) -> None:
    """``gmsh.initialize`` without its side effects on this process's signals.

    gmsh's Python wrapper sets SIGINT to the default action unless ``interruptible=False`` (Ctrl-C would
    then kill the process instead of raising ``KeyboardInterrupt``), and its C initialiser resets SIGPIPE,
    which Python ignores so that a write to a closed pipe raises ``BrokenPipeError`` (a later write to the
    pipe of a lost sweep worker would kill the process). SIGPIPE is put back where that can be done: in
    the main thread only (Python sets handlers there only); elsewhere it stays as gmsh leaves it.
    """
    main = threading.current_thread() is threading.main_thread()
    pipe = getattr(signal, "SIGPIPE", None)
    saved = signal.getsignal(pipe) if main and pipe is not None else None
    try:
        gmsh.initialize(["-noenv"], readConfigFiles=False, interruptible=False)
    finally:
        if pipe is not None and saved is not None:
            signal.signal(pipe, saved)


__all__ = ["WingBoxDesign", "WingBoxMesh", "box_stiffness", "box_thicknesses", "wing_box_mesh"]

#: gmsh element types of the quads: 4-node and 8-node (serendipity)
_GMSH_QUAD = {"S4": 3, "S8R": 16}


@dataclass(frozen=True)
class WingBoxDesign:
    """Layout and material of the shell wing box (SI).

    Attributes
    ----------
    front_spar_xc, rear_spar_xc : float
        Chord fractions of the spar webs [-]. Default 0.16 / 0.60: centred on the 38 % chord elastic
        axis of the transport's beam.
    depth_tc : float
        Box depth between the skin midplanes as a fraction of the chord [-] (0.10: a 12 % section's
        depth between the spars less the skin offsets) [ASSUMED].
    E, nu : float
        Young's modulus [Pa] and Poisson's ratio (aluminium 7075-T6: 71.7 GPa = 10.4 Msi, 0.33, the MMPDS handbook values).
    rib_thickness : float
        [m] (ribs only keep the cross-section's shape).
    n_chord : int
        Elements across the box width on the skins and ribs.
    n_depth : int
        Elements over the spar height (S8R: any, its mid-side node is the mid-depth point; S4: even).
    n_bay : int
        Elements spanwise between two ribs.
    element : {"S8R", "S4"}
    """

    front_spar_xc: float = 0.16
    rear_spar_xc: float = 0.60
    depth_tc: float = 0.10
    E: float = 71.7e9
    nu: float = 0.33
    rib_thickness: float = 0.005
    n_chord: int = 2
    n_depth: int = 1
    n_bay: int = 1
    element: str = "S8R"

    def __post_init__(self):
        if not 0 <= self.front_spar_xc < self.rear_spar_xc <= 1:
            raise ModelError("need 0 <= front_spar_xc < rear_spar_xc <= 1", key="calculix.front_spar_xc")
        for key in ("depth_tc", "E", "rib_thickness"):
            if not getattr(self, key) > 0:
                raise ModelError("must be positive", key=f"calculix.{key}")
        if not 0 <= self.nu < 0.5:
            raise ModelError("must lie in [0, 0.5)", key="calculix.nu")
        if self.element not in _GMSH_QUAD:
            raise ModelError(f"expected one of {sorted(_GMSH_QUAD)}, got {self.element!r}", key="calculix.element")
        for key in ("n_chord", "n_depth", "n_bay"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ModelError(f"expected a positive integer, got {v!r}", key=f"calculix.{key}")
        if self.element == "S4" and self.n_depth % 2:
            raise ModelError("must be even with S4 (the spar's mid-depth node is a structural point)",
                             key="calculix.n_depth")

    @property
    def G(self) -> float:
        """Shear modulus [Pa] of the isotropic material."""
        return self.E / (2.0 * (1.0 + self.nu))


def box_stiffness(t_skin, t_spar, width, depth, E, G):
    """``(EI, GJ)`` [N m^2] of the thin-walled rectangular box (module docstring); arrays broadcast."""
    t_s, t_w, w, h = (np.asarray(v, float) for v in (t_skin, t_spar, width, depth))
    EI = E * (t_s * w * h**2 / 2.0 + t_w * h**3 / 6.0)
    GJ = 4.0 * G * (w * h) ** 2 / (2.0 * w / t_s + 2.0 * h / t_w)
    return EI, GJ


def box_thicknesses(EI, GJ, width, depth, E, G):
    """Skin and spar thicknesses ``(t_skin, t_spar)`` [m] of a box with bending/torsion stiffness EI, GJ.

    Parameters
    ----------
    EI, GJ : array_like (k,)
        Target stiffnesses [N m^2].
    width, depth : array_like (k,)
        Midline width and depth of the box [m].
    E, G : float
        Moduli [Pa].

    Raises
    ------
    ModelError
        A target the box cannot reach (GJ above the value with infinitely thick webs, ``2 G w h² t_s``).
    """
    from scipy.optimize import brentq, minimize_scalar  # scipy.optimize costs ~0.3 s to import: only here

    EI, GJ, w, h = np.broadcast_arrays(*(np.asarray(v, float) for v in (EI, GJ, width, depth)))
    t_s, t_w = np.empty(EI.shape), np.empty(EI.shape)
    for k in np.ndindex(EI.shape):  # one scalar root per bay (a few dozen)
        x_max = 6.0 * EI[k] / (E * h[k] ** 3)  # web thickness that would carry all the bending

        def skin(x, k=k):
            return (EI[k] / E - x * h[k] ** 3 / 6.0) / (w[k] * h[k] ** 2 / 2.0)

        def torsion(x, k=k):
            return box_stiffness(skin(x), x, w[k], h[k], E, G)[1] / GJ[k] - 1.0

        # GJ vanishes at both ends (no webs / no skins): take the root below its maximum, where the
        # skins carry the bending (the thin-web branch)
        peak = minimize_scalar(lambda x: -torsion(x), bounds=(1e-9 * x_max, (1.0 - 1e-9) * x_max),
                               method="bounded", options={"xatol": 1e-12 * x_max}).x
        lo, hi = 1e-9 * x_max, peak
        if torsion(hi) < 0:
            raise ModelError(f"a box {w[k]:.3g} m x {h[k]:.3g} m cannot have EI = {EI[k]:.4g} N m^2 with "
                             f"GJ = {GJ[k]:.4g} N m^2 (change depth_tc or the spar positions)",
                             key="structure.GJ_ratio")
        t_w[k] = brentq(torsion, lo, hi, xtol=1e-14, rtol=1e-13)
        t_s[k] = skin(t_w[k])
    return t_s, t_w


@dataclass(frozen=True, eq=False)
class WingBoxMesh:
    """A shell mesh of the wing box and what trimopt needs of it.

    Attributes
    ----------
    nodes_g : (N, 3) [m]
        Node coordinates (node ``i`` is CalculiX node ``i + 1``).
    elements : (n_e, 4 or 8) int
        Node indices (0-based) of every element, CalculiX order.
    element_set : (n_e,) int
        Section of every element (index into ``thickness``).
    set_names : tuple of str
        Name of every section (``SKIN_B03``, ``SPAR_B03``, ``RIBS``).
    thickness : (n_sets,) [m]
    load_nodes : (m,) int
        Node index of every structural point: nodes on each rib's chord line at the chord fractions
        ``point_xc``, tied to the rib's front and rear spar mid-depth nodes by ``*EQUATION`` (module
        docstring); they carry no element.
    point_nodes : (m,) int
        Rib of every structural point (0 = root).
    root_nodes : (k,) int
        Clamped nodes (the root rib).
    ties : (m, 3) int and tie_weights (m,)
        ``(point node, front spar node, rear spar node)`` and ``s``:
        ``u_point = (1 − s) u_front + s u_rear``.
    t_skin, t_spar : (n_bays,) [m]
        The matched thicknesses.
    EI, GJ : (n_bays,) [N m^2]
        The beam's stiffness they match.
    design : WingBoxDesign
    """

    nodes_g: np.ndarray
    elements: np.ndarray
    element_set: np.ndarray
    set_names: tuple
    thickness: np.ndarray
    load_nodes: np.ndarray
    point_nodes: np.ndarray
    root_nodes: np.ndarray
    ties: np.ndarray
    tie_weights: np.ndarray
    t_skin: np.ndarray
    t_spar: np.ndarray
    EI: np.ndarray
    GJ: np.ndarray
    design: WingBoxDesign

    @property
    def points_g(self) -> np.ndarray:
        """Structural points (m, 3) [m]."""
        return self.nodes_g[self.load_nodes]

    def deck(self) -> str:
        """The CalculiX model (mesh, sections, material, root clamp, ``NLOAD`` node set); no step."""
        d = self.design
        out = ["** trimopt wing box: skins, spars, ribs as shells (trimopt.external.wingbox)", "*NODE, NSET=NALL"]
        ids = np.arange(1, self.nodes_g.shape[0] + 1)
        out += [f"{i:d}, {x:.9e}, {y:.9e}, {z:.9e}" for i, (x, y, z) in zip(ids, self.nodes_g)]
        for k, name in enumerate(self.set_names):
            sel = np.flatnonzero(self.element_set == k)
            if not sel.size:
                continue
            out.append(f"*ELEMENT, TYPE={d.element}, ELSET={name}")
            conn = self.elements[sel] + 1
            out += [f"{e + 1:d}, " + ", ".join(str(int(n)) for n in row) for e, row in zip(sel, conn)]
        out += _nset("NROOT", self.root_nodes + 1) + _nset("NLOAD", self.load_nodes + 1)
        out.append("** structural points on the rib chord lines: u = (1 - s) u_front_spar + s u_rear_spar")
        out.append("*EQUATION")
        for (p, f, r), w in zip(self.ties + 1, self.tie_weights):
            for dof in (1, 2, 3):
                out += ["3", f"{p:d}, {dof:d}, 1.0, {f:d}, {dof:d}, {-(1.0 - w):.10e}, {r:d}, {dof:d}, {-w:.10e}"]
        out += ["*MATERIAL, NAME=AL", "*ELASTIC", f"{d.E:.9e}, {d.nu:.6f}"]
        for k, name in enumerate(self.set_names):
            if np.any(self.element_set == k):
                out += [f"*SHELL SECTION, ELSET={name}, MATERIAL=AL", f"{self.thickness[k]:.9e}"]
        out += ["*BOUNDARY", "NROOT, 1, 6"]
        return "\n".join(out) + "\n"

    def write(self, path) -> Path:
        """Write :meth:`deck` to ``path``; returns it."""
        path = Path(path)
        path.write_text(self.deck())
        return path


def _nset(name, ids):
    ids = np.asarray(ids, int)
    rows = [", ".join(str(int(i)) for i in ids[k:k + 12]) for k in range(0, ids.size, 12)]
    return [f"*NSET, NSET={name}"] + rows


def _sections_at(surface, y):
    """Leading edge (k, 3), chord (k,), twist (k,) [rad] of ``surface`` at span positions ``y`` (k,)."""
    le = np.array([np.asarray(s.le, float) for s in surface.sections])
    chords = np.array([float(s.chord) for s in surface.sections])
    twist = np.array([float(s.twist) for s in surface.sections])
    y = np.asarray(y, float)
    return (np.stack([np.interp(y, le[:, 1], le[:, j]) for j in range(3)], axis=1),
            np.interp(y, le[:, 1], chords), np.interp(y, le[:, 1], twist))


def wing_box_mesh(beam, surface, design: WingBoxDesign | None = None, axis_xc: float | None = None,
                  point_xc=(0.0, 0.38, 1.0)) -> WingBoxMesh:
    """Mesh the shell box of ``surface`` matched to ``beam`` (a :class:`~trimopt.structure.beam.BeamModel`).

    Parameters
    ----------
    beam : BeamModel
        The ``[structure]`` beam of the surface (its nodes give the ribs, its EI_flap/GJ per element
        the target stiffness of each bay).
    surface : LiftingSurface
        The elastic surface (starboard sections, root first).
    design : WingBoxDesign, optional
    axis_xc : float, optional
        Chord fraction of the beam axis (``[structure] elastic_axis_xc``); each rib's chord line is
        placed through its beam node at that fraction. Default: the fraction at which the node lies on
        the surface's interpolated chord line.
    point_xc : sequence of float
        Chord fractions of the structural points of every rib (``[structure] point_xc``, the beam's).

    Returns
    -------
    WingBoxMesh
    """
    try:
        import gmsh  # optional dependency (extra "calculix"): only the mesher needs it
    except (ImportError, OSError) as err:
        raise ModelError(f"the wing-box mesher needs gmsh (pip install gmsh; {err})", key="calculix") from err

    d = design or WingBoxDesign()
    spec = beam.spec
    y_rib = np.asarray(spec.nodes_g, float)[:, 1]
    n_rib = y_rib.size
    le, c, tw = _sections_at(surface, y_rib)
    dvec = np.stack([np.cos(tw), np.zeros_like(tw), -np.sin(tw)], axis=1)
    nvec = np.stack([np.sin(tw), np.zeros_like(tw), np.cos(tw)], axis=1)
    # each rib's chord line through the beam node (as the beam's rib points): the node sits at the
    # chord fraction xc_axis of it (the beam joins the stations' axis points by straight lines)
    nodes_b = np.asarray(spec.nodes_g, float)
    xc_axis = (np.einsum("ij,ij->i", nodes_b - le, dvec) / c if axis_xc is None
               else np.full(n_rib, float(axis_xc)))
    le = nodes_b - (xc_axis * c)[:, None] * dvec
    # box dimensions normal to the beam axis, per bay (mean of its two ribs)
    axis = np.diff(np.asarray(spec.nodes_g, float), axis=0)
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    c_bay, d_bay, n_bay = 0.5 * (c[1:] + c[:-1]), 0.5 * (dvec[1:] + dvec[:-1]), 0.5 * (nvec[1:] + nvec[:-1])
    width = (d.rear_spar_xc - d.front_spar_xc) * c_bay * np.linalg.norm(np.cross(d_bay, axis), axis=1)
    depth = d.depth_tc * c_bay * np.linalg.norm(np.cross(n_bay, axis), axis=1)
    EI, GJ = np.asarray(spec.EI_flap, float), np.asarray(spec.GJ, float)
    t_s, t_w = box_thicknesses(EI, GJ, width, depth, d.E, d.G)

    # corners per rib: front-top, rear-top, rear-bottom, front-bottom
    half = 0.5 * d.depth_tc * c
    corners = np.empty((n_rib, 4, 3))
    for j, (xc, zs) in enumerate(((d.front_spar_xc, 1), (d.rear_spar_xc, 1), (d.rear_spar_xc, -1),
                                  (d.front_spar_xc, -1))):
        corners[:, j] = le + (xc * c)[:, None] * dvec + (zs * half)[:, None] * nvec

    _gmsh_initialize(gmsh)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("wingbox")
        geo = gmsh.model.geo
        pt = np.array([[geo.addPoint(*corners[i, j]) for j in range(4)] for i in range(n_rib)])
        n_edge = (d.n_chord, d.n_depth, d.n_chord, d.n_depth)  # top, rear spar, bottom, front spar
        rib_lines = np.array([[geo.addLine(pt[i, j], pt[i, (j + 1) % 4]) for j in range(4)] for i in range(n_rib)])
        span_lines = np.array([[geo.addLine(pt[i, j], pt[i + 1, j]) for j in range(4)] for i in range(n_rib - 1)])
        surfaces = []  # (tag, kind, bay)
        for i in range(n_rib):
            loop = geo.addCurveLoop(rib_lines[i].tolist())
            surfaces.append((geo.addPlaneSurface([loop]), "rib", i))
        for i in range(n_rib - 1):
            for j in range(4):  # panel between corner j and j+1 of ribs i, i+1
                loop = geo.addCurveLoop([int(rib_lines[i, j]), int(span_lines[i, (j + 1) % 4]),
                                         -int(rib_lines[i + 1, j]), -int(span_lines[i, j])])
                surfaces.append((geo.addSurfaceFilling([loop]), "skin" if j in (0, 2) else "spar", i))
        geo.synchronize()
        mesh = gmsh.model.mesh
        for i in range(n_rib):
            for j in range(4):
                mesh.setTransfiniteCurve(int(rib_lines[i, j]), n_edge[j] + 1)
        for line in span_lines.ravel():
            mesh.setTransfiniteCurve(int(line), d.n_bay + 1)
        for tag, _, _ in surfaces:
            mesh.setTransfiniteSurface(tag)
            mesh.setRecombine(2, tag)
        mesh.generate(2)
        if d.element == "S8R":
            gmsh.option.setNumber("Mesh.SecondOrderIncomplete", 1)
            mesh.setOrder(2)
        tags, xyz, _ = mesh.getNodes()
        index = np.full(int(tags.max()) + 1, -1, dtype=int)
        index[tags.astype(int)] = np.arange(tags.size)
        nodes = xyz.reshape(-1, 3)
        etype = _GMSH_QUAD[d.element]
        elements, kinds = [], []
        for tag, kind, bay in surfaces:
            types, _, conn = mesh.getElements(2, tag)
            types = list(types)
            if etype not in types:
                raise ModelError(f"gmsh did not produce {d.element} quads", key="calculix.element")
            e = index[np.asarray(conn[types.index(etype)], int).reshape(-1, 4 if etype == 3 else 8)]
            elements.append(e)
            kinds.append(np.full(e.shape[0], (0 if kind == "rib" else (1 if kind == "skin" else 2)) * 10000 + bay))
    finally:
        gmsh.finalize()
    elements = np.concatenate(elements)
    kinds = np.concatenate(kinds)
    # drop nodes gmsh keeps unused (geometry points are all used; keep the general case)
    used = np.unique(elements)
    remap = np.full(nodes.shape[0], -1, dtype=int)
    remap[used] = np.arange(used.size)
    nodes, elements = nodes[used], remap[elements]
    # sections: one per bay for skins and spars, one for all ribs
    n_bays = n_rib - 1
    names = ["RIBS"] + [f"SKIN_B{k:02d}" for k in range(n_bays)] + [f"SPAR_B{k:02d}" for k in range(n_bays)]
    thickness = np.concatenate([[d.rib_thickness], t_s, t_w])
    kind, bay = kinds // 10000, kinds % 10000
    element_set = np.where(kind == 0, 0, np.where(kind == 1, 1 + bay, 1 + n_bays + bay))

    # structural points: nodes on the rib chord lines at point_xc, tied to the spars' mid-depth nodes
    mid_front = 0.5 * (corners[:, 0] + corners[:, 3])
    mid_rear = 0.5 * (corners[:, 1] + corners[:, 2])
    targets = np.stack([mid_front, mid_rear], axis=1).reshape(-1, 3)
    dist = np.linalg.norm(nodes[None, :, :] - targets[:, None, :], axis=2)
    spar_nodes = np.argmin(dist, axis=1)
    scale = float(np.ptp(corners.reshape(-1, 3), axis=0).max())
    if np.any(dist[np.arange(targets.shape[0]), spar_nodes] > 1e-6 * scale):
        raise ModelError("the mesh has no node at a spar's mid-depth (n_depth as documented)",
                         key="calculix.n_depth")
    spar_nodes = spar_nodes.reshape(n_rib, 2)
    pxc = np.asarray(point_xc, float)
    s_w = (pxc - d.front_spar_xc) / (d.rear_spar_xc - d.front_spar_xc)  # (k,)
    pts = (mid_front[:, None, :] + s_w[None, :, None] * (mid_rear - mid_front)[:, None, :]).reshape(-1, 3)
    load_nodes = nodes.shape[0] + np.arange(pts.shape[0])
    ties = np.column_stack([load_nodes, np.repeat(spar_nodes[:, 0], pxc.size), np.repeat(spar_nodes[:, 1], pxc.size)])
    root = np.flatnonzero(np.abs(nodes[:, 1] - y_rib[0]) <= 1e-9 * scale)  # shell nodes of the root
    nodes = np.vstack([nodes, pts])
    return WingBoxMesh(nodes_g=nodes, elements=elements, element_set=element_set, set_names=tuple(names),
                       thickness=thickness, load_nodes=load_nodes,
                       point_nodes=np.repeat(np.arange(n_rib), pxc.size), root_nodes=root, ties=ties,
                       tie_weights=np.tile(s_w, n_rib), t_skin=t_s, t_spar=t_w, EI=EI, GJ=GJ, design=d)
