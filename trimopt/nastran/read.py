"""Read a Nastran SOL 144 bulk-data deck with pyNastran into trimopt's :class:`NastranModel`.

pyNastran (the optional extra ``nastran``: ``pip install trimopt[nastran]``) parses the deck; this
module only translates its cards into trimopt's frozen dataclasses and checks them. Every problem is a
:class:`~trimopt.errors.ModelError` naming the file, the card and its id. A card that is present but not
supported is a warning (kept in :attr:`NastranModel.warnings` and issued with :mod:`warnings`) when
ignoring it leaves the trim unchanged, and an error where it would change the answer.

Cards (fields as the MSC Nastran Quick Reference Guide defines them): GRID (CP, CD, PS), CORD2R,
CORD1R, CBAR/PBAR/PBARL, CBEAM/PBEAM/PBEAML (cross-section library ROD, TUBE, BAR, BOX, I), CROD/PROD, MAT1, CONM2, RBAR, RBE2, SPC, SPC1, SPCADD, SUPORT, SUPORT1,
PARAM WTMASS/AUNITS/GRDPNT, AEROS, CAERO1/PAERO1/AEFACT, SPLINE1, SPLINE2, SET1, AESURF, AELIST,
AESTAT, AEPARM, AELINK, TRIM, DMI W2GJ/WKK/FA2J, MDLPRM (HDF5 output keys only), MONPNT1/MONPNT3/MONDSP1 with
AECOMP/AECOMPL (monitor results only), case control
SUBCASE/TRIM/SPC/SUPORT1/LABEL/AESYMXZ/AESYMXY (SPC and SUPORT1 per subcase: the r-set of
a subcase is every SUPORT and the SUPORT1 set it selects). PLOTEL, PLOTEL3, PLOTEL4 (plot-only elements) are ignored with a
note. CQUAD4 / CTRIA3 with PSHELL are read for their lumped mass only (:func:`_shell_masses`; their stiffness is not
modelled: such a deck trims rigid, :attr:`NastranModel.mass_only`).

Only the TRIM of the subcase that is run is checked (:func:`trim_problem`, called by
:func:`trimopt.nastran.case.subcase_model`); a TRIM no subcase selects is a note when it is not valid. The
aerodynamic symmetry of a subcase (case-control AESYMXZ / AESYMXY over AEROS SYMXZ / SYMXY) is resolved
and checked there too.
"""

from __future__ import annotations

import io
import warnings
from contextlib import redirect_stdout
from dataclasses import replace
from pathlib import Path

import numpy as np

from trimopt.errors import ModelError, TrimoptWarning
from trimopt.nastran.aero import MOTION_LABELS
from trimopt.nastran.model import (
    AeroPanel,
    AeroReference,
    ControlLink,
    ControlSurface,
    DisplacementMonitor,
    Frame,
    GridForceMonitor,
    MonitorPoint,
    NastranModel,
    Spline,
    Subcase,
    TrimCard,
)
from trimopt.nastran.sections import section_properties
from trimopt.structure.frame import FrameSpec

#: SOL 200 design cards that do not change the analysis model (responses, constraints, equations, the
#: design variables and optimiser settings): ignored with a note. DVPREL1 is checked against the property
#: it designs (:func:`_design_model`); other design-model relations are refused.
DESIGN_IGNORED = {"DESVAR", "DRESP1", "DRESP2", "DRESP3", "DCONSTR", "DCONADD", "DEQATN", "DOPTPRM", "DSCREEN",
                  "DTABLE"}
#: Elements and masses given as matrices on grid components (their g-set stiffness / mass: _matrix_elements).
MATRIX_ELEMENTS = {"CELAS1", "CELAS2", "GENEL"}
MATRIX_MASSES = {"CMASS1", "CMASS2", "CONM1"}
#: Shells read for their (lumped) mass only: their stiffness is not modelled (a rigid trim only).
SHELLS = {"CQUAD4", "CTRIA3"}
#: Cards translated by this reader.
SUPPORTED = {
    "GRID", "CORD2R", "CORD1R", "CBAR", "PBAR", "PBARL", "CBEAM", "PBEAM", "PBEAML", "CROD", "PROD", "MAT1", "CONM2", "RBAR", "RBE2",
    "SPC", "SPC1", "SPCADD", "SUPORT", "SUPORT1", "PARAM", "AEROS", "CAERO1", "PAERO1", "AEFACT", "SPLINE1", "SPLINE2",
    "SET1", "AESURF", "AELIST", "AESTAT", "TRIM", "DMI", "ENDDATA", "MDLPRM", "DVPREL1", "MONPNT1", "AECOMP",
    "AECOMPL", "MONPNT3", "MONDSP1", "PELAS", "PMASS", "MPC", "MPCADD", "DIVERG", "PSHELL", "AEPARM", "AELINK",
} | DESIGN_IGNORED | SHELLS | MATRIX_ELEMENTS | MATRIX_MASSES
#: Cards that SOL 144 static trim does not use (a warning, nothing changes).
IGNORED = {"AERO", "MKAERO1", "MKAERO2", "FLFACT", "FLUTTER", "EIGR", "EIGRL", "EIGC", "MONPNT2", "UXVEC", "CORD2C", "CORD2S", "CORD1C", "CORD1S",
           "PLOTEL", "PLOTEL3", "PLOTEL4"}
#: Plot-only elements: no stiffness, no mass (ignored with a note).
PLOT_ONLY = {"PLOTEL", "PLOTEL3", "PLOTEL4"}
_DMI_USED = {"W2GJ", "WKK", "FA2J"}


def _mdlprm_output_only(key: str) -> bool:
    """True for an MDLPRM key that only selects output (the HDF5 file: HDF5 and the H5* keys)."""
    return key == "HDF5" or key.startswith("H5")


def trim_problem(trim: TrimCard, aestat: tuple, control_labels: tuple, aeparm: tuple = (),
                 links: tuple = ()) -> str | None:
    """What makes ``trim`` unusable for a SOL 144 trim here (None if nothing).

    Parameters
    ----------
    trim : TrimCard
    aestat : tuple of str
        The deck's AESTAT labels.
    control_labels : tuple of str
        The deck's AESURF labels.
    aeparm : tuple of str
        The deck's AEPARM labels.
    links : tuple of ControlLink
        The AELINKs that apply to ``trim`` (``ALWAYS`` and its own).

    Returns
    -------
    str or None
        A label that is neither an AESTAT, an AESURF nor an AEPARM label, a prescribed AELINK dependent (its
        deflection follows its independent labels), an AESURF linked twice or a chained link (a dependent that is
        another link's independent), AEQR other than 0 or 1, or a Mach number outside [0, 1) (the vortex lattice
        is subsonic).
    """
    dependents = [lk.dependent for lk in links]
    for lab in sorted(set(dependents)):
        if dependents.count(lab) > 1:
            return f"AESURF {lab} is the dependent of {dependents.count(lab)} AELINKs of this TRIM (one is allowed)"
    for lk in links:
        chained = [lab for lab, _ in lk.terms if lab in dependents]
        if chained:
            return (f"AELINK {lk.dependent} has the linked AESURF {chained[0]} as an independent label (chained links "
                    "are not supported: link both to the same independent labels)")
    for lab in trim.fixed:
        if lab not in aestat and lab not in control_labels and lab not in aeparm:
            return f"label {lab} is neither an AESTAT, an AESURF nor an AEPARM label"
        if lab in dependents:
            return f"label {lab} is the dependent of an AELINK: its deflection follows the AELINK's labels, it cannot be fixed"
    if trim.aeqr not in (0.0, 1.0):
        return f"AEQR = {trim.aeqr}: only 0 (rigid) and 1 (elastic) are supported"
    if not (0.0 <= trim.mach < 1.0):
        return f"Mach {trim.mach} outside [0, 1): the vortex lattice is subsonic"
    return None


def _pynastran():
    try:
        from pyNastran.bdf.bdf import BDF
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ModelError("reading Nastran decks needs pyNastran: install the optional extra "
                         "'nastran' (pip install 'trimopt[nastran]')") from err
    return BDF


def _frame(coords, cid, src, card) -> Frame:
    if cid in (0, None):
        return Frame(0, np.zeros(3), np.eye(3))
    if cid not in coords:
        raise ModelError(f"coordinate system {cid} is not defined", src, card)
    c = coords[cid]
    if c.type not in ("CORD2R", "CORD1R"):
        raise ModelError(f"coordinate system {cid} ({c.type}) is not rectangular; only CORD2R/CORD1R are "
                         "supported here", src, card)
    return Frame(int(cid), np.asarray(c.origin, float), np.asarray(c.beta(), float).T)


