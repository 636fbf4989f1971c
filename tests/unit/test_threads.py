"""Thread limits (trimopt.threads): no oversubscription of VLM pool, BLAS and sweep workers."""

import os
from types import SimpleNamespace

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from trimopt import threads
from trimopt.cli import main


def _blas_threads():
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def test_vlm_threads_follow_environment_and_affinity(monkeypatch):
    """TRIMOPT_NUM_THREADS wins (capped at 8); without it the affinity mask's CPU count, capped at 8."""
    monkeypatch.setenv("TRIMOPT_NUM_THREADS", "3")
    assert threads.vlm_threads() == 3
    monkeypatch.setenv("TRIMOPT_NUM_THREADS", "64")
    assert threads.vlm_threads() == threads.MAX_VLM_THREADS
    monkeypatch.delenv("TRIMOPT_NUM_THREADS")
    cpus = len(os.sched_getaffinity(0))
    monkeypatch.setattr(threads, "_IDLE", [])
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert threads.vlm_threads() == min(cpus, threads.MAX_VLM_THREADS)


def test_idle_cpus_leave_out_the_busy_ones(monkeypatch):
    """The 1-minute load of other work is taken off the CPUs (at least one), once per process."""
    cpus = len(os.sched_getaffinity(0))
    monkeypatch.setattr(threads, "_IDLE", [])
    monkeypatch.setattr(os, "getloadavg", lambda: (cpus - 1.0, 0.0, 0.0))
    assert threads.idle_cpus() == 1
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert threads.idle_cpus() == 1  # decided when first asked
    monkeypatch.setattr(threads, "_IDLE", [])
    monkeypatch.setattr(os, "getloadavg", lambda: (10.0 * cpus, 0.0, 0.0))
    assert threads.idle_cpus() == 1


def test_blas_is_single_threaded_inside_the_block():
    """Inside single_threaded_blas every BLAS library runs one thread; the previous limit comes back."""
    np.dot(np.ones((4, 4)), np.ones((4, 4)))  # load BLAS
    before = _blas_threads()
    with threads.single_threaded_blas():
        assert all(n == 1 for n in _blas_threads())
    assert _blas_threads() == before


def test_the_vlms_linear_algebra_runs_one_blas_thread_unless_one_vlm_thread_is_asked_for(monkeypatch):
    """blas_beside_the_pool: one BLAS thread while trimopt picks its threads itself or runs several (the pool's
    passes follow the LU, and OpenBLAS's threads spin after each call); the caller's setting when
    TRIMOPT_NUM_THREADS=1. VLMSystem.solve runs inside it."""
    import scipy.linalg  # noqa: F401  (its own BLAS is loaded too)

    from trimopt.aero.vlm import system as vlm_system

    np.dot(np.ones((4, 4)), np.ones((4, 4)))
    outer = threadpool_limits(limits=2, user_api="blas")  # (whatever the caller's environment set)
    before = _blas_threads()
    for value, limited in ((None, True), ("2", True), ("1", False)):
        if value is None:
            monkeypatch.delenv("TRIMOPT_NUM_THREADS", raising=False)
        else:
            monkeypatch.setenv("TRIMOPT_NUM_THREADS", value)
        with threads.blas_beside_the_pool():
            inside = _blas_threads()
        assert (inside == [1] * len(inside)) if limited else (inside == before), value
        assert _blas_threads() == before
    seen = []
    monkeypatch.delenv("TRIMOPT_NUM_THREADS", raising=False)
    system = SimpleNamespace(_solve=lambda rhs: seen.append(_blas_threads()))
    vlm_system.VLMSystem.solve(system, np.zeros(3))
    outer.restore_original_limits()
    assert seen and all(n == 1 for n in seen[0])


def test_threads_option_limits_the_process(monkeypatch, root):
    """``trimopt --threads 1`` sets the VLM pool and BLAS to one thread and still trims (exit 0)."""
    monkeypatch.delenv("TRIMOPT_NUM_THREADS", raising=False)
    try:
        code = main(["--threads", "1", "trim", str(root / "models/cases/linear_cruise.toml"), "--quiet"])
        assert code == 0
        assert os.environ["TRIMOPT_NUM_THREADS"] == "1" and all(n == 1 for n in _blas_threads())
    finally:
        for limit in threads._PROCESS_LIMIT:
            limit.restore_original_limits()
        threads._PROCESS_LIMIT.clear()
        os.environ.pop("TRIMOPT_NUM_THREADS", None)


def test_environment_thread_limit_holds_for_commands(monkeypatch, root):
    """Without --threads, ``TRIMOPT_NUM_THREADS=1`` set by the user holds for a command (was overridden by the
    idle CPUs): the VLM pool and BLAS stay at one thread."""
    import trimopt.cli

    monkeypatch.setenv("TRIMOPT_NUM_THREADS", "1")
    monkeypatch.setattr(trimopt.cli, "idle_cpus", lambda: 2)  # an idle machine: the CPUs would be 2
    try:
        assert main(["trim", str(root / "models/cases/linear_cruise.toml"), "--quiet"]) == 0
        assert os.environ["TRIMOPT_NUM_THREADS"] == "1" and all(n == 1 for n in _blas_threads())
    finally:
        for limit in threads._PROCESS_LIMIT:
            limit.restore_original_limits()
        threads._PROCESS_LIMIT.clear()
