"""The anchor of the issue-15 ratios: one influence build + LU of both half systems of a lattice, as a user
would time it (the wall time of ``build_system`` and of factoring both half systems), on a fresh copy of the
lattice so that nothing is kept or cached (segment blocks are keyed by their bytes, mirror maps by the lattice)."""

from __future__ import annotations

import itertools
import time

import numpy as np

from trimopt.aero.vlm import build_system

#: Copies made in this process: every copy is moved by its own amount, so no two are equal bit for bit.
_COPIES = itertools.count(1)


def fresh_copy(lattice, displacement=None):
    """The lattice moved by ``1e-9 c`` of ``displacement`` (corner displacements (n, 4, 3) [m]; default 1 m
    along z, which keeps a mirror symmetry), ``c`` the number of copies made so far in this process: a new
    lattice whose influence nothing has seen."""
    if displacement is None:
        displacement = np.zeros_like(lattice.corners_g)
        displacement[..., 2] = 1.0
    return lattice.deformed(1e-9 * next(_COPIES) * displacement)


def build_and_factor(lattice, mach: float):
    """``(seconds, system, rows_as_built)``: the wall time of one ``build_system`` and of factoring both half
    systems (the antisymmetric one is otherwise built on demand), the system, and the time of the influence
    rows that ``build_system`` evaluated itself [s] (in symmetric flight the fin's rows and columns wait for
    the antisymmetric system, whose completion adds to ``timings["influence"]``)."""
    t0 = time.perf_counter()
    system = build_system(lattice, mach)
    rows_as_built = system.timings["influence"]
    for half in system.lu if isinstance(system.lu, tuple) else (system.lu,):
        half.factor()
    return time.perf_counter() - t0, system, rows_as_built
