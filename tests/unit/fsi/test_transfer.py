"""Unit tests of trimopt.fsi.transfer: force maps and the volume spline (paper §3)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RBFInterpolator

from trimopt.errors import ModelError
from trimopt.fsi.transfer import (
    NearestNeighbourForceMap,
    SplineForceMap,
    VolumeSpline,
    conservation_error,
)

SEMI_SPAN = 15.0
SWEEP = np.radians(25.0)
N_RIBS = 11


def chord(y):
    """Tapered chord [m] at span station y [m]."""
    return 4.0 - 0.15 * y


def wing_structure(curve: float = 0.0):
    """LE, elastic-axis and TE points at rib stations of a swept, tapered wing, z = curve · y² [m].

    Returns points (3 N_RIBS, 3) [m], rib labels (3 N_RIBS,) and the unit elastic-axis direction.
    """
    y = np.linspace(0.0, SEMI_SPAN, N_RIBS)
    x_le = y * np.tan(SWEEP)
    frac = np.array([0.05, 0.40, 0.90])                       # LE, EA, TE chord fractions
    x = x_le[:, None] + frac[None, :] * chord(y)[:, None]
    yy = np.broadcast_to(y[:, None], x.shape)
    z = curve * yy**2
    pts = np.stack([x, yy, z], axis=-1).reshape(-1, 3)
    ribs = np.repeat(np.arange(N_RIBS), 3)
    ea = pts[1::3]
    axis = (ea[-1] - ea[0]) / np.linalg.norm(ea[-1] - ea[0])
    return pts, ribs, axis


def aero_points(rng, n, z=0.0):
    """Random points on the planform (z given) [m]."""
    y = rng.uniform(0.0, SEMI_SPAN, n)
    x = y * np.tan(SWEEP) + rng.uniform(0.0, 1.0, n) * chord(y)
    return np.column_stack([x, y, np.full(n, z) if np.isscalar(z) else z])


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)


# ------------------------------------------------------------------------------ nearest neighbour
def test_nearest_conserves_force_and_reports_moment_error(rng):
    """Nearest neighbour keeps ΣF to round-off (rel < 1e-13) and reports ΔM = Σ (x_k − p_i) × F_i
    exactly (reference: the analytic moment of the moved forces, rel 1e-12); with nodal moments
    (apply_with_moments) ΔM vanishes (rel < 1e-12)."""
    xs, _, _ = wing_structure()
    pa = aero_points(rng, 400)
    fa = rng.normal(size=(400, 3)) * [50.0, 10.0, 800.0]
    fmap = NearestNeighbourForceMap(pa, xs)
    fs = fmap.apply(fa)
    o = np.array([2.0, 0.0, 0.0])
    err = fmap.conservation_error(fa, o)
    assert err["force_rel"] < 1e-13
    nearest = np.argmin(np.linalg.norm(pa[:, None] - xs[None], axis=2), axis=1)
    expected = np.cross(xs[nearest] - pa, fa).sum(axis=0)
    np.testing.assert_allclose(err["delta_moment"], expected, rtol=1e-12, atol=1e-9)
    assert err["moment_rel"] > 1e-4                      # nearest neighbour does move the moment
    np.testing.assert_allclose(fs, fmap.weights @ fa)
    np.testing.assert_allclose(fmap.matrix() @ fa.ravel(), fs.ravel(), rtol=1e-14, atol=1e-9)
    assert fmap.matrix().shape == (3 * xs.shape[0], 3 * pa.shape[0])
    err_m = fmap.conservation_error(fa, o, with_moments=True)
    assert err_m["force_rel"] < 1e-13 and err_m["moment_rel"] < 1e-12


def test_rib_split_conserves_moment_on_chord_lines(rng):
    """Forces applied on rib chord lines (between LE, EA and TE points of a rib, also slightly beyond
    the chord ends) keep ΣF and ΣM about any point to round-off (rel < 1e-12): the split acts at the
    force's own point. Reference: exact statics."""
    xs, ribs, axis = wing_structure(curve=0.01)
    rib = rng.integers(0, N_RIBS, 300)
    s = rng.uniform(-0.1, 1.1, 300)                     # along LE → TE, a bit beyond both ends
    le, te = xs[3 * rib], xs[3 * rib + 2]
    pa = le + s[:, None] * (te - le)
    fa = rng.normal(size=(300, 3)) * 100.0
    fmap = NearestNeighbourForceMap(pa, xs, method="rib_split", rib_ids=ribs, axis=axis)
    err = fmap.conservation_error(fa, ref_point=(1.0, 3.0, -0.5))
    assert err["force_rel"] < 1e-13
    assert err["moment_rel"] < 1e-12
    np.testing.assert_allclose(fmap.weight.sum(axis=1), 1.0, rtol=0, atol=1e-14)
    inside = (s > 0.06) & (s < 0.94)                    # strictly between LE and TE points
    assert np.all(fmap.weight[inside] >= -1e-14) and np.all(fmap.weight[inside] <= 1 + 1e-14)


