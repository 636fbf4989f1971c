"""The factored influence system of one lattice at one Mach number (:class:`VLMSystem`)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from trimopt.aero.lattice import Lattice
from trimopt.aero.slender import velocity_field
from trimopt.aero.vlm.budget import FOLD_DIRECT_ROWS, check_budget
from trimopt.aero.vlm.core import core_correction, core_trefftz_correction, has_core_pairs
from trimopt.aero.vlm.segments import _check_mach, horseshoe_field, induced_velocity, trefftz_matrix, wake_topology
from trimopt.aero.vlm.solvers import DenseLU, RefinedLU, make_solver
from trimopt.aero.vlm.symmetry import _REFLECT, _Mirror, mirror_map
from trimopt.frames import cross
from trimopt.threads import blas_beside_the_pool


def _perp_basis(l_g):
    """Orthonormal ``(e1, e2)`` (n, 2, 3) perpendicular to ``l`` with ``(l_hat, e1, e2)`` right-handed.

    For ``l`` in the plane y = 0 (fins), ``e1`` is along y and ``e2`` in the plane.
    """
    lh = l_g / np.linalg.norm(l_g, axis=1, keepdims=True)
    trial = np.where((np.abs(lh[:, 2]) < 0.9)[:, None], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    e1 = cross(trial, lh)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = cross(lh, e1)
    return np.stack([e1, e2], axis=1)


#: The symmetric or antisymmetric part of a right-hand side at most this fraction of the whole (its
#: largest entries) is zero (:meth:`VLMSystem.solve`): round-off, not a load case. A mirrored deformation
#: leaves 8e-13..3e-12 (the two sides' splines sum in different orders); a sideslip FD step of 1e-6 rad
#: gives ~1e-6.
ROUND_OFF_PART = 1e-11

#: Below this many weights a first midpoint request takes the direct pass (a weight per circulation
#: distribution, and with a mirror image one more for each distribution that is neither symmetric nor
#: antisymmetric). Both paths grow as n^2; measured on the 588-panel transport (one thread, half rows, a
#: loaded machine, medians of 5 fresh lattices), since the direct pass projects the segments first for many
#: weights (:func:`~trimopt.aero.vlm.segments._weighted_field`): direct 8.6 ms for 2 weights, 13.8 for 30,
#: 14.9 for 48, 16.3 for 64 and 18.8 for 96, the stored field built and applied 17.0, 19.5, 19.8, 21.0 and
#: 22.1 ms. Without a mirror image both paths evaluate all rows and the same count applies (the limit was
#: 40 weights with the moments-first pass alone: a symbolic VLM of 6 controls, 42 distributions, built the
#: stored field).
DIRECT_MID_WEIGHTS = 96


@dataclass(frozen=True, eq=False)
class VLMSystem:
    """Influence data of one lattice at one Mach number, factored once for repeated solves.

    On a mirror-symmetric lattice (:func:`mirror_map`) only the rows of the defined halves and of
    the fins are stored, and the LU factors are those of the symmetric and antisymmetric systems
    (half size each); :attr:`A` rebuilds the full matrix on request. Panels in the plane of symmetry (fins)
    carry no circulation in symmetric flight: their rows and columns enter the antisymmetric system only,
    and are evaluated when it is first needed (:class:`_DeferredHalf`; a load case with an antisymmetric
    part, :attr:`A_rows` or :attr:`A`).

    Attributes
    ----------
    lattice : Lattice
    mach : float
    mirror : _Mirror or None
    rows : (n_r,) int
        Panels whose rows are stored (all panels without symmetry).
    A_rows : (n_r, n) or None
        Normal-wash influence ``A[rows]`` at the control points [1/m] (property: completes a deferred
        antisymmetric part first); None on a mirror-symmetric lattice of more than :data:`FOLD_DIRECT_ROWS`
        rows (folded into the half systems as computed, not kept).
    lu : solver or (solver, solver)
        Of A, or with symmetry of ``(A_sym, A_anti)`` (:mod:`trimopt.aero.vlm.solvers`: dense LU up to
        ``DIRECT_LIMIT`` unknowns, block-Jacobi GMRES beyond); the antisymmetric one of a lattice with panels
        in its plane of symmetry is a :class:`_DeferredHalf` until first needed.
    mid_basis_g : (n, 2, 3)
        Unit vectors ``e1, e2`` perpendicular to each bound vortex ``l = B - A`` (``(l_hat, e1, e2)``
        right-handed; on image panels the reflections of those of the defined panels).
    W_mid_perp : (2, n_r, n)
        ``W_mid_perp[p, r, j] = w_ij . e_p,i`` for ``i = rows[r]``: velocity at bound-vortex midpoint
        i per unit circulation of horseshoe j, projected on ``mid_basis_g`` [1/m]: the only components
        the Kutta–Joukowski force ``Gamma w x l = Gamma |l| ((w.e2) e1 - (w.e1) e2)`` needs. Built
        lazily on first use (property) and then kept: repeated single solves with this system reuse
        it, one-off and batch evaluations go without it (see :meth:`mid_velocity_perp`).
    M_trefftz : (n_s, n_s) Trefftz drag matrix (see :func:`trefftz_matrix`)
    timings : dict
        Wall-clock seconds: ``influence`` (normal-wash rows), ``trefftz``, ``factor`` (LU) and, once
        built, ``midpoint`` (W_mid_perp); a deferred antisymmetric part adds to ``influence`` and ``factor``
        when it is built.
    """

    lattice: Lattice
    mach: float
    mirror: _Mirror | None
    rows: np.ndarray
    rows_A: np.ndarray | None = field(repr=False)  # the buffer of A_rows (a deferred part not yet evaluated)
    lu: Any  # DenseLU | BlockJacobiGMRES, or a pair of them (the second possibly a _DeferredHalf)
    mid_basis_g: np.ndarray
    M_trefftz: np.ndarray
    timings: dict = field(default_factory=dict)
    _store: dict = field(default_factory=dict, repr=False)  # lazily built W_mid_perp
    #: panels whose equation is a zero net strip circulation (no-wake strips' trailing-edge panels)
    constrained: np.ndarray | None = None
    #: share of ``A_rows`` copied from the ``previous`` system of :func:`build_system` (not evaluated)
    kept_fraction: float = 0.0

    @property
    def W_mid_perp(self) -> np.ndarray:
        W = self._store.get("W_mid_perp")
        if W is None:
            t0 = time.perf_counter()
            lat, rows = self.lattice, self.rows
            W = horseshoe_field(lat.mid_g[rows], self.mid_basis_g[rows], lat, self.mach)
            if "core_mid_perp" in self._store:
                W = W + self._store["core_mid_perp"]
            self._store["W_mid_perp"] = W
            self.timings["midpoint"] = time.perf_counter() - t0
        return W

    def body_velocity(self, ref_g) -> np.ndarray | None:
        """Velocity the lattice's slender bodies induce at its control points per unit onset-flow component
        ``s = (v, omega)`` (n, 3, 6) [-] (:func:`trimopt.aero.slender.velocity_field`, rotation about ``ref_g``
        [m]); None without bodies. Kept for the last ``ref_g``."""
        lat = self.lattice
        if not lat.bodies:
            return None
        ref = tuple(float(v) for v in np.asarray(ref_g, dtype=float).reshape(3))
        kept = self._store.get("body_velocity")
        if kept is None or kept[0] != ref:
            kept = (ref, velocity_field(lat.control_g, lat.bodies, ref, self.mach))
            self._store["body_velocity"] = kept
        return kept[1]

    @property
    def A_rows(self) -> np.ndarray | None:
        """Influence rows ``A[rows]`` (n_r, n) [1/m], a deferred antisymmetric part evaluated first (see the
        class docstring); None where they are folded as computed."""
        deferred = self._store.get("deferred")
        if deferred is not None:
            deferred.complete()
        return self.rows_A

    @property
    def deferred_pending(self) -> bool:
        """Whether the plane-of-symmetry rows and columns of :attr:`rows_A` are not evaluated yet."""
        deferred = self._store.get("deferred")
        return deferred is not None and not deferred.done

    @property
    def A(self) -> np.ndarray:
        """Full influence matrix (n, n) [1/m] (rebuilt from the stored rows with symmetry; a large lattice's
        rows, not kept, are evaluated again)."""
        mir = self.mirror
        lat = self.lattice
        A_rows = self.A_rows
        if A_rows is None:
            A_rows = _normalwash_rows(lat, self.rows, self.mach)
        if mir is None:
            return A_rows
        n = self.lattice.n_panels
        A = np.empty((n, n))
        A[self.rows] = A_rows
        sign = np.ones(n)
        sign[mir.self_] = -1.0
        perm = np.arange(n)
        perm[mir.pair], perm[mir.image] = mir.image, mir.pair
        # A[pi(i), pi(j)] = sigma_i sigma_j A[i, j]; images of the pair rows
        n_p = mir.pair.size
        A[mir.image] = A_rows[:n_p][:, perm] * sign[None, :]
        return A

    @property
    def factor_seconds(self) -> float:
        """Wall time of the dense LU factorisations so far [s] (the antisymmetric one only once a load case
        needed it; ``timings["factor"]`` is the set-up of the solvers at build time)."""
        total = 0.0
        for s in self.lu if isinstance(self.lu, tuple) else (self.lu,):
            s = _built(s)
            own = s.own if isinstance(s, RefinedLU) else s  # a refined solver's base is an earlier system's
            total += own.seconds if isinstance(own, DenseLU) else 0.0
        return total

    def solve(self, rhs) -> np.ndarray:
        """``A^-1 rhs`` for (n,) or (n, k) right-hand sides (rows of :attr:`constrained` are set to 0).

        BLAS runs on one thread here while the VLM pool has several (:func:`~trimopt.threads.blas_beside_the_pool`).
        """
        with blas_beside_the_pool():
            return self._solve(rhs)

    def _solve(self, rhs) -> np.ndarray:
        if self.constrained is not None:
            rhs = np.array(rhs, dtype=float)
            rhs[self.constrained] = 0.0
        mir = self.mirror
        if mir is None:
            return self.lu.solve(rhs)
        b = np.asarray(rhs, dtype=float)
        p, q, z = mir.pair, mir.image, mir.self_
        g = np.empty_like(b)
        ra, rs = np.concatenate([0.5 * (b[p] - b[q]), b[z]]), 0.5 * (b[p] + b[q])
        # a part at round-off of the whole (a mirrored deformation's last bits) is zero: not solved
        floor = ROUND_OFF_PART * np.max(np.abs(b), axis=0, initial=0.0)
        ra = np.where(np.max(np.abs(ra), axis=0, initial=0.0) <= floor, 0.0, ra)
        rs = np.where(np.max(np.abs(rs), axis=0, initial=0.0) <= floor, 0.0, rs)
        ga = _live_columns(self.lu[1], ra)
        gs = _live_columns(self.lu[0], rs) if p.size else 0.0 * ga[: p.size]
        g[p] = gs + ga[: p.size]
        g[q] = gs - ga[: p.size]
        g[z] = ga[p.size :]
        return g

    def mid_velocity_perp(self, G, direct: bool | None = None, loaded_only: bool = False) -> np.ndarray:
        """``w(G) . e_p`` at all bound midpoints, (2, n) or (2, n, k), for circulations (n,) or (n, k).

        ``loaded_only=True`` (direct pass only): the panels in the plane of symmetry whose circulation is zero
        in every distribution (a fin in symmetric flight) carry no Kutta–Joukowski force; their velocity is
        not evaluated and returned as zero.

        ``direct=True`` evaluates the velocity of the given circulations over the unique segments
        (:func:`horseshoe_field` with ``weights``; ``O(n (segments + k))`` work, no n x n storage);
        ``direct=False`` uses the stored :attr:`W_mid_perp` (built on first use, then a matrix
        product per call). Default: the stored field once it is built; before that, direct for the
        first request of fewer than :data:`DIRECT_MID_WEIGHTS` weights (a distribution, and with a mirror
        image a second one for each that is neither symmetric nor antisymmetric) — a one-off solve (a
        coupling iteration on a new lattice) never pays for the n x n field — and the stored field from
        the second request on (repeated solves with one system amortise it) or for many distributions
        at once (the direct pass grows with ``k``, the stored field hardly).
        """
        G = np.asarray(G, dtype=float)
        mir = self.mirror
        Gk = G.reshape(G.shape[0], -1)
        k = Gk.shape[1]
        if mir is None:
            PG = PGk = None
            mixed = np.zeros(0, dtype=int)  # (no image points, no parity)
        else:
            PG = mir.P(G)
            PGk, sign, mixed = _parity(Gk, PG.reshape(Gk.shape))
        if direct is None:
            first = self._store.get("mid_requests", 0) == 0
            self._store["mid_requests"] = self._store.get("mid_requests", 0) + 1
            weights = k + mixed.size  # the direct pass grows with its weights
            direct = "W_mid_perp" not in self._store and first and weights < DIRECT_MID_WEIGHTS
        w = np.empty((2,) + G.shape)
        if direct:
            rows = self.rows
            Wk = Gk if PGk is None else np.concatenate([Gk, PGk[:, mixed]], axis=1)  # PGk: with a mirror
            keep = None
            if loaded_only and mir is not None and mir.self_.size:
                keep = np.ones(rows.size, dtype=bool)  # rows = [pair, self_]
                keep[mir.pair.size:] = np.any(Gk[mir.self_] != 0.0, axis=1)
                if keep.all():
                    keep = None
            f = self._mid_direct(Wk, keep)
            if "core_mid_perp" in self._store:
                f = f + np.einsum("prj,jk->prk", self._store["core_mid_perp"], Wk)
            wk = w.reshape(2, G.shape[0], k)
            wk[:, rows] = f[..., :k]
            if mir is not None:  # w(G) at image points: s (W_rows P G) with s = +1 on pairs
                img = f[:, : mir.pair.size, :k] * sign
                img[..., mixed] = f[:, : mir.pair.size, k:]
                wk[:, mir.image] = img
            return w
        W = self.W_mid_perp
        with blas_beside_the_pool():  # (as the solves: and the same sums whatever the caller's BLAS threads)
            for p in range(2):  # 2-D products (BLAS gemv/gemm)
                w[p, self.rows] = W[p] @ G
                if mir is not None:  # w(G) at image points: s (W_rows P G) with s = +1 on pairs
                    w[p, mir.image] = W[p, : mir.pair.size] @ PG
        return w

    def _mid_direct(self, Wk, keep=None) -> np.ndarray:
        """``W_mid_perp @ Wk`` (2, n_r, k) by the direct pass, at the rows ``keep`` ((n_r,) bool; None: all;
        the others zero); with a kept part (:func:`build_system`'s ``previous``), the surfaces that did not
        move act on the midpoints that did not move through their small stored field, carried from system to
        system."""
        lat, m = self.lattice, self.mach
        rows = self.rows if keep is None else self.rows[keep]
        kept = self._store.get("kept_mid")
        if kept is None:
            f = horseshoe_field(lat.mid_g[rows], self.mid_basis_g[rows], lat, m, weights=Wk)
        else:
            fixed_all, fixed_b, moved_b, cols = kept["rows"], kept["fixed"], kept["moved"], kept["columns"]
            if kept.get("field") is None:
                still = self.rows[fixed_all]
                kept["field"] = horseshoe_field(lat.mid_g[still], self.mid_basis_g[still], lat, m,
                                                blocks=fixed_b)[:, :, cols]
            fixed_r = fixed_all if keep is None else fixed_all[keep]
            field_rows = kept["field"] if keep is None else kept["field"][:, keep[fixed_all]]
            f = horseshoe_field(lat.mid_g[rows], self.mid_basis_g[rows], lat, m, weights=Wk, blocks=moved_b)
            moved = rows[~fixed_r]
            if moved.size:
                f[:, ~fixed_r] += horseshoe_field(lat.mid_g[moved], self.mid_basis_g[moved], lat, m, weights=Wk,
                                                  blocks=fixed_b)
            f[:, fixed_r] += field_rows @ Wk[cols]
        if keep is None:
            return f
        full = np.zeros((2, self.rows.size, Wk.shape[1]))
        full[:, keep] = f
        return full

    def mid_cross_l(self, G, direct: bool | None = None, loaded_only: bool = False) -> np.ndarray:
        """``w(G)_i x l_i`` (n, 3) or (n, 3, k) for circulations ``G`` (n,) or (n, k) [1/m · m/s · m].

        ``direct``, ``loaded_only``: see :meth:`mid_velocity_perp`.
        """
        lat = self.lattice
        l_len = np.linalg.norm(lat.vortex_b_g - lat.vortex_a_g, axis=1)
        w1, w2 = self.mid_velocity_perp(G, direct, loaded_only)
        e1, e2 = self.mid_basis_g[:, 0], self.mid_basis_g[:, 1]
        if np.ndim(G) == 1:
            return l_len[:, None] * (w2[:, None] * e1 - w1[:, None] * e2)
        return l_len[:, None, None] * (w2[:, None, :] * e1[:, :, None] - w1[:, None, :] * e2[:, :, None])

    @property
    def W_mid(self) -> np.ndarray:
        """Full midpoint velocities (n, n, 3) [1/m] (recomputed on each access: ~n^2 work, 24 n^2 bytes)."""
        return induced_velocity(self.lattice.mid_g, self.lattice, self.mach)


def _parity(Gk: np.ndarray, PGk: np.ndarray):
    """``(PGk, sign (k,), mixed)`` of distributions ``Gk`` (n, k) and their mirror images ``PGk``: ``sign`` +1 or
    -1 where ``P G = ±G`` bit for bit (a symmetric or antisymmetric distribution: the other part is zeroed in
    :meth:`VLMSystem.solve`), whose image-point velocities are then ± the reflected ones of the defined points
    (no second weight), 0 for the ``mixed`` others."""
    sign = np.where(np.all(PGk == Gk, axis=0), 1.0, np.where(np.all(PGk == -Gk, axis=0), -1.0, 0.0))
    return PGk, sign, np.flatnonzero(sign == 0.0)


def _normalwash_rows(lattice: Lattice, rows: np.ndarray, mach: float, **field) -> np.ndarray:
    """Influence rows ``A[rows]`` (n_r, n) [1/m]: the normal wash at the control points of ``rows`` per unit
    circulation of every horseshoe (:func:`horseshoe_field`; ``field``: its ``out`` / ``known``)."""
    return horseshoe_field(lattice.control_g[rows], lattice.normal_g[rows, None, :], lattice, mach, **field)[0]


def _kept_influence(previous: VLMSystem | None, lattice: Lattice, mach: float, rows: np.ndarray):
    """What of ``previous.A_rows`` a new lattice can keep: ``(fixed_rows (n_r,) bool, fixed_blocks, moved_blocks,
    fixed_columns)``, or None.

    A row is kept where its control point and normal are bit for bit those of ``previous``, a block of
    columns where its surface's segment block is the very same (:func:`~trimopt.aero.vlm.segments.wake_topology`
    keeps the block of a surface that did not move): the tail and fin of a deforming wing. Not with AVL's
    vortex cores between components or no-wake strips (their rows are not plain influence).
    """
    if previous is None or previous.mach != mach or previous.rows_A is None:
        return None
    old = previous.lattice
    if old.n_panels != lattice.n_panels or not np.array_equal(previous.rows, rows) \
            or previous.constrained is not None or not np.all(lattice.sheds_wake) \
            or has_core_pairs(lattice) or has_core_pairs(old):
        return None
    new_b, old_b = wake_topology(lattice), wake_topology(old)
    if len(new_b) != len(old_b):
        return None
    fixed_b = [k for k, (a, b) in enumerate(zip(new_b, old_b)) if a is b]
    fixed_r = np.all(lattice.control_g[rows] == old.control_g[rows], axis=1) \
        & np.all(lattice.normal_g[rows] == old.normal_g[rows], axis=1)
    if not fixed_b or not fixed_r.any():
        return None
    idx = np.arange(lattice.n_panels)
    cols = np.concatenate([idx[new_b[k].panels] for k in fixed_b])
    return fixed_r, fixed_b, [k for k in range(len(new_b)) if k not in fixed_b], cols


#: Rows of the influence matrix folded at a time into the half systems (:func:`_half_systems`).
FOLD_ROWS = 64


def _empty_halves(n_r: int, mir) -> tuple:
    n_p = mir.pair.size
    return (np.empty((n_p, n_p)) if n_p else None), np.empty((n_r, n_p + mir.self_.size))


def _fold_rows(F: np.ndarray, i0: int, mir, A_sym, A_anti, buf) -> None:
    """Fold the stored rows ``i0 : i0 + len(F)`` (``F`` (k, n)) into the half systems (:func:`_half_systems`)."""
    n_p = mir.pair.size
    i1 = i0 + F.shape[0]
    q = buf[: F.shape[0]]
    np.take(F, mir.pair, axis=1, out=A_anti[i0:i1, :n_p], mode="clip")
    np.take(F, mir.image, axis=1, out=q, mode="clip")
    if A_sym is not None and i0 < n_p:  # rows of the pairs: A_pp + A_pq
        j1 = min(i1, n_p)
        np.add(A_anti[i0:j1, :n_p], q[: j1 - i0], out=A_sym[i0:j1])
    np.subtract(A_anti[i0:i1, :n_p], q, out=A_anti[i0:i1, :n_p])
    np.take(F, mir.self_, axis=1, out=A_anti[i0:i1, n_p:], mode="clip")


def _half_systems(A: np.ndarray, mir) -> tuple:
    """The symmetric ``A_pp + A_pq`` (n_p, n_p) and antisymmetric ``[A_pp − A_pq, A_ps]`` (n_r, n_p + n_s)
    systems of the stored rows ``A`` (n_r, n) of a mirror-symmetric lattice (None for the first without pairs).

    Row-major (cheap column gathers; a dense LU factors their transposes, the same memory in Fortran order,
    in place), folded :data:`FOLD_ROWS` rows at a time through one small buffer: no ``n_r x n_p`` temporary.
    """
    A_sym, A_anti = _empty_halves(A.shape[0], mir)
    buf = np.empty((min(FOLD_ROWS, A.shape[0]), mir.pair.size))
    for i0 in range(0, A.shape[0], FOLD_ROWS):  # blocks of rows (not a loop over panels)
        _fold_rows(A[i0:i0 + FOLD_ROWS], i0, mir, A_sym, A_anti, buf)
    return A_sym, A_anti


def _folded_influence(lattice: Lattice, mach: float, mir) -> tuple:
    """The half systems of a large mirror-symmetric lattice without its ``(n_r, n)`` influence rows: the rows
    are computed :data:`FOLD_ROWS` at a time into one reused buffer and folded at once (at 10 000 panels
    this saves a 400 MB array, written and read once)."""
    rows, n = mir.rows, lattice.n_panels
    A_sym, A_anti = _empty_halves(rows.size, mir)
    F = np.empty((1, min(FOLD_ROWS, rows.size), n))
    buf = np.empty((F.shape[1], mir.pair.size))
    for i0 in range(0, rows.size, FOLD_ROWS):  # blocks of rows (not a loop over panels)
        r = rows[i0:i0 + FOLD_ROWS]
        block = _normalwash_rows(lattice, r, mach, out=F[:, : r.size])
        _fold_rows(block, i0, mir, A_sym, A_anti, buf)
    return A_sym, A_anti


def _factored(solver):
    """A dense LU factored now (other solvers as they are)."""
    return solver.factor() if isinstance(solver, DenseLU) else solver


def _mirrored_blocks(lattice: Lattice) -> list[int]:
    """The segment blocks (:func:`~trimopt.aero.vlm.segments.wake_topology`: one per surface) of the mirrored
    surfaces; the others lie in the plane of symmetry (their panels are the mirror's ``self_``)."""
    return [k for k, surf in enumerate(lattice.surfaces) if surf.mirror]


def _built(solver):
    """The solver itself, or what a :class:`_DeferredHalf` holds (None before it is built)."""
    return solver.solver if isinstance(solver, _DeferredHalf) else solver


class _DeferredRows:
    """The plane-of-symmetry part of the influence rows of a mirror-symmetric lattice, evaluated on demand.

    Evaluated at once: the rows of the defined halves against the mirrored surfaces (all the symmetric system
    needs). Deferred (:meth:`complete`): the rows of the panels in the plane of symmetry against every
    surface, and the defined halves' rows against those panels' columns (the rest of the antisymmetric one).
    """

    def __init__(self, lattice: Lattice, mach: float, rows: np.ndarray, n_pairs: int, A: np.ndarray,
                 timings: dict):
        self.lattice, self.mach, self.rows, self.n_pairs, self.A = lattice, mach, rows, n_pairs, A
        self.timings = timings  # the system's: the deferred evaluation adds to its ``influence``
        self.done = False

    def complete(self) -> np.ndarray:
        """Evaluate the deferred part of :attr:`A` (n_r, n) in place (once); returns ``A``."""
        if not self.done:
            t0 = time.perf_counter()
            lat, m, n_p, A = self.lattice, self.mach, self.n_pairs, self.A
            _normalwash_rows(lat, self.rows[:n_p], m,
                             known=(A[None, :n_p], np.ones(n_p, dtype=bool), _mirrored_blocks(lat)))
            _normalwash_rows(lat, self.rows[n_p:], m, out=A[None, n_p:])
            self.done = True
            self.timings["influence"] = self.timings.get("influence", 0.0) + time.perf_counter() - t0
        return self.A


class _DeferredHalf:
    """The antisymmetric half system of a mirror-symmetric lattice with panels in its plane of symmetry, built
    (its rows completed, folded, its solver made) on the first right-hand side that is not zero, or on
    :meth:`factor`: symmetric flight never builds it.

    Parameters
    ----------
    rows : _DeferredRows
    mirror : _Mirror
    method : str
        :func:`~trimopt.aero.vlm.solvers.make_solver`'s ``method``.
    near : DenseLU or None
        The antisymmetric LU of the system's ``previous`` (or the one that system would have refined with, had
        it not been built either) to refine with.
    layout : (n_r,) int
        The strip of each unknown (GMRES preconditioner).
    """

    def __init__(self, rows: _DeferredRows, mirror: _Mirror, method: str, near: DenseLU | None, layout: np.ndarray):
        self._rows, self._mirror = rows, mirror
        self.method, self.near, self.layout = method, near, layout
        self.solver: Any = None

    @property
    def factored(self) -> bool:
        """Whether it is built as a dense LU that is factored."""
        return isinstance(self.solver, DenseLU) and self.solver.factored

    def build(self):
        """The solver of the antisymmetric system (built now if not yet)."""
        if self.solver is None:
            A = self._rows.complete()
            t0 = time.perf_counter()
            self.solver = make_solver(_anti_system(A, self._mirror), self.method, in_place=True, near=self.near,
                                      layout=self.layout)
            self.near = None
            timings = self._rows.timings
            timings["factor"] = timings.get("factor", 0.0) + time.perf_counter() - t0
        return self.solver

    def factor(self) -> _DeferredHalf:
        """Build and factor now (a dense LU; other solvers as they are); returns self."""
        _factored(self.build())
        return self

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A_anti^-1 b`` for (m,) or (m, k): zeros without building it when ``b`` is zero."""
        if self.solver is None and not np.any(b):
            return np.zeros(np.shape(b))
        return self.build().solve(b)


def _live_columns(solver, b: np.ndarray) -> np.ndarray:
    """``solver.solve(b)`` with the zero columns of ``b`` (m, k) left out (their answer is zero).

    The symmetric or antisymmetric part of a right-hand side is zero where the side is mirror-symmetric or
    antisymmetric: the modes of a ROM in its symmetric / antisymmetric basis make half the columns of each
    part zero, so each half system solves half of them (the exact ROM of OpenAeroStruct's CRM wing: 360 of 720
    columns a solve, 0.09 s instead of 0.23 s of LU solves in its set-up; session 13). A half system with no
    live column is not built (a deferred antisymmetric one stays so). Above the iterative crossover the
    GMRES solver's rent-or-buy choice (:meth:`~trimopt.aero.vlm.solvers.BlockJacobiGMRES.solve`) counts the
    live columns only: a system its zero columns used to push into a factorisation may stay on GMRES (the
    answers then agree within GMRES's 1e-12 tolerance, not bit for bit).
    """
    if b.ndim != 2 or b.shape[1] < 2:
        return solver.solve(b)
    live = np.flatnonzero(np.any(b != 0.0, axis=0))
    if live.size == b.shape[1]:
        return solver.solve(b)
    out = np.zeros(b.shape)
    if live.size:
        out[:, live] = solver.solve(np.ascontiguousarray(b[:, live]))
    return out


def _sym_system(A: np.ndarray, mir) -> np.ndarray:
    """The symmetric system ``A_pp + A_pq`` (n_p, n_p) of the rows ``A`` (n_r, n) (as :func:`_half_systems`,
    without the antisymmetric one; only the pair rows and columns are read)."""
    P = A[: mir.pair.size]
    A_sym = np.take(P, mir.pair, axis=1)
    A_sym += np.take(P, mir.image, axis=1)
    return A_sym


def _anti_system(A: np.ndarray, mir) -> np.ndarray:
    """The antisymmetric system ``[A_pp − A_pq, A_ps]`` (n_r, n_p + n_s) of the rows ``A`` (n_r, n) (as
    :func:`_half_systems`, without the symmetric one)."""
    A_anti = np.empty((A.shape[0], mir.pair.size + mir.self_.size))
    buf = np.empty((min(FOLD_ROWS, A.shape[0]), mir.pair.size))
    for i0 in range(0, A.shape[0], FOLD_ROWS):  # blocks of rows (not a loop over panels)
        _fold_rows(A[i0:i0 + FOLD_ROWS], i0, mir, None, A_anti, buf)
    return A_anti


def _nearby_lu(previous: VLMSystem | None, mach: float, rows: np.ndarray, mirror) -> tuple:
    """The dense LUs of ``previous`` (per system: ``(sym, anti)`` with symmetry) for a new state of its lattice
    to refine with (:class:`~trimopt.aero.vlm.solvers.RefinedLU`); Nones where there is none."""
    if previous is None or previous.mach != mach or not np.array_equal(previous.rows, rows) \
            or (previous.mirror is None) != (mirror is None):
        return (None, None)
    pm = previous.mirror  # not None with a mirror (checked above)
    if mirror is not None and pm is not None and not (np.array_equal(pm.pair, mirror.pair)
                                                      and np.array_equal(pm.self_, mirror.self_)):
        return (None, None)
    solvers = (previous.lu, None) if mirror is None else tuple(
        s.near if isinstance(s, _DeferredHalf) and s.solver is None else _built(s) for s in previous.lu)
    return tuple(s if isinstance(s, DenseLU) else s.lu if isinstance(s, RefinedLU) else None for s in solvers)


def _pair_rows(lattice: Lattice, mach: float, mir: _Mirror, kept, previous: VLMSystem | None) -> tuple:
    """The influence rows (n_r, n) of a mirror-symmetric lattice with panels in its plane of symmetry, evaluated
    for the defined halves' rows against the mirrored surfaces only (the rest: :class:`_DeferredRows`), and the
    share copied from ``previous`` (``kept``: :func:`_kept_influence`, of which the part in these rows and
    columns is used)."""
    n, n_p, n_r = lattice.n_panels, mir.pair.size, mir.pair.size + mir.self_.size
    own = _mirrored_blocks(lattice)
    A = np.empty((1, n_r, n))
    pairs = A[:, :n_p]
    fixed_r = np.zeros(n_p, dtype=bool) if kept is None else kept[0][:n_p]
    fixed_b = [] if kept is None else [k for k in kept[1] if k in own]
    if not fixed_b or not fixed_r.any():
        _normalwash_rows(lattice, mir.pair, mach, out=pairs, blocks=own)
        return A[0], 0.0
    old_rows = cast(np.ndarray, cast(VLMSystem, previous).rows_A)  # kept: previous and its pair rows exist
    copied = _rows_keeping(lattice, mach, mir.pair, pairs, fixed_r, fixed_b, old_rows, blocks=own)
    return A[0], copied / (n_r * n)


def _rows_keeping(lattice: Lattice, mach: float, rows: np.ndarray, out: np.ndarray, fixed_r: np.ndarray,
                  fixed_b: list, old_rows: np.ndarray, blocks=None) -> int:
    """The influence rows of ``rows`` into ``out`` (1, m, n): the entries of the unmoved rows ``fixed_r`` ((m,)
    bool) against the unmoved surface blocks ``fixed_b`` copied from ``old_rows`` (an earlier system's rows, in
    the same order), the others evaluated (against the blocks ``blocks`` only; None: all). Returns the number of
    entries copied."""
    topology = wake_topology(lattice)
    idx = np.arange(lattice.n_panels)
    cols = np.concatenate([idx[topology[k].panels] for k in fixed_b])
    still = np.flatnonzero(fixed_r)
    out[0, still[:, None], cols] = old_rows[still[:, None], cols]
    _normalwash_rows(lattice, rows, mach, known=(out, fixed_r, fixed_b), blocks=blocks)
    return still.size * cols.size


def build_system(lattice: Lattice, mach: float = 0.0, symmetry: bool = True, solver: str = "auto",
                 previous: VLMSystem | None = None) -> VLMSystem:
    """Build and factor (or precondition) the influence matrix and build the Trefftz matrix.

    The midpoint velocities :attr:`VLMSystem.W_mid_perp` are built on first use.
    ``symmetry=False`` ignores a mirror symmetry of the lattice (full rows, one system).
    ``solver``: ``"auto"`` (dense LU up to :data:`~trimopt.aero.vlm.solvers.DIRECT_LIMIT` unknowns per
    system, block-Jacobi GMRES beyond), ``"lu"`` or ``"gmres"``.
    ``previous``: the system of an earlier state of this lattice (a coupling loop's last iterate); the
    influence of its surfaces that did not move on its rows that did not move is copied from it instead of
    evaluated (:func:`_kept_influence`; the same numbers): :attr:`VLMSystem.kept_fraction` says how much;
    and its dense LUs serve as the starting point of iterative refinement instead of a new factorisation
    (:class:`~trimopt.aero.vlm.solvers.RefinedLU`: the same solutions to ~1e-14).
    """
    m = _check_mach(mach)
    t0 = time.perf_counter()
    n = lattice.n_panels
    kept_fraction = 0.0
    kept = None
    deferred = None
    halves = None
    timings: dict[str, float] = {}
    mir = mirror_map(lattice) if symmetry else None
    check_budget(lattice, n if mir is None else len(mir.rows), solver)  # before allocating
    core = has_core_pairs(lattice)
    rows = np.arange(n) if mir is None else mir.rows
    kept = _kept_influence(previous, lattice, m, rows)
    folded = (mir is not None and kept is None and not core and rows.size > FOLD_DIRECT_ROWS
              and bool(np.all(lattice.sheds_wake)))
    # panels in the plane of symmetry (fins): their rows and columns wait for the antisymmetric system
    defer = (mir is not None and not folded and not core and bool(np.all(lattice.sheds_wake))
             and mir.self_.size > 0 and mir.pair.size > 0)
    A: Any  # (n_r, n) normal-wash rows; None when folded (never with no-wake strips or vortex cores)
    if folded:
        A = None
        halves = _folded_influence(lattice, m, mir)
    elif defer:
        A, kept_fraction = _pair_rows(lattice, m, cast(_Mirror, mir), kept, previous)
        deferred = _DeferredRows(lattice, m, rows, cast(_Mirror, mir).pair.size, A, timings)
    elif kept is None:
        A = _normalwash_rows(lattice, rows, m)
    else:
        A = np.empty((1, rows.size, n))
        old_rows = cast(np.ndarray, cast(VLMSystem, previous).rows_A)  # kept: previous and its rows exist
        kept_fraction = _rows_keeping(lattice, m, rows, A, kept[0], kept[1], old_rows) / (rows.size * n)
        A = A[0]
    if core:  # AVL's finite vortex core between COMPONENTs
        A += core_correction(lattice.control_g[rows], lattice.component[rows], lattice, m,
                             directions_g=lattice.normal_g[rows, None, :])[0]
    constrained = None
    if not np.all(lattice.sheds_wake):
        # AVL's NOWAKE: the trailing-edge panel of each no-wake strip carries sum(Gamma_strip) = 0 instead of
        # flow tangency, so the strip sheds no net trailing vorticity
        last = np.zeros(n, dtype=bool)
        last[:-1] = lattice.strip_index[1:] != lattice.strip_index[:-1]
        last[-1] = True
        constrained = np.flatnonzero(last & ~lattice.sheds_wake)
        where = {int(r): k for k, r in enumerate(rows)}
        for i in constrained:
            if int(i) in where:
                A[where[int(i)]] = (lattice.strip_index == lattice.strip_index[i]).astype(float)
    t1 = time.perf_counter()
    basis = _perp_basis(lattice.vortex_b_g - lattice.vortex_a_g)
    if mir is not None:
        basis[mir.image] = basis[mir.pair] * _REFLECT
    store: dict[str, Any] = {}
    if kept is not None:  # the midpoints that did not move (their stored field comes along when it is the same)
        _, fixed_b, moved_b, cols = kept
        prev = cast(VLMSystem, previous)  # kept: there is a previous system
        old, old_basis = prev.lattice, prev.mid_basis_g
        mid_r = np.all(lattice.mid_g[rows] == old.mid_g[rows], axis=1) \
            & np.all((basis[rows] == old_basis[rows]).reshape(rows.size, -1), axis=1)
        before = prev._store.get("kept_mid")
        same = before is not None and np.array_equal(before["rows"], mid_r) and before["fixed"] == fixed_b
        store["kept_mid"] = {"rows": mid_r, "fixed": fixed_b, "moved": moved_b, "columns": cols,
                             "field": before.get("field") if before is not None and same else None}
    if core:
        store["core_mid_perp"] = core_correction(lattice.mid_g[rows], lattice.component[rows], lattice, m,
                                                 directions_g=basis[rows])
    M = trefftz_matrix(lattice)
    if core:
        M = M + core_trefftz_correction(lattice)
    t2 = time.perf_counter()
    near = _nearby_lu(previous, m, rows, mir)
    with blas_beside_the_pool():  # (the LU's BLAS threads would spin beside the pool's next pass)
        lu = _solvers(lattice, A, mir, solver, near, deferred, halves)
    if deferred is not None:
        store["deferred"] = deferred
    t3 = time.perf_counter()
    timings.update(influence=t1 - t0, trefftz=t2 - t1, factor=t3 - t2)
    return VLMSystem(
        lattice=lattice, mach=m, mirror=mir, rows=rows, rows_A=A, lu=lu, mid_basis_g=basis,
        M_trefftz=M, timings=timings, kept_fraction=float(kept_fraction),
        _store=store, constrained=constrained,
    )


def _solvers(lattice: Lattice, A, mir, solver: str, near: tuple, deferred, halves):
    """The solver of ``A`` (n_r, n) or, with the mirror ``mir``, the pair of half-system solvers (the symmetric
    one factored now; ``halves``: the folded pair where ``A`` is None; ``deferred``: the rows the antisymmetric
    one waits for)."""
    lu: Any
    rows = np.arange(lattice.n_panels) if mir is None else mir.rows
    strip = lattice.strip_index  # the GMRES preconditioner's blocks and aggregates follow the strips
    if mir is None:
        lu = _factored(make_solver(A, solver, near=near[0], layout=strip[rows]))
    else:
        # the symmetric system now (every load case has a symmetric part), the antisymmetric one on its first
        # right-hand side that is not zero (symmetric flight has none: it is then never factored)
        near_anti, layout_anti = near[1], strip[mir.rows]
        if deferred is not None:
            A_sym = _sym_system(cast(np.ndarray, A), mir)
            anti: Any = _DeferredHalf(deferred, mir, solver, near_anti, layout_anti)
        else:
            A_sym, A_anti = halves if A is None else _half_systems(A, mir)
            anti = make_solver(A_anti, solver, in_place=True, near=near_anti, layout=layout_anti)
        lu_sym = _factored(make_solver(A_sym, solver, in_place=True, near=near[0], layout=strip[mir.pair])) \
            if A_sym is not None else None
        lu = (lu_sym, anti)
    return lu
