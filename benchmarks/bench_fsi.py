"""FSI solves and wall time per elastic trim, next to the naive count (issue 4 benchmark).

Strategies, each on the 2x2 (CL, Cm) and the 6-DoF 4x4 elastic transport trims, measured in one run:

* ``naive``      finite-difference Newton, every column an FSI solve from the undeformed mesh
                 (no cache, no warm start): the reference cost, (n + 1) FSI solves per iteration;
* ``fd+cache``   the paper's FD Newton with the provider's cache (Θ/T columns free) and warm starts
                 (the nearest solved deformation moved along the slopes of the other solved states);
* ``fd+iqn``     the same with the IQN-ILS coupling update (the shipped cases' setting);
* ``rom+broyden`` Jacobian of the reduced-order model (exact AD, no FSI) corrected by Broyden updates;
* ``simultaneous`` trim inputs and deformation iterated together (``newton.fsi = "simultaneous"``: one
                 coupling iteration per step, IQN-ILS on the stacked vector), confirmed by one FSI solve.

Printed: Newton iterations, FSI solves, coupling iterations (aerodynamic solves), wall time, and the
FSI-solve and coupling-iteration ratios against the measured naive run.
"""

from __future__ import annotations

import time
from pathlib import Path

from trimopt.case import load_case

ROOT = Path(__file__).resolve().parent.parent
CASES = {"2x2": ROOT / "models/cases/transport_cruise_elastic.toml",
         "4x4 6-DoF": ROOT / "models/cases/transport_cruise_elastic_6dof.toml"}
AITKEN, IQN = {"coupling.acceleration": "aitken"}, {"coupling.acceleration": "iqn-ils"}
STRATEGIES = {
    "naive": ({"newton.jacobian": "fd", "newton.jacobian_update": "none", **AITKEN}, 0),
    "fd+cache": ({"newton.jacobian": "fd", "newton.jacobian_update": "none", **AITKEN}, 64),
    "fd+iqn": ({"newton.jacobian": "fd", "newton.jacobian_update": "none", **IQN}, 64),
    "rom+broyden": ({"newton.jacobian": "surrogate", "newton.jacobian_update": "broyden", **IQN}, 64),
    "simultaneous": ({"newton.fsi": "simultaneous", **IQN}, 64),
}


def run(case_path, overrides, cache_size):
    case = load_case(case_path, overrides=overrides)
    case.model.aero.cache_size = cache_size
    t0 = time.perf_counter()
    r = case.run("newton")
    wall = time.perf_counter() - t0
    c = r.extra["coupling"]
    return {"success": r.success, "iterations": r.iterations, "fsi": c["fsi_solves"],
            "coupling": c["coupling_iterations"], "wall": wall, "n": case.problem.n,
            "alpha": r.inputs["alpha"]}


def iteration_cost(repeat: int = 5):
    """Issue 15 goals, measured side by side: one coupling iteration against one influence build + LU of
    the same lattice (a fresh, deformed copy each time, as in the loop), and the partitioned elastic
    trim (load + run, in process) against the rigid trim of the same aircraft."""
    import numpy as np

    from trimopt.aero.vlm import build_system

    rigid_path = ROOT / "models/cases/transport_cruise.toml"
    elastic_path = CASES["2x2"]
    lat = load_case(rigid_path).model.aircraft.aero.lattice
    anchor = []
    for k in range(repeat):
        fresh = lat.deformed(np.full_like(lat.corners_g, 1e-9 * (k + 1)))
        t0 = time.perf_counter()
        build_system(fresh, 0.85)
        anchor.append(time.perf_counter() - t0)
    anchor = float(np.median(anchor))

    def load_and_run(path, overrides=None):
        t0 = time.perf_counter()
        case = load_case(path, overrides=overrides)
        r = case.run("newton")
        aero = case.model.aero
        return time.perf_counter() - t0, r, aero.results if aero.coupled else []

    rigid = float(np.median([load_and_run(rigid_path)[0] for _ in range(repeat)]))
    runs = [load_and_run(elastic_path) for _ in range(max(1, repeat // 2))]
    elastic = float(np.median([t for t, _, _ in runs]))
    c = runs[-1][1].extra["coupling"]
    # inside the loops only (their own clocks): aero solve, transfer, structure, update
    per_iteration = float(np.median([sum(s.history[-1].time for s in solves) / sum(s.iterations for s in solves)
                                     for _, _, solves in runs]))
    print(f"\ncoupling iteration (inside the loop) vs one influence build + LU ({lat.n_panels} panels, fresh "
          "lattice):")
    print(f"  influence build + LU {1e3 * anchor:7.1f} ms   coupling iteration {1e3 * per_iteration:7.1f} ms"
          f"   ratio {per_iteration / anchor:5.2f} (goal <= 1.3)")
    print(f"partitioned elastic trim vs rigid trim (load + run, in process), rigid {rigid:.3f} s:")
    print(f"  nested (the paper's)   {elastic:.3f} s ({c['fsi_solves']} FSI solves, {c['coupling_iterations']} "
          f"coupling iterations)   ratio {elastic / rigid:5.1f} (goal <= 5)")
    sim_runs = [load_and_run(elastic_path, {"newton.fsi": "simultaneous"}) for _ in range(max(1, repeat // 2))]
    simultaneous = float(np.median([t for t, _, _ in sim_runs]))
    cs = sim_runs[-1][1].extra["coupling"]
    da = abs(sim_runs[-1][1].inputs["alpha"] - runs[-1][1].inputs["alpha"])
    print(f"  simultaneous           {simultaneous:.3f} s ({cs['fsi_solves']} FSI solve, {cs['coupling_iterations']} "
          f"coupling iterations; alpha to {da:.1e} rad)   ratio {simultaneous / rigid:5.1f} (goal <= 5)")


def main():
    print(f"{'case':>10} {'strategy':>12} {'iter':>5} {'FSI':>5} {'(n+1)k':>7} {'coupl.':>7} {'wall s':>7} "
          f"{'FSI/naive':>10} {'coupl./naive':>12} {'FSI/(n+1)k':>11}")
    for label, path in CASES.items():
        rows = {name: run(path, ov, cache) for name, (ov, cache) in STRATEGIES.items()}
        base = rows["naive"]
        naive_formula = (base["n"] + 1) * base["iterations"]
        for name, row in rows.items():
            print(f"{label:>10} {name:>12} {row['iterations']:5d} {row['fsi']:5d} {naive_formula:7d} "
                  f"{row['coupling']:7d} {row['wall']:7.2f} {row['fsi'] / base['fsi']:10.2f} "
                  f"{row['coupling'] / base['coupling']:12.2f} {row['fsi'] / naive_formula:11.2f}")
        spread = max(abs(r["alpha"] - base["alpha"]) for r in rows.values())
        print(f"{'':>10} all strategies reach the same alpha to {spread:.1e} rad")
    iteration_cost()


if __name__ == "__main__":
    main()
