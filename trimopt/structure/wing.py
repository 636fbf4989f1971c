"""Elastic wing of a model file: the ``[structure]`` table → a clamped beam along the elastic axis.

Model-file layout (SI)::

    [structure]
    surface = "wing"            # the lifting surface that is elastic (mirrored: both halves)
    elastic_axis_xc = 0.38      # chord fraction of the elastic axis
    n_nodes = 25                # beam nodes per half (root clamped, as in the paper)
    EI_flap_root = 2.0e11       # N m^2, out-of-plane bending stiffness at the root section
    stiffness_exponent = 3.0    # EI, GJ, EA scale as (c / c_root)^exponent along the span
    EI_lag_ratio = 10.0         # EI_lag / EI_flap (in-plane bending)
    GJ_ratio = 0.6              # GJ / EI_flap
    EA_ratio = 50.0             # EA / EI_flap [1/m^2]
    mass_per_length_root = 0.0  # kg/m, for inertial relief (0: none), same scaling with exponent 2
    inertial_relief = false
    point_xc = [0.0, 0.38, 1.0] # rib points tied to each node (leading edge, axis, trailing edge)

The table is read into an :class:`ElasticWingSpec` by :mod:`trimopt.structure.wing_spec` (re-exported
here; the model-file reader imports only that, so a model file with a ``[structure]`` table loads
without the beam). The beam of the starboard half is built with :func:`wing_beam_spec`; the port
half is its mirror image (solved with mirrored loads, see :mod:`trimopt.fsi.coupling`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from trimopt.errors import ModelError
from trimopt.structure.beam import BeamModel, BeamSpec, _finite_array
from trimopt.structure.wing_spec import (  # noqa: F401  (the table reader, re-exported)
    STRUCTURE_KEYS,
    ElasticWingSpec,
    structure_from_toml,
)


def _station_values(value, key, s_st, s_mid, y_mid, source, positive):
    """Evaluate a property given as scalar, callable of y, or station array at element midpoints."""
    if callable(value):
        try:
            out = np.asarray(value(y_mid), dtype=float)
        except Exception as err:  # noqa: BLE001 - user callable, report it as bad input
            raise ModelError(f"callable failed: {err}", file=source, key=key) from err
        out = np.broadcast_to(out, y_mid.shape).copy()
    else:
        arr = _finite_array(value, key, source)
        if arr.ndim == 0:
            out = np.full(s_mid.shape, float(arr))
        elif arr.shape == s_st.shape:
            out = np.interp(s_mid, s_st, arr)
        else:
            raise ModelError(
                f"expected a scalar, a callable of y or shape {s_st.shape} at the stations, "
                f"got shape {arr.shape}",
                file=source,
                key=key,
            )
    if not np.all(np.isfinite(out)):
        raise ModelError("contains NaN or infinite values", file=source, key=key)
    if positive and np.any(out <= 0):
        raise ModelError("must be strictly positive", file=source, key=key)
    if not positive and np.any(out < 0):
        raise ModelError("must not be negative", file=source, key=key)
    return out


def wing_beam_spec(
    le_points_g,
    chords,
    elastic_axis_xc,
    EI_flap: float | np.ndarray | Callable,
    EI_lag: float | np.ndarray | Callable,
    GJ: float | np.ndarray | Callable,
    EA: float | np.ndarray | Callable,
    n_nodes: int,
    *,
    twist=None,
    mass_per_length=None,
    torsional_inertia=None,
    point_xc=(0.0, 1.0),
    up_g=(0.0, 0.0, 1.0),
    source: str | None = None,
) -> BeamSpec:
    """Build a :class:`BeamSpec` for a wing from spanwise stations (root first).

    The elastic axis joins the points ``LE + xc c d`` of the stations (straight between stations), with
    chord direction ``d = (cos t, 0, -sin t)`` (streamwise, rotated nose-up by the jig twist ``t``).
    Every station is a node; the remaining elements are shared among the segments in proportion to
    their length. At each node, rib points at the chord fractions ``point_xc`` (default: LE and TE) are
    tied to the node, with chord, twist and ``elastic_axis_xc`` interpolated linearly along the axis.

    Parameters
    ----------
    le_points_g : array_like, shape (k, 3)
        Leading-edge points of the stations [m], geometry axes, ``k >= 2``.
    chords : array_like, shape (k,)
        Streamwise chords [m], positive.
    elastic_axis_xc : float or array_like, shape (k,)
        Chordwise position of the elastic axis as a fraction of the chord (e.g. 0.40).
    EI_flap, EI_lag, GJ, EA : float, array_like (k,) or callable
        Stiffnesses [N m^2, N m^2, N m^2, N]: uniform, at the stations (interpolated linearly along the
        axis) or a callable of the signed geometry ``y`` [m] (evaluated at element midpoints).
    n_nodes : int
        Number of beam nodes, ``>= k``.
    twist : array_like, shape (k,), optional
        Jig twist at the stations [rad], positive nose-up. Default zero.
    mass_per_length, torsional_inertia : float, array_like (k,) or callable, optional
        [kg/m] and [kg m], as for the stiffnesses.
    point_xc : sequence of float
        Chord fractions of the rib points at every node. Point ``i * len(point_xc) + j`` sits at
        fraction ``point_xc[j]`` of node ``i``'s rib. Empty for no points.
    up_g : array_like, shape (3,)
        Reference up vector of the element frames.
    source : str, optional
        File name for error messages.

    Returns
    -------
    BeamSpec
    """
    le = _finite_array(le_points_g, "le_points_g", source)
    if le.ndim != 2 or le.shape[1] != 3 or le.shape[0] < 2:
        raise ModelError(f"expected shape (k, 3) with k >= 2, got {le.shape}", file=source,
                         key="le_points_g")
    k = le.shape[0]

    def station_array(value, key, default=None):
        arr = _finite_array(default if value is None else value, key, source)
        arr = np.broadcast_to(arr, (k,)).copy() if arr.ndim == 0 else arr
        if arr.shape != (k,):
            raise ModelError(f"expected shape ({k},), got {arr.shape}", file=source, key=key)
        return arr

    c = station_array(chords, "chords")
    if np.any(c <= 0):
        raise ModelError("must be strictly positive", file=source, key="chords")
    xc = station_array(elastic_axis_xc, "elastic_axis_xc")
    if np.any((xc < 0) | (xc > 1)):
        raise ModelError("must lie in [0, 1]", file=source, key="elastic_axis_xc")
    tw = station_array(twist, "twist", default=0.0)
    pxc = _finite_array(point_xc, "point_xc", source).ravel()

    def chord_dir(t):
        t = np.atleast_1d(t)
        return np.stack([np.cos(t), np.zeros_like(t), -np.sin(t)], axis=1)

    ea_st = le + (xc * c)[:, None] * chord_dir(tw)
    seg = np.linalg.norm(np.diff(ea_st, axis=0), axis=1)
    if np.any(seg <= 1e-12 * max(float(np.max(np.abs(ea_st))), 1.0)):
        raise ModelError("two consecutive stations coincide", file=source, key="le_points_g")
    if not isinstance(n_nodes, (int, np.integer)) or n_nodes < k:
        raise ModelError(f"need an integer >= the number of stations ({k})", file=source,
                         key="n_nodes")
    n_el = int(n_nodes) - 1
    # Elements per segment: at least one each, the rest by largest remainder in proportion to length.
    extra = n_el - (k - 1)
    share = seg / seg.sum() * extra
    per_seg = 1 + np.floor(share).astype(int)
    left = n_el - per_seg.sum()
    per_seg[np.argsort(-(share - np.floor(share)))[:left]] += 1

    s_st = np.concatenate([[0.0], np.cumsum(seg)])
    s_nodes = np.concatenate(
        [np.linspace(s_st[i], s_st[i + 1], per_seg[i] + 1)[:-1] for i in range(k - 1)] + [s_st[-1:]]
    )  # loop over the k stations (a handful), not over elements
    nodes = np.stack([np.interp(s_nodes, s_st, ea_st[:, j]) for j in range(3)], axis=1)
    c_n, xc_n, tw_n = (np.interp(s_nodes, s_st, v) for v in (c, xc, tw))
    s_mid = 0.5 * (s_nodes[:-1] + s_nodes[1:])
    y_mid = 0.5 * (nodes[:-1, 1] + nodes[1:, 1])

    props = {}
    for key, val in (("EI_flap", EI_flap), ("EI_lag", EI_lag), ("GJ", GJ), ("EA", EA)):
        props[key] = _station_values(val, key, s_st, s_mid, y_mid, source, positive=True)
    for key, val in (("mass_per_length", mass_per_length), ("torsional_inertia", torsional_inertia)):
        props[key] = None if val is None else _station_values(val, key, s_st, s_mid, y_mid, source,
                                                               positive=False)

    n = nodes.shape[0]
    if pxc.size:
        offsets = ((pxc[None, :] - xc_n[:, None]) * c_n[:, None])[:, :, None] * chord_dir(tw_n)[:, None]
        point_nodes = np.repeat(np.arange(n), pxc.size)
        point_offsets = offsets.reshape(-1, 3)
    else:
        point_nodes, point_offsets = np.zeros(0, dtype=int), np.zeros((0, 3))  # no off-axis points
    return BeamSpec(nodes_g=nodes, up_g=up_g, point_nodes=point_nodes, point_offsets_g=point_offsets,
                    source=source, **props)


def build_wing_beam(spec: ElasticWingSpec, surface) -> BeamModel:
    """Beam model of the starboard half of ``surface`` (a mirrored :class:`LiftingSurface`).

    Stiffness at span position y: ``EI_flap(y) = EI_flap_root (c(y)/c_root)^exponent``, the other
    stiffnesses in fixed ratio, mass per length with exponent 2.
    """
    sections = surface.sections
    le = np.array([np.asarray(s.le, float) for s in sections])
    chords = np.array([float(s.chord) for s in sections])
    twist = np.array([float(s.twist) for s in sections])
    if np.any(le[:, 1] < -1e-12):
        raise ModelError("the elastic surface must be defined on the starboard side (y >= 0)", spec.source,
                         "structure.surface")
    y_st, c_root, k = le[:, 1], chords[0], spec.stiffness_exponent

    def chord_at(y):
        return np.interp(np.abs(np.asarray(y, float)), y_st, chords)

    def law(scale, exponent=k):
        return lambda y: scale * (chord_at(y) / c_root) ** exponent

    EI = spec.EI_flap_root
    mass = law(spec.mass_per_length_root, 2.0) if spec.mass_per_length_root > 0 else None
    beam_spec = wing_beam_spec(
        le, chords, spec.elastic_axis_xc, law(EI), law(EI * spec.EI_lag_ratio), law(EI * spec.GJ_ratio),
        law(EI * spec.EA_ratio), spec.n_nodes, twist=twist, mass_per_length=mass, point_xc=spec.point_xc,
        source=spec.source)
    return BeamModel(beam_spec)
