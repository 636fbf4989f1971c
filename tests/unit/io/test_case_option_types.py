"""A value of the wrong type in a case or sweep file (or an override from Python or ``--set``) is a ModelError
naming the file and the full key, in every table: ``[coupling]``, ``[newton]``, ``[ipopt]``, ``[continuation]``,
``[condition]``, ``[trim.initial]``, ``[trim.max_step]`` and the other ``[trim.*]`` tables; nothing of it is
applied (the overrides and the next load of the file are untouched)."""

import copy
import warnings
from pathlib import Path

import pytest

from trimopt.case import load_case
from trimopt.cli.common import parse_assignments
from trimopt.errors import ModelError
from trimopt.fsi.iteration import CouplingOptions
from trimopt.study.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[3]
CASES = ROOT / "models" / "cases"
ELASTIC = CASES / "transport_cruise_elastic.toml"
RIGID = CASES / "linear_cruise.toml"


def refused(path, overrides, key):
    """The ModelError of ``load_case(path, overrides=...)``; it names the file and ``key``, the overrides are left
    as given."""
    before = copy.deepcopy(overrides)
    with pytest.raises(ModelError) as info:
        load_case(path, overrides=overrides)
    assert info.value.key == key
    assert f"{path}, key '{key}'" in str(info.value)
    assert overrides == before
    return info.value


def test_a_string_tolerance_from_python_names_the_coupling_key():
    """The reported case: a string for a float option was a TypeError naming the table ('coupling')."""
    err = refused(ELASTIC, {"coupling.tol_displacement": "1e-6"}, "coupling.tol_displacement")
    assert err.detail == "expected a number, got '1e-6' (a string)"
    # nothing half-applied: the next load of the file has the file's own value
    assert load_case(ELASTIC).model.aero.options.tol_displacement == 1e-8


def test_a_string_tolerance_in_the_file(tmp_path):
    text = ELASTIC.read_text().replace('aircraft = "../transport.toml"',
                                       f'aircraft = "{(ROOT / "models" / "transport.toml").as_posix()}"')
    path = tmp_path / "elastic.toml"
    path.write_text(text.replace("tol_displacement = 1e-8", 'tol_displacement = "1e-6"'))
    with pytest.raises(ModelError) as info:
        load_case(path)
    assert str(info.value) == f"{path}, key 'coupling.tol_displacement': expected a number, got '1e-6' (a string)"


@pytest.mark.parametrize("overrides, key, detail", [
    ({"coupling.max_iterations": 2.5}, "coupling.max_iterations", "fractional part"),
    ({"coupling.max_iterations": True}, "coupling.max_iterations", "(a boolean)"),
    ({"coupling.max_iterations": 0}, "coupling.max_iterations", ">= 1"),
    ({"coupling.aitken": 1}, "coupling.aitken", "expected true or false"),
    ({"coupling.acceleration": "iqn"}, "coupling.acceleration", "['aitken', 'iqn-ils', 'none']"),
    ({"coupling.predictor": 0}, "coupling.predictor", "['linear', 'none']"),
    ({"coupling.divergence_factor": "10"}, "coupling.divergence_factor", "(a string)"),
    ({"coupling.tol_coefficients": -1.0}, "coupling.tol_coefficients", "must be positive"),
    ({"coupling.reuse": [4]}, "coupling.reuse", "expected an integer"),
])
def test_coupling_table(overrides, key, detail):
    assert detail in refused(ELASTIC, overrides, key).detail


@pytest.mark.parametrize("overrides, key, detail", [
    ({"newton.tol_quality": "1e-6"}, "newton.tol_quality", "expected a number, got '1e-6' (a string)"),
    ({"newton.max_iterations": 2.5}, "newton.max_iterations", "fractional part"),
    ({"newton.jacobian": 1}, "newton.jacobian", "expected one of ['ad', 'fd', 'surrogate'], got 1"),
    ({"newton.jacobian": "exact"}, "newton.jacobian", "expected one of ['ad', 'fd', 'surrogate'], got 'exact'"),
    ({"ipopt.tol": "1e-8"}, "ipopt.tol", "(a string)"),
    ({"ipopt.hessian": "bfgs"}, "ipopt.hessian", "['exact', 'limited-memory']"),
    ({"ipopt.objective": 3}, "ipopt.objective", "expected a string"),
    ({"ipopt.print_level": "5"}, "ipopt.print_level", "expected an integer"),
])
def test_solver_tables(overrides, key, detail):
    assert detail in refused(RIGID, overrides, key).detail


