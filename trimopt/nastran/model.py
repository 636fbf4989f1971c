"""trimopt's own frozen description of a SOL 144 deck (filled by :mod:`trimopt.nastran.read`).

Everything is in the deck's (consistent) units and the basic coordinate system of the deck
(Nastran: x aft, z up for an aircraft modelled the usual way — the same as trimopt's geometry axes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from trimopt.structure.frame import FrameSpec


@dataclass(frozen=True, eq=False)
class Frame:
    """A rectangular coordinate system: ``origin`` (3,) and ``axes`` (3, 3), columns = unit x, y, z in basic."""

    cid: int
    origin: np.ndarray
    axes: np.ndarray

    def to_local(self, p) -> np.ndarray:
        """Coordinates in this frame of basic points ``p`` (..., 3)."""
        return (np.asarray(p, float) - self.origin) @ self.axes


@dataclass(frozen=True, eq=False)
class AeroPanel:
    """A CAERO1 panel: box corners ``(n_span, n_chord, 4, 3)`` ``[LE_a, LE_b, TE_b, TE_a]`` (basic) and ids."""

    eid: int
    box_ids: np.ndarray  # (n_span, n_chord), chordwise fastest as Nastran numbers them
    corners: np.ndarray


@dataclass(frozen=True, eq=False)
class Spline:
    """SPLINE1 (``kind='SPLINE1'``, surface spline) or SPLINE2 (``'SPLINE2'``, beam spline) of boxes to grids."""

    eid: int
    kind: str
    caero: int
    box_ids: np.ndarray
    grid_ids: np.ndarray
    dz: float = 0.0
    dtor: float = 1.0
    frame: Frame | None = None
    dthx: float = -1.0
    dthy: float = -1.0


@dataclass(frozen=True, eq=False)
class ControlSurface:
    """AESURF: boxes rotating about the y axis of ``frame`` (positive: right-hand rule about +y).

    Attributes
    ----------
    aid : int
        AESURF id.
    label : str
    frame : Frame
        CID1: its y axis is the hinge line (deflection and hinge moment positive by the right-hand rule
        about +y, through its origin).
    box_ids : (n,) int
        ALID1's boxes.
    effectiveness : float
        EFF.
    limits : (2,) float
        PLLIM, PULIM [rad].
    frame2, box_ids2 : Frame and (m,) int, or None
        CID2 / ALID2: a second component with its own hinge line.
    crefc, crefs : float
        CREFC [length] and CREFS [length²]: the reference chord and area of the hinge-moment coefficient
        ``CH = H / (q CREFS CREFC)`` (default 1.0, as Nastran).
    """

    aid: int
    label: str
    frame: Frame
    box_ids: np.ndarray
    effectiveness: float = 1.0
    limits: tuple = (-np.pi / 2, np.pi / 2)
    # a second surface (CID2/ALID2) with its own hinge frame
    frame2: Frame | None = None
    box_ids2: np.ndarray | None = None
    crefc: float = 1.0
    crefs: float = 1.0


@dataclass(frozen=True, eq=False)
class MonitorPoint:
    """MONPNT1 with its AECOMP (or AECOMPL) component: an integrated-load monitor point.

    Attributes
    ----------
    name : str
        MONPNT1 NAME (Nastran's MONITOR POINT NAME).
    label : str
    axes : tuple of int
        The AXES components, 1..6 (CX, CY, CZ, CMX, CMY, CMZ in the CD system).
    component : str
        The AECOMP / AECOMPL name.
    kind : {"structural", "aerodynamic"}
        ``structural``: an AECOMP of LISTTYPE SET1 (structural grids: the aerodynamic and inertial loads on
        those grids); ``aerodynamic``: of LISTTYPE CAERO or AELIST (the forces of those boxes).
    grid_ids : (n,) int
        The component's grids (structural), else empty.
    box_ids : (m,) int
        The component's boxes (aerodynamic), else empty.
    cp : int
        CP: the system of ``xyz``.
    xyz : (3,) float
        The point in CP [length].
    point : (3,) float
        The point in basic [length].
    frame : Frame
        CD: the axes of the integrated loads (its origin is not used: the moments are about ``point``).
    """

    name: str
    label: str
    axes: tuple
    component: str
    kind: str
    grid_ids: np.ndarray
    box_ids: np.ndarray
    cp: int
    xyz: np.ndarray
    point: np.ndarray
    frame: Frame


@dataclass(frozen=True, eq=False)
class GridForceMonitor:
    """MONPNT3: the grid point forces of some grids (and elements) summed at a point.

    Attributes
    ----------
    name, label : str
    axes : tuple of int
        The AXES components, 1..6 (CX, CY, CZ, CMX, CMY, CMZ in the CD system).
    grid_ids : (n,) int
        GRIDSET's grids (SET1).
    elem_ids : (m,) int
        ELEMSET's elements (SET1; empty when blank: no element forces).
    cp : int
    xyz : (3,) float
        The point in CP [length].
    point : (3,) float
        The point in basic [length].
    frame : Frame
        CD: the axes of the sums (moments about ``point``).
    xflag : str
        XFLAG: the grid point force types left out, ``S`` (SPC forces), ``M`` (MPC and rigid-element forces),
        ``A``/``L``/``P`` (applied loads: the aerodynamic and inertial loads of the trim), ``D`` (DMIG: none here).
    """

    name: str
    label: str
    axes: tuple
    grid_ids: np.ndarray
    elem_ids: np.ndarray
    cp: int
    xyz: np.ndarray
    point: np.ndarray
    frame: Frame
    xflag: str = ""


@dataclass(frozen=True, eq=False)
class DisplacementMonitor:
    """MONDSP1: the displacement of a point interpolated from the grids of an AECOMP (structural).

    Attributes
    ----------
    name, label : str
    axes : tuple of int
        The AXES components, 1..6 (T1, T2, T3, R1, R2, R3 in the CD system).
    component : str
        The AECOMP / AECOMPL name (LISTTYPE SET1).
    grid_ids : (n,) int
        Its grids (the RBE3's independent grids).
    inddof : tuple of int
        INDDOF: the independent grids' components used, 1..6 (default 123).
    cp : int
    xyz, point : (3,) float
        The point in CP and in basic [length].
    frame : Frame
        CD: the axes of the displacement.
    """

    name: str
    label: str
    axes: tuple
    component: str
    grid_ids: np.ndarray
    inddof: tuple
    cp: int
    xyz: np.ndarray
    point: np.ndarray
    frame: Frame


@dataclass(frozen=True, eq=False)
class ControlLink:
    """AELINK: the deflection of the AESURF ``dependent`` is ``Σ c_i u_i`` of its independent labels (MSC QRG,
    AELINK: ``u_D = Σ C_i u_Ii``).

    Attributes
    ----------
    sid : int
        0 for ``ALWAYS`` (every TRIM), else the id of the TRIM it belongs to.
    dependent : str
        An AESURF label.
    terms : tuple of (str, float)
        ``(label, coefficient)``: AESURF, AEPARM or AESTAT motion labels (LABLi, Ci).
    """

    sid: int
    dependent: str
    terms: tuple


@dataclass(frozen=True, eq=False)
class TrimCard:
    """TRIM: Mach, dynamic pressure and the prescribed labels ``{label: value}`` (accelerations in g units)."""

    tid: int
    mach: float
    q: float
    fixed: dict
    aeqr: float = 1.0


@dataclass(frozen=True, eq=False)
class Subcase:
    """A case-control SUBCASE: its TRIM id, LABEL and the aerodynamic symmetry keys it selects.

    Attributes
    ----------
    sid : int
    trim : int or None
        The TRIM it selects (None: none).
    label : str
    aesymxz, aesymxy : str or None
        Case-control ``AESYMXZ`` / ``AESYMXY`` (``SYMMETRIC``, ``ASYMMETRIC``, ``ANTISYMMETRIC``; global or
        in the subcase), None if absent (then AEROS SYMXZ / SYMXY apply). When present they override AEROS,
        as in Nastran; :func:`trimopt.nastran.case.subcase_model` resolves and checks them.
    spc, suport1 : int or None
        The case-control SPC and SUPORT1 set ids it selects (global or in the subcase; None: none).
    spc_dofs, suport_dofs : (s,) int and (r,) int, or None
        Its constrained dofs (GRID PS and the SPC set) and its r-set (every SUPORT and the SUPORT1 set),
        as ``6 node index + component``; None: those of :attr:`NastranModel.frame`.
        :func:`trimopt.nastran.case.subcase_model` puts them into the frame the subcase is analysed with.
    diverg : int or None
        The case-control DIVERG it selects (a divergence analysis: :attr:`NastranModel.divergs`), None: none.
    """

    sid: int
    trim: int | None
    label: str = ""
    aesymxz: str | None = None
    aesymxy: str | None = None
    spc: int | None = None
    suport1: int | None = None
    spc_dofs: np.ndarray | None = None
    suport_dofs: np.ndarray | None = None
    diverg: int | None = None


@dataclass(frozen=True, eq=False)
class AeroReference:
    """AEROS: reference chord, span, area, the RCSID frame (derivative axes) and symmetry flags.

    ``symxz`` / ``symxy`` are the AEROS fields as read (SYMXZ = 1 symmetric half model, 0 none); a
    subcase's case-control AESYMXZ / AESYMXY replaces them (:func:`trimopt.nastran.case.subcase_model`).
    """

    acsid: Frame
    rcsid: Frame
    cref: float
    bref: float
    sref: float
    symxz: int = 0
    symxy: int = 0


@dataclass(frozen=True, eq=False)
class NastranModel:
    """A SOL 144 deck as trimopt needs it (all frozen; arrays in basic coordinates).

    Attributes
    ----------
    source : str
        The deck's path (named in every ModelError).
    frame : FrameSpec
        Structure (GRID, CBAR/CBEAM/CROD, CONM2, RBAR/RBE2, SPC, SUPORT, WTMASS) with the constraints of the
        first subcase (SPC, SUPORT + SUPORT1); each subcase's own are in :attr:`Subcase.spc_dofs` and
        :attr:`Subcase.suport_dofs`.
    panels : tuple of AeroPanel
        CAERO1 panels in increasing id order (the j-set order of Nastran).
    splines : tuple of Spline
    controls : tuple of ControlSurface
    aestat : tuple of str
        AESTAT labels.
    trims : dict int -> TrimCard
    subcases : dict int -> Subcase
    aero : AeroReference
    w2gj : (n_boxes,) or None
        DMI W2GJ (column 1): initial incidence of every box [rad].
    fa2j : (n_boxes,) or None
        DMI FA2J: initial pressure coefficients (Nastran: force per q per unit area, applied as given).
    wkk : (2 n_boxes,) or None
        Diagonal of DMI WKK (force correction factors on the box force and moment).
    aunits : float
        PARAM AUNITS (accelerations in g: value / AUNITS).
    grdpnt : int
        PARAM GRDPNT (-1 if absent).
    monitor_points : tuple of MonitorPoint
        MONPNT1 cards with their AECOMP components (in name order).
    grid_force_monitors : tuple of GridForceMonitor
        MONPNT3 cards (in name order).
    displacement_monitors : tuple of DisplacementMonitor
        Structural MONDSP1 cards (in name order).
    divergs : dict int -> (int, tuple of float)
        DIVERG cards: ``{sid: (NROOT, Mach numbers)}`` (the divergence analysis ``trimopt divergence`` runs for a
        subcase that selects one).
    aeconfig : str
        Case-control AECONFIG (default ``AEROSG2D``, Nastran's): the name of the whole-vehicle monitor points.
    warnings : tuple of str
        Cards that are present but ignored (each names the card and its id).
    aeparm : tuple of str
        AEPARM labels: user trim variables (general controls), in id order.
    aelinks : tuple of ControlLink
        AELINK cards (``ALWAYS`` and TRIM-specific; :func:`trimopt.nastran.case.subcase_model` keeps those of the
        subcase's TRIM).
    mass_only : tuple of str
        Element cards read for their mass only (CQUAD4/CTRIA3 shells: their stiffness is not modelled), e.g.
        ``("CQUAD4 1", "2592 CQUAD4")`` (the first card, a count); empty when every element's stiffness is in
        :attr:`frame`. Such a model trims rigid only (AEQR = 0), through geometric rigid-body modes.
    """

    source: str
    frame: FrameSpec
    panels: tuple
    splines: tuple
    controls: tuple
    aestat: tuple
    trims: dict
    subcases: dict
    aero: AeroReference
    w2gj: np.ndarray | None = None
    fa2j: np.ndarray | None = None
    wkk: np.ndarray | None = None
    aunits: float = 1.0
    grdpnt: int = -1
    title: str = ""
    warnings: tuple = field(default_factory=tuple)
    monitor_points: tuple = field(default_factory=tuple)
    aeconfig: str = "AEROSG2D"
    grid_force_monitors: tuple = field(default_factory=tuple)
    displacement_monitors: tuple = field(default_factory=tuple)
    divergs: dict = field(default_factory=dict)
    aeparm: tuple = field(default_factory=tuple)
    aelinks: tuple = field(default_factory=tuple)
    mass_only: tuple = field(default_factory=tuple)

    @property
    def box_ids(self) -> np.ndarray:
        """All box ids in the j-set order (panels in id order, chordwise fastest)."""
        return np.concatenate([p.box_ids.ravel() for p in self.panels])

    @property
    def control_labels(self) -> tuple:
        return tuple(c.label for c in self.controls)
