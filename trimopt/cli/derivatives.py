"""``trimopt derivatives`` and ``trimopt divergence`` on case files (TOML).

Rigid, restrained and unrestrained stability and control derivatives (Nastran SOL 144 style) at the
trimmed state, and the divergence dynamic pressure of the elastic aircraft from the reduced-order
model's eigenvalue problem.
"""

from __future__ import annotations

import math
import sys

from trimopt import atmosphere
from trimopt.case import load_case, make_aero_model
from trimopt.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    check_output,
    check_writable,
    parse_assignments,
    write_json,
    write_result_json,
)
from trimopt.elastic.rom import ReducedOrderAeroelastic
from trimopt.errors import ModelError
from trimopt.flight.derivatives import stability_derivatives
from trimopt.fsi.callback import ElasticVLM
from trimopt.post.output import UNITS, provenance

DERIVATIVE_ROWS = ("CL_alpha", "Cm_alpha", "CL_q", "Cm_q", "CL_eta", "Cm_eta", "CL_elevator", "Cm_elevator",
                   "CY_beta", "Cl_beta", "Cn_beta", "Cl_p", "Cn_r", "Cl_aileron", "Cn_rudder")


def _rom_for(case):
    """The reduced-order model of the case's aircraft at its condition (the case's own if route = rom)."""
    aero = case.model.aero
    if isinstance(aero, ReducedOrderAeroelastic):
        return aero
    if case.model.aircraft.extra.get("structure") is None:
        return None
    return make_aero_model(case.model.aircraft, mach=case.condition.mach, rho=case.condition.rho, route="rom")


def cmd_derivatives(args) -> int:
    """Trim, then print rigid / restrained / unrestrained derivatives (Nastran SOL 144 style)."""
    if args.output:
        check_writable(args.output)
    check_output(args.output, suffixes=(".json",))
    case = load_case(args.case, solver=args.solver, jacobian=args.jacobian,
                     overrides=parse_assignments(getattr(args, "set", None)) or None)
    result = case.run(args.solver)
    if not result.success:
        print(f"trim failed: {result.status.value}: {result.message}", file=sys.stderr)
        if args.output:
            write_result_json(result, case, args.output)
        return EXIT_FAILED
    rom = _rom_for(case)

    class _View:  # a FlightModel-like view with another aero provider
        def __init__(self, aero):
            self.aero, self.aircraft = aero, case.model.aircraft

    tables = {}
    if rom is None:
        tables["rigid"] = stability_derivatives(case.model, result.inputs, case.condition)
    else:
        for kind in ("rigid", "restrained", "unrestrained"):
            try:
                tables[kind] = stability_derivatives(_View(rom.variant(kind)), result.inputs, case.condition)
            except ModelError as err:
                if kind != "unrestrained":
                    raise
                print(f"note: unrestrained derivatives need the wing mass ({err.detail})", file=sys.stderr)
    cols = list(tables)
    rows = [r for r in DERIVATIVE_ROWS if r in tables[cols[0]].values]
    if not args.quiet:
        print(f"case {case.name!r}: trimmed ({result.status.value}), α = {math.degrees(result.inputs['alpha']):.4f}°,"
              f" q̄ = {case.condition.qbar:.0f} Pa; derivatives per rad, rates non-dimensional")
        # the ratio column is the second table over the first: restrained / rigid (the unrestrained
        # derivatives, when there are any, only have their own column)
        ratio_label = f"{cols[1]}/{cols[0]}" if len(cols) > 1 else ""
        print(f"{'':>12}" + "".join(f"{c:>14}" for c in cols) + (f"{ratio_label:>18}" if ratio_label else ""))
        for name in rows:
            vals = [tables[c][name] for c in cols]
            ratio = f"{vals[1] / vals[0]:18.4f}" if len(cols) > 1 and vals[0] != 0 else ""
            print(f"{name:>12}" + "".join(f"{v:14.5f}" for v in vals) + ratio)
        print(f"{'x_np [m]':>12}" + "".join(f"{tables[c].neutral_point_x_g:14.4f}" for c in cols))
        print(f"{'margin [%]':>12}" + "".join(f"{100 * tables[c].static_margin:14.2f}" for c in cols))
    if args.output:
        effectiveness = {}
        if len(cols) > 1:
            for ctl in case.model.control_names:
                for coeff in ("CL", "Cm", "Cl", "Cn"):
                    key = f"{coeff}_{ctl}"
                    rig = tables["rigid"].values.get(key, 0.0)
                    if abs(rig) > 1e-9:
                        effectiveness[key] = {c: tables[c].values[key] / rig for c in cols[1:]}
        payload = {"success": True, "status": result.status.value, "message": result.message,
                   "inputs": result.inputs, "outputs": result.outputs,
                   "derivatives": {c: t.to_dict() for c, t in tables.items()},
                   "control_effectiveness": effectiveness,
                   "provenance": provenance(case), "units": {**UNITS, "derivatives": "per rad; rates non-dimensional"}}
        write_json(payload, args.output)
    return EXIT_OK


