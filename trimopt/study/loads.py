"""The loads envelope of a sweep (sweep-file key ``loads = true``): the root loads of every surface half at
every trimmed point, and their extremes over the sweep.

At each successful point of a vortex-lattice case the worker evaluates the trimmed state's section loads
(:func:`trimopt.post.state.trimmed_state`: one more lattice solve, or on the elastic routes one more
structural solve at the trimmed state) and keeps only the root cut's shear, bending and torsion of every
surface half (:meth:`~trimopt.post.state.TrimmedState.root_loads`) as a few floats under ``"loads"`` in the
point's outcome, so that what crosses the worker pipes stays small. The columns carry their units:
``wing_root_shear_N``, ``wing_root_bending_Nm``, ``wing_root_torsion_Nm``, and ``wing_mirror_…`` for the
mirror half. A failure of the loads evaluation leaves the trim as it is and is recorded as the point's
``loads_error``. :func:`loads_summary` takes the envelope from the records: for each column its minimum and
maximum and the point (with its parameter values) where each occurs.
"""

from __future__ import annotations

import time

import numpy as np

from trimopt.errors import ModelError
from trimopt.post.state import trimmed_state

#: The root loads recorded per surface half: (quantity of :meth:`TrimmedState.root_loads`, unit in the column
#: name).
QUANTITIES = (("shear", "N"), ("bending", "Nm"), ("torsion", "Nm"))


def column_name(half: str, quantity: str) -> str:
    """The results column of one root load, e.g. ``column_name("wing_mirror", "bending")`` is
    ``"wing_mirror_root_bending_Nm"`` (:data:`QUANTITIES` gives the unit)."""
    unit = dict(QUANTITIES)[quantity]
    return f"{half}_root_{quantity}_{unit}"


def surface_halves(lattice) -> list[str]:
    """The surface halves of a lattice in the order of its section loads: each surface's name (the defined
    half), followed by ``name_mirror`` where the surface has a mirror image.

    Parameters
    ----------
    lattice : trimopt.aero.lattice.Lattice

    Returns
    -------
    list of str
    """
    names = lattice.surface_names
    code = np.unique(np.asarray(lattice.strip_surface) * 2 + (np.asarray(lattice.strip_side) == -1))
    return [f"{names[c // 2]}{'_mirror' if c % 2 else ''}" for c in code.tolist()]


def loads_columns(spec, case) -> list[str]:
    """The root-load columns of a sweep with ``loads = true``, from its loaded case.

    Parameters
    ----------
    spec : trimopt.study.sweep.SweepSpec
    case : trimopt.case.Case
        A loaded case of the sweep (the check's).

    Returns
    -------
    list of str
        :func:`column_name` of every surface half and quantity, half by half.

    Raises
    ------
    ModelError
        Naming the sweep file and ``loads``, when the case's aerodynamics have no vortex lattice.
    """
    aircraft = case.model.aircraft
    if aircraft.aero_model != "vlm":
        raise ModelError("loads = true needs a vortex-lattice aircraft for its section loads; the case's "
                         f"aerodynamics are {aircraft.aero_model!r}", spec.path, "loads")
    return [column_name(half, q) for half in surface_halves(aircraft.aero.lattice) for q, _ in QUANTITIES]


def point_loads(case, result) -> dict:
    """The root loads of a trimmed point, as they go into its outcome; never raises.

    Parameters
    ----------
    case : trimopt.case.Case
        The case that trimmed the point, at the point's values.
    result : trimopt.trim.result.TrimResult

    Returns
    -------
    dict
        ``loads`` (column -> value [N] or [N m], None for a failed trim or a failed evaluation),
        ``load_content`` (:attr:`~trimopt.post.state.TrimmedState.load_content`: whether the wing's inertia is
        in them), ``loads_error`` (``"Type: message"`` of a failed evaluation, else None) and
        ``loads_wall_time`` [s].
    """
    out: dict = {"loads": None, "load_content": None, "loads_error": None, "loads_wall_time": 0.0}
    if not result.success:
        return out
    t0 = time.perf_counter()
    try:
        state = trimmed_state(case, result)
        root = state.root_loads()
        out["loads"] = {column_name(half, q): root[half][q] for half in root for q, _ in QUANTITIES}
        out["load_content"] = state.load_content
    except Exception as err:  # noqa: BLE001 - the trim stands; the loads of this point are missing
        out["loads_error"] = f"{type(err).__name__}: {err}"
    out["loads_wall_time"] = time.perf_counter() - t0
    return out


def loads_summary(records, columns) -> dict:
    """The loads envelope of a sweep's records.

    Parameters
    ----------
    records : iterable of dict
        The point records (as in the results JSON lines).
    columns : list of str
        The root-load columns (:func:`loads_columns`).

    Returns
    -------
    dict
        ``columns``; ``content``: the distinct ``load_content`` of the points; ``n_points``: points with
        loads; ``n_failed`` and ``failed`` (``point``, ``parameters``, ``message``): successful trims whose
        loads evaluation failed; ``envelope``: per column with a finite value ``min``, ``min_point``,
        ``min_parameters``, ``max``, ``max_point``, ``max_parameters`` (the lowest point index on a tie), in
        the column's unit.
    """
    recs = sorted(records, key=lambda r: int(r["point"]))
    with_loads = [r for r in recs if r.get("loads")]
    failed = [{"point": r["point"], "parameters": r.get("parameters", {}), "message": r["loads_error"]}
              for r in recs if r.get("loads_error")]
    envelope = {}
    if with_loads:
        table = np.array([[float(r["loads"].get(c, np.nan)) for c in columns] for r in with_loads]).reshape(
            len(with_loads), len(columns))
        finite = np.isfinite(table)
        low = np.argmin(np.where(finite, table, np.inf), axis=0)  # the first index of the extreme: lowest point
        high = np.argmax(np.where(finite, table, -np.inf), axis=0)
        for j, col in enumerate(columns):
            if not finite[:, j].any():
                continue
            lo, hi = with_loads[int(low[j])], with_loads[int(high[j])]
            envelope[col] = {"min": float(table[low[j], j]), "min_point": lo["point"],
                             "min_parameters": lo.get("parameters", {}),
                             "max": float(table[high[j], j]), "max_point": hi["point"],
                             "max_parameters": hi.get("parameters", {})}
    content = list(dict.fromkeys(r.get("load_content") for r in with_loads if r.get("load_content")))
    return {"columns": list(columns), "content": content, "n_points": len(with_loads), "n_failed": len(failed),
            "failed": failed, "envelope": envelope}


__all__ = ["QUANTITIES", "column_name", "loads_columns", "loads_summary", "point_loads", "surface_halves"]
