"""Unit tests of trimopt.fsi.deform: RBF mesh deformation and the panel-quality check (paper §3)."""

from __future__ import annotations

import numpy as np
import pytest

from trimopt.errors import ModelError
from trimopt.fsi.deform import RBFMeshDeformer, inverted_panels

SEMI_SPAN = 15.0
SWEEP = np.radians(25.0)
EA_FRAC = 0.40
TIP_DEFLECTION = 0.06 * SEMI_SPAN           # 6 % of the semi-span [m]
TIP_TWIST = np.radians(3.0)


def chord(y):
    return 4.0 - 0.15 * y


def lattice(n_span=20, n_chord=8, curve=0.0):
    """Corner points (n_chord + 1, n_span + 1, 3) of a swept tapered wing lattice, z = curve · y² [m]."""
    y = np.linspace(0.0, SEMI_SPAN, n_span + 1)
    s = np.linspace(0.0, 1.0, n_chord + 1)
    x = y[None, :] * np.tan(SWEEP) + s[:, None] * chord(y)[None, :]
    yy = np.broadcast_to(y, x.shape)
    return np.stack([x, yy, curve * yy**2], axis=-1)


def rib_points(n_ribs=11, curve=0.0):
    """LE, elastic-axis and TE control points at rib stations (3 n_ribs, 3) [m]."""
    y = np.linspace(0.0, SEMI_SPAN, n_ribs)
    frac = np.array([0.0, EA_FRAC, 1.0])
    x = y[:, None] * np.tan(SWEEP) + frac[None, :] * chord(y)[:, None]
    yy = np.broadcast_to(y[:, None], x.shape)
    return np.stack([x, yy, curve * yy**2], axis=-1).reshape(-1, 3)


def bending_twist(points):
    """Exact displacement [m] of w(y) = c y² (tip 6 % semi-span) plus a finite nose-up twist growing
    linearly to 3° at the tip about the spanwise line through the local elastic-axis point."""
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    x_ea = y * np.tan(SWEEP) + EA_FRAC * chord(y)
    th = TIP_TWIST * y / SEMI_SPAN
    dx = (x - x_ea) * (np.cos(th) - 1.0) + z * np.sin(th)
    dz = -(x - x_ea) * np.sin(th) + z * (np.cos(th) - 1.0) + TIP_DEFLECTION * (y / SEMI_SPAN) ** 2
    return np.stack([dx, np.zeros_like(dx), dz], axis=-1)


