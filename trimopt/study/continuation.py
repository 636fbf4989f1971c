"""Continuation: order the sweep points so neighbours are solved first, and predict warm starts.

Points live in a *normalised parameter space*: a numeric parameter maps its values onto [0, 1] by its
range, a non-numeric one (strings, booleans, lists) maps the position of the value in its list onto
[0, 1]. A grid is walked as a snake (boustrophedon): lines along one dimension, every other line reversed,
so each point after the first is one grid step from its predecessor. The walk is cut into contiguous
*chunks* (whole lines when there are enough; lines along which every step needs a case of its own,
such as the Mach number of a symbolic VLM, are cut across instead, so that each chunk has its own part
of every line), solved in parallel; inside a chunk the points run in
order and each starts from the nearest converged point solved before it in the same chunk, extrapolated
along the grid line through it (:func:`predict_start`). A chunk's first point starts cold.

Predictors (``z_j`` the nearest converged point, ``k, l`` the converged points behind it on the line
through the target; ``z'`` the sensitivity ``dz/dx = −J⁻¹ ∂q/∂x`` of a converged point, computed by the
worker from the exact Jacobian and a finite difference of the residual in the swept value):

* ``nearest``   — ``z_j``;
* ``secant``    — linear through ``z_j, z_k``;
* ``quadratic`` — the parabola through ``z_j, z_k, z_l``;
* ``tangent``   — ``z_j + z'_j Δx`` (first-order continuation);
* ``hermite``   — the Hermite polynomial through values and sensitivities of up to three points on the
  line (degree ≤ 5); the default. Each falls back to the best lower-order fit the solved points allow.

The plan depends only on the sweep and the number of chunks, never on timing, so a resumed or a
differently scheduled run (local processes, Dask) warm-starts every point from the same neighbour and
gives the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

from trimopt.study.sweep import Point, SweepSpec

#: Largest extrapolation ratio |x − x_j| / |x_j − x_k| the secant predictor accepts.
MAX_SECANT_RATIO = 1.5
#: Points of a line fit lie at most this many target distances |x − x_j| behind z_j.
MAX_FIT_REACH = 4.0
#: Most points a quadratic / Hermite fit uses.
FIT_POINTS = 3
#: Predictors that need the sensitivities of the converged points.
SLOPE_PREDICTORS = ("tangent", "hermite")
_COLLINEAR = 1e-9
_TIE = 1e-9


def normalised_coordinates(spec: SweepSpec, points: list[Point]) -> np.ndarray:
    """Coordinates of the points in normalised parameter space.

    Returns
    -------
    numpy.ndarray, shape (n_points, n_parameters)
        Each column in [0, 1] (0 for a parameter with a single distinct value).
    """
    x = np.zeros((len(points), len(spec.parameters)))
    for j, par in enumerate(spec.parameters):
        if par.numeric:
            col = np.array([float(pt.values[par.name]) for pt in points])
        else:
            distinct = []
            for v in par.values:
                if v not in distinct:
                    distinct.append(v)
            col = np.array([float(distinct.index(pt.values[par.name])) for pt in points])
        span = col.max() - col.min() if len(col) else 0.0
        x[:, j] = (col - col.min()) / span if span > 0 else 0.0
    return x


def snake(shape: tuple) -> list[tuple]:
    """Boustrophedon walk over a grid of ``shape`` (last dimension fastest).

    Consecutive multi-indices differ by one step in exactly one dimension.
    """
    if len(shape) == 1:
        return [(i,) for i in range(shape[0])]
    sub = snake(shape[1:])
    out: list[tuple] = []
    for i in range(shape[0]):
        out.extend((i,) + s for s in (sub if i % 2 == 0 else sub[::-1]))
    return out


def line_dimension(spec: SweepSpec, along: str | None = None) -> int:
    """Index of the parameter whose grid lines are walked: ``along`` (default ``continuation.along``),
    else the longest dimension (ties: the first)."""
    along = along if along is not None else spec.continuation.along
    if along is not None:
        return [p.name for p in spec.parameters].index(along)
    return int(np.argmax(spec.shape))


def grid_order(spec: SweepSpec, points: list[Point], along: str | None = None) -> tuple[list[int], int]:
    """Snake order of a grid sweep with lines along parameter ``along`` (default: the longest).

    Returns
    -------
    order : list of int
        Point indices in solve order.
    line_length : int
        Number of points per line.
    """
    shape = spec.shape
    fast = line_dimension(spec, along)
    dims = [d for d in range(len(shape)) if d != fast] + [fast]
    by_index = {pt.grid_index: pt.index for pt in points}
    order = []
    for idx in snake(tuple(shape[d] for d in dims)):
        full = [0] * len(shape)
        for d, i in zip(dims, idx):
            full[d] = i
        order.append(by_index[tuple(full)])
    return order, shape[fast]


def nearest_neighbour_order(x: np.ndarray) -> list[int]:
    """Greedy chain from point 0, each step to the nearest unvisited point (ties: lowest index)."""
    n = len(x)
    if n == 0:
        return []
    order, left = [0], list(range(1, n))
    while left:
        d = np.linalg.norm(x[left] - x[order[-1]], axis=1)
        order.append(left.pop(int(np.argmin(d))))
    return order


def split(order: list[int], n_chunks: int, line_length: int = 1) -> list[list[int]]:
    """Cut a walk into ``n_chunks`` contiguous pieces of nearly equal size, at line boundaries if possible."""
    n_chunks = max(1, min(n_chunks, len(order)))
    n_lines = len(order) // line_length if line_length > 1 and len(order) % line_length == 0 else 0
    if n_lines >= n_chunks:
        lines = [order[i * line_length:(i + 1) * line_length] for i in range(n_lines)]
        groups = np.array_split(np.arange(n_lines), n_chunks)
        return [[p for li in g for p in lines[li]] for g in groups]
    return [list(map(int, piece)) for piece in np.array_split(np.array(order, dtype=int), n_chunks)]


def split_across(order: list[int], position: dict, n_chunks: int, line_length: int) -> list[list[int]]:
    """Cut every line of a walk into ``n_chunks`` pieces by position along the line, chunk ``c`` taking
    piece ``c`` of every line in walk order (a snake of the pieces: each step one grid step).

    Parameters
    ----------
    order : list of int
        Point indices in solve order (whole lines of ``line_length``).
    position : dict
        Point index -> its index along the line (0 … ``line_length`` − 1), whatever the walking direction.
    n_chunks : int
        At most ``line_length``.
    """
    pieces = np.array_split(np.arange(line_length), n_chunks)
    chunk_of = {int(i): c for c, piece in enumerate(pieces) for i in piece}
    chunks: list[list[int]] = [[] for _ in pieces]
    for p in order:
        chunks[chunk_of[position[p]]].append(p)
    return chunks


def plan(spec: SweepSpec, points: list[Point], n_chunks: int = 1, cut_lines: bool = False) -> list[list[int]]:
    """Chunks of point indices in solve order (see the module docstring).

    Parameters
    ----------
    spec : SweepSpec
    points : list of Point
        ``spec.points()``.
    n_chunks : int
        Number of contiguous pieces to solve in parallel.
    cut_lines : bool
        Cut the grid lines across (:func:`split_across`) instead of grouping whole lines, when there are
        at least as many points on a line as chunks: for lines along which every step needs a case of its
        own (:func:`trimopt.study.reuse.lines_change_case`), so that each chunk needs the cases of its own
        part of the line only. One line, or a list sweep, is cut into contiguous pieces either way.

    Returns
    -------
    list of list of int
        Every point index exactly once.
    """
    if spec.mode == "grid":
        order, line = grid_order(spec, points, spec.continuation.along)
        if cut_lines and 1 < n_chunks <= line:
            fast = line_dimension(spec)
            return split_across(order, {pt.index: pt.grid_index[fast] for pt in points}, n_chunks, line)
    else:
        order, line = nearest_neighbour_order(normalised_coordinates(spec, points)), 1
    return split(order, n_chunks, line)


def predict(x: np.ndarray, target: int, solved: list[tuple[int, dict]], predictor: str = "secant",
            slopes: dict | None = None) -> tuple[dict | None, tuple]:
    """Warm start for point ``target`` from converged points solved before it in its chunk.

    Parameters
    ----------
    x : numpy.ndarray, shape (n_points, n_parameters)
        Normalised coordinates.
    target : int
        Point index to start.
    solved : list of (int, dict)
        ``(point index, trim inputs by name [SI])`` of the converged points, in solve order.
    predictor : {"nearest", "secant", "quadratic", "tangent", "hermite"}
        ``nearest``: the inputs of the nearest converged point j (ties: the latest solved).
        ``secant``: if a converged point k lies on the line through j and the target, behind j, use
        ``z_j + t (z_j − z_k)`` with ``t = |x − x_j| / |x_j − x_k|`` ≤ :data:`MAX_SECANT_RATIO`.
        The others: see the module docstring.
    slopes : dict, optional
        Point index -> ``{input name: dz/dx}`` (arrays over the parameters, NaN where unknown), for
        ``tangent`` and ``hermite``.

    Returns
    -------
    z0 : dict or None
        Predicted trim inputs by name, None for a cold start.
    sources : tuple of int
        The point indices used (``()``, ``(j,)``, ``(j, k)`` …, nearest first).
    """
    z0, sources, _ = predict_start(x, target, solved, predictor, slopes)
    return z0, sources


def predict_start(x: np.ndarray, target: int, solved: list[tuple[int, dict]], predictor: str = "secant",
                  slopes: dict | None = None) -> tuple[dict | None, tuple, str]:
    """:func:`predict` and the label of what it did: ``"cold"``, ``"nearest"``, ``"secant"``,
    ``"quadratic"``, ``"tangent"`` or ``"hermite"`` (a fallback is labelled by the fit it made)."""
    if not solved:
        return None, (), "cold"
    xt = x[target]
    order = np.array([idx for idx, _ in solved])
    dist = np.linalg.norm(x[order] - xt, axis=1)
    # ties (to round-off of the coordinates): the latest solved
    near = int(np.flatnonzero(dist <= dist.min() * (1.0 + _TIE))[-1])
    best_d = float(dist.min())
    j, zj = solved[near]
    if predictor == "nearest" or best_d == 0.0:
        return dict(zj), (j,), "nearest"
    if predictor == "secant":
        return _secant(x, xt, j, zj, best_d, solved, order)
    line = _line_points(x, xt, j, zj, best_d, solved, order, 1 if predictor == "tangent" else FIT_POINTS)
    if predictor == "quadratic":
        line = line[:FIT_POINTS]
        use_slopes = False
    else:
        use_slopes = True
    fit = _line_fit(x, xt, line, slopes if use_slopes else None)
    if fit is None:
        return _secant(x, xt, j, zj, best_d, solved, order)
    return fit


def _secant(x, xt, j, zj, best_d, solved, order):
    """Linear through ``z_j`` and the nearest solved point behind it on the line (``order``: the solved
    points' indices)."""
    ahead = xt - x[j]
    back = x[j] - x[order]
    nb = np.linalg.norm(back, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos = (back * ahead).sum(axis=1) / (nb * best_d)
    ok = np.flatnonzero((order != j) & (nb > 0.0) & (cos > 1.0 - _COLLINEAR))
    if ok.size == 0:
        return dict(zj), (j,), "nearest"
    pick = int(ok[np.argmin(nb[ok])])  # the nearest one behind (the first of equals)
    partner_d = float(nb[pick])
    if best_d / partner_d > MAX_SECANT_RATIO:
        return dict(zj), (j,), "nearest"
    k, zk = solved[pick]
    t = best_d / partner_d
    return {n: zj[n] + t * (zj[n] - zk[n]) for n in zj if n in zk}, (j, k), "secant"


def _line_points(x, xt, j, zj, best_d, solved, order, n_max):
    """``[(s, index, z)]``: j at s = 0 and up to ``n_max − 1`` solved points behind it on the line through
    the target (target at s = 1), nearest first; the first one behind obeys :data:`MAX_SECANT_RATIO`."""
    unit = (xt - x[j]) / best_d
    back = x[order] - x[j]
    nb = np.linalg.norm(back, axis=1)
    keep = np.flatnonzero((order != j) & (nb > 0.0) & ((back * unit).sum(axis=1) <= -(1.0 - _COLLINEAR) * nb)
                          & (nb / best_d <= MAX_FIT_REACH))
    keep = keep[np.argsort(nb[keep], kind="stable")]  # nearest behind first
    behind = [(-float(nb[r]) / best_d, solved[r][0], solved[r][1]) for r in keep]
    if behind and -behind[0][0] < 1.0 / MAX_SECANT_RATIO:
        behind = []
    return [(0.0, j, zj)] + behind[:max(0, n_max - 1)]


def _solve_small(A, B) -> list | None:
    """``A⁻¹ B`` of a small square system (≤ 6 rows here) by Gaussian elimination with partial pivoting, as
    lists of rows; None when singular.

    No BLAS or LAPACK here (nor in the distances above): OpenBLAS's ``dgesv`` rounds differently with one and
    with two threads (4e-16 on a 6 × 6), and a degree-5 Hermite extrapolation magnifies that to 1e-10 of the
    predicted start, so a sweep driven with other BLAS threads would warm-start its points from other values.
    Plain floats, not NumPy: half the time on these sizes (39 against 84 µs on a 6 × 6 with 4 right-hand
    sides; the same numbers bit for bit as the row operations in NumPy it replaces).
    """
    A = [[float(v) for v in row] for row in A]
    B = [[float(v) for v in row] for row in B]
    n = len(A)
    scale = max((abs(v) for row in A for v in row), default=0.0)
    for k in range(n):
        column = [abs(A[i][k]) for i in range(k, n)]
        piv = k + column.index(max(column))  # the first of equals
        if not abs(A[piv][k]) > 1e-14 * scale:
            return None
        if piv != k:
            A[k], A[piv] = A[piv], A[k]
            B[k], B[piv] = B[piv], B[k]
        row_k, rhs_k, a_kk = A[k], B[k], A[k][k]
        for i in range(k + 1, n):
            row_i, rhs_i = A[i], B[i]
            f = row_i[k] / a_kk
            for j in range(k, n):
                row_i[j] -= f * row_k[j]
            for c in range(len(rhs_i)):
                rhs_i[c] -= f * rhs_k[c]
    X: list = [None] * n
    for k in range(n - 1, -1, -1):
        row_k = A[k]
        out = []
        for c in range(len(B[k])):
            acc = 0.0
            if k + 1 < n:  # summed in order from the first term (as NumPy's sum over rows)
                acc = row_k[k + 1] * X[k + 1][c]
                for j in range(k + 2, n):
                    acc += row_k[j] * X[j][c]
            out.append((B[k][c] - acc) / row_k[k])
        X[k] = out
    return X


def _line_fit(x, xt, line, slopes):
    """Polynomial in s through the values (and, with ``slopes``, the sensitivities) of ``line``, at s = 1."""
    j = line[0][1]
    names = [n for n in line[0][2] if all(n in z for _, _, z in line)]
    if not names:
        return None
    direction = xt - x[j]  # d x / d s
    rows, rhs = [], []
    n_slopes = 0
    for s, idx, z in line:
        rows.append(("value", s))
        rhs.append([float(z[n]) for n in names])
        sl = (slopes or {}).get(idx)
        if sl is None:
            continue
        moving = direction != 0  # unknown (NaN) sensitivities in dimensions the line does not move are fine
        try:
            d = [float((np.asarray(sl[n], float)[moving] * direction[moving]).sum()) for n in names]
        except (KeyError, ValueError, IndexError):
            continue
        if np.all(np.isfinite(d)):
            rows.append(("slope", s))
            rhs.append(d)
            n_slopes += 1
    if slopes is not None and n_slopes == 0:
        return None  # tangent / hermite without any sensitivity: the caller falls back to the secant
    if slopes is None and len(line) < 2:
        return None
    degree = len(rows) - 1
    A = [[s ** p if kind == "value" else (p * s ** (p - 1) if p > 0 else 0.0) for p in range(degree + 1)]
         for kind, s in rows]
    coef = _solve_small(A, rhs)
    if coef is None:
        return None
    z1 = list(coef[0])  # the polynomial at s = 1: its coefficients summed in order
    for row in coef[1:]:
        z1 = [a + b for a, b in zip(z1, row)]
    if not all(math.isfinite(v) for v in z1):
        return None
    if n_slopes:
        label = "tangent" if len(line) == 1 else "hermite"
    else:
        label = {2: "secant", 3: "quadratic"}.get(len(line), "quadratic")
    return dict(zip(names, z1)), tuple(idx for _, idx, _ in line), label


__all__ = ["SLOPE_PREDICTORS", "grid_order", "line_dimension", "nearest_neighbour_order", "normalised_coordinates", "plan", "predict",
           "predict_start", "snake", "split"]
