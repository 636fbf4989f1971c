"""Condition presets and their physics (docs/references.md flight mechanics)."""

import math

import numpy as np
import pytest
from helpers import make_problem

from trimopt.case import make_aero_model
from trimopt.errors import ModelError
from trimopt.flight.conditions import FlightCondition, flight_path_angle, preset
from trimopt.flight.eom import FlightModel
from trimopt.trim.newton import solve_newton
from trimopt.trim.nlp import solve_ipopt

ACC6 = ["udot", "vdot", "wdot", "pdot", "qdot", "rdot"]


def max_acc(r, names=ACC6):
    return max(abs(r.outputs[n]) for n in names)


def test_rate_of_climb_to_gamma(cruise_condition):
    gam = flight_path_angle(cruise_condition, rate_of_climb=10.0)
    assert math.sin(gam) == pytest.approx(10.0 / cruise_condition.V)
    with pytest.raises(ModelError):
        flight_path_angle(cruise_condition, rate_of_climb=1e4)


@pytest.mark.parametrize("n, gamma", [(2.0, 0.0), (2.0, 0.05)])
def test_pullup(flight3, cruise_condition, n, gamma):
    """docs/references.md: steady pull-up at load factor n: q = g (n − cosγ)/V; the trim gives nz = n
    (thrust along x_b adds T sinα/W to the normal load, accounted for)."""
    problem = make_problem(flight3, cruise_condition, "pullup", load_factor=n, gamma=gamma)
    r = solve_newton(problem)
    assert r.success
    V, g = cruise_condition.V, cruise_condition.g
    assert r.inputs["q"] == pytest.approx(g * (n - math.cos(gamma)) / V, rel=1e-14)
    W = flight3.aircraft.mass.mass * g
    n_wind = (r.outputs["L"] + r.inputs["thrust"] * math.sin(r.inputs["alpha"])) / W
    assert n_wind == pytest.approx(n, rel=1e-9)
    assert max_acc(r, ["udot", "wdot", "qdot"]) < 1e-8


@pytest.mark.parametrize("phi_deg", [20.0, 45.0])
def test_level_turn(flight6, cruise_condition, phi_deg):
    """docs/references.md level turn: n = 1/cosφ, ψ̇ = g tanφ / V, p = −ψ̇ sinθ, q = ψ̇ sinφ cosθ,
    r = ψ̇ cosφ cosθ; all six accelerations zero to 1e-8. Newton and Ipopt agree to 1e-8.

    The rates are written out here, not taken from trimopt.frames: the kinematics of its 3-2-1 (yaw, pitch,
    roll) Euler angles (dcm_earth_to_body; docs/conventions.md: earth north-east-down, body z down), p = φ̇ − ψ̇ sinθ,
    q = θ̇ cosφ + ψ̇ sinφ cosθ, r = −θ̇ sinφ + ψ̇ cosφ cosθ, with φ̇ = θ̇ = 0; a right bank (φ > 0) turns to the
    right (ψ̇ > 0). The load factor is the exact one: the non-gravitational force over the weight (thrust
    included: the outputs nx, ny, nz, nz positive up) resolved perpendicular to the flight path (the
    horizontal centripetal g tanφ and the vertical g: g / cosφ), to 1e-8 (measured 2e-16 at 20°, 7e-15 at 45°)."""
    phi = math.radians(phi_deg)
    problem = make_problem(flight6, cruise_condition, "turn", phi=phi)
    r = solve_newton(problem)
    assert r.success, r.message
    assert max_acc(r) < 1e-8
    V, g = cruise_condition.V, cruise_condition.g
    psidot = g * math.tan(phi) / V
    assert psidot > 0 and r.outputs["psidot"] == pytest.approx(psidot, rel=1e-10)
    theta = r.inputs["theta"]
    assert abs(theta) > 1e-2  # p = −ψ̇ sinθ is not zero here
    expected = [-psidot * math.sin(theta), psidot * math.sin(phi) * math.cos(theta),
                psidot * math.cos(phi) * math.cos(theta)]
    assert [r.inputs["p"], r.inputs["q"], r.inputs["r"]] == pytest.approx(expected, rel=1e-10)
    assert abs(r.outputs["gamma"]) < 1e-10
    # load factor perpendicular to the flight path (tests/integration/test_example_cases.py normal_load_factor)
    alpha, beta = r.inputs["alpha"], r.inputs["beta"]
    n_b = np.array([r.outputs["nx"], r.outputs["ny"], -r.outputs["nz"]])  # body axes, z down
    v_b = np.array([math.cos(alpha) * math.cos(beta), math.sin(beta), math.sin(alpha) * math.cos(beta)])
    n_perp = float(np.linalg.norm(n_b - (n_b @ v_b) * v_b))
    assert n_perp == pytest.approx(1 / math.cos(phi), rel=1e-8)
    ri = solve_ipopt(problem)
    assert ri.success and np.allclose(ri.z / problem.input_scale, r.z / problem.input_scale, atol=1e-8)


