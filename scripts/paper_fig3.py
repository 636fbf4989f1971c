"""Reproduce the paper's Figure 3: the FSI loop at the elastic trimmed state.

Top: the wing seen from behind (looking forward: starboard on the right), to true scale (equal axes), after
every coupling iteration: the undeformed lattice (the mesh of iteration 1, grey), the quarter-chord line of
every iteration coloured by its number, and the converged lattice. Bottom left: CL and Cm over the coupling
iterations. Bottom right: the displacement residual ``||u_structure − u_used||`` and the coefficient change
per iteration (log axis), with the loop's stopping tests: B the largest coefficient change, C the residual (or
10 times it once the largest displacement has settled to ``tol_displacement``). The title gives the tip deflection and both tip
twists: about the elastic axis (the beam's torsion) and streamwise (about y_g, which sets the local angle
of attack; bending of the swept wing washes it out).
As in the paper's figure, the loop of the last trim iteration is shown from the undeformed mesh (inside
the trim it is warm-started from the previous equilibrium and needs fewer iterations).

Usage: ``python scripts/paper_fig3.py [--summary out/rigid_vs_elastic.json] [--output out/paper_fig3.png]``
(without ``--summary`` the elastic trim is run first).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from trimopt.case import load_case  # noqa: E402
from trimopt.plots import save_figure  # noqa: E402
from trimopt.post.state import trimmed_state  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default=str(ROOT / "models/cases/transport_cruise_elastic.toml"))
    parser.add_argument("--summary", help="rigid_vs_elastic.json of paper_fig4.py (trimmed inputs)")
    parser.add_argument("--output", default=str(ROOT / "out/paper_fig3.png"))
    args = parser.parse_args(argv)

    t0 = time.perf_counter()
    case = load_case(args.case)
    if args.summary:
        inputs = json.loads(Path(args.summary).read_text())["elastic_inputs"]
    else:
        print("paper_fig3: trimming the elastic transport (partitioned FSI) …", flush=True)
        inputs = case.run("newton").inputs
    state = trimmed_state(case, inputs, replay_coupling=True)  # the loop once more from the undeformed mesh
    print(f"paper_fig3: FSI loop from the undeformed mesh: {len(state.coupling)} coupling iterations "
          f"({time.perf_counter() - t0:.1f} s)", flush=True)
    aero = case.model.aero
    coupling = aero.coupling
    lat = state.lattice
    wing = np.concatenate([coupling.panels[s] for s in coupling.sides])
    frames = state.coupling
    n = len(frames)
    cmap = plt.get_cmap("viridis")

    fig = plt.figure(figsize=(15, 9))
    gs = fig.add_gridspec(2, 2, height_ratios=[1, 1.15])
    ax_mesh = fig.add_subplot(gs[0, :])
    ax_c, ax_r = fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[1, 1])
    ax_mesh.add_collection(PolyCollection(lat.corners_g[wing][:, :, [1, 2]], facecolors="none", edgecolors="0.6",
                                          linewidths=0.3))
    i_wing = lat.surface_names.index(coupling.surface)
    strips = np.flatnonzero(lat.strip_surface == i_wing)
    strips = strips[np.argsort(lat.strip_center_g[strips, 1])]
    for f in frames:  # quarter-chord line (strip centres) of the mesh every iteration's aero solve used
        c = lat.deformed(f.corner_displacements_g).strip_center_g[strips]
        ax_mesh.plot(c[:, 1], c[:, 2], color=cmap(f.k / max(n - 1, 1)), linewidth=1.3)
    final = lat.corners_g + frames[-1].corner_displacements_g
    ax_mesh.add_collection(PolyCollection(final[wing][:, :, [1, 2]], facecolors="none",
                                          edgecolors=cmap(1.0), linewidths=0.3))
    ax_mesh.autoscale_view()
    ax_mesh.set_aspect("equal")
    ax_mesh.set_xlabel("y_g [m]")
    ax_mesh.set_ylabel("z_g [m]")
    ax_mesh.set_title("wing seen from behind, true scale: grey the undeformed lattice (iteration 1's mesh), "
                      "lines the quarter chord of every iteration's mesh,\nlast the converged lattice")
    ax_mesh.grid(True, alpha=0.3)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(1, n))
    fig.colorbar(sm, ax=ax_mesh, label="coupling iteration", fraction=0.03, pad=0.01)

    k = np.array([f.k for f in frames]) + 1  # 1-based as the loop counts them
    _, Cm0_body, Cma_body = aero.body_terms  # the trim's Cm includes the unmodelled-body moment
    alpha = inputs["alpha"]
    CL = np.array([f.coefficients[0] for f in frames])
    Cm = np.array([f.coefficients[4] + Cm0_body + Cma_body * alpha for f in frames])
    ax_c.plot(k, CL, "o-", label="CL")
    ax2 = ax_c.twinx()
    ax2.plot(k, Cm, "s--", color="C1", label="Cm")
    ax_c.set_ylabel("CL")
    ax2.set_ylabel("Cm", color="C1")
    ax_c.set_title("coefficients per coupling iteration")
    ax_c.legend(handles=ax_c.lines + ax2.lines, loc="upper right")
    res = np.array([f.residual for f in frames])
    dC = np.abs(np.diff(np.array([f.coefficients for f in frames]), axis=0)).max(axis=1)
    ax_r.semilogy(k, res, "o-", label="residual ||u_s − u|| [m]")
    ax_r.semilogy(k[1:], dC, "s-", label="max |ΔC| (CL … Cn) [-]")
    opts = aero.options
    ax_r.axhline(opts.tol_coefficients, color="C1", linestyle=":",
                 label=f"B: tol_coefficients {opts.tol_coefficients:g}")
    ax_r.axhline(opts.tol_displacement, color="C0", linestyle=":",
                 label=f"C: tol_displacement {opts.tol_displacement:g} m")  # (or 10x it with max |u| settled)
    ax_r.set_title(f"FSI convergence: {n} iterations (log axis)")
    ax_r.set_ylabel("residual [m], coefficient change [-]")
    ax_r.set_ylim(top=100 * max(res.max(), dC.max()))  # room for the legend above the curves
    ax_r.legend(fontsize=8, loc="upper right", ncol=2)  # the curves fall from the upper left
    for ax in (ax_c, ax_r):
        ax.set_xlabel("coupling iteration")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, which="both", alpha=0.3)
    beam = next(b for b in state.beam if b.side == 1)
    fig.suptitle(f"{case.name}: tip deflection {beam.displacements_g[-1, 2]:.3f} m, tip twist "
                 f"{np.degrees(beam.twist[-1]):.3f}° about the elastic axis, {np.degrees(beam.rotations_g[-1, 1]):.2f}° "
                 f"streamwise (α = {np.degrees(alpha):.3f}°)")
    fig.tight_layout()
    save_figure(fig, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
