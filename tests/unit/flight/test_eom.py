"""Equations of motion against hand-computed states (docs/references.md flight mechanics)."""

import casadi as ca
import numpy as np
import pytest

from trimopt import frames
from trimopt.aero.base import AeroModelBase, aero_function_symbols
from trimopt.aircraft import Aircraft, Engine, MassProperties, Reference
from trimopt.flight.eom import FlightModel


class ConstantAero(AeroModelBase):
    """Test provider: constant coefficients (CL, CD, CY, Cl, Cm, Cn), one dummy control."""

    expensive = False
    control_names = ("eta",)

    def __init__(self, C):
        state, controls, V, mach = aero_function_symbols(1)
        self._f = ca.Function("aero_const", [state, controls, V, mach], [ca.DM(C) + 0 * state[0]],
                              ["state", "controls", "V", "mach"], ["C"])

    def function(self):
        return self._f


I_B = frames.inertia_tensor(2.0e6, 5.0e6, 6.5e6, Ixy=1.0e4, Ixz=3.0e5, Iyz=-2.0e4)
CG = np.array([20.0, 0.0, 1.0])


def make_aircraft(engines=(), ref_point=CG, inertia=I_B):
    return Aircraft(
        name="test", mass=MassProperties(80000.0, CG, inertia),
        reference=Reference(S=120.0, cbar=4.0, b=34.0, point_g=np.asarray(ref_point, float)),
        engines=tuple(engines), aero_model="test", aero=None)


def x6(model, **kw):
    x = np.zeros(len(model.input_names))
    kw.setdefault("V", 200.0)
    for k, v in kw.items():
        x[model.input_index(k)] = v
    return x


ENV = np.array([0.4, 300.0, 9.81])


def test_gravity_only():
    """No aero, no thrust: v̇_b = g_b(φ, θ) − ω × v_b; at θ = 0.1, φ = 0.2, ω = 0: u̇ = −g sinθ …"""
    model = FlightModel(make_aircraft(), ConstantAero([0] * 6), dof=6)
    out = model.evaluate(x6(model, theta=0.1, phi=0.2), ENV)
    g = 9.81
    assert out["udot"] == pytest.approx(-g * np.sin(0.1), rel=1e-14)
    assert out["vdot"] == pytest.approx(g * np.sin(0.2) * np.cos(0.1), rel=1e-14)
    assert out["wdot"] == pytest.approx(g * np.cos(0.2) * np.cos(0.1), rel=1e-14)
    assert out["nx"] == out["ny"] == out["nz"] == 0.0
    assert out["pdot"] == out["qdot"] == out["rdot"] == 0.0


def test_thrust_only_with_offset_engine():
    """g = 0: one engine below and beside the CG: u̇ = T/m, ω̇ = I⁻¹ (r × F) (hand computation)."""
    eng = Engine("e", position_g=CG + np.array([-2.0, 6.0, -3.0]), direction_g=np.array([-1.0, 0, 0]),
                 max_thrust=2e5)
    model = FlightModel(make_aircraft([eng]), ConstantAero([0] * 6), dof=6)
    T = 1.0e5
    out = model.evaluate(x6(model, thrust=T), np.array([0.4, 300.0, 0.0]))
    F_b = np.array([T, 0, 0])
    r_b = frames.geometry_to_body(eng.position_g - CG)  # [2, 6, 3]
    omegadot = np.linalg.solve(I_B, np.cross(r_b, F_b))
    assert out["udot"] == pytest.approx(T / 80000.0, rel=1e-14)
    assert [out["pdot"], out["qdot"], out["rdot"]] == pytest.approx(omegadot.tolist(), rel=1e-12)
    assert out["qdot"] > 0  # thrust line below the CG pitches nose up


def test_pure_moment_with_products_of_inertia():
    """Rotating body with an aero moment: ω̇ = I⁻¹ (M − ω × I ω), full tensor (docs/references.md / issue 2)."""
    C = [0.0, 0.0, 0.0, 0.01, -0.02, 0.005]
    model = FlightModel(make_aircraft(), ConstantAero(C), dof=6)
    p, q, r, V = 0.2, -0.1, 0.05, 180.0
    out = model.evaluate(x6(model, p=p, q=q, r=r, V=V), np.array([0.4, 300.0, 0.0]))
    qS = 0.5 * 0.4 * V**2 * 120.0
    M = qS * np.array([34.0 * C[3], 4.0 * C[4], 34.0 * C[5]])
    w = np.array([p, q, r])
    expected = np.linalg.solve(I_B, M - np.cross(w, I_B @ w))
    assert [out["pdot"], out["qdot"], out["rdot"]] == pytest.approx(expected.tolist(), rel=1e-12)
    # and the translational kinematics: v̇ = −ω × v
    v = frames.velocity_body(V, 0.0, 0.0)
    assert [out["udot"], out["vdot"], out["wdot"]] == pytest.approx((-np.cross(w, v)).tolist(), abs=1e-12)


def test_moment_reference_transfer():
    """Lift at a reference point 1 m aft of the CG gives M_cg = M_ref + r × F: a nose-down moment."""
    C = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0]
    model = FlightModel(make_aircraft(ref_point=CG + [1.0, 0.0, 0.0]), ConstantAero(C), dof=6)
    out = model.evaluate(x6(model), ENV)
    L = 0.5 * 0.4 * 200.0**2 * 120.0 * 0.5
    assert out["M_aero"] == pytest.approx(-L * 1.0, rel=1e-12)
    assert out["L"] == pytest.approx(L) and out["L_minus_W"] == pytest.approx(L - 80000 * 9.81)