#: A divergence root above this Mach number lies outside the range of the linear subsonic aerodynamics.
DIVERGENCE_MACH_LIMIT = 1.0


def divergence_report(q_D: float, condition, n_modes: int) -> dict:
    """The divergence numbers of the command (SI): q_D, its ratio to the case's q̄, V_D, Mach_D and whether
    the root lies inside the range of the subsonic linear aerodynamics (``in_envelope``)."""
    c = condition
    finite = math.isfinite(q_D)
    out = {"divergence_qbar": q_D, "qbar": c.qbar, "ratio": q_D / c.qbar if finite else math.inf,
           "V_D_true": math.sqrt(2 * q_D / c.rho) if finite else math.inf,
           "V_D_equivalent": math.sqrt(2 * q_D / atmosphere.RHO0) if finite else math.inf,
           "altitude": c.altitude, "mach_of_influence_matrix": c.mach, "n_modes": n_modes}
    out["mach_D"] = out["V_D_true"] / c.a
    #: the largest q̄ the statement "no divergence below" covers: Mach 1 at the case's altitude
    out["qbar_mach_limit"] = 0.5 * c.rho * (DIVERGENCE_MACH_LIMIT * c.a) ** 2
    out["in_envelope"] = bool(finite and out["mach_D"] < DIVERGENCE_MACH_LIMIT)
    out["no_divergence_below_qbar"] = q_D if out["in_envelope"] else out["qbar_mach_limit"]
    return out


def cmd_divergence(args) -> int:
    """Divergence dynamic pressure of the case's elastic aircraft from the ROM eigenvalue problem."""
    if args.output:
        check_writable(args.output)
    check_output(args.output, suffixes=(".json",))
    case = load_case(args.case, solver=args.solver)
    inner = case.model.aero
    inner = getattr(inner, "inner", inner)
    if not isinstance(inner, (ReducedOrderAeroelastic, ElasticVLM)):
        raise ModelError("the case is rigid ([model] route = 'rigid'): divergence needs an elastic route "
                         "('rom', 'partitioned' or 'partitioned_linear')", case.path, "model.route")
    rom = _rom_for(case)
    if rom is None:
        raise ModelError("the aircraft has no [structure]: nothing can diverge", case.path, "aircraft")
    c = case.condition
    out = divergence_report(rom.divergence_qbar(), c, rom.n_modes)
    q_D = out["divergence_qbar"]
    if not args.quiet:
        if out["in_envelope"]:
            print(f"case {case.name!r}: divergence dynamic pressure q_D = {q_D:.6g} Pa "
                  f"({out['ratio']:.3g} x the case's {c.qbar:.6g} Pa)")
            print(f"  at {c.altitude:.0f} m: V_D = {out['V_D_true']:.1f} m/s TAS ({out['V_D_equivalent']:.1f} m/s "
                  f"EAS, Mach {out['mach_D']:.3f}; influence matrix at Mach {c.mach:.3f})")
        else:
            root = (f"the linear model's root q_D = {q_D:.4g} Pa (Mach {out['mach_D']:.3g}) lies beyond Mach "
                    f"{DIVERGENCE_MACH_LIMIT:g}, outside its subsonic aerodynamics" if math.isfinite(q_D)
                    else "the linear model has no divergence root")
            print(f"case {case.name!r}: no divergence below q̄ = {out['qbar_mach_limit']:.6g} Pa "
                  f"(Mach {DIVERGENCE_MACH_LIMIT:g} at {c.altitude:.0f} m, "
                  f"{out['qbar_mach_limit'] / c.qbar:.3g} x the case's {c.qbar:.6g} Pa); {root}")
    if args.solver:
        result = case.run(args.solver)
        out["trim"] = {"success": bool(result.success), "status": result.status.value,
                       "alpha": result.inputs.get("alpha"), "qbar": c.qbar}
        if not args.quiet:
            # q̄ / q_D only of a root inside the aerodynamics; else q̄ against the bound quoted above
            margin = (f"q̄ / q_D = {c.qbar / q_D:.4f}" if out["in_envelope"] else
                      f"no q_D inside the aerodynamics; q̄ = {c.qbar / out['qbar_mach_limit']:.4f} x the "
                      f"{out['qbar_mach_limit']:.6g} Pa below which it does not diverge")
            print(f"  trimmed with {args.solver}: {result.status.value}, α = "
                  f"{math.degrees(result.inputs['alpha']):.4f}°, {margin}")
    if args.output:
        write_json({**out, "provenance": provenance(case), "units": {"divergence_qbar": "Pa", "qbar": "Pa",
                    "V_D_true": "m/s", "V_D_equivalent": "m/s", "altitude": "m"}}, args.output)
    return EXIT_OK


__all__ = ["cmd_derivatives", "cmd_divergence", "divergence_report"]
