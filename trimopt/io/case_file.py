"""Trim case files (TOML): what they say, in SI — read here, assembled by :mod:`trimopt.case`.

Layout (SI and radians; ``*_deg`` keys for angles)::

    aircraft = "../linear_demo.toml"     # relative to the case file
    solver = "newton"                    # or "ipopt"
    [model]      dof = 3 | 6
    [condition]  type = "cruise" | "climb" | "descent" | "acceleration" | "simplified" | "pullup" | "turn"
                 | "sideslip" | "engine_out" | "roll" | "abrupt_roll" (optional),
                 mach or V [m/s], altitude [m], gamma_deg | rate_of_climb [m/s], acceleration [m/s²], CL,
                 load_factor, phi_deg, beta_deg, roll_rate_deg [deg/s] | pb_2V, aileron_deg
    [trim]       inputs = [...], objective = "..." (Ipopt, m < n)
    [trim.targets] [trim.fixed] [trim.initial] [trim.bounds] [trim.max_step]
    [trim.output_scale] [trim.input_scale]
    [newton]     NewtonOptions fields      [ipopt]  IpoptOptions fields

A condition ``type`` fills inputs, targets and initial values (:func:`trimopt.flight.conditions.preset`);
``[trim]`` entries override them (``inputs`` replaces the list, tables are merged).
"""

from __future__ import annotations

import copy
import math
import re
import warnings
from dataclasses import dataclass, field

from trimopt.errors import ModelError, TrimoptWarning
from trimopt.flight.conditions import PATH_SIGN_NEEDS, FlightCondition, preset
from trimopt.flight.eom import ANGULAR_OUTPUTS, is_angular
from trimopt.tables import TableReader
from trimopt.units import si_table

CASE_KEYS = {"name", "description", "aircraft", "solver", "model", "condition", "trim", "newton", "ipopt",
             "coupling"}
CONDITION_KEYS = {"type", "mach", "V", "altitude", "gamma", "gamma_deg", "rate_of_climb", "acceleration", "CL",
                  "load_factor", "phi", "phi_deg", "beta", "beta_deg", "roll_rate", "roll_rate_deg", "pb_2V",
                  "aileron", "aileron_deg"}
PRESET_ARGUMENTS = ("gamma", "rate_of_climb", "acceleration", "CL", "load_factor", "phi", "beta", "roll_rate",
                    "pb_2V", "aileron")
#: ``[condition]`` arguments in radians or rad/s (``NAME_deg`` in degrees or deg/s in a file).
ANGULAR_CONDITION_ARGUMENTS = ("gamma", "phi", "beta", "roll_rate", "aileron")
TRIM_KEYS = {"inputs", "targets", "fixed", "initial", "bounds", "max_step", "output_scale", "input_scale",
             "objective"}


_INDEXED_PART = re.compile(r"^(?P<name>[A-Za-z_][\w-]*)\[(?P<index>\d+)\]$")


#: Override keys with this prefix go into the aircraft file the case names, the others into the case file.
AIRCRAFT_PREFIX = "aircraft."


#: ``[condition]`` keys that say one thing in different ways: an override of one of a group replaces the file's
#: others (``--set condition.V=200`` on a file with ``mach``, ``condition.gamma_deg`` on one with ``rate_of_climb``)
CONDITION_ALTERNATIVES = (("mach", "V"), ("gamma", "gamma_deg", "rate_of_climb"), ("phi", "phi_deg"),
                          ("beta", "beta_deg"), ("roll_rate", "roll_rate_deg", "pb_2V"), ("aileron", "aileron_deg"))


def case_data(data: dict, overrides: dict, file) -> dict:
    """A copy of a parsed case file with its part of ``overrides`` applied (:func:`apply_overrides`); the
    ``aircraft.`` keys (:data:`AIRCRAFT_PREFIX`) are left for the aircraft file.

    An override of a ``[condition]`` key removes the file's alternatives to it
    (:data:`CONDITION_ALTERNATIVES`): the override says how the condition is given. Two alternatives set by the
    overrides themselves stay, and are refused as in a file."""
    own = {k: v for k, v in overrides.items() if not k.startswith(AIRCRAFT_PREFIX)}
    out = apply_overrides(data, own, file)
    condition, written = out.get("condition"), data.get("condition")
    if isinstance(condition, dict) and isinstance(written, dict):
        given = {k[len("condition."):] for k in own if k.startswith("condition.")}
        for group in CONDITION_ALTERNATIVES:
            if given.intersection(group):
                for key in set(group) - given:
                    condition.pop(key, None)
    return out


