"""The loads envelope of a sweep (sweep-file key ``loads``): the cutting loads of every surface half at its
monitor stations at every trimmed point, their extremes over the sweep and the correlated loads.

``loads = true`` monitors the root cut of every surface half; ``loads = { stations = [0.0, 0.35, 0.7] }`` cuts
every half at these fractions ``eta`` of its span (root cut 0, tip 1), and ``[loads.stations]`` with a list per
surface name (``wing = [0.0, 0.35, 0.7]``, ``htail = [0.0]``) only the surfaces it names
(:class:`~trimopt.study.sweep.LoadsSpec`).

At each successful point of a vortex-lattice case the worker evaluates the trimmed state's section loads
(:func:`trimopt.post.state.trimmed_state`: one more lattice solve, or on the elastic routes one more
structural solve at the trimmed state) with the cuts at the stations in the same pass
(:attr:`~trimopt.post.state.TrimmedState.stations`: the panel forces outboard of the cut about the load
reference axis, bending and torsion about the direction of the axis segment the station lies in, the outboard
one on a kink; the root cut bit for bit that of :meth:`~trimopt.post.state.TrimmedState.root_loads`); only the
shear, bending and torsion of every station cross the worker pipes, as a few floats under ``"loads"`` in the
point's outcome. The columns carry the station and their units: ``wing_root_shear_N``,
``wing_root_bending_Nm``, ``wing_root_torsion_Nm`` at the root (the columns of ``loads = true``),
``wing_eta0.35_bending_Nm`` at ``eta = 0.35``, and ``wing_mirror_…`` for the mirror half. A failure of the loads
evaluation leaves the trim as it is and is recorded as the point's ``loads_error``.

:func:`loads_summary` takes the envelope from the records: for each column its minimum and maximum and the
point (with its parameter values) where each occurs, and for each monitor station (a half at a station) the
correlated loads of its six extremes: the shear, bending and torsion at the point of the highest and the
lowest of each (the table a loads engineer sizes a station from). :func:`loads_lines` prints it,
:func:`convex_hull` gives the outline of a station's loads in the plane of two of them (the "potato" of
:func:`trimopt.study.plots.plot_potato`), whose corners hold every extreme of any combination of the two.
"""

from __future__ import annotations

import re
import time

import numpy as np

from trimopt.aero.section_loads import half_name
from trimopt.errors import ModelError
from trimopt.post.state import trimmed_state
from trimopt.study.sweep import ROOT_LOADS, LoadsSpec

#: The loads recorded per surface half and station: (quantity of :class:`~trimopt.aero.section_loads.SectionLoads`,
#: unit in the column name).
QUANTITIES = (("shear", "N"), ("bending", "Nm"), ("torsion", "Nm"))
_COLUMN = re.compile(r"^(?P<half>.+)_(?P<station>root|eta[0-9.e+-]+)_(?P<quantity>shear|bending|torsion)_(?:N|Nm)$")


def station_label(station: float) -> str:
    """The station's part of a column name: ``"root"`` for 0, else ``"eta"`` and the fraction as written
    (``station_label(0.35)`` is ``"eta0.35"``)."""
    eta = float(station)
    return "root" if eta == 0.0 else f"eta{eta!r}"


def column_name(half: str, quantity: str, station: float = 0.0) -> str:
    """The results column of one load at one station, e.g. ``column_name("wing_mirror", "bending")`` is
    ``"wing_mirror_root_bending_Nm"``, ``column_name("wing", "shear", 0.35)`` is ``"wing_eta0.35_shear_N"``
    (:data:`QUANTITIES` gives the unit)."""
    unit = dict(QUANTITIES)[quantity]
    return f"{half}_{station_label(station)}_{quantity}_{unit}"


def parse_column(name: str) -> tuple[str, float, str] | None:
    """The inverse of :func:`column_name`: ``(half, station, quantity)``, None for another column."""
    m = _COLUMN.match(name)
    if m is None:
        return None
    label = m["station"]
    try:
        station = 0.0 if label == "root" else float(label[3:])
    except ValueError:
        return None
    if column_name(m["half"], m["quantity"], station) != name:
        return None
    return m["half"], station, m["quantity"]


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
    return [half for half, _ in _halves(lattice)]


