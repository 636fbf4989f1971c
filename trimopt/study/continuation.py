"""Continuation: order the sweep points so neighbours are solved first, and predict warm starts.

Points live in a *normalised parameter space*: a numeric parameter maps its values onto [0, 1] by its
range, a non-numeric one (strings, booleans, lists) maps the position of the value in its list onto
[0, 1]. A grid is walked as a snake (boustrophedon): lines along one dimension, every other line reversed,
so each point after the first is one grid step from its predecessor. The walk is cut into contiguous
*chunks* (whole lines when there are enough), solved in parallel; inside a chunk the points run in
order and each starts from the nearest converged point solved before it in the same chunk (optionally
extrapolated along a line by the secant predictor). A chunk's first point starts cold.

The plan depends only on the sweep and the number of chunks, never on timing, so a resumed or a
differently scheduled run (local processes, Dask) warm-starts every point from the same neighbour and
gives the same numbers.
"""

from __future__ import annotations

import numpy as np

from trimopt.study.sweep import Point, SweepSpec

#: Largest extrapolation ratio |x − x_j| / |x_j − x_k| the secant predictor accepts.
MAX_SECANT_RATIO = 1.5
_COLLINEAR = 1e-9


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
    out = []
    for i in range(shape[0]):
        out.extend((i,) + s for s in (sub if i % 2 == 0 else sub[::-1]))
    return out


def grid_order(spec: SweepSpec, points: list[Point], along: str | None = None) -> tuple[list[int], int]:
    """Snake order of a grid sweep with lines along parameter ``along`` (default: the longest).

    Returns
    -------
    order : list of int
        Point indices in solve order.
    line_length : int
        Number of points per line.
    """
    names = [p.name for p in spec.parameters]
    shape = spec.shape
    fast = names.index(along) if along is not None else int(np.argmax(shape))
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


def plan(spec: SweepSpec, points: list[Point], n_chunks: int = 1) -> list[list[int]]:
    """Chunks of point indices in solve order (see the module docstring).

    Parameters
    ----------
    spec : SweepSpec
    points : list of Point
        ``spec.points()``.
    n_chunks : int
        Number of contiguous pieces to solve in parallel.

    Returns
    -------
    list of list of int
        Every point index exactly once.
    """
    if spec.mode == "grid":
        order, line = grid_order(spec, points, spec.continuation.along)
    else:
        order, line = nearest_neighbour_order(normalised_coordinates(spec, points)), 1
    return split(order, n_chunks, line)


def predict(x: np.ndarray, target: int, solved: list[tuple[int, dict]], predictor: str = "secant"
            ) -> tuple[dict | None, tuple]:
    """Warm start for point ``target`` from converged points solved before it in its chunk.

    Parameters
    ----------
    x : numpy.ndarray, shape (n_points, n_parameters)
        Normalised coordinates.
    target : int
        Point index to start.
    solved : list of (int, dict)
        ``(point index, trim inputs by name [SI])`` of the converged points, in solve order.
    predictor : {"secant", "nearest"}
        ``nearest``: the inputs of the nearest converged point j (ties: the latest solved).
        ``secant``: if a converged point k lies on the line through j and the target, behind j, use
        ``z_j + t (z_j − z_k)`` with ``t = |x − x_j| / |x_j − x_k|`` ≤ :data:`MAX_SECANT_RATIO`.

    Returns
    -------
    z0 : dict or None
        Predicted trim inputs by name, None for a cold start.
    sources : tuple of int
        The point indices used (``()``, ``(j,)`` or ``(j, k)``).
    """
    if not solved:
        return None, ()
    xt = x[target]
    best, best_d = None, np.inf
    for idx, z in solved:
        d = float(np.linalg.norm(x[idx] - xt))
        if d <= best_d:
            best, best_d = (idx, z), d
    j, zj = best
    if predictor != "secant" or best_d == 0.0:
        return dict(zj), (j,)
    ahead = xt - x[j]
    partner, partner_d = None, np.inf
    for idx, z in solved:
        if idx == j:
            continue
        back = x[j] - x[idx]
        nb = float(np.linalg.norm(back))
        if nb == 0.0:
            continue
        cos = float(back @ ahead) / (nb * best_d)
        if cos > 1.0 - _COLLINEAR and nb < partner_d:
            partner, partner_d = (idx, z), nb
    if partner is None or best_d / partner_d > MAX_SECANT_RATIO:
        return dict(zj), (j,)
    k, zk = partner
    t = best_d / partner_d
    return {n: zj[n] + t * (zj[n] - zk[n]) for n in zj if n in zk}, (j, k)


__all__ = ["grid_order", "nearest_neighbour_order", "normalised_coordinates", "plan", "predict", "snake", "split"]
