"""TrimProblem: validation before any work, residual definition, defaults, compiled once."""

import numpy as np
import pytest
from helpers import make_problem

from trimopt.errors import ModelError
from trimopt.trim.problem import TrimProblem


def test_residual_is_target_minus_output(flight3, cruise_condition):
    """q = (ŷ − ỹ)/s_y at the initial guess, against a direct EOM evaluation."""
    p = make_problem(flight3, cruise_condition, output_scale={"udot": 2.0})
    q, y = p.evaluate(p.z0)
    out = flight3.evaluate(np.array(list(p.full_inputs(p.z0).values())), cruise_condition.env())
    expected = [(p.targets[n] - out[n]) / (2.0 if n == "udot" else 1.0) for n in p.trim_outputs]
    assert np.allclose(q, expected, rtol=1e-14)
    assert p.residual_function.name() == "trim_residual"


def test_defaults_thrust_bound_and_control_limits(flight3, cruise_condition):
    """Thrust in [0, T_max(ρ)] with the engines' lapse; eta within the aircraft's limits."""
    p = make_problem(flight3, cruise_condition)
    ac = flight3.aircraft
    i = p.trim_inputs.index("thrust")
    assert p.lower[i] == 0.0 and p.upper[i] == pytest.approx(2 * 120000 * (cruise_condition.rho / 1.225) ** 0.75)
    j = p.trim_inputs.index("eta")
    assert (p.lower[j], p.upper[j]) == ac.control_limits["eta"]


def test_fixed_values_change_without_rebuild(flight3, cruise_condition):
    p = make_problem(flight3, cruise_condition)
    f = p.residual_function
    q1 = p.residual(p.z0)
    p.x_base[flight3.input_index("V")] *= 1.1
    assert p.residual_function is f
    assert not np.allclose(p.residual(p.z0), q1)


@pytest.mark.parametrize(
    "kwargs, key",
    [
        (dict(inputs=["alpha", "nonsense"]), "trim.inputs"),
        (dict(inputs=["alpha", "alpha"]), "trim.inputs"),
        (dict(targets={"lift": 1.0}), "trim.targets"),
        (dict(inputs=[]), "trim.inputs"),
        (dict(fixed={"alpha": 0.1}), "trim.fixed"),
        (dict(bounds={"alpha": (0.2, 0.1)}), "trim.bounds.alpha"),
        (dict(bounds={"beta": (0.0, 0.1)}), "trim.bounds.beta"),
        (dict(initial={"alpha": 0.5}, bounds={"alpha": (-0.1, 0.2)}), "trim.initial.alpha"),
        (dict(max_step={"alpha": -1.0}), "trim.max_step.alpha"),
        (dict(initial={"alpha": float("nan")}), "trim.initial.alpha"),
        (dict(output_scale={"udot": 0.0}), "trim.output_scale.udot"),
    ],
)
def test_invalid_problem_is_model_error(flight3, cruise_condition, kwargs, key):
    base = dict(inputs=["alpha", "eta", "theta", "thrust"], targets={"udot": 0, "wdot": 0, "qdot": 0, "gamma": 0},
                fixed={"V": cruise_condition.V})
    base.update(kwargs)
    with pytest.raises(ModelError) as info:
        TrimProblem(flight3, cruise_condition, base.pop("inputs"), base.pop("targets"), **base)
    assert info.value.key == key


def test_retarget_without_rebuild(flight3, cruise_condition):
    """Changing condition, targets and fixed values reuses the compiled functions and gives the same
    trim as a freshly built problem (1e-12)."""
    from trimopt.flight.conditions import FlightCondition
    from trimopt.trim.newton import solve_newton
    from trimopt.trim.nlp import solve_ipopt

    p = make_problem(flight3, cruise_condition, "climb", gamma=0.02)
    f = p.residual_function
    new = FlightCondition.from_mach(0.7, 6000.0)
    p.retarget(condition=new, targets={"gamma": 0.04})
    assert p.residual_function is f
    fresh = make_problem(flight3, new, "climb", gamma=0.04)
    for solve in (solve_newton, solve_ipopt):
        a, b = solve(p), solve(fresh)
        assert a.success and np.allclose(a.z, b.z, rtol=1e-12, atol=1e-12)
    assert p.upper[p.trim_inputs.index("thrust")] == fresh.upper[fresh.trim_inputs.index("thrust")]
    with pytest.raises(ModelError):
        p.retarget(targets={"CL": 0.5})


