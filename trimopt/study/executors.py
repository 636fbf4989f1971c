"""Where sweep points run: in this process, on local processes, or on a Dask cluster.

CasADi Functions cannot be pickled, so a task carries only the case file path, the overrides and the
warm start; the worker loads its case itself (:func:`solve_point`), and keeps it: a later point that
differs only in values ``TrimProblem.retarget`` can apply reuses the compiled case
(:mod:`trimopt.study.reuse`). Every executor has the same two
methods: ``submit(task)`` and ``next_done() -> (task, outcome)``, one outcome per point, and two flags:
``runs_walks`` (below) and ``shares_clock`` (its workers' wall clock is the driver's, so an outcome's
``finished_at`` times the point where it ran, not when the driver read it).

An executor whose ``runs_checks`` is True (local processes) is first given the sweep's check
(:class:`~trimopt.study.check.SweepCheck`, :meth:`ProcessExecutor.submit_check`): one worker runs it before
its walk, in its own case cache, and the driver waits for its answer (:meth:`ProcessExecutor.check_result`)
before it opens the store; the others check in the driver.

An executor whose ``runs_walks`` is True (local processes) is submitted a whole
:class:`~trimopt.study.tasks.ChunkWalk` per chunk, while the sweep is checked (on the worker that runs the
check: behind it in its pipe where the pipe takes it, else once it has answered), and its worker walks the
chunk itself (a resumed sweep's walks: once its store is open). The others are submitted one
:class:`~trimopt.study.tasks.PointTask` at a time by the driver, which walks the chunks: with warm starts one
task per chunk in flight, so the warm start of the next point is known when it is submitted (without them
two); the first task of every chunk, then the second of every chunk, are submitted before the sweep is
checked.
"""

from __future__ import annotations

import math
import os
import statistics
import sys
import time
import traceback
import warnings
from collections import deque
from typing import Any

from trimopt.case import load_case
from trimopt.errors import ModelError, TrimoptError, TrimoptWarning
from trimopt.study.check import CheckReply, SweepCheck
from trimopt.study.loads import point_loads
from trimopt.study.reuse import worker_cache
from trimopt.study.tasks import ChunkWalk, PointTask
from trimopt.threads import available_cpus, blas_limit, limit_threads

EXECUTORS = ("local", "dask")
#: Most tasks of one local worker written to its pipe at a time (the next one is queued while a point runs).
PIPE_TASKS = 2
#: [s] The driver of local workers reads their pipes at most this often: the outcomes sent meanwhile wait in
#: the pipes (a worker that dies leaves them there) and are read together. On the 2-CPU test machine the
#: driver is a third runnable process beside two workers; woken by each of the transport's 2-3 ms points
#: (100 wakeups a sweep), it took ~0.65 ms of a worker's CPU each and preempted that worker at every send.
#: A finished point is recorded at most this much later; a driver idle for longer reads at once, and so does
#: one whose workers have tasks waiting to be written or are on their last point, or one with a CPU of its own
#: (fewer workers busy than CPUs), and it waits no longer than until a worker is expected to have finished the
#: points it owes (the end of a sweep, whose last outcome it had read up to this much late).
READ_INTERVAL = 0.02
#: A worker's pace, for when it will have finished the points it owes (:meth:`ProcessExecutor._pause`): the
#: median time of its last this many points.
PACE_POINTS = 9


def _failure(status: str, err: BaseException, t0: float) -> dict:
    info: dict[str, str | None] = {"type": type(err).__name__, "message": str(err)}
    if isinstance(err, ModelError):
        info.update(file=err.file, key=err.key)
    elif not isinstance(err, TrimoptError):
        info["traceback"] = traceback.format_exc(limit=8)
    return {"success": False, "status": status, "message": str(err), "iterations": 0, "iterations_spent": 0,
            "iterations_cold": None, "start": "cold", "warm_start": False, "result": None, "error": info,
            "reused": False, "sensitivity": None, "sensitivity_evaluations": 0, "wall_time": time.perf_counter() - t0}


