"""Section properties of the PBARL / PBEAML cross-section library (MSC/NX Nastran Quick Reference Guide).

Nastran turns a PBARL into an equivalent PBAR and a PBEAML into an equivalent PBEAM (NX prints them: "USER
INFORMATION MESSAGE 4379 … THE USER SUPPLIED PBEAML BULK DATA ENTRIES ARE REPLACED BY THE FOLLOWING PBEAM
ENTRIES"). Only what the stick FE uses is computed here: the area ``A``, the area moments ``I1`` (plane 1,
``∫ y² dA`` about the centroidal element z axis), ``I2`` (``∫ z² dA``) and the torsion constant ``J``.

Axes as in the Quick Reference Guide's figures: the element y axis is "up" in the figures, z horizontal.

* ``ROD``  — DIM1 radius r: ``A = πr²``, ``I1 = I2 = πr⁴/4``, ``J = πr⁴/2``.
* ``TUBE`` — DIM1 outer radius, DIM2 inner radius: the annulus, ``J = I1 + I2``.
* ``BAR``  — DIM1 width (along z), DIM2 height (along y): ``I1 = b h³/12``, ``I2 = h b³/12``; ``J`` is the
  rectangle's approximation (Roark) ``J = a c³ (1/3 − 0.21 (c/a)(1 − c⁴/(12 a⁴)))`` with a ≥ c the longer and
  shorter side (within 0.5 % of the exact series).
* ``BOX``  — DIM1 width (z), DIM2 height (y), DIM3 thickness of the top and bottom walls (along y), DIM4
  of the side walls (along z): ``A = b h − (b − 2 t₄)(h − 2 t₃)``, ``I1``, ``I2`` of the hollow rectangle, and
  Bredt's thin-walled closed-section ``J = 2 t₃ t₄ (b − t₄)² (h − t₃)² / (b t₄ + h t₃ − t₃² − t₄²)`` (the
  wall centre lines) — what NX Nastran 8.5 prints for AEROBEAM's BOX 6 × 1 × 0.1 × 0.1: ``J = 0.8292971``.
  Its shear factors (a PBEAML's equivalent PBEAM K1/K2): the side walls' share of the area for plane 1,
  ``K1 = 2 t₄ (h − 2 t₃)/A``, the top and bottom walls' for plane 2, ``K2 = 2 t₃ (b − 2 t₄)/A`` (NX's printed
  0.1176471 / 0.8529412). The other types return no shear factors (no public f06 prints them).
* ``I``    — DIM1 height h (y), DIM2 bottom flange width a, DIM3 top flange width b, DIM4 web thickness
  t_w, DIM5 bottom flange thickness t_a, DIM6 top flange thickness t_b: three rectangles, ``I1`` about
  the centroid, ``J = (a t_a³ + b t_b³ + (h − (t_a + t_b)/2) t_w³)/3`` (open thin-walled section, the web
  between the flange mid-planes).

Everything is in the deck's length unit (areas L², moments L⁴).
"""

from __future__ import annotations

import numpy as np

from trimopt.errors import ModelError

#: Number of dimensions DIM1..DIMn per supported section type.
N_DIM = {"ROD": 1, "TUBE": 2, "BAR": 2, "BOX": 4, "I": 6}


def _rect_torsion(a, c):
    """Approximate torsion constant of solid rectangles with sides ``a``, ``c`` (any order, arrays) [L⁴]."""
    lo, hi = np.minimum(a, c), np.maximum(a, c)
    return hi * lo**3 * (1.0 / 3.0 - 0.21 * (lo / hi) * (1.0 - lo**4 / (12.0 * hi**4)))


