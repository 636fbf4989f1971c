"""The worker function: warm starts by name, failures recorded instead of raised."""

from collections import deque
from pathlib import Path

import numpy as np
import pytest

from trimopt.errors import ModelError
from trimopt.study.check import CheckReply, SweepCheck
from trimopt.study.executors import PointTask, SerialExecutor, make_executor, solve_point

CASE = str(Path(__file__).resolve().parents[3] / "models" / "cases" / "linear_cruise.toml")


def test_cold_then_warm_start_by_name():
    cold = solve_point(PointTask(point=0, case=CASE, overrides={"condition.mach": 0.62}))
    assert cold["success"] and cold["start"] == "cold" and not cold["warm_start"]
    assert cold["iterations_cold"] == cold["iterations"] == cold["iterations_spent"]
    z = {n: cold["result"]["inputs"][n] for n in cold["result"]["trim_inputs"]}
    warm = solve_point(PointTask(point=0, case=CASE, overrides={"condition.mach": 0.62}, z0=dict(z, extra=1.0),
                                 start="nearest", compare_cold=True))
    assert warm["warm_start"] and warm["iterations"] == 0 and warm["iterations_cold"] == cold["iterations"]
    partial = solve_point(PointTask(point=0, case=CASE, overrides={"condition.mach": 0.62},
                                    z0={"alpha": z["alpha"]}, start="nearest"))
    assert partial["success"] and partial["warm_start"]
    unrelated = solve_point(PointTask(point=0, case=CASE, overrides={}, z0={"nothing": 1.0}, start="nearest"))
    assert unrelated["start"] == "cold"


def test_bad_overrides_are_a_failed_outcome():
    out = solve_point(PointTask(point=3, case=CASE, overrides={"condition.mach": "fast"}))
    assert not out["success"] and out["status"] == "bad_input" and out["result"] is None
    assert out["error"]["key"] == "condition.mach"


def test_make_executor_choices():
    assert isinstance(make_executor("local", 1), SerialExecutor)
    with pytest.raises(ModelError):
        make_executor("slurm", 1)
    with pytest.raises(ModelError):
        make_executor("local", 0)


def test_process_executor_equals_serial_and_keeps_chunks_on_their_worker():
    from trimopt.study.executors import ProcessExecutor

    tasks = [PointTask(point=i, case=CASE, overrides={"condition.mach": 0.5 + 0.05 * i}, chunk=i % 2)
             for i in range(4)]
    serial = [solve_point(t) for t in tasks]
    pool = ProcessExecutor(2)
    try:
        for t in tasks:
            pool.submit(t)  # two tasks queued per worker
        done = [pool.next_done() for _ in tasks]
    finally:
        pool.close()
    by_point = {t.point: out for t, out in done}
    for t, ref in zip(tasks, serial):
        assert by_point[t.point]["result"]["inputs"] == ref["result"]["inputs"]
    workers = {t.chunk: set() for t in tasks}
    for t, out in done:
        workers[t.chunk].add(out["worker"])
    assert all(len(w) == 1 for w in workers.values()) and workers[0] != workers[1]


def test_a_killed_worker_is_an_error_naming_the_point_and_the_signal():
    import os
    import signal

    from trimopt.study.executors import ProcessExecutor, WorkerLost

    pool = ProcessExecutor(2)
    try:
        pool.submit(PointTask(point=5, case=CASE, overrides={}, delay=30.0, chunk=1))
        os.kill(pool._procs[1].pid, signal.SIGKILL)
        with pytest.raises(WorkerLost, match=r"ended before point 5 was done \(killed by signal 9\)"):
            pool.next_done()
        with pytest.raises(WorkerLost, match="is gone"):
            pool.submit(PointTask(point=6, case=CASE, overrides={}, chunk=1))
    finally:
        pool.close()
    assert not any(p.is_alive() for p in pool._procs)


def _big_outcome(task):
    """A stand-in for solve_point with an outcome of a real record's size (kB)."""
    return {"point": task.point, "payload": "x" * 3000}


