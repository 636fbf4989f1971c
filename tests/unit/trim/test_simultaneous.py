"""Simultaneous trim of a coupled loop (trimopt.trim.simultaneous, newton.fsi = "simultaneous")."""

import dataclasses

import numpy as np
import pytest
from helpers import MODELS, uncorrected_phase

from trimopt.case import load_case
from trimopt.errors import CouplingError, ModelError
from trimopt.fsi.callback import SimultaneousLoop
from trimopt.trim import simultaneous
from trimopt.trim.newton import NewtonOptions

ELASTIC = MODELS / "cases" / "transport_cruise_elastic.toml"
#: The paper's method, which this case file sets and the default ``newton.fsi = "auto"`` does not take.
NESTED = {"newton.fsi": "nested"}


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
    gives alpha and eta to 1e-9 rad (the problem's tolerance: Q <= 1e-9) with less than half the coupling
    iterations (measured: 5 against 26, after 7 iterations of the linear predictor and 13 on it in the real loop's
    4 corrections; session 12; 9 without the corrections, session 11). Its last coupling
    iteration is the FSI equilibrium (the structure returned its start to tol_displacement): it is the one
    FSI solve, and no further aerodynamic solve confirms it."""
    nested = load_case(ELASTIC, overrides=NESTED).run()
    case = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"})
    result = case.run()
    assert nested.success and result.success
    for name in ("alpha", "eta"):
        assert result.inputs[name] == pytest.approx(nested.inputs[name], abs=1e-9)
    c, stats = result.extra["coupling"], result.solver_stats
    assert stats["fsi"] == "simultaneous" and stats["simultaneous_converged"]
    assert c["fsi_solves"] == 1 and result.iterations == 0  # the start is already trimmed
    assert c["simultaneous_iterations"] == stats["simultaneous_iterations"] == c["coupling_iterations"]
    assert c["coupling_iterations"] < 0.5 * nested.extra["coupling"]["coupling_iterations"]
    # every stand-in solve: its phase (its B at the start: n), the B handed on (n + 1) and the corrections
    n = len(result.trim_inputs)
    assert stats["simultaneous_predictor_iterations"] > 0 and stats["simultaneous_correction_iterations"] > 0
    assert c["predictor_solves"] == (stats["simultaneous_predictor_iterations"] + 2 * n + 1
                                     + stats["simultaneous_correction_iterations"])
    assert c["last_solve"]["reason"] == "simultaneous" and c["last_solve"]["iterations"] == 1
    phase = [h for h in result.history if h.extra.get("phase") == "simultaneous"]
    assert len(phase) == stats["simultaneous_iterations"] and phase[-1].Q <= 1e-9
    assert [h.k for h in result.history] == list(range(len(result.history)))
    assert result.quality <= 1e-9
    assert result.quality == pytest.approx(phase[-1].Q, rel=1e-12)  # the accepted iteration's own residual


def test_the_linear_predictor_saves_real_coupling_iterations():
    """The same trim without the predictor (``coupling.predictor = "none"``): the same alpha and eta to
    1e-9 rad, with the frozen-deformation Jacobian's n solves on the real loop and more phase iterations
    (measured: 12 aerodynamic solves against 5)."""
    with_p = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    without = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous", "coupling.predictor": "none"}).run()
    assert with_p.success and without.success
    for name in ("alpha", "eta"):
        assert with_p.inputs[name] == pytest.approx(without.inputs[name], abs=1e-9)
    c_w, c_o = with_p.extra["coupling"], without.extra["coupling"]
    assert c_o["predictor_solves"] == 0 and without.solver_stats["simultaneous_jacobian_solves"] == 2
    assert with_p.solver_stats["simultaneous_jacobian_solves"] == 0
    assert c_w["coupling_iterations"] < c_o["coupling_iterations"]


def test_the_corrections_save_real_coupling_iterations(monkeypatch):
    """Reference: the same trim with the real loop iterated directly from the predictor's point (the stacked
    IQN-ILS iteration, session 11). Correcting the stand-in by each real iteration's defect reaches the same
    alpha and eta to 1e-9 rad with at most two thirds of the real coupling iterations (measured: 5 against 9),
    each correction converged on the stand-in (about 1 ms an iteration against 17 ms a real one)."""
    corrected = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    monkeypatch.setattr(simultaneous, "_corrected", uncorrected_phase)
    plain = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    assert corrected.success and plain.success
    for name in ("alpha", "eta"):
        assert corrected.inputs[name] == pytest.approx(plain.inputs[name], abs=1e-9)
    n_c, n_p = (r.extra["coupling"]["coupling_iterations"] for r in (corrected, plain))
    assert n_c <= 2 * n_p / 3
    assert plain.solver_stats["simultaneous_correction_iterations"] == 0
    assert corrected.solver_stats["simultaneous_correction_iterations"] > 0
    assert "corrections" in corrected.solver_stats["simultaneous_message"]


@pytest.mark.parametrize("failure", ["diverges", "raises"])
def test_a_failing_correction_falls_back_to_the_plain_step(monkeypatch, failure):
    """A corrected stand-in problem that diverges, or whose stand-in solve raises a CouplingError (forced
    here, at the first correction), leaves that real iteration the plain step of the stacked map: the trim
    still converges in its phase, to the same alpha and eta (1e-9 rad), and says that a correction failed."""
    reference = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    iterate = simultaneous._iterate
    failed = []

    def failing(*args, **kwargs):
        if kwargs.get("tol_residual") is None or failed:  # not a correction, or not the first
            return iterate(*args, **kwargs)
        failed.append(True)
        if failure == "raises":
            raise CouplingError("the stand-in failed")
        phase = iterate(*args, **kwargs)
        # what a diverged problem leaves is not to be used: NaN here
        return dataclasses.replace(phase, diverged=True, converged=False, z=np.full_like(phase.z, np.nan),
                                   u_structure=np.full_like(phase.u_structure, np.nan))

    monkeypatch.setattr(simultaneous, "_iterate", failing)
    result = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    assert failed and result.success and result.solver_stats["simultaneous_converged"]
    assert "(1 failed: the plain step)" in result.solver_stats["simultaneous_message"]
    for name in ("alpha", "eta"):
        assert result.inputs[name] == pytest.approx(reference.inputs[name], abs=1e-9)


def _sharing(monkeypatch, phase: str):
    """Let ``phase`` ("corrections" or "predictor") of the simultaneous trim start from no stand-in pairs and
    keep none for the others."""
    iterate = simultaneous._iterate

    def fresh(*args, **kwargs):
        correction = kwargs.get("tol_residual") is not None
        predictor = not correction and len(args) > 9 and args[9] is not None  # its relative_residual
        if (phase == "corrections" and correction) or (phase == "predictor" and predictor):
            kwargs["secants"] = []
        return iterate(*args, **kwargs)

    monkeypatch.setattr(simultaneous, "_iterate", fresh)


def test_the_corrections_share_the_stand_ins_pairs(monkeypatch):
    """The corrected problems differ from the stand-in by constants, so its IQN-ILS pairs serve each next one:
    the stand-in iterations of the corrections fall by a third or more with them (measured on the 2x2 cruise: 13
    against 24 with none; 14 with the predictor phase's pairs alone, not tested apart); without the predictor
    phase's pairs, the corrections need more (18, and 6 real iterations against 5). The same trim each time
    (1e-9 rad)."""
    shared = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    with monkeypatch.context() as m:
        _sharing(m, "corrections")
        alone = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    with monkeypatch.context() as m:
        _sharing(m, "predictor")
        unseeded = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    for r in (alone, unseeded):
        assert r.success and r.solver_stats["simultaneous_converged"]
        for name in ("alpha", "eta"):
            assert r.inputs[name] == pytest.approx(shared.inputs[name], abs=1e-9)

    def corrections(r):
        return r.solver_stats["simultaneous_correction_iterations"]

    assert corrections(shared) <= 2 * corrections(alone) / 3
    assert corrections(shared) < corrections(unseeded)
    real = [r.extra["coupling"]["coupling_iterations"] for r in (shared, unseeded)]
    assert real[0] <= real[1]


class _Capped:
    """The real loop with its own options but ``max_iterations`` (the phase's cap)."""

    def __init__(self, loop, max_iterations):
        self._loop = loop
        self.options = dataclasses.replace(loop.options, max_iterations=max_iterations)

    def __getattr__(self, name):
        return getattr(self._loop, name)


def test_a_corrected_phase_out_of_iterations_hands_over_to_the_nested_newton(monkeypatch):
    """The corrected phase capped at 3 real coupling iterations: unconverged, it hands its last iterate to the
    paper's Newton method (its deformation seeds the first FSI solve there), which trims to the same alpha and
    eta (1e-9 rad)."""
    reference = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    corrected = simultaneous._corrected

    def capped(problem, loop, *args, **kwargs):
        return corrected(problem, _Capped(loop, 3), *args, **kwargs)

    monkeypatch.setattr(simultaneous, "_corrected", capped)
    result = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    stats = result.solver_stats
    assert not stats["simultaneous_converged"] and stats["simultaneous_iterations"] == 3
    assert "max_iterations (3)" in stats["simultaneous_message"] and "3 corrections" in stats["simultaneous_message"]
    assert result.success and result.iterations >= 1 and result.extra["coupling"]["fsi_solves"] > 1
    for name in ("alpha", "eta"):
        assert result.inputs[name] == pytest.approx(reference.inputs[name], abs=1e-9)


def test_a_diverging_real_loop_ends_the_corrected_phase(monkeypatch):
    """A real loop whose structural answer grows without bound in the phase (forced: 1e4 times per coupling
    iteration after the first) ends the corrected phase as diverged (the residual above the loop's
    divergence_factor times its first one) at its second iteration; the trim goes back to its start and the
    paper's Newton method, whose FSI solves are not forced, trims to the same alpha and eta (1e-9 rad)."""
    reference = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"}).run()
    step = SimultaneousLoop.step
    count = []

    def growing(self, state, controls, V, mach, u):
        C, u_new = step(self, state, controls, V, mach, u)
        if not self.is_predictor:
            count.append(1)
            u_new = u_new * 1e4 ** (len(count) - 1)
        return C, u_new

    monkeypatch.setattr(SimultaneousLoop, "step", growing)
    case = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"})
    start = case.problem.start_point()
    result = case.run()
    stats = result.solver_stats
    assert not stats["simultaneous_converged"] and "grew" in stats["simultaneous_message"]
    assert stats["simultaneous_iterations"] == 2
    first_newton = next(h for h in result.history if h.extra.get("phase") != "simultaneous")
    assert np.allclose([first_newton.z[n] for n in result.trim_inputs], start, rtol=0, atol=1e-15)
    assert result.success
    for name in ("alpha", "eta"):
        assert result.inputs[name] == pytest.approx(reference.inputs[name], abs=1e-9)


@pytest.mark.slow
def test_a_target_the_corrected_stand_in_cannot_reach_ends_the_phase_early():
    """A partitioned pull-up with the thrust bounded to [231.7, 300] kN: the stand-in's own trim reaches it, the
    real loop does not. The corrections then fail (out of their CORRECTION_MAX_ITERATIONS), and after
    CORRECTION_FAILURES of them in a row the phase ends after 4 real coupling iterations (not the loop's 40),
    the stand-in iterations bounded; the Newton method then fails as the nested trim does (bound_blocked,
    naming the thrust bound and the missed flight-path angle). Measured: 31 coupling iterations and 0.7 s in
    all, against 70 and 1.4 s before the corrections stopped early (session 12) and 40 nested."""
    over = {"model.route": "partitioned", "coupling.acceleration": "iqn-ils", "newton.jacobian": "fd",
            "newton.fd_step": 1e-4, "newton.tol_quality": 1e-8, "coupling.tol_coefficients": 1e-10,
            "coupling.tol_displacement": 1e-8, "coupling.max_iterations": 40,
            "trim.bounds.thrust": [231700.0, 300000.0], "trim.initial.thrust": 240000.0}
    path = MODELS / "cases" / "transport_pullup.toml"
    nested = load_case(path, overrides={**over, **NESTED}).run()
    result = load_case(path, overrides={**over, "newton.fsi": "simultaneous"}).run()
    stats = result.solver_stats
    assert not stats["simultaneous_converged"] and "in a row failed" in stats["simultaneous_message"]
    assert stats["simultaneous_iterations"] <= 2 + simultaneous.CORRECTION_FAILURES
    n_corrections = stats["simultaneous_iterations"]
    assert stats["simultaneous_correction_iterations"] <= n_corrections * simultaneous.CORRECTION_MAX_ITERATIONS
    for r in (nested, result):
        assert not r.success and r.status.value == "bound_blocked"
        assert "thrust" in r.message and "gamma" in r.message


def test_a_corrected_stand_in_agrees_with_the_real_loop_at_its_iterate():
    """_Corrected: the stand-in shifted by the defect at (z, u) returns the real coefficients and structural
    answer there (to round-off), and the stand-in's own change elsewhere."""
    case = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"})
    pr, model = case.problem, case.model
    env = pr.condition.env()
    z = pr.start_point()
    inputs = model.aero_inputs(pr.input_vector(z), env)
    loop = model.aero.simultaneous_loop()
    linear = loop.predictor(*inputs)
    u = np.zeros(loop.shape)
    u[..., 2] = 0.01 * np.linspace(0.0, 1.0, loop.shape[1])  # some bending
    C, u_new = loop.step(*inputs, u)
    C_lin, u_lin = linear.step(*inputs, u)
    shifted = simultaneous._Corrected(linear, C - C_lin, u_new - u_lin)
    C_s, u_s = shifted.step(*inputs, u)
    assert np.allclose(C_s, C, rtol=0, atol=1e-14) and np.allclose(u_s, u_new, rtol=0, atol=1e-12)
    u2 = 1.5 * u
    C2_lin, u2_lin = linear.step(*inputs, u2)
    C2_s, u2_s = shifted.step(*inputs, u2)
    assert np.allclose(C2_s - C_s, C2_lin - C_lin, rtol=0, atol=1e-14)
    assert np.allclose(u2_s - u_s, u2_lin - u_lin, rtol=0, atol=1e-12)
    assert not np.allclose(C_lin, C, rtol=0, atol=1e-6)  # the defect is not nothing


def test_the_accepted_iteration_is_what_a_nested_solve_from_its_start_returns():
    """Reference: ElasticCoupling.solve started at the phase's last deformation converges after one coupling
    iteration (the one-iteration rule) with the same coefficients and deformation as the accepted
    equilibrium (to 1e-12: the influence solves refine with nearby LUs, ~1e-14)."""
    case = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"})
    result = case.run()
    provider = case.model.aero
    accepted = provider.last_result
    assert accepted.reason == "simultaneous"
    start = accepted.history[0].point_displacements_g
    st = [result.inputs.get("alpha", 0.0), 0.0, 0.0, 0.0, 0.0]
    key = next(k for k, v in provider._cache.items() if v is accepted)
    n_c = len(provider.control_names)
    state, controls, V, mach = np.array(key[:5]), np.array(key[5:5 + n_c]), key[-2], key[-1]
    assert state[0] == pytest.approx(st[0], abs=1e-15)
    again = provider.coupling.solve(state, controls, V, mach, u0=start, options=provider.options)
    assert again.iterations == 1 and again.converged
    assert np.allclose(again.coefficients, accepted.coefficients, rtol=0, atol=1e-12)
    u = accepted.point_displacements_g
    assert np.allclose(again.point_displacements_g, u, rtol=0, atol=1e-12 * np.abs(u).max())


def test_predictor_option_and_stand_in_checks():
    """``coupling.predictor`` takes "linear" or "none" (a ModelError naming the key otherwise); a loop's
    stand-in must share its lattice; the predictor's iterations do not count as aerodynamic solves."""
    with pytest.raises(ModelError, match="coupling.predictor"):
        load_case(ELASTIC, overrides={"coupling.predictor": "quadratic"})
    case = load_case(ELASTIC, overrides={"newton.fsi": "simultaneous"})
    provider = case.model.aero
    loop = provider.simultaneous_loop()
    state, controls, V, mach = np.zeros(5), np.zeros(len(provider.control_names)), 250.0, 0.85
    pred = loop.predictor(state, controls, V, mach)
    assert pred is not None and pred.predictor(state, controls, V, mach) is None  # no predictor of a predictor
    assert loop.predictor(state, controls, V, mach).coupling is pred.coupling  # kept per Mach number
    before = provider.n_coupling_iterations
    pred.step(state, controls, V, mach, np.zeros(pred.shape))
    assert provider.n_coupling_iterations == before and provider.n_predictor_solves == 1
    assert not pred.accept(state, controls, V, mach, np.zeros(pred.shape))  # a predictor's state is no equilibrium
    other = load_case(ELASTIC).model.aero.vlm
    with pytest.raises(ModelError, match="one lattice"):
        provider.coupling.with_loads_solver(other)
    none = load_case(ELASTIC, overrides={"coupling.predictor": "none"}).model.aero
    assert none.simultaneous_loop().predictor(state, controls, V, mach) is None


def test_an_unconverged_phase_hands_over_to_the_nested_newton(monkeypatch):
    """Without secants (plain iteration with the rigid frozen-deformation Jacobian) and limited to 6
    coupling iterations, the phase stops unconverged; the nested Newton then trims from its last point."""
    monkeypatch.setattr(simultaneous, "MAX_SECANTS", 0)
    init = SimultaneousLoop.__init__

    def six_iterations(self, provider, coupling=None):
        init(self, provider, coupling)
        self.options = dataclasses.replace(provider.options, max_iterations=6)

    monkeypatch.setattr(SimultaneousLoop, "__init__", six_iterations)
    nested = load_case(ELASTIC, overrides=NESTED).run()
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
    thrust to 1e-7 relative, as one FSI equilibrium (measured: 7 coupling iterations after 54
    stand-in solves, against 108; session 11: 14 after 31)."""
    over = {"model.route": "partitioned", "coupling.acceleration": "iqn-ils", "newton.jacobian": "fd",
            "newton.fd_step": 1e-4, "newton.tol_quality": 1e-8, "coupling.tol_coefficients": 1e-10,
            "coupling.tol_displacement": 1e-8, "coupling.max_iterations": 40}
    path = MODELS / "cases" / "transport_turn.toml"
    nested = load_case(path, overrides={**over, **NESTED}).run()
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
def test_simultaneous_trims_a_flexible_wing_in_a_fraction_of_the_nested_cost():
    """A wing 50x softer in bending and 12x in torsion at sea level (Mach 0.85), near its divergence: the
    nested trim needs 92 coupling iterations (its first FSI solve 21 of the 40 allowed; session 11: 118 and 33
    before; whether it makes it in 40 depends on round-off, so that is not what is tested), the simultaneous
    trim 10 (25 before the corrections, session 11). Both reach the same
    alpha and eta (to 1e-8 rad) with Q <= 1e-9; the simultaneous one with less than half the iterations."""
    over = {"condition.altitude": 0.0, "aircraft.structure.EI_flap_root": 2e9, "aircraft.structure.GJ_ratio": 0.05}
    nested = load_case(ELASTIC, overrides={**over, **NESTED}).run()
    result = load_case(ELASTIC, overrides={**over, "newton.fsi": "simultaneous"}).run()
    assert result.success and result.solver_stats["simultaneous_converged"] and result.quality <= 1e-9
    if nested.success:
        for name in ("alpha", "eta"):
            assert result.inputs[name] == pytest.approx(nested.inputs[name], abs=1e-8)
    counts = nested.extra["coupling"]["coupling_iterations"], result.extra["coupling"]["coupling_iterations"]
    assert counts[1] < 0.5 * counts[0]  # a failed nested trim counts its failed loops' iterations too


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
    nested = load_case(path, overrides={**over, **NESTED}).run()
    result = load_case(path, overrides={**over, "newton.fsi": "simultaneous"}).run()
    assert not result.solver_stats["simultaneous_converged"]
    for r in (nested, result):
        assert not r.success and r.status.value == "bound_blocked"
        assert "thrust" in r.message and "gamma" in r.message


def test_the_surrogate_is_built_only_when_a_jacobian_asks_for_it():
    """The 6-DoF elastic case with the reduced-order model as its Jacobian source (``jacobian =
    "surrogate"``). Loading builds no ROM; a simultaneous trim that converges in its phase never asks for a
    Jacobian and never builds it; the nested trim builds it at its first Jacobian and trims."""
    path = MODELS / "cases" / "transport_cruise_elastic_6dof.toml"
    surrogate = {"newton.jacobian": "surrogate"}
    case = load_case(path, overrides={**surrogate, "newton.fsi": "simultaneous"})
    assert case.problem.has_surrogate and case.problem._surrogate is None
    result = case.run()
    assert result.success and result.iterations == 0 and case.problem._surrogate is None
    nested = load_case(path, overrides={**surrogate, **NESTED})
    r = nested.run()
    assert r.success and nested.problem._surrogate is not None
    for name in ("alpha", "eta", "theta"):
        assert result.inputs[name] == pytest.approx(r.inputs[name], abs=1e-8)


def test_auto_takes_the_simultaneous_start_where_the_model_opens_its_loop():
    """``newton.fsi = "auto"`` (the default): the simultaneous start on a partitioned model (the 6-DoF elastic
    case, which sets no fsi), the paper's nested trim where the case file asks for it (the 2x2 paper case) and
    no phase at all on models without a loop (rigid VLM, reduced-order model); an unknown value names the key
    and the three choices."""
    assert NewtonOptions().fsi == "auto"
    auto = load_case(MODELS / "cases" / "transport_cruise_elastic_6dof.toml")
    assert auto.newton.fsi == "auto"
    r = auto.run()
    assert r.success and r.solver_stats.get("fsi") == "simultaneous" and r.extra["coupling"]["fsi_solves"] == 1
    paper = load_case(ELASTIC)
    assert paper.newton.fsi == "nested"
    for path in ("transport_cruise_6dof.toml", "transport_cruise_elastic_rom.toml"):
        r = load_case(MODELS / "cases" / path).run()
        assert r.success and "fsi" not in r.solver_stats, path
    with pytest.raises(ModelError, match=r"newton.fsi.*expected one of \['auto', 'nested', 'simultaneous'\]"):
        NewtonOptions(fsi="both")


def test_a_nested_trim_from_the_cases_guess_starts_at_the_stand_ins_trim():
    """``newton.fsi = "nested"`` without ``z0``: the Newton method starts where the linear predictor trims the
    stand-in (its first row there, Q = 1.5e-2 against 0.25 at the case's initial values; 7 stand-in iterations,
    measured), then converges the FSI loop at every residual as before. Reference: the same trim without the
    stand-in (``coupling.predictor = "none"``: no linear start, the first row at the case's initial values) and
    the same trim from a given ``z0`` (no linear start either): alpha and eta to 5e-10 rad (each within its Q
    tolerance of 1e-9)."""
    case = load_case(ELASTIC, overrides=NESTED)
    result = case.run()
    stats = result.solver_stats
    assert result.success and stats["fsi"] == "nested" and stats["linear_start_iterations"] > 0
    assert "linear predictor" in stats["linear_start_message"]
    first = result.history[0]
    z0 = case.problem.start_point()
    assert not np.allclose(list(first.z.values()), z0) and first.Q < 0.1
    none = load_case(ELASTIC, overrides={**NESTED, "coupling.predictor": "none"})
    plain = none.run()
    assert plain.success and "linear_start_iterations" not in plain.solver_stats
    assert np.allclose(list(plain.history[0].z.values()), z0, rtol=0, atol=0) and plain.history[0].Q > 0.2
    given = load_case(ELASTIC, overrides=NESTED).run(z0=z0 + 1e-3)
    assert given.success and "linear_start_iterations" not in given.solver_stats
    for r in (plain, given):
        assert np.allclose(r.z, result.z, rtol=0, atol=5e-10), (r.z, result.z)