def apply_overrides(data: dict, overrides, file, prefix: str = "") -> dict:
    """Set dotted keys in a copy of a parsed file; tables are created as needed.

    A part may carry an index, as in sweeps: ``"mass.cg[0]"`` sets one element of a list,
    ``"surfaces[1].n_span"`` a key of the second ``[[surfaces]]`` table.

    Raises
    ------
    ModelError
        ``overrides`` not a table of dotted keys, a key inside a non-table value, an index past the
        end of the list.
    """
    if not isinstance(overrides, dict):
        raise ModelError(f"overrides must be a table of dotted keys and values, got {type(overrides).__name__}",
                         file, "overrides")
    data = copy.deepcopy(data)
    for dotted, value in overrides.items():
        if not isinstance(dotted, str) or not dotted:
            raise ModelError(f"override keys are dotted strings, got {dotted!r}", file, "overrides")
        where = prefix + dotted
        node = data
        parts = dotted.split(".")
        for k, part in enumerate(parts):
            last = k == len(parts) - 1
            m = _INDEXED_PART.match(part)
            if m is None:
                if last:
                    node[part] = value
                    break
                nxt = node.setdefault(part, {})
                if not isinstance(nxt, dict):
                    raise ModelError(f"cannot override inside a non-table value {part!r}", file, where)
                node = nxt
                continue
            name, index = m["name"], int(m["index"])
            seq = node.get(name)
            if not isinstance(seq, list) or index >= len(seq):
                raise ModelError(f"{name!r} must be a list with more than {index} elements to set element "
                                 f"{index} (found {seq!r})", file, where)
            if last:
                seq[index] = value
            elif not isinstance(seq[index], dict):
                raise ModelError(f"cannot override inside a non-table value {part!r}", file, where)
            else:
                node = seq[index]
    return data


#: The source of a target the file's [trim.targets] gives in place of the condition preset's (other value).
REPLACED_BY_FILE = "the file (replacing the preset's)"

@dataclass(frozen=True)
class TrimSpecification:
    """What a case file's condition preset and ``[trim]`` tables say, in SI (see :func:`read_trim`).

    Attributes
    ----------
    inputs : list of str
    targets, fixed, initial : dict
        Targets in order, fixed values (trim inputs removed), initial values of trim inputs.
    tables : dict
        ``bounds``, ``max_step``, ``output_scale``, ``input_scale`` (and the raw ``targets``, ``fixed``,
        ``initial``) tables converted to SI names.
    objective : str or None
    target_sources : dict
        Target name → where it came from: ``"preset 'cruise'"``, ``"the file"``, ``"the file (the same
        as preset 'cruise')"`` or ``"the file (replacing the preset's)"`` — printed before a trim.
    notes : tuple of TrimoptWarning
        Set-up warnings, issued by :meth:`warn` (``load_case`` does, after checking the names).
    """

    inputs: list
    targets: dict
    fixed: dict
    initial: dict
    tables: dict
    objective: str | None
    target_sources: dict = field(default_factory=dict)
    notes: tuple = ()

    def warn(self) -> None:
        """Issue the set-up warnings (preset/file target clash, more targets than inputs) once the
        problem has been checked: :class:`~trimopt.errors.TrimoptWarning` s."""
        for note in self.notes:
            warnings.warn(note, stacklevel=3)

    def describe_targets(self) -> str:
        """One line: which targets came from the condition preset and which from ``[trim.targets]``."""
        groups: dict = {}
        for name, source in self.target_sources.items():
            groups.setdefault(source, []).append(name)
        return "; ".join(f"{', '.join(names)} from {source}" for source, names in groups.items())


