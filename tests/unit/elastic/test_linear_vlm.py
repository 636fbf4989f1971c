"""The linear aerodynamics of the elastic routes against the full VLM and against rigid-body motion."""

import math
from pathlib import Path

import numpy as np
import pytest

from trimopt.aero.vlm import solve_vlm
from trimopt.elastic.linear_vlm import LinearVLM
from trimopt.io.model_file import load_aircraft

MODELS = Path(__file__).resolve().parents[3] / "models"


@pytest.fixture(scope="module")
def wing():
    ac = load_aircraft(MODELS / "straight_wing.toml")
    return ac, LinearVLM(ac.aero.lattice, ac.reference, 0.0, (), 1.225)


def test_rigid_lift_matches_full_vlm(wing):
    """Undeformed: free-stream Kutta–Joukowski forces give the full VLM's CL (which adds the induced
    velocity) to 0.5 % on a flat A = 10 wing at α = 4°; both solve the same circulation."""
    ac, lin = wing
    alpha = math.radians(4.0)
    full = solve_vlm(ac.aero.lattice, ac.reference, 50.0, alpha)
    lin_loads = lin.loads([alpha, 0, 0, 0, 0], [], 50.0, 0.0)
    assert lin_loads.coefficients[0] == pytest.approx(full.CL, rel=5e-3)
    assert np.allclose(lin_loads.gamma, full.gamma, rtol=1e-10, atol=1e-12)


def test_rigid_pitch_deformation_equals_alpha_change(wing):
    """A 'deformation' that pitches the whole lattice nose-up by θ (TE down: Δz = −θ (x − x_ref)) acts
    through the rotated normals exactly like α + θ (first order: CL to 1e-6 relative at θ = 0.01°)."""
    ac, lin = wing
    alpha, theta = math.radians(2.0), math.radians(0.01)
    corners = ac.aero.lattice.corners_g
    dx = np.zeros_like(corners)
    dx[..., 2] = -theta * (corners[..., 0] - ac.reference.point_g[0])
    lin.set_deformation(dx)
    deformed = lin.loads([alpha, 0, 0, 0, 0], [], 60.0, 0.0).coefficients[0]
    lin.set_deformation(None)
    pitched = lin.loads([alpha + theta, 0, 0, 0, 0], [], 60.0, 0.0).coefficients[0]
    assert deformed == pytest.approx(pitched, rel=1e-6)


def test_first_order_normal_change_matches_the_deformed_lattice(wing):
    """Reference: the normals of the lattice with its corners really displaced (``Lattice.deformed``), for a
    bending, twisting and sweeping displacement of amplitude ε. The first-order change differs from them by
    O(ε²): measured 2.2e-4 at ε = 1e-3 and 2.2e-6 at ε = 1e-4, against changes of 2.1e-2 and 2.1e-3."""
    ac, lin = wing
    lat = ac.aero.lattice
    c = lat.corners_g
    errors = []
    for eps in (1e-3, 1e-4):
        dx = np.zeros_like(c)
        dx[..., 2] = eps * (c[..., 1] ** 2 + 0.3 * c[..., 0] * c[..., 1])
        dx[..., 0] = 0.2 * eps * c[..., 1]
        exact = lat.deformed(dx).normal_g
        errors.append(np.abs(lin.normals([], dx) - exact).max())
        assert errors[-1] <= 20 * eps * np.abs(exact - lat.normal_g).max()  # measured 10.5 eps
    assert errors[0] / errors[1] > 90  # second order
