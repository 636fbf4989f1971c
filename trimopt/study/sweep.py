"""Sweep files (TOML): a base case, the swept parameters, and how the points are expanded.

Layout (paths relative to the sweep file)::

    name = "mach_linear"                     # optional, default: the file stem
    description = "…"
    case = "../cases/linear_cruise.toml"     # the base case file
    solver = "newton" | "ipopt"              # optional, overrides the case's solver
    jacobian = "ad" | "fd"                   # optional, overrides newton.jacobian
    mode = "grid" | "list"                   # Cartesian product (default) or zipped lists
    outputs = ["CL", "CD", "D"]              # optional: trim outputs written as CSV columns
    loads = true                             # optional: the root loads of every surface half at every
                                             #   point and their envelope (trimopt.study.loads; a
                                             #   vortex-lattice aircraft only; one more lattice solve a point)
    # or monitor stations, fractions eta of each half's span from its root cut (0) to its tip (1), 0 <= eta < 1:
    # loads = { stations = [0.0, 0.35, 0.7] }  #   on every surface half
    # [loads.stations]                         #   or per surface, only the surfaces named (both halves)
    # wing = [0.0, 0.35, 0.7]
    # htail = [0.0]

    [overrides]                              # dotted case keys set for every point
    "newton.max_iterations" = 30

    [continuation]
    warm_start = true                        # start each point from its nearest converged neighbour
    predictor = "hermite"                    # or "tangent", "quadratic", "secant", "nearest" (see
                                             #   trimopt.study.continuation): extrapolate along a grid line
    compare_cold = false                     # also solve each warm-started point cold (for the report)
    along = "mach"                           # grid dimension that forms the lines (default: longest)
    chunks = 2                               # contiguous pieces solved in parallel (default: --workers)

    [[parameters]]
    name = "mach"                            # column name (default: last part of the key)
    key = "condition.mach"                   # any dotted override key of load_case; "aircraft.…"
    values = [0.4, 0.5, 0.6]                 #   keys go into the aircraft file; "cg[0]" sets one
    # or: range = [start, stop, n]           #   element of a list; no key: a label column only

A parameter is a generic dotted override (:func:`trimopt.case.load_case`), so switches such as
``aircraft.aero.model`` or ``condition.type`` need no new code. Values may be numbers, strings, booleans
or lists. Every error is a :class:`~trimopt.errors.ModelError` naming the sweep file and the key.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from trimopt import tables
from trimopt.errors import ModelError
from trimopt.tables import read_toml

MODES = ("grid", "list")
PREDICTORS = ("hermite", "tangent", "quadratic", "secant", "nearest")
#: The predictor of a sweep file without ``continuation.predictor`` (fewest Newton iterations in
#: benchmarks/bench_sweep.py).
DEFAULT_PREDICTOR = "hermite"
SOLVERS = ("newton", "ipopt")
JACOBIANS = ("ad", "fd")
SWEEP_KEYS = {"name", "description", "case", "solver", "jacobian", "mode", "outputs", "loads", "overrides",
              "continuation", "parameters"}
PARAMETER_KEYS = {"name", "key", "values", "range"}
#: Column names of the results CSV that a parameter may not take.
RESERVED_NAMES = {"point", "chunk", "success", "status", "iterations", "iterations_cold", "iterations_spent",
                  "warm_start", "start", "warm_from", "quality", "wall_time", "message", "solver", "loads",
                  "loads_error", "load_content"}
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_INDEXED = re.compile(r"^(?P<base>[A-Za-z_][\w.]*)\[(?P<index>\d+)\]$")


@dataclass(frozen=True)
class Parameter:
    """One swept parameter.

    Attributes
    ----------
    name : str
        Column name in the results (e.g. ``"mach"``).
    key : str or None
        Dotted override key (``"condition.mach"``, ``"aircraft.mass.cg[0]"``); None for a label that
        only adds a column and changes nothing in the case.
    values : tuple
        The values in file units (numbers, strings, booleans or lists).
    """

    name: str
    key: str | None
    values: tuple

    @property
    def numeric(self) -> bool:
        """True when every value is a real number (then the parameter has a metric)."""
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)


@dataclass(frozen=True)
class Continuation:
    """How points are ordered and warm-started (see :mod:`trimopt.study.continuation`).

    Attributes
    ----------
    warm_start : bool
    predictor : {"hermite", "tangent", "quadratic", "secant", "nearest"}
    compare_cold : bool
        Also solve warm-started points from the case's own initial guess, to count iterations saved.
    along : str or None
        Parameter name whose grid lines are solved in sequence (default: the longest dimension).
    chunks : int or None
        Number of contiguous pieces (default: the number of workers).
    """

    warm_start: bool = True
    predictor: str = DEFAULT_PREDICTOR
    compare_cold: bool = False
    along: str | None = None
    chunks: int | None = None


@dataclass(frozen=True)
class Point:
    """One sweep point.

    Attributes
    ----------
    index : int
        Position in the expansion (grid: C order over the parameters as declared; list: list order).
    values : dict
        Parameter name -> value.
    overrides : dict
        Dotted key -> value passed to :func:`~trimopt.case.load_case` (fixed overrides included,
        indexed keys resolved to whole lists).
    grid_index : tuple of int
        Index of each parameter's value (grid) or ``(index,)`` repeated (list).
    """

    index: int
    values: dict
    overrides: dict
    grid_index: tuple


@dataclass(frozen=True)
class LoadsSpec:
    """The monitor stations of a sweep's loads envelope (sweep-file key ``loads``).

    A station is a fraction ``eta`` of a surface half's span, from its root cut (0: the root loads of
    ``loads = true``) towards its tip (1, where the loads vanish), as the ``eta`` of the section loads
    (:func:`trimopt.aero.section_loads.section_loads`).

    Attributes
    ----------
    stations : tuple of float
        The stations of every surface half, ascending (empty when ``surfaces`` names them).
    surfaces : tuple of (str, tuple of float)
        Per surface name its stations, ascending, in file order: only these surfaces (both halves) are
        monitored. Empty: ``stations`` on every surface.
    """

    stations: tuple = (0.0,)
    surfaces: tuple = ()

    def by_surface(self, names) -> dict:
        """The stations of each monitored surface among ``names`` (a lattice's surface names, in its order):
        ``{name: (eta, ...)}``; a surface the spec names but ``names`` lacks is left out (see
        :func:`trimopt.study.loads.loads_columns`, which refuses it)."""
        if not self.surfaces:
            return {n: self.stations for n in names}
        own = dict(self.surfaces)
        return {n: own[n] for n in names if n in own}


#: ``loads = true``: the root cut of every surface half.
ROOT_LOADS = LoadsSpec()


def _stations(value, file, key) -> tuple:
    """A non-empty list of distinct stations ``0 <= eta < 1``, ascending."""
    if not isinstance(value, list) or not value:
        raise ModelError(f"expected a non-empty list of span fractions such as [0.0, 0.35, 0.7], got {value!r}",
                         file, key)
    out = []
    for i, v in enumerate(value):
        eta = tables.number(v, file, f"{key}[{i}]")
        if not 0.0 <= eta < 1.0:
            raise ModelError("a monitor station is a fraction of the surface half's span from its root cut (0) to "
                             f"its tip (1, where the loads vanish): expected 0 <= station < 1, got {v!r}", file,
                             f"{key}[{i}]")
        if eta in out:
            raise ModelError(f"station {v!r} given twice", file, f"{key}[{i}]")
        out.append(eta)
    return tuple(sorted(out))


def _loads(value, file) -> LoadsSpec | None:
    """The sweep file's ``loads``: ``true``/``false``, or a table ``{ stations = [...] }`` whose ``stations`` is
    a list (every surface) or a table of lists by surface name."""
    if isinstance(value, bool):
        return ROOT_LOADS if value else None
    if not isinstance(value, dict):
        raise ModelError("expected true, false or a table such as { stations = [0.0, 0.35, 0.7] }, got "
                         f"{value!r}", file, "loads")
    tables.only(value, {"stations"}, file, "loads")
    stations = tables.require(value, "stations", file, "loads")
    if not isinstance(stations, dict):
        return LoadsSpec(stations=_stations(stations, file, "loads.stations"))
    if not stations:
        raise ModelError("expected stations of at least one surface, such as { wing = [0.0, 0.35, 0.7] }", file,
                         "loads.stations")
    return LoadsSpec(stations=(), surfaces=tuple((name, _stations(v, file, f"loads.stations.{name}"))
                                                 for name, v in stations.items()))


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file.

    Attributes
    ----------
    path : Path
        The sweep file (absolute).
    name : str
    description : str
    case : Path
        The base case file (absolute).
    solver : str or None
    jacobian : str or None
    mode : {"grid", "list"}
    outputs : tuple of str
        Trim outputs written as CSV columns (empty: the default set).
    overrides : dict
        Dotted key -> value applied to every point.
    parameters : tuple of Parameter
    continuation : Continuation
    loads : LoadsSpec or None
        The monitor stations whose loads every point records, and their envelope (:mod:`trimopt.study.loads`);
        None: no loads. ``True`` is taken as :data:`ROOT_LOADS` (``loads = true``), ``False`` as None.
    """

    path: Path
    name: str
    description: str
    case: Path
    solver: str | None
    jacobian: str | None
    mode: str
    outputs: tuple
    overrides: dict
    parameters: tuple
    continuation: Continuation = field(default_factory=Continuation)
    loads: LoadsSpec | None = None

    def __post_init__(self):
        if isinstance(self.loads, bool):
            object.__setattr__(self, "loads", ROOT_LOADS if self.loads else None)

    @property
    def shape(self) -> tuple:
        """Number of values per parameter (grid) or ``(n_points,)`` (list)."""
        if self.mode == "list":
            return (len(self.parameters[0].values),)
        return tuple(len(p.values) for p in self.parameters)

    @property
    def n_points(self) -> int:
        return math.prod(self.shape)

    def points(self) -> list[Point]:
        """Expand the sweep into its points (:func:`expand`)."""
        return expand(self)

    def with_overrides(self, extra: dict, what: str = "--set") -> SweepSpec:
        """The sweep with ``extra`` dotted keys set for every point (on top of its ``[overrides]``).

        Raises
        ------
        ModelError
            A key that the sweep varies (naming it and ``what``), or a value that is not finite or a table.
        """
        swept = {p.key for p in self.parameters if p.key is not None}
        for key, value in extra.items():
            if key in swept:
                raise ModelError(f"{key!r} is a parameter of this sweep; {what} cannot fix it", self.path, what)
            _check_value(value, self.path, f"{what} {key}")
        return replace(self, overrides={**self.overrides, **extra})


def _flatten(table: dict, prefix: str = "") -> dict:
    """Nested TOML tables -> dotted keys (``{"newton": {"tol": 1}}`` -> ``{"newton.tol": 1}``)."""
    out = {}
    for key, value in table.items():
        full = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            out.update(_flatten(value, full))
        else:
            out[full] = value
    return out


def _check_value(value, file, key):
    if isinstance(value, float) and not math.isfinite(value):
        raise ModelError(f"expected a finite value, got {value!r}", file, key)
    if isinstance(value, dict):
        raise ModelError("a parameter value cannot be a table", file, key)
    if isinstance(value, list):
        for v in value:
            _check_value(v, file, key)
    return value


def _parameter(table, i: int, file) -> Parameter:
    where = f"parameters[{i}]"
    if not isinstance(table, dict):
        raise ModelError("expected a table [[parameters]]", file, where)
    unknown = sorted(set(table) - PARAMETER_KEYS)
    if unknown:
        raise ModelError(f"unknown key; expected one of {sorted(PARAMETER_KEYS)}", file, f"{where}.{unknown[0]}")
    key = table.get("key")
    if key is not None and (not isinstance(key, str) or not key or any(not p for p in key.split("."))):
        raise ModelError(f"expected a dotted key such as 'condition.mach', got {key!r}", file, f"{where}.key")
    if key is not None and "[" in key and not _INDEXED.match(key):
        raise ModelError(f"an indexed key must look like 'aircraft.mass.cg[0]', got {key!r}", file, f"{where}.key")
    name = table.get("name")
    if name is None:
        if key is None:
            raise ModelError("a parameter needs a 'key' or (for a label column) a 'name'", file, where)
        m = _INDEXED.match(key)
        name = f"{m['base'].split('.')[-1]}_{m['index']}" if m else key.split(".")[-1]
    if not isinstance(name, str) or not _NAME.match(name):
        raise ModelError(f"a name must be an identifier (letters, digits, '_'), got {name!r}", file, f"{where}.name")
    if name in RESERVED_NAMES:
        raise ModelError(f"{name!r} is a reserved results column; choose another name", file, f"{where}.name")
    if ("values" in table) == ("range" in table):
        raise ModelError("give exactly one of 'values' or 'range'", file, where)
    if "values" in table:
        values = table["values"]
        if not isinstance(values, list) or not values:
            raise ModelError(f"expected a non-empty list, got {values!r}", file, f"{where}.values")
        values = [_check_value(v, file, f"{where}.values") for v in values]
    else:
        values = _range(table["range"], file, f"{where}.range")
    return Parameter(name=name, key=key, values=tuple(values))


def _range(spec, file, key) -> list:
    ok = (isinstance(spec, list) and len(spec) == 3
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in spec))
    if not ok:
        raise ModelError(f"expected [start, stop, n], got {spec!r}", file, key)
    start, stop, n = spec
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise ModelError(f"start and stop must be finite, got {spec!r}", file, key)
    if int(n) != n or n < 1:
        raise ModelError(f"n must be a positive integer, got {n!r}", file, key)
    return [float(f"{v:.12g}") for v in np.linspace(float(start), float(stop), int(n))]  # 0.6, not 0.6000000000000001


