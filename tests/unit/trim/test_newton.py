"""The bounded SVD Newton trim (paper eqs. 1-2 and its five stopping criteria)."""

import casadi as ca
import numpy as np
import pytest
from helpers import make_problem

from trimopt.aero.base import AeroModelBase, aero_function_symbols
from trimopt.errors import CouplingError
from trimopt.flight.eom import FlightModel
from trimopt.trim.newton import NewtonOptions, scaled_jacobian, solve_newton
from trimopt.trim.nlp import solve_ipopt
from trimopt.trim.problem import TrimProblem
from trimopt.trim.status import TrimStatus
from trimopt.trim.step import svd_step


def eom_residual(problem, result):
    """Evaluate the EOM Function directly at the returned inputs (independent of the solver)."""
    model = problem.model
    x = np.array([result.inputs[n] for n in model.input_names])
    return model.evaluate(x, problem.condition.env())


@pytest.mark.parametrize("dof", [3, 6])
@pytest.mark.parametrize("jacobian", ["ad", "fd"])
def test_cruise_trim_satisfies_eom(request, dof, jacobian, cruise_condition):
    """docs/references.md: a trimmed state gives u̇ = ẇ = q̇ = 0 (and v̇ = ṗ = ṙ = 0 in 6-DoF) to 1e-8,
    with L = W cosγ and T = D + W sinγ for thrust along x_b through the CG."""
    model = request.getfixturevalue(f"flight{dof}")
    problem = make_problem(model, cruise_condition)
    result = solve_newton(problem, NewtonOptions(jacobian=jacobian))
    assert result.success and result.status is TrimStatus.QUALITY_TOLERANCE
    out = eom_residual(problem, result)
    names = ["udot", "wdot", "qdot"] + (["vdot", "pdot", "rdot"] if dof == 6 else [])
    assert max(abs(out[n]) for n in names) < 1e-8
    W = model.aircraft.mass.mass * cruise_condition.g
    a = result.inputs["alpha"]
    # thrust along x_b: the wind-axis balance is L + T sinα = W cosγ, T cosα = D + W sinγ
    T = result.inputs["thrust"]
    assert out["L"] + T * np.sin(a) == pytest.approx(W, rel=1e-10)
    assert T * np.cos(a) == pytest.approx(out["D"], rel=1e-10)
    assert result.iterations <= 8


def test_climb_force_balance(flight6, cruise_condition):
    """Steady climb, thrust along x_b: L + T sinα = W cosγ and T cosα = D + W sinγ (to 1e-10)."""
    gamma = np.radians(4.0)
    problem = make_problem(flight6, cruise_condition, "climb", gamma=gamma)
    r = solve_newton(problem)
    assert r.success
    W = flight6.aircraft.mass.mass * cruise_condition.g
    T, a = r.inputs["thrust"], r.inputs["alpha"]
    assert r.outputs["gamma"] == pytest.approx(gamma, abs=1e-12)
    assert r.outputs["L"] + T * np.sin(a) == pytest.approx(W * np.cos(gamma), rel=1e-10)
    assert T * np.cos(a) == pytest.approx(r.outputs["D"] + W * np.sin(gamma), rel=1e-10)


def test_quadratic_convergence_with_ad(flight3, cruise_condition):
    """Newton with the exact Jacobian converges quadratically: e_{k+1} <= C e_k^2 with C bounded."""
    problem = make_problem(flight3, cruise_condition, initial={"alpha": 0.0, "eta": 0.0, "theta": 0.0,
                                                               "thrust": 80000.0})
    r = solve_newton(problem, NewtonOptions(jacobian="ad", tol_quality=1e-14))
    z_star = r.z / problem.input_scale
    errors = [np.linalg.norm(np.array(list(h.z.values())) / problem.input_scale - z_star) for h in r.history]
    errors = [e for e in errors if e > 1e-9]
    assert len(errors) >= 3
    ratios = [errors[k + 1] / errors[k] ** 2 for k in range(len(errors) - 1)]
    assert max(ratios) < 10.0, ratios
    assert errors[-1] / errors[-2] < 1e-2


def test_fd_vs_ad_jacobian(flight6, cruise_condition):
    """Forward FD agrees with AD to 1e-5 relative, central FD to 1e-8 (step 1e-7 / 1e-5 scaled)."""
    problem = make_problem(flight6, cruise_condition)
    z = problem.z0 + np.array([0.01, -0.01, 0.02, 1000.0])
    q = problem.residual(z)
    J_ad = scaled_jacobian(problem, z, q, NewtonOptions(jacobian="ad"))
    J_fw = scaled_jacobian(problem, z, q, NewtonOptions(jacobian="fd", fd_step=1e-7))
    J_ce = scaled_jacobian(problem, z, q, NewtonOptions(jacobian="fd", fd_scheme="central", fd_step=1e-5))
    scale = np.abs(J_ad).max()
    assert np.abs(J_fw - J_ad).max() < 1e-5 * scale
    assert np.abs(J_ce - J_ad).max() < 1e-8 * scale


