"""Sweeps on local processes and Dask equal the serial run; warm starts save iterations; a failed point
is recorded and the sweep goes on."""

import json
from pathlib import Path

import pytest

from trimopt.study import load_records, result_paths, run_sweep
from trimopt.study.executors import SerialExecutor
from trimopt.study.sweep import resolve_overrides

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "models" / "cases"


def sweep_file(tmp_path, body, case="linear_cruise.toml", name="s.toml"):
    path = tmp_path / name
    path.write_text(f'case = "{(CASES / case).as_posix()}"\n' + body)
    return path


GRID = """
[[parameters]]
key = "condition.mach"
range = [0.45, 0.75, 6]
[[parameters]]
key = "condition.altitude"
values = [5000.0, 10000.0]
"""


def by_point(stem):
    return {r["point"]: r for r in load_records(stem)}


def assert_same(a, b, tol=1e-12):
    assert a.keys() == b.keys()
    for i in a:
        ra, rb = a[i], b[i]
        assert (ra["success"], ra["warm_from"], ra["iterations"]) == (rb["success"], rb["warm_from"], rb["iterations"])
        for part in ("inputs", "outputs"):
            for name, value in ra["result"][part].items():
                assert rb["result"][part][name] == pytest.approx(value, rel=tol, abs=tol), (i, name)


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("grid")
    path = sweep_file(tmp, GRID)
    summary = run_sweep(path, tmp / "serial", chunks=2, compare_cold=True)
    return path, summary, by_point(tmp / "serial")


def test_local_processes_equal_the_serial_run(grid, tmp_path):
    path, _, serial = grid
    summary = run_sweep(path, tmp_path / "local", workers=2, compare_cold=True)
    assert summary.executor == "local" and summary.workers == 2 and summary.chunks == 2
    assert summary.success and summary.n_ok == 12
    records = by_point(tmp_path / "local")
    assert len({r["worker"] for r in records.values()}) == 2  # both processes did work
    assert_same(serial, records)


