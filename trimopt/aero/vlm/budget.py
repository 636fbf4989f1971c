"""Memory and time of a vortex-lattice system, estimated *before* anything is allocated.

:func:`build_system` holds, for a lattice of ``n`` panels whose influence is built for ``n_r`` rows
(``n_r = n`` without symmetry, about ``n / 2`` with a mirror image), the normal-wash rows ``A``
(``n_r × n`` doubles), the half-size systems (factored by LU, or kept for GMRES: about as much again)
and, on first use, the two projected midpoint-velocity rows ``W_mid_perp`` (``2 n_r × n``):
:data:`MATRICES_PER_ROW_BLOCK` ``= 4`` blocks of ``8 n_r n`` bytes. The time is the influence evaluation (``c_inf n_r n``) plus the solver set-up:
the LU factorisation (``c_lu n_r³``) for systems up to
:data:`~trimopt.aero.vlm.solvers.DIRECT_LIMIT` unknowns, else about :data:`GMRES_PRODUCTS`
matrix–vector products (``c_mv n_r²`` each). The constants were measured on one core (the transport
model at 588, 2352 and 5292 panels: 7 × 10⁻⁸ s per influence entry, 0.7–1.2 × 10⁻¹⁰ s per
``n_r³``; a 9804-panel transport, 4932 rows, GMRES: 5.8 s estimated, 6.4 s measured) and again after
the influence rows of large lattices were folded as computed (a 10 000-panel wing: 3.7–4.5 × 10⁻⁸ s
per entry; LU of 5000 unknowns 1.4 s, 1.1 × 10⁻¹¹ s per cube, two half systems), so the estimate is an
order of magnitude, not a promise.

:func:`check_budget` raises a :class:`~trimopt.errors.ModelError` naming the surface with the most
panels and the panel counts when the estimate exceeds the machine's available memory, and prints a
note with the estimate on stderr when the build will take long (:data:`LONG_BUILD_SECONDS`).
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass

from trimopt.aero.vlm.solvers import COARSE_FRACTION, DIRECT_LIMIT
from trimopt.errors import ModelError

#: Blocks of ``8 n_r n`` bytes held by a built system (rows, factors, midpoint rows); one fewer where the
#: rows are folded into the half systems as they are computed and not kept (:data:`FOLD_DIRECT_ROWS`).
MATRICES_PER_ROW_BLOCK = 4
#: Above this many influence rows of a mirror-symmetric lattice (fewer rows than panels) the rows are
#: folded into the half systems block by block and not kept (:func:`trimopt.aero.vlm.system.build_system`).
FOLD_DIRECT_ROWS = 1000
#: Seconds per influence entry (one core, measured; see the module docstring).
SECONDS_PER_INFLUENCE_ENTRY = 5e-8
#: Seconds per ``n_r³`` of the LU factorisations (one core, measured, rounded up).
SECONDS_PER_LU_CUBE = 3e-11
#: Matrix–vector products of the GMRES solves of one system (right-hand sides × iterations, typical: 13–15
#: iterations per right-hand side with the two-level preconditioner, a symmetric and an antisymmetric one).
GMRES_PRODUCTS = 40
#: Seconds per ``n_r²`` of one matrix–vector product.
SECONDS_PER_PRODUCT_SQUARE = 1e-9
#: Systems estimated below this size [B] are not checked against the available memory.
SMALL_BYTES = 64 * 2**20
#: Builds estimated to take longer than this print a note with the estimate on stderr.
LONG_BUILD_SECONDS = 10.0


_ANNOUNCED: set = set()


@dataclass(frozen=True)
class Budget:
    """Estimated cost of one :func:`build_system`.

    Attributes
    ----------
    n_panels, n_rows : int
        Panels of the lattice and influence rows built (fewer with a mirror image).
    bytes : float
        Memory held by the system [B].
    seconds : float
        Build time on one core [s] (order of magnitude).
    """

    n_panels: int
    n_rows: int
    bytes: float
    seconds: float


def estimate(n_panels: int, n_rows: int | None = None, solver: str = "auto") -> Budget:
    """The :class:`Budget` of a system of ``n_panels`` panels and ``n_rows`` influence rows (default
    all) with the linear ``solver`` of :func:`~trimopt.aero.vlm.solvers.make_solver`."""
    n = int(n_panels)
    r = n if n_rows is None else int(n_rows)
    blocks = MATRICES_PER_ROW_BLOCK - (1 if FOLD_DIRECT_ROWS < r < n else 0)
    nbytes = 8.0 * blocks * r * n
    direct = solver == "lu" or (solver == "auto" and r <= DIRECT_LIMIT)
    if not direct:  # the preconditioner's coarse level keeps M R: at most COARSE_FRACTION of the half systems
        nbytes += 8.0 * COARSE_FRACTION * r * n
    setup = (SECONDS_PER_LU_CUBE * float(r) ** 3 if direct
             else GMRES_PRODUCTS * SECONDS_PER_PRODUCT_SQUARE * float(r) ** 2)
    seconds = SECONDS_PER_INFLUENCE_ENTRY * r * n + setup
    return Budget(n_panels=n, n_rows=r, bytes=nbytes, seconds=seconds)


def available_memory() -> float | None:
    """Memory available to a new allocation [B]: ``MemAvailable`` of /proc/meminfo, else the free
    physical pages; None when unknown (then nothing is refused)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES")) * float(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def _gib(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def describe_surfaces(lattice) -> tuple[str, str | None]:
    """``(text, key)``: the surface with the most panels, its ``n_span × n_chord`` and share of the lattice."""
    surfaces = tuple(getattr(lattice, "surfaces", ()) or ())
    if not surfaces:
        return f"{lattice.n_panels} panels", None
    counts = [int((lattice.surface_index == i).sum()) for i in range(len(surfaces))]
    i = max(range(len(surfaces)), key=counts.__getitem__)
    s = surfaces[i]
    sides = " per side, mirrored" if s.mirror else ""
    return (f"surface {s.name!r} has n_span × n_chord = {s.n_span} × {s.n_chord}{sides} = {counts[i]} of the "
            f"lattice's {lattice.n_panels} panels", f"surfaces[{i}]")