def test_svd_step_truncation_and_min_norm():
    """Rank-deficient J: the truncated SVD gives the minimum-norm least-squares step."""
    J = np.array([[1.0, 1.0], [2.0, 2.0]])
    q = np.array([1.0, 2.0])
    step, s, rank = svd_step(J, q, 1e-10)
    assert rank == 1 and s[1] < 1e-12
    assert np.allclose(step, [0.5, 0.5])
    assert np.allclose(step, np.linalg.pinv(J) @ q)


# ---------------------------------------------------------------- the five stopping criteria
def test_criterion_1_max_iterations(flight3, cruise_condition):
    r = solve_newton(make_problem(flight3, cruise_condition), NewtonOptions(max_iterations=1))
    assert r.status is TrimStatus.MAX_ITERATIONS and not r.success
    assert r.iterations == 1 and "not met" in r.message


def test_criterion_2_quality_tolerance(flight3, cruise_condition):
    r = solve_newton(make_problem(flight3, cruise_condition), NewtonOptions(tol_quality=1e-6))
    assert r.status is TrimStatus.QUALITY_TOLERANCE and r.success and r.quality <= 1e-6


def test_criterion_3_step_tolerance(flight3, cruise_condition):
    """With an unreachable quality tolerance the step norm ends the trim, successfully."""
    r = solve_newton(make_problem(flight3, cruise_condition), NewtonOptions(tol_quality=1e-300, tol_step=1e-9))
    assert r.status is TrimStatus.STEP_TOLERANCE and r.success and r.quality < 1e-12


class AtanAero(AeroModelBase):
    """CL = atan(5 α): Newton on atan diverges from |5 α0| > 1.39 (classic overshoot)."""

    expensive = False
    control_names = ("eta",)

    def function(self):
        s, c, V, m = aero_function_symbols(1)
        return ca.Function("aero_atan", [s, c, V, m], [ca.vertcat(ca.atan(5 * s[0]), 0, 0, 0, 0, 0)])


def test_criterion_4_quality_increase(linear_aircraft, cruise_condition):
    """Newton on CL = atan(5α) from α0 = 0.4 overshoots: without backtracking Q rises → QUALITY_INCREASED
    at the initial (best) point; with the default step halving the same trim converges."""
    model = FlightModel(linear_aircraft, AtanAero(), dof=3)
    problem = TrimProblem(model, cruise_condition, ["alpha"], {"CL": 0.0}, fixed={"V": cruise_condition.V},
                          initial={"alpha": 0.4})
    r = solve_newton(problem, NewtonOptions(max_backtracks=0))
    assert r.status is TrimStatus.QUALITY_INCREASED and not r.success
    assert r.z[0] == 0.4 and r.quality == pytest.approx(np.arctan(2.0))
    r2 = solve_newton(problem)
    assert r2.success and abs(r2.z[0]) < 1e-10


def test_criterion_5_bound_blocks(flight3, cruise_condition):
    """A 12° climb beyond the thrust limit: BOUND_BLOCKED naming the target gamma and the input thrust."""
    problem = make_problem(flight3, cruise_condition, "climb", gamma=np.radians(12.0))
    r = solve_newton(problem)
    assert r.status is TrimStatus.BOUND_BLOCKED and not r.success
    assert "'gamma'" in r.message and "'thrust'" in r.message and "upper bound" in r.message
    assert r.active_bounds == {"thrust": "upper"}
    assert r.inputs["thrust"] == pytest.approx(problem.upper[3])


def test_bounds_honoured_at_every_iterate(flight3, cruise_condition):
    """Absolute and relative bounds hold at every iterate: lo <= z_k <= hi and |z_{k+1} − z_k| <= max_step."""
    max_step = {"alpha": np.radians(1.0), "eta": np.radians(0.2), "theta": np.radians(1.0), "thrust": 5000.0}
    bounds = {"alpha": (-0.1, 0.2), "eta": (np.radians(-0.3), 0.1)}
    problem = make_problem(flight3, cruise_condition, max_step=max_step, bounds=bounds,
                           initial={"alpha": 0.0, "eta": 0.0, "theta": 0.0, "thrust": 60000.0})
    r = solve_newton(problem, NewtonOptions(max_iterations=60))
    Z = np.array([list(h.z.values()) for h in r.history])
    assert np.all(Z >= problem.lower - 1e-15) and np.all(Z <= problem.upper + 1e-15)
    steps = np.abs(np.diff(Z, axis=0))
    assert np.all(steps <= problem.max_step * (1 + 1e-12))
    # eta's bound (-0.3°) is tighter than the trim value (-0.51°): the trim must stop on it
    assert r.status is TrimStatus.BOUND_BLOCKED and "'eta'" in r.message
    kappas = [h.kappa for h in r.history if h.kappa is not None]
    assert min(kappas) < 1.0