def _continuation(table, parameters, file) -> Continuation:
    values = tables.option_values(Continuation, table, file, "continuation")  # types of its fields
    predictor = values.get("predictor", DEFAULT_PREDICTOR)
    tables.choice(predictor, PREDICTORS, file, "continuation.predictor")
    along = values.get("along")
    if along is not None and along not in [p.name for p in parameters]:
        raise ModelError(f"expected a parameter name {[p.name for p in parameters]}, got {along!r}", file,
                         "continuation.along")
    chunks = values.get("chunks")
    if chunks is not None and chunks < 1:
        raise ModelError(f"expected a positive integer, got {chunks!r}", file, "continuation.chunks")
    return Continuation(**values)


def load_sweep(path) -> SweepSpec:
    """Read and validate a sweep file (no case is loaded; see :func:`check_sweep` for that).

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    SweepSpec

    Raises
    ------
    ModelError
        Naming the sweep file and the key at fault.
    """
    path = Path(path).resolve()
    data = read_toml(path)
    unknown = sorted(set(data) - SWEEP_KEYS)
    if unknown:
        raise ModelError(f"unknown key; expected one of {sorted(SWEEP_KEYS)}", path, unknown[0])
    case_rel = data.get("case")
    if not isinstance(case_rel, str) or not case_rel:
        raise ModelError("missing or empty: the base case file, relative to the sweep file", path, "case")
    case = (path.parent / case_rel).resolve()
    if not case.is_file():
        raise ModelError(f"case file {case_rel!r} not found (resolved to {case})", path, "case")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise ModelError(f"expected a string, got {data[key]!r}", path, key)
    solver = data.get("solver")
    solver = solver if solver is None else tables.choice(solver, SOLVERS, path, "solver")
    jacobian = data.get("jacobian")
    jacobian = jacobian if jacobian is None else tables.choice(jacobian, JACOBIANS, path, "jacobian")
    mode = tables.choice(data.get("mode", "grid"), MODES, path, "mode")
    outputs = data.get("outputs", [])
    if not isinstance(outputs, list) or not all(isinstance(o, str) for o in outputs):
        raise ModelError(f"expected a list of output names, got {outputs!r}", path, "outputs")
    overrides = data.get("overrides", {})
    if not isinstance(overrides, dict):
        raise ModelError("expected a table of dotted keys", path, "overrides")
    overrides = {k: _check_value(v, path, f"overrides.{k}") for k, v in _flatten(overrides).items()}

    raw = data.get("parameters")
    if not isinstance(raw, list) or not raw:
        raise ModelError("no parameters: give at least one [[parameters]] table", path, "parameters")
    parameters = tuple(_parameter(t, i, path) for i, t in enumerate(raw))
    seen_names, seen_keys = set(), set()
    for i, p in enumerate(parameters):
        if p.name in seen_names:
            raise ModelError(f"parameter name {p.name!r} used twice", path, f"parameters[{i}].name")
        if p.key is not None and p.key in seen_keys:
            raise ModelError(f"key {p.key!r} swept twice", path, f"parameters[{i}].key")
        if p.key is not None and p.key in overrides:
            raise ModelError(f"key {p.key!r} is also in [overrides]", path, f"parameters[{i}].key")
        seen_names.add(p.name)
        seen_keys.add(p.key)
    if mode == "list":
        n = len(parameters[0].values)
        for i, p in enumerate(parameters):
            if len(p.values) != n:
                raise ModelError(f"mode 'list' zips the parameters: {p.name!r} has {len(p.values)} values, "
                                 f"{parameters[0].name!r} has {n}", path, f"parameters[{i}].values")
    continuation = _continuation(data.get("continuation", {}), parameters, path)
    spec = SweepSpec(path=path, name=data.get("name", path.stem), description=data.get("description", ""),
                     case=case, solver=solver, jacobian=jacobian, mode=mode, outputs=tuple(outputs),
                     overrides=overrides, parameters=parameters, continuation=continuation,
                     loads=_loads(data.get("loads", False), path))
    if spec.loads:
        check_loads_aircraft(spec)
    return spec


