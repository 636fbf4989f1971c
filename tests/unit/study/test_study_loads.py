"""The loads envelope of a sweep (``loads = true``): the sweep-file key, the refusal of an aircraft without a
vortex lattice before any point runs, the columns of the surface halves and the envelope of the records."""

import math
from pathlib import Path

import numpy as np
import pytest

from trimopt.errors import ModelError
from trimopt.study.loads import column_name, loads_summary, surface_halves
from trimopt.study.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[3]
CASES = ROOT / "models" / "cases"
N_SWEEP = """
[[parameters]]
name = "n"
key = "condition.load_factor"
values = [1.0, 2.0]
"""


def write(tmp_path, text, case="transport_pullup.toml", name="sweep.toml"):
    path = tmp_path / name
    path.write_text(f'case = "{(CASES / case).as_posix()}"\n' + text)
    return path


def test_loads_key_is_an_opt_in_boolean(tmp_path):
    assert load_sweep(write(tmp_path, N_SWEEP)).loads is False
    assert load_sweep(write(tmp_path, "loads = true\n" + N_SWEEP)).loads is True
    with pytest.raises(ModelError) as info:
        load_sweep(write(tmp_path, 'loads = "yes"\n' + N_SWEEP))
    assert info.value.key == "loads" and info.value.file == str((tmp_path / "sweep.toml").resolve())


@pytest.mark.parametrize("extra", ["", '[overrides]\n"aircraft.aero.model" = "linear"\n'])
def test_loads_on_an_aircraft_without_a_lattice_is_refused_when_the_sweep_loads(tmp_path, extra):
    case = "linear_cruise.toml" if not extra else "transport_cruise.toml"
    path = write(tmp_path, "loads = true\n" + extra + "[[parameters]]\nkey = \"condition.mach\"\nvalues = [0.5]\n",
                 case=case)
    with pytest.raises(ModelError) as info:
        load_sweep(path)
    assert info.value.key == "loads" and "vortex-lattice" in str(info.value) and "'linear'" in str(info.value)


def test_a_swept_aero_model_with_a_linear_value_is_refused(tmp_path):
    path = write(tmp_path, 'loads = true\n[[parameters]]\nkey = "aircraft.aero.model"\nvalues = ["vlm", "linear"]\n',
                 case="transport_cruise.toml")
    with pytest.raises(ModelError) as info:
        load_sweep(path)
    assert info.value.key == "loads"


def test_reserved_names_include_the_loads_fields(tmp_path):
    for name in ("loads", "loads_error", "load_content"):
        with pytest.raises(ModelError) as info:
            load_sweep(write(tmp_path, f'[[parameters]]\nname = "{name}"\nvalues = [1]\n'))
        assert info.value.key == "parameters[0].name"


class _Lattice:
    """The three attributes surface_halves reads: a fin (one half) between two mirrored surfaces."""

    surface_names = ("wing", "fin", "tail")
    strip_surface = np.array([0, 0, 0, 0, 1, 1, 2, 2])
    strip_side = np.array([1, 1, -1, -1, 1, 1, -1, 1])


def test_surface_halves_in_section_load_order_with_units_in_the_columns():
    assert surface_halves(_Lattice()) == ["wing", "wing_mirror", "fin", "tail", "tail_mirror"]
    assert [column_name("wing_mirror", q) for q in ("shear", "bending", "torsion")] == [
        "wing_mirror_root_shear_N", "wing_mirror_root_bending_Nm", "wing_mirror_root_torsion_Nm"]


def _rec(point, n, shear=None, error=None, content="aerodynamic"):
    loads = None if shear is None else {"wing_root_shear_N": shear, "wing_root_bending_Nm": -shear * 10.0}
    return {"point": point, "parameters": {"n": n}, "success": True, "loads": loads, "loads_error": error,
            "load_content": None if loads is None else content}


def test_envelope_min_max_and_their_points():
    cols = ["wing_root_shear_N", "wing_root_bending_Nm"]
    recs = [_rec(3, 2.5, 7.0), _rec(0, 1.0, 2.0), _rec(1, 1.5, 7.0), _rec(2, 2.0, None, error="RuntimeError: x"),
            _rec(4, 3.0, -1.0, content="aerodynamic + wing inertia (n = 3.0000)"),
            {"point": 5, "parameters": {"n": 3.5}, "success": False, "result": None}]
    out = loads_summary(recs, cols)
    shear, bending = out["envelope"]["wing_root_shear_N"], out["envelope"]["wing_root_bending_Nm"]
    # a tie (points 1 and 3 at 7.0) goes to the lowest point
    assert (shear["max"], shear["max_point"], shear["max_parameters"]) == (7.0, 1, {"n": 1.5})
    assert (shear["min"], shear["min_point"], shear["min_parameters"]) == (-1.0, 4, {"n": 3.0})
    assert (bending["min"], bending["min_point"]) == (-70.0, 1)
    assert (bending["max"], bending["max_point"]) == (10.0, 4)
    assert out["n_points"] == 4 and out["n_failed"] == 1
    assert out["failed"] == [{"point": 2, "parameters": {"n": 2.0}, "message": "RuntimeError: x"}]
    assert out["content"] == ["aerodynamic", "aerodynamic + wing inertia (n = 3.0000)"]


def test_envelope_skips_values_that_are_not_finite_and_columns_without_any():
    recs = [_rec(0, 1.0, math.nan), _rec(1, 2.0, 5.0)]
    recs[1]["loads"].pop("wing_root_bending_Nm")
    recs[0]["loads"]["wing_root_bending_Nm"] = math.inf
    out = loads_summary(recs, ["wing_root_shear_N", "wing_root_bending_Nm"])
    assert out["envelope"] == {"wing_root_shear_N": {"min": 5.0, "min_point": 1, "min_parameters": {"n": 2.0},
                                                     "max": 5.0, "max_point": 1, "max_parameters": {"n": 2.0}}}
    assert loads_summary([], ["wing_root_shear_N"])["envelope"] == {}
