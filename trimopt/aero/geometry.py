"""Lifting-surface geometry: plain dataclasses in SI units, radians, geometry axes.

Geometry axes (``_g``) are x aft, y starboard, z up (as AVL, see :mod:`trimopt.frames`).

Conventions
-----------
* A :class:`LiftingSurface` is a list of :class:`Section` objects that march *outboard* (for a
  wing: root to tip, increasing y; for a fin: bottom to top, increasing z), or around a closed ring
  (a nacelle or duct: the last section repeats the first). Dihedral and sweep come
  from the section leading-edge positions; between sections everything is interpolated linearly in
  the spanwise coordinate ``eta`` (arc length of the leading edge projected on the y–z plane,
  0 at the first section, 1 at the last).
* **Twist** ``Section.twist`` [rad] is a rotation of the chord line about an axis through the
  section's *leading edge*, by the right-hand rule about the axis pointing in the section-marching
  direction. ``LiftingSurface.incidence_axis`` chooses that axis: ``"y"`` (default) +-y_g where the
  surface marches mainly in y (streamwise sections: wings, tails, even with dihedral), +-z_g where it
  marches mainly in z (fins); ``"strip"`` the interval's own spanwise axis in the y-z plane (AVL's
  convention: on a dihedral wing the chord turns about the dihedral line, and camber and incidence
  act in the plane of x_g and the strip normal). On a starboard wing positive twist is leading edge up.
* **Between sections** the surface is *ruled*: leading and trailing edges are straight lines between
  the sections' leading and trailing edges (a CAD/OpenVSP loft), so the chord vector, not the twist
  angle, is interpolated linearly; the incidence of a station is the angle of that chord vector,
  ``atan2(sum w_k c_k sin t_k, sum w_k c_k cos t_k)`` (chord-weighted, as AVL's ``AINC``). Camber
  slopes and ``claf`` are interpolated chord-weighted too.
* ``LiftingSurface.twist`` chooses how the incidence enters the lattice: ``"geometric"`` (default)
  builds it into the panel geometry (exact for large angles; the deformed elastic lattice);
  ``"normals"`` keeps the panels on the untwisted surface and turns only the normals (AVL's
  linearised model: abutting surfaces stay joined at a wing-body junction). Camber is by normals
  only in both.
* **Controls** (:class:`ControlSurface`) deflect the part of the chord aft of ``hinge_xc`` over the
  span range ``eta_start .. eta_end`` (fractions of the surface's ``eta``, a strip belongs to the
  control when its mid-span ``eta`` lies inside the range). A positive deflection is a right-hand
  rotation about the hinge line pointing in the section-marching direction: trailing edge *down*
  on a starboard wing or tail; on a fin (an unmirrored surface hinged mainly along z) trailing edge to
  *port*, the classical rudder convention (CY > 0, Cn < 0). A mirrored twin fin needs
  ``gain = -1, mirror_gain = -1`` for a classical rudder pair.
  On the mirrored half the deflection is ``mirror_gain * gain * delta`` in the mirror-image sense
  (``mirror_gain = +1``: symmetric, elevator/flap; ``-1``: antisymmetric, aileron).
* **All-moving surface** (:class:`AllMoving`): the whole surface (both halves) rotates about an axis
  parallel to y_g through ``(hinge_x, *, hinge_z)`` by the input (``eta``); positive is leading edge up
  (right-hand rotation about +y_g), so a positive ``eta`` raises the tail lift.
* **Profile drag** of a strip: ``cd = cd0 + cd2 * cl**2`` per unit strip area, with the strip's
  sectional lift coefficient ``cl = 2 Gamma_strip / (V c)``; the force acts along the local free
  stream at the strip's area-weighted quarter-chord centre.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from trimopt.aero.spacing import check_spacing
from trimopt.aircraft import Reference  # noqa: F401  (the one reference type; re-exported)
from trimopt.errors import ModelError

SPACINGS = ("uniform", "cosine")
TWIST_MODES = ("geometric", "normals")
INCIDENCE_AXES = ("y", "strip")


def _finite(value, name, file, key):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"{name} must be finite, got {value!r}", file=file, key=key)
    return arr


def _as_float(value, name, file, key) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError) as err:
        raise ModelError(f"{name} must be a number, got {value!r}", file=file, key=key) from err
    if not math.isfinite(out):
        raise ModelError(f"{name} must be finite, got {value!r}", file=file, key=key)
    return out


# --------------------------------------------------------------------------------------------
# camber lines
# --------------------------------------------------------------------------------------------
def _parse_naca4(code: str, file=None, key=None) -> tuple[float, float]:
    code = str(code).strip()
    if len(code) != 4 or not code.isdigit():
        raise ModelError(f"NACA 4-digit code expected (e.g. '2412'), got {code!r}", file=file, key=key)
    m = int(code[0]) / 100.0
    p = int(code[1]) / 10.0
    if m > 0.0 and p == 0.0:
        raise ModelError(f"NACA {code}: camber without a camber position", file=file, key=key)
    if int(code[2:]) == 0:
        raise ModelError(f"NACA {code}: zero thickness", file=file, key=key)
    return m, p


def naca4_camber(code: str, x_c):
    """Mean (camber) line of a NACA 4-digit aerofoil.

    Parameters
    ----------
    code : str
        Four digits ``"MPTT"``: maximum camber M % chord at P/10 chord (thickness is ignored).
    x_c : array_like
        Chordwise stations x/c in [0, 1].

    Returns
    -------
    numpy.ndarray
        z/c of the mean line at ``x_c`` (same shape).
    """
    m, p = _parse_naca4(code)
    x = np.clip(np.asarray(x_c, dtype=float), 0.0, 1.0)
    if m == 0.0:
        return np.zeros_like(x)
    fore = m / p**2 * (2.0 * p * x - x**2)
    aft = m / (1.0 - p) ** 2 * ((1.0 - 2.0 * p) + 2.0 * p * x - x**2)
    return np.where(x < p, fore, aft)


def naca4_camber_slope(code: str, x_c):
    """Slope d(z/c)/d(x/c) of the NACA 4-digit mean line at ``x_c`` (array_like in [0, 1])."""
    m, p = _parse_naca4(code)
    x = np.clip(np.asarray(x_c, dtype=float), 0.0, 1.0)
    if m == 0.0:
        return np.zeros_like(x)
    fore = 2.0 * m / p**2 * (p - x)
    aft = 2.0 * m / (1.0 - p) ** 2 * (p - x)
    return np.where(x < p, fore, aft)


# --------------------------------------------------------------------------------------------
# dataclasses
# --------------------------------------------------------------------------------------------
def validate_reference(reference, file=None, key: str = "reference"):
    """Check a :class:`trimopt.aircraft.Reference` (``S, cbar, b > 0``, finite ``point_g`` (3,)).

    Raises
    ------
    ModelError
        Naming ``key.S`` / ``key.cbar`` / ``key.b`` / ``key.point_g``.
    """
    for name in ("S", "cbar", "b"):
        v = _as_float(getattr(reference, name, None), name, file, f"{key}.{name}")
        if v <= 0.0:
            raise ModelError(f"{name} must be positive, got {v}", file=file, key=f"{key}.{name}")
    pt = _finite(getattr(reference, "point_g", None), "point_g", file, f"{key}.point_g")
    if pt.shape != (3,):
        raise ModelError("point_g must have three components", file=file, key=f"{key}.point_g")
    return reference


@dataclass(frozen=True, eq=False)
class Section:
    """One spanwise station of a lifting surface.

    Attributes
    ----------
    le : (3,) array
        Leading-edge point in geometry axes [m].
    chord : float
        Chord length [m], > 0.
    twist : float
        Incidence [rad] about the y_g (or z_g, for fins) axis through the leading edge (right-hand
        rule about the section-marching direction; leading edge up on a starboard wing).
    camber : None, str or (k, 2) or (k, 3) array
        ``None`` (flat), a NACA 4-digit code ``"2412"``, or a mean line as columns ``(x/c, z/c)``
        with x/c increasing from 0 to 1 (slopes by differences), or ``(x/c, z/c, dz/dx)`` (slopes
        interpolated by an Akima spline, AVL's camber lines of airfoil coordinates).
    claf : float
        Section lift-slope factor ``(dcl/dalpha) / 2 pi`` (AVL's ``CLAF``): the chordwise control
        points move to ``1/4 + claf/2`` of their panel, in (0, 2).
    """

    le: Sequence[float]
    chord: float
    twist: float = 0.0
    camber: object = None
    claf: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "le", np.asarray(self.le, dtype=float))
        if isinstance(self.camber, (list, tuple, np.ndarray)):
            object.__setattr__(self, "camber", np.asarray(self.camber, dtype=float))
        self.validate()

    def validate(self, file=None, key: str = "section"):
        """Raise :class:`ModelError` (naming ``key``) for a bad value."""
        le = _finite(self.le, "le", file, f"{key}.le")
        if le.shape != (3,):
            raise ModelError(f"le must be [x, y, z], got {self.le!r}", file=file, key=f"{key}.le")
        c = _as_float(self.chord, "chord", file, f"{key}.chord")
        if c <= 0.0:
            raise ModelError(f"chord must be positive, got {c}", file=file, key=f"{key}.chord")
        _as_float(self.twist, "twist", file, f"{key}.twist")
        claf = _as_float(self.claf, "claf", file, f"{key}.claf")
        if not 0.0 < claf < 2.0:
            raise ModelError(f"claf must lie in (0, 2), got {claf}", file=file, key=f"{key}.claf")
        cam = self.camber
        if cam is None:
            return
        if isinstance(cam, str):
            _parse_naca4(cam, file=file, key=f"{key}.naca")
            return
        arr = np.asarray(cam, dtype=float)
        if arr.ndim != 2 or arr.shape[1] not in (2, 3) or arr.shape[0] < 2:
            raise ModelError("camber line must be a (k >= 2, 2) table of x/c, z/c (or (k, 3) with dz/dx)", file=file,
                             key=f"{key}.camber")
        _finite(arr, "camber", file, f"{key}.camber")
        if np.any(np.diff(arr[:, 0]) <= 0.0) or arr[0, 0] < 0.0 or arr[-1, 0] > 1.0:
            raise ModelError("camber x/c must increase strictly within [0, 1]", file=file, key=f"{key}.camber")

    def camber_slope(self, x_c):
        """Camber-line slope d(z/c)/d(x/c) at chord fractions ``x_c`` (array_like)."""
        x = np.asarray(x_c, dtype=float)
        if self.camber is None:
            return np.zeros_like(x)
        if isinstance(self.camber, str):
            return naca4_camber_slope(self.camber, x)
        tab = np.asarray(self.camber, dtype=float)
        if tab.shape[1] == 3:  # tabulated slopes (AVL's airfoil camber lines): Akima spline, as AVL
            from scipy.interpolate import Akima1DInterpolator  # ~0.3 s to import: only for camber tables

            return Akima1DInterpolator(tab[:, 0], tab[:, 2])(np.clip(x, tab[0, 0], tab[-1, 0]))
        slope = np.gradient(tab[:, 1], tab[:, 0])
        return np.interp(x, tab[:, 0], slope)


@dataclass(frozen=True)
class ControlSurface:
    """A control surface on a lifting surface (trailing-edge flap, leading-edge slat or whole chord).

    Attributes
    ----------
    name : str
        Name of the control input (``"elevator"``, ``"aileron"``, ``"rudder"`` …). Controls with the
        same name on several surfaces are driven by one input.
    hinge_xc : float
        Hinge position as a chord fraction. Trailing-edge control (``leading_edge = False``): the
        chord aft of it deflects, in [0, 1) (0: the whole chord turns about the leading edge).
        Leading-edge control: the chord ahead of it deflects, in (0, 1].
    eta_start, eta_end : float
        Span range as fractions of the surface's spanwise coordinate, 0 <= start < end <= 1.
    gain : float
        Deflection per unit input [-].
    mirror_gain : float
        Sign on the mirrored half: +1 symmetric (elevator, flap), -1 antisymmetric (aileron).
    leading_edge : bool
        Leading-edge control (slat/droop nose): the chord ahead of the hinge turns, in the same sense
        (a positive deflection turns the nose up on a starboard wing).
    hinge_vector : None or (3,) array
        Rotation axis in geometry axes (its sign sets the positive sense, right-hand rule), as AVL's
        ``XYZhvec``; ``None``: along the hinge line in the section-marching direction.
    """

    name: str
    hinge_xc: float
    eta_start: float = 0.0
    eta_end: float = 1.0
    gain: float = 1.0
    mirror_gain: float = 1.0
    leading_edge: bool = False
    hinge_vector: object = None

    def __post_init__(self):
        self.validate(key=f"control '{self.name}'")

    def validate(self, file=None, key: str = "control"):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ModelError(f"control name must be an identifier, got {self.name!r}", file=file, key=f"{key}.name")
        h = _as_float(self.hinge_xc, "hinge_xc", file, f"{key}.hinge_xc")
        if self.leading_edge and not 0.0 < h <= 1.0:
            raise ModelError(f"hinge_xc of a leading-edge control must lie in (0, 1], got {h}", file=file,
                             key=f"{key}.hinge_xc")
        if not self.leading_edge and not 0.0 <= h < 1.0:
            raise ModelError(f"hinge_xc must lie in [0, 1), got {h}", file=file, key=f"{key}.hinge_xc")
        if self.hinge_vector is not None:
            hv = _finite(self.hinge_vector, "hinge_vector", file, f"{key}.hinge_vector")
            if hv.shape != (3,) or not np.any(hv):
                raise ModelError("hinge_vector must be a non-zero [x, y, z]", file=file, key=f"{key}.hinge_vector")
        a = _as_float(self.eta_start, "span_start", file, f"{key}.span_start")
        b = _as_float(self.eta_end, "span_end", file, f"{key}.span_end")
        if not 0.0 <= a <= 1.0:
            raise ModelError(f"span_start must lie in [0, 1], got {a}", file=file, key=f"{key}.span_start")
        if not 0.0 <= b <= 1.0:
            raise ModelError(f"span_end must lie in [0, 1], got {b}", file=file, key=f"{key}.span_end")
        if b <= a:
            raise ModelError(f"span_end ({b}) must exceed span_start ({a})", file=file, key=f"{key}.span_end")
        _as_float(self.gain, "gain", file, f"{key}.gain")
        mg = _as_float(self.mirror_gain, "mirror_gain", file, f"{key}.mirror_gain")
        if mg not in (-1.0, 1.0):
            raise ModelError(f"mirror_gain must be +1 or -1, got {mg}", file=file, key=f"{key}.mirror_gain")


@dataclass(frozen=True)
class AllMoving:
    """All-moving surface: rotation of the whole surface about an axis parallel to y_g.

    Attributes
    ----------
    input : str
        Name of the input (``"eta"``); positive is leading edge up [rad].
    hinge_x : float
        x_g of the hinge axis [m].
    hinge_z : float or None
        z_g of the hinge axis [m]; ``None`` = z of the first section's leading edge.
    """

    input: str = "eta"
    hinge_x: float = 0.0
    hinge_z: float | None = None

    def __post_init__(self):
        self.validate(key="all_moving")

    def validate(self, file=None, key: str = "all_moving"):
        if not isinstance(self.input, str) or not self.input.isidentifier():
            raise ModelError(f"input must be an identifier, got {self.input!r}", file=file, key=f"{key}.input")
        _as_float(self.hinge_x, "hinge_x", file, f"{key}.hinge_x")
        if self.hinge_z is not None:
            _as_float(self.hinge_z, "hinge_z", file, f"{key}.hinge_z")


@dataclass(frozen=True, eq=False)
class LiftingSurface:
    """A lifting surface (wing, tail, fin) made of sections.

    Attributes
    ----------
    name : str
        Surface name.
    sections : list of Section
        At least two, marching outboard (see the module docstring).
    mirror : bool
        Add the mirror image about y = 0 (sections must then have y >= 0).
    n_chord, n_span : int
        Chordwise panels, and spanwise strips per side (over the whole surface, distributed
        by ``span_spacing`` in ``eta``; section breaks are not snapped to strip edges).
    chord_spacing : {'uniform', 'cosine'} or float
        Chordwise node distribution (a node is moved onto each control hinge; vortex at 1/4, control
        point at 1/4 + claf/2 of each panel), or AVL's ``Cspace`` in [-3, 3] (AVL's nodes, vortex and
        control-point fractions; no node moved onto hinges: a panel a hinge cuts deflects in proportion
        to its part aft of the hinge, as AVL). See :mod:`trimopt.aero.spacing`.
    span_spacing : {'uniform', 'cosine'} or float
        ``'cosine'`` on a mirrored surface is cosine over the full (two-sided) span, i.e. a sine
        distribution on this half, clustered at the tip; on an unmirrored surface it clusters
        at both ends. A number is AVL's ``Sspace`` over the whole surface, strip edges then moved onto
        the interior sections (AVL's rule).
    span_nodes : None or (edges (n_span+1,), stations (n_span,))
        Explicit strip edges and control (mid) stations in the spanwise coordinate 0 .. 1 (e.g. AVL's
        per-section ``Nspanwise Sspace``); overrides ``span_spacing``.
    twist : {'geometric', 'normals'}
        How section incidence enters the lattice (see the module docstring).
    load : bool
        False: the surface's loads are left out of the totals, the Trefftz plane and the panel forces
        (AVL's ``NOLOAD``: it still shapes the flow, e.g. a wind-tunnel wall or a ground board).
    profile_drag : {'freestream', 'local'}
        Where the strip polar ``cd(cl)`` acts: ``'freestream'`` (default): ``cl = 2 Gamma / (V c)``, along the
        free stream at the strip's area-weighted quarter-chord centre, not in CL/CY; ``'local'`` (AVL's
        CDCL, as its SFFORC): ``cl`` the strip's near-field force projected on ``v∞ × (0, n_z, −n_y)`` (the
        strip's span direction in the y-z plane) over ``q c w`` (chord at the control station × strip
        width); the force ``(ρ/2) c w cd |v| v`` along the local (rotating) flow ``v`` at the quarter chord
        of the control station, in all totals; with AVL's polars (``sources.avl.cdcl``) and their stall
        extensions where an imported model has them.
    wake : bool
        False: the surface sheds no wake (AVL's ``NOWAKE``): each strip's net circulation is zero (the
        flow-tangency condition of its trailing-edge panel is replaced by it), so it leaves no trailing
        vorticity (a fuselage side or a body modelled as a surface).
    sees_freestream : bool
        False: the surface's control points do not see the free stream and the rotation (AVL's ``NOALBE``:
        only the velocities the vortices induce, e.g. for an image or a wall); its loads still count.
    component : int or None
        AVL's COMPONENT index. Between surfaces of different components the induced velocities are
        smoothed by a finite vortex core (AVL's default: radius twice the sending strip's span
        width); ``None`` (default): no core towards or from this surface.
    incidence_axis : {'y', 'strip'}
        Axis of the incidence (and camber) rotation (see the module docstring).
    controls : list of ControlSurface
    all_moving : AllMoving or None
    cd0, cd2 : float
        Profile drag polar of the sections, ``cd = cd0 + cd2 cl^2`` (see module docstring).
    """

    name: str
    sections: list
    mirror: bool = True
    n_chord: int = 8
    n_span: int = 16
    chord_spacing: str = "uniform"
    span_spacing: str = "cosine"
    controls: list = field(default_factory=list)
    all_moving: AllMoving | None = None
    cd0: float = 0.0
    cd2: float = 0.0
    span_nodes: tuple[np.ndarray, np.ndarray] | None = None
    twist: str = "geometric"
    incidence_axis: str = "y"
    component: int | None = None
    load: bool = True
    sees_freestream: bool = True
    wake: bool = True
    profile_drag: str = "freestream"

    def __post_init__(self):
        object.__setattr__(self, "sections", list(self.sections))
        object.__setattr__(self, "controls", list(self.controls))
        if self.span_nodes is not None:
            try:
                edges, stations = self.span_nodes
                nodes = (np.asarray(edges, dtype=float), np.asarray(stations, dtype=float))
            except (TypeError, ValueError) as err:
                raise ModelError("span_nodes must be (edges, stations)", key=f"surface '{self.name}'.span_nodes") from err
            object.__setattr__(self, "span_nodes", nodes)
        self.validate(key=f"surface '{self.name}'")

    # -- derived geometry ------------------------------------------------------------------
    def section_eta(self) -> np.ndarray:
        """Spanwise coordinate of each section, 0 .. 1 (projected LE arc length), shape (k,)."""
        le = np.array([s.le for s in self.sections])
        seg = np.linalg.norm(np.diff(le[:, 1:], axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        return s / s[-1]

    def span_length(self) -> float:
        """Projected (y–z) length of the leading edge over this half [m]."""
        le = np.array([s.le for s in self.sections])
        return float(np.sum(np.linalg.norm(np.diff(le[:, 1:], axis=0), axis=1)))

    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs acting on this surface (controls, then the all-moving input)."""
        names = []
        for c in self.controls:
            if c.name not in names:
                names.append(c.name)
        if self.all_moving is not None and self.all_moving.input not in names:
            names.append(self.all_moving.input)
        return tuple(names)

    # -- validation -----------------------------------------------------------------------
    def validate(self, file=None, key: str = "surface"):
        """Raise :class:`ModelError` naming ``key`` + the dotted sub-key of the first bad value."""
        if not isinstance(self.name, str) or not self.name:
            raise ModelError("surface name must be a non-empty string", file=file, key=f"{key}.name")
        for attr in ("n_chord", "n_span"):
            v = getattr(self, attr)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ModelError(f"{attr} must be an integer >= 1, got {v!r}", file=file, key=f"{key}.{attr}")
        for attr in ("chord_spacing", "span_spacing"):
            check_spacing(getattr(self, attr), file=file, key=f"{key}.{attr}")
        if self.component is not None and (isinstance(self.component, bool)
                                           or not isinstance(self.component, (int, np.integer))):
            raise ModelError(f"component must be an integer, got {self.component!r}", file=file,
                             key=f"{key}.component")
        if self.profile_drag not in ("freestream", "local"):
            raise ModelError(f"profile_drag must be 'freestream' or 'local', got {self.profile_drag!r}", file=file,
                             key=f"{key}.profile_drag")
        for attr in ("load", "sees_freestream", "wake"):
            if not isinstance(getattr(self, attr), (bool, np.bool_)):
                raise ModelError(f"{attr} must be true or false, got {getattr(self, attr)!r}", file=file,
                                 key=f"{key}.{attr}")
        if self.twist not in TWIST_MODES:
            raise ModelError(f"twist must be one of {TWIST_MODES}, got {self.twist!r}", file=file, key=f"{key}.twist")
        if self.incidence_axis not in INCIDENCE_AXES:
            raise ModelError(f"incidence_axis must be one of {INCIDENCE_AXES}, got {self.incidence_axis!r}",
                             file=file, key=f"{key}.incidence_axis")
        if self.span_nodes is not None:
            edges, stations = self.span_nodes
            ok = (edges.shape == (self.n_span + 1,) and stations.shape == (self.n_span,)
                  and np.all(np.isfinite(edges)) and np.all(np.isfinite(stations)))
            if ok:
                ok = (abs(edges[0]) < 1e-12 and abs(edges[-1] - 1.0) < 1e-12 and np.all(np.diff(edges) > 0.0)
                      and np.all((stations > edges[:-1]) & (stations < edges[1:])))
            if not ok:
                raise ModelError(f"span_nodes must be n_span + 1 = {self.n_span + 1} increasing strip edges from 0 "
                                 "to 1 and n_span control stations inside the strips", file=file,
                                 key=f"{key}.span_nodes")
        for attr in ("cd0", "cd2"):
            v = _as_float(getattr(self, attr), attr, file, f"{key}.{attr}")
            if v < 0.0:
                raise ModelError(f"{attr} must be >= 0, got {v}", file=file, key=f"{key}.{attr}")
        if len(self.sections) < 2:
            raise ModelError("a surface needs at least two sections", file=file, key=f"{key}.sections")
        for i, sec in enumerate(self.sections):
            if not isinstance(sec, Section):
                raise ModelError("sections must be Section objects", file=file, key=f"{key}.sections[{i}]")
            sec.validate(file=file, key=f"{key}.sections[{i}]")
        le = np.array([s.le for s in self.sections])
        yz = le[:, 1:]
        seg = np.linalg.norm(np.diff(yz, axis=0), axis=1)
        norm = float(seg.sum())
        if norm <= 0.0:
            raise ModelError("the sections coincide in the y-z plane (they span no y or z)", file=file, key=f"{key}.sections")
        axis = yz[-1] - yz[0]
        ring = bool(np.linalg.norm(axis) <= 1e-9 * norm)  # closed ring (nacelle): first and last coincide
        steps = seg if ring else np.diff((yz - yz[0]) @ (axis / np.linalg.norm(axis)))
        for i in range(len(steps)):
            if steps[i] <= 1e-9 * norm or seg[i] <= 1e-9 * norm:
                raise ModelError(
                    "sections cross or coincide: the spanwise coordinate must increase along the section "
                    "list (sections march outboard; a closed ring ends on its first section)",
                    file=file,
                    key=f"{key}.sections[{i + 1}].le",
                )
        if self.mirror:
            bad = np.nonzero(le[:, 1] < -1e-9 * norm)[0]
            if bad.size:
                raise ModelError(
                    "a mirrored surface must lie at y >= 0 (its image is added at y <= 0)",
                    file=file,
                    key=f"{key}.sections[{bad[0]}].le",
                )
        for k, ctl in enumerate(self.controls):
            if not isinstance(ctl, ControlSurface):
                raise ModelError("controls must be ControlSurface objects", file=file, key=f"{key}.controls[{k}]")
            ctl.validate(file=file, key=f"{key}.controls[{k}]")
        if self.all_moving is not None:
            if not isinstance(self.all_moving, AllMoving):
                raise ModelError("all_moving must be an AllMoving object", file=file, key=f"{key}.all_moving")
            self.all_moving.validate(file=file, key=f"{key}.all_moving")
            if self.all_moving.input in [c.name for c in self.controls]:
                raise ModelError(
                    f"input '{self.all_moving.input}' is also a control name of this surface",
                    file=file,
                    key=f"{key}.all_moving.input",
                )
