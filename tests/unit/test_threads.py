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


def test_pools_sized_sets_only_what_the_environment_leaves_and_restores_it(monkeypatch):
    """Inside the block the unset pool variables hold the thread count; a variable the caller set keeps its value;
    after the block the environment is the caller's again (also when the block raises)."""
    for k in threads.POOL_VARIABLES:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")
    try:
        with threads.pools_sized(2):
            assert os.environ["OPENBLAS_NUM_THREADS"] == "2" and os.environ["OMP_NUM_THREADS"] == "2"
            assert os.environ["MKL_NUM_THREADS"] == "3"
            raise KeyError("inside")
    except KeyError:
        pass
    assert "OPENBLAS_NUM_THREADS" not in os.environ and "OMP_NUM_THREADS" not in os.environ
    assert os.environ["MKL_NUM_THREADS"] == "3"


def test_the_command_starts_its_blas_pools_at_its_thread_count(root):
    """Reference: OpenBLAS starts one thread per CPU when it is loaded unless told otherwise. In a fresh process
    with no thread variable but ``TRIMOPT_NUM_THREADS=1``, importing the command line leaves every BLAS library
    (NumPy's and SciPy's) with one thread, and no pool variable in the environment (child programs see the
    caller's)."""
    import json
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in threads.POOL_VARIABLES}
    env["TRIMOPT_NUM_THREADS"] = "1"
    code = ("import json, os, trimopt.cli, threadpoolctl; "
            "print(json.dumps([[d['num_threads'] for d in threadpoolctl.threadpool_info() if d['user_api'] == 'blas'], "
            "[k for k in trimopt.threads.POOL_VARIABLES if k in os.environ]]))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=root, check=True)
    counts, left = json.loads(out.stdout.strip().splitlines()[-1])
    assert len(counts) >= 2 and all(c == 1 for c in counts) and left == []
