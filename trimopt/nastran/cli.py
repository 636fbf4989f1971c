"""``trimopt trim|derivatives|divergence MODEL.bdf --subcase N``: SOL 144 decks on the command line.

Named in the command table of :mod:`trimopt.cli.commands` (the Nastran options are
:func:`trimopt.cli.arguments.add_nastran_arguments`) and imported when a command runs on a deck: :func:`trim`,
:func:`derivatives`, :func:`divergence` (``args -> exit code``: 0 trimmed, 1 trim failed, 2 bad input
— a ModelError, reported by the caller's dispatcher).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from trimopt.cli.arguments import FORMAT_SUFFIXES, file_format
from trimopt.cli.common import check_format_outputs, check_writable, write_text_atomic
from trimopt.errors import ModelError
from trimopt.nastran.case import COEFFICIENTS, VARIANTS, Sol144, build_case, subcase_model
from trimopt.nastran.read import read_bdf

NASTRAN_SUFFIXES = FORMAT_SUFFIXES["nastran"]
EXIT_OK, EXIT_FAILED = 0, 1


def is_nastran(path) -> bool:
    """True for a Nastran bulk-data file name."""
    return file_format(path) == "nastran"


def _load(args):
    if getattr(args, "set", None):  # would otherwise be ignored silently
        raise ModelError("--set applies to case files (TOML), not to Nastran decks: edit the deck (its TRIM card) "
                         "or choose the model with --variant / --route / --rigid", args.case, "--set")
    if getattr(args, "output", None):
        check_writable(args.output)  # before the solve (issue 13)
    model = read_bdf(args.case)
    sub = getattr(args, "subcase", None)
    if sub is None:
        if not model.subcases:
            raise ModelError("no SUBCASE in the case control", model.source, "SUBCASE")
        sub = min(model.subcases)
    return model, sub


def nastran_values(case, result) -> dict:
    """``{LABEL: value}``: every AESTAT and AESURF label of the TRIM in Nastran's units (rad, g)."""
    out = {}
    for lab in case.model.aestat + case.model.control_labels:
        if lab in result.inputs:
            out[lab] = float(result.inputs[lab])
        elif lab in result.outputs:
            out[lab] = float(result.outputs[lab])
    return out


def monitor(case, x) -> dict:
    """Aerodynamic and structural monitor results at trim variables ``x`` (deck units).

    Parameters
    ----------
    case : Sol144Case
    x : (n_x,) array
        Trim variables in the order of ``case.sol.labels``.

    Returns
    -------
    dict
        ``aero`` (the half model's coefficients), ``box_force`` [force], ``hinge_moment``, ``bar_end_a``
        (CBAR/CBEAM end-A forces, Nastran's signs) [force, force·length], ``wing_root``, ``displacements``
        (``{grid: {T1, T2, T3, R1, R2, R3}}`` in each grid's CD system, as Nastran's DISPLACEMENT VECTOR)
        and ``displacements_basic`` (the same in basic axes) [length, rad], ``displacements_T3`` (T3 in CD),
        ``tip_displacement`` (T3 in CD of the grids at the largest span), ``monitor_points`` (``{"structural",
        "aerodynamic"}``: :meth:`~trimopt.nastran.case.Sol144Case.monitor_point_results`). Displacements are
        relative to the SUPORT point (``u_r = 0``). A rigid trim's structure carries the rigid loads
        (:meth:`~trimopt.nastran.case.Sol144.rigid_structure`).
    """
    sol, q = case.sol, case.trim.q
    s = sol.solve(x, q, case.variant)
    fem = sol.fem
    u_g = fem.expand(s["u_a"])
    spec = fem.spec
    F = fem.element_end_forces(u_g)
    out = {"aero": {c: float(v) for c, v in zip(("CX", "CY", "CZ", "CMX", "CMY", "CMZ"), s["C"])},
           "box_force": {int(b): float(q * f) for b, f in zip(case.model.box_ids, s["f_box"])},
           "hinge_moment": case.hinge_moment_results(x, s)}
    bars = {}
    for e, eid in enumerate(spec.elem_ids):
        f = F[e]
        # signs of Nastran's CBAR force output (checked on HA144A subcase 2, Listing 7-3)
        bars[int(eid)] = {"axial": float(-f[0]), "shear_1": float(-f[1]), "shear_2": float(-f[2]),
                          "torque": float(-f[3]), "bending_1": float(-f[5]), "bending_2": float(f[4])}
    out["bar_end_a"] = bars
    y = spec.xyz[:, 1]
    tol = 1e-6 * max(1.0, np.abs(spec.xyz).max())
    ends = spec.elem_nodes
    root = [e for e in range(len(spec.elem_ids))
            if min(abs(y[ends[e, 0]]), abs(y[ends[e, 1]])) <= tol < max(abs(y[ends[e, 0]]), abs(y[ends[e, 1]]))]
    if root:
        e = max(root, key=lambda k: abs(y[ends[k]]).max())
        eid = int(spec.elem_ids[e])
        b = bars[eid]
        out["wing_root"] = {"element": eid, "shear": b["shear_1"], "bending": b["bending_1"], "torsion": b["torque"]}
    u_cd = u_g.reshape(-1, 6)  # each grid's CD system (the frame's dofs)
    u_basic = np.concatenate([np.einsum("nij,nj->ni", spec.cd, u_cd[:, :3]),
                              np.einsum("nij,nj->ni", spec.cd, u_cd[:, 3:])], axis=1)
    names = ("T1", "T2", "T3", "R1", "R2", "R3")
    ids = [int(n) for n in spec.node_ids]
    out["displacements"] = {n: dict(zip(names, map(float, u))) for n, u in zip(ids, u_cd)}
    out["displacements_basic"] = {n: dict(zip(names, map(float, u))) for n, u in zip(ids, u_basic)}
    out["displacements_T3"] = {n: float(u[2]) for n, u in zip(ids, u_cd)}
    tip = np.nonzero(np.abs(np.abs(y) - np.abs(y).max()) <= tol)[0]
    out["tip_displacement"] = {ids[i]: float(u_cd[i, 2]) for i in tip}
    out["monitor_points"] = case.monitor_point_results(x, s)
    return out


