"""Command-line interface ``trimopt``: one parser, one dispatch, a module per group of commands.

``trimopt trim|derivatives|divergence`` (:mod:`trimopt.cli.trim`, :mod:`trimopt.cli.derivatives`),
``trimopt analyze`` (:mod:`trimopt.cli.analyze`), ``trimopt sweep|plot`` (:mod:`trimopt.cli.study`),
``trimopt convert`` and ``trimopt trim MODEL.avl`` (:mod:`trimopt.avl.cli`), Nastran decks
(:mod:`trimopt.nastran.cli`). The arguments of every command are in :mod:`trimopt.cli.arguments`,
the table of where each is implemented in :mod:`trimopt.cli.commands`; an implementation is imported only when its command
runs, so ``trimopt trim CASE.toml`` starts without the modules of the other commands. Shared console
and JSON helpers and the exit codes live in :mod:`trimopt.cli.common`.
"""

from __future__ import annotations

import argparse

import trimopt
from trimopt.threads import idle_cpus, limit_threads, pools_sized, requested_threads

# NumPy and SciPy load their BLAS here (through the arguments' flight conditions): its thread pools start at the
# threads this command will use (--threads, parsed later, can still raise them), not at one per CPU
with pools_sized(requested_threads() or idle_cpus()):
    from trimopt.cli.arguments import EPILOG, positive_int
    from trimopt.cli.commands import add_commands
    from trimopt.cli.common import dispatch


def build_parser() -> argparse.ArgumentParser:
    """The ``trimopt`` parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="trimopt", description="Trimmed flight states of rigid and elastic aircraft.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"trimopt {trimopt.__version__}")
    parser.add_argument("--threads", type=positive_int, metavar="N",
                        help="threads of this command: VLM kernel pool and BLAS (default: TRIMOPT_NUM_THREADS "
                             "if set, else the CPUs other work leaves idle)")
    sub = parser.add_subparsers(dest="command", required=True)
    add_commands(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``trimopt`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # the VLM pool and BLAS: --threads N, else TRIMOPT_NUM_THREADS when set, else the CPUs that other work
    # leaves idle (on a busy core a second BLAS or pool thread only slows both: 1.24x the single-threaded
    # time with one core busy)
    limit_threads(args.threads or requested_threads() or idle_cpus())
    return dispatch(args)


__all__ = ["build_parser", "main"]
