"""Warm starts of the FSI provider (trimopt.fsi.callback.ElasticVLM): the first deformation of a new
solve is the nearest solved one moved along the slopes of the other solved states."""

from types import SimpleNamespace

import numpy as np
from helpers import MODELS

from trimopt.case import load_case
from trimopt.fsi.callback import ElasticVLM

SLOPES = np.random.default_rng(3).normal(size=(9, 2 * 4 * 3))  # d u / d (state, controls, V, mach)


class LinearCoupling:
    """A stand-in loop whose equilibrium deformation is linear in the inputs; records each start."""

    def __init__(self):
        self.starts = []

    def solve(self, state, controls, V, mach, u0=None, options=None):
        self.starts.append(None if u0 is None else np.array(u0))
        x = np.concatenate([state, controls, [V, mach]])
        u = (x @ SLOPES).reshape(2, 4, 3)
        return SimpleNamespace(coefficients=np.zeros(6), point_displacements_g=u, iterations=1)


def provider():
    vlm = SimpleNamespace(control_names=("eta", "aileron"))
    return ElasticVLM(vlm, LinearCoupling())


def test_prediction_is_exact_for_a_linear_response_in_the_span_of_the_solved_steps():
    """Reference: u(x) = x S. After a base state and one step in each of alpha and eta (the columns of a
    finite-difference Jacobian), the start at a Newton step in (alpha, eta) is u(x) to 1e-12; a step that
    also moves an input no solved state varied (beta) starts from the prediction of its (alpha, eta) part."""
    p = provider()
    base = np.array([0.01, 0.0, 0.0, 0.0, 0.0]), np.array([0.02, 0.0])
    p.solve(*base, 250.0, 0.8)
    p.solve(base[0] + [1e-4, 0, 0, 0, 0], base[1], 250.0, 0.8)
    p.solve(base[0], base[1] + [1e-4, 0], 250.0, 0.8)
    step = np.array([0.035, 0.0, 0.0, 0.0, 0.0]), np.array([-0.01, 0.0])
    p.solve(*step, 250.0, 0.8)
    exact = (np.concatenate([*step, [250.0, 0.8]]) @ SLOPES).reshape(2, 4, 3)
    assert p.coupling.starts[0] is None
    np.testing.assert_allclose(p.coupling.starts[-1], exact, rtol=0, atol=1e-12 * np.abs(exact).max())
    beta_step = np.array([0.03, 0.05, 0.0, 0.0, 0.0]), np.array([0.0, 0.0])
    p.solve(*beta_step, 250.0, 0.8)
    seen = (np.concatenate([beta_step[0] * [1, 0, 1, 1, 1], beta_step[1], [250.0, 0.8]]) @ SLOPES).reshape(2, 4, 3)
    np.testing.assert_allclose(p.coupling.starts[-1], seen, rtol=0, atol=1e-12 * np.abs(seen).max())


def test_a_solved_state_restarts_from_its_own_deformation():
    """With only one solved state (or at a solved state) the start is that state's deformation."""
    p = provider()
    state, controls = np.array([0.01, 0.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0])
    first = p.solve(state, controls, 250.0, 0.8).point_displacements_g
    p.solve(state + [1e-3, 0, 0, 0, 0], controls, 250.0, 0.8)
    np.testing.assert_array_equal(p.coupling.starts[-1], first)


def test_transport_trim_starts_its_newton_step_near_the_equilibrium():
    """On the partitioned transport trim (FD Newton, Aitken loop), the solve at the first Newton step starts
    within 1 % of the first residual from the undeformed mesh (19 m; that solve started at 5.5 m before the
    predictor, at 9e-3 m with it), and every Aitken solve starts with the relaxation the last one ended with."""
    case = load_case(MODELS / "cases" / "transport_cruise_elastic.toml",
                     overrides={"coupling.acceleration": "aitken"})
    result = case.run()
    solves = case.model.aero.results
    assert result.success and len(solves) >= 4
    first = solves[0].history[0].residual
    assert solves[3].history[0].residual < 0.01 * first
    for before, after in zip(solves[:-1], solves[1:]):
        assert after.history[0].relaxation == before.history[-1].relaxation
