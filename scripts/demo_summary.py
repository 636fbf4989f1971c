"""Print where each file of ``make demo`` is and what it shows (the last step of the demo).

Usage: ``python scripts/demo_summary.py [--out out]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

#: (file relative to the output folder, what it shows)
FILES = (
    ("linear_cruise.json", "paper case 1: the linear demo aircraft trimmed by the bounded SVD Newton (JSON result)"),
    ("paper_fig1.png", "Fig. 1: trim inputs (angles, T/T_trim) and outputs (log) over the Newton iterations"),
    ("transport_cruise_6dof.json", "rigid transport, 6-DoF cruise trim with stability and control derivatives"),
    ("paper_fig2.png", "Fig. 2: rigid transport, CL/Cm over the iterations and the ΔCp-coloured trimmed lattice"),
    ("paper_fig4.png", "Fig. 4: rigid vs elastic trim (α, η, CL, Cm), spanwise lift, bending moment, "
                       "deflection and twist"),
    ("rigid_vs_elastic.md", "the rigid-vs-elastic summary table (α, η, CD counts, tip deflection, FSI solves)"),
    ("paper_fig3.png", "Fig. 3: the FSI loop at the elastic trimmed state, every coupling iteration, residuals"),
    ("transport_elastic.json", "elastic transport (partitioned FSI): result with section loads, provenance, units"),
    ("transport_elastic_loads.png", "shear, bending moment and torsion along the span of every surface"),
    ("transport_elastic_loads.csv", "the same section loads as a table (one row per cut)"),
    ("transport_elastic_simultaneous.json", "the same elastic trim with trim inputs and deformation iterated together "
                                            "(newton.fsi = simultaneous): the same state, about a quarter of the "
                                            "aerodynamic solves after a linear predictor (extra.coupling)"),
    ("paraview/transport_cruise_elastic_fsi.pvd", "ParaView: the FSI iterations as a series (press play); "
                                                  "*_lattice_deformed.vtu coloured by delta_cp"),
    ("derivatives_rom.json", "rigid / restrained / unrestrained derivatives of the elastic ROM"),
    ("elastic_routes.md", "the elastic routes (partitioned, partitioned_linear, rom) compared"),
    ("rom_divergence.png", "elastic/rigid lift and tip twist over q̄: the straight wing up to divergence, the transport up to Mach 1"),
    ("ha144a_subcase1.json", "the Nastran HA144A SOL 144 deck trimmed (subcase 1)"),
    ("ha144a_derivatives.json", "HA144A rigid / restrained / unrestrained derivatives"),
    ("paraview/transport_cruise_elastic_lattice_deformed.vtu", "ParaView: the deformed transport, colour by delta_cp (docs/outputs.md)"),
    ("turn_bank.csv", "level turns over the bank angle, rigid and ROM (pd.read_csv)"),
)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out")
    args = parser.parse_args(argv)
    out = Path(args.out)
    print(f"\nmake demo wrote into {out}/:")
    for name, what in FILES:
        path = out / name
        if path.exists():
            print(f"  {str(path):<46} {what}")
    print("next: docs/examples/getting_started.ipynb (trim, result tables, a turn sweep in pandas, rigid vs elastic)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