def _sensitivity(cache, task: PointTask, case, result, counter: dict) -> dict | None:
    """``{parameter: {input: dz/dvalue}}`` of a converged square trim (see :class:`PointTask`), or None."""
    import numpy as np

    problem = case.problem
    if (not task.sensitivity or not result.success or result.jacobian is None or problem.m != problem.n
            or result.active_bounds):
        return None
    z = np.array([result.inputs[n] for n in problem.trim_inputs])
    J_s = np.asarray(result.jacobian) / problem.output_scale[:, None] * problem.input_scale[None, :]
    q0 = problem.residual(z)
    counter["evaluations"] = 1
    out = {}
    for name, key, step in task.sensitivity:
        if key not in task.overrides or not step:
            continue
        moved = dict(task.overrides, **{key: task.overrides[key] + step})
        try:
            other, _ = cache.case_for(task.case, task.solver, task.jacobian, moved, load=False)
        except Exception:  # noqa: BLE001 - no sensitivity for this parameter
            other = None
        if other is None:
            continue
        dq = (other.problem.residual(z) - q0) / step
        counter["evaluations"] += 1
        dz = np.linalg.lstsq(J_s, dq, rcond=1e-10)[0] * problem.input_scale
        if np.all(np.isfinite(dz)):
            out[name] = dict(zip(problem.trim_inputs, dz.tolist()))
    return out or None


