"""Code named by a ``"package.module:attribute"`` string and imported when it is first used.

A registry that chooses between implementations — the command table of the CLI
(:mod:`trimopt.cli.commands`), the routes of :mod:`trimopt.case.providers` — names each one as such a
string and calls :func:`resolve` when it is needed, so that a rigid trim does not load the FSI loop,
the Nastran reader, the AVL converter or the study machinery (``trimopt trim`` starts in about the
time of importing NumPy, SciPy's ``linalg`` and CasADi).

``tests/test_architecture.py`` checks every such string in ``trimopt/`` exactly like an import: the
module must exist and define the attribute at module level, its layer must be the naming module's own
or a lower one, and the strings count as edges of the import graph, which has no cycles.
"""

from __future__ import annotations

import importlib
import re
from typing import Any

#: The form of a target: a dotted module of trimopt, a colon, an attribute of that module.
TARGET = re.compile(r"trimopt(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*")


def resolve(target: str) -> Any:
    """The attribute named by ``target`` (``"trimopt.avl.cli:trim_avl"``), its module imported now.

    Raises
    ------
    ValueError
        ``target`` is not of the form ``"trimopt.module:attribute"`` (a programming error: the
        architecture test checks every registry string).
    """
    if not TARGET.fullmatch(target):
        raise ValueError(f"not a deferred target 'trimopt.module:attribute': {target!r}")
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


__all__ = ["TARGET", "resolve"]
