"""The walk of a chunk: the same starts as the continuation predicts from the same solved points, wherever
it runs (pickled to a worker or in the driver), resumed points taken in at their place."""

import pickle

import numpy as np
import pytest

from trimopt.study.continuation import predict_start
from trimopt.study.tasks import ChunkWalk, PointTask, solved_inputs, solved_slopes

#: A line of 6 points along x0 at x1 = 0.5 (point indices 10..15), solved in that order.
ORDER = [12, 10, 15, 11, 14, 13]
X_ALL = np.zeros((20, 2))
X_ALL[10:16, 0] = np.linspace(0.0, 1.0, 6)
X_ALL[10:16, 1] = 0.5
SPANS = (("mach", True, 0.3), ("altitude", True, 4000.0))


def truth(i):
    """A smooth 'trim' along the line and its sensitivities per parameter (d/dvalue)."""
    s = X_ALL[i, 0]
    z = {"alpha": 0.02 + 0.05 * s ** 2, "eta": -0.01 * s}
    sens = {"mach": {"alpha": 0.1 * s / 0.3, "eta": -0.01 / 0.3}}
    return z, sens


def outcome(i, success=True):
    z, sens = truth(i)
    return {"success": success, "result": {"inputs": dict(z, V=200.0), "trim_inputs": ["alpha", "eta"]},
            "sensitivity": sens}


def walk(done=(), warm=True, predictor="hermite"):
    order = sorted(ORDER, key=lambda p: X_ALL[p, 0])  # along the line
    todo = {i: PointTask(point=i, case="c.toml", overrides={"condition.mach": float(i)}, chunk=3)
            for i in order if i not in done}
    kept = {i: (solved_inputs(outcome(i)), solved_slopes(SPANS, outcome(i))) for i in done}
    return ChunkWalk(chunk=3, order=order, x=X_ALL[order], todo=todo, done=kept, warm=warm, predictor=predictor,
                     spans=SPANS)


def reference_walk(done=(), predictor="hermite", fail=()):
    """The starts the continuation gives with global point indices (the driver's old bookkeeping)."""
    order = sorted(ORDER, key=lambda p: X_ALL[p, 0])
    solved, slopes, out = [], {}, {}
    for i in order:
        if i not in done:
            z0, src, start = predict_start(X_ALL, i, solved, predictor, slopes)
            out[i] = (z0, src, start)
        rec = outcome(i, success=i not in fail)
        if solved_inputs(rec) is not None:
            solved.append((i, solved_inputs(rec)))
            slopes[i] = solved_slopes(SPANS, rec)
    return out


@pytest.mark.parametrize("predictor", ["nearest", "secant", "quadratic", "tangent", "hermite"])
@pytest.mark.parametrize("done", [(), (11,), (10, 13)])
def test_walk_gives_the_continuations_starts(predictor, done):
    ref = reference_walk(done, predictor, fail=(12,))
    w = walk(done, predictor=predictor)
    got = {}
    while (task := w.next_task()) is not None:
        got[task.point] = task
        w.keep(task.point, outcome(task.point, success=task.point != 12))
    assert list(got) == list(ref)  # the points not done, in order
    for i, (z0, src, start) in ref.items():
        assert got[i].start == start and got[i].warm_from == src
        assert got[i].z0 == z0  # bit for bit
        assert (got[i].point, got[i].chunk, got[i].overrides) == (i, 3, {"condition.mach": float(i)})
    assert w.in_flight == 0 and w.remaining() == []
    assert predictor in {t.start for t in got.values()}  # the predictor itself made some start


def test_walk_survives_pickling_midway():
    """A walk sent to a worker after some of its points are solved goes on exactly as the original."""
    a = walk()
    for _ in range(3):
        t = a.next_task()
        a.keep(t.point, outcome(t.point))
    b = pickle.loads(pickle.dumps(a))
    assert [t.point for t in b.remaining()] == [t.point for t in a.remaining()]
    while (ta := a.next_task()) is not None:
        tb = b.next_task()
        assert ta == tb
        a.keep(ta.point, outcome(ta.point))
        b.keep(tb.point, outcome(tb.point))
    assert b.next_task() is None


def test_cold_walk_hands_out_its_tasks_unchanged_and_counts_them():
    w = walk(done=(13,), warm=False)
    first, second = w.next_task(), w.next_task()
    assert (first.point, second.point) == (10, 11)
    assert (first.z0, first.start, first.warm_from) == (None, "cold", ())
    assert first is w.todo[first.point] and w.in_flight == 2
    assert [t.point for t in w.remaining()] == [12, 14, 15]  # 10 and 11 taken, 13 done
    w.keep(first.point, outcome(first.point))
    assert w.in_flight == 1


def test_failed_points_and_points_without_sensitivities_are_no_slopes():
    assert solved_inputs(outcome(10, success=False)) is None
    assert solved_slopes(SPANS, outcome(10, success=False)) is None
    rec = outcome(11)
    assert solved_inputs(rec) == truth(11)[0]  # the trim inputs only (not V)
    sl = solved_slopes(SPANS, rec)
    assert sl["alpha"][0] == pytest.approx(truth(11)[1]["mach"]["alpha"] * 0.3) and np.isnan(sl["alpha"][1])
    assert solved_slopes(SPANS, dict(rec, sensitivity=None)) is None