def test_rib_split_conserves_axis_moment_for_planform_forces(rng):
    """For forces anywhere on a flat swept planform (between ribs), the moment about the swept elastic
    axis is conserved to round-off (rel < 1e-12), while plain nearest neighbour loses it (rel > 1e-3);
    the bending moment error is only reported. Reference: exact statics, axis through the root EA."""
    xs, ribs, axis = wing_structure()
    pa = aero_points(rng, 500)
    fa = rng.normal(size=(500, 3)) * [20.0, 5.0, 500.0]
    o = xs[1]
    split = NearestNeighbourForceMap(pa, xs, method="rib_split", rib_ids=ribs, axis=axis)
    nearest = NearestNeighbourForceMap(pa, xs)
    e_split = split.conservation_error(fa, o, axis=axis)
    e_near = nearest.conservation_error(fa, o, axis=axis)
    assert e_split["force_rel"] < 1e-13
    assert e_split["axis_moment_rel"] < 1e-12
    assert e_near["axis_moment_rel"] > 1e-3
    # a line parallel to the axis through another point: also conserved
    e_off = split.conservation_error(fa, o + np.array([0.7, 0.0, 0.3]), axis=axis)
    assert e_off["axis_moment_rel"] < 1e-12


def test_rib_split_single_point_rib_falls_back_to_nearest():
    """A rib with one point takes the whole force (weights (1, 0)); reference: definition."""
    xs = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 2.0, 0.0]])
    fmap = NearestNeighbourForceMap([[0.6, 1.9, 0.0]], xs, method="rib_split", rib_ids=[0, 0, 1])
    np.testing.assert_array_equal(fmap.index[0], [2, 2])
    np.testing.assert_allclose(fmap.weight[0], [1.0, 0.0])


# ---------------------------------------------------------------------------------- volume spline
def linear_field(rng, points, small_rotation=False):
    """u = a + B x with random a, B (B skew, |θ| ~ 0.05 rad, for a small rotation) [m]."""
    a = rng.normal(size=3) * 0.1
    if small_rotation:
        theta = rng.normal(size=3) * 0.05
        return a + np.cross(theta, points), lambda p: a + np.cross(theta, p)
    b = rng.normal(size=(3, 3)) * 0.05
    return a + points @ b.T, lambda p: a + p @ b.T


def rel_err(actual, expected):
    return np.abs(actual - expected).max() / np.abs(expected).max()