def _design_model(bdf, src: str, notes: list) -> None:
    """Check a SOL 200 design model against the analysis model it would change.

    SOL 200 analyses its first design cycle with the properties of the design model (a DVPREL1 sets the
    property field to ``C0 + Σ COEFi · XINITi``, within PMIN/PMAX) and replaces the property card's value
    with it; trimopt trims the analysis model, as SOL 144. So every DVPREL1 must give the value the property
    card has (as NX's "COMPARISON BETWEEN INPUT PROPERTY VALUES FROM ANALYSIS AND DESIGN MODELS", flag NONE);
    then the design cards change nothing and are a note.

    Raises
    ------
    ModelError
        A DVPREL1 whose value differs from the property's (relative 1e-6), or of a field this check cannot
        read (a field number, a property type other than PBAR/PBARL/PBEAM/PBEAML/PROD), naming the DVPREL1.
    """
    names = {"A": "A", "I1": "i1", "I2": "i2", "J": "j", "NSM": "nsm"}
    for oid, d in sorted(bdf.dvprels.items()):
        card = f"{d.type} {oid}"
        field = str(d.pname_fid).strip().upper()
        prop = bdf.properties.get(int(d.pid))
        if prop is None or prop.type != d.prop_type.upper():
            raise ModelError(f"designs {d.prop_type} {d.pid}, which is not in the bulk data", src, card)
        if prop.type in ("PBARL", "PBEAML") and field.startswith("DIM") and field[3:].isdigit():
            values = np.atleast_2d(np.asarray(prop.dim, float))[:, int(field[3:]) - 1]
        elif prop.type in ("PBAR", "PBEAM", "PROD") and field in names:
            values = np.atleast_1d(np.asarray(getattr(prop, names[field]) or 0.0, float))
        else:
            raise ModelError(f"DVPREL1 of {prop.type} field {field} cannot be checked against the analysis model "
                             "(supported: DIMi of PBARL/PBEAML, A/I1/I2/J/NSM of PBAR/PBEAM/PROD)", src, card)
        x = np.array([float(bdf.desvars[int(v)].xinit) for v in d.dvids])
        lo = -np.inf if d.p_min is None else float(d.p_min)
        hi = np.inf if d.p_max is None else float(d.p_max)
        design = float(np.clip(float(d.c0 or 0.0) + np.dot(np.asarray(d.coeffs, float), x), lo, hi))
        if not np.allclose(values, design, rtol=1e-6, atol=0.0):
            raise ModelError(f"designs {prop.type} {prop.pid} {field} = {design:g} at the initial design, the card has "
                             f"{values.tolist()}: SOL 200 would analyse the design value; make them agree or remove "
                             "the design model", src, card)
    design_cards = sorted(c for c in bdf.card_count if c in DESIGN_IGNORED or c == "DVPREL1")
    if design_cards:
        notes.append(f"SOL 200 design model ({', '.join(design_cards)}) ignored: every DVPREL1 gives the "
                     "property card's value at the initial design")


def _library_section(p, src: str, notes: list) -> tuple:
    """``(A, I1, I2, J, NSM, K1, K2)`` of a PBARL or PBEAML (end A: its first station) from its TYPE and DIMi
    (:func:`trimopt.nastran.sections.section_properties`); a tapered PBEAML is a note, as a tapered PBEAM.
    ``K1``, ``K2``: a PBEAML BOX's shear factors (as NX's equivalent PBEAM), else 0 (shear-rigid: a note for a
    PBEAML, whose equivalent PBEAM would carry factors trimopt does not know)."""
    card = f"{p.type} {p.pid}"
    group = str(getattr(p, "group", "MSCBML0") or "MSCBML0").strip().upper()
    if group != "MSCBML0":
        raise ModelError(f"GROUP {group}: only the standard cross-section library MSCBML0 is supported", src, card)
    dims = np.atleast_2d(np.asarray(p.dim, float))
    props = section_properties(p.beam_type, dims, source=src, card=card)
    nsm = float(np.atleast_1d(p.nsm if p.nsm is not None else 0.0)[0] or 0.0)
    if len(dims) > 1 and np.ptp(dims, axis=0).max() > 0.0:
        notes.append(f"{card}: tapered section, end A properties used")
    k1 = k2 = 0.0
    if p.type == "PBEAML":
        if "K1" in props:
            k1, k2 = float(props["K1"][0]), float(props["K2"][0])
        else:
            notes.append(f"{card}: TYPE {p.beam_type} shear factors not known, the beam is shear-rigid")
    return tuple(float(props[k][0]) for k in ("A", "I1", "I2", "J")) + (nsm, k1, k2)


def _component(bdf, name: str, panels, src: str, card: str, seen=()) -> tuple:
    """``(kind, ids)`` of the AECOMP or AECOMPL ``name``: ``("structural", grid ids)`` for LISTTYPE SET1,
    ``("aerodynamic", box ids)`` for CAERO (every box of the panels) or AELIST (its boxes); an AECOMPL is the
    union of its components, which must be of one kind.

    Raises
    ------
    ModelError
        A missing component, list or box, an unknown LISTTYPE, an AECOMPL mixing structural and aerodynamic
        components or naming itself (naming ``card``, the MONPNT1, and the AECOMP).
    """
    comp = bdf.aecomps.get(name)
    if comp is None or name in seen:
        why = "is not in the bulk data" if comp is None else "refers to itself"
        raise ModelError(f"component {name} {why} (AECOMP or AECOMPL)", src, card)
    key = f"{comp.type} {name}"
    if comp.type == "AECOMPL":
        parts = [_component(bdf, str(lab).strip().upper(), panels, src, key, seen + (name,)) for lab in comp.labels]
        kinds = {k for k, _ in parts}
        if len(kinds) > 1:
            raise ModelError("mixes structural (SET1) and aerodynamic (CAERO, AELIST) components", src, key)
        return kinds.pop(), np.unique(np.concatenate([ids for _, ids in parts]))
    kind = str(comp.list_type).strip().upper()
    lists = [int(i) for i in comp.lists]
    if kind == "SET1":
        missing = [i for i in lists if i not in bdf.sets]
        if missing:
            raise ModelError(f"SET1 {missing[0]} is not defined", src, key)
        grids = np.unique(np.array([g for i in lists for g in bdf.sets[i].ids], int))
        undefined = [int(g) for g in grids if int(g) not in bdf.nodes]
        if undefined:
            raise ModelError(f"grid {undefined[0]} of its SET1 is not defined", src, key)
        return "structural", grids
    by_panel = {p.eid: p.box_ids.ravel() for p in panels}
    if kind == "CAERO":
        missing = [i for i in lists if i not in by_panel]
        if missing:
            raise ModelError(f"CAERO {missing[0]} is not a CAERO1 of the model", src, key)
        return "aerodynamic", np.unique(np.concatenate([by_panel[i] for i in lists]))
    if kind == "AELIST":
        missing = [i for i in lists if i not in bdf.aelists]
        if missing:
            raise ModelError(f"AELIST {missing[0]} is not defined", src, key)
        boxes = np.unique(np.array([b for i in lists for b in bdf.aelists[i].elements], int))
        unknown = np.setdiff1d(boxes, np.concatenate(list(by_panel.values())))
        if unknown.size:
            raise ModelError(f"its AELIST names boxes {unknown[:5].tolist()} that no CAERO1 defines", src, key)
        return "aerodynamic", boxes
    raise ModelError(f"LISTTYPE {kind}: expected SET1, CAERO or AELIST", src, key)


def _axes(value, src: str, card: str) -> tuple:
    """The AXES digits 1..6 of a monitor card (sorted, unique); ModelError if there is none."""
    axes = tuple(sorted({int(c) for c in str(value or "") if c in "123456"}))
    if not axes:
        raise ModelError(f"AXES {value!r}: expected components 1..6", src, card)
    return axes


