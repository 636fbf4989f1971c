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

from goals import record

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


def iteration_cost(repeat: int = 7):
    """Issue 15 goals, measured side by side: one coupling iteration against one influence build + LU of
    the same lattice (a fresh, deformed copy each time, as in the loop), and the partitioned elastic
    trim (load + run, in process) against the rigid trim of the same aircraft.

    The runs are interleaved in ``repeat`` rounds (anchor, rigid, nested, simultaneous in each), and every
    ratio is the median of its per-round ratios: a slower or faster phase of this shared machine then
    moves both sides of a ratio together.
    """
    import numpy as np

    from trimopt.aero.vlm import build_system

    rigid_path = ROOT / "models/cases/transport_cruise.toml"
    elastic_path = CASES["2x2"]
    lat = load_case(rigid_path).model.aircraft.aero.lattice

    def load_and_run(path, overrides=None):
        t0 = time.perf_counter()
        case = load_case(path, overrides=overrides)
        r = case.run("newton")
        aero = case.model.aero
        return time.perf_counter() - t0, r, aero.results if aero.coupled else []

    rounds = []
    for k in range(repeat):
        # a fresh lattice as the loop's: a new (mirror-symmetric) deformation, so nothing is kept or cached
        dz = np.zeros_like(lat.corners_g)
        dz[..., 2] = 1e-9 * (k + 1)
        fresh = lat.deformed(dz)
        t0 = time.perf_counter()
        system = build_system(fresh, 0.85)
        # what symmetric flight evaluates: the defined halves' rows against the mirrored surfaces (the fin's
        # rows and columns wait for the antisymmetric system)
        symmetric_rows = system.timings["influence"]
        for half in system.lu:  # both half systems built and factored (the antisymmetric one is on demand)
            half.factor()
        anchor = time.perf_counter() - t0
        if system.mirror is None:
            raise RuntimeError("the anchor lattice lost its mirror symmetry")
        influence = system.timings["influence"]  # all rows
        # what every coupling iteration adds to its rows: the Kutta-Joukowski forces need the induced velocity
        # at the bound midpoints of the solved circulation (the direct weighted pass at the loaded midpoints,
        # as in the loop)
        gamma = system.solve(-fresh.normal_g @ np.array([np.cos(0.03), 0.0, np.sin(0.03)]))
        t0 = time.perf_counter()
        system.mid_velocity_perp(gamma, direct=True, loaded_only=True)
        midpoint = time.perf_counter() - t0
        rigid = load_and_run(rigid_path)[0]
        t_nested, r_nested, solves = load_and_run(elastic_path)
        t_sim, r_sim, _ = load_and_run(elastic_path, {"newton.fsi": "simultaneous"})
        # inside the loops only (their own clocks): aero solve, transfer, structure, update
        per_iteration = sum(s.history[-1].time for s in solves) / sum(s.iterations for s in solves)
        rounds.append((anchor, rigid, t_nested, t_sim, per_iteration, r_nested, r_sim, midpoint, influence,
                       symmetric_rows))
    med = lambda col: float(np.median([r[col] for r in rounds]))  # noqa: E731
    ratio = lambda a, b: float(np.median([r[a] / r[b] for r in rounds]))  # noqa: E731
    c, cs = rounds[-1][5].extra["coupling"], rounds[-1][6].extra["coupling"]
    da = abs(rounds[-1][6].inputs["alpha"] - rounds[-1][5].inputs["alpha"])
    print(f"\ncoupling iteration (inside the loop) vs one influence build + LU of both half systems ({lat.n_panels} "
          f"panels, fresh lattice); medians of {repeat} interleaved rounds:")
    print(f"  influence build + LU {1e3 * med(0):7.1f} ms   coupling iteration {1e3 * med(4):7.1f} ms"
          f"   ratio {ratio(4, 0):5.2f} (goal <= 1.3)")
    floor = float(np.median([(r[9] + r[7]) / r[0] for r in rounds]))
    print(f"  floor of an iteration with exact forces in symmetric flight: its rows {1e3 * med(9):.1f} ms (all rows "
          f"{1e3 * med(8):.1f} ms) plus the midpoint pass {1e3 * med(7):.1f} ms on the fresh lattice (no kept part, "
          f"no LU: the loop refines with the last one), ratio {floor:.2f} before any lattice, force, structure or "
          "transfer work")
    print(f"partitioned elastic trim vs rigid trim (load + run, in process), rigid {med(1):.3f} s:")
    print(f"  nested (the paper's)   {med(2):.3f} s ({c['fsi_solves']} FSI solves, {c['coupling_iterations']} "
          f"coupling iterations)   ratio {ratio(2, 1):5.1f} (goal <= 5)")
    print(f"  simultaneous           {med(3):.3f} s ({cs['fsi_solves']} FSI solve, {cs['coupling_iterations']} "
          f"coupling iterations after {cs.get('predictor_solves', 0)} linear-predictor solves; alpha to {da:.1e} "
          f"rad)   ratio {ratio(3, 1):5.2f} (goal <= 5)")
    ok = all(r[5].success and r[6].success for r in rounds)
    if not ok:  # a failed trim's time is no figure of the goal
        print("  (a nested or simultaneous trim failed in some round: the goals are not recorded)")
        return
    record("coupling iteration / (influence build + LU)", ratio(4, 0), 1.3, bound=floor,
           bound_kind="its Biot-Savart work, symmetric flight")
    record("partitioned elastic trim / rigid trim, nested", ratio(2, 1), 5.0)
    record("partitioned elastic trim / rigid trim, simultaneous", ratio(3, 1), 5.0)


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