def test_spline_matches_scipy_rbfinterpolator(rng):
    """In 3-D the assembled spline equals scipy's RBFInterpolator(thin_plate_spline, degree=1) with and
    without smoothing; reference: scipy, rel 1e-10."""
    xs = rng.uniform(-5.0, 5.0, (80, 3))
    xt = rng.uniform(-6.0, 6.0, (300, 3))
    u = rng.normal(size=(80, 3))
    for smoothing in (0.0, 0.5):
        ref = RBFInterpolator(xs, u, kernel="thin_plate_spline", degree=1, smoothing=smoothing)(xt)
        spline = VolumeSpline(xs, smoothing)
        assert spline.dim == 3
        assert rel_err(spline(u, xt), ref) < 1e-10
        assert rel_err(spline.operator(xt).apply(u), ref) < 1e-10


def test_spline_reproduces_linear_fields_3d(rng):
    """Any linear field u = a + B x given at a 3-D structure (gull-curved wing, z = 0.01 y²) is reproduced at
    arbitrary targets, including far outside; reference: the field itself, rel 1e-10. The spline
    interpolates arbitrary values at the structural points (rel 1e-10)."""
    xs, _, _ = wing_structure(curve=0.01)
    spline = VolumeSpline(xs)
    assert spline.dim == 3
    xt = rng.uniform([-5, -5, -3], [15, 20, 3], (500, 3))
    us, field = linear_field(rng, xs)
    assert rel_err(spline(us, xt), field(xt)) < 1e-10
    u = rng.normal(size=xs.shape)
    assert rel_err(spline(u, xs), u) < 1e-10


def test_spline_flat_structure(rng):
    """Flat (coplanar) wing structure: the polynomial is reduced to the plane (dim 2, normal ±z). Any
    linear field is reproduced at in-plane targets; rigid motion (translation + small rotation) at
    off-plane targets (|z| ≤ 0.5 m) via normal kinematics; values at the structural points are
    interpolated. Reference: the fields themselves, rel 1e-10."""
    xs, _, _ = wing_structure()
    spline = VolumeSpline(xs)
    assert spline.dim == 2
    np.testing.assert_allclose(np.abs(spline.normals[0]), [0, 0, 1], atol=1e-12)
    xt_plane = aero_points(rng, 400)
    us, field = linear_field(rng, xs)
    assert rel_err(spline(us, xt_plane), field(xt_plane)) < 1e-10
    xt_off = aero_points(rng, 400, z=rng.uniform(-0.5, 0.5, 400))
    us, field = linear_field(rng, xs, small_rotation=True)
    assert rel_err(spline(us, xt_off), field(xt_off)) < 1e-10
    assert rel_err(spline.operator(xt_off).apply(us), field(xt_off)) < 1e-10
    u = rng.normal(size=xs.shape)
    assert rel_err(spline(u, xs), u) < 1e-10


def test_spline_nearly_flat_structure_is_treated_as_flat(rng):
    """Out-of-plane scatter of 1e-9 m on a 15 m wing (1e-10 relative, below plane_tol) is not a 3-D
    set: dim 2, rigid motion still reproduced (rel 1e-8, the scatter itself is ~1e-10)."""
    xs, _, _ = wing_structure()
    xs = xs + np.column_stack([np.zeros((xs.shape[0], 2)), rng.normal(size=xs.shape[0]) * 1e-9])
    spline = VolumeSpline(xs)
    assert spline.dim == 2
    xt = aero_points(rng, 200, z=0.2)
    us, field = linear_field(rng, xs, small_rotation=True)
    assert rel_err(spline(us, xt), field(xt)) < 1e-8


def test_spline_normal_kinematics_for_bending(rng):
    """Off the plane of a flat structure the displacement is u(ξ, ζ) = s(ξ) − ζ ∇(n·s): points above
    the plane of a bending wing (w = c y²) move inboard by ζ dw/dy. Reference: central finite
    differences of the in-plane spline (h = 1e-4 m), abs 1e-7 m."""
    xs, _, _ = wing_structure()
    spline = VolumeSpline(xs)
    n = spline.normals[0]
    w = 0.06 * SEMI_SPAN * (xs[:, 1] / SEMI_SPAN) ** 2
    us = np.outer(w, [0.0, 0.0, 1.0])
    base = aero_points(rng, 50)
    zeta = 0.3
    h = 1e-4
    expected = spline(us, base)
    for k in range(2):
        step = np.zeros(3)
        step[:] = spline.basis[k] * h
        slope = ((spline(us, base + step) - spline(us, base - step)) @ n) / (2 * h)
        expected -= zeta * np.outer(slope, spline.basis[k])
    got = spline(us, base + zeta * n)
    np.testing.assert_allclose(got, expected, atol=1e-7)
    assert np.all(got[:, 1] < 1e-12)                     # inboard motion of the upper points