def test_six_dof_equals_three_dof_on_symmetric_states(linear_aircraft, flight3, flight6, rng):
    """docs/references.md: 6-DoF reduces to 3-DoF exactly for β = p = r = φ = 0 (Ixy = Iyz = 0): every output
    within 1e-12 (relative and absolute)."""
    for _ in range(20):
        vals = dict(alpha=rng.uniform(-0.2, 0.3), theta=rng.uniform(-0.5, 0.5), q=rng.uniform(-0.2, 0.2),
                    V=rng.uniform(80, 250), thrust=rng.uniform(0, 2e5), eta=rng.uniform(-0.2, 0.1))
        o3 = flight3.evaluate(x6(flight3, **vals), ENV)
        o6 = flight6.evaluate(x6(flight6, **vals), ENV)
        for name in flight3.output_names:
            assert o6[name] == pytest.approx(o3[name], rel=1e-12, abs=1e-12), name
        assert o6["vdot"] == o6["pdot"] == o6["rdot"] == 0.0


def test_simplified_function(flight3):
    """The paper's eqs. 3-4 Function returns [L − G, M] consistent with the full outputs."""
    f = flight3.simplified_function()
    x = x6(flight3, alpha=0.05, eta=-0.01)
    LG, M = np.asarray(f(x, ENV)).ravel()
    out = flight3.evaluate(x, ENV)
    assert LG == pytest.approx(out["L"] - 60000 * 9.81)
    assert M == pytest.approx(out["M_aero"])
    assert f.name() == "flight_simplified"


def test_flight_function_named_and_ad_matches_fd(flight6, rng):
    """The EOM Function is named; its AD Jacobian matches central differences to 1e-6 relative."""
    f = flight6.function
    assert f.name() == "flight_6dof" and f.name_in() == ["x", "env"]
    x0 = x6(flight6, alpha=0.05, beta=0.02, theta=0.04, phi=0.1, p=0.01, q=0.02, r=-0.01, thrust=5e4, eta=-0.02)
    xs = ca.MX.sym("x", x0.size)
    Jf = ca.Function("J", [xs], [ca.jacobian(f(xs, ENV), xs)])
    J = np.asarray(Jf(x0))
    for i in range(x0.size):
        h = 1e-6 * max(1.0, abs(x0[i]))
        xp, xm = x0.copy(), x0.copy()
        xp[i] += h
        xm[i] -= h
        fd = (np.asarray(f(xp, ENV)) - np.asarray(f(xm, ENV))).ravel() / (2 * h)
        assert np.allclose(J[:, i], fd, rtol=1e-6, atol=1e-7 * max(1.0, np.abs(fd).max())), flight6.input_names[i]


def test_the_equations_template_is_shared_by_the_models_of_a_layout():
    """Two aircraft of one layout (6-DoF, the same input names) share one template Function, built once, each
    with its own numbers: the heavier one accelerates less under the same thrust (u̇ = T/m, hand computation),
    and a second engine out of its two halves the thrust force per unit thrust (its share goes to the other)."""
    from trimopt.flight import eom

    eng = [Engine(n, position_g=CG + np.array([0.0, y, 0.0]), direction_g=np.array([-1.0, 0, 0]), max_thrust=1e5)
           for n, y in (("left", -5.0), ("right", 5.0))]
    light = FlightModel(make_aircraft(eng), ConstantAero([0] * 6), dof=6)
    heavy_ac = make_aircraft(eng)
    heavy_ac = Aircraft(name="heavy", mass=MassProperties(160000.0, CG, I_B), reference=heavy_ac.reference,
                        engines=heavy_ac.engines, aero_model="test", aero=None)
    heavy = FlightModel(heavy_ac, ConstantAero([0] * 6), dof=6)
    one_out = FlightModel(make_aircraft(eng), ConstantAero([0] * 6), dof=6, engines_out=("left",))
    before = eom._equations_template.cache_info()
    for model in (light, heavy, one_out):
        model._equations = None
        assert isinstance(model.equations, ca.Function)
    after = eom._equations_template.cache_info()
    assert after.hits - before.hits == 3 and after.misses == before.misses  # built when `light` was made
    env = np.array([0.4, 300.0, 0.0])
    T = 5.0e4
    udot = [m.evaluate(x6(m, thrust=T), env)["udot"] for m in (light, heavy)]
    assert udot == pytest.approx([T / 80000.0, T / 160000.0], rel=1e-14)
    p_light, p_out = light.parameters(), one_out.parameters()
    assert p_light.shape == (sum(size for _, size in eom.EQUATION_PARAMETERS),)
    assert p_light[7:10] == pytest.approx([1.0, 0.0, 0.0]) and p_out[7:10] == pytest.approx([1.0, 0.0, 0.0])
    # the yawing moment per unit thrust: none with both engines, that of the right one alone with one out
    r_b = frames.geometry_to_body(eng[1].position_g - CG)
    assert p_light[10:13] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    assert p_out[10:13] == pytest.approx(np.cross(r_b, [1.0, 0.0, 0.0]).tolist(), abs=1e-12)
    assert np.allclose(p_light[22:31].reshape(3, 3) @ I_B, np.eye(3), atol=1e-12)
