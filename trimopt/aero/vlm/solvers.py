"""Linear solvers of the influence systems: dense LU up to a size, preconditioned GMRES beyond.

A dense LU costs ``(2/3) n³`` and dominates a large lattice (2.2 s for one half system of the 10 000-panel
wing, 5 000 unknowns, one core); GMRES with a two-level preconditioner (diagonal blocks of whole strips
after a coarse correction on chordwise aggregates, :class:`BlockJacobiGMRES`) needs 13–15 ``O(n²)``
products per right-hand side at every size from 800 to 5 000 unknowns (uniform 256-blocks alone: 23
to 50, growing with the size). :func:`make_solver` picks LU for systems of up to
:data:`DIRECT_LIMIT` unknowns and GMRES above, so growth stays ≈ ``N²`` (the influence build).
Both solve ``M x = b`` for the row-major matrix ``M``; GMRES runs to ``rtol = 1e-12`` and, should it
not converge, the system is factored after all (same answers either way).

GMRES pays per right-hand side, the LU once: a system solved for many right-hand sides (the
symbolic VLM's precomputation: ``6 (1 + n_controls)`` of them; repeated solves of one lattice) is
factored as soon as its products so far, with those the columns still to come will need at the
mean rate, reach the LU's cost (:data:`LU_PRODUCTS_PER_UNKNOWN` ``× n`` products) — the rent-or-buy
rule, never more than about twice the cheaper path. Measured on one core, one-off solves of a wing
(influence + solver + loads, ``benchmarks/bench_vlm.py``): 3600 panels (1800 unknowns per half system)
LU 0.42 s, automatic (GMRES) 0.37–0.42 s; 6400: 1.39–1.80 vs 1.15–1.44 s; 10 000: 3.67–4.83 vs
3.18–3.40 s.

The next state of a lattice (a coupling loop's next iterate) need not be factored: iterative refinement
with the LU of the last one (:class:`RefinedLU`, ``make_solver(..., near=...)``) takes 3–5 steps of a
product and a back-substitution (a 324-unknown half system of the transport: 0.34 against 1.09 ms). On
the transport's nested elastic trim 4 of its 70 half systems are factored (its 35 antisymmetric ones are
never built: symmetric flight), on the simultaneous one 1 of 18.
"""

from __future__ import annotations

import time
from typing import Any, cast

import numpy as np
import scipy.linalg as sla

#: Unknowns of one (half-)system up to which the dense LU is used (measured crossover of a one-off
#: solve: about 800; see the module docstring).
DIRECT_LIMIT = 1000
#: The LU of an ``n``-unknown system costs about as much as this many times ``n`` GMRES products
#: (one core: a 3200-unknown LU 0.7 s, one product of it 8 ms: ~90 products = 0.028 n).
LU_PRODUCTS_PER_UNKNOWN = 0.03
#: Most unknowns of a diagonal block of the GMRES preconditioner (whole strips and their neighbours).
BLOCK = 256
#: Most chordwise neighbours of one strip in an aggregate of the preconditioner's coarse level.
AGGREGATE = 10
#: The coarse level is used when it has at most this fraction of the unknowns (strips of 4 or more chordwise
#: panels); its ``M R`` holds ``8 m n_c`` bytes, at most this fraction of the matrix.
COARSE_FRACTION = 0.25
#: Relative residual of the GMRES solves.
RTOL = 1e-12
#: Relative residual of the refined solves (:class:`RefinedLU`), and the steps before a system is
#: factored after all.
REFINE_RTOL = 1e-14
REFINE_STEPS = 6