def solve_point(task: PointTask) -> dict:
    """:func:`_solve_point` with the :class:`~trimopt.errors.TrimoptWarning` s it raised collected
    under ``"warnings"`` (messages, in order, once each): the driver shows them once for the sweep
    instead of every worker printing its own."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TrimoptWarning)
        out = _solve_point(task)
    out["warnings"] = list(dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, TrimoptWarning)))
    out["warm_from"] = list(task.warm_from)
    out["finished_at"] = time.time()  # [s] wall clock (the driver's own where the executor ``shares_clock``)
    return out


def _solve_point(task: PointTask) -> dict:
    """Load the case with the task's overrides and trim it; never raises.

    If a warm start fails, the point is tried again from the case's own initial guess.

    Returns
    -------
    dict
        ``success``, ``status``, ``message``, ``iterations`` (of the returned result),
        ``iterations_spent`` (all attempts), ``iterations_cold`` (cold solve, when asked or when the
        result is cold, else None), ``start``, ``warm_start``, ``result`` (``TrimResult.to_dict()`` or
        None), ``error`` (for a ModelError or another exception: status ``"bad_input"``/``"error"``),
        ``reused`` (the case was retargeted, not loaded), ``sensitivity`` (see
        :class:`~trimopt.study.tasks.PointTask`;
        None when not asked or not available) and ``sensitivity_evaluations`` (residual evaluations it
        took), with ``task.loads`` the keys of :func:`~trimopt.study.loads.point_loads` (a failed loads
        evaluation keeps the trim), ``wall_time`` [s] (the loads included), ``worker`` (pid); with :func:`solve_point` also ``warnings``, ``warm_from``
        and ``finished_at`` [s since the epoch, the worker's clock].
    """
    if task.delay > 0:
        time.sleep(task.delay)
    t0 = time.perf_counter()
    try:
        cache = worker_cache()
        if task.reuse:
            case, reused = cache.case_for(task.case, task.solver, task.jacobian, task.overrides)
        else:
            case, reused = load_case(task.case, solver=task.solver, jacobian=task.jacobian,
                                     overrides=task.overrides), False
        problem = case.problem
        start, z0 = "cold", None
        if task.z0:
            common = [n for n in problem.trim_inputs if n in task.z0]
            if common:
                z0 = [float(task.z0[n]) if n in task.z0 else float(v)
                      for n, v in zip(problem.trim_inputs, problem.z0)]
                start = task.start
        result = case.run(z0=z0)
        spent = result.iterations
        cold_iterations = result.iterations if z0 is None else None
        if z0 is not None and (not result.success or task.compare_cold):
            cold = case.run()
            cold_iterations = cold.iterations
            if not result.success:
                spent += cold.iterations
                result, start = cold, "cold_retry"
        out = {"success": bool(result.success), "status": result.status.value, "message": result.message,
               "iterations": int(result.iterations), "iterations_spent": int(spent),
               "iterations_cold": cold_iterations, "start": start,
               "warm_start": start not in ("cold", "cold_retry"), "result": result.to_dict(), "error": None,
               "reused": reused, "sensitivity": None, "sensitivity_evaluations": 0, "wall_time": None}
        if task.loads:  # on the point's own case, at its trimmed inputs
            out.update(point_loads(case, result, task.loads))
        if task.reuse:  # the sensitivity moves the reused case: never on a case that is not kept
            counter = {"evaluations": 0}
            out["sensitivity"] = _sensitivity(cache, task, case, result, counter)
            out["sensitivity_evaluations"] = counter["evaluations"]
        out["wall_time"] = time.perf_counter() - t0
    except ModelError as err:
        out = _failure("bad_input", err, t0)
    except Exception as err:  # noqa: BLE001 - a broken point must not stop the sweep
        out = _failure("error", err, t0)
    out["worker"] = os.getpid()
    return out


class SerialExecutor:
    """Runs tasks one by one in this process, when their outcome is asked for."""

    name = "serial"
    workers = 1
    runs_walks = False
    runs_checks = False
    shares_clock = True

    def __init__(self):
        self._queue: deque = deque()

    def submit(self, task: PointTask) -> None:
        self._queue.append(task)

    def next_done(self) -> tuple[PointTask, dict]:
        task = self._queue.popleft()
        return task, solve_point(task)

    def close(self) -> None:
        self._queue.clear()
        worker_cache().clear()  # the cases of this run: free their graphs


def _watch_parent(parent: int, period: float = 0.5) -> None:
    """Exit this worker when its parent is gone (a killed sweep must not leave workers behind)."""
    while True:
        time.sleep(period)
        if os.getppid() != parent:
            os._exit(1)


def _init_worker(parent: int, threads: int = 1, blas: bool = True) -> None:
    """Set up a worker process: its heap kept (:func:`_keep_worker_heap`), its threads limited, a thread that ends it
    with its parent. ``blas=False``: forked under the driver's BLAS limit (:meth:`ProcessExecutor._start`), which
    its libraries keep."""
    import threading

    _keep_worker_heap()
    # processes x (VLM threads, BLAS threads) = CPUs: without this two workers oversubscribe
    limit_threads(threads, blas=blas)

    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="trimopt-parent-watch").start()


def _glibc() -> Any:
    """This process's C library through ctypes where it is glibc on Linux (its ``malloc_trim`` and ``mallopt``),
    else None."""
    global _libc
    if _libc is None:
        _libc = False
        if sys.platform.startswith("linux"):
            try:
                import ctypes

                lib = ctypes.CDLL(None)
                lib.malloc_trim.argtypes = [ctypes.c_size_t]
                lib.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
                _libc = lib
            except (OSError, AttributeError):  # not glibc
                _libc = False
    return _libc or None


_libc: Any = None  # glibc, False where there is none (_glibc)
#: glibc ``mallopt`` parameters and the values a sweep worker sets (:func:`_keep_worker_heap`): the limits that
#: glibc's own dynamic thresholds reach (``DEFAULT_MMAP_THRESHOLD_MAX`` on 64 bits, and twice that).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
WORKER_MMAP_THRESHOLD = 32 * 2**20
WORKER_TRIM_THRESHOLD = 64 * 2**20


def _keep_worker_heap() -> None:
    """Keep a worker's freed heap for its next case load (glibc: ``mallopt`` of the mmap and trim thresholds to
    :data:`WORKER_MMAP_THRESHOLD` and :data:`WORKER_TRIM_THRESHOLD`). A case load frees its temporaries (the
    influence system) at the top of the heap; with the thresholds a process happens to have reached (glibc
    adapts them to the largest block freed so far) that top was given back to the kernel whenever it exceeded
    twice the mmap threshold, and the next load faulted the pages in again: 1300-1550 page faults a load
    instead of 170-190 on the transport (1.3-3.2 us a fault: 2-4 ms a load), in some worker processes at every load
    after the first (12 100-13 100 faults a worker of the 2-worker sweep instead of 7 600-7 700). A worker
    then keeps up to 64 MB of freed memory; the driver (the caller's process) is left as it is."""
    lib = _glibc()
    if lib:
        lib.mallopt(_M_MMAP_THRESHOLD, WORKER_MMAP_THRESHOLD)
        lib.mallopt(_M_TRIM_THRESHOLD, WORKER_TRIM_THRESHOLD)


def _free_heap_before_fork() -> None:
    """Give the free pages of this process's heap back to the kernel (glibc's ``malloc_trim``) before forking
    workers. A forked worker allocates its first case from the heap it shares with the driver: every page of
    it that the worker writes is copied first (copy-on-write, ~4 us a fault here against ~1.6 us for a fresh
    page). In a driver that has run sweeps before (its freed graphs: free heap) the first case load of a worker
    took 68-83 ms against 53-71 ms with the free pages returned (the same ~4200 faults; the later loads
    40-55 ms either way; in the 2-worker transport sweep 69-111 ms, median 89, against 64-91 ms, median 70);
    the trim takes 1-3 ms. Nothing elsewhere (another C library, no ``fork``)."""
    lib = _glibc()
    if lib:
        lib.malloc_trim(0)


def _pickled(obj) -> bytes:
    """``obj`` as ``Connection.send`` writes it (``Connection.recv`` reads it back)."""
    from multiprocessing.reduction import ForkingPickler

    return bytes(ForkingPickler.dumps(obj))


def _threads_per_worker(workers: int) -> int:
    """CPUs per worker process (at least 1)."""
    return max(1, available_cpus() // max(1, workers))


def _worker_loop(conn, parent: int, threads: int, others=(), blas: bool = True) -> None:
    """Body of a :class:`ProcessExecutor` worker: solve the tasks read from ``conn`` in order and send
    back ``(point, outcome)`` of each point (a :class:`~trimopt.study.tasks.ChunkWalk`: of each of its
    points in turn, each started from those before it), or the :class:`~trimopt.study.check.CheckReply` of
    a :class:`~trimopt.study.check.SweepCheck`; end on ``None``, when the driver's end of the pipe closes,
    or on SIGTERM.

    ``others``: the driver's ends of the pipes, inherited by a forked child, closed here so that the
    driver closing its end is seen as the end of the pipe; ``blas``: as :func:`_init_worker`. Ctrl-C is the
    driver's (it stops the workers when the sweep ends); SIGTERM, by which it stops a worker with a point
    still running, raises ``SystemExit``, so an external program the point runs is killed by its runner's own
    clean-up. A
    ``SystemExit`` raised inside compiled code can be swallowed there (CasADi's wrappers turn it into
    a ``SystemError``, which the point records as an error): the worker then stops after that point,
    before sending it or starting the next.
    """
    import signal

    for other in others:
        other.close()
    stopping = []

    def _stop(signum, frame):
        stopping.append(signum)
        raise SystemExit(128 + signum)

    def _send(point, outcome):
        if stopping:  # a SIGTERM swallowed by the point's solve: stop now
            raise SystemExit(128 + stopping[0])
        conn.send((point, outcome))

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop)
    _init_worker(parent, threads, blas)
    try:
        while True:
            try:
                task = conn.recv()
            except (EOFError, OSError):
                break
            if task is None:
                break
            if isinstance(task, SweepCheck):  # in the cache its points use: they move the cases it loads
                reply = task.run(worker_cache())
                if stopping:
                    raise SystemExit(128 + stopping[0])
                conn.send(reply)
            elif isinstance(task, ChunkWalk):
                while (point := task.next_task()) is not None:
                    outcome = solve_point(point)
                    task.keep(point.point, outcome)
                    _send(point.point, outcome)
            else:
                _send(task.point, solve_point(task))
    finally:
        conn.close()


class WorkerLost(RuntimeError):
    """A :class:`ProcessExecutor` worker ended with tasks still owed (killed, out of memory, crashed)."""


class ProcessExecutor:
    """Local worker processes, each chunk pinned to one of them (``chunk % workers``).

    Each worker is one process with a pipe to the driver, forked when it is first given work (:meth:`_start`):
    ``submit`` writes the task to the pipe from
    the calling thread and ``next_done`` waits on the pipes, so no executor threads in the driver compete
    for the GIL with the driver's own work between two points; it reads them at most every
    :data:`READ_INTERVAL`, all the outcomes waiting at once, so that the driver does not wake (and take a
    worker's CPU) for every fast point. At most :data:`PIPE_TASKS` tasks of a
    worker are in its pipe; the others wait in the driver (a full pipe would block the driver's write
    while the worker blocks on writing its results). The points of a chunk — neighbours solved in
    sequence — run where the previous one ran and find its case in the worker's cache
    (:mod:`trimopt.study.reuse`) instead of loading it again. A submitted
    :class:`~trimopt.study.tasks.ChunkWalk` is one task in the pipe that owes an outcome for each of its
    remaining points; the next task of that worker is written when at most one of them is left.

    Parameters
    ----------
    workers : int
        Number of processes.
    """

    name = "local"
    runs_walks = True
    runs_checks = True
    shares_clock = True

    def __init__(self, workers: int):
        import multiprocessing

        self._ctx = multiprocessing.get_context()
        self.workers = workers
        self._threads = threads = _threads_per_worker(workers)
        self._fork = self._ctx.get_start_method() == "fork"  # a forked worker keeps the driver's BLAS limit
        self._conns: list = []  # the driver's end of each worker's pipe
        self._theirs: list = []  # the worker's end, held here until the worker is started
        self._procs: list = []
        self._others: list[list] = []  # per worker: the ends of the other pipes it inherits (closed there)
        self._started = [False] * workers  # see _start
        self._owed: list[deque] = []  # point tasks written to the pipe (those of a walk too), in order
        self._backlog: list[deque] = []  # tasks not yet written
        self._checking: int | None = None  # the worker running the sweep's check
        self._ready: deque = deque()  # (worker, point, outcome) read from the pipes, not yet taken
        self._stashed: list[int] = [0] * workers  # of them, per worker
        self._read_at = -math.inf  # [s] time.perf_counter() of the last read (READ_INTERVAL)
        self._cpus = available_cpus()  # (_may_pause)
        self._holding = False  # tasks pickled and held in _unsent (hold, launch)
        self._pickles: dict[int, bytes] = {}  # id(task) -> its pickle, of a task kept back behind the check (_feed)
        self._behind: int | None = None  # (_behind_check)
        self._unsent: list[list] = [[] for _ in range(workers)]
        self._last = [0.0] * workers  # [s] finished_at of each worker's last outcome read (_pause)
        self._took: list[deque] = [deque(maxlen=PACE_POINTS) for _ in range(workers)]  # their wall_time [s]
        self._gone: dict[int, WorkerLost] = {}  # workers whose pipe closed while the driver waited for the check
        self._released: set[int] = set()  # workers told to end (release)
        try:
            for _ in range(workers):
                mine, theirs = self._ctx.Pipe(duplex=True)
                self._conns.append(mine)
                self._theirs.append(theirs)
                self._owed.append(deque())
                self._backlog.append(deque())
            for w in range(workers):  # the ends a child closes: filled when it starts (_start)
                self._others.append([])
                self._procs.append(self._ctx.Process(target=_worker_loop, args=(self._theirs[w], os.getpid(), threads,
                                                                                self._others[w], not self._fork),
                                                     daemon=True, name="trimopt-sweep-worker"))
        except BaseException:
            self.close()
            raise

    def _start(self, w: int) -> None:
        """Start worker ``w`` unless it runs: each worker is forked when it is first given work (a worker given
        none is never started), so that it starts on it at once, and the driver's planning before that is not
        done on pages it shares with a child. On the 2-worker transport sweep the check reached its worker
        after 7.5 instead of 13 ms of the driver's CPU (the sweep planned, the worker forked, the check
        written: the plan had been made after both forks)."""
        if self._started[w]:
            return
        # the child keeps the driver's BLAS limit: no look-up of the libraries of its own
        limit = blas_limit(self._threads) if self._fork else None
        try:
            if not any(self._started) and self._fork:
                _free_heap_before_fork()
            self._others[w][:] = [c for c in (*self._conns, *(t for v, t in enumerate(self._theirs) if v != w))
                                  if not c.closed]  # every end of the pool's pipes but its own, as they are now
            self._procs[w].start()
        finally:
            if limit is not None:
                limit.restore_original_limits()
        self._theirs[w].close()
        self._started[w] = True

    def _lost(self, w: int, what: str) -> WorkerLost:
        return WorkerLost(f"worker {self._procs[w].pid} {what} ({self._exit(w)})")

    def _feed(self, w: int) -> None:
        """Write backlog tasks of worker ``w`` to its pipe while fewer than :data:`PIPE_TASKS` are in it; while it
        checks the sweep, its first task only, and only when the pipe surely takes it (:meth:`_behind_check`:
        written behind the check, a larger one would block the driver until the check ends)."""
        if w in self._gone and self._stashed[w]:  # reported once they are taken
            return
        checking = w == self._checking
        if checking and self._owed[w]:
            return
        while self._backlog[w] and len(self._owed[w]) - self._stashed[w] < PIPE_TASKS:
            task = self._backlog[w][0]
            # pickled before a fork (_start): not on pages shared with a child
            data = self._pickles.pop(id(task), None) or _pickled(task)
            if checking and len(data) > self._behind_check():
                self._pickles[id(task)] = data  # written when the check has answered
                return
            self._write(w, data)
            self._backlog[w].popleft()
            self._owed[w].extend(task.remaining() if isinstance(task, ChunkWalk) else (task,))
            if checking:
                return

    def _behind_check(self) -> int:
        """Bytes of a task written to a worker's pipe behind the sweep's check (so that the worker starts on it as
        soon as it has answered, not when the driver has read the answer and written it: 1.5-2 ms of the worker
        that checks the 2-worker transport sweep): a quarter of the socket's send buffer (its skb overhead and the
        check's own bytes leave room), 0 where that is unknown."""
        if self._behind is None:
            self._behind = 0
            try:
                import socket

                with socket.socket(fileno=os.dup(self._conns[0].fileno())) as sock:
                    self._behind = max(0, sock.getsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF) // 4)
            except (OSError, ValueError, AttributeError):  # not a socket (Windows' pipes)
                pass
        return self._behind

    def _write(self, w: int, data: bytes) -> None:
        """Write a pickled task to worker ``w``, forked first where it is not running (after :meth:`hold`: held
        until :meth:`launch`)."""
        if self._holding:
            self._unsent[w].append(data)
            return
        self._start(w)
        try:
            self._conns[w].send_bytes(data)
        except (BrokenPipeError, OSError) as err:  # Python ignores SIGPIPE (gmsh's reset is undone at its source)
            raise self._lost(w, "is gone") from err

    def hold(self) -> None:
        """Pickle the tasks (and the check) submitted from now on, but write none until :meth:`launch`."""
        self._holding = True

    def launch(self) -> None:
        """Fork the workers given work since :meth:`hold` one right after the other, the worker checking the sweep
        first, each written its tasks at once. Made between two forks, the second worker's tasks had been pickled on
        pages shared with the first (the driver's copy-on-write faults), and it started a walk's planning and
        pickling later: 7 instead of 3.3 ms after the first on the 2-worker transport sweep."""
        self._holding = False
        for w in sorted(range(self.workers), key=lambda v: (v != self._checking, v)):
            held, self._unsent[w] = self._unsent[w], []
            for data in held:
                self._write(w, data)

    def submit_check(self, check: SweepCheck) -> None:
        """Give the sweep's check to the worker of ``check.chunk``, before any task of that worker."""
        w = check.chunk % self.workers
        if self._owed[w] or self._backlog[w] or self._checking is not None:
            raise RuntimeError("the sweep's check goes to a worker before any of its tasks, and only once")
        self._write(w, _pickled(check))
        self._checking = w

    def check_result(self) -> CheckReply:
        """Wait for the answer to :meth:`submit_check`. The outcomes other workers send meanwhile are kept
        for :meth:`next_done`, and their next tasks written, so they neither wait for the check nor fill
        their pipes; a worker lost meanwhile is reported by :meth:`next_done` once its points that did
        finish are taken (the store is open by then)."""
        from multiprocessing.connection import wait

        w = self._checking
        if w is None:
            raise RuntimeError("no check was submitted")
        while True:
            others = [v for v in range(self.workers)
                      if v != w and v not in self._gone and len(self._owed[v]) > self._stashed[v]]
            ready = wait([self._conns[w], *(self._conns[v] for v in others)])
            for v in others:
                if self._conns[v] in ready:
                    self._read(v)
            if self._conns[w] in ready:
                try:
                    reply = self._conns[w].recv()
                except (EOFError, OSError) as err:
                    raise self._lost(w, "ended during the sweep's check") from err
                self._checking = None
                self._feed(w)
                return reply

    def submit(self, task: PointTask | ChunkWalk) -> None:
        w = task.chunk % self.workers
        self._backlog[w].append(task)
        self._feed(w)

    def _exit(self, w: int) -> str:
        proc = self._procs[w]
        proc.join(timeout=1.0)
        code = proc.exitcode
        if code is None:
            return "still running"
        return f"killed by signal {-code}" if code < 0 else f"exit code {code}"

    def _read(self, w: int) -> bool:
        """Read one outcome of worker ``w`` into the ready queue and write its next tasks; False when its pipe
        closed: the worker is gone, and :meth:`next_done` reports it once its points that did finish are
        taken."""
        try:
            point, outcome = self._conns[w].recv()
        except (EOFError, OSError):
            self._gone[w] = self._lost(w, f"ended before point {self._owed[w][self._stashed[w]].point} was done")
            return False
        self._ready.append((w, point, outcome))
        self._stashed[w] += 1
        finished, took = outcome.get("finished_at"), outcome.get("wall_time")
        if finished is not None and took is not None:
            self._last[w] = finished
            self._took[w].append(took)
        self._feed(w)
        return True

    def _may_pause(self) -> bool:
        """Whether reading the pipes can wait (:data:`READ_INTERVAL`): every CPU has a busy worker (a driver woken
        beside fewer takes no worker's CPU: at the end of a sweep, one worker still on its chunk, the outcome of
        its last point had waited up to the whole interval: 15-20 ms of the 0.40 s 2-worker transport sweep),
        and no worker is on its last point owed (the end of its chunks: its outcome is read at once) or has
        tasks waiting to be written (a worker whose pipe has room would wait for them)."""
        busy = 0
        for w in range(self.workers):
            running = len(self._owed[w]) - self._stashed[w]
            if running and (running <= 1 or self._backlog[w]):
                return False
            busy += running > 0
        return busy >= self._cpus

    def _pause(self) -> float:
        """[s] How long reading the pipes waits now: what is left of :data:`READ_INTERVAL` since the last read where
        it can wait (:meth:`_may_pause`), but no longer than until the first busy worker is expected to have
        finished the points it owes (its last outcome's ``finished_at`` and as many of its recent points' median
        time, :data:`PACE_POINTS`: a load among them makes that early, and its outcomes are then read as they
        come), so that the end of its chunks is read when it comes."""
        pause = self._read_at + READ_INTERVAL - time.perf_counter()
        if pause <= 0 or not self._may_pause():
            return 0.0
        now = time.time()
        for w in range(self.workers):
            running = len(self._owed[w]) - self._stashed[w]
            if running and self._took[w]:
                pause = min(pause, self._last[w] + running * statistics.median(self._took[w]) - now)
        return max(0.0, pause)

    def next_done(self) -> tuple[PointTask, dict]:
        from multiprocessing.connection import wait

        while not self._ready:
            for v, lost in self._gone.items():  # its finished points are all taken: now it is missed
                if self._owed[v]:
                    raise lost
            busy = [w for w in range(self.workers) if self._owed[w]]
            if not busy:
                raise WorkerLost("no task is running")
            pause = self._pause()
            if pause > 0:  # let the outcomes of fast points gather in the pipes
                time.sleep(pause)
            ready = wait([self._conns[w] for w in busy])
            self._read_at = time.perf_counter()
            # every outcome waiting, the workers in the order of their next points (deterministic when several
            # finish together)
            for w in sorted((w for w in busy if self._conns[w] in ready), key=lambda w: self._owed[w][0].point):
                while self._read(w) and len(self._owed[w]) > self._stashed[w] and self._conns[w].poll():
                    pass
        w, point, outcome = self._ready.popleft()
        self._stashed[w] -= 1
        task = self._owed[w].popleft()
        if point != task.point:  # the pipe is ordered: anything else is a bug
            raise WorkerLost(f"worker {self._procs[w].pid} answered point {point} for point {task.point}")
        if w not in self._gone:  # a gone worker's write would raise before its finished points are taken
            self._feed(w)
        return task, outcome

    def release(self) -> None:
        """Tell the idle workers to end (``None`` on their pipes), without waiting for them: they exit while
        the driver finishes its results (:meth:`close` then finds them gone: 6-10 ms of joining the two
        workers of the transport sweep no longer at the end of the sweep)."""
        for w, (conn, proc) in enumerate(zip(self._conns, self._procs)):
            if (w in self._released or self._owed[w] or w == self._checking or not self._started[w]
                    or not proc.is_alive()):
                continue
            try:  # its pipe is empty: this write cannot block
                conn.send(None)
            except OSError:
                pass
            self._released.add(w)

    def close(self) -> None:
        """Stop the workers: an idle one reads ``None`` and ends, one with a point still running (an
        interrupted or failed sweep) is terminated (SIGTERM, again after 1 s, as compiled code may have
        swallowed the first; SIGKILL after 5 s)."""
        idle = [not owed and w != self._checking for w, owed in enumerate(self._owed)]
        self.release()
        for proc, free, started in zip(self._procs, idle, self._started):
            if not started:
                continue
            if free:
                proc.join(timeout=5.0)
            for wait in (1.0, 4.0):
                if proc.is_alive():
                    proc.terminate()
                    proc.join(timeout=wait)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5.0)
        for conn in (*self._conns, *self._theirs):
            conn.close()
        for queue in (*self._owed, *self._backlog, *self._unsent):
            queue.clear()
        self._pickles.clear()
        self._holding = False
        self._ready.clear()
        self._stashed = [0] * self.workers
        self._gone.clear()
        self._released.clear()
        self._checking = None