def test_dask_local_cluster_equals_the_local_run(grid, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    path, _, serial = grid
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        summary = run_sweep(path, tmp_path / "dask", executor="dask", scheduler=cluster.scheduler_address,
                            compare_cold=True)
    assert summary.executor == "dask" and summary.chunks == 2 and summary.success
    assert_same(serial, by_point(tmp_path / "dask"))


@pytest.mark.parametrize("warm", [False, True])
def test_local_workers_walk_their_chunks_and_equal_the_serial_run(grid, tmp_path, monkeypatch, warm):
    """Local processes are given the sweep's check (one of them), then one walk per chunk, and no single
    point: the driver checks nothing itself, every start is predicted in the worker, and the records
    (starts, sources, iterations, results) equal the serial run's, every point once."""
    import trimopt.study.runner as runner
    from trimopt.study.tasks import ChunkWalk

    path, _, serial_warm = grid
    if warm:
        serial = serial_warm
    else:
        run_sweep(path, tmp_path / "serial_cold", chunks=2, warm_start=False)
        serial = by_point(tmp_path / "serial_cold")
    from trimopt.study.check import SweepCheck

    submitted = []
    checked = []
    real_submit, real_check, real_submit_check = runner._submit, runner.check_sweep, runner._submit_check

    def submit(pool, task):
        submitted.append(type(task))
        return real_submit(pool, task)

    def submit_check(pool, task):
        submitted.append(type(task))
        return real_submit_check(pool, task)

    def check(*args, **kwargs):  # in this process (a worker forked from it calls the check module's own)
        checked.append(True)
        return real_check(*args, **kwargs)

    monkeypatch.setattr(runner, "_submit", submit)
    monkeypatch.setattr(runner, "_submit_check", submit_check)
    monkeypatch.setattr(runner, "check_sweep", check)
    local = run_sweep(path, tmp_path / "local", workers=2, warm_start=warm, compare_cold=warm)
    assert local.success and local.n_ok == 12 and local.n_warm == (10 if warm else 0)
    assert submitted == [SweepCheck, ChunkWalk, ChunkWalk] and not checked
    records = by_point(tmp_path / "local")
    assert len({r["worker"] for r in records.values()}) == 2
    assert_same(serial, records)
    assert [records[i]["start"] for i in sorted(records)] == [serial[i]["start"] for i in sorted(serial)]


def test_a_driver_walked_cold_sweep_keeps_two_points_in_flight_per_chunk(grid, tmp_path, monkeypatch):
    """An executor that does not run walks (serial, Dask) is fed by the driver: without warm starts a
    chunk's next point is queued before its last one returns (COLD_IN_FLIGHT), with them one at a time
    (the next start needs it solved)."""
    import trimopt.study.runner as runner

    path, _, _ = grid
    for warm, depth in ((False, runner.COLD_IN_FLIGHT), (True, 1)):
        most = [0]
        queued: set = set()
        real = runner._submit

        def submit(pool, task, queued=queued, most=most, real=real):
            queued.add(task.point)
            most[0] = max(most[0], len(queued))
            return real(pool, task)

        real_done = SerialExecutor.next_done

        def next_done(self, queued=queued, real_done=real_done):
            task, outcome = real_done(self)
            queued.discard(task.point)
            return task, outcome

        monkeypatch.setattr(runner, "_submit", submit)
        monkeypatch.setattr(SerialExecutor, "next_done", next_done)
        s = run_sweep(path, tmp_path / f"serial_{warm}", chunks=2, warm_start=warm)
        monkeypatch.undo()
        assert s.success and s.n_ok == 12
        assert most[0] == 2 * depth  # two chunks
        lines = result_paths(tmp_path / f"serial_{warm}")["jsonl"].read_text().splitlines()
        chunks = [json.loads(line)["chunk"] for line in lines]
        assert chunks[:2] == [0, 1]  # every chunk's first point before any chunk's second


def test_warm_starts_reduce_newton_iterations(grid, tmp_path):
    path, summary, serial = grid
    assert summary.n_warm == 10  # every point but the first of each chunk
    assert summary.iterations_warm_compared < summary.iterations_cold
    assert summary.iterations_saved == summary.iterations_cold - summary.iterations_warm_compared > 0
    cold = run_sweep(path, tmp_path / "cold", chunks=2, warm_start=False)
    assert cold.n_warm == 0 and cold.iterations == summary.iterations_cold
    assert summary.iterations < cold.iterations
    # warm and cold starts converge to the same trim
    for i, r in by_point(tmp_path / "cold").items():
        for name, value in r["result"]["inputs"].items():
            assert serial[i]["result"]["inputs"][name] == pytest.approx(value, rel=1e-7, abs=1e-9)


def test_impossible_points_are_recorded_and_the_sweep_goes_on(tmp_path):
    path = sweep_file(tmp_path, """
mode = "list"
[[parameters]]
name = "gamma_deg"
key = "condition.gamma_deg"
values = [2.0, 12.0, -1.0, 3.0]
""", case="linear_climb_beyond_thrust.toml")
    summary = run_sweep(path, tmp_path / "fail")
    assert not summary.success and summary.n_ok == 2 and summary.n_failed == 2
    recs = by_point(tmp_path / "fail")
    assert [recs[i]["success"] for i in range(4)] == [True, False, False, True]
    assert recs[1]["status"] == "bound_blocked" and "thrust" in recs[1]["message"]
    assert recs[2]["status"] == "bad_input" and recs[2]["result"] is None
    assert recs[2]["error"]["type"] == "ModelError" and "climb needs gamma > 0" in recs[2]["message"]
    assert {f["point"] for f in summary.failed} == {1, 2}
    # a warm start that fails is retried cold before the point is given up
    assert recs[1]["start"] in ("cold", "cold_retry")


def test_bad_parameter_key_is_a_model_error_naming_the_sweep(tmp_path):
    from trimopt.errors import ModelError

    path = sweep_file(tmp_path, '[[parameters]]\nkey = "condition.mahc"\nvalues = [0.5, 0.6]\n')
    with pytest.raises(ModelError) as info:
        run_sweep(path, tmp_path / "bad")
    assert info.value.file == str(path.resolve()) and info.value.key == "parameters[0].key"
    assert "condition.mahc" in str(info.value)
    assert not (tmp_path / "bad.jsonl").exists()


def test_retargetable_keys_are_checked_without_loading_the_case_again(tmp_path, monkeypatch):
    """One load for the check of a grid over retargetable keys; a retargetable key none of whose values
    reads is still refused before any work, naming the parameter."""
    import trimopt.study.check as check
    import trimopt.study.reuse as reuse
    import trimopt.study.runner as runner
    from trimopt.errors import ModelError

    loads = []
    real = check.load_case

    def counting(*args, **kwargs):
        loads.append(kwargs.get("overrides"))
        return real(*args, **kwargs)

    monkeypatch.setattr(check, "load_case", counting)
    monkeypatch.setattr(reuse, "load_case", counting)
    spec = runner.load_sweep(sweep_file(tmp_path, GRID))
    case = runner.check_sweep(spec)
    assert len(loads) == 1 and case.problem.trim_inputs
    # loaded at the first point (linear aerodynamics: every key retargetable, the base Mach number not swept),
    # where the points start: the condition of a fresh load of that point, bit for bit
    first = spec.points()[0]
    fresh = real(spec.case, overrides=resolve_overrides(spec, first.overrides))
    assert case.condition == fresh.condition and case.problem.condition == fresh.problem.condition
    # values that read but that load_case refuses (unknown target, initial value out of its bounds)
    for body, key in (('key = "trim.targets.bogus"\nvalues = [0.0, 1.0]', "parameters[0].key"),
                      ('key = "trim.initial.alpha_deg"\nvalues = [50.0, 60.0]', "parameters[0].key")):
        bad = sweep_file(tmp_path, f"[[parameters]]\n{body}\n", name="t.toml")
        with pytest.raises(ModelError) as info:
            runner.check_sweep(runner.load_sweep(bad))
        assert info.value.key == key
    path = sweep_file(tmp_path, '[[parameters]]\nkey = "condition.mach"\nvalues = ["fast", "slow"]\n', name="b.toml")
    for workers in (1, 2):  # the first point of each chunk is already running when the check fails
        with pytest.raises(ModelError) as info:
            run_sweep(path, tmp_path / "bad", workers=workers)
        assert info.value.key == "parameters[0].key" and "no value of 'mach'" in str(info.value)
        assert not (tmp_path / "bad.jsonl").exists()
    import multiprocessing

    assert not [p for p in multiprocessing.active_children() if p.name == "trimopt-sweep-worker"]


@pytest.mark.parametrize(("machs", "loaded"), [("[0.6, 0.85]", 0.85), ("[0.6, 0.7]", 0.6), ("[0.7, 0.6]", 0.7)])
def test_a_mach_sweep_of_a_symbolic_vlm_is_checked_by_one_load_at_a_mach_it_sweeps(tmp_path, monkeypatch, machs,
                                                                                     loaded):
    """One load proves the key: at the base case's Mach number where the sweep holds it (the transport's case
    is at Mach 0.85), else at the first point's, never a case at a Mach number no point uses (that was a
    second load); the case is left there, where the points start from it."""
    import trimopt.study.check as check
    import trimopt.study.reuse as reuse
    import trimopt.study.runner as runner

    loads = []
    real = check.load_case

    def counting(*args, **kwargs):
        loads.append((kwargs.get("overrides") or {}).get("condition.mach"))
        return real(*args, **kwargs)

    monkeypatch.setattr(check, "load_case", counting)
    monkeypatch.setattr(reuse, "load_case", counting)
    path = sweep_file(tmp_path, f'[[parameters]]\nkey = "condition.mach"\nvalues = {machs}\n',
                      case="transport_cruise_6dof.toml")
    case = runner.check_sweep(runner.load_sweep(path))
    assert loads == [loaded]
    assert case.condition.mach == pytest.approx(loaded, rel=1e-12)


def test_a_sweep_whose_first_point_is_invalid_is_checked_key_by_key(tmp_path):
    """The one-load check falls back to the base case and the keys one by one when its point does not load:
    a valid later value still proves the key, and a key with no valid value is named."""
    import trimopt.study.runner as runner
    from trimopt.errors import ModelError

    ok = sweep_file(tmp_path, '[[parameters]]\nkey = "trim.initial.alpha_deg"\nvalues = [60.0, 2.0]\n')
    assert runner.check_sweep(runner.load_sweep(ok)).problem.trim_inputs
    bad = sweep_file(tmp_path, '[[parameters]]\nkey = "trim.initial.alpha_deg"\nvalues = [60.0, 70.0]\n',
                     name="bad.toml")
    with pytest.raises(ModelError) as info:
        runner.check_sweep(runner.load_sweep(bad))
    assert info.value.key == "parameters[0].key" and "no value of 'alpha_deg'" in str(info.value)


def test_the_one_load_check_accepts_and_refuses_as_the_base_case_check(tmp_path):
    """Acceptance does not change with the one-load check: a base case that does not load is refused unless one
    of the first five points loads, even when a later point (which ``check_point`` does not take) would; a
    point whose load raises something other than a ModelError falls back to the base case (the sweep runs,
    that point recorded as an error)."""
    import trimopt.study.runner as runner
    from trimopt.errors import ModelError

    text = (CASES / "linear_cruise.toml").read_text()
    bad = tmp_path / "bad_start.toml"  # its initial alpha outside its bounds [-10, 20] deg: the base case is refused
    bad.write_text(text.replace('aircraft = "../linear_demo.toml"', f'aircraft = "{(CASES.parent / "linear_demo.toml").as_posix()}"')
                   .replace("alpha_deg = 0.0", "alpha_deg = 60.0", 1))
    late = tmp_path / "late.toml"
    late.write_text(f'case = "{bad.as_posix()}"\nmode = "list"\n[[parameters]]\nkey = "condition.mach"\n'
                    'values = [0.5, 0.5, 0.5, 0.5, 0.5, 0.6]\n[[parameters]]\nkey = "trim.initial.alpha_deg"\n'
                    'values = [60.0, 60.0, 60.0, 60.0, 60.0, 2.0]\n')
    with pytest.raises(ModelError) as info:
        runner.check_sweep(runner.load_sweep(late))
    assert info.value.key == "case" and "base case" in str(info.value)
    tiny = sweep_file(tmp_path, '[[parameters]]\nkey = "condition.mach"\nvalues = [1e-300, 0.7]\n', name="tiny.toml")
    for workers in (1, 2):
        summary = run_sweep(tiny, tmp_path / f"tiny{workers}", workers=workers, fsync=False)
        records = by_point(tmp_path / f"tiny{workers}")
        assert summary.n_points == 2 and records[1]["success"] and records[0]["status"] == "error"


def test_bad_output_name_is_a_model_error(tmp_path):
    from trimopt.errors import ModelError

    path = sweep_file(tmp_path, 'outputs = ["CL", "lift"]\n' + GRID)
    with pytest.raises(ModelError) as info:
        run_sweep(path, tmp_path / "bad")
    assert info.value.key == "outputs" and "'lift'" in str(info.value)


@pytest.mark.parametrize("workers", [1, 2])
def test_points_are_timed_where_they_finish(grid, tmp_path, monkeypatch, workers):
    """time_to_first and the steady rate take a point's finish from the worker's clock (its outcome may be
    read only after the sweep is checked); an executor whose clock is not the driver's is timed on receipt."""
    import multiprocessing
    import time
    import types

    import trimopt.study.executors as executors

    if workers > 1 and multiprocessing.get_start_method() != "fork":
        pytest.skip("the workers' clock is patched in the driver: only forked workers inherit it")
    path, _, _ = grid
    ahead = time.time() + 1000.0  # the workers' clock, 1000 s ahead of the driver's
    monkeypatch.setattr(executors, "time", types.SimpleNamespace(time=lambda: ahead, perf_counter=time.perf_counter,
                                                                 sleep=time.sleep))
    s = run_sweep(path, tmp_path / "ahead", workers=workers, chunks=2)
    assert s.success and 999.0 < s.time_to_first < 1001.0
    assert all(r["finished_at"] == ahead for r in load_records(tmp_path / "ahead"))  # recorded as it ran
    pool = SerialExecutor if workers == 1 else executors.ProcessExecutor
    monkeypatch.setattr(pool, "shares_clock", False)
    s = run_sweep(path, tmp_path / "received", workers=workers, chunks=2, overwrite=True)
    assert s.success and 0.0 < s.time_to_first < s.wall_time


#: The transport (built at Mach 0.85) over 2 altitudes x 6 Mach numbers, walked along Mach lines.
MACH_LINES = """
[continuation]
along = "mach"
[[parameters]]
key = "condition.altitude"
values = [9000.0, 11000.0]
[[parameters]]
key = "condition.mach"
values = [0.6, 0.65, 0.7, 0.75, 0.8, 0.85]
"""


def test_a_sweep_along_mach_lines_loads_each_mach_number_once(tmp_path):
    """Walked along Mach lines, a symbolic-VLM sweep comes back over the Mach numbers of the last line: the
    worker keeps a case per Mach number, so each is loaded once (the case's own Mach number, 0.85, by the
    check); with four cases kept it loaded 0.65 and 0.6 again on the way back."""
    path = sweep_file(tmp_path, MACH_LINES, case="transport_cruise_6dof.toml")
    s = run_sweep(path, tmp_path / "mach_lines", chunks=1)
    recs = load_records(tmp_path / "mach_lines")
    assert s.success and len(recs) == 12
    loaded = sorted(r["parameters"]["mach"] for r in recs if not r["reused"])
    assert loaded == [0.6, 0.65, 0.7, 0.75, 0.8]


def test_two_workers_along_mach_lines_each_load_only_their_own_mach_numbers(tmp_path):
    """Lines along the Mach number of a symbolic VLM are cut across: each of two workers solves its own
    half of every line, so each loads its 3 Mach numbers once (6 loads, not 12), and the worker holding
    the case's own Mach number (0.85) ran the sweep's check, whose case its points move (5 loads). The
    records equal a serial run of the same plan."""
    path = sweep_file(tmp_path, MACH_LINES, case="transport_cruise_6dof.toml")
    s = run_sweep(path, tmp_path / "two", workers=2, chunks=2)
    recs = load_records(tmp_path / "two")
    assert s.success and len(recs) == 12
    machs = [{r["parameters"]["mach"] for r in recs if r["chunk"] == c} for c in (0, 1)]
    assert machs == [{0.6, 0.65, 0.7}, {0.75, 0.8, 0.85}]
    loaded = [sorted(r["parameters"]["mach"] for r in recs if r["chunk"] == c and not r["reused"]) for c in (0, 1)]
    assert loaded == [[0.6, 0.65, 0.7], [0.75, 0.8]]
    run_sweep(path, tmp_path / "one", workers=1, chunks=2)
    # to round-off: the workers factorise with one BLAS thread, this process with its default (up to 2e-12
    # apart; equal bit for bit with OPENBLAS_NUM_THREADS=1)
    assert_same(by_point(tmp_path / "one"), by_point(tmp_path / "two"), tol=1e-10)


def test_outcomes_that_arrive_while_a_worker_checks_the_sweep_are_kept(grid, tmp_path, monkeypatch):
    """The other worker walks its chunk while one checks (slowly here): the driver keeps the outcomes it
    reads meanwhile and writes every point once, equal to the serial run."""
    import time

    from trimopt.study import load_sweep
    from trimopt.study.check import SweepCheck, check_chunk

    if multiprocessing_start() != "fork":
        pytest.skip("the slow check is patched into forked workers")
    path, _, serial = grid
    real = SweepCheck.run

    def slow(self, cache=None):
        time.sleep(1.0)
        return real(self, cache)

    monkeypatch.setattr(SweepCheck, "run", slow)
    local = run_sweep(path, tmp_path / "slow", workers=2, compare_cold=True)
    assert local.success and local.n_ok == 12
    records = by_point(tmp_path / "slow")
    assert_same(serial, records)
    spec = load_sweep(path)
    checking = check_chunk(spec, spec.points(), json.loads(result_paths(tmp_path / "slow")["meta"].read_text())["chunks"])
    other = [r["finished_at"] for r in records.values() if r["chunk"] != checking]
    assert other and max(other) < min(r["finished_at"] for r in records.values() if r["chunk"] == checking)


def test_a_worker_lost_during_the_check_stops_the_sweep_cleanly(grid, tmp_path, monkeypatch):
    import multiprocessing
    import os

    from trimopt.errors import TrimError
    from trimopt.study.check import SweepCheck

    if multiprocessing_start() != "fork":
        pytest.skip("the crash is patched into forked workers")
    path, _, _ = grid
    monkeypatch.setattr(SweepCheck, "run", lambda self, cache=None: os._exit(3))
    with pytest.raises(TrimError, match="ended during the sweep's check"):
        run_sweep(path, tmp_path / "lost", workers=2)
    assert not (tmp_path / "lost.jsonl").exists()
    assert not [p for p in multiprocessing.active_children() if p.name == "trimopt-sweep-worker"]


def multiprocessing_start() -> str:
    import multiprocessing

    return multiprocessing.get_start_method()


def _slow_check(monkeypatch, seconds):
    import time

    from trimopt.study.check import SweepCheck

    real = SweepCheck.run

    def slow(self, cache=None):
        time.sleep(seconds)
        return real(self, cache)

    monkeypatch.setattr(SweepCheck, "run", slow)


def _mach_line(tmp_path, n):
    return sweep_file(tmp_path, f'[[parameters]]\nkey = "condition.mach"\nrange = [0.45, 0.75, {n}]\n', name="line.toml")


def test_a_worker_lost_while_another_checks_keeps_the_points_it_finished(tmp_path, monkeypatch):
    """Chunk 0 (the first Mach value, at which the check loads the case) checks, slowly; the other worker
    solves points 4 and 5 and dies at point 6 meanwhile: the sweep stops with that loss, and points 4 and 5,
    read during the check, are saved."""
    import os

    import trimopt.study.executors as executors
    from trimopt.errors import TrimError

    if multiprocessing_start() != "fork":
        pytest.skip("the crash is patched into forked workers")
    _slow_check(monkeypatch, 1.0)
    real = executors.solve_point
    monkeypatch.setattr(executors, "solve_point", lambda task: os._exit(7) if task.point == 6 else real(task))
    with pytest.raises(TrimError, match="ended before point 6 was done"):
        run_sweep(_mach_line(tmp_path, 8), tmp_path / "lost", workers=2)
    assert {r["point"] for r in load_records(tmp_path / "lost")} == {4, 5}


def test_with_more_chunks_than_workers_the_others_go_on_to_their_next_chunk_during_the_check(tmp_path, monkeypatch):
    """4 chunks on 2 workers, the check slowed to 1 s: the worker that does not check solves both its
    chunks before the checking worker's first point."""
    if multiprocessing_start() != "fork":
        pytest.skip("the slow check is patched into forked workers")
    _slow_check(monkeypatch, 1.0)
    path = _mach_line(tmp_path, 16)
    assert run_sweep(path, tmp_path / "four", workers=2, chunks=4).success
    records = load_records(tmp_path / "four")
    checker = {r["worker"] for r in records if r["chunk"] == 0}  # the chunk of the first Mach value checks
    other = [r["finished_at"] for r in records if r["worker"] not in checker]
    assert {r["chunk"] for r in records if r["worker"] not in checker} == {1, 3}
    assert max(other) < min(r["finished_at"] for r in records if r["worker"] in checker)
