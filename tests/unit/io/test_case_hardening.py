"""Issue 13 items 5, 6 and 8 on case and model files: no silent substitutions, radian/degree
mix-ups warned about, messages in the unit the file used, keys named as written."""

import math
import warnings

import pytest
from helpers import MODELS

from trimopt.case import load_case
from trimopt.cli.common import display_value
from trimopt.errors import ModelError
from trimopt.io.model_file import load_aircraft

LINEAR = MODELS / "linear_demo.toml"


def _case(tmp_path, trim_block, aircraft=LINEAR):
    path = tmp_path / "case.toml"
    path.write_text(f'aircraft = "{aircraft.as_posix()}"\n[model]\ndof = 3\n[condition]\ntype = "cruise"\n'
                    f'mach = 0.6\naltitude = 8000.0\n{trim_block}')
    return path


def _warnings_of(fn):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = fn()
    return value, [str(w.message) for w in caught if issubclass(w.category, UserWarning)]


def test_fixed_value_of_a_trim_input_is_an_error(tmp_path):
    """Item 5: fixed.alpha while alpha is trimmed was dropped silently."""
    case = _case(tmp_path, '[trim.fixed]\nalpha_deg = 3.0\n')
    with pytest.raises(ModelError) as info:
        load_case(case)
    assert info.value.key == "trim.fixed.alpha_deg" and "trim input" in info.value.detail


def test_radian_bounds_above_90_deg_warn(tmp_path):
    """Item 6: trim.bounds.alpha = [-10, 20] (meant as degrees) trimmed silently."""
    case = _case(tmp_path, '[trim.bounds]\nalpha = [-10.0, 20.0]\n')
    _, texts = _warnings_of(lambda: load_case(case))
    assert any("trim.bounds.alpha" in t and "did you mean 'alpha_deg'" in t for t in texts), texts


def test_radian_limits_above_90_deg_warn(tmp_path):
    """Item 6: limits.eta = [-14, 4] in the aircraft file (radians) loaded silently."""
    text = LINEAR.read_text()
    assert "eta_deg = [-14.0, 4.0]" in text
    path = tmp_path / "ac.toml"
    path.write_text(text.replace("eta_deg = [-14.0, 4.0]", "eta = [-14.0, 4.0]"))
    _, texts = _warnings_of(lambda: load_aircraft(path))
    assert any("limits.eta" in t and "-802.1 deg" in t and "'eta_deg'" in t for t in texts), texts


def test_degree_keys_and_small_radians_do_not_warn(tmp_path):
    case = _case(tmp_path, '[trim.bounds]\nalpha_deg = [-10.0, 20.0]\ntheta = [-0.5, 0.5]\n')
    _, texts = _warnings_of(lambda: load_case(case))
    assert not [t for t in texts if "did you mean" in t]


def test_messages_quote_angles_in_degrees(tmp_path):
    """Item 6: an initial guess outside _deg bounds is reported in degrees, not radians."""
    case = _case(tmp_path, '[trim.bounds]\nalpha_deg = [-10.0, 20.0]\n[trim.initial]\nalpha_deg = 25.0\n')
    with pytest.raises(ModelError) as info:
        load_case(case)
    assert "25 deg" in str(info.value) and "[-10 deg, 20 deg]" in str(info.value)


def test_inverted_limits_quoted_as_written(tmp_path):
    path = tmp_path / "ac.toml"
    path.write_text(LINEAR.read_text().replace("eta_deg = [-14.0, 4.0]", "eta_deg = [4.0, -14.0]"))
    with pytest.raises(ModelError) as info:
        load_aircraft(path)
    assert info.value.key == "limits.eta_deg" and "[4.0, -14.0]" in info.value.detail


def test_body_rates_displayed_in_deg_per_s():
    """Item 6: body rates on screen are deg/s, not 'p[deg]'."""
    assert display_value("p", math.radians(2.0), True) == ("p[deg/s]", pytest.approx(2.0))
    assert display_value("alpha", math.radians(2.0), True)[0] == "alpha[deg]"


def test_linear_model_outside_its_mach_range_warns(tmp_path):
    """Item 5: the linear model accepted Mach 1.2 silently."""
    case = tmp_path / "case.toml"
    case.write_text((MODELS / "cases" / "linear_cruise.toml").read_text()
                    .replace('"../linear_demo.toml"', f'"{LINEAR.as_posix()}"').replace("mach = 0.6", "mach = 1.2"))
    _, texts = _warnings_of(lambda: load_case(case))
    assert any("condition.mach" in t and "Mach 1.2" in t and "[0, 0.9]" in t for t in texts), texts
    _, texts = _warnings_of(lambda: load_case(MODELS / "cases" / "linear_cruise.toml"))
    assert not [t for t in texts if "Mach" in t]


def test_stated_mach_range_is_read(tmp_path):
    path = tmp_path / "ac.toml"
    text = LINEAR.read_text()
    assert '[aero]\nmodel = "linear"\n' in text
    path.write_text(text.replace('[aero]\nmodel = "linear"\n', '[aero]\nmodel = "linear"\nmach_range = [0.0, 1.5]\n'))
    assert load_aircraft(path).aero.mach_range == (0.0, 1.5)
    path.write_text(text.replace('[aero]\nmodel = "linear"\n', '[aero]\nmodel = "linear"\nmach_range = [0.9, 0.2]\n'))
    with pytest.raises(ModelError) as info:
        load_aircraft(path)
    assert info.value.key == "aero.mach_range"