def _monitor_points(bdf, coords, panels, elements, src: str, notes: list) -> tuple:
    """The monitor cards: ``(MONPNT1, MONPNT3, MONDSP1)`` as tuples of
    :class:`~trimopt.nastran.model.MonitorPoint`, :class:`~trimopt.nastran.model.GridForceMonitor` and
    :class:`~trimopt.nastran.model.DisplacementMonitor` (each in name order). MONPNT2 (element output items) is a
    note (:data:`IGNORED`), so is an aerodynamic MONDSP1 (a CAERO/AELIST component: the boxes' displacements are
    not computed), and so are MONPNT3 set members that are not grids / elements of the model (Nastran ignores
    them too).

    pyNastran reads a free-field (comma) MONPNT1 / MONPNT3 first line in 8-character fields (its NAME then holds
    ``NAME,LABEL``): split at the first comma (MONDSP1 it reads in fixed fields only).

    Raises
    ------
    ModelError
        AXES without a component 1..6, a component or SET1 that is not defined (:func:`_component`), a CP or CD
        that is not a rectangular system, an XFLAG other than S, M, A, L, P, D, an INDDOF without a component
        1..6, two cards of one kind and name (naming the card).
    """
    out: dict = {"MONPNT1": {}, "MONPNT3": {}, "MONDSP1": {}}
    empty = np.zeros(0, int)
    for m in bdf.monitor_points:
        if m.type not in out:
            continue
        name, label = str(m.name), str(m.label or "")
        if "," in name:
            name, rest = (name + label).split(",", 1)
            label = rest.split(",", 1)[0]
        name = name.strip().upper()
        card = f"{m.type} {name}"
        if name in out[m.type]:
            raise ModelError(f"two {m.type} cards of this name", src, card)
        axes = _axes(m.axes, src, card)
        cp = _frame(coords, int(m.cp or 0), src, card)
        cd = _frame(coords, int(m.cp or 0) if m.cd is None else int(m.cd), src, card)
        xyz = np.asarray(m.xyz, float)
        point = cp.origin + cp.axes @ xyz
        if m.type == "MONPNT3":
            sets = []
            for what, sid in (("GRIDSET", m.grid_set), ("ELEMSET", m.elem_set)):
                if sid in (None, 0):
                    sets.append(empty)
                    continue
                if int(sid) not in bdf.sets:
                    raise ModelError(f"{what} SET1 {sid} is not defined", src, card)
                ids = np.unique(np.array(bdf.sets[int(sid)].ids, int))
                known = set(bdf.nodes) if what == "GRIDSET" else set(elements)
                missing = [int(i) for i in ids if int(i) not in known]
                if missing:
                    notes.append(f"{card}: {what} SET1 {sid} ids {missing[:5]} are not "
                                 f"{'grids' if what == 'GRIDSET' else 'elastic elements'} of the model (ignored"
                                 f"{'' if what == 'GRIDSET' else '; a rigid element is in the MPC forces'})")
                sets.append(np.array([i for i in ids if int(i) in known], int))
            xflag = str(m.xflag or "").strip().upper()
            if set(xflag) - set("SMALPD"):
                raise ModelError(f"XFLAG {xflag!r}: expected letters of S, M, A, L, P, D", src, card)
            out["MONPNT3"][name] = GridForceMonitor(name, label.strip(), axes, sets[0], sets[1], int(m.cp or 0), xyz,
                                                    point, cd, xflag)
            continue
        comp = str(m.comp).strip().upper()
        kind, ids = _component(bdf, comp, panels, src, card)
        if m.type == "MONPNT1":
            out["MONPNT1"][name] = MonitorPoint(name, label.strip(), axes, comp, kind,
                                                ids if kind == "structural" else empty,
                                                ids if kind == "aerodynamic" else empty, int(m.cp or 0), xyz,
                                                point, cd)
        elif kind == "aerodynamic":
            notes.append(f"{card} ignored: an aerodynamic MONDSP1 (component {comp}: boxes) is not computed")
        else:
            inddof = _axes(m.ind_dof or "123", src, card + " INDDOF")
            out["MONDSP1"][name] = DisplacementMonitor(name, label.strip(), axes, comp, ids, inddof,
                                                       int(m.cp or 0), xyz, point, cd)
    return tuple(tuple(d[k] for k in sorted(d)) for d in out.values())


def _dof(node, grid, comp, card: str, src: str) -> int:
    """g-set dof ``6 node + component - 1`` of a grid component 1..6 (a scalar point, component 0: refused)."""
    c = int(comp or 0)
    if not 1 <= c <= 6:
        raise ModelError(f"grid {grid} component {comp}: scalar points (SPOINT, component 0) are not supported",
                         src, card)
    return 6 * node(grid, card) + c - 1


def _matrix_elements(cards, n_nodes: int, node, cd, coords, src: str) -> tuple:
    """The g-set stiffness and mass (6 n, 6 n; node CD frames; mass before WTMASS) of the elements given by
    matrices, or None for each when there are none.

    * CELAS1/PELAS, CELAS2: a spring ``k`` between two grid components (``[[k, -k], [-k, k]]``) or from one to
      ground;
    * CMASS1/PMASS, CMASS2: a scalar mass the same way (Nastran's: between two components it couples them,
      ``[[m, -m], [-m, m]]``);
    * CONM1: the 6 x 6 mass matrix of a grid in its CID system (rectangular), turned into the grid's CD frame;
    * GENEL: the independent components UI with the stiffness ``K`` (or the flexibility ``Z``, ``K = Z⁻¹``; the lower
      triangle by columns) and, with UD, the rigid-body matrix ``S`` (by rows): ``[[K, -K S], [-Sᵀ K, Sᵀ K S]]`` on
      ``[UI, UD]`` (MSC QRG, GENEL).

    Raises
    ------
    ModelError
        A scalar point (component 0), a GENEL with UD but no S, a singular GENEL flexibility, a non-rectangular CONM1
        CID, an unknown grid (naming the card).
    """
    import scipy.sparse as sp

    n = 6 * n_nodes
    rows: dict = {"K": ([], [], []), "M": ([], [], [])}

    def add(which, dofs, mat):
        r, c, v = rows[which]
        dofs = np.asarray(dofs, int)
        r.extend(np.repeat(dofs, len(dofs)).tolist())
        c.extend(np.tile(dofs, len(dofs)).tolist())
        v.extend(np.asarray(mat, float).ravel().tolist())

    for e in cards:
        card = f"{e.type} {e.eid}"
        if e.type in ("CELAS1", "CELAS2", "CMASS1", "CMASS2"):
            if e.type == "CELAS1":
                value = float(e.pid_ref.k)
            elif e.type == "CMASS1":
                value = float(e.pid_ref.mass)
            else:
                value = float(e.k if e.type == "CELAS2" else e.mass)
            ends = [(g, c) for g, c in zip(e.nodes, (e.c1, e.c2)) if g not in (None, 0)]
            dofs = [_dof(node, g, c, card, src) for g, c in ends]
            pattern = np.array([[1.0]]) if len(dofs) == 1 else np.array([[1.0, -1.0], [-1.0, 1.0]])
            add("K" if e.type.startswith("CELAS") else "M", dofs, value * pattern)
        elif e.type == "CONM1":
            i = node(e.nid, card)
            M = np.asarray(e.mass_matrix, float)
            R = _frame(coords, int(e.cid or 0), src, card).axes  # CID -> basic
            T = np.zeros((6, 6))
            T[:3, :3] = T[3:, 3:] = R.T @ cd[i]  # CD components -> CID components
            add("M", 6 * i + np.arange(6), T.T @ M @ T)
        else:  # GENEL
            ui = np.asarray(e.ul, int).reshape(-1, 2)
            ud = np.asarray(e.ud if e.ud is not None else [], int).reshape(-1, 2)
            m_i = len(ui)
            low = np.asarray(e.k if e.k is not None else e.z, float)
            if low.size != m_i * (m_i + 1) // 2:
                raise ModelError(f"{'K' if e.k is not None else 'Z'} has {low.size} terms, the lower triangle of "
                                 f"{m_i} components has {m_i * (m_i + 1) // 2}", src, card)
            Mtx = np.zeros((m_i, m_i))
            jj, ii = np.triu_indices(m_i)  # column j, row i >= j, in the order of the lower triangle by columns
            Mtx[ii, jj] = low
            Mtx[jj, ii] = low
            if e.k is not None:
                K = Mtx
            else:
                try:
                    K = np.linalg.inv(Mtx)
                except np.linalg.LinAlgError as err:
                    raise ModelError("its flexibility matrix Z is singular", src, card) from err
            dofs = [_dof(node, g, c, card, src) for g, c in ui]
            if len(ud):
                if e.s is None:
                    raise ModelError("UD without S (the rigid-body matrix Nastran would compute from six UD) is not "
                                     "supported: give S", src, card)
                S = np.asarray(e.s, float).reshape(m_i, len(ud))
                K = np.block([[K, -K @ S], [-S.T @ K, S.T @ K @ S]])
                dofs += [_dof(node, g, c, card, src) for g, c in ud]
            add("K", dofs, K)
    out = []
    for which in ("K", "M"):
        r, c, v = rows[which]
        out.append(sp.csr_matrix((v, (r, c)), shape=(n, n)) if v else None)
    return tuple(out)


#: 2 x 2 Gauss points of the bilinear quadrilateral (exact for its lumped masses: ∫ N_i dA).
_GAUSS2 = np.array([-1.0, 1.0]) / np.sqrt(3.0)


