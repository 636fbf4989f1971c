"""Case files: shipped cases load; malformed cases name the file and the key."""

from pathlib import Path

import numpy as np
import pytest

from trimopt.case import load_case
from trimopt.errors import ModelError

CASES = Path(__file__).resolve().parents[3] / "models" / "cases"

GOOD = """
aircraft = "{aircraft}"
solver = "newton"
[model]
dof = 3
[condition]
type = "cruise"
mach = 0.6
altitude = 8000.0
"""


def write(tmp_path, extra="", base=GOOD):
    path = tmp_path / "case.toml"
    path.write_text(base.format(aircraft=(CASES.parent / "linear_demo.toml").as_posix()) + extra)
    return path


def test_shipped_cases_load():
    for name in ("linear_cruise", "linear_cruise_2x2", "linear_climb", "linear_climb_beyond_thrust"):
        case = load_case(CASES / f"{name}.toml")
        assert case.problem.n >= 2


def test_deg_keys_convert(tmp_path):
    case = load_case(write(tmp_path, "[trim.initial]\nalpha_deg = 2.0\n[trim.bounds]\nalpha_deg = [-5, 15]\n"))
    p = case.problem
    assert p.z0[0] == pytest.approx(np.radians(2.0))
    assert (p.lower[0], p.upper[0]) == pytest.approx((np.radians(-5), np.radians(15)))


@pytest.mark.parametrize(
    "extra, key",
    [
        ("[trim.initial]\nthrust_deg = 3.0\n", "trim.initial.thrust_deg"),
        ("[trim.initial]\nalpha = 0.1\nalpha_deg = 2.0\n", "trim.initial.alpha_deg"),
        ("[trim]\ninputs = ['alpha', 'flaps']\n", "trim.inputs"),
        ("[trim.targets]\nlift = 1.0\n", "trim.targets"),
        ("[trim.bounds]\nalpha_deg = [10.0]\n", "trim.bounds.alpha_deg"),  # the key as written
        ("[newton]\nmax_iter = 3\n", "newton.max_iter"),
        ("[newton]\njacobian = 'symbolic'\n", "newton.jacobian"),
        ("[trim.max_step]\nV = 3.0\n", "trim.max_step.V"),
        ("[extra]\nx = 1\n", "extra"),
    ],
)
def test_malformed_case(tmp_path, extra, key):
    path = write(tmp_path, extra)
    with pytest.raises(ModelError) as info:
        load_case(path)
    assert info.value.key == key
    assert str(path) in str(info.value)


def test_bad_condition_and_aircraft(tmp_path):
    base = GOOD.replace('type = "cruise"', 'type = "loop"')
    with pytest.raises(ModelError) as info:
        load_case(write(tmp_path, base=base))
    assert info.value.key == "condition.type"
    base = GOOD.replace("{aircraft}", "nowhere.toml")
    (tmp_path / "c.toml").write_text(base)
    with pytest.raises(ModelError) as info:
        load_case(tmp_path / "c.toml")
    assert info.value.key == "aircraft"
    base = GOOD.replace("mach = 0.6", "mach = 0.6\nV = 200.0")
    with pytest.raises(ModelError) as info:
        load_case(write(tmp_path, base=base))
    assert info.value.key == "condition"
    base = GOOD.replace("altitude = 8000.0", "altitude = 30000.0")
    with pytest.raises(ModelError, match="ISA"):
        load_case(write(tmp_path, base=base))


@pytest.mark.parametrize(
    "extra, key",
    [
        ("[newton]\nmax_backtracks = 2.5\n", "newton.max_backtracks"),
        ("[newton]\nmax_iterations = 'x'\n", "newton.max_iterations"),
        ("[newton]\nrcond = true\n", "newton.rcond"),
        ("[ipopt]\nprint_level = 'x'\n", "ipopt.print_level"),
        ("[ipopt]\nipopt = 5\n", "ipopt.ipopt"),
        ("[ipopt.ipopt]\nmu_init = [1]\n", "ipopt.ipopt.mu_init"),
    ],
)
def test_malformed_solver_options(tmp_path, extra, key):
    """Review findings H3/H4: wrongly typed solver options are ModelErrors naming the option."""
    with pytest.raises(ModelError) as info:
        load_case(write(tmp_path, extra))
    assert info.value.key == key


def test_more_bad_inputs(tmp_path):
    """dof = 6.0, n_modes = 'x', a directory as aircraft, an unknown Ipopt option: ModelError, not a traceback."""
    with pytest.raises(ModelError) as info:
        load_case(write(tmp_path, base=GOOD.replace("dof = 3", "dof = 6.0")))
    assert info.value.key == "model.dof"
    with pytest.raises(ModelError) as info:
        load_case(write(tmp_path, base=GOOD.replace("dof = 3", "dof = 3\nn_modes = 'x'")))
    assert info.value.key == "model.n_modes"
    (tmp_path / "c.toml").write_text(GOOD.replace("{aircraft}", tmp_path.as_posix()))
    with pytest.raises(ModelError, match="cannot read"):
        load_case(tmp_path / "c.toml")
    case = load_case(write(tmp_path, "[ipopt.ipopt]\nbogus_option = 1\n"))
    with pytest.raises(ModelError) as info:
        case.run("ipopt")
    assert info.value.key == "ipopt.ipopt"


def test_one_sided_bounds(tmp_path):
    """[trim.bounds] alpha_deg = [-inf, 10] is a one-sided bound."""
    case = load_case(write(tmp_path, "[trim.bounds]\nalpha_deg = [-inf, 10.0]\n"))
    i = case.problem.trim_inputs.index("alpha")
    assert case.problem.lower[i] == -np.inf and case.problem.upper[i] == pytest.approx(np.radians(10))
    assert case.run().success