def read_condition(data: dict, path):
    """``(FlightCondition, preset type or None, preset arguments)`` of a parsed case file."""
    r = TableReader(path)
    cond_t = r.table(data, "condition")
    r.only(cond_t, CONDITION_KEYS, "condition")
    kind = r.string(data, "condition.type", default="") or None
    cond_t = si_table({k: v for k, v in cond_t.items() if k != "type"}, lambda n: n in ANGULAR_CONDITION_ARGUMENTS,
                      path, "condition")
    altitude = r.number(data, "condition.altitude", nonnegative=True)
    if ("mach" in cond_t) == ("V" in cond_t):
        raise ModelError("give exactly one of 'mach' or 'V'", path, "condition")
    try:
        condition = (FlightCondition.from_mach(cond_t["mach"], altitude) if "mach" in cond_t
                     else FlightCondition.from_speed(cond_t["V"], altitude))
    except ModelError as err:
        raise ModelError(err.detail, path, err.key) from err
    preset_args = {k: cond_t[k] for k in PRESET_ARGUMENTS if k in cond_t}
    if kind is None and preset_args:
        raise ModelError(f"{list(preset_args)} need a condition 'type'", path, "condition.type")
    _check_path_sign(data["condition"], cond_t, kind, path)
    return condition, kind, preset_args


def _check_path_sign(raw: dict, cond_t: dict, kind, path) -> None:
    """A ``climb`` needs γ̂ > 0 and a ``descent`` γ̂ < 0: checked here (as the preset does) to name the key
    as written and quote its value as written (degrees for ``gamma_deg``)."""
    if kind not in PATH_SIGN_NEEDS:
        return
    written = [k for k in ("gamma_deg", "gamma", "rate_of_climb") if k in raw]
    if len(written) != 1:  # neither (the preset's error) or both (the preset's "either … or")
        return
    key = written[0]
    value = cond_t["rate_of_climb" if key == "rate_of_climb" else "gamma"]
    if (kind == "climb" and value > 0) or (kind == "descent" and value < 0):
        return
    unit = {"gamma_deg": "deg", "gamma": "rad", "rate_of_climb": "m/s"}[key]
    raise ModelError(f"a {kind} needs {PATH_SIGN_NEEDS[kind]} (got {raw[key]!r} {unit})", path, f"condition.{key}")


def _written_key(data: dict, key):
    """``condition.NAME_deg`` for a preset's error about ``condition.NAME`` when the file writes the angle in
    degrees; else ``key``."""
    prefix, _, name = (key or "").partition(".")
    condition = data.get("condition")
    if prefix == "condition" and isinstance(condition, dict) and name and f"{name}_deg" in condition:
        return f"condition.{name}_deg"
    return key