def _quad_lumping(P) -> tuple:
    """Areas and lumped-mass shares of CQUAD4s with corners ``P`` (n, 4, 3) [length].

    Nastran's element lies in its mean plane (through the corners' average, normal ``(x3 − x1) × (x4 − x2)``): the
    area is that of the corners projected on it, ``|(x3 − x1) × (x4 − x2)| / 2`` (a warped quad's), and its lumped mass
    goes to the grids in proportion to ``∫ N_i dA`` of the bilinear shape functions over the projected element (the
    row sums of its consistent mass). This reproduces MSC's weight generator of the ILC-8 deck to its 7 digits (an
    equal split, m/4 to each grid, puts the CG 1.3e-2 length units off in x and 5.8e-3 in z).

    Returns
    -------
    area : (n,) ndarray
    share : (n, 4) ndarray
        Fractions of the element's mass at its grids (rows sum to 1).
    """
    c = P.mean(axis=1)
    nrm = np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1])
    area = 0.5 * np.linalg.norm(nrm, axis=1)
    n = nrm / np.where(area > 0.0, 2.0 * area, 1.0)[:, None]
    h = np.einsum("nkj,nj->nk", P - c[:, None], n)  # the corners' heights above the mean plane (warp)
    Pp = P - h[..., None] * n[:, None, :]
    w = np.zeros((len(P), 4))
    for xi in _GAUSS2:
        for eta in _GAUSS2:
            N = 0.25 * np.array([(1 - xi) * (1 - eta), (1 + xi) * (1 - eta), (1 + xi) * (1 + eta), (1 - xi) * (1 + eta)])
            dN = 0.25 * np.array([[-(1 - eta), 1 - eta, 1 + eta, -(1 + eta)], [-(1 - xi), -(1 + xi), 1 + xi, 1 - xi]])
            J = np.einsum("ak,nkj->naj", dN, Pp)  # (n, 2, 3)
            dA = np.linalg.norm(np.cross(J[:, 0], J[:, 1]), axis=1)
            w += N[None, :] * dA[:, None]
    total = w.sum(axis=1)
    return area, w / np.where(total > 0.0, total, 1.0)[:, None]


def _shell_masses(cards, n_nodes: int, node, xyz, src: str) -> tuple:
    """The lumped g-set mass (before WTMASS) of CQUAD4 / CTRIA3 shells with PSHELL, and their description.

    Element mass ``(ρ t + NSM) A`` (MSC QRG, PSHELL: ρ of MID1, or of MID2 when MID1 is blank; NSM per unit area),
    translational only, lumped at the grids: a CTRIA3's in thirds, a CQUAD4's by :func:`_quad_lumping` (Nastran's
    default, PARAM COUPMASS absent). The stiffness is not modelled.

    Returns
    -------
    M : scipy.sparse.csr_matrix (6 n, 6 n) or None
        None without shells.
    mass_only : tuple of str
        ``(first card, count)``, e.g. ``("CQUAD4 1", "2592 CQUAD4")``; empty without shells.

    Raises
    ------
    ModelError
        A property other than PSHELL, a material other than MAT1, corner thicknesses T1..T4 other than the
        PSHELL's T, a ZOFFS offset, a degenerate element (naming the card).
    """
    import scipy.sparse as sp

    if not cards:
        return None, ()
    per_area: list[float] = []
    conn: dict[str, list[list[int]]] = {"CQUAD4": [], "CTRIA3": []}
    for e in cards:
        card = f"{e.type} {e.eid}"
        p = e.pid_ref
        if p.type != "PSHELL":
            raise ModelError(f"property {p.type} {p.pid} is not supported for a shell (PSHELL only)", src, card)
        mat = p.mid1_ref if p.mid1_ref is not None else p.mid2_ref
        if mat is not None and mat.type != "MAT1":
            raise ModelError(f"material {mat.type} {mat.mid} of PSHELL {p.pid} is not supported (MAT1 only)", src, card)
        t = float(p.t or 0.0)
        corners = [getattr(e, f"T{i}", None) for i in range(1, 5 if e.type == "CQUAD4" else 4)]
        given = [float(v) for v in corners if v is not None]
        scale = t if int(e.tflag or 0) == 1 else 1.0
        if any(abs(v * scale - t) > 1e-12 * max(1.0, t) for v in given):
            raise ModelError(f"corner thicknesses T1..T4 {given} other than PSHELL {p.pid} T = {t:g} are not supported",
                             src, card)
        if abs(float(e.zoffset or 0.0)) > 0.0:
            raise ModelError("ZOFFS (an offset of the element from its grids) is not supported", src, card)
        rho = 0.0 if mat is None else float(mat.rho or 0.0)
        per_area.append(rho * t + float(p.nsm or 0.0))
        conn[e.type].append([node(g, card) for g in e.node_ids])
    first = cards[0]
    mass = np.zeros(n_nodes)
    mpa = np.asarray(per_area)
    kinds = np.array([e.type for e in cards])
    for kind in ("CQUAD4", "CTRIA3"):
        if not conn[kind]:
            continue
        idx = np.asarray(conn[kind], int)
        P = xyz[idx]
        if kind == "CQUAD4":
            area, share = _quad_lumping(P)
        else:
            area = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
            share = np.full((len(idx), 3), 1.0 / 3.0)
        bad = np.nonzero(area <= 1e-12 * max(1.0, float(np.abs(P).max()) ** 2))[0]
        if bad.size:
            which = [e for e in cards if e.type == kind][int(bad[0])]
            raise ModelError("degenerate element (zero area)", src, f"{kind} {which.eid}")
        np.add.at(mass, idx, (mpa[kinds == kind] * area)[:, None] * share)
    dofs = (6 * np.arange(n_nodes)[:, None] + np.arange(3)).ravel()
    M = sp.csr_matrix((np.repeat(mass, 3), (dofs, dofs)), shape=(6 * n_nodes, 6 * n_nodes))
    counts = ", ".join(f"{len(conn[k])} {k}" for k in ("CQUAD4", "CTRIA3") if conn[k])
    return M, (f"{first.type} {first.eid}", counts)


def _control_links(bdf, control_labels: tuple, aestat: tuple, src: str) -> tuple:
    """AEPARM labels and AELINK cards as ``(aeparm, links)``.

    Raises
    ------
    ModelError
        An AEPARM label that is also an AESURF or AESTAT label, an AELINK dependent that is not an AESURF (a linked
        AEPARM is not supported), an independent label that is none of the AESURF, AEPARM and AESTAT rigid-body
        motion labels, an AELINK of a TRIM that does not exist (naming the card).
    """
    aeparm = []
    for pid, p in sorted(bdf.aeparams.items()):
        lab = str(p.label).strip().upper()
        if lab in control_labels or lab in aestat or lab in aeparm:
            raise ModelError(f"label {lab} is also an AESURF, AESTAT or another AEPARM label", src, f"AEPARM {pid}")
        aeparm.append(lab)
    motions = [lab for lab in aestat if lab in MOTION_LABELS]
    links = []
    for sid, cards in sorted(bdf.aelinks.items()):
        for a in cards:
            dep = str(a.label).strip().upper()
            card = f"AELINK {'ALWAYS' if int(sid) == 0 else sid} {dep}"
            if int(sid) != 0 and int(sid) not in bdf.trims:
                raise ModelError(f"ID {sid} is neither ALWAYS nor a TRIM of the deck", src, card)
            if dep not in control_labels:
                raise ModelError(f"the dependent label {dep} is not an AESURF label (a linked AEPARM or AESTAT is not "
                                 "supported)", src, card)
            terms = tuple((str(lab).strip().upper(), float(c)) for lab, c in zip(a.independent_labels,
                                                                                 a.linking_coefficients))
            for lab, _ in terms:
                if lab not in control_labels and lab not in aeparm and lab not in motions:
                    raise ModelError(f"the independent label {lab} is none of the AESURF, AEPARM and AESTAT rigid-body "
                                     "motion labels", src, card)
                if lab == dep:
                    raise ModelError(f"{dep} is linked to itself", src, card)
            links.append(ControlLink(int(sid), dep, terms))
    return tuple(aeparm), tuple(links)