def test_m_greater_than_n_least_squares(flight3, cruise_condition):
    """m = 3 > n = 2: the Newton step-tolerance point satisfies the normal equations Jᵀq = 0 (1e-10)
    and equals scipy.optimize.least_squares to 1e-8. The compromise misses CD = 0.02, so it is not a
    trim (issue 13: status least_squares, success False, for both solvers)."""
    from scipy.optimize import least_squares

    problem = TrimProblem(flight3, cruise_condition, ["alpha", "eta"], {"CL": 0.5, "Cm": 0.0, "CD": 0.02},
                          fixed={"V": cruise_condition.V}, output_scale={"CD": 0.1})
    r = solve_newton(problem, NewtonOptions(tol_step=1e-13))
    assert r.status is TrimStatus.LEAST_SQUARES and not r.success and "'CD'" in r.message
    q = r.residual / problem.output_scale
    J = r.jacobian / problem.output_scale[:, None]
    assert np.abs(J.T @ q).max() < 1e-10
    ref = least_squares(problem.residual, problem.z0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert np.allclose(r.z, ref.x, atol=1e-8)
    ri = solve_ipopt(problem)
    assert ri.status is TrimStatus.LEAST_SQUARES and not ri.success and np.allclose(ri.z, r.z, atol=1e-8)


def test_m_less_than_n(flight3, cruise_condition):
    """m = 3 < n = 4 (γ free): Newton's minimum-norm steps reach Q ≤ 1e-10; Ipopt with objective
    'thrust' finds the glide T = 0 and equals a 3×3 trim with thrust fixed at 0 (to 1e-8)."""
    targets = {"udot": 0.0, "wdot": 0.0, "qdot": 0.0}
    fixed = {"V": cruise_condition.V}
    problem = make_problem(flight3, cruise_condition, targets=targets, objective="thrust")
    rn = solve_newton(problem)
    assert rn.success and rn.quality < 1e-10
    ri = solve_ipopt(problem)
    assert ri.success and ri.status is TrimStatus.OPTIMAL
    assert ri.inputs["thrust"] == pytest.approx(0.0, abs=1e-6)
    glide = TrimProblem(flight3, cruise_condition, ["alpha", "eta", "theta"], targets,
                        fixed={**fixed, "thrust": 0.0}, initial={"alpha": 0.05})
    rg = solve_newton(glide)
    assert rg.success
    for n in ("alpha", "eta", "theta"):
        assert ri.inputs[n] == pytest.approx(rg.inputs[n], abs=1e-8)
    W = flight3.aircraft.mass.mass * cruise_condition.g
    assert np.sin(-rg.outputs["gamma"]) == pytest.approx(rg.outputs["D"] / W, rel=1e-9)


@pytest.mark.parametrize("kind", ["cruise", "simplified", "climb", "acceleration"])
@pytest.mark.parametrize("dof", [3, 6])
def test_newton_and_ipopt_agree(request, kind, dof, cruise_condition):
    """Both solvers return the same trim to 1e-8 (issue 2), residual below 1e-8."""
    model = request.getfixturevalue(f"flight{dof}")
    kw = {"gamma": np.radians(3.0)} if kind == "climb" else ({"acceleration": 0.5} if kind == "acceleration" else {})
    problem = make_problem(model, cruise_condition, kind, **kw)
    rn, ri = solve_newton(problem), solve_ipopt(problem)
    assert rn.success and ri.success, (rn.message, ri.message)
    assert np.allclose(rn.z / problem.input_scale, ri.z / problem.input_scale, atol=1e-8)
    assert np.abs(rn.residual).max() < 1e-8 and np.abs(ri.residual).max() < 1e-8


def test_acceleration_condition(flight6, cruise_condition):
    """Constant acceleration along the path: V̇ = a, γ and α constant (α̇ = 0, q̇ = 0)."""
    r = solve_newton(make_problem(flight6, cruise_condition, "acceleration", acceleration=0.8, gamma=0.02))
    assert r.success
    assert r.outputs["Vdot"] == pytest.approx(0.8, abs=1e-10)
    assert r.outputs["gamma"] == pytest.approx(0.02, abs=1e-12)
    assert abs(r.outputs["alphadot"]) < 1e-10


# ---------------------------------------------------------------- failures that must stay clean
class FailingAero(AeroModelBase):
    """A casadi.Callback provider that raises CouplingError after ``fail_after`` evaluations."""

    expensive = True
    control_names = ("eta",)

    def __init__(self, fail_after):
        self.n_loads_evaluations = 0
        self.last_error = None
        outer = self

        class CB(ca.Callback):
            def __init__(self):
                ca.Callback.__init__(self)
                self.construct("failing_loads", {"enable_fd": True})

            def get_n_in(self):
                return 4

            def get_n_out(self):
                return 1

            def get_sparsity_in(self, i):
                return ca.Sparsity.dense([5, 1, 1, 1][i], 1)

            def get_sparsity_out(self, i):
                return ca.Sparsity.dense(6, 1)

            def eval(self, args):
                outer.n_loads_evaluations += 1
                if outer.n_loads_evaluations > fail_after:
                    outer.last_error = CouplingError("FSI loop diverged (test)")
                    raise outer.last_error
                a, eta = float(args[0][0]), float(args[1][0])
                CL = 0.25 + 5.5 * a + 0.35 * eta
                return [ca.DM([CL, 0.02 + 0.045 * CL**2, 0, 0, 0.05 - 1.2 * a - 1.4 * eta, 0])]

        self._cb = CB()
        s, c, V, m = aero_function_symbols(1)
        self._f = ca.Function("aero_failing", [s, c, V, m], [self._cb(s, c, V, m)],
                              ["state", "controls", "V", "mach"], ["C"])

    def function(self):
        return self._f


def test_failing_loads_provider_stops_cleanly(linear_aircraft, cruise_condition):
    """A CouplingError mid-trim gives LOADS_FAILED with the history so far, for both solvers."""
    aero = FailingAero(fail_after=8)
    model = FlightModel(linear_aircraft, aero, dof=3)
    problem = make_problem(model, cruise_condition)
    r = solve_newton(problem, NewtonOptions(jacobian="fd"))
    assert r.status is TrimStatus.LOADS_FAILED and not r.success
    assert "diverged" in r.message and len(r.history) >= 1
    assert r.evaluations["loads"] >= 8
    aero.n_loads_evaluations = 0
    ri = solve_ipopt(problem)
    assert ri.status is TrimStatus.LOADS_FAILED and "diverged" in ri.message


def test_nan_model_is_numerical_error(linear_aircraft, cruise_condition):
    class NaNAero(AeroModelBase):
        expensive = False
        control_names = ("eta",)

        def function(self):
            s, c, V, m = aero_function_symbols(1)
            return ca.Function("aero_nan", [s, c, V, m], [ca.vertcat(ca.sqrt(s[0] - 1.0), 0, 0, 0, 0, 0)])

    model = FlightModel(linear_aircraft, NaNAero(), dof=3)
    r = solve_newton(make_problem(model, cruise_condition))
    assert r.status is TrimStatus.NUMERICAL_ERROR and not r.success


def test_broyden_updates_cut_jacobians(flight3, cruise_condition):
    """Broyden's update reaches the same trim (1e-8) with fewer full Jacobians (fewer FD evaluations)."""
    problem = make_problem(flight3, cruise_condition, initial={"alpha": 0.0, "eta": 0.0, "theta": 0.0,
                                                               "thrust": 60000.0})
    full = solve_newton(problem, NewtonOptions(jacobian="fd"))
    n_full = full.evaluations["residual"]
    problem.n_residual_evaluations = 0
    bro = solve_newton(problem, NewtonOptions(jacobian="fd", jacobian_update="broyden"))
    assert bro.success and np.allclose(bro.z / problem.input_scale, full.z / problem.input_scale, atol=1e-8)
    assert bro.solver_stats["full_jacobians"] < full.solver_stats["full_jacobians"]
    assert bro.evaluations["residual"] < n_full
    assert any(h.extra.get("jacobian") == "broyden" for h in bro.history)


def test_rank_deficient_square_problem_is_stalled_not_success(flight3, cruise_condition):
    """Review finding: trimming [α, Θ] to [CL, nz] (Θ moves neither) must not end as a success:
    the step vanishes with Q ≈ 0.5 and a rank-1 Jacobian → STALLED (Ipopt: infeasible)."""
    problem = TrimProblem(flight3, cruise_condition, ["alpha", "theta"], {"CL": 0.5, "nz": 2.0},
                          fixed={"V": cruise_condition.V})
    r = solve_newton(problem)
    assert r.status is TrimStatus.STALLED and not r.success and "rank 1" in r.message
    assert not solve_ipopt(problem).success


def test_tight_relative_bound_is_not_convergence(flight3, cruise_condition):
    """A tiny max_step makes κΔz tiny; criterion (3) looks at the full Newton step, so no false success."""
    problem = make_problem(flight3, cruise_condition, max_step={"thrust": 1e-9})
    r = solve_newton(problem, NewtonOptions(max_iterations=5))
    assert not r.success and r.status is TrimStatus.MAX_ITERATIONS