def read_trim(data: dict, path, model, condition, kind, preset_args) -> TrimSpecification:
    """Trim inputs, targets, fixed and initial values and the other ``[trim]`` tables of a case file:
    the preset of ``kind`` first, then the file's entries (``inputs`` replaces, tables merge)."""
    r = TableReader(path)
    trim_t = r.table(data, "trim", required=False)
    r.only(trim_t, TRIM_KEYS, "trim")
    inputs, targets, initial, fixed = None, {}, {}, {"V": condition.V}
    if kind is not None:
        try:
            spec = preset(kind, model, condition, **preset_args)
        except ModelError as err:
            raise ModelError(err.detail, path, _written_key(data, err.key)) from err
        inputs, targets, initial, fixed = list(spec.inputs), dict(spec.targets), dict(spec.initial), dict(spec.fixed)
    if "inputs" in trim_t:
        value = trim_t["inputs"]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ModelError(f"expected a list of input names, got {value!r}", path, "trim.inputs")
        inputs = list(value)
    if inputs is None:
        raise ModelError("no trim inputs: give [trim] inputs = [...] or a condition type", path, "trim.inputs")

    def angular_input(n):
        return n in model.input_names and is_angular(n, model)

    tables = {}
    for key, angular in (("targets", lambda n: n in ANGULAR_OUTPUTS), ("fixed", angular_input),
                         ("initial", angular_input), ("bounds", angular_input), ("max_step", angular_input),
                         ("output_scale", lambda n: n in ANGULAR_OUTPUTS), ("input_scale", angular_input)):
        t = r.table(data, f"trim.{key}", required=False)
        tables[key] = si_table(t, angular, path, f"trim.{key}", allow_inf=key == "bounds", pairs=key == "bounds")
        if key in ("max_step", "output_scale", "input_scale"):  # quoted as written (degrees for _deg)
            for k, value in t.items():
                if not tables[key][k[:-4] if k.endswith("_deg") else k] > 0:
                    raise ModelError(f"expected a positive number, got {value!r}", path, f"trim.{key}.{k}")
        if key == "bounds":  # checked here to quote the pair as written (degrees for a _deg key)
            for k, pair in t.items():
                si_pair = tables[key][k[:-4] if k.endswith("_deg") else k]
                if (isinstance(si_pair, list) and len(si_pair) == 2 and None not in si_pair
                        and not si_pair[0] < si_pair[1]):
                    raise ModelError(f"bounds must satisfy lower < upper, got {pair!r}", path, f"trim.bounds.{k}")
    preset_name = f"preset '{kind}'"
    preset_targets = dict(targets)
    sources = {name: preset_name for name in targets}
    added = [name for name in tables["targets"] if name not in targets]
    for name, value in tables["targets"].items():
        if name in added:
            sources[name] = "the file"
        elif abs(value - targets[name]) <= 1e-12 * max(1.0, abs(value)):
            sources[name] = f"the file (the same as {preset_name})"
        else:
            sources[name] = REPLACED_BY_FILE
    targets.update(tables["targets"])
    if not targets:
        raise ModelError("no trim targets: give [trim.targets] or a condition type", path, "trim.targets")
    notes = []
    for name, value in tables["targets"].items():
        if name in preset_targets and abs(value - preset_targets[name]) > 1e-12 * max(1.0, abs(value)):
            shown = (lambda v: f"{math.degrees(v):.6g} deg") if name in ANGULAR_OUTPUTS else (lambda v: f"{v:.6g}")
            notes.append(TrimoptWarning(
                f"the file's target {name} = {shown(value)} replaces {shown(preset_targets[name])} of condition "
                f"type {kind!r} (from the [condition] table)", path, "trim.targets"))
    if kind is not None and added:
        notes.append(TrimoptWarning(
            f"target(s) {added} are added to the {len(targets) - len(added)} targets of condition type "
            f"{kind!r} ({[n for n in targets if n not in added]}); to replace the preset's targets give "
            f"no condition type", path, "trim.targets"))
    if len(targets) > len(inputs):
        notes.append(TrimoptWarning(
            f"{len(targets)} targets {list(targets)} but only {len(inputs)} trim input(s) {inputs}: the problem "
            f"is over-determined and is trimmed only if the least-squares compromise meets every target "
            f"(status 'least_squares' otherwise)", path, "trim"))
    for name in tables["fixed"]:
        if name in inputs:
            written = name + "_deg" if name + "_deg" in data["trim"]["fixed"] else name
            raise ModelError(f"'{name}' is a trim input (trim.inputs) and cannot also be fixed: remove it from "
                             f"one of them (an initial guess goes in [trim.initial])", path, f"trim.fixed.{written}")
    fixed.update(tables["fixed"])
    for name in inputs:
        fixed.pop(name, None)
    initial = {k: v for k, v in initial.items() if k in inputs}
    initial.update(tables["initial"])
    objective = trim_t.get("objective")
    if objective is not None and not isinstance(objective, str):
        raise ModelError(f"expected a string, got {objective!r}", path, "trim.objective")
    return TrimSpecification(inputs, targets, fixed, initial, tables, objective, sources, tuple(notes))


__all__ = ["AIRCRAFT_PREFIX", "ANGULAR_OUTPUTS", "CASE_KEYS", "REPLACED_BY_FILE", "TrimSpecification", "apply_overrides", "case_data", "read_condition", "read_trim"]