AERO_MODEL_KEY = "aircraft.aero.model"


def check_loads_aircraft(spec: SweepSpec) -> None:
    """Refuse ``loads`` on an aircraft without a vortex lattice, from the files alone (before any case
    is loaded or point solved): the aircraft file's ``aero.model``, or the values the sweep gives it.

    An aircraft that is not a TOML model file, a swept aircraft file, or a file that does not read are left
    to the check of the loaded case (:func:`trimopt.study.loads.loads_columns`), which applies the same rule.

    Raises
    ------
    ModelError
        Naming the sweep file and ``loads``.
    """
    swept = next((p for p in spec.parameters if p.key == AERO_MODEL_KEY), None)
    if swept is not None:
        models = list(swept.values)
    elif AERO_MODEL_KEY in spec.overrides:
        models = [spec.overrides[AERO_MODEL_KEY]]
    elif any(p.key == "aircraft" for p in spec.parameters):
        return
    else:
        try:
            rel = spec.overrides.get("aircraft", _file_value(spec, "aircraft", {}))
            if not isinstance(rel, str) or not rel.lower().endswith(".toml"):
                return
            models = [_file_value(spec, AERO_MODEL_KEY, {})]
        except ModelError:  # an unreadable file: the check reports it, naming it
            return
    bad = [m for m in models if m is not None and m != "vlm"]
    if bad:
        raise ModelError("the loads envelope (loads) needs a vortex-lattice aircraft for its section loads "
                         f"(aero.model = 'vlm'); this sweep's aircraft has aero.model = {bad[0]!r}", spec.path, "loads")


