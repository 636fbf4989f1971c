"""The ``[structure]`` table of a model file → :class:`ElasticWingSpec` (the stiffness description).

Only the data and its validation: the beam is built from it by :func:`trimopt.structure.wing.build_wing_beam`
(layout and units in :mod:`trimopt.structure.wing`). The model-file reader imports this module alone,
so that reading an aircraft with a ``[structure]`` table for a rigid trim does not load the beam FE.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from trimopt import tables
from trimopt.errors import ModelError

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
    tables.only(table, STRUCTURE_KEYS, file, "structure")
    surface = tables.string(table.get("surface", "wing"), file, "structure.surface")
    if surface not in surface_names:
        raise ModelError(f"no lifting surface {surface!r} (have {list(surface_names)})", file, "structure.surface")
    kw: dict[str, Any] = {}
    for key, positive in (("elastic_axis_xc", True), ("EI_flap_root", True), ("stiffness_exponent", False),
                          ("EI_lag_ratio", True), ("GJ_ratio", True), ("EA_ratio", True),
                          ("mass_per_length_root", False)):
        if key in table:
            kw[key] = tables.number(table[key], file, f"structure.{key}", positive=positive, nonnegative=True)
    if "elastic_axis_xc" in kw and not 0 < kw["elastic_axis_xc"] < 1:
        raise ModelError("must lie in (0, 1)", file, "structure.elastic_axis_xc")
    if "n_nodes" in table:
        kw["n_nodes"] = tables.integer(table["n_nodes"], file, "structure.n_nodes", minimum=3)
    if "inertial_relief" in table:
        kw["inertial_relief"] = tables.boolean(table["inertial_relief"], file, "structure.inertial_relief")
    if "point_xc" in table:
        pts = table["point_xc"]
        if not isinstance(pts, list) or len(pts) < 2 or not all(
                isinstance(p, (int, float)) and 0 <= p <= 1 for p in pts):
            raise ModelError("expected at least two chord fractions in [0, 1]", file, "structure.point_xc")
        kw["point_xc"] = tuple(float(p) for p in pts)
    return ElasticWingSpec(surface=surface, source=None if file is None else str(file), **kw)


__all__ = ["STRUCTURE_KEYS", "ElasticWingSpec", "structure_from_toml"]
