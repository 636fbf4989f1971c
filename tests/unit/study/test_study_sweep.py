"""Sweep files: parsing, grid/list expansion, indexed keys, and ModelErrors naming file and key."""

from pathlib import Path

import pytest

from trimopt.errors import ModelError
from trimopt.study.sweep import expand, load_sweep

ROOT = Path(__file__).resolve().parents[3]
CASE = ROOT / "models" / "cases" / "linear_cruise.toml"


def write(tmp_path, text, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(f'case = "{CASE.as_posix()}"\n' + text)
    return path


def test_grid_is_cartesian_product_in_c_order(tmp_path):
    spec = load_sweep(write(tmp_path, """
[[parameters]]
key = "condition.mach"
values = [0.5, 0.6]
[[parameters]]
name = "h"
key = "condition.altitude"
range = [4000, 8000, 3]
"""))
    assert spec.mode == "grid" and spec.shape == (2, 3) and spec.n_points == 6
    assert [p.name for p in spec.parameters] == ["mach", "h"]  # default name: last part of the key
    pts = expand(spec)
    assert [pt.values for pt in pts[:4]] == [{"mach": 0.5, "h": 4000.0}, {"mach": 0.5, "h": 6000.0},
                                             {"mach": 0.5, "h": 8000.0}, {"mach": 0.6, "h": 4000.0}]
    assert pts[4].overrides == {"condition.mach": 0.6, "condition.altitude": 6000.0}
    assert pts[4].grid_index == (1, 1)


def test_list_zips_and_fixed_overrides_apply_to_every_point(tmp_path):
    spec = load_sweep(write(tmp_path, """
mode = "list"
[overrides]
"newton.max_iterations" = 30
trim.max_step.alpha_deg = 4.0
[[parameters]]
key = "condition.type"
values = ["descent", "climb"]
[[parameters]]
key = "condition.gamma_deg"
values = [-3.0, 3.0]
"""))
    pts = spec.points()
    assert len(pts) == 2
    assert pts[1].overrides == {"newton.max_iterations": 30, "trim.max_step.alpha_deg": 4.0,
                                "condition.type": "climb", "condition.gamma_deg": 3.0}


def test_range_values_are_clean_decimals(tmp_path):
    spec = load_sweep(write(tmp_path, '[[parameters]]\nkey = "condition.mach"\nrange = [0.4, 0.8, 9]\n'))
    assert spec.parameters[0].values[4] == 0.6


def test_indexed_key_sets_one_element_of_the_aircraft_list(tmp_path):
    spec = load_sweep(write(tmp_path, '[[parameters]]\nkey = "aircraft.mass.cg[0]"\nvalues = [15.0, 15.5]\n'))
    assert spec.parameters[0].name == "cg_0"
    assert spec.points()[1].overrides == {"aircraft.mass.cg": [15.5, 0.0, 0.0]}


def test_label_parameter_has_no_override(tmp_path):
    spec = load_sweep(write(tmp_path, """
[[parameters]]
name = "route"
values = ["rigid"]
[[parameters]]
key = "condition.mach"
values = [0.5, 0.6]
"""))
    assert spec.points()[0].overrides == {"condition.mach": 0.5}
    assert spec.points()[0].values == {"route": "rigid", "mach": 0.5}


@pytest.mark.parametrize("text, key", [
    ('[[parameters]]\nkey = "condition.mach"\n', "parameters[0]"),                        # no values
    ('[[parameters]]\nkey = "condition.mach"\nvalues = []\n', "parameters[0].values"),
    ('[[parameters]]\nkey = "condition.mach"\nrange = [0.4, 0.8]\n', "parameters[0].range"),
    ('[[parameters]]\nkey = "condition.mach"\nrange = [0.4, 0.8, 2.5]\n', "parameters[0].range"),
    ('[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\nrange = [0.4, 0.8, 2]\n', "parameters[0]"),
    ('[[parameters]]\nkey = "condition.mach"\nvalue = [0.5]\n', "parameters[0].value"),
    ('[[parameters]]\nkey = "condition..mach"\nvalues = [0.5]\n', "parameters[0].key"),
    ('[[parameters]]\nkey = "aircraft.mass.cg[x]"\nvalues = [0.5]\n', "parameters[0].key"),
    ('[[parameters]]\nname = "point"\nkey = "condition.mach"\nvalues = [0.5]\n', "parameters[0].name"),
    ('[[parameters]]\nname = "a b"\nkey = "condition.mach"\nvalues = [0.5]\n', "parameters[0].name"),
    ('[[parameters]]\nvalues = [0.5]\n', "parameters[0]"),
    ('mode = "zip"\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n', "mode"),
    ('solver = "bfgs"\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n', "solver"),
    ('colour = 1\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n', "colour"),
    ('', "parameters"),
    ('mode = "list"\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5, 0.6]\n'
     '[[parameters]]\nkey = "condition.altitude"\nvalues = [1000.0]\n', "parameters[1].values"),
    ('[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n[[parameters]]\nkey = "condition.mach"\n'
     'name = "m2"\nvalues = [0.6]\n', "parameters[1].key"),
    ('[[parameters]]\nname = "x"\nkey = "condition.mach"\nvalues = [0.5]\n[[parameters]]\nname = "x"\n'
     'key = "condition.altitude"\nvalues = [1.0]\n', "parameters[1].name"),
    ('[continuation]\npredictor = "newton"\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n',
     "continuation.predictor"),
    ('[continuation]\nchunks = 0\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n', "continuation.chunks"),
    ('[continuation]\nalong = "h"\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n', "continuation.along"),
    ('[continuation]\nwarm = true\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n', "continuation.warm"),
    ('[overrides]\n"condition.mach" = 0.5\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n',
     "parameters[0].key"),
])
def test_bad_sweep_file_names_file_and_key(tmp_path, text, key):
    path = write(tmp_path, text)
    with pytest.raises(ModelError) as info:
        load_sweep(path)
    assert info.value.key == key
    assert info.value.file == str(path.resolve())


def test_missing_case_and_toml_syntax(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('case = "nowhere.toml"\n[[parameters]]\nkey = "condition.mach"\nvalues = [0.5]\n')
    with pytest.raises(ModelError) as info:
        load_sweep(path)
    assert info.value.key == "case" and "nowhere.toml" in str(info.value)
    path.write_text("case = \n")
    with pytest.raises(ModelError, match="TOML syntax"):
        load_sweep(path)


def test_indexed_key_on_a_missing_list_is_a_model_error(tmp_path):
    path = write(tmp_path, '[[parameters]]\nkey = "aircraft.mass.nothing[0]"\nvalues = [1.0]\n')
    spec = load_sweep(path)
    with pytest.raises(ModelError) as info:
        spec.points()
    assert info.value.key == "aircraft.mass.nothing[0]" and info.value.file == str(path.resolve())


def test_shipped_sweep_files_parse(root):
    files = sorted((root / "models" / "sweeps").glob("*.toml"))
    assert {f.stem for f in files} >= {"mach_linear", "cg_linear", "climb_cruise_descent", "mach_rigid_elastic"}
    for f in files:
        spec = load_sweep(f)
        assert spec.n_points == len(spec.points()) > 0