def _mpc_equations(bdf, sid, node, src: str) -> tuple:
    """The case-control MPC set ``sid`` (MPC cards, through MPCADD) as ``(dependent dof, ((dof, coefficient), …),
    sid)``: ``Σ A_j u_j = 0`` solved for its first term, ``u_1 = -Σ_{j>1} (A_j / A_1) u_j``.

    Raises
    ------
    ModelError
        The set is not in the bulk data, a zero first coefficient, a scalar point (naming the card).
    """
    if sid is None:
        return ()
    if sid not in bdf.mpcs and sid not in bdf.mpcadds:
        raise ModelError(f"MPC set {sid} selected in the case control is not in the bulk data", src, "MPC")
    sets = [s for add in bdf.mpcadds[sid] for s in add.ids] if sid in bdf.mpcadds else [sid]
    out = []
    for ssid in sets:
        for m in bdf.mpcs.get(ssid, []):
            card = f"MPC {ssid}"
            terms = [(_dof(node, g, c, card, src), float(a)) for g, c, a in zip(m.nodes, m.components, m.coefficients)]
            (dep, a1), rest = terms[0], terms[1:]
            if a1 == 0.0:
                raise ModelError("the first coefficient (of the dependent component) is zero", src, card)
            out.append((dep, tuple((d, -a / a1) for d, a in rest), int(ssid)))
    return tuple(out)


def read_frame(path, *, spc: int | None = None) -> FrameSpec:
    """Only the structure of a deck (GRID … SUPORT, SUPORT1, PARAM WTMASS) as a :class:`FrameSpec`; no
    aerodynamic cards needed. Constrained as the first subcase selects; subcases with different SPC sets
    need ``spc``."""
    out = _read(path, spc, structure_only=True)
    assert isinstance(out, FrameSpec)  # internal invariant, not user input
    return out


def read_bdf(path, *, spc: int | None = None) -> NastranModel:
    """Read ``path`` (a SOL 144 deck with case control) into a :class:`NastranModel`.

    Parameters
    ----------
    path : str or Path
    spc : int, optional
        SPC set to use in every subcase (default: each subcase's case-control SPC).

    Raises
    ------
    ModelError
        Unreadable deck, unsupported card that changes the answer, inconsistent references.
    """
    out = _read(path, spc, structure_only=False)
    assert isinstance(out, NastranModel)  # internal invariant, not user input
    return out


