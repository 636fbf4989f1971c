"""Review finding: an over-determined Newton trim that reaches its least-squares compromise must end as
``least_squares`` (a failure naming the missed targets), not run into ``max_iterations``.

Reproducer: ``trimopt trim models/cases/linear_cruise.toml --set condition.type=simplified --set
condition.CL=3`` (6 targets, 4 inputs). Before the fix Q sat at 2.4628012879574 from iteration 11 on
while the Gauss-Newton step jittered between 2e-7 and 1e-6 (it is locally divergent there, factor ≈ -1.3,
held only by the step halving), never reaching tol_step = 1e-12: status max_iterations after 20. With
CL = 0.6 Gauss-Newton converges, but the step floors at ~1e-11 (the Jacobian's error times the nonzero
residual), again max_iterations. Ipopt says least_squares for both.
"""

import warnings

import numpy as np
import pytest
from helpers import MODELS

from trimopt.case import load_case
from trimopt.trim.newton import NewtonOptions, scaled_jacobian, solve_newton
from trimopt.trim.nlp import solve_ipopt
from trimopt.trim.status import TrimStatus

CASES = MODELS / "cases"


def _load(name, **overrides):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the over-determination warning
        return load_case(CASES / name, overrides=overrides)


def _relative_gradient(problem, z, q):
    """||Jᵀq|| / (||J||₂ ||q||) with the exact (AD) Jacobian: 0 at a least-squares stationary point."""
    J = scaled_jacobian(problem, z, q, NewtonOptions(jacobian="ad"))
    return np.linalg.norm(J.T @ q) / (np.linalg.norm(J, 2) * np.linalg.norm(q))


@pytest.mark.parametrize("CL", [3.0, 0.6])
@pytest.mark.parametrize("newton", [{}, {"newton.jacobian": "ad"}, {"newton.fd_scheme": "central"},
                                    {"newton.jacobian_update": "broyden"}])
def test_over_determined_compromise_is_least_squares(CL, newton):
    case = _load("linear_cruise.toml", **{"condition.type": "simplified", "condition.CL": CL}, **newton)
    problem = case.problem
    assert (problem.m, problem.n) == (6, 4)
    r = solve_newton(problem, case.newton)
    assert r.status is TrimStatus.LEAST_SQUARES and not r.success, (r.status, r.message)
    assert "'CL'" in r.message and "misses" in r.message
    assert r.iterations <= 15 < case.newton.max_iterations
    q = r.residual / problem.output_scale
    assert _relative_gradient(problem, r.z, q) < 1e-6
    ri = solve_ipopt(problem)
    assert ri.status is TrimStatus.LEAST_SQUARES
    assert r.quality == pytest.approx(ri.quality, rel=1e-9)
    assert np.allclose(r.z / problem.input_scale, ri.z / problem.input_scale, atol=1e-5)


def test_tight_relative_bound_is_not_a_compromise(flight3, cruise_condition):
    """m > n with a tiny max_step: Q falls only slowly but the step has not stopped converging (and Jᵀq is
    far from 0), so the trim is not declared a least-squares compromise."""
    from trimopt.trim.problem import TrimProblem

    problem = TrimProblem(flight3, cruise_condition, ["alpha", "eta"], {"CL": 0.5, "Cm": 0.0, "CD": 0.02},
                          fixed={"V": cruise_condition.V}, output_scale={"CD": 0.1},
                          max_step={"alpha": 1e-12})
    r = solve_newton(problem, NewtonOptions(max_iterations=5))
    assert r.status is TrimStatus.MAX_ITERATIONS and not r.success


@pytest.mark.parametrize("name, iterations", [("linear_cruise.toml", 3), ("transport_cruise.toml", 2),
                                              ("transport_cruise_6dof.toml", 3), ("linear_cruise_2x2.toml", 1)])
def test_square_cases_unchanged(name, iterations):
    case = _load(name)
    r = solve_newton(case.problem, case.newton)
    assert r.status is TrimStatus.QUALITY_TOLERANCE and r.iterations == iterations


def test_broyden_restarts_before_declaring():
    """With Broyden updates the compromise is declared only from a step with a fresh Jacobian."""
    case = _load("linear_cruise.toml", **{"condition.type": "simplified", "condition.CL": 3.0,
                                          "newton.jacobian_update": "broyden"})
    r = solve_newton(case.problem, case.newton)
    assert r.status is TrimStatus.LEAST_SQUARES
    last_step = [h for h in r.history if h.kappa is not None][-1]
    assert last_step.extra["jacobian"] == "full"
    assert r.solver_stats["least_squares_gradient"] < 1e-6
