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

The beam of the starboard half is built with :func:`trimopt.structure.beam.wing_beam_spec`; the port
half is its mirror image (solved with mirrored loads, see :mod:`trimopt.fsi.coupling`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trimopt.errors import ModelError
from trimopt.structure.beam import BeamModel, wing_beam_spec

STRUCTURE_KEYS = {"surface", "elastic_axis_xc", "n_nodes", "EI_flap_root", "stiffness_exponent", "EI_lag_ratio",
                  "GJ_ratio", "EA_ratio", "mass_per_length_root", "inertial_relief", "point_xc", "source_note"}


@dataclass(frozen=True)
class ElasticWingSpec:
    """Stiffness description of one elastic lifting surface (see the module docstring for units)."""

    surface: str
    elastic_axis_xc: float = 0.38
    n_nodes: int = 25
    EI_flap_root: float = 1.0e11
    stiffness_exponent: float = 3.0
    EI_lag_ratio: float = 10.0
    GJ_ratio: float = 0.6
    EA_ratio: float = 50.0
    mass_per_length_root: float = 0.0
    inertial_relief: bool = False
    point_xc: tuple = (0.0, 0.38, 1.0)
    source: str | None = None


def structure_from_toml(table: dict, surface_names, file=None) -> ElasticWingSpec:
    """Validate a ``[structure]`` table; errors name the file and ``structure.<key>``."""
    if not isinstance(table, dict):
        raise ModelError("expected a table", file, "structure")
    unknown = sorted(set(table) - STRUCTURE_KEYS)
    if unknown:
        raise ModelError(f"unknown key; expected one of {sorted(STRUCTURE_KEYS)}", file, f"structure.{unknown[0]}")
    surface = table.get("surface", "wing")
    if surface not in surface_names:
        raise ModelError(f"no lifting surface {surface!r} (have {list(surface_names)})", file, "structure.surface")
    kw = {}
    for key, positive in (("elastic_axis_xc", True), ("EI_flap_root", True), ("stiffness_exponent", False),
                          ("EI_lag_ratio", True), ("GJ_ratio", True), ("EA_ratio", True),
                          ("mass_per_length_root", False)):
        if key in table:
            v = table[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise ModelError(f"expected a finite number, got {v!r}", file, f"structure.{key}")
            if (positive and v <= 0) or v < 0:
                raise ModelError(f"must be {'positive' if positive else 'non-negative'}, got {v!r}", file,
                                 f"structure.{key}")
            kw[key] = float(v)
    if "elastic_axis_xc" in kw and not 0 < kw["elastic_axis_xc"] < 1:
        raise ModelError("must lie in (0, 1)", file, "structure.elastic_axis_xc")
    if "n_nodes" in table:
        n = table["n_nodes"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 3:
            raise ModelError(f"expected an integer >= 3, got {n!r}", file, "structure.n_nodes")
        kw["n_nodes"] = n
    if "inertial_relief" in table:
        if not isinstance(table["inertial_relief"], bool):
            raise ModelError("expected true or false", file, "structure.inertial_relief")
        kw["inertial_relief"] = table["inertial_relief"]
    if "point_xc" in table:
        pts = table["point_xc"]
        if not isinstance(pts, list) or len(pts) < 2 or not all(
                isinstance(p, (int, float)) and 0 <= p <= 1 for p in pts):
            raise ModelError("expected at least two chord fractions in [0, 1]", file, "structure.point_xc")
        kw["point_xc"] = tuple(float(p) for p in pts)
    return ElasticWingSpec(surface=surface, source=None if file is None else str(file), **kw)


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