def test_many_tasks_for_one_worker_do_not_fill_its_pipe(monkeypatch):
    """400 tasks queued for one worker (more than its pipe holds, with kB outcomes coming back): the
    driver writes at most PIPE_TASKS at a time and gets every outcome back, in order (a blocking write
    on a full pipe would hang here; the alarm turns a hang into a failure)."""
    import signal

    import trimopt.study.executors as executors

    monkeypatch.setattr(executors, "solve_point", _big_outcome)  # forked workers inherit it
    pool = executors.ProcessExecutor(2)
    def hang(*_):
        raise TimeoutError("pipe deadlock")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(60)
    try:
        for i in range(400):
            pool.submit(PointTask(point=i, case=CASE, overrides={}, chunk=0))
            assert len(pool._owed[0]) <= executors.PIPE_TASKS
        got = [pool.next_done()[0].point for _ in range(400)]
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        pool.close()
    assert got == list(range(400))
    assert not any(p.is_alive() for p in pool._procs)


def _blas_of_the_worker(task):
    """A stand-in for solve_point: the thread counts of this process's BLAS libraries and its VLM pool."""
    import os

    from threadpoolctl import threadpool_info

    return {"blas": [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"],
            "vlm": os.environ.get("TRIMOPT_NUM_THREADS")}


@pytest.mark.parametrize("driver_limit", [None, 1])
def test_a_forked_worker_runs_its_share_of_the_cpus_and_the_driver_keeps_its_own(monkeypatch, driver_limit):
    """A worker forked under the driver's BLAS limit (no look-up of its own) runs CPUs / workers BLAS and VLM
    threads, whatever the driver runs (here also a driver limited to one inside single_threaded_blas, as a
    resumed sweep forks its workers); the driver's own BLAS threads are what they were."""
    import contextlib

    import numpy as np
    from threadpoolctl import threadpool_info

    import trimopt.study.executors as executors
    from trimopt.threads import single_threaded_blas

    np.dot(np.ones((4, 4)), np.ones((4, 4)))  # BLAS loaded
    monkeypatch.setattr(executors, "solve_point", _blas_of_the_worker)  # forked workers inherit it
    monkeypatch.setattr(executors, "available_cpus", lambda: 4)  # 2 threads a worker, even on a 1-CPU machine
    with single_threaded_blas() if driver_limit else contextlib.nullcontext():
        before = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
        pool = executors.ProcessExecutor(2)
        try:
            for i in range(2):
                pool.submit(PointTask(point=i, case=CASE, overrides={}, chunk=i))
            outs = [pool.next_done()[1] for _ in range(2)]
        finally:
            pool.close()
        assert [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"] == before
    for out in outs:
        assert out["blas"] and set(out["blas"]) == {2} and out["vlm"] == "2"


def test_the_driver_pauses_its_reads_only_while_every_cpu_has_a_busy_worker_far_from_its_end():
    """The driver lets outcomes gather in the pipes (READ_INTERVAL) only while every CPU has a busy worker, none of
    them on its last point, and no longer than until the first of them is expected to be done (its last outcome
    and its pace): the end of a chunk is read when it comes. No worker is started here."""
    import time

    import trimopt.study.executors as executors

    pool = executors.ProcessExecutor(2)
    try:
        pool._cpus = 2
        now = time.time()

        def state(*owed, pace=0.003):
            for w, n in enumerate(owed):
                pool._owed[w] = deque(PointTask(point=100 * w + i, case=CASE, overrides={}, chunk=w) for i in range(n))
                pool._stashed[w] = 0
                pool._last[w] = now
                pool._took[w] = deque([pace, 0.04, pace, pace], maxlen=executors.PACE_POINTS)  # a load among them
            pool._read_at = time.perf_counter()
            return pool._pause()

        interval = executors.READ_INTERVAL
        assert interval * 0.9 < state(50, 50) <= interval  # both far from their ends: the whole interval
        assert state(5, 50) == pytest.approx(5 * 0.003 - (time.time() - now), abs=2e-3)  # worker 0 ends first
        assert state(0, 50) == 0.0  # one worker left: a CPU of the driver's own
        assert state(1, 50) == 0.0  # on its last point
        pool._cpus = 1
        assert interval * 0.9 < state(0, 50) <= interval  # the one CPU is the busy worker's
        pool._took[1].clear()  # no outcome yet: no pace
        pool._read_at = time.perf_counter()
        assert interval * 0.9 < pool._pause() <= interval
    finally:
        for queue in pool._owed:
            queue.clear()
        pool.close()


class _SlowCheck(SweepCheck):
    """A stand-in for the sweep's check: answers after a while, with nothing checked."""

    def run(self, cache=None):
        import time

        time.sleep(0.3)
        return CheckReply(checked=None)


def _walk(chunk: int, n: int):
    from trimopt.study.tasks import ChunkWalk

    tasks = {i: PointTask(point=i, case=CASE, overrides={}, chunk=chunk) for i in range(n)}
    return ChunkWalk(chunk=chunk, order=list(tasks), x=np.zeros((n, 1)), todo=tasks, warm=False)


@pytest.mark.parametrize("fits", [True, False])
def test_the_first_walk_of_the_checking_worker_waits_behind_the_check_where_its_pipe_takes_it(monkeypatch, fits):
    """The worker that checks the sweep is written its walk behind the check (it starts on it when it has answered)
    when the pipe surely takes it, else once the check has answered; either way its points come back in order. The
    workers are forked when the held tasks are launched."""
    import trimopt.study.executors as executors

    monkeypatch.setattr(executors, "solve_point", _big_outcome)  # forked workers inherit it
    pool = executors.ProcessExecutor(2)
    try:
        if not fits:
            pool._behind = 100  # bytes: less than the walk's pickle
        elif pool._behind_check() < len(executors._pickled(_walk(1, 5))):
            pytest.skip("this platform's pipes take no walk behind the check")
        pool.hold()
        pool.submit_check(_SlowCheck(spec=None, points=(), chunk=1))
        pool.submit(_walk(1, 5))
        pool.submit(_walk(0, 3))
        assert not any(pool._started)  # held: pickled, no worker forked yet
        pool.launch()
        assert all(pool._started)
        assert bool(pool._owed[1]) == fits and bool(pool._backlog[1]) != fits  # (the check is still running)
        assert pool.check_result().checked is None
        assert len(pool._owed[1]) == 5 and not pool._backlog[1]
        got = [(t.chunk, t.point) for t, _ in (pool.next_done() for _ in range(8))]
        assert [p for c, p in got if c == 1] == list(range(5)) and [p for c, p in got if c == 0] == list(range(3))
    finally:
        pool.close()


def test_closing_with_points_running_terminates_the_workers_at_once(monkeypatch):
    """close() with tasks still owed (an interrupted sweep) does not wait for them and leaves no process."""
    import time

    import trimopt.study.executors as executors

    pool = executors.ProcessExecutor(2)
    for i in range(6):
        pool.submit(PointTask(point=i, case=CASE, overrides={}, delay=30.0, chunk=i % 2))
    t0 = time.perf_counter()
    pool.close()
    assert time.perf_counter() - t0 < 10.0
    assert not any(p.is_alive() for p in pool._procs)
    assert all(p.exitcode is not None for p in pool._procs)


def _swallows_sigterm(task):
    """A stand-in for a point whose compiled code swallows the SystemExit of a SIGTERM (CasADi's wrappers
    turn it into a SystemError): it marks that it runs, then returns as if nothing happened."""
    import time

    open(task.case, "w").close()
    for _ in range(600):
        try:
            time.sleep(0.05)
        except SystemExit:
            break
    return {"point": task.point}


def test_a_worker_whose_point_swallowed_the_sigterm_stops_after_that_point(monkeypatch, tmp_path):
    """close() on a worker with points owed: the SIGTERM's SystemExit is lost in the point, and the worker
    ends after it (exit 128 + SIGTERM) instead of sending it and solving the next until the SIGKILL."""
    import multiprocessing
    import signal
    import time

    import trimopt.study.executors as executors

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the stand-in solve is patched in the driver: only forked workers inherit it")
    monkeypatch.setattr(executors, "solve_point", _swallows_sigterm)
    pool = executors.ProcessExecutor(1)
    mark = tmp_path / "running"
    for i in range(3):
        pool.submit(PointTask(point=i, case=str(mark), overrides={}, chunk=0))
    deadline = time.monotonic() + 30.0
    while not mark.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    pool.close()
    assert pool._procs[0].exitcode == 128 + signal.SIGTERM