def test_steady_sideslip(flight6, cruise_condition):
    """Steady sideslip β = 3°: six accelerations zero; the rudder opposes the weathercock moment
    (Cn_beta β + Cn_rudder δr ≈ 0) and the bank balances the side force."""
    beta = math.radians(3.0)
    r = solve_newton(make_problem(flight6, cruise_condition, "sideslip", beta=beta))
    assert r.success, r.message
    assert max_acc(r) < 1e-8
    lin = flight6.aircraft.aero.coefficients
    assert np.sign(lin["Cn_rudder"] * r.inputs["rudder"]) == -np.sign(lin["Cn_beta"] * beta)
    assert r.inputs["phi"] != 0.0 and abs(r.outputs["Cn"]) < 1e-9


def test_engine_out(linear_aircraft, cruise_condition):
    """Right engine out (6-DoF): the left engine's thrust makes a nose-right yaw moment T·y that the
    rudder balances; all six accelerations zero to 1e-8; thrust bound is one engine's."""
    model = FlightModel(linear_aircraft, make_aero_model(linear_aircraft), dof=6, engines_out=["right"])
    problem = make_problem(model, cruise_condition, "engine_out")
    assert problem.upper[problem.trim_inputs.index("thrust")] == pytest.approx(
        120000 * (cruise_condition.rho / 1.225) ** 0.75)
    r = solve_newton(problem)
    assert r.success, r.message
    assert max_acc(r) < 1e-8
    qSb = cruise_condition.qbar * 122.6 * 34.1
    # aerodynamic yaw moment must cancel the thrust moment +5.75 T
    assert r.outputs["Cn"] * qSb == pytest.approx(-5.75 * r.inputs["thrust"], rel=1e-9)


def test_preset_errors(flight3, flight6, cruise_condition):
    with pytest.raises(ModelError, match="6-DoF"):
        preset("turn", flight3, cruise_condition, phi=0.3)
    with pytest.raises(ModelError):
        preset("turn", flight6, cruise_condition)
    with pytest.raises(ModelError):
        preset("climb", flight6, cruise_condition, gamma=-0.1)
    with pytest.raises(ModelError, match="engines_out"):
        preset("engine_out", flight6, cruise_condition)
    with pytest.raises(ModelError):
        FlightModel(flight6.aircraft, flight6.aero, engines_out=["middle"])


def test_condition_from_speed():
    c = FlightCondition.from_speed(200.0, 10000.0)
    assert c.mach == pytest.approx(200.0 / 299.46, rel=1e-4)
    assert c.qbar == pytest.approx(0.5 * 0.41271 * 200.0**2, rel=1e-4)


def test_preset_rejects_arguments_it_does_not_use(flight6, cruise_condition):
    """CL with a cruise or a bank angle with a pull-up is a ModelError, not silently ignored."""
    with pytest.raises(ModelError) as info:
        preset("cruise", flight6, cruise_condition, CL=0.5)
    assert info.value.key == "condition.CL"
    with pytest.raises(ModelError) as info:
        preset("pullup", flight6, cruise_condition, load_factor=2.0, phi=0.3)
    assert info.value.key == "condition.phi"


@pytest.mark.parametrize("kind, args, key", [
    ("descent", {"gamma": 0.05}, "condition.gamma"),
    ("climb", {"gamma": -0.05}, "condition.gamma"),
    ("climb", {"rate_of_climb": -2.0}, "condition.rate_of_climb"),
    ("descent", {}, "condition.type"),
])
def test_wrong_path_sign_names_the_argument(flight3, cruise_condition, kind, args, key):
    """A climb / descent of the wrong sign named key 'condition' (review: `--set condition.type=descent
    --set condition.gamma_deg=3` said "key 'condition' … got 0.0524 rad")."""
    with pytest.raises(ModelError) as info:
        preset(kind, flight3, cruise_condition, **args)
    assert info.value.key == key
    if "gamma" in args:
        assert f"{math.degrees(args['gamma']):.6g} deg" in info.value.detail


@pytest.mark.parametrize("make", [lambda: FlightCondition.from_mach(0.6, 30000.0),
                                  lambda: FlightCondition.from_speed(180.0, 30000.0)])
def test_altitude_outside_the_atmosphere_names_condition_altitude(make):
    """Review: an altitude above the ISA range named key 'altitude', not the case file's 'condition.altitude'."""
    with pytest.raises(ModelError) as info:
        make()
    assert info.value.key == "condition.altitude" and "30000" in info.value.detail
