"""The rolling conditions on the transport (models/cases/transport_roll.toml and an abrupt roll at the aileron's
stop), and their case-file arguments (``roll_rate_deg`` | ``pb_2V``, ``load_factor``, ``aileron_deg``).

References: the trimmed EOM's own balances written out (Etkin & Reid, Dynamics of Flight, 3rd ed., eq. 4.7,3 with
Ixy = Iyz = 0, the transport's tensor): the pitch control holds the inertia coupling (Iz − Ix) p r + Ixz (r² − p²),
the aileron and rudder the roll and yaw terms, to 1e-8 of the largest term; regression values (measured
2027-01-04, rigid symbolic VLM, deterministic) to 1e-7 relative: they only catch a change of the trim.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import MODELS

from trimopt import frames
from trimopt.case import load_case
from trimopt.cli.arguments import presets_help
from trimopt.errors import ModelError
from trimopt.flight.conditions import preset
from trimopt.trim.newton import solve_newton
from trimopt.trim.problem import TrimProblem

CASE = MODELS / "cases" / "transport_roll.toml"
ACC6 = ("udot", "vdot", "wdot", "pdot", "qdot", "rdot")
#: transport_roll.toml (Mach 0.80, 10 km, pb/2V 0.05, n = 1): inputs [deg, deg/s, N].
ROLL_REGRESSION = {"alpha": 0.44696275600308183, "beta": -0.952674181104804, "eta": 1.7852914780003708,
                   "aileron": -10.0907779514237, "rudder": -1.6644313002193403, "p": 23.358172174900993,
                   "q": -0.38843097793566295, "r": 0.18222013706861026, "thrust": 141676.4512508245}
#: the abrupt roll at the aileron's upper stop (25 deg) from symmetric flight at n = 1, same condition: [deg,
#: deg/s^2, N].
ABRUPT_REGRESSION = {"alpha": 0.42147381683126195, "eta": 1.8958195632283608, "pdot": -44.05980863083921,
                     "rdot": -0.5599162156093298, "thrust": 190442.9051463753}


@pytest.fixture(scope="module")
def roll_case():
    case = load_case(CASE)
    return case, case.run()


def shown(name, value):
    return value if name == "thrust" else math.degrees(value)


def moments_about_cg(case, result):
    """The total moment about the CG [N m] (aerodynamic about the reference point, transferred, and the thrust's)
    at the trimmed state, body axes."""
    model, cond = case.model, case.condition
    y, z = result.outputs, result.inputs
    ref = model.aircraft.reference
    qS = cond.qbar * ref.S
    F_b = qS * frames.wind_coefficients_to_body_force(y["CL"], y["CD"], y["CY"], z["alpha"], z["beta"])
    M_ref = qS * np.array([ref.b * y["Cl"], ref.cbar * y["Cm"], ref.b * y["Cn"]])
    par = model.parameters()
    r_ref, thrust_moment = par[4:7], par[10:13]
    return M_ref + np.cross(r_ref, F_b) + z["thrust"] * thrust_moment


def test_transport_steady_roll(roll_case):
    """The shipped roll case trims (every target: the six accelerations, γ = 0, nz_s = 1, p_s = 0.05 · 2V / b,
    r_s = 0) with the aileron inside its stops (−10.09 of ±25 deg); it rolls about the flight path (ω × v = 0 at
    n = 1); the moments about the CG are the gyroscopic terms ω × I ω, L = (Iz − Iy) q r − Ixz p q,
    M = (Ix − Iz) p r + Ixz (p² − r²), N = (Iy − Ix) p q + Ixz q r, to 1e-8 of the largest (the inertia coupling
    would pitch the nose down at 1.4e5 N m, Ixz p² its largest part: the pitch control holds it with Cm +4.29e-3
    about the CG); regression values to 1e-7."""
    case, r = roll_case
    assert r.success, r.message
    assert max(abs(v) for v in r.residual) < 1e-8
    z, y, V = r.inputs, r.outputs, case.condition.V
    ac = case.model.aircraft
    assert y["p_s"] == pytest.approx(0.05 * 2 * V / ac.reference.b, rel=1e-12)
    assert y["nz_s"] == pytest.approx(1.0, rel=1e-12) and abs(y["r_s"]) < 1e-12
    lo, hi = ac.control_limits["aileron"]
    assert lo < z["aileron"] < hi
    omega = np.array([z["p"], z["q"], z["r"]])
    v_b = frames.velocity_body(V, z["alpha"], z["beta"])
    assert np.linalg.norm(np.cross(omega, v_b)) < 1e-10 * np.linalg.norm(omega) * V
    I = ac.mass.inertia_b
    Ix, Iy, Iz, Ixz = I[0, 0], I[1, 1], I[2, 2], -I[0, 2]
    assert I[0, 1] == I[1, 2] == 0.0
    p, q, rr = omega
    gyro = np.array([(Iz - Iy) * q * rr - Ixz * p * q, (Ix - Iz) * p * rr + Ixz * (p**2 - rr**2),
                     (Iy - Ix) * p * q + Ixz * q * rr])
    M = moments_about_cg(case, r)
    assert M == pytest.approx(gyro, rel=0, abs=1e-8 * np.abs(gyro).max())
    Cm_gyro = gyro[1] / (case.condition.qbar * ac.reference.S * ac.reference.cbar)
    assert Cm_gyro == pytest.approx(4.29e-3, rel=0.01)
    for name, value in ROLL_REGRESSION.items():
        assert shown(name, z[name]) == pytest.approx(value, rel=1e-7), name


def test_transport_abrupt_roll(roll_case):
    """The transport at the same condition, the aileron moved to its upper stop (25 deg) from symmetric level
    flight (β = p = r = 0, rudder 0; α, Θ, T, η, q for u̇ = ẇ = q̇ = 0, γ = 0, nz_s = 1): the roll and yaw
    accelerations from [Ix, −Ixz; −Ixz, Iz] [ṗ, ṙ] = [L, N] about the CG to 1e-10 relative: ṗ = −44.1 deg/s² (a
    roll to port: positive aileron is starboard trailing edge down), ṙ = −0.56 deg/s² (the aileron's adverse yaw,
    Cn > 0, against Ixz ṗ); regression values to 1e-7."""
    case, _ = roll_case
    spec = preset("abrupt_roll", case.model, case.condition)
    problem = TrimProblem(case.model, case.condition, spec.inputs, spec.targets, fixed=spec.fixed,
                          initial={**spec.initial, "thrust": 150000.0})
    r = solve_newton(problem)
    assert r.success, r.message
    z, y = r.inputs, r.outputs
    assert z["aileron"] == pytest.approx(math.radians(25.0), rel=1e-15)
    assert z["beta"] == z["p"] == z["r"] == z["rudder"] == 0.0
    assert max(abs(y[k]) for k in ("udot", "wdot", "qdot")) < 1e-8 and y["nz_s"] == pytest.approx(1.0, rel=1e-12)
    I = case.model.aircraft.mass.inertia_b
    L, _, N = moments_about_cg(case, r)
    pdot, rdot = np.linalg.solve(np.array([[I[0, 0], I[0, 2]], [I[2, 0], I[2, 2]]]), [L, N])  # I[0, 2] = −Ixz
    assert y["pdot"] == pytest.approx(pdot, rel=1e-10) and y["rdot"] == pytest.approx(rdot, rel=1e-10)
    assert y["Cn"] > 0 > y["pdot"]  # adverse yaw
    for name, value in ABRUPT_REGRESSION.items():
        got = y[name] if name in ("pdot", "rdot") else z[name]
        shown = got if name == "thrust" else math.degrees(got)
        assert shown == pytest.approx(value, rel=1e-7), name


def test_roll_rate_in_degrees_per_second_is_pb_2V(roll_case):
    """``roll_rate_deg`` [deg/s] in place of the file's ``pb_2V`` (an override replaces it): the same target."""
    case, _ = roll_case
    p_s = case.problem.targets["p_s"]
    other = load_case(CASE, overrides={"condition.roll_rate_deg": math.degrees(p_s)})
    assert other.problem.targets["p_s"] == pytest.approx(p_s, rel=1e-14)
    assert other.problem.targets["nz_s"] == 1.0
    heavy = load_case(CASE, overrides={"condition.load_factor": 5.0 / 3.0})
    assert heavy.problem.targets["nz_s"] == pytest.approx(5.0 / 3.0, rel=1e-15)


def write_case(tmp_path, condition: str):
    path = tmp_path / "case.toml"
    path.write_text(f'aircraft = "{(MODELS / "linear_demo.toml").as_posix()}"\n[model]\ndof = 6\n'
                    f'[condition]\nmach = 0.6\naltitude = 8000.0\n{condition}\n')
    return path


@pytest.mark.parametrize("condition, key", [
    ('type = "roll"\nroll_rate_deg = 20.0\npb_2V = 0.05', "condition.pb_2V"),
    ('type = "roll"', "condition.roll_rate"),
    ('type = "roll"\nroll_rate = 0.3\nroll_rate_deg = 20.0', "condition.roll_rate_deg"),
    ('type = "roll"\npb_2V = 0.05\naileron_deg = 5.0', "condition.aileron_deg"),
    ('type = "abrupt_roll"\naileron_deg = 30.0', "condition.aileron_deg"),
    ('type = "abrupt_roll"\npb_2V = 0.05', "condition.pb_2V"),
    ('pb_2V = 0.05', "condition.type"),
])
def test_roll_case_file_errors(tmp_path, condition, key):
    """A doubly given or missing roll rate, an argument of the other preset, an aileron beyond its stops, an
    argument without a type: a ModelError naming the file and the key as written (``_deg`` forms)."""
    path = write_case(tmp_path, condition)
    with pytest.raises(ModelError) as info:
        load_case(path)
    assert info.value.key == key and str(path) in str(info.value)


def test_abrupt_roll_case_file(tmp_path):
    """``aileron_deg`` is read in degrees and fixed; the default is the upper stop (linear demo: 25 deg)."""
    case = load_case(write_case(tmp_path, 'type = "abrupt_roll"\naileron_deg = -20.0\nload_factor = 2.0'))
    assert case.problem.x_base[case.model.input_index("aileron")] == pytest.approx(math.radians(-20.0), rel=1e-15)
    assert "aileron" not in case.problem.trim_inputs and case.problem.targets["nz_s"] == 2.0
    default = load_case(write_case(tmp_path, 'type = "abrupt_roll"'))
    assert default.problem.x_base[default.model.input_index("aileron")] == pytest.approx(math.radians(25.0))


def test_roll_presets_in_the_help():
    text = presets_help()
    for word in ("roll ", "abrupt_roll", "roll_rate_deg", "pb_2V", "aileron_deg"):
        assert word in text


def test_shipped_abrupt_roll_case_shows_its_result(capsys):
    """models/cases/transport_abrupt_roll.toml trims (the symmetric trim) and the console shows the result, the
    accelerations it does not trim (ṗ, ṙ, v̇), equal to the regression values; a trim that balances every
    acceleration (the 6-DoF cruise) prints no such line."""
    from trimopt.cli import main

    assert main(["trim", str(MODELS / "cases" / "transport_abrupt_roll.toml")]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "accelerations not trimmed" in x)
    shown = dict(part.split(" = ") for part in line.split(": ", 1)[1].split("  "))
    assert float(shown["pdot[deg/s^2]"]) == pytest.approx(ABRUPT_REGRESSION["pdot"], rel=1e-5)
    assert float(shown["rdot[deg/s^2]"]) == pytest.approx(ABRUPT_REGRESSION["rdot"], rel=1e-5)
    assert main(["trim", str(MODELS / "cases" / "transport_cruise_6dof.toml")]) == 0
    assert "accelerations not trimmed" not in capsys.readouterr().out
