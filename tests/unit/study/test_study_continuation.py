"""Continuation: snake order, chunking, normalised distances and the warm-start predictors."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trimopt.study.continuation import nearest_neighbour_order, predict, snake, split
from trimopt.study.sweep import Parameter, SweepSpec


def spec_for(*params, mode="grid", along=None):
    from trimopt.study.sweep import Continuation

    return SweepSpec(path=Path("s.toml"), name="s", description="", case=Path("c.toml"), solver=None,
                     jacobian=None, mode=mode, outputs=(), overrides={},
                     parameters=tuple(Parameter(n, f"condition.{n}", tuple(v)) for n, v in params),
                     continuation=Continuation(along=along))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(1, 5), min_size=1, max_size=4))
def test_snake_visits_every_cell_once_by_unit_steps(shape):
    walk = snake(tuple(shape))
    assert len(walk) == int(np.prod(shape)) and len(set(walk)) == len(walk)
    for a, b in zip(walk, walk[1:]):
        assert sum(abs(i - j) for i, j in zip(a, b)) == 1


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 60), st.integers(1, 8), st.integers(1, 6))
def test_split_is_contiguous_and_complete(n, k, line):
    order = list(range(n))
    chunks = split(order, k, line)
    assert [p for c in chunks for p in c] == order
    assert len(chunks) == min(k, n) and all(chunks)
    if line > 1 and n % line == 0 and n // line >= k:
        assert all(len(c) % line == 0 for c in chunks)  # whole lines


def test_grid_plan_walks_lines_along_the_longest_parameter():
    from trimopt.study.continuation import plan

    spec = spec_for(("altitude", [4000.0, 8000.0]), ("mach", [0.4, 0.5, 0.6]))
    chunks = plan(spec, spec.points(), 1)
    vals = [spec.points()[i].values for i in chunks[0]]
    assert [v["mach"] for v in vals] == [0.4, 0.5, 0.6, 0.6, 0.5, 0.4]
    assert [v["altitude"] for v in vals] == [4000.0] * 3 + [8000.0] * 3
    two = plan(spec, spec.points(), 2)
    assert [len(c) for c in two] == [3, 3]  # one line per chunk


def test_grid_plan_along_override():
    from trimopt.study.continuation import plan

    spec = spec_for(("altitude", [4000.0, 8000.0]), ("mach", [0.4, 0.5, 0.6]), along="altitude")
    vals = [spec.points()[i].values for i in plan(spec, spec.points(), 1)[0]]
    assert [v["altitude"] for v in vals[:4]] == [4000.0, 8000.0, 8000.0, 4000.0]


def test_list_plan_is_a_nearest_neighbour_chain():
    x = np.array([[0.0], [1.0], [0.1], [0.6]])
    assert nearest_neighbour_order(x) == [0, 2, 3, 1]


def test_normalised_coordinates_numeric_and_categorical():
    from trimopt.study.continuation import normalised_coordinates

    spec = spec_for(("route", ["rigid", "elastic"]), ("mach", [0.4, 0.6, 0.8]))
    x = normalised_coordinates(spec, spec.points())
    assert x.shape == (6, 2)
    np.testing.assert_allclose(x[:3], [[0, 0], [0, 0.5], [0, 1]])
    np.testing.assert_allclose(x[3:, 0], 1.0)


def test_predict_nearest_and_secant():
    x = np.array([[0.0], [0.25], [0.5], [1.0]])
    z = {0: {"alpha": 1.0, "thrust": 10.0}, 1: {"alpha": 2.0, "thrust": 12.0}}
    solved = [(0, z[0]), (1, z[1])]
    z0, src = predict(x, 2, solved, "nearest")
    assert src == (1,) and z0 == z[1]
    z0, src = predict(x, 2, solved, "secant")
    assert src == (1, 0) and z0 == pytest.approx({"alpha": 3.0, "thrust": 14.0})
    # too far ahead for a secant (ratio 3 > 1.5): the nearest point only
    z0, src = predict(x, 3, solved, "secant")
    assert src == (1,)
    assert predict(x, 2, [], "secant") == (None, ())


def test_secant_needs_collinear_points():
    x = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    z0, src = predict(x, 2, [(0, {"a": 0.0}), (1, {"a": 1.0})], "secant")
    assert src == (1,) and z0 == {"a": 1.0}


def test_quadratic_and_hermite_are_exact_for_polynomials():
    from trimopt.study.continuation import predict_start

    x = np.array([[0.0], [0.1], [0.2], [0.3], [0.4]])

    def f(s):
        return 1.0 + 2.0 * s - 3.0 * s**2 + 0.5 * s**3 - 4.0 * s**4 + 2.0 * s**5

    def df(s):
        return 2.0 - 6.0 * s + 1.5 * s**2 - 16.0 * s**3 + 10.0 * s**4

    solved = [(i, {"a": f(x[i, 0]), "b": x[i, 0] ** 2}) for i in range(4)]
    slopes = {i: {"a": np.array([df(x[i, 0])]), "b": np.array([2 * x[i, 0]])} for i in range(4)}
    z0, src, label = predict_start(x, 4, solved, "quadratic")
    assert label == "quadratic" and src == (3, 2, 1) and z0["b"] == pytest.approx(0.16)
    z0, src, label = predict_start(x, 4, solved, "hermite", slopes)
    assert label == "hermite" and src == (3, 2, 1)  # three points, values and slopes: degree 5
    assert z0["a"] == pytest.approx(f(0.4), rel=1e-10) and z0["b"] == pytest.approx(0.16)
    z0, src, label = predict_start(x, 4, solved, "tangent", slopes)
    assert label == "tangent" and src == (3,)
    assert z0["a"] == pytest.approx(f(0.3) + 0.1 * df(0.3))
    # no sensitivities: the value fits (secant here), never worse than before
    z0, src, label = predict_start(x, 4, solved, "hermite", {})
    assert label == "secant" and src == (3, 2)
    assert predict_start(x, 4, [], "hermite", slopes) == (None, (), "cold")


def test_hermite_along_a_line_of_a_grid():
    """Unknown sensitivities across the line do not matter; a point off the line is not used."""
    from trimopt.study.continuation import predict_start

    x = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 0.5], [0.5, 0.5], [1.0, 1.0]])
    solved = [(0, {"a": 0.0}), (1, {"a": 0.25}), (2, {"a": 1.0}), (3, {"a": 1.5})]
    slopes = {i: {"a": np.array([2 * x[i, 0], np.nan])} for i in range(4)}
    z0, src, label = predict_start(x, 4, solved, "hermite", slopes)  # tie 1/3: the latest, along dimension 0
    assert src == (3,) and label == "tangent" and z0["a"] == pytest.approx(1.5 - 0.5 * 2.0)
    z0, src, label = predict_start(x, 5, solved, "hermite", slopes)  # along dimension 1: no sensitivity there
    assert src == (3, 2) and label == "secant" and z0["a"] == pytest.approx(2.0)
    x2 = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.5, 0.0]])
    z0, src, label = predict_start(x2, 3, solved[:3], "hermite", slopes)
    assert label == "hermite" and z0["a"] == pytest.approx(2.25)


def test_ties_go_to_the_latest_solved_despite_round_off():
    from trimopt.study.continuation import predict_start

    x = np.array([[0.0, 0.0], [1 / 9, 0.0], [1 / 9, 1 / 9 + 1e-17], [0.0, 1 / 9 * (1 + 1e-12)]])
    solved = [(0, {"a": 0.0}), (1, {"a": 1.0}), (2, {"a": 2.0})]
    _, src, _ = predict_start(x, 3, [(1, {"a": 1.0}), (0, {"a": 0.0}), (2, {"a": 2.0})], "nearest")
    assert src == (2,)
    _, src, _ = predict_start(np.array([[0.0], [1.0 + 1e-12], [0.5]]), 2, [(0, {"a": 0.0}), (1, {"a": 1.0})],
                              "nearest")
    assert src == (1,)
    del solved


def test_small_solve_matches_lapack_and_refuses_singular():
    from trimopt.study.continuation import _solve_small

    rng = np.random.default_rng(3)
    for n in range(1, 7):
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, 3))
        np.testing.assert_allclose(_solve_small(A, B), np.linalg.solve(A, B), rtol=1e-10, atol=1e-12)
    assert _solve_small(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones((2, 1))) is None
    # a zero first pivot: solved only with row exchanges
    np.testing.assert_array_equal(_solve_small(np.array([[0.0, 1.0], [1.0, 0.0]]), np.eye(2)), [[0.0, 1.0], [1.0, 0.0]])


def _row_operations(A, B):
    """Gaussian elimination with partial pivoting as NumPy row operations (the solve the predictions used
    before plain floats): the reference the plain-float solve must equal bit for bit."""
    A, B = np.array(A, float), np.array(B, float)
    n = A.shape[0]
    scale = np.abs(A).max()
    for k in range(n):
        piv = k + int(np.argmax(np.abs(A[k:, k])))
        if not abs(A[piv, k]) > 1e-14 * scale:
            return None
        A[[k, piv]], B[[k, piv]] = A[[piv, k]], B[[piv, k]]
        f = A[k + 1:, k] / A[k, k]
        A[k + 1:, k:] -= f[:, None] * A[k, k:]
        B[k + 1:] -= f[:, None] * B[k]
    X = np.zeros_like(B)
    for k in range(n - 1, -1, -1):
        X[k] = (B[k] - (A[k, k + 1:, None] * X[k + 1:]).sum(axis=0)) / A[k, k]
    return X


def test_small_solve_equals_numpy_row_operations_bit_for_bit():
    """The plain-float solve rounds as the NumPy row operations do (same operations, same order), on random
    and on Hermite systems (values and slopes of a polynomial at points of a line) of every size used."""
    from trimopt.study.continuation import _solve_small

    rng = np.random.default_rng(11)
    for trial in range(600):
        n, m = int(rng.integers(1, 7)), int(rng.integers(1, 5))
        if trial % 2:
            s = rng.uniform(-4.0, 0.0, n)
            A = [[si ** p if r % 2 == 0 else (p * si ** (p - 1) if p else 0.0) for p in range(n)]
                 for r, si in enumerate(s)]
        else:
            A = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-3, 3)
        B = rng.normal(size=(n, m))
        want, got = _row_operations(A, B), _solve_small(A, B)
        assert (want is None) == (got is None)
        if want is not None:
            np.testing.assert_array_equal(np.array(got).view(np.int64), want.view(np.int64))


def test_prediction_uses_no_lapack(monkeypatch):
    """The Hermite start is computed without LAPACK (whose rounding depends on the number of OpenBLAS
    threads: dgesv differs by ~4e-16 on a 6 x 6 between one and two, and a degree-5 extrapolation magnifies
    that), so the sweep driver predicts the same starts under any thread limit. (Its few small vector
    products, ``@``, do not go through the names patched here; they are not threaded at these sizes.)"""
    import trimopt.study.continuation as continuation

    rng = np.random.default_rng(7)
    x = np.column_stack([np.linspace(0.0, 1.0, 40), np.zeros(40)])
    solved = [(i, {"a": float(np.sin(3 * x[i, 0])), "b": float(rng.normal())}) for i in range(39)]
    slopes = {i: {"a": np.array([3 * np.cos(3 * x[i, 0]), np.nan]), "b": np.array([rng.normal(), 0.0])}
              for i in range(39)}

    def refused(*args, **kwargs):
        raise AssertionError("LAPACK is not to be used by the predictions")

    for name in ("solve", "lstsq", "inv"):
        monkeypatch.setattr(continuation.np.linalg, name, refused)
    z0, src, label = continuation.predict_start(x, 39, solved, "hermite", slopes)
    assert label == "hermite" and src == (38, 37, 36)
    assert z0["a"] == pytest.approx(np.sin(3.0), rel=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 4), st.integers(2, 7), st.integers(2, 5))
def test_lines_cut_across_give_each_chunk_its_own_part_of_every_line(n_lines, n_line, k):
    """Chunk c takes piece c of every line: its line positions are its own, every point is in one chunk,
    and each step of its walk is one grid step (a snake of the pieces)."""
    from trimopt.study.continuation import plan

    spec = spec_for(("altitude", [1000.0 * i for i in range(n_lines)]), ("mach", [0.3 + 0.05 * i for i in range(n_line)]),
                    along="mach")
    points = spec.points()
    chunks = plan(spec, points, k, cut_lines=True)
    assert sorted(p for c in chunks for p in c) == list(range(len(points)))
    if k > n_line:  # fewer points on a line than chunks: whole lines, as without cutting
        assert chunks == plan(spec, points, k)
        return
    owned = [{points[p].grid_index[1] for p in c} for c in chunks]
    assert sum(len(o) for o in owned) == n_line and len(chunks) == k  # disjoint parts of the line
    assert all(max(o) - min(o) + 1 == len(o) for o in owned)  # contiguous
    for c in chunks:
        assert len(c) == n_lines * len({points[p].grid_index[1] for p in c})
        for a, b in zip(c, c[1:]):
            assert sum(abs(i - j) for i, j in zip(points[a].grid_index, points[b].grid_index)) == 1


def test_a_single_line_cut_across_is_cut_into_contiguous_pieces_as_before():
    from trimopt.study.continuation import plan

    spec = spec_for(("mach", [0.3, 0.4, 0.5, 0.6, 0.7]))
    assert plan(spec, spec.points(), 2, cut_lines=True) == plan(spec, spec.points(), 2) == [[0, 1, 2], [3, 4]]
