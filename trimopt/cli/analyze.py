"""``trimopt analyze CASE.toml|MODEL.avl [--set KEY=VALUE ...]``: the aerodynamics at one fixed state.

The equivalent of AVL's OPER ``x``: totals, stability-axis derivatives and strip loads
(:mod:`trimopt.analysis`), on screen and, with ``--output FILE.json`` / ``--csv FILE.csv``, in files.

``--set`` keys without a dot set the state: ``alpha_deg``, ``beta_deg``, ``pb2V``, ``qc2V``, ``rb2V``
(stability-axis rates, AVL's pb/2V …), ``<control>_deg`` (trimopt's control names and signs; for an
AVL model also AVL's control names and signs), ``V`` [m/s], ``mach``, ``rho`` [kg/m^3]. Keys with a
dot are overrides of the case file, as the Python API's (``condition.mach=0.7``,
``aircraft.mass.cg=[25.0, 0.0, 0.0]``). Values are TOML literals (``2``, ``-1.5``, ``[1, 2, 3]``,
``"text"``); anything else is taken as a string. The default state is the case's initial trim guess
(and its fixed values): ``alpha``, ``beta``, controls, rates; 0 for an AVL model.
"""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

from trimopt.aero.vlm_data import VLMAeroData
from trimopt.analysis import analyze_state, format_analysis, format_strips
from trimopt.avl.convert import load_avl
from trimopt.case import load_case
from trimopt.cli.common import EXIT_OK, check_writable, parse_assignments
from trimopt.errors import ModelError
from trimopt.post.state import state_from_loads
from trimopt.post.vtk import write_vtk

_STATE_KEYS = ("alpha_deg", "beta_deg", "pb2V", "qc2V", "rb2V", "V", "mach", "rho")


def _number(values, key):
    v = values[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ModelError(f"--set {key}: expected a number, got {v!r}", key=key)
    return float(v)


def _state(values: dict, control_names, aliases: dict, base: dict) -> dict:
    """The state from ``base`` and the ``--set`` state keys; unknown keys are errors."""
    state = dict(base)
    controls = dict(base.get("controls", {}))
    for key in values:
        if key in _STATE_KEYS:
            v = _number(values, key)
            name = {"alpha_deg": "alpha", "beta_deg": "beta", "pb2V": "p_hat", "qc2V": "q_hat", "rb2V": "r_hat"}.get(key, key)
            state[name] = math.radians(v) if key.endswith("_deg") else v
            continue
        if key.endswith("_deg"):
            name = key[:-4]
            if name in control_names:
                controls[name] = math.radians(_number(values, key))
                continue
            if name in aliases:
                t, sign = aliases[name]
                controls[t] = sign * math.radians(_number(values, key))
                continue
        raise ModelError(f"--set {key}: unknown state key; expected one of {list(_STATE_KEYS)}, "
                         f"<control>_deg for {sorted(set(control_names) | set(aliases))}, or a dotted case key",
                         key=key)
    state["controls"] = controls
    return state


def _sibling(model: Path, suffix: str):
    cand = model.with_suffix(suffix)
    return cand if cand.exists() else None


def analyze(args) -> int:
    """``trimopt analyze``: print (and write) the fixed-state analysis; exit 0 (2 for bad input)."""
    path = Path(args.case)
    for out in (getattr(args, "output", None), getattr(args, "csv", None)):
        if out:
            check_writable(out, "--csv" if out == getattr(args, "csv", None) else "--output")
    values = parse_assignments(getattr(args, "set", []))
    dotted = {k: v for k, v in values.items() if "." in k}
    plain = {k: v for k, v in values.items() if "." not in k}
    if path.suffix.lower() == ".avl":
        if dotted:
            raise ModelError(f"dotted --set keys {sorted(dotted)} apply to case files, not AVL models", path)
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            mass = Path(args.mass) if getattr(args, "mass", None) else _sibling(path, ".mass")
            model = load_avl(path, mass)
        for w in {str(r.message) for r in rec}:
            print(f"trimopt: warning: {w}", file=sys.stderr)
        aircraft = model.aircraft
        src = aircraft.extra["sources"]["avl"]
        aliases = {a: (t, float(src.get("signs", {}).get(t, 1.0))) for t, a in src.get("controls", {}).items()}
        base = {"alpha": 0.0, "beta": 0.0, "p_hat": 0.0, "q_hat": 0.0, "r_hat": 0.0, "V": 1.0,
                "mach": float(src.get("mach", 0.0)), "rho": float(src.get("rho", 1.225)), "controls": {}}
    else:
        case = load_case(path, overrides=dotted or None)
        aircraft = case.model.aircraft
        cond = case.condition
        prob = case.problem
        z = dict(zip(case.model.input_names, prob.x_base))  # fixed values and defaults
        z.update(zip(prob.trim_inputs, prob.z0))  # the initial trim guess
        names = aircraft.aero.control_names
        V = float(z.get("V", cond.V))
        b, c = aircraft.reference.b, aircraft.reference.cbar
        a0 = float(z.get("alpha", 0.0))
        ps = float(z.get("p", 0.0)) * math.cos(a0) + float(z.get("r", 0.0)) * math.sin(a0)
        rs = float(z.get("r", 0.0)) * math.cos(a0) - float(z.get("p", 0.0)) * math.sin(a0)
        base = {"alpha": a0, "beta": float(z.get("beta", 0.0)), "p_hat": ps * b / (2 * V),
                "q_hat": float(z.get("q", 0.0)) * c / (2 * V), "r_hat": rs * b / (2 * V), "V": V,
                "mach": float(cond.mach), "rho": float(cond.rho),
                "controls": {n: float(z.get(n, 0.0)) for n in names}}
        aliases = {}
    state = _state(plain, aircraft.aero.control_names if isinstance(aircraft.aero, VLMAeroData) else (),
                   aliases, base)
    res = analyze_state(aircraft, V=state["V"], alpha=state["alpha"], beta=state["beta"], p_hat=state["p_hat"],
                        q_hat=state["q_hat"], r_hat=state["r_hat"], controls=state["controls"], mach=state["mach"],
                        rho=state["rho"], derivatives=not getattr(args, "no_derivatives", False))
    if not getattr(args, "quiet", False):
        print(f"{aircraft.name} ({path.name}): fixed-state vortex-lattice analysis")
        print(format_analysis(res))
        if getattr(args, "strips", False):
            print("")
            print(format_strips(res))
    if getattr(args, "output", None):
        res.write_json(args.output)
    if getattr(args, "vtk", None):
        state_out = state_from_loads("rigid", res.lattice, None, res.loads, res.loads.qbar)
        for written in write_vtk(args.vtk, state_out, name=path.stem):
            if not getattr(args, "quiet", False):
                print(f"wrote {written}")
    if getattr(args, "csv", None):
        res.write_csv(args.csv)
    return EXIT_OK