def test_spline_collinear_structure(rng):
    """Collinear beam nodes: dim 1. Linear fields along the line are reproduced on it; off the line
    rigid motion without twist about the line (θ_y = 0) is reproduced. Reference: the fields, rel 1e-10."""
    xs = np.column_stack([np.full(12, 1.5), np.linspace(0.0, SEMI_SPAN, 12), np.zeros(12)])
    spline = VolumeSpline(xs)
    assert spline.dim == 1
    on_line = np.column_stack([np.full(40, 1.5), rng.uniform(-2, 18, 40), np.zeros(40)])
    us, field = linear_field(rng, xs)
    assert rel_err(spline(us, on_line), field(on_line)) < 1e-10
    theta = np.array([0.03, 0.0, -0.02])
    off = aero_points(rng, 100, z=rng.uniform(-0.3, 0.3, 100))
    us = 0.01 + np.cross(theta, xs)
    assert rel_err(spline(us, off), 0.01 + np.cross(theta, off)) < 1e-10


def test_spline_operator_matrix_forms(rng):
    """H rows sum to 1 (constants reproduced, abs 1e-12); H @ u, apply, the node-major 3nt × 3ns matrix
    and interpolate agree (rel 1e-12); in-plane targets of a flat structure give a separable
    operator; apply_transpose is the adjoint of apply (virtual work, rel 1e-12)."""
    xs, _, _ = wing_structure()
    spline = VolumeSpline(xs)
    u = rng.normal(size=xs.shape)
    flat_t = aero_points(rng, 120)
    op = spline.operator(flat_t)
    assert op.separable and op.H.shape == (120, xs.shape[0])
    np.testing.assert_allclose(op.H.sum(axis=1), 1.0, atol=1e-12)
    ref = spline(u, flat_t)
    assert rel_err(op.H @ u, ref) < 1e-12
    assert rel_err((op.matrix() @ u.ravel()).reshape(-1, 3), ref) < 1e-12
    off_t = aero_points(rng, 120, z=0.25)
    op = spline.operator(off_t)
    assert not op.separable
    ref = spline(u, off_t)
    assert rel_err(op.apply(u), ref) < 1e-12
    assert rel_err((op.matrix() @ u.ravel()).reshape(-1, 3), ref) < 1e-12
    f = rng.normal(size=(120, 3))
    work_a, work_s = np.sum(f * op.apply(u)), np.sum(op.apply_transpose(f) * u)
    assert abs(work_a - work_s) < 1e-12 * np.abs(f).sum() * np.abs(u).max() * 10


@pytest.mark.parametrize(
    "curve, z_offset",
    [(0.01, 0.0), (0.0, 0.0), (0.0, 0.4)],
    ids=["3d-structure", "flat-in-plane", "flat-off-plane"],
)
def test_spline_force_map_conserves_force_and_moment(rng, curve, z_offset):
    """F_s = Hᵀ F_a conserves total force and total moment about an arbitrary point to round-off
    (rel < 1e-10) for a 3-D structure and for a flat one (targets in and off the plane). Reference:
    exact statics (virtual work with reproduced rigid modes)."""
    xs, _, _ = wing_structure(curve)
    pa = aero_points(rng, 300, z=z_offset)
    pa[:, 2] += curve * pa[:, 1] ** 2
    fa = rng.normal(size=(300, 3)) * [30.0, 5.0, 600.0]
    fmap = VolumeSpline(xs).force_map(pa)
    assert isinstance(fmap, SplineForceMap)
    err = fmap.conservation_error(fa, ref_point=(3.0, -1.0, 0.5))
    assert err["force_rel"] < 1e-10
    assert err["moment_rel"] < 1e-10
    np.testing.assert_allclose(fmap.matrix() @ fa.ravel(), fmap.apply(fa).ravel(), rtol=1e-10,
                               atol=1e-8)


