"""ParaView files of every trimmed point of a sweep, and a ``.pvd`` series over the points.

After ``trimopt sweep FILE --vtk DIR`` each successful point's case is loaded again with its overrides
and its trimmed inputs (from the results file), :func:`~trimopt.post.state.trimmed_state` evaluates the
loads and the deformation there (one loads solve per point), and :func:`~trimopt.post.vtk.write_vtk`
writes ``NAME_KKK_*.vtu``; ``NAME_points.pvd`` plays the deformed lattices over the sweep in ParaView.
"""

from __future__ import annotations

from pathlib import Path

from trimopt.case import load_case
from trimopt.post.state import trimmed_state
from trimopt.post.vtk import write_pvd, write_vtk
from trimopt.study.store import load_records
from trimopt.study.sweep import SweepSpec, load_sweep, resolve_overrides


def write_sweep_vtk(sweep, results, directory) -> list[Path]:
    """Write the ParaView files of every successful point of ``results`` of the sweep file ``sweep``.

    Parameters
    ----------
    sweep : path-like
        The sweep file, or a parsed one (for the base case and each point's overrides).
    results : path-like
        Results stem or ``.jsonl`` of that sweep.
    directory : path-like

    Returns
    -------
    list of Path
        Every file written, the ``.pvd`` series last.
    """
    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    points = {p.index: p for p in spec.points()}
    written, series, steps = [], [], []
    for rec in load_records(results):
        if not rec.get("success") or rec.get("point") not in points:
            continue
        k = int(rec["point"])
        case = load_case(spec.case, solver=spec.solver, jacobian=spec.jacobian,
                         overrides=resolve_overrides(spec, points[k].overrides))
        state = trimmed_state(case, rec["result"]["inputs"])
        files = write_vtk(directory, state, name=f"{spec.name}_{k:03d}")
        written.extend(files)
        series.append(next((f for f in files if f.name.endswith("_lattice_deformed.vtu")), files[0]))
        steps.append(k)
    if series:
        written.append(write_pvd(Path(directory) / f"{spec.name}_points.pvd", series, steps))
    return written


__all__ = ["write_sweep_vtk"]