def rotation(axis, angle):
    """Rotation matrix (Rodrigues) about unit ``axis`` by ``angle`` [rad]."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


KERNELS = [("thin_plate_spline", None), ("wendland_c2", 6.0)]


@pytest.mark.parametrize("kernel, radius, tol", [("thin_plate_spline", None, 0.01),
                                                 ("wendland_c2", 6.0, 0.03)], ids=["tps", "wendland"])
def test_bending_and_twist_deformation_has_no_inverted_panel(kernel, radius, tol):
    """20 × 8 panel lattice, controls at LE/EA/TE of 11 ribs, w = c y² (tip 6 % semi-span) + 3° tip
    twist: no inverted or collapsed panel; lattice points that coincide with control points get the
    prescribed displacement (abs 1e-10 m); elsewhere the deformed lattice is within ``tol`` of the tip
    deflection of the exact field (measured 0.8 % thin-plate, 2.5 % Wendland R = 6 m; reference: the
    analytic field)."""
    grid = lattice()
    ctrl = rib_points()
    deformer = RBFMeshDeformer(ctrl, kernel=kernel, support_radius=radius)
    moved = deformer.deform(grid, bending_twist(ctrl))
    assert moved.shape == grid.shape
    assert not inverted_panels(grid, moved).any()
    exact = grid + bending_twist(grid)
    on_ribs = grid[[0, -1]][:, ::2]                      # LE/TE corners at the rib stations
    np.testing.assert_allclose(deformer.deform(on_ribs, bending_twist(ctrl)),
                               on_ribs + bending_twist(on_ribs), atol=1e-10)
    assert np.abs(moved - exact).max() < tol * TIP_DEFLECTION
    tip_le = moved[0, -1]
    np.testing.assert_allclose(tip_le[2] - grid[0, -1, 2], TIP_DEFLECTION + EA_FRAC * chord(SEMI_SPAN)
                               * np.sin(TIP_TWIST), rtol=1e-10)


@pytest.mark.parametrize("kernel, radius", KERNELS, ids=["tps", "wendland"])
def test_rigid_motion_gives_the_moved_mesh(kernel, radius):
    """Finite rigid motion (12° about a skew axis + translation) of the controls moves the mesh rigidly:
    flat controls and the flat lattice, and 3-D (gull) controls with points off the lattice. Reference:
    R x + t, abs 1e-10 m (lattice ~15 m)."""
    rot, t = rotation([0.3, -0.5, 0.8], np.radians(12.0)), np.array([0.4, -0.2, 1.1])

    def rigid(p):
        return p @ rot.T + t - p

    for curve in (0.0, 0.01):
        ctrl = rib_points(curve=curve)
        grid = lattice(curve=curve)
        deformer = RBFMeshDeformer(ctrl, kernel=kernel, support_radius=radius)
        np.testing.assert_allclose(deformer.deform(grid, rigid(ctrl)), grid @ rot.T + t, atol=1e-10)
    cloud = np.random.default_rng(3).uniform([-3, -3, -2], [14, 18, 4], (500, 3))
    np.testing.assert_allclose(deformer.deform(cloud, rigid(ctrl)), cloud @ rot.T + t, atol=1e-10)


def test_small_rotation_off_plane_of_flat_controls():
    """Flat controls, points 0.3 m above and below the plane (a thick wing surface): a translation plus
    a small rotation u = a + θ × x (the linearised rigid motion) is reproduced via normal kinematics.
    Reference: the field, abs 1e-11 m."""
    ctrl = rib_points()
    theta, a = np.array([0.02, -0.03, 0.01]), np.array([0.1, 0.0, -0.2])
    grid = lattice()
    thick = np.concatenate([grid + [0, 0, 0.3], grid - [0, 0, 0.3]])
    out = RBFMeshDeformer(ctrl).displacement(thick, a + np.cross(theta, ctrl))
    np.testing.assert_allclose(out, a + np.cross(theta, thick), atol=1e-11)


def test_prepared_operator_is_reusable():
    """prepare() builds the operator once; it equals deform() for several displacement fields
    (abs 1e-12 m) and exposes H (n × nc) with unit row sums (abs 1e-12)."""
    ctrl = rib_points()
    grid = lattice()
    deformer = RBFMeshDeformer(ctrl)
    prepared = deformer.prepare(grid)
    assert prepared.operator.H.shape == (grid.shape[0] * grid.shape[1], ctrl.shape[0])
    np.testing.assert_allclose(prepared.operator.H.sum(axis=1), 1.0, atol=1e-12)
    rng = np.random.default_rng(5)
    for scale in (0.1, 0.5, 1.0):
        disp = scale * bending_twist(ctrl) + 0.01 * rng.normal(size=ctrl.shape)
        np.testing.assert_allclose(prepared(disp), deformer.deform(grid, disp), atol=1e-12)


def test_inverted_panels_detects_flip_and_collapse():
    """A corner pushed across the opposite diagonal flips its panel; a panel squeezed to 0.1 % of its
    area collapses; an unchanged lattice has none. Reference: constructed cases."""
    grid = lattice(n_span=4, n_chord=3)
    assert not inverted_panels(grid, grid).any()
    folded = grid.copy()
    folded[1, 1] = grid[0, 0] - 0.5 * (grid[1, 1] - grid[0, 0])      # corner through the panel
    mask = inverted_panels(grid, folded)
    assert mask[0, 0] and mask.shape == (3, 4)
    squeezed = grid.copy()
    squeezed[3, :, 0] = grid[2, :, 0] + 1e-3 * (grid[3, :, 0] - grid[2, :, 0])  # last chord row
    mask = inverted_panels(grid, squeezed)
    assert mask[2].all() and not mask[:2].any()


@pytest.mark.parametrize(
    "call",
    [
        lambda c, g: RBFMeshDeformer(c[:, :2]),
        lambda c, g: RBFMeshDeformer(np.vstack([c, [[np.nan, 0, 0]]])),
        lambda c, g: RBFMeshDeformer(np.vstack([c, c[:1]])),
        lambda c, g: RBFMeshDeformer(c, kernel="wendland_c2"),
        lambda c, g: RBFMeshDeformer(c).deform(g, np.zeros((3, 3))),
        lambda c, g: RBFMeshDeformer(c).deform(g[..., :2], np.zeros(c.shape)),
        lambda c, g: RBFMeshDeformer(c).deform(g, np.full(c.shape, np.nan)),
        lambda c, g: RBFMeshDeformer(c).prepare(g)(np.zeros((2, 3))),
        lambda c, g: inverted_panels(g, g[:-1]),
        lambda c, g: inverted_panels(g[0], g[0]),
        lambda c, g: inverted_panels(g, np.where(g > 5, np.nan, g)),
        lambda c, g: inverted_panels(g, g, min_area_ratio=2.0),
    ],
)
def test_bad_input_raises_model_error(call):
    """Mismatched shapes, NaN, duplicate controls, missing support radius → ModelError."""
    with pytest.raises(ModelError):
        call(rib_points(), lattice(n_span=4, n_chord=3))


def test_duplicate_control_error_names_control_points():
    """The error for duplicate control points names the deformer's argument."""
    ctrl = rib_points()
    with pytest.raises(ModelError) as info:
        RBFMeshDeformer(np.vstack([ctrl, ctrl[:1]]))
    assert info.value.key == "control_points"