def _write(payload, path):
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)

    def clean(o):
        if isinstance(o, float) and not math.isfinite(o):
            return None
        if isinstance(o, dict):
            return {str(k): clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o

    write_text_atomic(p, json.dumps(clean(payload), indent=2) + "\n")  # names the file, no temporary left


def trim(args) -> int:
    """Trim a subcase; print the Nastran trim table; write JSON with ``"nastran"`` and ``"monitor"``."""
    check_format_outputs(args, "Nastran decks")  # its own writer: JSON only, no section loads or ParaView files
    model, sub = _load(args)
    case = build_case(model, sub, rigid=getattr(args, "rigid", False), variant=getattr(args, "variant", None),
                      route=getattr(args, "route", "rom") or "rom")
    solver = getattr(args, "solver", None) or case.solver
    result = case.run(solver)
    values = nastran_values(case, result)
    coupling = result.extra.get("coupling")  # the partitioned route's loop counts (Sol144Case.run)
    quiet = getattr(args, "quiet", False)
    if not quiet:
        out = sys.stdout
        print(f"{model.source}: subcase {sub} ({model.subcases[sub].label}), TRIM {case.trim.tid}: Mach "
              f"{case.trim.mach:g}, q {case.trim.q:g}; {case.variant}, route {case.route}, solver {solver}", file=out)
        print(f"status : {result.status.value} ({'trimmed' if result.success else 'FAILED'})", file=out)
        if coupling is not None:
            print(f"coupling: {coupling['fsi_solves']} loop solves, {coupling['coupling_iterations']} coupling "
                  f"iterations ({coupling['acceleration']})", file=out)
        print("        AEROELASTIC TRIM VARIABLES", file=out)
        print(f"  {'LABEL':<10} {'KIND':<6} {'VALUE':>14}", file=out)
        for lab, v in values.items():
            kind = "FREE" if lab in case.problem.trim_inputs else "FIXED"
            print(f"  {lab:<10} {kind:<6} {v:14.6E}", file=out)
        if result.success and case.model.controls:
            z = [values.get(lab, 0.0) for lab in case.sol.labels]
            print("        CONTROL SURFACE POSITION AND HINGE MOMENT RESULTS (force x length, deck units)", file=out)
            print(f"  {'SURFACE':<10} {'POSITION':>14} {'HINGE MOMENT':>14} {'RIGID AIR':>14} {'CH':>14}", file=out)
            for lab, h in case.hinge_moment_results(z).items():
                print(f"  {lab:<10} {h['position']:14.6E} {h['H']:14.6E} {h['H_rigid']:14.6E} {h['CH']:14.6E}",
                      file=out)
    elif not result.success:
        print(f"trim failed: {result.status.value}: {result.message}", file=sys.stderr)
    if getattr(args, "output", None):
        z = [values.get(lab, 0.0) for lab in case.sol.labels]
        payload = result.to_dict()
        payload.update(model=model.source, subcase=sub, trim=case.trim.tid, variant=case.variant, route=case.route,
                       mach=case.trim.mach, dynamic_pressure=case.trim.q, units="as in the deck",
                       hinge_moment_units={"H": "force x length (deck units)", "CH": "H / (q CREFS CREFC)"},
                       nastran=values, monitor=monitor(case, z) if result.success else None)
        _write(payload, args.output)
    return EXIT_OK if result.success else EXIT_FAILED


def derivative_tables(model, sub) -> tuple:
    """``({"rigid": {...}, "restrained": {...}, "unrestrained": {...}, "hinge_moment": {...}}, sol, trim)``.

    The stability tables have keys ``Cz_ANGLEA``, ``Cm_0`` …; ``hinge_moment`` (decks with an AESURF) is
    ``{variant: {AESURF label: {"CH_0", "CH_ANGLEA", …, "CH_URDD3", …}}}``
    (:meth:`~trimopt.nastran.case.Sol144.hinge_moment_derivatives`).

    The subcase's TRIM and aerodynamic symmetry (AESYMXZ over AEROS SYMXZ) as the trim's
    (:func:`~trimopt.nastran.case.subcase_model`).
    """
    model, trim = subcase_model(model, sub)
    sol = Sol144(model, trim.mach)
    names = dict(zip(COEFFICIENTS, ("Cx", "Cy", "Cz", "Cmx", "Cm", "Cmz")))
    out: dict = {}
    for variant in ("rigid", "restrained", "unrestrained"):
        d = sol.derivatives(trim.q, variant)
        out[variant] = {f"{names[k.split('_', 1)[0]]}_{k.split('_', 1)[1]}": v for k, v in d.items()}
    if model.controls:
        out["hinge_moment"] = {v: sol.hinge_moment_derivatives(trim.q, v) for v in ("rigid", "restrained", "unrestrained")}
    return out, sol, trim


def derivatives(args) -> int:
    """Print and write Nastran's non-dimensional stability and control derivative tables."""
    model, sub = _load(args)
    tables, sol, trim = derivative_tables(model, sub)
    if not getattr(args, "quiet", False):
        print(f"{model.source}: subcase {sub}, Mach {trim.mach:g}, q {trim.q:g}; RCSID {model.aero.rcsid.cid} axes "
              "about its origin (Nastran signs: Cz < 0 for lift when RCSID z points down)")
        print("        NON-DIMENSIONAL STABILITY AND CONTROL DERIVATIVE COEFFICIENTS")
        print(f"  {'TRIM VARIABLE':<14}{'COEFF':<6}{'RIGID':>14}{'RESTRAINED':>14}{'UNRESTRAINED':>14}")
        for lab in ("0",) + sol.labels:
            for c in ("Cx", "Cy", "Cz", "Cmx", "Cm", "Cmz"):
                key = f"{c}_{lab}"
                name = "INTERCEPT" if lab == "0" else lab
                print(f"  {name:<14}{c.upper():<6}" + "".join(f"{tables[v][key]:14.6E}" for v in VARIANTS))
        hinge = tables.get("hinge_moment", {})
        for c in model.controls:
            print("        NON-DIMENSIONAL HINGE MOMENT DERIVATIVE COEFFICIENTS")
            print(f"  CONTROL SURFACE = {c.label}  REFERENCE CHORD LENGTH = {c.crefc:.6E}  REFERENCE AREA = {c.crefs:.6E}")
            print(f"  {'TRIM VARIABLE':<14}{'RIGID':>14}{'RESTRAINED':>14}{'UNRESTRAINED':>14}")
            for lab in ("0",) + sol.labels + sol.accel_labels:
                name = "AT REFERENCE" if lab == "0" else lab
                print(f"  {name:<14}" + "".join(f"{hinge[v][c.label][f'CH_{lab}']:14.6E}" for v in VARIANTS))
    if getattr(args, "output", None):
        _write(dict(model=model.source, subcase=sub, mach=trim.mach, dynamic_pressure=trim.q, **tables), args.output)
    return EXIT_OK


def divergence(args) -> int:
    """Divergence dynamic pressure of the restrained aircraft at the subcase's Mach number."""
    model, sub = _load(args)
    model, trim = subcase_model(model, sub)
    qd = Sol144(model, trim.mach).divergence_q()
    if not getattr(args, "quiet", False):
        print(f"{model.source}: Mach {trim.mach:g}: divergence dynamic pressure of the restrained aircraft "
              f"q_D = {qd:.6g} (deck units); subcase q = {trim.q:g} ({trim.q / qd:.3f} q_D)")
    if getattr(args, "output", None):
        _write(dict(model=model.source, subcase=sub, mach=trim.mach, divergence_dynamic_pressure=qd), args.output)
    return EXIT_OK
