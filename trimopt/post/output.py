"""Result files that carry their context: provenance, units, CSV tables of results and section loads.

* :func:`provenance` — trimopt version, UTC date, the input files (case, aircraft, files they name)
  with SHA-256 hashes, the Python and CasADi versions;
* :data:`UNITS` — the units block of every result file (SI, radians in code, the file keys' suffixes);
* :func:`result_rows` / :func:`write_result_csv` — one flat ``name,value,unit`` table of a trim result
  (angles also in degrees, ``alpha_deg``);
* :func:`write_section_loads_csv` — one row per cut of every surface half;
* :func:`add_sweep_context` — the same provenance and units in a sweep's ``STEM.summary.json``.
"""

from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import io
import json
import math
import platform
from pathlib import Path

import casadi as ca

from trimopt import __version__
from trimopt.aero.section_loads import SECTION_COLUMNS
from trimopt.flight.eom import is_angular
from trimopt.study.sweep import load_sweep
from trimopt.tables import read_toml
from trimopt.trim.result import QUANTITY_UNITS

INPUT_NAMES = ("alpha", "beta", "theta", "phi", "psi", "p", "q", "r", "V", "thrust")
#: Units of the quantities in result files (keys as written there).
UNITS: dict = {
    "system": "SI; angles in radians, rates in rad/s (columns ending in _deg in degrees)",
    "inputs": {**{k: QUANTITY_UNITS[k] for k in INPUT_NAMES}, "controls": "rad"},
    "outputs": {k: u for k, u in QUANTITY_UNITS.items() if k not in INPUT_NAMES},
    "section_loads": {name: unit for name, unit in SECTION_COLUMNS if unit},
    "condition": {"mach": "-", "altitude": "m", "V": "m/s", "rho": "kg/m^3", "a": "m/s", "g": "m/s^2"},
}


def file_hash(path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


def input_files(case) -> list[Path]:
    """The case file, its aircraft file and the existing files either names by a string value."""
    paths = [Path(case.path).resolve()]
    source = getattr(case.model.aircraft, "source", None)
    if source:
        paths.append(Path(source).resolve())
    for value in _strings(getattr(case, "data", {})):
        if value.endswith((".toml", ".dat", ".avl", ".mass", ".run", ".bdf", ".json", ".csv")):
            p = (paths[0].parent / value).resolve()
            if p.is_file() and p not in paths:
                paths.append(p)
    return paths


def _strings(obj):
    if isinstance(obj, str):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _strings(v)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            yield from _strings(v)


def provenance(case=None, files=()) -> dict:
    """Where a result came from: version, date, input files with hashes (see the module docstring)."""
    paths = list(input_files(case)) if case is not None else []
    paths += [Path(f).resolve() for f in files if Path(f).resolve() not in paths]
    out = {"trimopt_version": __version__,
           "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
           "python": platform.python_version(), "casadi": getattr(ca, "__version__", "unknown"),
           "input_files": [{"path": str(p), "sha256": file_hash(p)} for p in paths if p.is_file()]}
    overrides = getattr(case, "overrides", None)
    if overrides:  # the files' hashes are those of the files as written: say what replaced their values
        out["overrides"] = {str(k): v for k, v in overrides.items()}
    return out


def sweep_provenance(sweep) -> dict:
    """:func:`provenance` of a sweep: the sweep file, its base case and that case's aircraft file."""
    spec = load_sweep(sweep)
    files = [Path(spec.path), Path(spec.case)]
    aircraft = read_toml(spec.case).get("aircraft")
    if isinstance(aircraft, str):
        files.append((Path(spec.case).parent / aircraft).resolve())
    return provenance(None, files)


def add_sweep_context(summary_path, sweep) -> Path:
    """Add the provenance and units blocks to a sweep's ``STEM.summary.json``."""
    path = Path(summary_path)
    payload = json.loads(path.read_text())
    payload["provenance"] = sweep_provenance(sweep)
    payload["units"] = UNITS
    return _write(path, json.dumps(payload, indent=1, allow_nan=True))


def _unit(name: str, model=None) -> str:
    inputs: dict = UNITS["inputs"]
    outputs: dict = UNITS["outputs"]
    if name in inputs:
        return inputs[name]
    if name in outputs:
        return outputs[name]
    if model is not None and name in getattr(model, "control_names", ()):
        return "rad"
    return ""


def result_rows(result, model=None) -> list[tuple[str, str, float, str]]:
    """``(group, name, value, unit)`` rows of a trim result: status, inputs, outputs, targets.

    Angular inputs and outputs get a second row ``NAME_deg`` in degrees.
    """
    rows: list[tuple[str, str, float, str]] = [
        ("status", "success", float(bool(result.success)), "-"), ("status", "quality", float(result.quality), "-"),
        ("status", "iterations", float(result.iterations), "-")]
    for group, values in (("input", result.inputs), ("output", result.outputs), ("target", result.targets)):
        for name, value in values.items():
            unit = _unit(name, model)
            rows.append((group, name, float(value), unit))
            angular = unit == "rad" or (model is not None and is_angular(name, model))
            if angular:  # a rate's degrees are per second
                rows.append((group, f"{name}_deg", math.degrees(float(value)), "deg/s" if unit == "rad/s" else "deg"))
    return rows


def result_csv_text(result, model=None, meta: dict | None = None) -> str:
    """The CSV text of :func:`result_rows` (``# key: value`` comment lines from ``meta`` first)."""
    buf = io.StringIO()
    for key, value in (meta or {}).items():
        buf.write(f"# {key}: {value}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["group", "name", "value", "unit"])
    for g, n, v, u in result_rows(result, model):
        w.writerow([g, n, repr(v) if math.isfinite(v) else "", u])
    return buf.getvalue()


def _write(path, text: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path


def write_result_csv(result, path, case=None) -> Path:
    """Write a trim result as a ``group,name,value,unit`` CSV with provenance comment lines."""
    meta = {}
    if case is not None:
        prov = provenance(case)
        meta = {"case": case.path, "trimopt": prov["trimopt_version"], "date": prov["date"],
                **{f"input {i}": f"{f['path']} sha256={f['sha256']}" for i, f in enumerate(prov["input_files"])}}
        if "overrides" in prov:
            meta["overrides"] = ", ".join(f"{k}={v}" for k, v in prov["overrides"].items())
    return _write(path, result_csv_text(result, case.model if case is not None else None, meta))


def write_section_loads_csv(path, sections, meta: dict | None = None) -> Path:
    """One row per cut of every surface half; columns with their units (``shear_N``, ``bending_Nm`` …)."""
    buf = io.StringIO()
    for key, value in (meta or {}).items():
        buf.write(f"# {key}: {value}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([f"{c}_{u.replace(' ', '')}" if u and u != "-" else c for c, u in SECTION_COLUMNS])
    for s in sections:
        for row in s.rows():
            w.writerow([row[0], row[1], *(repr(float(v)) for v in row[2:])])
    return _write(path, buf.getvalue())


__all__ = ["UNITS", "add_sweep_context", "file_hash", "sweep_provenance", "input_files", "provenance", "result_csv_text", "result_rows", "write_result_csv",
           "write_section_loads_csv"]
