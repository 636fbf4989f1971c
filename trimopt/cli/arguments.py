"""The arguments of every ``trimopt`` command: parsers, help texts and argument types, no implementation.

Each ``add_*_parser`` registers one subcommand (its help, description, epilog and arguments) and
returns its parser without a ``func``: :mod:`trimopt.cli.commands` sets the ``func`` that imports the
command's implementation when it runs, and the stand-alone entry points of the implementing modules
(``python -m trimopt.cli.study``, :func:`trimopt.avl.cli.main`) set their own functions. This module
imports only argparse and the condition presets (the ``trimopt trim --help`` epilog), so building
the parser loads none of the commands.
"""

from __future__ import annotations

import argparse

from trimopt.flight.conditions import PRESET_ARGUMENTS, PRESETS

#: File name suffixes of the formats with commands of their own (lower case).
FORMAT_SUFFIXES = {"avl": (".avl",), "nastran": (".bdf", ".dat", ".nas", ".blk")}
#: The warm-start predictors of :data:`trimopt.study.sweep.PREDICTORS` (named here so that building
#: the parser does not import the study package; a test checks that the two agree).
SWEEP_PREDICTORS = ("hermite", "tangent", "quadratic", "secant", "nearest")


def file_format(path) -> str | None:
    """The format of a CASE file by its suffix: ``"avl"``, ``"nastran"``, or None (a case file, TOML)."""
    name = str(path).lower()
    return next((fmt for fmt, suffixes in FORMAT_SUFFIXES.items() if name.endswith(suffixes)), None)


EPILOG = """examples:
  trimopt trim models/cases/linear_cruise.toml
  trimopt derivatives models/cases/transport_cruise_elastic_rom.toml
  trimopt divergence models/cases/transport_cruise_elastic_rom.toml
  trimopt sweep models/sweeps/mach_linear.toml -j 2 -o out/mach
  trimopt plot out/mach.jsonl --x mach --y alpha_deg,eta_deg --by altitude -o out/mach.png
  trimopt trim models/cases/linear_cruise.toml --solver ipopt --output out/cruise.json
  trimopt trim models/avl/uav.avl --run models/avl/uav.run --case 1
  trimopt convert models/avl/uav.avl --to toml --output out/uav.toml
  trimopt trim models/cases/linear_cruise_2x2.toml --jacobian ad --quiet

exit codes: 0 trimmed, 1 trim failed (result still written), 2 bad input
"""

#: What each condition preset trims, in the words of the case file (``[condition] type = …``).
PRESET_DESCRIPTIONS = {
    "cruise": "steady level or straight flight: z = alpha, pitch control, theta, thrust; y = udot, wdot, qdot, gamma",
    "climb": "as cruise with gamma > 0 (gamma_deg or rate_of_climb [m/s] required)",
    "descent": "as cruise with gamma < 0 (gamma_deg or rate_of_climb [m/s] required)",
    "acceleration": "acceleration [m/s^2] along the path: y = Vdot, alphadot, qdot, gamma",
    "simplified": "the paper's eqs. 3-4: z = alpha, pitch control; y = CL (default: weight), Cm = 0",
    "pullup": "symmetric pull-up at load_factor n: pitch rate q = g (n - cos gamma) / V fixed",
    "turn": "steady level turn at bank phi_deg (6-DoF): turn rate g tan(phi) / V, p, q, r trimmed",
    "sideslip": "steady sideslip at beta_deg (6-DoF): bank and lateral controls trimmed",
    "engine_out": "one engine out ([model] engines_out = [NAME], 6-DoF), optional bank phi_deg",
    "roll": "steady roll about the flight path, wings level (6-DoF): roll_rate_deg [deg/s] or pb_2V, load_factor",
    "abrupt_roll": "abrupt aileron_deg (default: its upper stop) at p = r = 0 (6-DoF), load_factor: pdot reported",
}
#: File keys of the preset arguments (angles in degrees in files).
_PRESET_KEYS = {"gamma": "gamma_deg", "phi": "phi_deg", "beta": "beta_deg", "rate_of_climb": "rate_of_climb",
                "acceleration": "acceleration", "CL": "CL", "load_factor": "load_factor",
                "roll_rate": "roll_rate_deg", "pb_2V": "pb_2V", "aileron": "aileron_deg"}


