"""AVL's spanwise lattice of a surface: one distribution over the surface or one per section interval.

AVL's spacing functions themselves (``SPACER``/``CSPACER``) are trimopt's general lattice spacings,
:mod:`trimopt.aero.spacing`; this module applies AVL's rules for *which* distribution a surface gets.
"""

from __future__ import annotations

import numpy as np

from trimopt.aero.spacing import (
    avl_chord_fractions,
    avl_section_nodes,
    avl_span_fractions,
    nearest_nodes,
    snap_to_sections,
)
from trimopt.errors import ModelError


def avl_span_spacing(n_strips: int, pspace: float):
    """Spanwise strip nodes (n+1,) and control-point fractions (n,) of one AVL interval (``SPACER(2n+1)``)."""
    return avl_span_fractions(n_strips, pspace)


def avl_chord_spacing(nvc: int, cspace: float, claf: float = 1.0):
    """AVL's ``CSPACER``: chordwise panel nodes (nvc+1,), vortex (nvc,) and control points (nvc,)."""
    return avl_chord_fractions(nvc, cspace, claf)


def raw_section_lengths(surf) -> np.ndarray:
    """AVL's ``YZLEN`` of ``surf``: cumulative y–z distance of its sections as written, shape (k,) [file units].

    From the sections' ``Xle Yle Zle`` of the file (no SCALE, no TRANSLATE), in AVL's order and arithmetic
    (``YZLEN_i = YZLEN_(i-1) + sqrt(dy dy + dz dz)``).
    """
    le = np.array([s.le for s in surf.sections], dtype=float)
    d = np.diff(le[:, 1:], axis=0)
    return np.concatenate([[0.0], np.cumsum(np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]))])


def raw_section_eta(surf) -> np.ndarray:
    """Spanwise coordinate (0 .. 1) of the sections of ``surf`` as written, before SCALE, shape (k,).

    AVL's ``YZLEN`` (:func:`raw_section_lengths`) normalised by its total.
    """
    s = raw_section_lengths(surf)
    return s / s[-1] if s[-1] > 0.0 else s


def needs_raw_spacing(surf, eta_sec=None) -> bool:
    """True when the lattice's own layout of the surface-wide ``Nspan Sspace`` on the sections ``eta_sec`` (the
    trimopt surface's, 0 .. 1) would differ from AVL's, so the import must give AVL's strip edges explicitly.

    Either SCALE stretches y and z differently (AVL lays the strips out before SCALE), or an interior
    section lies (nearly) halfway between two strip edges and the lattice's nearest edge (in ``eta_sec``) is
    not the one AVL's arithmetic picks (:func:`trimopt.aero.spacing.avl_section_nodes`).
    """
    if not surf.nspan or len(surf.sections) <= 2:
        return False
    if not np.isclose(abs(surf.scale[1]), abs(surf.scale[2]), rtol=1e-12, atol=0.0):
        return True
    if eta_sec is None:
        return False
    avl = avl_section_nodes(raw_section_lengths(surf), surf.nspan, surf.sspace)
    own = nearest_nodes(avl_span_spacing(surf.nspan, surf.sspace)[0], eta_sec)
    return bool(np.any(avl != own))


def avl_span_distribution(surf, eta_sec: np.ndarray, file=None):
    """AVL's spanwise strip edges (N+1,) and control stations (N,) over a surface, in trimopt's ``eta``.

    Surface-level ``Nspanwise Sspace``: one distribution over the whole span, nodes then moved onto the
    interior sections (AVL's "fudge"; each section takes the node AVL's arithmetic picks), both in the arc length of the sections before SCALE (AVL's ``YZLEN``),
    mapped interval by interval onto ``eta_sec``; otherwise the sections' own ``Nspanwise Sspace`` per interval.
    """
    k = len(eta_sec)
    if surf.nspan:
        # AVL (MAKESURF) spaces and snaps in the arc length of the sections as written, before SCALE; each
        # interval's strips then keep their fractions of the interval on the scaled surface
        raw = raw_section_eta(surf)
        ypt, ycp = avl_span_spacing(surf.nspan, surf.sspace)
        # each section takes the edge AVL's own arithmetic picks (a section halfway between two edges)
        picked = avl_section_nodes(raw_section_lengths(surf), surf.nspan, surf.sspace)
        ypt, ycp = snap_to_sections(ypt, ycp, raw, what=f"surface {surf.name!r}", file=file, key=f"line {surf.line}",
                                    nodes=picked)
        eta = np.asarray(eta_sec, dtype=float)
        return np.interp(ypt, raw, eta), np.interp(ycp, raw, eta)
    nodes: list[np.ndarray] = [np.array([0.0])]
    cps: list[np.ndarray] = []
    for i in range(k - 1):
        sec = surf.sections[i]
        lo, hi = eta_sec[i], eta_sec[i + 1]
        if sec.nspan < 1:
            # an AVL gap without vortices: trimopt meshes it by widening the neighbouring strip
            if cps:
                nodes[-1] = nodes[-1].copy()
                nodes[-1][-1] = hi
            continue
        f, c = avl_span_spacing(sec.nspan, sec.sspace)
        if not cps:
            lo = 0.0  # leading gaps join the first run of strips
        nodes.append(lo + (hi - lo) * f[1:])
        cps.append(lo + (hi - lo) * c)
    if not cps:
        raise ModelError(f"surface {surf.name!r}: no spanwise vortices -- give 'Nspanwise Sspace' on the SURFACE "
                         "line or on the SECTION lines", file, f"line {surf.line}")
    return np.concatenate(nodes), np.concatenate(cps)