def _import_distributed():
    try:
        import distributed
    except ImportError as err:
        raise ModelError("the dask executor needs the optional dependency dask.distributed: "
                         "pip install 'dask[distributed]'", key="--executor") from err
    return distributed


class DaskExecutor:
    """A Dask distributed cluster (optional extra ``dask[distributed]``).

    Workers import trimopt and read the case files by their absolute paths, so they need the package
    and the files (a shared file system) where they run.

    Parameters
    ----------
    scheduler : str, optional
        Scheduler address (``tcp://host:8786``); ignored when ``client`` is given.
    client : distributed.Client, optional
        An existing client (kept open on :meth:`close`).
    """

    name = "dask"
    runs_walks = False  # its workers are not pinned to chunks: the driver walks them
    runs_checks = False
    shares_clock = False  # its workers may run on other machines: a point is finished when it is received

    def __init__(self, scheduler: str | None = None, client=None):
        distributed = _import_distributed()
        self._own = client is None
        if client is None:
            if not scheduler:
                raise ModelError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)",
                                 key="--scheduler")
            try:
                client = distributed.Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as err:
                raise ModelError(f"cannot reach the Dask scheduler {scheduler!r}: {err}", key="--scheduler") from err
        self.client = client
        self.workers = max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values()))
        self._wait = distributed.wait
        self._futures: dict = {}

    def submit(self, task: PointTask) -> None:
        fut = self.client.submit(solve_point, task, pure=False, key=f"trimopt-point-{task.point}-{time.time_ns()}")
        self._futures[fut] = task

    def next_done(self) -> tuple[PointTask, dict]:
        done, _ = self._wait(list(self._futures), return_when="FIRST_COMPLETED")
        fut = min(done, key=lambda f: self._futures[f].point)
        task = self._futures.pop(fut)
        return task, fut.result()

    def close(self) -> None:
        for fut in self._futures:
            fut.cancel()
        self._futures.clear()
        if self._own:
            self.client.close()


def make_executor(name: str = "local", workers: int = 1, scheduler: str | None = None, client=None):
    """The executor for ``--executor name``: ``local`` with one worker runs in this process."""
    if name not in EXECUTORS:
        raise ModelError(f"unknown executor {name!r}; expected one of {EXECUTORS}", key="--executor")
    if name == "dask" or client is not None:
        return DaskExecutor(scheduler, client)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ModelError(f"--workers must be a positive integer, got {workers!r}", key="--workers")
    return SerialExecutor() if workers == 1 else ProcessExecutor(workers)


__all__ = ["DaskExecutor", "PointTask", "ProcessExecutor", "SerialExecutor", "WorkerLost", "make_executor",
           "solve_point"]
