"""Climb, cruise and descent side by side (gamma = +3, 0, -3 deg; Mach 0.6, 8 km).

Runs ``models/sweeps/climb_cruise_descent.toml`` through the public API (:func:`trimopt.study.run_sweep`) and draws
α, η, Θ and thrust against the flight-path angle with :func:`trimopt.study.plot_results`.

Usage: ``python scripts/study_climb_cruise_descent.py [--workers N] [--output-dir out] [--resume]``
"""

from pathlib import Path

from trimopt.study.script import sweep_and_plot

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    return sweep_and_plot(ROOT / "models" / "sweeps" / "climb_cruise_descent.toml", x="gamma_deg", y=['alpha_deg', 'eta_deg', 'theta_deg', 'thrust'], by=None,
                          title="Descent, cruise and climb", description=__doc__.splitlines()[0], argv=argv,
                          default_output=str(ROOT / "out"))


if __name__ == "__main__":
    raise SystemExit(main())
