"""Trim drag against the CG position (cruise Mach 0.6, 8 km).

Runs ``models/sweeps/cg_linear.toml`` through the public API (:func:`trimopt.study.run_sweep`) and draws
drag, tail incidence, α and CL against the CG position with :func:`trimopt.study.plot_results`.

Usage: ``python scripts/study_cg.py [--workers N] [--output-dir out] [--resume]``
"""

from pathlib import Path

from trimopt.study.script import sweep_and_plot

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    return sweep_and_plot(ROOT / "models" / "sweeps" / "cg_linear.toml", x="cg_x", y=['D', 'eta_deg', 'alpha_deg', 'CL'], by=None,
                          title="Trim drag against CG position x (aft positive)", description=__doc__.splitlines()[0], argv=argv,
                          default_output=str(ROOT / "out"))


if __name__ == "__main__":
    raise SystemExit(main())