def presets_help() -> str:
    """The ``[condition] type`` presets with their parameters (the ``trimopt trim --help`` epilog)."""
    lines = ["condition presets ([condition] type = ..., with mach or V, altitude and these parameters):"]
    for name in PRESETS:
        keys = ", ".join(_PRESET_KEYS[k] for k in sorted(PRESET_ARGUMENTS[name]))
        lines.append(f"  {name:<13} {PRESET_DESCRIPTIONS.get(name, '')}")
        lines.append(f"  {'':<13} parameters: {keys}")
    lines.append("examples: models/cases/*.toml (transport_turn*, transport_pullup*, transport_sideslip*, "
                 "transport_engine_out*, transport_roll*)")
    return "\n".join(lines) + "\n"


SWEEP_EPILOG = """examples:
  trimopt sweep models/sweeps/mach_linear.toml
  trimopt sweep models/sweeps/mach_linear.toml --workers 2 --output out/mach_linear
  trimopt sweep models/sweeps/mach_linear.toml --output out/mach_linear --resume
  trimopt sweep models/sweeps/cg_linear.toml --compare-cold --verbose
  trimopt sweep models/sweeps/mach_linear.toml --set aircraft.mass.mass=50000 -o out/mach_light
  trimopt sweep models/sweeps/mach_linear.toml --executor dask --scheduler tcp://127.0.0.1:8786

results: STEM.csv (one row per point), STEM.jsonl (full results), STEM.sweep.json (the plan),
STEM.summary.json; a killed sweep continues with --resume and ends with every point exactly once.

exit codes: 0 all points trimmed, 1 some points failed (results still written), 2 bad input
(also when every failed point failed for bad input)
"""

PLOT_EPILOG = """examples:
  trimopt plot out/mach_linear --x mach --y alpha_deg,eta_deg,thrust,D --by altitude
  trimopt plot out/cg_linear.csv --x cg_x --y D,eta_deg --output out/cg_linear.png
  trimopt plot out/rigid out/elastic --x mach --y alpha_deg --by source
  trimopt plot out/pullup_loads --potato wing@0.5 --by mach

RESULTS are results stems or their .jsonl/.csv files; columns are the CSV columns plus every trim
input and output (SI) and NAME_deg for angles. Failed points are marked with red crosses.
--potato HALF@STATION (a sweep with loads): torsion and shear against bending at one monitor station of
one surface half (wing@0.35, wing_mirror@root, htail: its root), every point, their convex hull and its
corners labelled by their parameters; default output RESULTS_HALF_STATION.png.

exit codes: 0 plot written, 2 bad input
"""


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from err
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """argparse type: a number >= 0."""
    try:
        value = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from err
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative number, got {text!r}")
    return value


def add_no_external(parser) -> None:
    """The ``--no-external`` flag: refuse case files whose ``[coupling.external]`` runs programs."""
    parser.add_argument("--no-external", action="store_true",
                        help="refuse case files with [coupling.external] (they run the programs they name)")


def add_set_argument(parser) -> None:
    """``--set KEY=VALUE`` (repeatable)."""
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="set a value (repeatable): a dotted case-file key, or a state key (analyze)")


def add_trim_avl_arguments(parser) -> None:
    """Options of ``trimopt trim`` that only apply to ``.avl`` models (``--case`` is stored as ``run_case``)."""
    g = parser.add_argument_group("AVL models (CASE is an .avl file)")
    g.add_argument("--mass", help="AVL mass file (default: MODEL.mass beside the .avl file, if present)")
    g.add_argument("--run", help="AVL run-case file (default: MODEL.run beside the .avl file)")
    g.add_argument("--case", dest="run_case", type=int, help="AVL run-case number (default: the first)")
    g.add_argument("--setup", choices=["run", "C1", "C2"], default="run",
                   help="run: the run case's constraints as stored; C1: AVL's level/banked-flight set-up; "
                        "C2: AVL's looping set-up (default run)")