def _halves(lattice) -> list[tuple[str, str]]:
    """``(half, surface)`` of every surface half of a lattice, in the order of its section loads."""
    names = lattice.surface_names
    code = np.unique(np.asarray(lattice.strip_surface) * 2 + (np.asarray(lattice.strip_side) == -1))
    return [(half_name(names[c // 2], -1 if c % 2 else 1), names[c // 2]) for c in code.tolist()]


def loads_columns(spec, case) -> list[str]:
    """The load columns of a sweep with ``loads``, from its loaded case.

    Parameters
    ----------
    spec : trimopt.study.sweep.SweepSpec
    case : trimopt.case.Case
        A loaded case of the sweep (the check's).

    Returns
    -------
    list of str
        :func:`column_name` of every monitored surface half, station and quantity: half by half (lattice
        order), root to tip.

    Raises
    ------
    ModelError
        Naming the sweep file and ``loads``, when the case's aerodynamics have no vortex lattice, or
        ``loads.stations.NAME`` for a surface the lattice does not have.
    """
    aircraft = case.model.aircraft
    if aircraft.aero_model != "vlm":
        raise ModelError("the loads envelope (loads) needs a vortex-lattice aircraft for its section loads; the "
                         f"case's aerodynamics are {aircraft.aero_model!r}", spec.path, "loads")
    loads: LoadsSpec = spec.loads or ROOT_LOADS
    lattice = aircraft.aero.lattice
    names = tuple(lattice.surface_names)
    for name, _ in loads.surfaces:
        if name not in names:
            raise ModelError(f"no surface {name!r} in the aircraft; its surfaces are {list(names)}", spec.path,
                             f"loads.stations.{name}")
    stations = loads.by_surface(names)
    out = []
    for half, surface in _halves(lattice):
        for eta in stations.get(surface, ()):
            out += [column_name(half, q, eta) for q, _ in QUANTITIES]
    return out


def point_loads(case, result, loads: LoadsSpec | None = None) -> dict:
    """The loads of a trimmed point at its monitor stations, as they go into its outcome; never raises.

    Parameters
    ----------
    case : trimopt.case.Case
        The case that trimmed the point, at the point's values.
    result : trimopt.trim.result.TrimResult
    loads : LoadsSpec, optional
        The stations (default :data:`~trimopt.study.sweep.ROOT_LOADS`: the root of every half).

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
        loads = loads if isinstance(loads, LoadsSpec) else ROOT_LOADS
        stations = loads.by_surface(case.model.aircraft.aero.lattice.surface_names)
        state = trimmed_state(case, result, stations=stations)  # the stations cut with the section loads
        values = {}
        for cut in state.stations:
            half = cut.half
            for k, eta in enumerate(stations[cut.surface]):
                values.update({column_name(half, q, eta): float(getattr(cut, q)[k]) for q, _ in QUANTITIES})
        out["loads"] = values
        out["load_content"] = state.load_content
    except Exception as err:  # noqa: BLE001 - the trim stands; the loads of this point are missing
        out["loads_error"] = f"{type(err).__name__}: {err}"
    out["loads_wall_time"] = time.perf_counter() - t0
    return out


def monitors(columns) -> list[dict]:
    """The monitor stations of a sweep's load columns: ``{"half", "station", "columns": {quantity: column}}``
    for every half and station whose three columns are all there, in column order."""
    found: dict = {}
    for col in columns:
        parsed = parse_column(col)
        if parsed is not None:
            half, station, q = parsed
            found.setdefault((half, station), {})[q] = col
    return [{"half": h, "station": s, "columns": {q: cols[q] for q, _ in QUANTITIES}}
            for (h, s), cols in found.items() if len(cols) == len(QUANTITIES)]


def loads_summary(records, columns) -> dict:
    """The loads envelope of a sweep's records.

    Parameters
    ----------
    records : iterable of dict
        The point records (as in the results JSON lines).
    columns : list of str
        The load columns (:func:`loads_columns`).

    Returns
    -------
    dict
        ``columns``; ``content``: the distinct ``load_content`` of the points; ``n_points``: points with
        loads; ``n_failed`` and ``failed`` (``point``, ``parameters``, ``message``): successful trims whose
        loads evaluation failed; ``envelope``: per column with a finite value ``min``, ``min_point``,
        ``min_parameters``, ``max``, ``max_point``, ``max_parameters`` (the lowest point index on a tie), in
        the column's unit; ``monitors``: per monitor station (:func:`monitors`: ``half``, ``station``,
        ``columns``) its ``extremes``, the correlated loads: for each quantity (shear, bending, torsion) its
        ``max`` and its ``min`` over the points, each a dict ``load`` (the quantity), ``extreme``
        (``"max"``/``"min"``), ``point``, ``parameters`` and the ``shear`` [N], ``bending`` and ``torsion``
        [N m] at that point and station (None where not finite). The point of an extreme is that of
        ``envelope``.
    """
    recs = sorted(records, key=lambda r: int(r["point"]))
    with_loads = [r for r in recs if r.get("loads")]
    failed = [{"point": r["point"], "parameters": r.get("parameters", {}), "message": r["loads_error"]}
              for r in recs if r.get("loads_error")]
    envelope = {}
    rows: dict = {}
    table = np.zeros((0, len(columns)))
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
            rows[col] = {"min": int(low[j]), "max": int(high[j])}
            envelope[col] = {"min": float(table[low[j], j]), "min_point": lo["point"],
                             "min_parameters": lo.get("parameters", {}),
                             "max": float(table[high[j], j]), "max_point": hi["point"],
                             "max_parameters": hi.get("parameters", {})}
    index = {c: j for j, c in enumerate(columns)}
    stations = []
    for m in monitors(columns):
        extremes = []
        for q, _ in QUANTITIES:
            col = m["columns"][q]
            for which in ("max", "min"):
                if col not in rows:
                    continue
                i = rows[col][which]
                values = {p: float(table[i, index[c]]) for p, c in m["columns"].items()}
                extremes.append({"load": q, "extreme": which, "point": with_loads[i]["point"],
                                 "parameters": with_loads[i].get("parameters", {}),
                                 **{p: v if np.isfinite(v) else None for p, v in values.items()}})
        stations.append({**m, "extremes": extremes})
    content = list(dict.fromkeys(r.get("load_content") for r in with_loads if r.get("load_content")))
    return {"columns": list(columns), "content": content, "n_points": len(with_loads), "n_failed": len(failed),
            "failed": failed, "envelope": envelope, "monitors": stations}


#: Prefixes of :func:`load_unit`: (scale, force unit, moment unit), largest first.
_UNITS = ((1e-6, "MN", "MN m"), (1e-3, "kN", "kN m"), (1.0, "N", "N m"))


def load_unit(values) -> tuple[float, str, str]:
    """The unit that shows loads of magnitude up to ``max |values|`` with at most four digits before the point:
    ``(scale, force unit, moment unit)``, e.g. ``(1e-6, "MN", "MN m")`` for a transport's wing root (values
    [N] or [N m] times ``scale`` are in the unit)."""
    finite = np.asarray([v for v in values if v is not None], dtype=float)
    finite = finite[np.isfinite(finite)]
    big = float(np.max(np.abs(finite))) if finite.size else 0.0
    return next((u for u in _UNITS if big * u[0] >= 1.0), _UNITS[-1])


def station_title(half: str, station: float) -> str:
    """``"wing root"``, ``"wing_mirror eta 0.35"``: a monitor station for people."""
    return f"{half} root" if float(station) == 0.0 else f"{half} eta {float(station)!r}"


def _parameters_text(parameters: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in parameters.items())


def loads_lines(loads: dict) -> list[str]:
    """The loads envelope of a sweep summary for the console: a line of counts, then per monitor station the
    correlated loads of its extremes (a table: one row per extreme, the shear, bending and torsion at its point
    and the point), in the unit that suits the station (:func:`load_unit`); in one line a station whose loads
    are zero at every point, and a mirror half's station whose table is that of the defined half (symmetric
    flight).

    Parameters
    ----------
    loads : dict
        :func:`loads_summary`.

    Returns
    -------
    list of str
    """
    content = "; ".join(loads["content"]) or "none"
    lines = [f"loads envelope of {loads['n_points']} point(s) ({content}); {loads['n_failed']} loads evaluation(s) "
             "failed; correlated loads at each station's extremes:"]
    shown: dict = {}  # (half, station) -> the table's rows as printed
    for m in loads.get("monitors", []):
        title = station_title(m["half"], m["station"])
        rows = m["extremes"]
        values = [r[q] for r in rows for q, _ in QUANTITIES]
        if not rows:
            lines.append(f"  {title}: no values")
            continue
        if all(v == 0.0 for v in values):
            lines.append(f"  {title}: shear, bending and torsion 0 at every point")
            continue
        scale, force, moment = load_unit(values)
        table = []
        for r in rows:
            cells = "".join(f"{'-' if r[q] is None else f'{r[q] * scale:.4f}':>10}" for q, _ in QUANTITIES)
            table.append(f"    {r['extreme']} {r['load']:<26}{cells}  {r['point']:>5}  {_parameters_text(r['parameters'])}")
        defined = m["half"][:-len("_mirror")] if m["half"].endswith("_mirror") else None
        if defined is not None and shown.get((defined, m["station"])) == table:  # symmetric flight
            lines.append(f"  {title}: the same as {station_title(defined, m['station'])} to the digits shown")
            continue
        shown[(m["half"], m["station"])] = table
        head = f"  {title} [{force}, {moment}]"
        lines.append(f"{head:<34}{'shear':>10}{'bending':>10}{'torsion':>10}  point  parameters")
        lines += table
    lines += [f"  LOADS FAILED point {f['point']}: {f['message']}" for f in loads["failed"][:20]]
    if len(loads["failed"]) > 20:
        lines.append(f"  … and {len(loads['failed']) - 20} more failed loads evaluations")
    return lines


def convex_hull(points) -> np.ndarray:
    """The corners of the convex hull of points in a plane, counter-clockwise from the lowest-leftmost, without
    the points on its edges (Andrew's monotone chain).

    Parameters
    ----------
    points : (m, 2) array_like
        Finite coordinates (e.g. bending and torsion of every point at a station, in one unit).

    Returns
    -------
    (h,) ndarray of int
        Indices into ``points`` of the hull's corners: ``h = 1`` for coincident points, 2 for collinear ones
        (the two ends); the lowest index where points coincide.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if p.shape[0] == 0:
        return np.zeros(0, dtype=int)
    order = np.lexsort((np.arange(p.shape[0]), p[:, 1], p[:, 0]))  # by x, then y, then index
    keep = np.ones(order.size, dtype=bool)
    keep[1:] = np.any(p[order[1:]] != p[order[:-1]], axis=1)  # the first of coincident points
    order = order[keep]
    if order.size < 3:
        return order
    tol = 1e-12 * max(float(np.ptp(p[:, 0])), float(np.ptp(p[:, 1]))) ** 2  # collinear within round-off

    def cross(o, a, b) -> float:
        return float((p[a, 0] - p[o, 0]) * (p[b, 1] - p[o, 1]) - (p[a, 1] - p[o, 1]) * (p[b, 0] - p[o, 0]))

    def chain(idx) -> list:
        out: list = []
        for i in idx:
            while len(out) >= 2 and cross(out[-2], out[-1], i) <= tol:
                out.pop()
            out.append(int(i))
        return out

    lower, upper = chain(order), chain(order[::-1])
    hull = lower[:-1] + upper[:-1]
    return np.asarray(hull if len(hull) >= 2 else lower, dtype=int)


__all__ = ["QUANTITIES", "column_name", "convex_hull", "load_unit", "loads_columns", "loads_lines", "loads_summary",
           "monitors", "parse_column", "point_loads", "station_label", "station_title", "surface_halves"]
