"""Rigid against elastic (partitioned FSI) trim of the transport over Mach at 10 km.

Runs ``models/sweeps/mach_rigid_elastic.toml`` through the public API (:func:`trimopt.study.run_sweep`) and draws
α, η and CD against Mach, one line per route, with :func:`trimopt.study.plot_results`.

Usage: ``python scripts/study_rigid_elastic.py [--workers N] [--output-dir out] [--resume]``
"""

from pathlib import Path

from trimopt.study.script import sweep_and_plot

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    return sweep_and_plot(ROOT / "models" / "sweeps" / "mach_rigid_elastic.toml", x="mach", y=['alpha_deg', 'eta_deg', 'CD'], by='route',
                          title="Rigid vs elastic trim against Mach", description=__doc__.splitlines()[0], argv=argv,
                          default_output=str(ROOT / "out"))


if __name__ == "__main__":
    raise SystemExit(main())
