"""The paper's third case: rigid vs elastic trim of the transport through the partitioned FSI loop."""

from pathlib import Path

import numpy as np
import pytest

from trimopt.aero.base import STATE_NAMES
from trimopt.case import load_case
from trimopt.fsi.iteration import CouplingOptions
from trimopt.study.compare import compare_rigid_elastic

CASES = Path(__file__).resolve().parents[2] / "models" / "cases"


@pytest.fixture(scope="module")
def comparison():
    rigid = load_case(CASES / "transport_cruise.toml")
    elastic = load_case(CASES / "transport_cruise_elastic.toml")
    return compare_rigid_elastic(rigid, elastic), elastic


def test_elastic_trim_meets_targets(comparison):
    """CL = 0.46 to 1e-6 and Cm = 0 to 1e-8 at the aeroelastic equilibrium."""
    summary, _ = comparison
    r = summary["results"]["elastic"]
    assert r.success, r.message
    assert r.outputs["CL"] == pytest.approx(0.46, abs=1e-6) and abs(r.outputs["Cm"]) < 1e-8


def test_paper_four_trends(comparison):
    """Paper §4 / docs/references.md: elastic vs rigid → α higher, |η| higher, load towards the root, drag higher."""
    summary, _ = comparison
    assert all(summary["trends"].values()), summary["trends"]


def test_tip_deflection_about_six_percent(comparison):
    """The stiffness is calibrated to a 1 g tip deflection of about 6 % of the semi-span (5–7 %)."""
    summary, _ = comparison
    assert 0.05 < summary["tip_deflection_fraction"] < 0.07
    assert summary["elastic"]["tip_twist_deg"] < 0  # swept-wing bending washes the tip out


def test_fsi_counts_and_coupling_data(comparison):
    """FSI solves are counted; Θ/thrust-free 2×2 trim needs at most (n+1) per iteration + 1."""
    summary, _ = comparison
    r = summary["results"]["elastic"]
    c = r.extra["coupling"]
    assert c["fsi_solves"] >= 1 and c["coupling_iterations"] >= c["fsi_solves"]
    assert c["fsi_solves"] <= 3 * r.iterations + 1
    assert len(c["spanwise"]["eta"]) == len(c["spanwise"]["force_vertical"]) > 10
    assert r.evaluations["loads"] >= c["fsi_solves"]


def test_coupling_converges_from_undeformed_and_conserves_force(comparison):
    """At the trimmed state the loop converges from the undeformed mesh in a few iterations (≤ 15);
    the transferred structural force equals the aerodynamic wing force (1e-10 relative); no panel of the
    deformed lattice is inverted (normals keep their direction, areas change by < 5 %)."""
    summary, case = comparison
    inputs = summary["results"]["elastic"].inputs
    aero = case.model.aero
    st = np.array([inputs.get(n, 0.0) for n in STATE_NAMES])
    u = np.array([inputs[n] for n in aero.control_names])
    res = aero.coupling.solve(st, u, inputs["V"], case.condition.mach, options=aero.options)
    assert res.converged and res.iterations <= 15
    fa, fs = (np.array(res.force_conservation[k]) for k in ("force_sum_aero", "force_sum_struct"))
    assert np.abs(fa - fs).max() <= 1e-10 * np.abs(fa).max()
    lat = aero.coupling.vlm.lattice
    before = lat.corners_g
    after = before + aero.coupling.corner_displacements(res.point_displacements_g)

    def normals(c):
        return np.cross(c[:, 2] - c[:, 0], c[:, 1] - c[:, 3])

    n0, n1 = normals(before), normals(after)
    cos = np.einsum("ij,ij->i", n0, n1) / (np.linalg.norm(n0, axis=1) * np.linalg.norm(n1, axis=1))
    assert cos.min() > 0.9
    area = np.linalg.norm(n1, axis=1) / np.linalg.norm(n0, axis=1)
    assert np.abs(area - 1).max() < 0.05