def expand(spec: SweepSpec) -> list[Point]:
    """The points of a sweep: the Cartesian product (grid) or the zipped lists (list).

    Indexed keys are resolved against the case and aircraft files (:func:`resolve_overrides`).
    """
    if spec.mode == "list":
        indices = [(i,) * len(spec.parameters) for i in range(spec.n_points)]
    else:
        indices = list(itertools.product(*(range(len(p.values)) for p in spec.parameters)))
    points: list[Point] = []
    cache: dict = {}
    for k, idx in enumerate(indices):
        values = {p.name: p.values[i] for p, i in zip(spec.parameters, idx)}
        over = dict(spec.overrides)
        over.update({p.key: p.values[i] for p, i in zip(spec.parameters, idx) if p.key is not None})
        points.append(Point(index=k, values=values, overrides=resolve_overrides(spec, over, cache),
                            grid_index=tuple(idx) if spec.mode == "grid" else (k,)))
    return points


def resolve_overrides(spec: SweepSpec, overrides: dict, _cache: dict | None = None) -> dict:
    """Replace indexed keys (``"aircraft.mass.cg[0]"``) by whole lists taken from the files.

    The base list comes from ``overrides`` itself when it sets the whole key, else from the case file
    or (``aircraft.`` keys) the aircraft file it names.

    Raises
    ------
    ModelError
        Naming the sweep file and the indexed key, when the base value is missing or not a list.
    """
    indexed = {k: _INDEXED.match(k) for k in overrides}
    if not any(indexed.values()):
        return dict(overrides)
    out = {k: v for k, v in overrides.items() if not indexed[k]}
    files = {} if _cache is None else _cache
    for key, m in indexed.items():
        if not m:
            continue
        base, index = m["base"], int(m["index"])
        if base in out:
            current = out[base]
        else:
            current = _file_value(spec, base, files)
        if not isinstance(current, list) or index >= len(current):
            raise ModelError(f"{base!r} must be a list with more than {index} elements to set element {index} "
                             f"(found {current!r})", spec.path, key)
        current = list(current)
        current[index] = overrides[key]
        out[base] = current
    return out


def _file_value(spec: SweepSpec, dotted: str, cache: dict):
    if "case" not in cache:
        cache["case"] = read_toml(spec.case)
    data = cache["case"]
    if dotted.startswith("aircraft."):
        if "aircraft" not in cache:
            rel = spec.overrides.get("aircraft", data.get("aircraft"))
            if not isinstance(rel, str):
                raise ModelError("the case names no aircraft file", spec.case, "aircraft")
            cache["aircraft"] = read_toml((spec.case.parent / rel).resolve())
        data, dotted = cache["aircraft"], dotted[len("aircraft."):]
    for part in dotted.split("."):
        if not isinstance(data, dict) or part not in data:
            return None
        data = data[part]
    return data


__all__ = ["ROOT_LOADS", "Continuation", "LoadsSpec", "Parameter", "Point", "SweepSpec", "check_loads_aircraft",
           "expand", "load_sweep", "resolve_overrides"]
