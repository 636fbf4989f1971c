"""What a finished ``trimopt trim`` of a case file writes: ``--output``, ``--section-loads``, ``--vtk``.

:func:`write_trim_outputs` evaluates the trimmed state (panel forces, section loads, the coupling
iterations) with :mod:`trimopt.post` and writes the files. :mod:`trimopt.cli.trim` names it as a
deferred target and imports it only when an output is asked for, so a trim that writes nothing does
not load the post-processing (nor, through it, the elastic routes' modules).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from trimopt.cli.common import write_json, write_result_json
from trimopt.errors import TrimoptError
from trimopt.plots import plot_section_loads, save_figure
from trimopt.post.output import UNITS, provenance, write_result_csv, write_section_loads_csv
from trimopt.post.state import TrimmedState, trimmed_state
from trimopt.post.vtk import write_vtk
from trimopt.trim.status import TrimStatus


def _write_section_loads(target, case, state: TrimmedState, result, quiet: bool) -> None:
    """One ``--section-loads`` file: CSV, or a figure by its suffix."""
    if str(target).lower().endswith(".csv"):
        write_section_loads_csv(target, state.sections, {"case": case.path, "route": state.route,
                                                         **({"overrides": ", ".join(f"{k}={v}" for k, v in
                                                                                    case.overrides.items())}
                                                            if getattr(case, "overrides", None) else {}),
                                                         "content": state.load_content,
                                                         "trimopt": provenance()["trimopt_version"]})
        if not quiet:
            print(f"wrote {target}")
    else:
        _plot_sections(target, case, state, result, quiet=quiet)


def write_trim_outputs(result, case, args, derivatives=None):
    """``--output`` (JSON or CSV), ``--section-loads`` and ``--vtk`` of a finished trim (:func:`~trimopt.cli.trim.cmd_trim`
    refuses the last two for a model without a lattice before the trim)."""
    state, failure = None, None
    requested = bool(args.section_loads or args.vtk)
    want_state = requested or (args.output and str(args.output).lower().endswith(".json"))
    if want_state and case.model.aircraft.aero_model == "vlm":
        if not all(map(math.isfinite, result.inputs.values())):
            failure = TrimoptError("the trim returned non-finite inputs: no loads to evaluate")
        elif result.status is TrimStatus.LOADS_FAILED and case.model.expensive:  # not run a failing program again
            failure = TrimoptError("a loads or structure solve failed: the loads at the returned point are not "
                                   "evaluated again")
        else:
            try:
                state = trimmed_state(case, result, replay_coupling=bool(args.vtk))
            except TrimoptError as err:  # e.g. the FSI loop fails at a failed trim's last point
                failure = err
    if failure is not None and not args.quiet:
        print(f"trimopt: note: no section loads at the returned point ({failure})", file=sys.stderr)
    if args.output:
        if str(args.output).lower().endswith(".csv"):
            write_result_csv(result, args.output, case)
        else:
            if state is not None:
                result = dataclasses.replace(result, extra={**result.extra, "loads": state.summary()})
            write_result_json(result, case, args.output, derivatives=derivatives)
            add_context(args.output, case)
    if state is not None:
        for target in args.section_loads or ():
            _write_section_loads(target, case, state, result, quiet=args.quiet)
    if requested and state is None:
        raise failure if failure is not None else TrimoptError("no loads at the returned point")
    if args.vtk and state is not None:  # (a state: requested above)
        files = write_vtk(args.vtk, state, name=case.path.stem)
        if not args.quiet:
            print(f"wrote {len(files)} ParaView files to {args.vtk}/ ({case.path.stem}_lattice.vtu"
                  + (f", {case.path.stem}_fsi.pvd" if state.coupling else "") + ")")
    return state


def add_context(path, case):
    """Add the provenance and units blocks to a written result JSON."""
    p = Path(path)
    payload = json.loads(p.read_text())
    payload["provenance"] = provenance(case)
    payload["units"] = UNITS
    write_json(payload, p)


def _plot_sections(target, case, state, result, quiet=False):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    peak = max(float(np.abs(s.shear).max()) for s in state.sections)
    surfaces = sorted({s.surface for s in state.sections if np.abs(s.shear).max() > 1e-6 * peak},
                      key=state.lattice.surface_names.index)  # an unloaded fin (no sideslip) is left out
    fig, axes = plt.subplots(len(surfaces), 3, figsize=(13, 3.2 * len(surfaces)), squeeze=False)
    for row, surf in zip(axes, surfaces):
        plot_section_loads(row, {state.route: state}, surface=surf)
        row[0].set_title(f"{surf}: shear")
        row[1].set_title(f"{surf}: bending moment")
        row[2].set_title(f"{surf}: torsion about the load axis")
    fig.suptitle(f"{getattr(case, 'label', case.name)}: section loads ({state.load_content}), defined half ({state.route}, α = "
                 f"{math.degrees(result.inputs['alpha']):.3f}°, q̄ = {state.qbar:.0f} Pa)")
    fig.tight_layout()
    if quiet:
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(target, dpi=120)
    else:
        save_figure(fig, target)
    plt.close(fig)


__all__ = ["add_context", "write_trim_outputs"]
