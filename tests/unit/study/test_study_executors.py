"""The worker function: warm starts by name, failures recorded instead of raised."""

from pathlib import Path

import pytest

from trimopt.errors import ModelError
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