def test_callback_jacobian_matches_direct_fd(comparison):
    """The Callback's Jacobian (active columns) equals a central difference of cold FSI solves (1e-4 rel)."""
    summary, case = comparison
    inputs = summary["results"]["elastic"].inputs
    aero = case.model.aero
    st = np.array([inputs.get(n, 0.0) for n in STATE_NAMES])
    u = np.array([inputs[n] for n in aero.control_names])
    V, M = inputs["V"], case.condition.mach
    blocks = aero.jacobian_blocks(st, u, V, M)
    h = 2e-4
    sp, sm = st.copy(), st.copy()
    sp[0] += h
    sm[0] -= h
    cp = aero.coupling.solve(sp, u, V, M, options=aero.options).coefficients
    cm = aero.coupling.solve(sm, u, V, M, options=aero.options).coefficients
    fd = (cp - cm) / (2 * h)
    assert blocks[0][0, 0] == pytest.approx(fd[0], rel=1e-4)  # dCL/dalpha
    assert blocks[0][4, 0] - case.model.aero.body_terms[2] == pytest.approx(fd[4], rel=1e-3, abs=1e-4)
    assert np.all(blocks[0][:, 1:] == 0)  # beta, p, q, r are not trim inputs: not differentiated


@pytest.mark.slow
def test_elastic_trim_with_ipopt_matches_newton(comparison):
    """Issue 4 'done when': the elastic case trims with Ipopt too (callback Jacobian by forward
    differences in the active inputs), the same state as Newton to 1e-7 rad."""
    summary, _ = comparison
    case = load_case(CASES / "transport_cruise_elastic.toml")
    r = case.run("ipopt")
    assert r.success, r.message
    ref = summary["results"]["elastic"]
    assert np.allclose(r.z, ref.z, atol=1e-7)
    assert r.extra["coupling"]["fsi_solves"] > 0


@pytest.mark.parametrize("method, relaxation, first, second", [
    ("iqn-ils", 1.0, 8, 6), ("aitken", 1.0, 11, 10), ("none", 0.5, 25, 16), ("iqn-ils", 0.5, 8, 5)])
def test_loop_updates_reach_one_equilibrium(comparison, method, relaxation, first, second):
    """The loop (trimopt.fsi.iteration.fixed_point) on the transport at alpha = 0.03, V = 230 m/s, M 0.78, from
    the undeformed mesh and then warm-started from that equilibrium at alpha + 1e-4: every update reaches the
    same equilibrium (CL to 1e-9, tip deflection to 1e-8 m; reference: IQN-ILS). Regression values: the
    iteration counts of both solves (measured on this change); Aitken keeps its factor and IQN-ILS its secant
    pairs for the next solve (both solves here), and IQN-ILS under-relaxes its first update."""
    _, case = comparison
    aero = case.model.aero
    loop = aero.coupling.with_loads_solver(aero.coupling.vlm)  # its own memory
    opts = CouplingOptions(acceleration=method, relaxation=relaxation, tol_coefficients=1e-10, tol_displacement=1e-8,
                           max_iterations=60)
    state, controls = np.array([0.03, 0.0, 0.0, 0.0, 0.0]), np.zeros(len(aero.control_names))
    a = loop.solve(state, controls, 230.0, 0.78, options=opts)
    omega = loop.memory.omega
    b = loop.solve(state + np.array([1e-4, 0, 0, 0, 0]), controls, 230.0, 0.78, u0=a.point_displacements_g,
                   options=opts)
    assert (a.iterations, b.iterations) == (first, second)
    assert a.coefficients[0] == pytest.approx(0.48075921364265684, abs=1e-9)
    assert a.tip_deflection == pytest.approx(2.0934021956830247, abs=1e-8)
    if method == "aitken":
        assert omega is not None and b.history[0].relaxation == omega
    if method == "iqn-ils":
        assert len(loop.memory.secants) == 2
        u1, u2 = (h.point_displacements_g for h in a.history[:2])
        r1 = a.history[0].residual
        assert np.linalg.norm(u2 - u1) == pytest.approx(relaxation * r1, rel=1e-12)


def test_loop_at_its_iteration_cap_raises_with_its_history_and_undoes_the_deformation(comparison):
    """(A) without accept_unconverged: a CouplingError with both iterations; the lattice is undeformed after."""
    from trimopt.errors import CouplingError

    _, case = comparison
    aero = case.model.aero
    loop = aero.coupling.with_loads_solver(aero.coupling.vlm)
    with pytest.raises(CouplingError, match=r"did not converge in 2 coupling iterations \(last residual .* m,") as err:
        loop.solve(np.array([0.03, 0, 0, 0, 0]), np.zeros(len(aero.control_names)), 230.0, 0.78,
                   options=CouplingOptions(max_iterations=2))
    assert len(err.value.history) == 2 and loop.vlm._dx is None