def test_wendland_kernel_reproduces_linear_fields(rng):
    """The compactly supported Wendland C2 kernel with the linear polynomial also reproduces linear
    fields (rel 1e-10) and interpolates (rel 1e-10); reference: the fields."""
    xs, _, _ = wing_structure(curve=0.01)
    spline = VolumeSpline(xs, kernel="wendland_c2", support_radius=4.0)
    xt = rng.uniform([-2, -2, -1], [12, 17, 2], (200, 3))
    us, field = linear_field(rng, xs)
    assert rel_err(spline(us, xt), field(xt)) < 1e-10
    u = rng.normal(size=xs.shape)
    assert rel_err(spline(u, xs), u) < 1e-10


# ---------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "build",
    [
        lambda xs: VolumeSpline(xs[:, :2]),
        lambda xs: VolumeSpline(np.where(np.arange(xs.size).reshape(xs.shape) == 4, np.nan, xs)),
        lambda xs: VolumeSpline(np.vstack([xs, xs[:1]])),                 # duplicate point
        lambda xs: VolumeSpline(xs, smoothing=-1.0),
        lambda xs: VolumeSpline(xs, kernel="gaussian"),
        lambda xs: VolumeSpline(xs, kernel="wendland_c2"),
        lambda xs: VolumeSpline(xs, kernel="wendland_c2", support_radius=-2.0),
        lambda xs: VolumeSpline(xs)(np.zeros((len(xs) - 1, 3)), xs),       # field/point mismatch
        lambda xs: VolumeSpline(xs)(np.zeros(xs.shape), np.full((2, 3), np.inf)),
        lambda xs: VolumeSpline(xs).operator(xs).apply(np.zeros((3, 3))),
        lambda xs: NearestNeighbourForceMap(xs[:, :2], xs),
        lambda xs: NearestNeighbourForceMap(xs, xs).apply(np.zeros((2, 3))),
        lambda xs: NearestNeighbourForceMap(xs, xs).apply(np.full(xs.shape, np.nan)),
        lambda xs: NearestNeighbourForceMap(xs, xs, method="rib_split"),
        lambda xs: NearestNeighbourForceMap(xs, xs, method="rib_split", rib_ids=[0, 1]),
        lambda xs: NearestNeighbourForceMap(xs, xs, method="nearset"),
        lambda xs: NearestNeighbourForceMap(xs, xs, method="rib_split", rib_ids=np.zeros(len(xs)),
                                            axis=(0, 0, 0)),
        lambda xs: NearestNeighbourForceMap(xs, xs).conservation_error(np.zeros(xs.shape), (0, 0)),
        lambda xs: conservation_error(xs, np.zeros(xs.shape), xs, np.zeros((1, 3))),
    ],
)
def test_bad_input_raises_model_error(build):
    """Mismatched shapes, NaN/inf, duplicates, unknown options → ModelError (never AssertionError)."""
    xs, _, _ = wing_structure()
    with pytest.raises(ModelError):
        build(xs)


def test_rib_chord_along_axis_is_rejected():
    """A rib whose two points differ only along the axis has no chord line → ModelError key rib_ids."""
    xs = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    with pytest.raises(ModelError) as info:
        NearestNeighbourForceMap([[0.0, 0.4, 0.0]], xs, method="rib_split", rib_ids=[0, 0])
    assert info.value.key == "rib_ids"
