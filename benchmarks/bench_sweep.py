"""Sweep benchmark: 100 points (10 Mach × 10 altitude), 1 vs 2 workers, warm vs cold starts.

Three cases: the paper's 3-DoF 4×4 cruise with the Newton solver (``linear_cruise.toml``, ~15 ms a point,
mostly building the CasADi functions), the 6-DoF climb with Ipopt (``linear_climb.toml``, ~25 ms), and
the VLM transport (``transport_cruise.toml``, ~0.7 s a point, almost all of it building the lattice;
1 and 2 workers with warm starts only; skip it with ``--quick``).
Wall time includes the start of the worker processes; the steady rate is measured between the first
and the last finished point. Iterations are totals over the 100 points (warm: every attempt counted).

    python benchmarks/bench_sweep.py [--points-per-axis 10] [--repeat 1] [--quick]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "models" / "cases"

SWEEP = """name = "bench_{tag}"
case = "{case}"
solver = "{solver}"

[[parameters]]
key = "condition.altitude"
range = [{h0}, {h1}, {n}]

[[parameters]]
key = "condition.mach"
range = [{m0}, {m1}, {n}]
"""

#: tag, case file, solver, (altitude range [m]), (Mach range), full set of configurations
CASES_RUN = (("cruise_newton", "linear_cruise.toml", "newton", (4000.0, 11000.0), (0.4, 0.8), True),
             ("climb6_ipopt", "linear_climb.toml", "ipopt", (4000.0, 11000.0), (0.4, 0.8), True),
             ("transport_vlm", "transport_cruise.toml", "newton", (8000.0, 12000.0), (0.6, 0.85), False))


def run(path: Path, out: Path, workers: int, warm: bool, predictor: str = "secant", repeat: int = 1):
    """Best-of-``repeat`` summary of one configuration."""
    from trimopt.study import run_sweep

    best = None
    for _ in range(repeat):
        s = run_sweep(path, out / f"w{workers}_{warm}_{predictor}", workers=workers, warm_start=warm,
                      predictor=predictor, overwrite=True, chunks=2)
        if best is None or s.wall_time < best.wall_time:
            best = s
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points-per-axis", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=1, help="best of N runs per configuration")
    parser.add_argument("--quick", action="store_true", help="skip the VLM transport case (~2 min)")
    args = parser.parse_args(argv)
    n = args.points_per_axis
    print(f"sweep benchmark: {n}×{n} points, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} "
          "(other work on the machine skews the parallel ratios); every configuration uses 2 chunks, so "
          "1 and 2 workers solve the same plan")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for tag, case, solver, (h0, h1), (m0, m1), full in CASES_RUN:
            if args.quick and not full:
                continue
            path = tmp / f"{tag}.toml"
            path.write_text(SWEEP.format(tag=tag, case=(CASES / case).as_posix(), solver=solver, n=n, h0=h0, h1=h1,
                                         m0=m0, m1=m1))
            rows = {}
            configs = ([(1, False, "secant"), (1, True, "nearest"), (1, True, "secant"), (2, False, "secant"),
                        (2, True, "secant")] if full else [(1, True, "secant"), (2, True, "secant")])
            for workers, warm, pred in configs:
                rows[(workers, warm, pred)] = run(path, tmp / tag, workers, warm, pred, args.repeat if full else 1)
            print(f"\n{tag} ({case}, {solver}), {n * n} points")
            print(f"{'workers':>7} {'start':>8} {'wall [s]':>9} {'first [s]':>9} {'steady [pt/s]':>13} "
                  f"{'ms/point':>9} {'iterations':>10} {'ok':>4}")
            for (workers, warm, pred), s in rows.items():
                label = pred if warm else "cold"
                steady = s.steady_rate or float("nan")
                print(f"{workers:>7} {label:>8} {s.wall_time:9.3f} {s.time_to_first or 0:9.3f} {steady:13.1f} "
                      f"{1e3 * s.wall_time / s.n_points:9.2f} {s.iterations:>10} {s.n_ok:>4}")
            one, two = rows[(1, True, "secant")], rows[(2, True, "secant")]
            print(f"speed-up 2 vs 1 workers (warm): wall {one.wall_time / two.wall_time:.2f}x, "
                  f"steady {(two.steady_rate or 0) / (one.steady_rate or 1):.2f}x"
                  + (f"; cold: wall {rows[(1, False, 'secant')].wall_time / rows[(2, False, 'secant')].wall_time:.2f}x"
                     if full else ""))
            if not full:
                continue
            cold1 = rows[(1, False, "secant")]
            for pred in ("nearest", "secant"):
                warm = rows[(1, True, pred)]
                cut = 1.0 - warm.iterations / cold1.iterations
                print(f"warm start ({pred}) vs cold: iterations {warm.iterations} vs {cold1.iterations} "
                      f"({100 * cut:.0f}% fewer), wall {cold1.wall_time / warm.wall_time:.2f}x")
    print(f"\nload average at the end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