@pytest.mark.parametrize("overrides, key", [
    ({"condition.mach": "0.7"}, "condition.mach"),
    ({"condition.mach": [0.7]}, "condition.mach"),  # was a TypeError from the atmosphere
    ({"condition.altitude": "8000"}, "condition.altitude"),
    ({"condition.gamma_deg": "2"}, "condition.gamma_deg"),
    ({"trim.initial.alpha_deg": "2"}, "trim.initial.alpha_deg"),
    ({"trim.initial.alpha_deg": [2]}, "trim.initial.alpha_deg"),  # was 'trim.initial.alpha', the value in rad
    ({"trim.max_step.alpha_deg": "3"}, "trim.max_step.alpha_deg"),
    ({"trim.max_step.alpha_deg": [1, 3]}, "trim.max_step.alpha_deg"),  # was a TypeError
    ({"trim.output_scale.CL": [1]}, "trim.output_scale.CL"),  # was a TypeError
    ({"trim.input_scale.thrust": "1e4"}, "trim.input_scale.thrust"),
    ({"trim.targets.gamma": "0"}, "trim.targets.gamma"),
    ({"trim.bounds.alpha_deg": 5}, "trim.bounds.alpha_deg"),  # was 'trim.bounds.alpha', the value in rad
    ({"trim.bounds.alpha_deg": [-5, "15"]}, "trim.bounds.alpha_deg"),
])
def test_condition_and_trim_tables_quote_the_value_as_written(overrides, key):
    err = refused(RIGID, overrides, key)
    assert repr(overrides[key]) in err.detail or repr(overrides[key][-1]) in err.detail


def test_set_values_are_converted_and_pass():
    """``--set KEY=VALUE`` parses VALUE as a TOML literal: numbers, booleans and (unquoted) words arrive typed,
    and pass the same checks."""
    overrides = parse_assignments(["coupling.tol_displacement=1e-6", "coupling.max_iterations=50",
                                   "coupling.relaxation=1", "coupling.aitken=false", "coupling.acceleration=aitken",
                                   "newton.jacobian=fd", "newton.tol_quality=1e-9", "ipopt.hessian=limited-memory",
                                   "trim.initial.alpha_deg=1.5", "condition.mach=0.8"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        case = load_case(ELASTIC, overrides=overrides)
    assert case.model.aero.options == CouplingOptions(
        max_iterations=50, tol_coefficients=1e-10, tol_displacement=1e-6, relaxation=1.0, aitken=False,
        acceleration="aitken")
    assert (case.newton.jacobian, case.newton.tol_quality, case.ipopt.hessian) == ("fd", 1e-9, "limited-memory")
    assert case.condition.mach == 0.8
    with pytest.raises(ModelError) as info:  # a quoted number stays a string, and is refused by its key
        load_case(ELASTIC, overrides=parse_assignments(["coupling.tol_displacement='1e-6'"]))
    assert info.value.key == "coupling.tol_displacement"


@pytest.mark.parametrize("line, key, detail", [
    ("warm_start = 1", "continuation.warm_start", "expected true or false"),
    ('chunks = "2"', "continuation.chunks", "(a string)"),
    ("chunks = 2.5", "continuation.chunks", "fractional part"),
    ("along = 3", "continuation.along", "expected a string"),
    ("predictor = 1", "continuation.predictor", "expected a string"),
])
def test_sweep_continuation_table(tmp_path, line, key, detail):
    path = tmp_path / "sweep.toml"
    path.write_text(f'case = "{RIGID.as_posix()}"\n[continuation]\n{line}\n'
                    '[[parameters]]\nkey = "condition.mach"\nvalues = [0.5, 0.6]\n')
    with pytest.raises(ModelError) as info:
        load_sweep(path)
    assert info.value.key == key and f"{path}, key '{key}'" in str(info.value)
    assert detail in info.value.detail
