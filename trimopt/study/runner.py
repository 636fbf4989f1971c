"""Run a sweep: plan, warm-started points on an executor, results appended as they finish.

:func:`run_sweep` is the public entry point; ``trimopt sweep`` (:mod:`trimopt.cli.study`) is a thin
layer over it.
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path

from trimopt import __version__
from trimopt.errors import ModelError, TrimError, TrimoptWarning
from trimopt.study.check import (
    DEFAULT_OUTPUTS,
    CheckedSweep,
    SweepCheck,
    check_chunk,
    check_sweep,
    checked_sweep,
    columns_for,
)
from trimopt.study.continuation import (
    SLOPE_PREDICTORS,
    line_dimension,
    normalised_coordinates,
    plan,
)
from trimopt.study.executors import SerialExecutor, make_executor
from trimopt.study.loads import loads_lines, loads_summary
from trimopt.study.progress import Progress
from trimopt.study.reuse import is_retargetable, lines_change_case, worker_cache
from trimopt.study.store import ResultStore, file_hashes, results_stem, write_atomic
from trimopt.study.sweep import PREDICTORS, SweepSpec, load_sweep
from trimopt.study.tasks import ChunkWalk, PointTask, solved_inputs, solved_slopes
from trimopt.threads import single_threaded_blas

#: Points of a chunk in flight at once in a sweep without warm starts (1 with them).
COLD_IN_FLIGHT = 2
#: Finite-difference step of the sensitivities, relative to the parameter's range.
SENSITIVITY_STEP = 1e-6


@dataclass
class SweepSummary:
    """What a sweep did (also written to ``STEM.summary.json``).

    Attributes
    ----------
    name : str
    paths : dict of str to str
        ``jsonl``, ``csv``, ``meta``, ``summary`` files.
    n_points, n_resumed, n_run, n_ok, n_failed : int
        All points; already in the store at the start; solved now; successful; failed (all points).
    failed : list of dict
        ``point``, ``parameters``, ``status``, ``message`` of each failed point.
    iterations : int
        Newton/Ipopt iterations spent on all points (warm attempts and cold retries included).
    iterations_cold : int or None
        Iterations of cold solves of the points that have one (every point with ``compare_cold``).
    iterations_warm_compared : int or None
        Iterations spent on those same points.
    n_warm : int
        Points that started from a neighbour.
    wall_time : float
        [s] of this run.
    time_to_first : float or None
        [s] from the start until the first point of this run finished (start-up cost), by the clock of the
        worker that solved it (on Dask: when the driver received it).
    steady_rate : float or None
        [points/s] between the first and the last finished point of this run (the same clocks).
    executor : str
    workers : int
    chunks : int
    loads : dict or None
        With ``loads = true``: the loads envelope over every point (:func:`~trimopt.study.loads.loads_summary`).
    outside_validity : list of dict
        The trimmed points beyond the aircraft's validity limits (``[limits]`` ``alpha_deg``, ``CL_max``): point,
        parameters and what lies outside (the result's ``extra.validity``).
    """

    name: str
    paths: dict
    n_points: int
    n_resumed: int
    n_run: int
    n_ok: int
    n_failed: int
    failed: list = field(default_factory=list)
    iterations: int = 0
    iterations_cold: int | None = None
    iterations_warm_compared: int | None = None
    n_warm: int = 0
    wall_time: float = 0.0
    time_to_first: float | None = None
    steady_rate: float | None = None
    executor: str = "serial"
    workers: int = 1
    chunks: int = 1
    loads: dict | None = None
    outside_validity: list = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.n_failed == 0 and self.n_ok == self.n_points

    @property
    def iterations_saved(self) -> int | None:
        """Cold minus warm iterations over the compared points (None without a cold reference)."""
        if self.iterations_cold is None or self.iterations_warm_compared is None:
            return None
        return self.iterations_cold - self.iterations_warm_compared

    def to_dict(self) -> dict:
        return dict(asdict(self), iterations_saved=self.iterations_saved, success=self.success)


def sensitivity_steps(spec: SweepSpec, point) -> tuple:
    """``(name, key, step)`` of the parameters whose sensitivity the worker takes at ``point``: numeric,
    swept over a range, and retargetable; on a grid only the dimension of the lines (the predictors
    extrapolate along lines; one residual evaluation and retarget per parameter). The step points into
    the range."""
    out = []
    line = line_dimension(spec) if spec.mode == "grid" else None
    for d, par in enumerate(spec.parameters):
        if (line is not None and d != line) or par.key is None or not par.numeric or not is_retargetable(par.key) or par.key not in point.overrides:
            continue
        lo, hi = min(par.values), max(par.values)
        if hi <= lo:
            continue
        value = point.overrides[par.key]
        out.append((par.name, par.key, SENSITIVITY_STEP * (hi - lo) * (1.0 if value < hi else -1.0)))
    return tuple(out)


def summarise(spec: SweepSpec, store: ResultStore, n_resumed: int, n_run: int, wall: float, first, last,
              executor, n_chunks: int) -> SweepSummary:
    """Build the :class:`SweepSummary` from every record in the store."""
    recs = list(store.done.values())
    failed = [{"point": r["point"], "parameters": r["parameters"], "status": r["status"], "message": r["message"]}
              for r in sorted(recs, key=lambda r: r["point"]) if not r["success"]]
    compared = [r for r in recs if r.get("iterations_cold") is not None and r.get("result")]
    if not any(r.get("warm_from") for r in compared):
        compared = []  # only cold points: no comparison to report
    steady = (n_run - 1) / (last - first) if n_run >= 2 and last > first else None
    return SweepSummary(
        name=spec.name, paths={k: str(v) for k, v in store.paths.items()}, n_points=spec.n_points,
        n_resumed=n_resumed, n_run=n_run, n_ok=sum(1 for r in recs if r["success"]), n_failed=len(failed),
        failed=failed, iterations=sum(int(r.get("iterations_spent", 0)) for r in recs),
        iterations_cold=sum(int(r["iterations_cold"]) for r in compared) if compared else None,
        iterations_warm_compared=sum(int(r["iterations_spent"]) for r in compared) if compared else None,
        n_warm=sum(1 for r in recs if r.get("warm_start")), wall_time=wall, time_to_first=first,
        steady_rate=steady, executor=executor.name, workers=executor.workers, chunks=n_chunks,
        loads=loads_summary(recs, store.meta["loads"]) if store.meta.get("loads") else None,
        outside_validity=[{"point": r["point"], "parameters": r["parameters"],
                           "validity": r["result"]["extra"]["validity"]}
                          for r in sorted(recs, key=lambda r: r["point"])
                          if r["success"] and ((r.get("result") or {}).get("extra") or {}).get("validity")])


def run_sweep(sweep, output=None, *, workers: int = 1, executor: str = "local", scheduler: str | None = None,
              client=None, chunks: int | None = None, resume: bool = False, overwrite: bool = False,
              warm_start: bool | None = None, predictor: str | None = None, compare_cold: bool | None = None,
              progress: bool = False, verbose: bool = False, point_delay: float = 0.0, fsync: bool = True,
              stream=None, reuse: bool = True) -> SweepSummary:
    """Solve every point of a sweep and append each result to the store as it finishes.

    Parameters
    ----------
    sweep : str, path-like or SweepSpec
        The sweep file (or a parsed one).
    output : path-like, optional
        Results stem or directory (:func:`~trimopt.study.store.results_stem`); default ``out/<name>``.
    workers : int
        Local worker processes (1: in this process).
    executor : {"local", "dask"}
    scheduler : str, optional
        Dask scheduler address (``executor="dask"``).
    client : distributed.Client, optional
        Use this Dask client instead of connecting to ``scheduler``.
    chunks : int, optional
        Contiguous pieces of the walk solved in parallel (default: the sweep file's, else the number of
        workers). A resumed sweep keeps its stored plan.
    resume, overwrite : bool
        Continue existing results (skip the points done) / replace them. A resumed sweep keeps the
        stored plan: chunks, warm start, predictor and cold comparison.
    warm_start, predictor, compare_cold : optional
        Override the sweep file's ``[continuation]``.
    progress : bool
        Show a progress bar (tqdm if installed, else a line on ``stream``).
    verbose : bool
        One line per finished point on ``stream``.
    point_delay : float
        Seconds each worker sleeps before a point (to test killed sweeps).
    fsync : bool
        fsync the appended results in groups (:data:`~trimopt.study.store.SYNC_INTERVAL`: a point that took
        that long at once, faster ones together) and at the end (:class:`~trimopt.study.store.ResultStore`).
    stream : file, optional
        For progress and verbose lines (default ``sys.stderr``).
    reuse : bool
        Workers keep their loaded cases and move them to the next point by ``retarget`` when only
        retargetable values differ (:mod:`trimopt.study.reuse`); False: ``load_case`` for every point
        (and no sensitivities, so ``tangent``/``hermite`` fall back to the value fits).

    Returns
    -------
    SweepSummary

    Raises
    ------
    ModelError
        Bad sweep file, base case, options, or results from a different sweep.
    TrimError
        The executor failed (a worker process crashed, the cluster went away); finished points are saved.

    Warns
    -----
    TrimoptWarning
        The points' warnings, once per distinct message; for the trimmed points beyond the aircraft's validity
        limits (``[limits]``) one for the sweep instead of one per point: their count, the first, and the summary
        file that lists them (``outside_validity``).
    """
    t_start = time.perf_counter()
    stream = stream or sys.stderr
    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    cont = spec.continuation
    warm = cont.warm_start if warm_start is None else bool(warm_start)
    pred = predictor or cont.predictor
    if pred not in PREDICTORS:
        raise ModelError(f"unknown predictor {pred!r}; expected one of {PREDICTORS}", key="--predictor")
    cold_ref = cont.compare_cold if compare_cold is None else bool(compare_cold)
    points = spec.points()
    # local workers are forked when they are first given work: the check and the walks below
    pool = make_executor(executor, workers, scheduler, client)
    store = None
    walks = None
    summary: SweepSummary | None = None
    beyond: list = []  # the points of this run trimmed beyond the validity limits (_drive): one warning for all
    try:
        n_chunks = chunks or cont.chunks or pool.workers
        chunk_plan = plan(spec, points, n_chunks, cut_lines=lines_change_case(spec, points))
        launch = getattr(pool, "launch", None)  # local workers: forked one right after the other, once the check
        if launch is not None:  # and the walks are made and pickled
            pool.hold()
        if pool.runs_checks:  # local workers: the worker of the chunk at the base case's Mach number, first
            _submit_check(pool, SweepCheck(spec, tuple(points), check_chunk(spec, points, chunk_plan)))
        if not resume:  # nothing is done yet: the chunks start while the sweep is checked
            walks = _walks(spec, points, chunk_plan, {}, warm, pred, cold_ref, point_delay, reuse)
            _start(pool, walks, warm)
        if launch is not None:
            try:
                launch()
            except Exception as err:
                raise _check_failed(pool, err) from err
        checked = _checked(pool, spec, points, reuse)
        columns, angular = checked.columns, checked.angular
        meta = {
            "sweep": str(spec.path), "case": str(spec.case), "name": spec.name, "description": spec.description,
            "mode": spec.mode,
            "solver": spec.solver or checked.solver, "trim_inputs": list(checked.trim_inputs),
            "parameters": [{"name": p.name, "key": p.key, "values": list(p.values)} for p in spec.parameters],
            "overrides": dict(spec.overrides),
            "points": [{"point": pt.index, "parameters": pt.values} for pt in points],
            "chunks": chunk_plan, "columns": columns, "angular": angular,
            "continuation": {"warm_start": warm, "predictor": pred, "compare_cold": cold_ref},
            "trimopt_version": __version__, "input_files": file_hashes(checked.input_files),
            "loads": checked.loads,
        }
        store = ResultStore(results_stem(output, spec.name), meta, resume=resume, overwrite=overwrite, fsync=fsync)
        stored = store.meta.get("continuation", meta["continuation"])  # a resumed sweep keeps its plan
        warm, pred, cold_ref = stored["warm_start"], stored["predictor"], stored["compare_cold"]
        # the driver's own numpy work between two points (predictions, records) must not wake idle BLAS
        # threads that spin on the workers' CPUs (1.9 against 0.3 ms a prediction with two workers)
        quiet = nullcontext() if isinstance(pool, SerialExecutor) else single_threaded_blas()
        with quiet:
            if walks is None:  # resumed: the stored plan, without the points done
                walks = _walks(spec, points, store.meta["chunks"], store.done, warm, pred, cold_ref, point_delay,
                               reuse)
                _start(pool, walks, warm)
            summary = _drive(spec, points, store, pool, walks, warm, progress, verbose, stream, t_start, beyond)
    finally:
        release = getattr(pool, "release", None)
        if release is not None and store is not None:
            release()  # idle workers end while the store closes
        try:
            if store is not None:
                store.close()
        finally:
            pool.close()
            if summary is None and beyond and store is not None:  # a failed sweep: its records say it
                _warn_beyond_validity(beyond, None, store.paths["jsonl"])
    if summary is None:  # (the drive raised)
        raise TrimError("the sweep ended without a summary")
    write_atomic(Path(summary.paths["summary"]), json.dumps(summary.to_dict(), indent=1, allow_nan=True))
    if beyond:
        _warn_beyond_validity(beyond, summary, summary.paths["summary"])
    return summary


def _validity_warnings(outcome: dict) -> tuple[list, list]:
    """``(beyond, others)``: a point's warnings split into those that repeat a sentence of its result's
    ``extra.validity`` (the trimmed state beyond the aircraft's ``[limits]``) and the rest."""
    notes = (((outcome.get("result") or {}).get("extra") or {}).get("validity")) or ()
    beyond: list[str] = []
    others: list[str] = []
    for text in outcome.get("warnings") or ():
        (beyond if any(text.endswith(note) for note in notes) else others).append(text)
    return beyond, others


def _warn_beyond_validity(beyond: list, summary: SweepSummary | None, where) -> None:
    """One :class:`~trimopt.errors.TrimoptWarning` for the points of a sweep trimmed beyond the aircraft's validity
    limits, instead of one per point (a single trim warns per point): how many, the first of them, and where they
    are listed (``where``: the summary file, or the results file of a sweep that failed). ``beyond``: ``(point,
    parameters, warnings)`` of each such point solved in this run."""
    point, params, texts = min(beyond, key=lambda b: b[0])
    shown = " ".join(f"{k}={v}" for k, v in params.items())
    listed = ("listed under this key" if summary is not None
              else "each record's result.extra.validity says what lies outside")
    total = len(summary.outside_validity) if summary is not None else len(beyond)
    also = f" ({len(beyond)} solved in this run)" if total != len(beyond) else ""
    warnings.warn(TrimoptWarning(f"{total} trimmed point(s) lie beyond the aircraft's validity limits{also}, "
                                 f"{listed}; the first: point {point} [{shown}]: {'; '.join(texts)}", where,
                                 "outside_validity" if summary is not None else None), stacklevel=3)


def _submit_check(pool, check: SweepCheck) -> None:
    try:
        pool.submit_check(check)
    except Exception as err:
        raise _check_failed(pool, err) from err


def _check_failed(pool, err: BaseException) -> TrimError:
    return TrimError(f"the {pool.name} executor failed during the sweep's check ({type(err).__name__}: {err}); "
                     "nothing was saved")


def _checked(pool, spec: SweepSpec, points, reuse: bool) -> CheckedSweep:
    """The sweep checked (:func:`~trimopt.study.check.check_sweep`): on the worker it was submitted to (its
    warnings shown here, its error raised here), else in this process, whose serial points then reuse the
    cases it loaded."""
    if not pool.runs_checks:
        own = worker_cache() if isinstance(pool, SerialExecutor) and reuse else None
        return checked_sweep(spec, check_sweep(spec, points, own), points)
    try:
        reply = pool.check_result()
    except Exception as err:
        raise _check_failed(pool, err) from err
    for category, text in reply.warnings:  # as the driver's own check would have shown them
        warnings.warn(text, category, stacklevel=3)
    if reply.error is not None:
        raise reply.error
    return reply.checked


def _walks(spec, points, chunks, done, warm, pred, cold_ref, delay, reuse) -> list[ChunkWalk]:
    """One :class:`~trimopt.study.tasks.ChunkWalk` per chunk of the plan, its points in ``done`` (point
    index -> stored record) taken as solved."""
    x = normalised_coordinates(spec, points)
    spans = tuple((p.name, p.numeric, max(p.values) - min(p.values) if p.numeric else 0.0)
                  for p in spec.parameters)
    want_slopes = warm and pred in SLOPE_PREDICTORS
    walks = []
    for c, chunk in enumerate(chunks):
        todo = {i: PointTask(point=i, case=str(spec.case), overrides=points[i].overrides, solver=spec.solver,
                             jacobian=spec.jacobian, compare_cold=cold_ref, delay=delay,
                             sensitivity=sensitivity_steps(spec, points[i]) if want_slopes else (), reuse=reuse,
                             chunk=c, loads=spec.loads)
                for i in chunk if i not in done}
        walks.append(ChunkWalk(chunk=c, order=list(chunk), x=x[list(chunk)], todo=todo, warm=warm, predictor=pred,
                               spans=spans, done={i: (solved_inputs(done[i]), solved_slopes(spans, done[i]))
                                                  for i in chunk if i in done}))
    return walks


def _start(pool, walks: list[ChunkWalk], warm: bool) -> None:
    """Give the pool its first work: every walk with points left (an executor that ``runs_walks``), else
    the first task(s) of every chunk (:func:`_advance`)."""
    if pool.runs_walks:
        for walk in walks:
            if walk.remaining():
                _submit(pool, walk)
        return
    for depth in range(1, (1 if warm else COLD_IN_FLIGHT) + 1):  # every chunk's first task first
        for walk in walks:
            _advance(pool, walk, warm, depth)


def _advance(pool, walk: ChunkWalk, warm: bool, depth: int | None = None) -> int:
    """Submit the walk's next tasks while fewer than ``depth`` are in flight (default: 1 with warm starts,
    as the next start needs the point before it solved; without them :data:`COLD_IN_FLIGHT`, so a worker
    gets its next one queued and never waits for the driver between two points). Returns the tasks now
    in flight."""
    depth = depth or (1 if warm else COLD_IN_FLIGHT)
    while walk.in_flight < depth and (task := walk.next_task()) is not None:
        _submit(pool, task)
    return walk.in_flight


def _drive(spec, points, store, pool, walks, warm, progress, verbose, stream, t_start, beyond=None):
    """Collect every point's outcome and append its record to the store; with an executor that does
    not run walks, submit each chunk's next point when its last one is done (:func:`_advance`).

    A point's warnings are shown once per distinct message, except those that a trimmed point's result's
    ``extra.validity`` holds (its state beyond the aircraft's ``[limits]``): ``(point, parameters, those warnings)`` is
    appended to ``beyond`` for one warning of the whole sweep (:func:`_warn_beyond_validity`; the summary lists
    the points). Without ``beyond`` they are shown as the others."""
    chunk_of = {p: w.chunk for w in walks for p in w.order}
    n_resumed = len(store.done)
    owed = sum(len(w.todo) for w in walks)  # the tasks of this run: one outcome each
    n_run, first, last = 0, None, None
    wall0 = time.time() - (time.perf_counter() - t_start)  # the wall clock at t_start
    bar = None
    try:
        bar = Progress(spec.n_points, n_resumed, enabled=progress, stream=stream, desc=spec.name)
        while n_run < owed:
            try:
                task, outcome = pool.next_done()
            except Exception as err:
                raise _executor_failed(pool, err) from err
            i = task.point
            c = chunk_of[i]
            walk = walks[c]
            # when the point finished: where it ran (its outcome read later, after the check, say), else now
            finished = outcome.get("finished_at")
            done = (finished - wall0 if pool.shares_clock and finished is not None
                    else time.perf_counter() - t_start)
            result = outcome.get("result") or {}
            record = {"point": i, "chunk": c, "parameters": points[i].values, "overrides": points[i].overrides,
                      "warm_from": outcome.pop("warm_from", []), **outcome, "quality": result.get("quality"),
                      "solver": result.get("solver")}
            first = done if first is None else min(first, done)
            last = done if last is None else max(last, done)
            try:
                if not pool.runs_walks:  # the chunk's next point starts before this one is written
                    walk.keep(i, record)
                    _advance(pool, walk, warm)
            finally:  # written even when the executor failed on the next one
                store.append(record)
                n_run += 1
            outside, others = _validity_warnings(outcome)
            if outside and beyond is not None and outcome.get("success"):  # as the summary lists them
                beyond.append((i, points[i].values, outside))
            else:
                others = list(outcome.get("warnings") or ())
            for text in others:  # once per distinct message (the warnings filter)
                warnings.warn(TrimoptWarning(text), stacklevel=2)
            bar.update(record)
            if verbose:
                bar.write(_point_line(record))
    finally:
        if bar is not None:
            bar.close()
    return summarise(spec, store, n_resumed, n_run, time.perf_counter() - t_start, first, last or 0.0, pool,
                     len(walks))


def _executor_failed(pool, err: BaseException) -> TrimError:
    return TrimError(f"the {pool.name} executor failed ({type(err).__name__}: {err}); the finished points are "
                     "saved, continue with --resume")


def _submit(pool, task) -> None:
    try:
        pool.submit(task)
    except Exception as err:
        raise _executor_failed(pool, err) from err


def _point_line(rec: dict) -> str:
    params = " ".join(f"{k}={v}" for k, v in rec["parameters"].items())
    src = f" from {rec['warm_from']}" if rec.get("warm_start") else ""
    cold = f", cold {rec['iterations_cold']}" if rec.get("iterations_cold") is not None and rec["warm_start"] else ""
    return (f"point {rec['point']:4d} [{params}]: {rec['status']}, {rec['iterations']} it ({rec['start']}{src}"
            f"{cold}), {rec['wall_time'] * 1e3:.1f} ms" + ("" if rec["success"] else f": {rec['message']}"))


def format_summary(summary: SweepSummary) -> str:
    """A few human-readable lines about a finished sweep."""
    s = summary
    lines = [f"sweep {s.name!r}: {s.n_ok}/{s.n_points} points trimmed, {s.n_failed} failed "
             f"({s.n_run} solved now, {s.n_resumed} resumed; {s.executor}, {s.workers} worker(s), {s.chunks} chunk(s))"]
    saved = s.iterations_saved
    if s.iterations_cold is not None and saved is not None:
        pct = 100.0 * saved / s.iterations_cold if s.iterations_cold else 0.0
        lines.append(f"iterations: {s.iterations_warm_compared} with warm starts vs {s.iterations_cold} cold "
                     f"(saved {saved}, {pct:.0f}%; {s.n_warm} warm-started points)")
    else:
        lines.append(f"iterations: {s.iterations} ({s.n_warm} warm-started points; no cold reference, "
                     f"use --compare-cold)")
    rate = "" if s.steady_rate is None else f", steady {s.steady_rate:.1f} points/s"
    lines.append(f"wall time {s.wall_time:.2f} s{rate}")
    for f in s.failed[:20]:
        params = " ".join(f"{k}={v}" for k, v in f["parameters"].items())
        lines.append(f"  FAILED point {f['point']} [{params}]: {f['status']}: {f['message']}")
    if len(s.failed) > 20:
        lines.append(f"  … and {len(s.failed) - 20} more failed points")
    if s.outside_validity:
        lines.append(f"{len(s.outside_validity)} trimmed point(s) lie beyond the aircraft's validity limits "
                     "([limits] alpha_deg, CL_max):")
        for o in s.outside_validity[:10]:
            params = " ".join(f"{k}={v}" for k, v in o["parameters"].items())
            lines.append(f"  point {o['point']} [{params}]: {'; '.join(o['validity'])}")
        if len(s.outside_validity) > 10:
            lines.append(f"  … and {len(s.outside_validity) - 10} more")
    if s.loads is not None:
        lines.extend(loads_lines(s.loads))
    lines.append(f"results: {s.paths['csv']}, {s.paths['jsonl']}")
    return "\n".join(lines)


__all__ = ["DEFAULT_OUTPUTS", "SweepSummary", "check_sweep", "columns_for", "format_summary", "run_sweep",
           "summarise"]
