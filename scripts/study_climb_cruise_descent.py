"""Climb, cruise and descent side by side (gamma = +3, 0, -3 deg; Mach 0.6, 8 km).

Runs ``models/sweeps/climb_cruise_descent.toml`` through the public API (:func:`trimopt.study.run_sweep`) and draws
α, η, Θ and thrust against the flight-path angle with :func:`trimopt.study.plot_results`.

Usage: ``python scripts/study_climb_cruise_descent.py [--workers N] [--output-dir out] [--resume]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from trimopt.study import format_summary, load_records, plot_results, run_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SWEEP = ROOT / "models" / "sweeps" / "climb_cruise_descent.toml"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--output-dir", default=str(ROOT / "out"))
    parser.add_argument("--resume", action="store_true", help="continue earlier results instead of replacing them")
    args = parser.parse_args(argv)
    stem = Path(args.output_dir) / "climb_cruise_descent"
    summary = run_sweep(SWEEP, stem, workers=args.workers, resume=args.resume, overwrite=not args.resume)
    print(format_summary(summary))
    figure = stem.with_suffix(".png")
    plot_results(load_records(stem), x="gamma_deg", y=['alpha_deg', 'eta_deg', 'theta_deg', 'thrust'], by=None, output=figure,
                 title="Descent, cruise and climb")
    print(f"figure: {figure}")
    return 0 if summary.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