def test_all_moving_input_error_names_its_key(tmp_path):
    """Item 8: all_moving.input = "stab" was reported under key 'controls'."""
    text = (MODELS / "transport.toml").read_text()
    assert '  input = "eta"\n' in text
    path = tmp_path / "ac.toml"
    path.write_text(text.replace('  input = "eta"\n', '  input = "stab"\n'))
    with pytest.raises(ModelError) as info:
        load_aircraft(path)
    assert info.value.key.endswith(".all_moving.input") and "'stab'" in info.value.detail


def test_load_case_accepts_indexed_override_keys():
    """Item 8: load_case rejected 'aircraft.mass.cg[0]' although sweeps accept it."""
    base = load_case(MODELS / "cases" / "linear_cruise.toml")
    cg = base.model.aircraft.mass.cg_g
    moved = load_case(MODELS / "cases" / "linear_cruise.toml", overrides={"aircraft.mass.cg[0]": float(cg[0]) + 0.5})
    assert moved.model.aircraft.mass.cg_g[0] == pytest.approx(cg[0] + 0.5)
    assert moved.model.aircraft.mass.cg_g[1:] == pytest.approx(cg[1:])
    with pytest.raises(ModelError) as info:
        load_case(MODELS / "cases" / "linear_cruise.toml", overrides={"aircraft.mass.cg[7]": 1.0})
    assert info.value.key == "aircraft.mass.cg[7]"


def test_overrides_as_a_list_is_a_model_error():
    """Item 8: overrides given as a list raised a raw ValueError."""
    with pytest.raises(ModelError) as info:
        load_case(MODELS / "cases" / "linear_cruise.toml", overrides=[("condition.mach", 0.5)])
    assert info.value.key == "overrides"


def test_summary_shows_angular_targets_in_degrees(tmp_path, capsys):
    """Item 6: the summary printed gamma's value and target in radians."""
    from trimopt.cli import main

    case = tmp_path / "case.toml"
    case.write_text((MODELS / "cases" / "linear_cruise.toml").read_text()
                    .replace('"../linear_demo.toml"', f'"{LINEAR.as_posix()}"')
                    .replace("gamma = 0.0                 # rad", "gamma_deg = 2.0"))
    assert main(["trim", str(case)]) == 0
    out = capsys.readouterr().out
    assert "gamma[deg] =  2.000000e+00 /  2.000000e+00" in out
    assert "qdot[deg/s^2]" in out


def test_inverted_bounds_quoted_in_degrees(tmp_path):
    case = _case(tmp_path, '[trim.bounds]\nalpha_deg = [20.0, -10.0]\n')
    with pytest.raises(ModelError) as info:
        load_case(case)
    assert info.value.key == "trim.bounds.alpha_deg" and "[20.0, -10.0]" in info.value.detail


def test_negative_max_step_quoted_as_written(tmp_path):
    case = _case(tmp_path, '[trim.max_step]\nalpha_deg = -5.0\n')
    with pytest.raises(ModelError) as info:
        load_case(case)
    assert info.value.key == "trim.max_step.alpha_deg" and "-5.0" in info.value.detail


CRUISE = MODELS / "cases" / "linear_cruise.toml"


@pytest.mark.parametrize("overrides, key, quoted", [
    ({"condition.type": "descent", "condition.gamma_deg": 3}, "condition.gamma_deg", "got 3 deg"),
    ({"condition.type": "climb", "condition.gamma_deg": -2.5}, "condition.gamma_deg", "got -2.5 deg"),
    ({"condition.type": "climb", "condition.gamma_deg": 0}, "condition.gamma_deg", "got 0 deg"),
])
def test_wrong_path_sign_quotes_the_key_as_written(overrides, key, quoted):
    """Review item 1: `--set condition.type=descent --set condition.gamma_deg=3` said "key 'condition': …
    (got 0.05235987755982989 rad)"; the file's key and value, in degrees, are quoted."""
    with pytest.raises(ModelError) as info:
        load_case(CRUISE, overrides=overrides)
    assert info.value.key == key and quoted in info.value.detail, str(info.value)
    assert "rad" not in info.value.detail and str(CRUISE) in str(info.value)


def test_wrong_path_sign_of_a_rate_of_climb_or_radians(tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(f'aircraft = "{LINEAR.as_posix()}"\n[model]\ndof = 3\n[condition]\ntype = "climb"\n'
                    'mach = 0.6\naltitude = 8000.0\nrate_of_climb = -2.0\n')
    with pytest.raises(ModelError) as info:
        load_case(path)
    assert info.value.key == "condition.rate_of_climb" and "got -2.0 m/s" in info.value.detail
    path.write_text(path.read_text().replace("rate_of_climb = -2.0", "gamma = -0.01"))
    with pytest.raises(ModelError) as info:
        load_case(path)
    assert info.value.key == "condition.gamma" and "got -0.01 rad" in info.value.detail


def test_altitude_above_the_atmosphere_names_condition_altitude():
    """Review item 2: `--set condition.altitude=30000` named key 'altitude'."""
    with pytest.raises(ModelError) as info:
        load_case(CRUISE, overrides={"condition.altitude": 30000.0})
    assert info.value.key == "condition.altitude" and str(CRUISE) in str(info.value)


def test_preset_angle_error_names_the_deg_key():
    """A preset's error about an angle the file writes in degrees names the `_deg` key."""
    with pytest.raises(ModelError) as info:
        load_case(MODELS / "cases" / "transport_turn.toml", overrides={"condition.phi_deg": 95.0})
    assert info.value.key == "condition.phi_deg"
