"""What every command-line entry point shares: exit codes and error handling (no other imports,
so ``cli``, ``cli_study`` and ``cli_avl`` can all use it without import cycles)."""

from __future__ import annotations

import sys

from trimopt.errors import ModelError, TrimoptError

#: 0 success (trimmed / every point trimmed), 1 a trim failed (results still written), 2 bad input.
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def dispatch(args) -> int:
    """Run ``args.func(args)``; bad input → exit 2 with the file and key, other trimopt errors → 1."""
    try:
        return args.func(args)
    except ModelError as err:
        print(f"trimopt: bad input: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except TrimoptError as err:
        print(f"trimopt: {type(err).__name__}: {err}", file=sys.stderr)
        return EXIT_FAILED
    except OSError as err:  # an output path that cannot be written
        print(f"trimopt: bad input: cannot write {err.filename or ''}: {err.strerror or err}", file=sys.stderr)
        return EXIT_BAD_INPUT