class DenseLU:
    """``M x = b`` by the LU of ``M``, factored once, on the first right-hand side that is not zero.

    A mirror-symmetric lattice in symmetric flight never solves its antisymmetric half system with
    anything but zeros: that system is then never factored.

    Parameters
    ----------
    M : numpy.ndarray (m, m)
        Row-major matrix; with ``in_place`` its memory is overwritten when factored (the transpose, in
        Fortran order, is factored: no copy) and must not be used afterwards.
    in_place : bool
    """

    kind = "lu"

    def __init__(self, M: np.ndarray, in_place: bool = False):
        self.shape = M.shape
        self._M: np.ndarray | None = M
        self._in_place = bool(in_place)
        self._lu = None
        self._trans = 1 if in_place else 0
        self.seconds = 0.0  # of the factorisation, once done

    @property
    def factored(self) -> bool:
        return self._lu is not None

    def factor(self) -> DenseLU:
        """Factor now (if not done yet); returns self."""
        if self._lu is None:
            M, self._M = self._M, None
            if M is None:
                raise RuntimeError("DenseLU: neither a matrix nor its factors")
            t0 = time.perf_counter()
            self._lu = sla.lu_factor(M.T, overwrite_a=True, check_finite=True) if self._in_place else \
                sla.lu_factor(M, check_finite=True)
            self.seconds = time.perf_counter() - t0
        return self

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``M^-1 b`` for (m,) or (m, k)."""
        if self._lu is None:
            if not np.any(b):
                return np.zeros(np.shape(b))
            self.factor()
        return sla.lu_solve(self._lu, b, trans=self._trans)


def _runs(layout, m: int) -> np.ndarray:
    """Start indices of the runs of equal values of ``layout`` (m,)."""
    layout = np.asarray(layout)
    if layout.shape != (m,):
        raise ValueError(f"layout must have one entry per unknown ({m}), got shape {layout.shape}")
    return np.concatenate([[0], np.flatnonzero(layout[1:] != layout[:-1]) + 1])


def _pieces(starts: np.ndarray, m: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Every run (``starts``) cut into near-equal consecutive pieces of at most ``size``: (start, length)."""
    lengths = np.diff(np.append(starts, m))
    parts = -(-lengths // size)  # pieces per run
    run = np.repeat(np.arange(starts.size), parts)
    k = np.arange(run.size) - np.repeat(np.cumsum(parts) - parts, parts)  # piece number inside its run
    lo = starts[run] + (k * lengths[run]) // parts[run]
    hi = starts[run] + ((k + 1) * lengths[run]) // parts[run]
    return lo, hi - lo


def _block_starts(starts: np.ndarray, m: int, block: int) -> np.ndarray:
    """Diagonal blocks of whole runs (strips), packed up to ``block`` unknowns; a longer run is cut."""
    lo, ln = _pieces(starts, m, block)
    out, filled = [0], 0
    for s0, n in zip(lo.tolist(), ln.tolist()):  # over strips (tens to hundreds), not panels
        if filled and filled + n > block:
            out.append(s0)
            filled = 0
        filled += n
    return np.array(out)


class BlockJacobiGMRES:
    """``M x = b`` by restarted GMRES with a two-level preconditioner: the inverses of diagonal blocks of
    whole strips, after a coarse correction on aggregates of a few chordwise neighbours.

    Panels are numbered strip by strip, chordwise inside a strip. Blocks of whole strips (up to ``block``
    unknowns) capture the chordwise coupling exactly; a coarse system on aggregates of at most
    :data:`AGGREGATE` chordwise neighbours (``R^T M R``, one unknown per aggregate) captures the spanwise
    coupling over the whole span, which no block sees. One application: ``y_c = (R^T M R)^-1 R^T r``,
    then ``y = R y_c + D^-1 (r - (M R) y_c)``; ``M R`` is kept (m x aggregates), so it costs no product
    with ``M``. On the 10 000-panel wing (5000 unknowns per half system): 14 GMRES iterations against 50
    of uniform 256-blocks, 0.26 against 0.86 s. Without a ``layout`` the blocks are uniform and there is no
    coarse level.

    Parameters
    ----------
    M : numpy.ndarray (m, m)
        Row-major matrix (kept; products ``M @ x`` are the work of each iteration).
    block : int
        Most unknowns of a diagonal block.
    rtol : float
    in_place : bool
        When the solver switches to the LU (rent-or-buy, see the module docstring), it may factor ``M``
        in its own memory.
    layout : array (m,), optional
        The strip of each unknown (unknowns of a strip consecutive, as the lattice numbers them).

    Attributes
    ----------
    iterations : list of int
        GMRES iterations of each right-hand side solved by GMRES.
    products : int
        Matrix–vector products so far.
    """

    kind = "gmres"

    def __init__(self, M: np.ndarray, block: int = BLOCK, rtol: float = RTOL, in_place: bool = False,
                 layout=None):
        self.M: Any = M  # the matrix (n, n); None once factored (_factor)
        self._in_place = bool(in_place)
        self.products = 0
        self.rtol = float(rtol)
        self._m = M.shape[0]
        self._block, self._layout = int(block), layout
        self._Dinv: np.ndarray | None = None  # the preconditioner, set up on the first right-hand side
        self._idx: np.ndarray | None = None  # its padded block layout and which slots are real unknowns
        self._valid: np.ndarray | None = None
        self._coarse: tuple | None = None
        self.iterations: list[int] = []
        self._fallback: DenseLU | None = None

    def _set_up(self):
        """The block inverses and the coarse system (on the first solve: the antisymmetric half system of a
        symmetric flight is never solved, and never pays for them)."""
        M, m, layout = self.M, self._m, self._layout
        runs = None if layout is None else _runs(layout, m)  # the strips, for the blocks and the aggregates
        if runs is None:
            starts = np.arange(0, m, self._block)
        else:
            starts = _block_starts(runs, m, self._block)
        sizes = np.diff(np.append(starts, m))
        col = np.arange(int(sizes.max()))
        # (nb, width) indices of each block; the padding (past a block's end) points at a dummy unknown m
        idx = np.where(col[None, :] < sizes[:, None], starts[:, None] + col[None, :], m)
        valid = idx < m
        safe = np.minimum(idx, m - 1)
        D = M[safe[:, :, None], safe[:, None, :]]
        D *= valid[:, :, None] & valid[:, None, :]
        nb_, w_ = np.nonzero(~valid)
        D[nb_, w_, w_] = 1.0  # identity on the padding
        Dinv = np.linalg.inv(D)
        self._idx, self._valid = idx, valid
        if runs is not None:
            lo, _ = _pieces(runs, m, AGGREGATE)
            if lo.size <= COARSE_FRACTION * m:  # few chordwise panels: aggregates of one or two, not worth it
                MR = np.add.reduceat(M, lo, axis=1)  # (m, n_c): M R, R the 0/1 aggregation
                Ac = np.add.reduceat(MR, lo, axis=0)  # R^T M R
                self._coarse = (lo, np.repeat(np.arange(lo.size), np.diff(np.append(lo, m))), MR,
                                sla.lu_factor(Ac, check_finite=False))
        from scipy.sparse.linalg import LinearOperator  # only for large lattices (scipy.sparse import cost)

        self._op = LinearOperator((m, m), matvec=lambda x: self.M @ x, dtype=float)
        self._pre = LinearOperator((m, m), matvec=self._precondition, dtype=float)
        self._Dinv = Dinv  # last: it marks the set-up done

    def _block_inverse(self, r):
        x = np.zeros(self._m + 1)
        x[: self._m] = r
        Dinv, idx, valid = cast(np.ndarray, self._Dinv), cast(np.ndarray, self._idx), cast(np.ndarray, self._valid)
        y = np.einsum("bij,bj->bi", Dinv, x[idx])  # after _set_up
        out = np.empty(self._m)
        out[idx[valid]] = y[valid]
        return out

    def _precondition(self, r):
        r = np.ravel(r)
        if self._coarse is None:
            return self._block_inverse(r)
        lo, member, MR, lu = self._coarse
        yc = sla.lu_solve(lu, np.add.reduceat(r, lo), check_finite=False)
        return yc[member] + self._block_inverse(r - MR @ yc)

    def _solve_one(self, b):
        if self._fallback is not None:
            return self._fallback.solve(b)
        if not np.any(b):
            return np.zeros_like(b)
        if self._Dinv is None:
            self._set_up()
        count = [0]

        def cb(_):
            count[0] += 1

        from scipy.sparse.linalg import gmres

        x, info = gmres(self._op, b, rtol=self.rtol, atol=0.0, restart=60, maxiter=20, M=self._pre,
                        callback=cb, callback_type="pr_norm")
        self.iterations.append(count[0])
        self.products += count[0] + 1
        if info != 0:  # not converged: factor after all (rare; the answer must not depend on the path)
            return self._factor().solve(b)
        return x

    def _factor(self) -> DenseLU:
        """Switch to the dense LU for every later solve (returned)."""
        fallback = self._fallback = DenseLU(self.M, in_place=self._in_place)
        self.M = None  # its products are no longer needed (and with in_place its memory is the LU's)
        self._coarse = self._Dinv = self._idx = self._valid = None  # nor the preconditioner
        return fallback

    def _rent_or_buy(self, columns_to_come: int):
        """Factor now if the products so far plus those ``columns_to_come`` more right-hand sides will need
        (at the mean rate so far) reach the LU's cost."""
        if self._fallback is not None or not self.iterations:
            return
        mean = self.products / len(self.iterations)
        if self.products + columns_to_come * mean >= LU_PRODUCTS_PER_UNKNOWN * self._m:
            self._factor()

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``M^-1 b`` for (m,) or (m, k): one GMRES solve per column, or the LU once it pays."""
        b = np.asarray(b, dtype=float)
        if b.ndim == 1:
            x = self._solve_one(b)
            self._rent_or_buy(1)  # a further solve is likely (repeated solves of one lattice)
            return x
        out = np.empty_like(b)
        for j in range(b.shape[1]):
            self._rent_or_buy(b.shape[1] - j)
            if self._fallback is not None:
                out[:, j:] = self._fallback.solve(b[:, j:])
                break
            out[:, j] = self._solve_one(b[:, j])
        return out


class RefinedLU:
    """``M x = b`` by iterative refinement with the LU of a nearby matrix (an earlier coupling iterate's).

    ``x ← x + M₀⁻¹ (b − M x)`` contracts by about ``‖M₀⁻¹ (M₀ − M)‖`` per step: a few steps when the lattice
    has hardly changed. If a right-hand side is not solved to :data:`REFINE_RTOL` within :data:`REFINE_STEPS`
    steps, ``M`` is factored after all (one step costs a product and a back-substitution, about
    ``1/(2 n)`` of the LU: rent or buy); that LU is then the one the next system refines with.

    Parameters
    ----------
    M : numpy.ndarray (m, m)
        Row-major matrix (kept for the residuals).
    base : DenseLU
        The LU of a matrix of the same shape.
    in_place : bool
        When it factors ``M`` after all, it may do so in ``M``'s memory.

    Attributes
    ----------
    steps : list of int
        Refinement steps of each right-hand side solved by refinement.
    """

    kind = "refined"

    def __init__(self, M: np.ndarray, base: DenseLU, in_place: bool = False):
        self.M: np.ndarray | None = M
        self.base, self._in_place = base, bool(in_place)
        self.own: DenseLU | None = None
        self.steps: list[int] = []

    @property
    def lu(self) -> DenseLU:
        """The LU this solver uses (the base, or its own once it factored)."""
        return self.base if self.own is None else self.own

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``M^-1 b`` for (m,) or (m, k)."""
        if self.own is not None:
            return self.own.solve(b)
        b = np.asarray(b, dtype=float)
        if not np.any(b):
            return np.zeros(b.shape)
        M = self.M
        if M is None:
            raise RuntimeError("RefinedLU: neither a matrix nor its factors")
        if not self.base.factored:  # the nearby matrix was never factored: factor this one instead
            self.own = DenseLU(M, in_place=self._in_place)
            self.M = None
            return self.own.solve(b)
        scale = np.linalg.norm(b, axis=0)
        assert M is not None  # kept until the solver factors its own
        x = self.base.solve(b)
        for step in range(1, REFINE_STEPS + 1):
            r = b - M @ x
            if np.all(np.linalg.norm(r, axis=0) <= REFINE_RTOL * scale):
                self.steps.append(step)
                return x
            x = x + self.base.solve(r)
        self.own = DenseLU(M, in_place=self._in_place)  # not contracting fast enough: buy
        self.M = None
        return self.own.solve(b)


def make_solver(M: np.ndarray, method: str = "auto", in_place: bool = False, near: DenseLU | None = None,
                layout=None):
    """The solver of ``M x = b``: ``"lu"``, ``"gmres"`` or ``"auto"`` (LU up to :data:`DIRECT_LIMIT` unknowns).

    ``near``: the LU of a nearby matrix of the same shape (an earlier iterate's); an ``"auto"`` or ``"lu"``
    solver then refines with it (:class:`RefinedLU`) instead of factoring ``M``. ``layout``: the strip of
    each unknown, for the GMRES preconditioner (:class:`BlockJacobiGMRES`).
    """
    if method == "auto":
        method = "lu" if M.shape[0] <= DIRECT_LIMIT else "gmres"
    if method == "lu":
        if near is not None and near.shape == M.shape:
            return RefinedLU(M, near, in_place=in_place)
        return DenseLU(M, in_place=in_place)
    if method == "gmres":
        return BlockJacobiGMRES(M, in_place=in_place, layout=layout)
    raise ValueError(f"unknown solver method {method!r}; expected 'auto', 'lu' or 'gmres'")


__all__ = ["AGGREGATE", "BLOCK", "COARSE_FRACTION", "DIRECT_LIMIT", "LU_PRODUCTS_PER_UNKNOWN", "REFINE_RTOL", "REFINE_STEPS", "RTOL",
           "BlockJacobiGMRES", "DenseLU", "RefinedLU", "make_solver"]
