"""Simultaneous trim of a coupled loop (trimopt.trim.simultaneous, newton.fsi = "simultaneous")."""

import dataclasses

import numpy as np
import pytest
from helpers import MODELS

from trimopt.case import load_case
from trimopt.errors import ModelError
from trimopt.fsi.callback import SimultaneousLoop
from trimopt.trim import simultaneous
from trimopt.trim.newton import NewtonOptions
from trimopt.trim.simultaneous import _iqn_ils

ELASTIC = MODELS / "cases" / "transport_cruise_elastic.toml"


def test_iqn_ils_solves_an_affine_fixed_point_problem_in_n_plus_one_steps():
    """Reference: x* = (I - A)^-1 b of G(x) = A x + b (n = 6, contraction 0.9). With n secant pairs
    the least-squares update is exact: |x - x*| < 1e-9 |x*| after n + 2 evaluations of G."""
    rng = np.random.default_rng(4)
    n = 6
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    A = Q @ np.diag(np.linspace(-0.9, 0.9, n)) @ Q.T
    b = rng.normal(size=n)
    x_star = np.linalg.solve(np.eye(n) - A, b)
    x, secants, f_prev, g_prev = np.zeros(n), [], None, None
    for _ in range(n + 2):
        g = A @ x + b
        f = g - x
        if f_prev is not None:
            secants.insert(0, (f - f_prev, g - g_prev))
        f_prev, g_prev = f, g
        x = _iqn_ils(x, g, f, secants)
    assert np.linalg.norm(x - x_star) < 1e-9 * np.linalg.norm(x_star)


def test_equations_with_the_models_own_coefficients_are_the_model():
    """FlightModel.equations(x, env, C) with C = aero(x) reproduces flight_6dof(x, env) to 1e-12, and
    residual_given_coefficients the problem's residual."""
    case = load_case(MODELS / "cases" / "transport_cruise_6dof.toml")
    pr, model = case.problem, case.model
    z = pr.start_point() + 0.01
    x = pr.x_base.copy()
    for i, name in enumerate(pr.trim_inputs):
        x[model.input_index(name)] = z[i]
    env = pr.condition.env()
    C = np.asarray(model.aero.function()(*model.aero_inputs(x, env))).ravel()
    y_given = np.asarray(model.equations(x, env, C)).ravel()
    y = np.asarray(model.function(x, env)).ravel()
    assert np.allclose(y_given, y, rtol=1e-12, atol=1e-12)
    q_given, _ = pr.residual_given_coefficients(z, C)
    assert np.allclose(q_given, pr.residual(z), rtol=1e-12, atol=1e-14)


def test_simultaneous_trim_reaches_the_nested_equilibrium_with_one_fsi_solve():
    """Reference: the paper's nested trim of the transport (2x2, partitioned FSI). The simultaneous trim
    gives alpha and eta to 1e-9 rad (the problem's tolerance: Q <= 1e-9), confirmed by a single nested FSI
    solve, with less than half the coupling iterations (measured: 14 against 35)."""
    nested = load_case(ELASTIC).run()
    case = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"})
    result = case.run()
    assert nested.success and result.success
    for name in ("alpha", "eta"):
        assert result.inputs[name] == pytest.approx(nested.inputs[name], abs=1e-9)
    c, stats = result.extra["coupling"], result.solver_stats
    assert stats["fsi"] == "simultaneous" and stats["simultaneous_converged"]
    assert c["fsi_solves"] == 1 and result.iterations == 0  # the start is already trimmed
    assert c["simultaneous_iterations"] == stats["simultaneous_iterations"]
    assert c["coupling_iterations"] < 0.5 * nested.extra["coupling"]["coupling_iterations"]
    phase = [h for h in result.history if h.extra.get("phase") == "simultaneous"]
    assert len(phase) == stats["simultaneous_iterations"] and phase[-1].Q <= 1e-9
    assert [h.k for h in result.history] == list(range(len(result.history)))
    assert result.quality <= 1e-9  # of the nested FSI solve, not of the phase


def test_an_unconverged_phase_hands_over_to_the_nested_newton(monkeypatch):
    """Without secants (plain iteration with the rigid frozen-deformation Jacobian) and limited to 6
    coupling iterations, the phase stops unconverged; the nested Newton then trims from its last point."""
    monkeypatch.setattr(simultaneous, "MAX_SECANTS", 0)
    init = SimultaneousLoop.__init__

    def six_iterations(self, provider):
        init(self, provider)
        self.options = dataclasses.replace(provider.options, max_iterations=6)

    monkeypatch.setattr(SimultaneousLoop, "__init__", six_iterations)
    nested = load_case(ELASTIC).run()
    result = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    stats = result.solver_stats
    assert not stats["simultaneous_converged"] and stats["simultaneous_iterations"] == 6
    assert "max_iterations" in stats["simultaneous_message"]
    assert result.success and result.iterations >= 1 and result.extra["coupling"]["fsi_solves"] > 1
    assert result.inputs["alpha"] == pytest.approx(nested.inputs["alpha"], abs=1e-9)


