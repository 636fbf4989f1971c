"""Case files: shipped cases load; malformed cases name the file and the key."""

from pathlib import Path

import numpy as np
import pytest

from trimopt.errors import ModelError
from trimopt.io.case_file import load_case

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
        ("[trim.bounds]\nalpha_deg = [10.0]\n", "trim.bounds.alpha"),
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