def section_properties(kind: str, dims, *, source: str | None = None, card: str | None = None) -> dict:
    """``A``, ``I1``, ``I2``, ``J`` of a PBARL / PBEAML section from its dimensions.

    Parameters
    ----------
    kind : str
        The TYPE field (``ROD``, ``TUBE``, ``BAR``, ``BOX``, ``I``).
    dims : array_like, (n_dim,) or (n_stations, n_dim)
        DIM1..DIMn [L] (one row per PBEAML station).
    source, card : str, optional
        File and card (e.g. ``"PBEAML 101"``) named in a ModelError.

    Returns
    -------
    dict
        ``{"A": [L²], "I1": [L⁴], "I2": [L⁴], "J": [L⁴]}``, each of the shape of ``dims`` without its last
        axis; a BOX also ``"K1"``, ``"K2"`` (shear factors, dimensionless).

    Raises
    ------
    ModelError
        An unsupported type, the wrong number of dimensions, a non-positive dimension or walls that do not
        fit (a BOX with ``DIM1 ≤ 2 DIM4``, a TUBE with ``DIM2 ≥ DIM1``, an I with ``DIM1 ≤ DIM5 + DIM6``).
    """
    kind = str(kind).strip().upper()
    shear = None
    if kind not in N_DIM:
        raise ModelError(f"cross-section TYPE {kind} is not supported (supported: {', '.join(N_DIM)})", source, card)
    d = np.asarray(dims, float)
    if d.shape[-1:] != (N_DIM[kind],):
        raise ModelError(f"TYPE {kind} needs {N_DIM[kind]} dimensions, the card has {d.shape[-1] if d.ndim else 0}",
                         source, card)
    positive = d >= 0.0 if kind == "TUBE" else d > 0.0  # a TUBE's inner radius may be 0 (a ROD)
    if kind == "TUBE":
        positive[..., 0] = d[..., 0] > 0.0
    if not np.all(positive):
        raise ModelError(f"TYPE {kind} dimensions must be positive: {d.tolist()}", source, card)
    if kind == "ROD":
        r = d[..., 0]
        A, I1 = np.pi * r**2, np.pi * r**4 / 4.0
        I2, J = I1, 2.0 * I1
    elif kind == "TUBE":
        ro, ri = d[..., 0], d[..., 1]
        if np.any(ri >= ro):
            raise ModelError(f"TUBE inner radius DIM2 must be below the outer radius DIM1: {d.tolist()}", source, card)
        A, I1 = np.pi * (ro**2 - ri**2), np.pi * (ro**4 - ri**4) / 4.0
        I2, J = I1, 2.0 * I1
    elif kind == "BAR":
        b, h = d[..., 0], d[..., 1]
        A, I1, I2, J = b * h, b * h**3 / 12.0, h * b**3 / 12.0, _rect_torsion(b, h)
    elif kind == "BOX":
        b, h, t3, t4 = (d[..., i] for i in range(4))
        if np.any(b <= 2.0 * t4) or np.any(h <= 2.0 * t3):
            raise ModelError(f"BOX walls do not fit: DIM1 > 2 DIM4 and DIM2 > 2 DIM3 needed, {d.tolist()}", source, card)
        bi, hi = b - 2.0 * t4, h - 2.0 * t3
        A = b * h - bi * hi
        I1 = (b * h**3 - bi * hi**3) / 12.0
        I2 = (h * b**3 - hi * bi**3) / 12.0
        J = 2.0 * t3 * t4 * (b - t4) ** 2 * (h - t3) ** 2 / (b * t4 + h * t3 - t3**2 - t4**2)
        # shear: the side walls carry plane 1's (along y), the top and bottom walls plane 2's (NX's printed
        # PBEAM of AEROBEAM's BOXes: K1 0.1176471 / 0.1304348, K2 0.8529412 / 0.8550724)
        shear = (2.0 * t4 * hi / A, 2.0 * t3 * bi / A)
    else:  # I
        h, a, b, tw, ta, tb = (d[..., i] for i in range(6))
        hw = h - ta - tb  # clear web height
        if np.any(hw <= 0.0):
            raise ModelError(f"I flanges do not fit: DIM1 > DIM5 + DIM6 needed, {d.tolist()}", source, card)
        if np.any(tw > np.minimum(a, b)):
            raise ModelError(f"I web DIM4 wider than a flange (DIM2, DIM3): {d.tolist()}", source, card)
        # rectangles (area, centroid height y from the bottom, own I about its centroid in y and in z)
        areas = np.stack([a * ta, tw * hw, b * tb], axis=-1)
        ys = np.stack([ta / 2.0, ta + hw / 2.0, h - tb / 2.0], axis=-1)
        own1 = np.stack([a * ta**3, tw * hw**3, b * tb**3], axis=-1) / 12.0
        own2 = np.stack([ta * a**3, hw * tw**3, tb * b**3], axis=-1) / 12.0
        A = areas.sum(axis=-1)
        yc = (areas * ys).sum(axis=-1) / A
        I1 = (own1 + areas * (ys - yc[..., None]) ** 2).sum(axis=-1)
        I2 = own2.sum(axis=-1)  # all three centred on the web's axis
        J = (a * ta**3 + b * tb**3 + (h - 0.5 * (ta + tb)) * tw**3) / 3.0
    out = {"A": A, "I1": I1, "I2": I2, "J": J}
    if shear is not None:
        out["K1"], out["K2"] = shear
    return out
