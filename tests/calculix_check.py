"""Whether the tests of optional external references run: ``ccx`` on the PATH (the CalculiX tests) and the
optional packages (pyNastran, optvl); under ``CI=true`` a missing one that CI installs fails the test."""

from __future__ import annotations

import importlib
import os
import shutil

import numpy as np
import pytest

from trimopt.external.calculix import INSTALL_HINT


def require_ccx() -> str:
    """The path of ``ccx``; skips the test without it (fails it under ``CI=true``)."""
    path = shutil.which("ccx")
    if path:
        return path
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI=true but ccx is missing ({INSTALL_HINT}; .ci/run installs it)")
    pytest.skip(INSTALL_HINT)


def _ci_expects(name: str) -> bool:
    """Whether CI's environment holds ``name``: optvl always (extra ``test-core``); pyNastran (extra
    ``nastran``, numpy < 2) in ``make test``'s venv but not in ``make test-numpy2``'s, told apart by numpy."""
    if os.environ.get("CI") != "true":
        return False
    if name == "pyNastran":
        return int(np.__version__.split(".")[0]) < 2
    return True


def require_module(name: str):
    """``pytest.importorskip(name)`` (also at module level), except that under ``CI=true`` a package CI
    installs that does not import fails the test or module instead of skipping it."""
    if _ci_expects(name):
        try:
            return importlib.import_module(name)
        except ImportError as err:
            pytest.fail(f"CI=true but {name} does not import ({err}); pip install -e '.[test]' installs it",
                        pytrace=False)
    return pytest.importorskip(name)