def _read(path, spc: int | None, structure_only: bool) -> NastranModel | FrameSpec:
    """The reader behind :func:`read_bdf` and :func:`read_frame`."""
    src = str(path)
    if not Path(path).is_file():
        raise ModelError("no such file", src)
    BDF = _pynastran()
    bdf = BDF(debug=None, log=None)
    crash = Path("pyNastran_crash.bdf")  # pyNastran dumps the lines read so far here (cwd) on a bad INCLUDE
    crash_existed = crash.exists()
    try:
        with redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bdf.read_bdf(src, xref=False, punch=False)
            # pyNastran 1.4's AELINK cross-reference refuses an AEPARM as independent label (MSC allows it, the
            # ILC-8 deck uses it): the AELINKs are checked here (_control_links), the rest cross-referenced as usual
            aelinks, bdf.aelinks = bdf.aelinks, {}
            bdf.cross_reference(xref=True)
            bdf.aelinks = aelinks
    except Exception as err:  # pyNastran raises many types (SyntaxError, KeyError, RuntimeError, ...)
        if not crash_existed:
            crash.unlink(missing_ok=True)  # its dump, not the user's file
        # pyNastran's messages are several lines with the cause first (e.g. "No such bdf_filename: ..."
        # followed by the searched directories): keep them all, joined, the start if it is long.
        lines = [ln.strip() for ln in str(err).strip().splitlines() if ln.strip()]
        text = "; ".join(lines)
        if len(text) > 600:
            text = text[:597] + "..."
        raise ModelError(f"pyNastran cannot read the deck: {type(err).__name__}: {text}", src,
                         "bulk data") from err

    notes: list[str] = []
    counts = dict(bdf.card_count)
    ids_of = getattr(bdf, "_type_to_id_map", {})

    def first_id(card):
        ids = ids_of.get(card) or []
        return f"{card} {ids[0]}" if ids else card

    bad = sorted(c for c in counts if c not in SUPPORTED and c not in IGNORED)
    if bad:
        raise ModelError(f"card(s) {bad} are not supported and would change the static aeroelastic answer",
                         src, first_id(bad[0]))
    for c in sorted(c for c in counts if c in IGNORED):
        ids = ids_of.get(c) or ([eid for eid, e in bdf.plotels.items() if e.type == c] if c in PLOT_ONLY else [])
        why = "a plot-only element: no stiffness, no mass" if c in PLOT_ONLY else "not used by a SOL 144 trim"
        notes.append(f"card {c} {', '.join(str(i) for i in ids[:10]) or ''} ignored ({why})".replace("  ", " "))
    _design_model(bdf, src, notes)
    if "MDLPRM" in counts:
        keys = dict(getattr(bdf.mdlprm, "mdlprm_dict", None) or {})
        bad_keys = sorted(k for k in keys if not _mdlprm_output_only(str(k).upper()))
        if bad_keys:
            raise ModelError(f"MDLPRM {bad_keys[0]} = {keys[bad_keys[0]]} is not supported: MDLPRM keys other than "
                             "the HDF5 output ones (HDF5, H5*) change the model (e.g. OFFDEF the element offsets, "
                             "MLTSPLIN the splines); remove it if it does not apply", src, f"MDLPRM {bad_keys[0]}")
        notes.append(f"MDLPRM {', '.join(f'{k} = {v}' for k, v in keys.items())} ignored (output selection only)")
    if bdf.sol not in (None, 144):
        notes.append(f"SOL {bdf.sol} in the executive control: the deck is trimmed as SOL 144")

    coords = bdf.coords
    # ------------------------------------------------------------------ case control
    cc = bdf.case_control_deck
    subcases: dict = {}
    title = ""
    def get(sc, name):
        try:
            return sc.get_parameter(name)[0] if sc.has_parameter(name) else None
        except KeyError:  # pyNastran: inherited from the global subcase but absent
            return None

    # per subcase: (TRIM, LABEL, AESYMXZ, AESYMXY) and the constraint selections (SPC, SUPORT1); pyNastran
    # reads the case-control SUPORT1 (and its abbreviation SUPORT, as AEROBEAM writes it) as SUPORT1 and
    # returns the global subcase's value where a subcase has none (Nastran's inheritance)
    selects: dict = {}  # sid -> (SPC id or None, SUPORT1 id or None, MPC id or None); 0: the global subcase
    if cc is not None:
        for sid, sc in sorted(cc.subcases.items()):
            picked = tuple(None if get(sc, key) is None else int(get(sc, key)) for key in ("SPC", "SUPORT1", "MPC"))
            selects[int(sid)] = picked
            if sid == 0:
                title = str(get(sc, "TITLE") or "")
                continue
            trim = get(sc, "TRIM")
            label = str(get(sc, "LABEL") or "")
            sym = [get(sc, key) for key in ("AESYMXZ", "AESYMXY")]  # inherited from the global subcase
            sym = [None if v is None else str(v).strip().upper() for v in sym]
            dv = get(sc, "DIVERG")
            subcases[int(sid)] = Subcase(int(sid), None if trim is None else int(trim), label, sym[0], sym[1],
                                         spc=picked[0], suport1=picked[1], diverg=None if dv is None else int(dv))
        if not subcases and 0 in cc.subcases:  # only global case control: Nastran runs it as subcase 1
            sc = cc.subcases[0]
            trim = get(sc, "TRIM")
            sym = [None if get(sc, key) is None else str(get(sc, key)).strip().upper() for key in ("AESYMXZ", "AESYMXY")]
            dv = get(sc, "DIVERG")
            subcases[1] = Subcase(1, None if trim is None else int(trim), str(get(sc, "LABEL") or ""), sym[0], sym[1],
                                  spc=selects[0][0], suport1=selects[0][1], diverg=None if dv is None else int(dv))
            selects[1] = selects[0]
    if spc is not None:  # the caller's SPC set replaces every subcase's
        selects = {sid: (int(spc), sup1, mpc) for sid, (_, sup1, mpc) in selects.items()} or {0: (int(spc), None, None)}
    spc_ids = {v[0] for sid, v in selects.items() if v[0] is not None and (sid != 0 or not subcases)}
    if structure_only and len(spc_ids) > 1:
        raise ModelError(f"subcases use different SPC sets {sorted(spc_ids)}; pass the one to use (spc=...)",
                         src, "SPC")

    # ------------------------------------------------------------------ grids
    nids = np.array(sorted(bdf.nodes), dtype=int)
    if nids.size == 0:
        raise ModelError("no GRID", src, "GRID")
    index = {int(n): i for i, n in enumerate(nids)}
    xyz = np.array([bdf.nodes[n].get_position() for n in nids], float)
    cd = np.zeros((len(nids), 3, 3))
    for i, n in enumerate(nids):
        cd[i] = _frame(coords, bdf.nodes[n].cd, src, f"GRID {n}").axes

    def node(nid, card):
        if int(nid) not in index:
            raise ModelError(f"grid {nid} is not defined", src, card)
        return index[int(nid)]

    # ------------------------------------------------------------------ elements
    E_ids, E_nodes, EA, GJ, EI1, EI2, V, WA, WB, MPL = [], [], [], [], [], [], [], [], [], []
    matrix_elements: list = []  # CELAS1/2, GENEL: their g-set stiffness (_matrix_elements)
    shells: list = []  # CQUAD4, CTRIA3: their lumped mass only (_shell_masses)
    GA1, GA2, JP = [], [], []  # K A G of planes 1, 2 (inf: shear-rigid); lumped polar inertia per length
    for eid in sorted(bdf.elements):
        e = bdf.elements[eid]
        card = f"{e.type} {eid}"
        if e.type in MATRIX_ELEMENTS:
            matrix_elements.append(e)
            continue
        if e.type in SHELLS:
            shells.append(e)
            continue
        if e.type not in ("CBAR", "CBEAM", "CROD"):
            raise ModelError(f"element type {e.type} is not supported", src, card)
        ia, ib = node(e.nodes[0] if e.type == "CROD" else e.ga, card), node(e.nodes[1] if e.type == "CROD" else e.gb, card)
        p = e.pid_ref
        mat = p.mid_ref
        if mat.type != "MAT1":
            raise ModelError(f"material {mat.type} {mat.mid} is not supported (MAT1 only)", src, card)
        E, G = float(mat.e), float(mat.g)
        rho = float(mat.rho or 0.0)
        k1 = k2 = 0.0  # shear-rigid (CROD; a PBAR's blank K1/K2)
        polar = 0.0
        if e.type == "CROD":
            A, J = float(p.A), float(p.j)
            i1 = i2 = 0.0
            nsm = float(p.nsm or 0.0)
            v = np.array([0.0, 0.0, 1.0])
            wa = wb = np.zeros(3)
        else:
            if p.type in ("PBARL", "PBEAML"):
                A, i1, i2, J, nsm, k1, k2 = _library_section(p, src, notes)
                if p.type == "PBEAML":
                    polar = rho * (i1 + i2)
            elif e.type == "CBAR":
                A, i1, i2, J, nsm = float(p.A), float(p.i1), float(p.i2), float(p.j), float(p.nsm or 0.0)
                if abs(float(p.i12 or 0.0)) > 0.0:
                    raise ModelError("PBAR I12 (product of inertia) is not supported", src, f"PBAR {p.pid}")
                k1, k2 = float(p.k1 or 0.0), float(p.k2 or 0.0)  # pyNastran: blank = 1e8, effectively rigid
            else:
                A, i1, i2, J = (float(np.atleast_1d(getattr(p, k))[0]) for k in ("A", "i1", "i2", "j"))
                nsm = float(np.atleast_1d(p.nsm)[0] or 0.0)
                if abs(float(np.atleast_1d(p.i12)[0] or 0.0)) > 0.0:
                    raise ModelError("PBEAM I12 is not supported", src, f"PBEAM {p.pid}")
                if np.ptp(np.atleast_1d(p.A)) > 0 or np.ptp(np.atleast_1d(p.i1)) > 0:
                    notes.append(f"PBEAM {p.pid}: tapered section, end A properties used")
                offsets = [k for k in ("m1a", "m2a", "m1b", "m2b", "n1a", "n2a", "n1b", "n2b")
                           if abs(float(getattr(p, k, 0.0) or 0.0)) > 0.0]
                if offsets:
                    raise ModelError(f"{', '.join(k.upper() for k in offsets)} (offsets of the non-structural mass "
                                     "centre or the neutral axis from the shear centre) are not supported", src,
                                     f"PBEAM {p.pid}")
                # Nastran's CBEAM: Timoshenko (K1, K2 default 1; 0 = shear-rigid) and, lumped, the section's
                # polar inertia at the ends (its weight generator's second moments and its unrestrained
                # derivatives of AEROBEAM need it, helper-42: 6e-7)
                k1 = 1.0 if p.k1 is None else float(p.k1)
                k2 = 1.0 if p.k2 is None else float(p.k2)
                polar = rho * (i1 + i2) + float(p.nsia or 0.0)
            if int(e.pa or 0) or int(e.pb or 0):
                raise ModelError("pin flags PA/PB are not supported", src, card)
            offt = str(getattr(e, "offt", "GGG") or "GGG")
            if e.type == "CBEAM" and getattr(e, "bit", None) is not None:
                offt = "GGG"
            ra, rb = cd[ia], cd[ib]
            if e.g0 not in (None, 0):
                v = xyz[node(e.g0, card)] - xyz[ia]
            else:
                x = np.asarray(e.x, float)
                v = ra @ x if offt[0] == "G" else x
            wa_l, wb_l = np.asarray(e.wa, float), np.asarray(e.wb, float)
            for ch, w in ((offt[1], wa_l), (offt[2], wb_l)):
                if ch == "O" and np.any(w):
                    raise ModelError("offsets in the element system (OFFT ?O?) are not supported", src, card)
            wa = ra @ wa_l if offt[1] == "G" else wa_l
            wb = rb @ wb_l if offt[2] == "G" else wb_l
        E_ids.append(eid)
        E_nodes.append((ia, ib))
        EA.append(E * A)
        GJ.append(G * J)
        EI1.append(E * i1)
        EI2.append(E * i2)
        V.append(v)
        WA.append(wa)
        WB.append(wb)
        MPL.append(rho * A + nsm)
        GA1.append(k1 * A * G if k1 > 0.0 else np.inf)
        GA2.append(k2 * A * G if k2 > 0.0 else np.inf)
        JP.append(polar)

    # ------------------------------------------------------------------ masses
    m_nodes, m_val, m_off, m_I = [], [], [], []
    for mid in sorted(bdf.masses):
        c = bdf.masses[mid]
        card = f"{c.type} {mid}"
        if c.type in MATRIX_MASSES:
            matrix_elements.append(c)
            continue
        if c.type != "CONM2":
            raise ModelError(f"mass element {c.type} is not supported (CONM2, CONM1, CMASS1, CMASS2)", src, card)
        i = node(c.nid, card)
        X = np.asarray(c.X, float)
        I6 = np.asarray(c.I, float)
        I = np.array([[I6[0], -I6[1], -I6[3]], [-I6[1], I6[2], -I6[4]], [-I6[3], -I6[4], I6[5]]])
        if c.cid == -1:
            off, R = X - xyz[i], np.eye(3)
        else:
            R = _frame(coords, c.cid, src, card).axes
            off = R @ X
        m_nodes.append(i)
        m_val.append(float(c.mass))
        m_off.append(off)
        m_I.append(R @ I @ R.T)

    # ------------------------------------------------------------------ rigid elements
    def comps(s) -> tuple:
        """Nastran component digits ('123456') as 0-based dof indices."""
        return tuple(sorted({int(ch) - 1 for ch in str(s or "").strip() if ch.isdigit() and ch != "0"}))

    rigid = []
    for rid in sorted(bdf.rigid_elements):
        r = bdf.rigid_elements[rid]
        card = f"{r.type} {rid}"
        if r.type == "RBAR":
            cna, cnb, cma, cmb = comps(r.cna), comps(r.cnb), comps(r.cma), comps(r.cmb)
            all6 = tuple(range(6))
            if cna == all6 and not cnb:
                ind, dep, dc = r.ga, r.gb, cmb or tuple(c for c in all6 if c not in cnb)
                if cma:
                    raise ModelError("RBAR with dependent components at the independent end", src, card)
            elif cnb == all6 and not cna:
                ind, dep, dc = r.gb, r.ga, cma or all6
            else:
                raise ModelError("RBAR independent components must be 123456 at one end", src, card)
            rigid.append((node(ind, card), node(dep, card), dc, int(rid)))
        elif r.type == "RBE2":
            dc = comps(r.cm)
            for g in r.Gmi:
                rigid.append((node(r.gn, card), node(g, card), dc, int(rid)))
        else:
            raise ModelError(f"rigid element {r.type} is not supported (RBAR, RBE2)", src, card)

    extra_K, extra_M = _matrix_elements(matrix_elements, len(nids), node, cd, coords, src)
    shell_M, mass_only = _shell_masses(shells, len(nids), node, xyz, src)
    if shell_M is not None:
        extra_M = shell_M if extra_M is None else (extra_M + shell_M).tocsr()
        notes.append(f"{mass_only[1]} (PSHELL) read for their lumped mass only: shell stiffness is not modelled, the "
                     "deck trims rigid (TRIM AEQR = 0) through geometric rigid-body modes")
    mpc_ids = {v[2] for sid, v in selects.items() if v[2] is not None and (sid in subcases or not subcases)}
    if len(mpc_ids) > 1:
        raise ModelError(f"subcases select different MPC sets {sorted(mpc_ids)}: trimopt analyses one structure; "
                         "select one MPC set for every subcase", src, "MPC")
    mpc_sid = mpc_ids.pop() if mpc_ids else None
    mpc = _mpc_equations(bdf, mpc_sid, node, src)
    if bdf.mpcs and mpc_sid is None:
        notes.append(f"MPC {', '.join(str(i) for i in sorted(bdf.mpcs))} ignored (selected by no case-control MPC)")

    # ------------------------------------------------------------------ SPC, SUPORT, params
    ps_dofs = {6 * i + c for i, n in enumerate(nids) for c in comps(bdf.nodes[n].ps)}

    def spc_set(sid: int, key: str) -> set:
        """The dofs of case-control SPC set ``sid`` (SPC, SPC1, through SPCADD)."""
        if sid not in bdf.spcs and sid not in bdf.spcadds:
            raise ModelError(f"SPC set {sid} selected in the case control is not in the bulk data", src, key)
        sets = [s for add in bdf.spcadds[sid] for s in add.ids] if sid in bdf.spcadds else [sid]
        dofs: set[int] = set()
        for ssid in sets:
            for card in bdf.spcs.get(ssid, []):
                if card.type == "SPC1":
                    for n in card.nodes:
                        dofs.update(6 * node(n, f"SPC1 {ssid}") + c for c in comps(card.components))
                elif card.type == "SPC":
                    for n, cs, enf in zip(card.nodes, card.components, card.enforced):
                        if enf:
                            raise ModelError("enforced displacements are not supported", src, f"SPC {ssid}")
                        dofs.update(6 * node(n, f"SPC {ssid}") + c for c in comps(cs))
                else:
                    raise ModelError(f"{card.type} is not supported", src, f"{card.type} {ssid}")
        return dofs

    sup_dofs: set[int] = set()  # SUPORT: in every subcase
    for s in bdf.suport:
        for n, cs in zip(s.nodes, s.Cs):
            sup_dofs.update(6 * node(n, f"SUPORT {n}") + c for c in comps(cs))

    def suport1_set(sid: int, key: str) -> set:
        """The dofs of the SUPORT1 set ``sid`` selected by the case-control SUPORT1 (``key``)."""
        if sid not in bdf.suport1:
            raise ModelError(f"SUPORT1 set {sid} selected in the case control is not in the bulk data", src, key)
        card = bdf.suport1[sid]
        return {6 * node(n, f"SUPORT1 {sid}") + c for n, cs in zip(card.nodes, card.Cs) for c in comps(cs)}

    def constraints(sid: int) -> tuple:
        """(spc_dofs, suport_dofs) of subcase ``sid`` (0: the global subcase) as sorted int arrays: PS and its
        SPC set; SUPORT and its SUPORT1 set (the r-set is their union, as in Nastran)."""
        spc_id, sup1 = selects.get(sid, (None, None, None))[:2]
        key = f"SUBCASE {sid} " if sid else ""
        spc_d = ps_dofs | (spc_set(spc_id, f"{key}SPC") if spc_id is not None else set())
        sup_d = sup_dofs | (suport1_set(sup1, f"{key}SUPORT1") if sup1 is not None else set())
        return np.array(sorted(spc_d), int), np.array(sorted(sup_d), int)

    per_subcase = {sid: constraints(sid) for sid in sorted(subcases)}
    subcases = {sid: replace(sc, spc_dofs=per_subcase[sid][0], suport_dofs=per_subcase[sid][1])
                for sid, sc in subcases.items()}
    # the deck's frame: the first subcase's constraints (the global ones without subcases); each subcase is
    # analysed with its own (trimopt.nastran.case.subcase_model)
    spc_arr, sup_arr = per_subcase[min(per_subcase)] if per_subcase else constraints(0)
    used_sup1 = {v[1] for sid, v in selects.items() if v[1] is not None and (sid in subcases or not subcases)}
    unused = sorted(set(bdf.suport1) - used_sup1)
    if unused:
        notes.append(f"SUPORT1 {', '.join(str(i) for i in unused)} ignored (selected by no subcase's case-control "
                     "SUPORT1)")

    def param(name, default):
        p = bdf.params.get(name)
        return default if p is None else p.values[0]

    wtmass = float(param("WTMASS", 1.0))
    aunits = float(param("AUNITS", 1.0))
    grdpnt = int(param("GRDPNT", -1))
    for name in bdf.params:
        if name not in ("WTMASS", "AUNITS", "GRDPNT", "POST", "AUTOSPC", "OPPHIPA", "BAILOUT"):
            notes.append(f"PARAM {name} ignored")

    n_el = len(E_ids)
    def arr(a, shape):
        return np.asarray(a, float).reshape(shape)

    frame = FrameSpec(
        node_ids=nids, xyz=xyz, cd=cd,
        elem_ids=np.array(E_ids, int), elem_nodes=np.array(E_nodes, int).reshape(n_el, 2),
        EA=arr(EA, n_el), GJ=arr(GJ, n_el), EI1=arr(EI1, n_el), EI2=arr(EI2, n_el), v=arr(V, (n_el, 3)),
        offset_a=arr(WA, (n_el, 3)), offset_b=arr(WB, (n_el, 3)), elem_mass_per_length=arr(MPL, n_el),
        GAs1=arr(GA1, n_el), GAs2=arr(GA2, n_el), elem_polar_inertia_per_length=arr(JP, n_el),
        mass_nodes=np.array(m_nodes, int), mass=arr(m_val, len(m_val)), mass_offset=arr(m_off, (len(m_val), 3)),
        mass_inertia=arr(m_I, (len(m_val), 3, 3)), rigid=tuple(rigid), extra_stiffness=extra_K, extra_mass=extra_M,
        mpc=mpc,
        spc_dofs=spc_arr, suport_dofs=sup_arr, wtmass=wtmass, source=src,
    )

    if structure_only:
        for note in notes:
            warnings.warn(TrimoptWarning(note, src), stacklevel=3)
        return frame

    # ------------------------------------------------------------------ aerodynamics
    a = bdf.aeros
    if a is None:
        raise ModelError("no AEROS card (static aeroelasticity needs it)", src, "AEROS")
    # SYMXZ / SYMXY are checked for the subcase that uses them (case-control AESYMXZ / AESYMXY override
    # them): trimopt.nastran.case.subcase_model
    acsid = _frame(coords, a.acsid, src, "AEROS ACSID")
    if not (np.allclose(acsid.axes[:, 1], [0.0, 1.0, 0.0], atol=1e-6) and abs(acsid.origin[1]) <= 1e-9 *
            max(1.0, float(np.abs(acsid.origin).max()))):
        raise ModelError("the aerodynamic coordinate system ACSID must have its xz plane in the basic xz plane (its "
                         "y axis along basic +y, its origin at y = 0: the plane of symmetry); its x axis, the flow, "
                         "may be any direction in that plane", src, "AEROS ACSID")
    aero = AeroReference(acsid, _frame(coords, a.rcsid, src, "AEROS RCSID"), float(a.cref), float(a.bref),
                         float(a.sref), int(a.sym_xz or 0), int(a.sym_xy or 0))

    panels = []
    for eid in sorted(bdf.caeros):
        ca = bdf.caeros[eid]
        if ca.type != "CAERO1":
            raise ModelError(f"{ca.type} is not supported (CAERO1 only)", src, f"{ca.type} {eid}")
        p = ca.pid_ref
        if getattr(p, "caero_body_ids", None):
            raise ModelError("PAERO1 interference bodies are not supported", src, f"PAERO1 {p.pid}")
        pts, _ = ca.panel_points_elements()
        ids = np.asarray(ca.box_ids, int)
        ns, nc = ids.shape
        P = np.asarray(pts, float).reshape(ns + 1, nc + 1, 3)
        corners = np.stack([P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]], axis=2)
        panels.append(AeroPanel(int(eid), ids, corners))
    if not panels:
        raise ModelError("no CAERO1 panel", src, "CAERO1")
    all_boxes = np.concatenate([p.box_ids.ravel() for p in panels])
    box_set = set(all_boxes.tolist())

    def box_range(caero, b1, b2, card):
        """The boxes of a spline: the rectangular block of CAERO1 ``caero``'s boxes (strips x chordwise rows) with
        BOX1 and BOX2 at its corners (Nastran's; for a block of whole strips, as most decks write it, the ids
        BOX1..BOX2). HA144B splines the aileron boxes 2005, 2006, 2011, 2012, 2017, 2018 by SPLINE1 2005..2018
        and the rest of CAERO1 2001 by SPLINE2 2001..2016."""
        pan = [p for p in panels if p.eid == caero]
        if not pan:
            raise ModelError(f"CAERO {caero} is not defined", src, card)
        grid = pan[0].box_ids  # (n_span, n_chord)
        where = [np.argwhere(grid == b) for b in (b1, b2)]
        if any(w.size == 0 for w in where) or b2 < b1:
            raise ModelError(f"boxes {b1}..{b2} are not boxes of CAERO1 {caero}", src, card)
        (s1, c1), (s2, c2) = where[0][0], where[1][0]
        block = grid[min(s1, s2):max(s1, s2) + 1, min(c1, c2):max(c1, c2) + 1]
        return np.sort(block.ravel())

    splines = []
    for sid in sorted(bdf.splines):
        s = bdf.splines[sid]
        card = f"{s.type} {sid}"
        if s.type not in ("SPLINE1", "SPLINE2"):
            raise ModelError(f"{s.type} is not supported (SPLINE1, SPLINE2)", src, card)
        if str(getattr(s, "usage", "BOTH") or "BOTH") != "BOTH":
            raise ModelError("USAGE other than BOTH is not supported", src, card)
        setg = int(s.setg)
        if setg not in bdf.sets:
            raise ModelError(f"SET1 {setg} is not defined", src, card)
        gids = np.array(sorted(bdf.sets[setg].ids), int)
        for g in gids:
            node(g, f"SET1 {setg}")
        boxes = box_range(int(s.caero), int(s.box1), int(s.box2), card)
        if s.type == "SPLINE1":
            if str(getattr(s, "method", "IPS") or "IPS") not in ("IPS", "TPS"):
                raise ModelError(f"SPLINE1 METH {s.method} is not supported", src, card)
            splines.append(Spline(int(sid), "SPLINE1", int(s.caero), boxes, gids, dz=float(s.dz or 0.0)))
        else:
            cid = int(s.cid or 0)
            splines.append(Spline(int(sid), "SPLINE2", int(s.caero), boxes, gids, dz=float(s.dz or 0.0),
                                  dtor=float(1.0 if s.dtor is None else s.dtor), frame=_frame(coords, cid, src, card),
                                  dthx=float(-1.0 if s.dthx is None else s.dthx),
                                  dthy=float(-1.0 if s.dthy is None else s.dthy)))

    def aelist(alid, card, name):
        if alid not in bdf.aelists:
            raise ModelError(f"{name}: AELIST {alid} is not defined", src, card)
        ids = np.array(sorted(bdf.aelists[alid].elements), int)
        missing = [int(b) for b in ids if b not in box_set]
        if missing:
            raise ModelError(f"{name}: AELIST {alid} names boxes {missing[:5]} that no CAERO1 defines (its deflection "
                             "and hinge moment need them)", src, card)
        return ids

    def hinge_frame(cid, card, name, field):
        if cid not in (0, None) and cid in coords and coords[cid].type not in ("CORD2R", "CORD1R"):
            raise ModelError(f"{name}: {field} {cid} ({coords[cid].type}) is not a rectangular system; the hinge "
                             "line is the y axis of a CORD2R/CORD1R", src, card)
        if cid not in (0, None) and cid not in coords:
            raise ModelError(f"{name}: {field} {cid} (the hinge-line coordinate system) is not defined", src, card)
        return _frame(coords, cid, src, card)

    controls = []
    for aid in sorted(bdf.aesurf):
        s = bdf.aesurf[aid]
        card = f"AESURF {aid}"
        name = f"AESURF {aid} {s.label}"
        raw = s.raw_fields()
        cid2, alid2 = raw[5], raw[6]
        f2 = b2 = None
        if cid2 not in (None, "") and alid2 not in (None, ""):
            f2, b2 = hinge_frame(int(cid2), card, name, "CID2"), aelist(int(alid2), card, name)
        lo = -np.pi / 2 if s.pllim is None else float(s.pllim)
        hi = np.pi / 2 if s.pulim is None else float(s.pulim)
        crefc = 1.0 if s.crefc is None else float(s.crefc)
        crefs = 1.0 if s.crefs is None else float(s.crefs)
        if not (crefc > 0.0 and crefs > 0.0):
            raise ModelError(f"{name}: CREFC = {crefc:g} and CREFS = {crefs:g} must be positive (the hinge-moment "
                             "coefficient's reference chord and area)", src, card)
        controls.append(ControlSurface(int(aid), str(s.label), hinge_frame(int(s.cid1), card, name, "CID1"),
                                       aelist(int(s.alid1), card, name), float(s.eff or 1.0), (lo, hi), f2, b2,
                                       crefc=crefc, crefs=crefs))
    aestat = tuple(str(s.label) for _, s in sorted(bdf.aestats.items()))
    aeparm, aelinks = _control_links(bdf, tuple(c.label for c in controls), aestat, src)

    monitor_points, grid_force_monitors, displacement_monitors = _monitor_points(
        bdf, coords, panels, set(bdf.elements), src, notes)
    aeconfig = "AEROSG2D"
    if cc is not None and 0 in cc.subcases and get(cc.subcases[0], "AECONFIG") is not None:
        aeconfig = str(get(cc.subcases[0], "AECONFIG")).strip().upper()

    trims = {}
    selected = {s.trim for s in subcases.values()}
    control_labels = tuple(c.label for c in controls)
    for tid, t in sorted(bdf.trims.items()):
        fixed = {str(lab).upper(): float(val) for lab, val in zip(t.labels, t.uxs)}
        aeqr = float(1.0 if t.aeqr is None else t.aeqr)
        trims[int(tid)] = TrimCard(int(tid), float(t.mach), float(t.q), fixed, aeqr)
        if int(tid) in selected:  # checked (and refused if need be) when its subcase is run
            continue
        problem = trim_problem(trims[int(tid)], aestat, control_labels, aeparm,
                               tuple(lk for lk in aelinks if lk.sid in (0, int(tid))))
        if problem:
            notes.append(f"TRIM {tid} (selected by no subcase) ignored: {problem}")

    # ------------------------------------------------------------------ DMI
    n_j = len(all_boxes)
    w2gj = fa2j = wkk = None
    for name, d in bdf.dmi.items():
        if name not in _DMI_USED:
            notes.append(f"DMI {name} ignored (not a SOL 144 aerodynamic correction)")
            continue
        card = f"DMI {name}"
        if d.is_complex:
            raise ModelError("complex DMI is not supported", src, card)
        rows, cols, vals = np.asarray(d.GCi, int) - 1, np.asarray(d.GCj, int) - 1, np.asarray(d.Real, float)
        if name in ("W2GJ", "FA2J"):
            if int(d.nrows) != n_j:
                raise ModelError(f"{name} has {d.nrows} rows, the model has {n_j} boxes", src, card)
            vec = np.zeros(n_j)
            sel = cols == 0
            vec[rows[sel]] = vals[sel]
            if np.any(cols > 0):
                notes.append(f"DMI {name}: only column 1 used")
            if name == "W2GJ":
                w2gj = vec
            else:
                fa2j = vec
        else:
            if int(d.nrows) != 2 * n_j:
                raise ModelError(f"WKK has {d.nrows} rows, the model has {2 * n_j} box dofs", src, card)
            if int(d.matrix_form) == 3:
                diag = np.zeros(2 * n_j)
                diag[rows] = vals
            else:
                M = np.zeros((2 * n_j, 2 * n_j))
                M[rows, cols] = vals
                if np.any(M - np.diag(np.diag(M))):
                    raise ModelError("a non-diagonal WKK is not supported", src, card)
                diag = np.diag(M).copy()
            wkk = diag
    if fa2j is not None and not np.any(fa2j):
        fa2j = None
    if wkk is not None and np.allclose(wkk, 1.0):
        wkk = None

    divergs = {int(sid): (int(d.nroots), tuple(float(m) for m in d.machs)) for sid, d in bdf.divergs.items()}
    model = NastranModel(source=src, frame=frame, panels=tuple(panels), splines=tuple(splines),
                         controls=tuple(controls), aestat=aestat, trims=trims, subcases=subcases, aero=aero,
                         w2gj=w2gj, fa2j=fa2j, wkk=wkk, aunits=aunits, grdpnt=grdpnt, title=title,
                         warnings=tuple(notes), monitor_points=monitor_points, aeconfig=aeconfig,
                         grid_force_monitors=grid_force_monitors, displacement_monitors=displacement_monitors,
                         divergs=divergs, aeparm=aeparm, aelinks=aelinks, mass_only=mass_only)
    for note in notes:
        warnings.warn(TrimoptWarning(note, src), stacklevel=2)
    return model