def test_retarget_keeps_user_bound_and_refuses_stale_aero(flight3, cruise_condition):
    """Review M2/M3: a user's thrust bound survives retarget; a symbolic VLM built at another Mach refuses."""
    from pathlib import Path

    from trimopt.case import load_case
    from trimopt.errors import TrimError
    from trimopt.flight.conditions import FlightCondition

    p = make_problem(flight3, cruise_condition, bounds={"thrust": (0.0, 7.0e4)})
    p.retarget(condition=FlightCondition.from_mach(0.5, 5000.0))
    assert p.upper[p.trim_inputs.index("thrust")] == 7.0e4
    case = load_case(Path(__file__).resolve().parents[3] / "models/cases/transport_cruise.toml")
    with pytest.raises(TrimError, match="mach"):
        case.problem.retarget(condition=FlightCondition.from_mach(0.7, 10000.0))


def test_least_change_follows_retargeted_initial_point(flight3, cruise_condition):
    """Review H2: the least-change reference is the problem's current z0 (an NLP parameter), not the
    z0 the solver was first compiled with."""
    from trimopt.trim.nlp import IpoptOptions, solve_ipopt

    targets = {"udot": 0.0, "wdot": 0.0, "qdot": 0.0}
    p = make_problem(flight3, cruise_condition, targets=targets)
    opts = IpoptOptions(objective="least_change")
    a = solve_ipopt(p, opts)
    p.retarget(initial={"theta": 0.1})
    b = solve_ipopt(p, opts)
    fresh = make_problem(flight3, cruise_condition, targets=targets, initial={**dict(zip(p.trim_inputs, p.z0))})
    c = solve_ipopt(fresh, opts)
    assert a.success and b.success and not np.allclose(a.z, b.z)
    assert np.allclose(b.z, c.z, atol=1e-9)


def test_buffered_evaluation_equals_the_plain_call_bit_for_bit(flight3, cruise_condition):
    """The problem evaluates its Functions through their buffers (``_Buffered``): the residual, outputs and the
    sparse AD Jacobian equal a plain CasADi call bit for bit, a matrix input and a sparse output come back in
    their shapes, a nested call takes the plain path, and an evaluation error is a RuntimeError as before."""
    import casadi as ca

    from trimopt.trim.problem import _Buffered

    p = make_problem(flight3, cruise_condition)
    rng = np.random.default_rng(3)
    for z in (p.z0, p.z0 + 0.01 * rng.standard_normal(p.n)):
        q, y = p.evaluate(z)
        q0, y0 = (np.asarray(v).ravel() for v in p.residual_function(z, p.parameters()))
        assert np.array_equal(q, q0) and np.array_equal(y, y0)
        J = p.jacobian(z)
        J0 = -np.asarray(p.jacobian_function(z, p.parameters())) * p.output_scale[:, None]
        assert np.array_equal(J, J0)
    assert isinstance(p._buffered(p.residual_function), _Buffered)
    assert p._buffered(p.residual_function) is p._buffered(p.residual_function)  # made once
    assert p.jacobian_function.sparsity_out(0).nnz() < p.m * p.n  # a sparse output, returned dense

    X = ca.MX.sym("X", 2, 3)
    v = ca.MX.sym("v", 3)
    f = ca.Function("f", [X, v], [ca.mtimes(X, v), ca.diag(v), X.T], ["X", "v"], ["Xv", "D", "XT"])
    buffered = _Buffered(f)
    Xn, vn = rng.standard_normal((2, 3)), rng.standard_normal(3)
    for got, want in zip(buffered(Xn, vn), f(Xn, vn)):
        assert got.shape == want.shape and np.array_equal(got, np.asarray(want))
    buffered._busy = True  # a call while another runs: the plain path, whose DM outputs tell it
    assert isinstance(buffered(Xn, vn)[0], ca.DM)
    buffered._busy = False
    root = ca.MX.sym("x")
    sqrt_of_negative = ca.Function("g", [root], [ca.sqrt(root)], ["x"], ["y"])
    assert np.isnan(_Buffered(sqrt_of_negative)(np.array([-1.0])))  # NaN as CasADi gives it, not an error
    lapack = ca.Function("h", [root], [ca.solve(ca.MX(ca.DM.zeros(2, 2)) * root, ca.DM.ones(2), "lapacklu", {})])
    with pytest.raises(RuntimeError):
        _Buffered(lapack)(np.array([1.0]))
    with pytest.raises(RuntimeError):
        lapack(1.0)
