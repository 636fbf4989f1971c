"""Plain helpers shared by the tests (fixtures live in conftest.py): ``from helpers import make_problem``."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from trimopt.flight.conditions import preset
from trimopt.tables import read_toml
from trimopt.trim import simultaneous
from trimopt.trim.problem import TrimProblem

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
#: MSC's HA144A SOL 144 deck and its published answers (with their sources, docs/references.md).
HA144A_DECK = MODELS / "nastran" / "ha144a.bdf"
HA144A_REFERENCE = read_toml(ROOT / "tests" / "data" / "nastran" / "ha144a_reference.toml")

#: Mass, reference and one engine of the small one-wing test aircraft of the external-program tests
#: (the ``[aero]`` and ``[[surfaces]]`` tables follow in each test file).
SMALL_AIRCRAFT_HEADER = """
[mass]
mass = 3000.0
cg = [1.2, 0.0, 0.0]
[mass.inertia]
Ixx = 8000.0
Iyy = 12000.0
Izz = 19000.0
[reference]
S = 15.0
cbar = 1.5
b = 10.0
point = [1.2, 0.0, 0.0]
[[engines]]
name = "centre"
position = [0.0, 0.0, 0.0]
direction = [-1.0, 0.0, 0.0]
max_thrust = 20000.0
"""
PRESET_ARGUMENTS = ("gamma", "rate_of_climb", "acceleration", "CL", "load_factor", "phi", "beta")


def edited_copy(src: Path, path: Path, *pairs) -> Path:
    """``src`` written to ``path`` with each ``(old, new)`` of ``pairs`` replaced once (each ``old`` must be
    in the text): a deck or model file with a card or a line changed."""
    text = Path(src).read_text()
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, 1)
    path.write_text(text)
    return path


def make_problem(model, condition, kind="cruise", **overrides):
    """A TrimProblem from a condition preset, with keyword overrides."""
    preset_kw = {k: overrides.pop(k) for k in PRESET_ARGUMENTS if k in overrides}
    spec = preset(kind, model, condition, **preset_kw)
    kw = dict(fixed=spec.fixed, initial=spec.initial)
    kw.update(overrides)
    inputs = kw.pop("inputs", spec.inputs)
    targets = kw.pop("targets", spec.targets)
    return TrimProblem(model, condition, inputs, targets, **kw)


def uncorrected_phase(problem, loop, linear, aero_inputs, z, u, B, fd_step, rcond, tol_quality, secants, rows=None):
    """Stand-in for ``trimopt.trim.simultaneous._corrected``: the real loop iterated by itself from the
    predictor's point (the stacked IQN-ILS iteration without the stand-in's corrections, session 11)."""
    return simultaneous._iterate(problem, loop, aero_inputs, z, u, B, fd_step, rcond, tol_quality, rows=rows)


class Proxy:
    """An object with some attributes replaced and the others those of ``inner`` (a stand-in for one part of a
    model in tests)."""

    def __init__(self, inner, **replaced):
        self._inner = inner
        self.__dict__.update(replaced)

    def __getattr__(self, name):
        return getattr(self._inner, name)


def tol_digits(value: float) -> float:
    """One unit of the 7th significant digit of a value an f06 prints (``1.234567E+02``: 1e-4); 1e-15 for a printed 0."""
    import math

    return 1.0e-6 * 10.0 ** math.floor(math.log10(abs(value))) if value else 1e-15


@contextlib.contextmanager
def in_dir(path: Path):
    """Run the block in the directory ``path`` (AVL's files are read relative to it), then return."""
    old = Path.cwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)