def add_nastran_arguments(parser, command: str = "trim") -> None:
    """Add ``--subcase``, ``--rigid``, ``--route``, ``--variant`` to a sub-parser (trim/derivatives/divergence)."""
    g = parser.add_argument_group("Nastran SOL 144 decks (.bdf)")
    g.add_argument("--subcase", type=int, help="case-control SUBCASE to run (default: the first)")
    if command == "trim":
        g.add_argument("--rigid", action="store_true",
                       help="trim the rigid aircraft (not with --variant or --route partitioned)")
        g.add_argument("--route", choices=["rom", "partitioned"], default=None,
                       help="elastic route: one CasADi graph (rom) or the FE/lattice coupling loop (partitioned); "
                            "default rom")
        g.add_argument("--variant", choices=["unrestrained", "restrained"], default=None,
                       help="elastic aircraft: free with inertia relief (SOL 144 with SUPORT) or held at SUPORT; "
                            "default unrestrained")


def add_trim_parsers(sub) -> dict[str, argparse.ArgumentParser]:
    """Register ``trim``, ``derivatives`` and ``divergence`` (case files, AVL models, Nastran decks);
    returns their parsers by name."""
    p = sub.add_parser("trim", help="trim one case file", epilog=presets_help(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("case", help="case file (TOML), AVL model (.avl) or Nastran SOL 144 deck (.bdf, .dat, .nas, .blk)")
    p.add_argument("--solver", choices=["newton", "ipopt"], help="override the case's solver")
    p.add_argument("--jacobian", choices=["fd", "ad"], help="Newton Jacobian: finite differences or exact AD")
    p.add_argument("--output", "-o", help="write the result to this file: .json (everything, with provenance, "
                   "units and section loads) or .csv (group, name, value, unit); Nastran decks: .json (with the "
                   "monitor loads) or .csv; AVL models: .json only")
    add_set_argument(p)
    p.add_argument("--derivatives", "-d", action="store_true",
                   help="also print (and write) stability and control derivatives at the trimmed state (Nastran "
                        "decks: the derivative tables of `trimopt derivatives`)")
    p.add_argument("--section-loads", action="append", metavar="FILE",
                   help="shear, bending moment and torsion along the span of every surface: .csv table or "
                        ".png/.pdf/.svg plot (repeatable; case files only: a deck's loads are in -o R.json)")
    p.add_argument("--vtk", metavar="DIR",
                   help="write ParaView files (lattice with ΔCp, deformed lattice, beam, section loads, FSI "
                        "iterations as a .pvd series) into DIR (needs meshio: pip install 'trimopt[vtk]'; case files "
                        "only)")
    verbosity = p.add_mutually_exclusive_group()
    verbosity.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    verbosity.add_argument("--verbose", "-v", action="store_true", help="print solver details")
    add_no_external(p)
    add_trim_avl_arguments(p)
    add_nastran_arguments(p, "trim")  # Nastran SOL 144 decks (issue 12)
    parsers = {"trim": p}
    for name, helptext in (("derivatives", "trim, then print rigid / restrained / unrestrained derivatives"),
                           ("divergence", "divergence dynamic pressure of the elastic aircraft")):
        d = sub.add_parser(name, help=helptext, description=helptext)
        d.add_argument("case", help="case file (TOML) or Nastran SOL 144 deck (.bdf, .dat, .nas, .blk)")
        d.add_argument("--solver", choices=["newton", "ipopt"],
                       help="override the case's solver" if name == "derivatives" else
                       "also trim the case with this solver and report its margin to divergence")
        if name == "derivatives":
            d.add_argument("--jacobian", choices=["fd", "ad"], help="Newton Jacobian: finite differences or exact AD")
            add_set_argument(d)
        d.add_argument("--output", "-o", help="write the result as JSON to this file (.json)")
        d.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
        add_no_external(d)
        add_nastran_arguments(d, name)
        parsers[name] = d
    return parsers


def add_convert_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``trimopt convert`` (AVL model → trimopt model file)."""
    p = subparsers.add_parser(
        "convert", help="convert an AVL model into a trimopt model file",
        description="Convert an AVL geometry (.avl, optionally with its .mass file) into a trimopt model file.")
    p.add_argument("model", help="AVL geometry file (.avl)")
    p.add_argument("--to", choices=["toml"], default="toml", help="output format (default toml)")
    p.add_argument("--mass", help="AVL mass file (default: MODEL.mass beside the .avl file, if present)")
    p.add_argument("--output", "-o", help="output file (default: MODEL.toml beside the .avl file)")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors and warnings")
    return p


def add_analyze_arguments(parser) -> None:
    """Arguments of ``trimopt analyze``."""
    parser.add_argument("case", help="case file (TOML) or AVL model (.avl)")
    add_set_argument(parser)
    parser.add_argument("--mass", help="AVL mass file (default: MODEL.mass beside the .avl file, if present)")
    parser.add_argument("--output", "-o", help="write totals, derivatives and strip loads as JSON")
    parser.add_argument("--csv", help="write the strip loads as CSV")
    parser.add_argument("--no-derivatives", action="store_true", help="totals and strips only")
    parser.add_argument("--strips", action="store_true", help="also print the strip loads (AVL's FS)")
    parser.add_argument("--vtk", metavar="DIR", help="write the lattice with ΔCp, circulation and normal force "
                        "per area as ParaView (VTK) files into DIR (needs meshio: the 'vtk' extra)")
    parser.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")


def add_analyze_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``trimopt analyze`` (fixed-state analysis, AVL's OPER x)."""
    p = subparsers.add_parser("analyze",
                              help="aerodynamics at a fixed state (AVL's OPER x): totals, derivatives, strips",
                              description="Vortex-lattice analysis of a case or AVL model at a fixed flight state.")
    add_analyze_arguments(p)
    return p


def _verbosity(p):
    group = p.add_mutually_exclusive_group()
    group.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    group.add_argument("--verbose", "-v", action="store_true", help="print one line per point")


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``trimopt sweep`` on an ``add_subparsers()`` object."""
    p = subparsers.add_parser("sweep", help="trim every point of a sweep file", epilog=SWEEP_EPILOG,
                              description="Trim a case over a grid or list of parameter values, with "
                                          "continuation (warm starts) and resumable results.",
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", help="sweep file (TOML)")
    p.add_argument("--output", "-o", help="results stem (out/mach -> out/mach.csv, .jsonl) or directory "
                                          "(default: out/<sweep name>)")
    p.add_argument("--workers", "-j", type=positive_int, default=1, help="local worker processes (default 1)")
    p.add_argument("--executor", choices=["local", "dask"], default="local",
                   help="local processes (default) or a Dask distributed cluster")
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--chunks", type=positive_int,
                   help="contiguous pieces of the walk solved in parallel (default: the number of workers)")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue existing results, skip points done")
    again.add_argument("--overwrite", action="store_true", help="replace existing results")
    p.add_argument("--no-warm-start", dest="warm_start", action="store_false", default=None,
                   help="start every point from the case's initial guess")
    p.add_argument("--predictor", choices=list(SWEEP_PREDICTORS), help="warm-start predictor (default hermite)")
    p.add_argument("--compare-cold", action="store_true", default=None,
                   help="also solve warm-started points cold and report the iterations saved")
    p.add_argument("--point-delay", type=nonnegative_float, default=0.0, help=argparse.SUPPRESS)
    p.add_argument("--vtk", metavar="DIR", help="after the sweep: ParaView files of every trimmed point and a "
                                               ".pvd series over the points (needs meshio)")
    add_set_argument(p)
    _verbosity(p)
    add_no_external(p)
    return p


def add_plot_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``trimopt plot`` on an ``add_subparsers()`` object."""
    p = subparsers.add_parser("plot", help="comparison plots of sweep results", epilog=PLOT_EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("results", nargs="+", help="results stem(s) or .jsonl/.csv file(s)")
    p.add_argument("--x", help="abscissa column (default: the first parameter)")
    p.add_argument("--y", help="comma-separated columns, one subplot each (default alpha_deg,eta_deg,thrust,D)")
    p.add_argument("--by", help="one line per value of this column (default: the second parameter); with "
                   "--potato the points' colour")
    p.add_argument("--potato", metavar="HALF@STATION",
                   help="potato plots of a loads sweep at this monitor station (wing@0.35, htail_mirror@root)")
    p.add_argument("--title", help="figure title")
    p.add_argument("--output", "-o", help="image file (default: RESULTS.png; with --potato RESULTS_HALF_STATION.png)")
    _verbosity(p)
    return p


__all__ = ["EPILOG", "FORMAT_SUFFIXES", "PLOT_EPILOG", "SWEEP_EPILOG", "SWEEP_PREDICTORS", "add_analyze_arguments",
           "add_analyze_parser", "add_convert_parser", "add_nastran_arguments", "add_no_external", "add_plot_parser",
           "add_set_argument", "add_sweep_parser", "add_trim_avl_arguments", "add_trim_parsers", "file_format",
           "nonnegative_float", "positive_int", "presets_help"]
