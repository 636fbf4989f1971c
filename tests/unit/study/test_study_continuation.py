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
