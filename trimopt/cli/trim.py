"""``trimopt trim CASE.toml``: trim one case file, print the iterations and the result, write files.

The files (``--output``, ``--section-loads``, ``--vtk``) are written by
:func:`trimopt.cli.outputs.write_trim_outputs`, imported only when one is asked for
(:data:`WRITE_OUTPUTS`): a trim that writes nothing does not load the post-processing; the same for
``--derivatives`` (:data:`STABILITY_DERIVATIVES`).
"""

from __future__ import annotations

import sys

from trimopt.case import load_case
from trimopt.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    IterationTable,
    check_output,
    check_writable,
    parse_assignments,
    print_derivatives,
    print_summary,
)
from trimopt.deferred import resolve
from trimopt.errors import ModelError

#: Suffixes ``--section-loads`` writes: a table or a figure.
SECTION_SUFFIXES = (".csv", ".png", ".pdf", ".svg")
#: The writer of ``--output``, ``--section-loads`` and ``--vtk`` (the trimmed state's loads and files).
WRITE_OUTPUTS = "trimopt.cli.outputs:write_trim_outputs"
#: The derivatives of ``--derivatives`` (the aero Function's AD Jacobian at the trimmed state).
STABILITY_DERIVATIVES = "trimopt.flight.derivatives:stability_derivatives"


def cmd_trim(args) -> int:
    """``trimopt trim CASE.toml`` (exit code 0 trimmed, 1 failed; a ModelError is reported as 2)."""
    setup = getattr(args, "setup", None)
    given = [flag for flag, value in (("--mass", getattr(args, "mass", None)), ("--run", getattr(args, "run", None)),
                                      ("--case", getattr(args, "run_case", None)),
                                      ("--setup", None if setup == "run" else setup)) if value is not None]
    if given:  # AVL-only options with a TOML case would otherwise be ignored silently
        raise ModelError(f"{', '.join(given)} apply to AVL models (MODEL.avl) only, not to a case file", args.case,
                         given[0])
    given = [flag for flag, value in (("--subcase", getattr(args, "subcase", None)),
                                      ("--rigid", getattr(args, "rigid", False) or None),
                                      ("--route", getattr(args, "route", None)),
                                      ("--variant", getattr(args, "variant", None))) if value is not None]
    if given:  # and so would the Nastran-only ones ([model] route = ... chooses a case file's route)
        raise ModelError(f"{', '.join(given)} apply to Nastran decks (MODEL.bdf) only, not to a case file; a case "
                         "file's route is its [model] route (--set model.route=...)", args.case, given[0])
    if args.output:
        check_writable(args.output)  # before the solve, not after it
    check_output(args.output)
    for target in args.section_loads or ():
        check_writable(target, "--section-loads")
        check_output(target, "--section-loads", SECTION_SUFFIXES)
    case = load_case(args.case, solver=args.solver, jacobian=args.jacobian,
                     overrides=parse_assignments(getattr(args, "set", None)) or None)
    if (args.section_loads or args.vtk) and case.model.aircraft.aero_model != "vlm":  # before the trim, not after
        raise ModelError("section loads and ParaView files need a vortex-lattice aircraft (this one's aerodynamics "
                         f"are {case.model.aircraft.aero_model!r})", case.path,
                         "--section-loads" if args.section_loads else "--vtk")
    out = sys.stdout
    table = None
    if not args.quiet:
        print(f"case {case.name!r}: {case.model.aircraft.name}, {case.model.dof}-DoF, Mach {case.condition.mach:.3f}, "
              f"{case.condition.altitude:.0f} m, solver {args.solver or case.solver}", file=out)
        if case.specification is not None:
            print(f"trim inputs {list(case.problem.trim_inputs)}; targets: {case.specification.describe_targets()}",
                  file=out)
        if (args.solver or case.solver) == "newton":
            table = IterationTable(case.problem, out)
            table.start()
    result = case.run(args.solver, callback=table)
    if table is not None and result.history:
        table(result.history[-1])  # the returned point
    if not args.quiet:
        if result.solver == "ipopt" and args.verbose:
            for it in result.history:
                print(f"{it.k:3d} obj {it.extra.get('objective', float('nan')):.6e} "
                      f"inf_pr {it.extra.get('inf_pr', float('nan')):.3e}", file=out)
        print_summary(result, case.problem, out)
    elif not result.success:
        print(f"trim failed: {result.status.value}: {result.message}", file=sys.stderr)
    cause = case.model.aero.last_error
    if args.verbose and not result.success and cause is not None:  # the provider's own error, in full
        print(f"provider error ({type(cause).__name__}): {cause}", file=out)
    derivatives = None
    if args.derivatives and result.success:
        derivatives = resolve(STABILITY_DERIVATIVES)(case.model, result.inputs, case.condition)
        if not args.quiet:
            print_derivatives(derivatives, out)
    if args.output or args.section_loads or args.vtk:
        resolve(WRITE_OUTPUTS)(result, case, args, derivatives)
    return EXIT_OK if result.success else EXIT_FAILED


__all__ = ["SECTION_SUFFIXES", "STABILITY_DERIVATIVES", "WRITE_OUTPUTS", "cmd_trim"]