def check_budget(lattice, n_rows: int, solver: str = "auto", stream=None) -> Budget:
    """Refuse a system that cannot fit in memory; announce a long build. Called by ``build_system``.

    Parameters
    ----------
    lattice : Lattice
    n_rows : int
        Influence rows that will be built.
    solver : {"auto", "lu", "gmres"}
        The linear solver ``build_system`` will use.
    stream : file, optional
        Where the note of a long build goes (default ``sys.stderr``).

    Raises
    ------
    ModelError
        The estimated memory exceeds the available memory: names the largest surface and the panel
        counts, and what to do.
    """
    b = estimate(lattice.n_panels, n_rows, solver)
    # reading /proc/meminfo costs ~0.2 ms, a tenth of a small build: only sizes that could matter ask
    free = available_memory() if b.bytes > SMALL_BYTES else None
    if free is not None and b.bytes > free:
        what, key = describe_surfaces(lattice)
        raise ModelError(
            f"the vortex lattice of {lattice.n_panels} panels needs about {_gib(b.bytes)} for its influence "
            f"matrices (and about {_duration(b.seconds)} to build), more than the {_gib(free)} of memory "
            f"available: {what}; reduce n_span / n_chord", key=key)
    if b.seconds > LONG_BUILD_SECONDS and math.isfinite(b.seconds) and (b.n_panels, b.n_rows) not in _ANNOUNCED:
        _ANNOUNCED.add((b.n_panels, b.n_rows))  # once per lattice size (a callback VLM rebuilds per evaluation)
        print(f"trimopt: building the vortex-lattice system of {lattice.n_panels} panels: about "
              f"{_gib(b.bytes)} and {_duration(b.seconds)} on one core (estimate)", file=stream or sys.stderr,
              flush=True)
    return b


__all__ = ["Budget", "LONG_BUILD_SECONDS", "available_memory", "check_budget", "describe_surfaces", "estimate"]
