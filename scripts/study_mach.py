"""Trim against Mach at 4, 8 and 11 km (cruise, linear demo aircraft).

Runs ``models/sweeps/mach_linear.toml`` through the public API (:func:`trimopt.study.run_sweep`) and draws
α, η, thrust and drag against Mach, one line per altitude, with :func:`trimopt.study.plot_results`.

Usage: ``python scripts/study_mach.py [--workers N] [--output-dir out] [--resume]``
"""

from pathlib import Path

from trimopt.study.script import sweep_and_plot

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    return sweep_and_plot(ROOT / "models" / "sweeps" / "mach_linear.toml", x="mach", y=['alpha_deg', 'eta_deg', 'thrust', 'D'], by='altitude',
                          title="Cruise trim against Mach (linear demo aircraft)", description=__doc__.splitlines()[0], argv=argv,
                          default_output=str(ROOT / "out"))


if __name__ == "__main__":
    raise SystemExit(main())
