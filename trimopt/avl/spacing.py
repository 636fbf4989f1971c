"""AVL's spanwise lattice of a surface: one distribution over the surface or one per section interval.

AVL's spacing functions themselves (``SPACER``/``CSPACER``) are trimopt's general lattice spacings,
:mod:`trimopt.aero.spacing`; this module applies AVL's rules for *which* distribution a surface gets.
"""

from __future__ import annotations

import numpy as np

from trimopt.aero.spacing import avl_chord_fractions, avl_span_fractions, snap_to_sections
from trimopt.errors import ModelError


def avl_span_spacing(n_strips: int, pspace: float):
    """Spanwise strip nodes (n+1,) and control-point fractions (n,) of one AVL interval (``SPACER(2n+1)``)."""
    return avl_span_fractions(n_strips, pspace)


def avl_chord_spacing(nvc: int, cspace: float, claf: float = 1.0):
    """AVL's ``CSPACER``: chordwise panel nodes (nvc+1,), vortex (nvc,) and control points (nvc,)."""
    return avl_chord_fractions(nvc, cspace, claf)


def avl_span_distribution(surf, eta_sec: np.ndarray, file=None):
    """AVL's spanwise strip edges (N+1,) and control stations (N,) over a surface, in trimopt's ``eta``.

    Surface-level ``Nspanwise Sspace``: one distribution over the whole span, nodes then moved onto the
    interior sections (AVL's "fudge"); otherwise the sections' own ``Nspanwise Sspace`` per interval.
    """
    k = len(eta_sec)
    if surf.nspan:
        ypt, ycp = avl_span_spacing(surf.nspan, surf.sspace)
        return snap_to_sections(ypt, ycp, eta_sec, what=f"surface {surf.name!r}", file=file, key=f"line {surf.line}")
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