def test_simultaneous_needs_a_loop():
    with pytest.raises(ModelError, match="newton.fsi"):
        load_case(MODELS / "cases" / "transport_cruise.toml", overrides={"newton.fsi": "simultaneous"})
    with pytest.raises(ModelError, match="newton.fsi"):
        NewtonOptions(fsi="both")


@pytest.mark.slow
def test_simultaneous_steady_turn_equals_the_nested_one():
    """Reference: the nested partitioned trim of the transport's steady turn (10 trim inputs, asymmetric
    loads and deformation). The simultaneous trim gives every angle and rate to 1e-8 (rad, rad/s) and the
    thrust to 1e-7 relative, with one nested FSI solve (measured: 26 coupling iterations against 123)."""
    over = {"model.route": "partitioned", "coupling.acceleration": "iqn-ils", "newton.jacobian": "fd",
            "newton.fd_step": 1e-4, "newton.tol_quality": 1e-8, "coupling.tol_coefficients": 1e-10,
            "coupling.tol_displacement": 1e-8, "coupling.max_iterations": 40}
    path = MODELS / "cases" / "transport_turn.toml"
    nested = load_case(path, overrides=over).run()
    result = load_case(path, overrides={**over, "newton.fsi": "simultaneous"}).run()
    assert nested.success and result.success and result.solver_stats["simultaneous_converged"]
    for name in result.trim_inputs:
        if name == "thrust":
            assert result.inputs[name] == pytest.approx(nested.inputs[name], rel=1e-7)
        else:
            assert result.inputs[name] == pytest.approx(nested.inputs[name], abs=1e-8), name
    assert result.extra["coupling"]["fsi_solves"] == 1
    assert result.extra["coupling"]["coupling_iterations"] < 0.5 * nested.extra["coupling"]["coupling_iterations"]


@pytest.mark.slow
def test_simultaneous_trims_a_flexible_wing_the_nested_loop_cannot():
    """A wing 50x softer in bending and 12x in torsion at sea level (Mach 0.85): the nested trim's first FSI
    loop does not converge in 40 coupling iterations (loads_failed; the failed loops' aerodynamic solves are
    counted), while the simultaneous trim converges (39 iterations) and its start is confirmed by a
    nested FSI solve with Q <= 1e-9."""
    over = {"condition.altitude": 0.0, "aircraft.structure.EI_flap_root": 2e9, "aircraft.structure.GJ_ratio": 0.05}
    nested = load_case(ELASTIC, overrides=over).run()
    # the failed loops' aerodynamic solves are counted (80 here; at least the first loop's 40 anywhere)
    assert nested.status.value == "loads_failed" and nested.extra["coupling"]["coupling_iterations"] >= 40
    result = load_case(ELASTIC, overrides={**over, "newton.fsi": "simultaneous"}).run()
    assert result.success and result.solver_stats["simultaneous_converged"] and result.quality <= 1e-9


@pytest.mark.slow
def test_an_unreachable_target_fails_as_in_the_nested_trim():
    """A partitioned pull-up with the thrust capped below its need: the simultaneous phase cannot converge,
    the nested Newton takes over from its best point, and the trim fails as the nested one does —
    bound_blocked, naming the thrust bound and the missed flight-path angle (before, starting on the bound,
    it ended as quality_increased)."""
    over = {"model.route": "partitioned", "coupling.acceleration": "iqn-ils", "newton.jacobian": "fd",
            "newton.fd_step": 1e-4, "newton.tol_quality": 1e-8, "coupling.tol_coefficients": 1e-10,
            "coupling.tol_displacement": 1e-8, "coupling.max_iterations": 40, "trim.bounds.thrust": [0.0, 150000.0]}
    path = MODELS / "cases" / "transport_pullup.toml"
    nested = load_case(path, overrides=over).run()
    result = load_case(path, overrides={**over, "newton.fsi": "simultaneous"}).run()
    assert not result.solver_stats["simultaneous_converged"]
    for r in (nested, result):
        assert not r.success and r.status.value == "bound_blocked"
        assert "thrust" in r.message and "gamma" in r.message
