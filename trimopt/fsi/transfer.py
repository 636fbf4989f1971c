"""Transfer of coupling terms between the aerodynamic and the structural grid (paper §3).

Two directions, both on plain point clouds (no knowledge of the VLM or the beam internals):

* **forces, aero → structure**: :class:`NearestNeighbourForceMap` moves every aerodynamic force
  (applied at its panel point, e.g. the bound-vortex midpoint) to the nearest structural point, as the
  paper does; optionally it splits each force between the two bracketing points of a rib chord line so
  that the torsion moment about the elastic axis is kept. :class:`SplineForceMap` is the virtual-work
  consistent alternative ``F_s = Hᵀ F_a``.
* **displacements, structure → aero/CFD**: :class:`VolumeSpline`, a thin-plate volume spline with a
  linear polynomial, applied directly or as an explicit linear operator (:class:`SplineOperator`).

Every map reports how well it conserves the total force and moment (:func:`conservation_error`).

Arrays of points are ``(n, 3)`` in geometry axes (x aft, y starboard, z up) [m]; forces ``(n, 3)`` [N];
displacements ``(n, 3)`` [m]. Stacked 3n vectors and 3n × 3m matrices are *node-major*
(``[x0, y0, z0, x1, y1, z1, …]``), i.e. ``vector = array.reshape(-1)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from trimopt.errors import ModelError

__all__ = [
    "NearestNeighbourForceMap",
    "SplineForceMap",
    "SplineOperator",
    "VolumeSpline",
    "conservation_error",
]

#: Number of kernel entries (targets × centres × dims) evaluated at once; bounds the memory to ~32 MB.
_CHUNK_ENTRIES = 1 << 22


# ----------------------------------------------------------------------------------------- validation
def _points(value, name: str, *, min_count: int = 1) -> np.ndarray:
    """Validated float copy of a point (or vector) array ``(n, 3)``; ModelError otherwise."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ModelError(f"{name} must be a numeric array of shape (n, 3)", key=name) from err
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ModelError(f"{name} must have shape (n, 3), got {arr.shape}", key=name)
    if arr.shape[0] < min_count:
        raise ModelError(f"{name} needs at least {min_count} row(s), got {arr.shape[0]}", key=name)
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        raise ModelError(f"{name} contains NaN or inf (rows {bad[:5].tolist()})", key=name)
    return arr


def _field(value, n: int, name: str) -> np.ndarray:
    """Validated ``(n, 3)`` field (forces, displacements) matching ``n`` points."""
    arr = _points(value, name, min_count=0)
    if arr.shape[0] != n:
        raise ModelError(f"{name} must have shape ({n}, 3) to match the points, got {arr.shape}", key=name)
    return arr


def _vector3(value, name: str) -> np.ndarray:
    """Validated finite 3-vector."""
    try:
        vec = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ModelError(f"{name} must be a numeric 3-vector", key=name) from err
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise ModelError(f"{name} must be a finite 3-vector, got {value!r}", key=name)
    return vec


def _unit(value, name: str) -> np.ndarray:
    """Validated unit 3-vector (normalised); ModelError for a zero vector."""
    vec = _vector3(value, name)
    norm = np.linalg.norm(vec)
    if norm == 0.0:
        raise ModelError(f"{name} must be a non-zero direction", key=name)
    return vec / norm


# ------------------------------------------------------------------------------------- conservation
def _relative(abs_err: float, total: float, scale: float) -> float:
    """``abs_err`` relative to ``total``, or to ``scale`` when the total (nearly) cancels."""
    denom = total if total > 1e-12 * scale else scale
    if denom == 0.0:
        return 0.0 if abs_err == 0.0 else float("inf")
    return abs_err / denom


def conservation_error(aero_points, F_aero, struct_points, F_struct, ref_point=(0.0, 0.0, 0.0), *,
                       M_struct=None, axis=None) -> dict:
    """Total force and moment of a force system before and after a transfer.

    Parameters
    ----------
    aero_points : array_like, shape (na, 3)
        Points of application of the aerodynamic forces [m].
    F_aero : array_like, shape (na, 3)
        Aerodynamic forces [N].
    struct_points : array_like, shape (ns, 3)
        Structural points [m].
    F_struct : array_like, shape (ns, 3)
        Transferred structural forces [N].
    ref_point : array_like, shape (3,)
        Moment reference point [m].
    M_struct : array_like, shape (ns, 3), optional
        Transferred nodal moments [N m] (for force maps that also carry moments).
    axis : array_like, shape (3,), optional
        Direction of an axis through ``ref_point`` (e.g. the elastic axis); when given, the error of
        the moment component about it is reported too.

    Returns
    -------
    dict
        ``force_abs`` [N], ``force_rel`` [-], ``moment_abs`` [N m], ``moment_rel`` [-] (Euclidean norms of
        the differences of total force and total moment about ``ref_point``), ``delta_force`` (3,) and
        ``delta_moment`` (3,) (after minus before) and, with ``axis``, ``axis_moment_abs`` and
        ``axis_moment_rel``. Relative errors are taken to the norm of the aerodynamic total; when
        that total cancels (below 1e-12 of the scale), to the scale ``Σ‖F_i‖`` resp.
        ``Σ‖(p_i − o) × F_i‖``.
    """
    pa = _points(aero_points, "aero_points")
    fa = _field(F_aero, pa.shape[0], "F_aero")
    ps = _points(struct_points, "struct_points")
    fs = _field(F_struct, ps.shape[0], "F_struct")
    o = _vector3(ref_point, "ref_point")
    ma_i = np.cross(pa - o, fa)
    f_before, m_before = fa.sum(axis=0), ma_i.sum(axis=0)
    f_after = fs.sum(axis=0)
    m_after = np.cross(ps - o, fs).sum(axis=0)
    if M_struct is not None:
        m_after = m_after + _field(M_struct, ps.shape[0], "M_struct").sum(axis=0)
    d_f, d_m = f_after - f_before, m_after - m_before
    f_scale = float(np.linalg.norm(fa, axis=1).sum())
    m_scale = float(np.linalg.norm(ma_i, axis=1).sum())
    out = {
        "force_abs": float(np.linalg.norm(d_f)),
        "force_rel": _relative(float(np.linalg.norm(d_f)), float(np.linalg.norm(f_before)), f_scale),
        "moment_abs": float(np.linalg.norm(d_m)),
        "moment_rel": _relative(float(np.linalg.norm(d_m)), float(np.linalg.norm(m_before)), m_scale),
        "delta_force": d_f,
        "delta_moment": d_m,
    }
    if axis is not None:
        e = _unit(axis, "axis")
        err = abs(float(d_m @ e))
        out["axis_moment_abs"] = err
        out["axis_moment_rel"] = _relative(err, abs(float(m_before @ e)), float(np.abs(ma_i @ e).sum()))
    return out


# --------------------------------------------------------------------------- nearest-neighbour forces
class NearestNeighbourForceMap:
    """Aerodynamic forces onto structural points by nearest neighbour (paper §3), optionally split.

    ``method='nearest'`` (the paper): the force of aerodynamic point ``i`` goes whole to the structural
    point nearest to it (:class:`scipy.spatial.cKDTree`). The total force is conserved exactly; the total
    moment changes by ``Σ_i (p_i − x_k(i)) × F_i`` (reported by :meth:`conservation_error`, or carried
    exactly as nodal moments by :meth:`apply_with_moments`).

    ``method='rib_split'``: structural points carry a rib label (``rib_ids``); the points of one rib form
    its chord line (e.g. leading edge, elastic axis, trailing edge at a rib station). For aerodynamic point
    ``p``, the rib is that of the nearest structural point; within the rib, all vectors are projected on
    the plane normal to ``axis`` (projector ``P = I − e eᵀ``); the first point ``x1`` is the rib point
    nearest to ``p`` in that projection, the second ``x2`` the nearest rib point on the *other side* of
    ``p`` (``P(x2 − p) · P(x1 − p) < 0``), or, beyond the chord ends, the second-nearest rib point. With
    the projection parameter ``t = P(p − x1) · P(x2 − x1) / |P(x2 − x1)|²`` the force is split linearly,
    ``(1 − t) F`` to ``x1`` and ``t F`` to ``x2`` (``0 ≤ t ≤ 1`` between two rib points, extrapolated
    beyond the chord ends). Hence the force acts, in effect, at ``q = x1 + t (x2 − x1)``; the total force
    is kept exactly and the total moment changes by ``Σ (q_i − p_i) × F_i``. Since ``P(p − q) = 0``
    whenever ``p`` lies in the plane spanned by the chord segment and ``axis`` (a planar wing, or a point
    on the chord line), ``p − q`` is then parallel to ``axis`` and the moment about every line parallel to
    ``axis`` (the torsion moment about the elastic axis) is conserved exactly, for forces of any direction;
    for points on a chord line the whole moment is conserved. A rib with a single point receives the whole
    force (nearest neighbour).

    Parameters
    ----------
    aero_points : array_like, shape (na, 3)
        Points of application of the aerodynamic forces [m].
    struct_points : array_like, shape (ns, 3)
        Structural points [m].
    method : {'nearest', 'rib_split'}
        Transfer rule, see above.
    rib_ids : array_like of int, shape (ns,), optional
        Rib (chord line) label of every structural point; required for ``'rib_split'``.
    axis : array_like, shape (3,)
        Elastic-axis (spanwise) direction used by ``'rib_split'``; default ``(0, 1, 0)``.

    Attributes
    ----------
    index : ndarray of int, shape (na, k)
        Structural point(s) receiving each aerodynamic force (``k = 1`` or ``2``).
    weight : ndarray, shape (na, k)
        Share of each aerodynamic force going to ``index`` (rows sum to 1).
    weights : scipy.sparse.csr_array, shape (ns, na)
        ``F_struct = weights @ F_aero``.
    """

    def __init__(self, aero_points, struct_points, *, method: str = "nearest", rib_ids=None,
                 axis=(0.0, 1.0, 0.0)):
        self.aero_points = _points(aero_points, "aero_points")
        self.struct_points = _points(struct_points, "struct_points")
        self.method = method
        na, ns = self.aero_points.shape[0], self.struct_points.shape[0]
        from scipy.spatial import cKDTree  # scipy.spatial costs ~0.1 s to import: only where a map is built

        _, nearest = cKDTree(self.struct_points).query(self.aero_points)
        nearest = np.asarray(nearest, dtype=np.intp).reshape(na)
        if method == "nearest":
            self.index = nearest[:, None]
            self.weight = np.ones((na, 1))
        elif method == "rib_split":
            if rib_ids is None:
                raise ModelError("method 'rib_split' needs rib_ids (one label per structural point)",
                                 key="rib_ids")
            self.axis = _unit(axis, "axis")
            self.index, self.weight = self._rib_split(nearest, np.asarray(rib_ids))
        else:
            raise ModelError(f"method must be 'nearest' or 'rib_split', got {method!r}", key="method")
        cols = np.broadcast_to(np.arange(na)[:, None], self.index.shape)
        self.weights = sp.csr_array(
            sp.coo_array((self.weight.ravel(), (self.index.ravel(), cols.ravel())), shape=(ns, na)))

    def _rib_split(self, nearest: np.ndarray, rib_ids: np.ndarray):
        """Indices and weights ``(na, 2)`` of the two-point split on rib chord lines (see class doc)."""
        xs, pa = self.struct_points, self.aero_points
        ns, na = xs.shape[0], pa.shape[0]
        if rib_ids.shape != (ns,):
            raise ModelError(f"rib_ids must have shape ({ns},), got {rib_ids.shape}", key="rib_ids")
        _, rib = np.unique(rib_ids, return_inverse=True)
        rib = rib.reshape(ns)
        counts = np.bincount(rib)
        order = np.argsort(rib, kind="stable")
        slot = np.arange(ns) - np.repeat(np.cumsum(counts) - counts, counts)
        table = np.full((counts.size, counts.max()), -1, dtype=np.intp)
        table[rib[order], slot] = order                        # rib → its structural points, padded -1
        cand = table[rib[nearest]]                             # (na, m) candidates on the chosen rib
        valid = cand >= 0
        proj = np.eye(3) - np.outer(self.axis, self.axis)
        v = (xs[np.where(valid, cand, 0)] - pa[:, None, :]) @ proj       # P(x_j − p), (na, m, 3)
        d2 = np.where(valid, np.einsum("ijk,ijk->ij", v, v), np.inf)
        rows = np.arange(na)
        first = np.argmin(d2, axis=1)
        side = np.einsum("ijk,ik->ij", v, v[rows, first])
        opposite = np.where(valid & (side < 0.0), d2, np.inf)
        others = d2.copy()
        others[rows, first] = np.inf
        second = np.where(np.isfinite(opposite.min(axis=1)), np.argmin(opposite, axis=1),
                          np.argmin(others, axis=1))
        has_two = np.isfinite(others.min(axis=1))
        i1 = cand[rows, first]
        i2 = np.where(has_two, cand[rows, second], i1)
        seg = (xs[i2] - xs[i1]) @ proj
        len2 = np.einsum("ij,ij->i", seg, seg)
        extent = np.ptp(xs, axis=0).max()
        degenerate = has_two & (len2 <= (1e-12 * extent) ** 2)
        if np.any(degenerate):
            k = np.flatnonzero(degenerate)[0]
            raise ModelError(f"rib points {i1[k]} and {i2[k]} coincide in the plane normal to the axis; "
                             "a rib chord line must not run along the axis", key="rib_ids")
        t = np.where(has_two,
                     np.einsum("ij,ij->i", (pa - xs[i1]) @ proj, seg) / np.where(has_two, len2, 1.0), 0.0)
        return np.stack([i1, i2], axis=1), np.stack([1.0 - t, t], axis=1)

    def apply(self, F_aero) -> np.ndarray:
        """Structural forces ``(ns, 3)`` [N] from aerodynamic forces ``F_aero (na, 3)`` [N]."""
        return self.weights @ _field(F_aero, self.aero_points.shape[0], "F_aero")

    def apply_with_moments(self, F_aero):
        """Forces and the nodal moments that make the transfer exactly moment-conserving.

        Node ``k`` receives ``F_k = Σ_i w_ik F_i`` and ``M_k = Σ_i w_ik (p_i − x_k) × F_i``, so
        ``Σ_k (x_k − o) × F_k + M_k = Σ_i (p_i − o) × F_i`` for every reference point ``o``. Use it
        where the structural model takes nodal moments (beam nodes).

        Parameters
        ----------
        F_aero : array_like, shape (na, 3)
            Aerodynamic forces [N].

        Returns
        -------
        F_struct : ndarray, shape (ns, 3)
            Nodal forces [N].
        M_struct : ndarray, shape (ns, 3)
            Nodal moments [N m].
        """
        fa = _field(F_aero, self.aero_points.shape[0], "F_aero")
        fs = self.weights @ fa
        ms = self.weights @ np.cross(self.aero_points, fa) - np.cross(self.struct_points, fs)
        return fs, ms

    def matrix(self) -> sp.csr_array:
        """Sparse ``(3 ns, 3 na)`` node-major matrix: ``F_struct.ravel() = matrix() @ F_aero.ravel()``."""
        return sp.csr_array(sp.kron(self.weights, sp.eye_array(3), format="csr"))

    def conservation_error(self, F_aero, ref_point=(0.0, 0.0, 0.0), *, with_moments: bool = False,
                           axis=None) -> dict:
        """Total force and moment errors of :meth:`apply` (or :meth:`apply_with_moments`).

        See :func:`conservation_error` for the returned keys; ``ref_point`` [m], ``axis`` optional.
        """
        if with_moments:
            fs, ms = self.apply_with_moments(F_aero)
        else:
            fs, ms = self.apply(F_aero), None
        return conservation_error(self.aero_points, F_aero, self.struct_points, fs, ref_point,
                                  M_struct=ms, axis=axis)


# ------------------------------------------------------------------------------------ volume spline
def _tps(r2: np.ndarray, support: float | None) -> np.ndarray:
    """Thin-plate kernel ``r² log r`` of the squared distance ``r2`` [m²] (0 at r = 0)."""
    r2 = np.asarray(r2, dtype=float)
    positive = r2 > 0.0
    return np.where(positive, 0.5 * r2 * np.log(np.where(positive, r2, 1.0)), 0.0)  # xlogy without scipy.special


def _tps_grad(r2: np.ndarray, support: float | None) -> np.ndarray:
    """Factor ``g`` with ``∇φ = g (x − x_j)`` for the thin-plate kernel (``2 log r + 1``; 0 at r = 0)."""
    return np.where(r2 > 0.0, np.log(np.where(r2 > 0.0, r2, 1.0)) + 1.0, 0.0)


def _wendland(r2: np.ndarray, support: float) -> np.ndarray:
    """Wendland C2 kernel ``(1 − q)⁴₊ (4q + 1)``, ``q = r / support``."""
    q = np.sqrt(r2) / support
    return np.clip(1.0 - q, 0.0, None) ** 4 * (4.0 * q + 1.0)


def _wendland_grad(r2: np.ndarray, support: float) -> np.ndarray:
    """Factor ``g`` with ``∇φ = g (x − x_j)`` for Wendland C2: ``−20 (1 − q)³₊ / support²``."""
    q = np.sqrt(r2) / support
    return -20.0 * np.clip(1.0 - q, 0.0, None) ** 3 / support**2


#: Kernel and its radial derivative by name, called as ``(r2, support)`` (the support radius of ``wendland_c2``,
#: None for the thin-plate spline).
_KERNELS: dict[str, tuple[Callable[[np.ndarray, Any], np.ndarray], Callable[[np.ndarray, Any], np.ndarray]]] = {
    "thin_plate_spline": (_tps, _tps_grad),
    "wendland_c2": (_wendland, _wendland_grad),
}


class VolumeSpline:
    """Volume spline from structural displacements to arbitrary points (paper §3, ref. [3]).

    Each displacement component is interpolated by ``s(x) = Σ_j λ_j φ(|x − x_j|) + c₀ + c · x`` with
    the thin-plate kernel ``φ(r) = r² log r`` (by default; ``kernel='wendland_c2'`` gives the compactly
    supported ``(1 − r/R)⁴₊ (4r/R + 1)``, for mesh deformation) and a linear (degree-1) polynomial, so
    every linear field ``u = a + B x`` — translation plus small rotation — is reproduced exactly. The
    ``(ns + 1 + d)`` saddle-point system is assembled and solved once (``scipy.linalg.solve``, symmetric
    indefinite); with ``kernel='thin_plate_spline'`` it is the same interpolant as
    ``scipy.interpolate.RBFInterpolator(kernel='thin_plate_spline', degree=1, smoothing=smoothing)``
    (the unit tests check this); it is assembled here because the explicit operator and the gradient
    (below) need the kernel weights.

    **Degenerate point sets.** A planar wing's structural points are (nearly) coplanar, a beam axis is
    collinear; then the 3-D linear polynomial is not unisolvent and the system singular. The affine span
    of the points is found by an SVD of the centred points: directions whose singular value is below
    ``plane_tol`` times the largest are dropped. Kernel and polynomial then live in the ``d``-dimensional
    local coordinates ``ξ`` of that span (``d = 2`` plane, ``d = 1`` line), where the problem is
    well-posed; points off the span are handled by *normal kinematics* (Kirchhoff plate / Euler–Bernoulli
    beam): a target at normal offset ``ζ_m`` along the dropped direction ``n_m`` moves by

        ``u(ξ, ζ) = s(ξ) − Σ_m ζ_m Σ_k e_k ∂(n_m · s)/∂ξ_k (ξ)``,

    i.e. material normals stay normal and keep their length. This is exact for rigid-body motion with a
    small rotation when ``d = 2`` (for ``d = 1`` the twist about the line is not observable from
    translations of collinear points and is taken as zero), needs no jitter and no regularisation, and
    gives the fore-and-aft motion of the upper and lower surface of a bending, twisting thick wing. For
    targets on the span (a flat lattice on a flat structure) it vanishes and the operator is
    component-wise. A general linear field with an out-of-span gradient cannot be recovered from
    degenerate data by any method; only its rigid (skew) part is.

    Parameters
    ----------
    struct_points : array_like, shape (ns, 3)
        Structural points (spline centres) [m]; distinct (after projection on their span) unless
        ``smoothing > 0``.
    smoothing : float
        Non-negative smoothing added to the kernel-matrix diagonal (0 interpolates exactly); same
        meaning as in ``RBFInterpolator`` [m² for the thin-plate kernel].
    kernel : {'thin_plate_spline', 'wendland_c2'}
        Radial basis function.
    support_radius : float, optional
        Support radius ``R`` [m] of ``'wendland_c2'`` (required there, ignored otherwise).
    plane_tol : float
        Relative singular-value threshold below which a direction is not spanned by the points.

    Attributes
    ----------
    dim : int
        Dimension ``d`` of the affine span of the structural points (0 … 3).
    basis : ndarray, shape (d, 3)
        Orthonormal directions ``e_k`` of the span.
    normals : ndarray, shape (3 − d, 3)
        Orthonormal directions ``n_m`` dropped (empty for ``d = 3``).
    centre : ndarray, shape (3,)
        Centroid of the structural points [m].
    """

    def __init__(self, struct_points, smoothing: float = 0.0, *, kernel: str = "thin_plate_spline",
                 support_radius: float | None = None, plane_tol: float = 1e-6):
        self.struct_points = _points(struct_points, "struct_points")
        if kernel not in _KERNELS:
            raise ModelError(f"kernel must be one of {sorted(_KERNELS)}, got {kernel!r}", key="kernel")
        self.kernel = kernel
        self._phi, self._grad = _KERNELS[kernel]
        self.support_radius: float | None = None
        self._radius: float | None = None
        if kernel == "wendland_c2":
            try:
                radius = float(support_radius)  # type: ignore[arg-type]  # None and strings are refused below
            except (TypeError, ValueError):
                radius = float("nan")
            if not np.isfinite(radius) or radius <= 0.0:
                raise ModelError(f"kernel 'wendland_c2' needs a positive finite support_radius [m], "
                                 f"got {support_radius!r}", key="support_radius")
            self.support_radius = radius
        if not isinstance(smoothing, (int, float, np.floating, np.integer)) or not np.isfinite(smoothing) \
                or smoothing < 0.0:
            raise ModelError(f"smoothing must be finite and >= 0, got {smoothing!r}", key="smoothing")
        if not 0.0 < plane_tol < 1.0:
            raise ModelError(f"plane_tol must lie in (0, 1), got {plane_tol!r}", key="plane_tol")
        self.smoothing = float(smoothing)

        x = self.struct_points
        ns = x.shape[0]
        self.centre = x.mean(axis=0)
        _, sv, vt = np.linalg.svd(x - self.centre, full_matrices=True)
        sv = np.concatenate([sv, np.zeros(3 - sv.size)])
        self.dim = int(np.count_nonzero(sv > plane_tol * sv[0])) if sv[0] > 0.0 else 0
        self.basis, self.normals = vt[: self.dim], vt[self.dim:]
        xi = (x - self.centre) @ self.basis.T                          # local coordinates [m]
        self._scale = float(np.abs(xi).max()) if self.dim else 1.0      # length scale L [m]
        self._extent = max(float(sv[0]), float(np.abs(x).max()), 1e-300)
        # Everything below works in the scaled coordinates ξ / L (conditioning). For the thin-plate
        # kernel φ(r/L) = (φ(r) − r² log L) / L², and the r² part is annihilated by the polynomial
        # side conditions, so with smoothing / L² the interpolant is exactly the unscaled one.
        self._xi = xi / self._scale
        if self.support_radius is not None:  # wendland_c2
            self._radius, self._smooth = self.support_radius / self._scale, self.smoothing
        else:
            self._radius, self._smooth = None, self.smoothing / self._scale**2
        if self.smoothing == 0.0 and ns > 1:
            from scipy.spatial import cKDTree

            pairs = cKDTree(self._xi if self.dim else np.zeros((ns, 1))).query_pairs(
                1e-12, output_type="ndarray")
            if pairs.size:
                i, j = pairs[0]
                raise ModelError(f"struct_points {i} and {j} coincide (after projection on their "
                                 f"{self.dim}-D span); remove duplicates or use smoothing > 0",
                                 key="struct_points")
        m = 1 + self.dim
        lhs = np.zeros((ns + m, ns + m))
        lhs[:ns, :ns] = self._phi(self._sqdist(self._xi, self._xi), self._radius)
        lhs[:ns, :ns] += self._smooth * np.eye(ns)
        poly = self._poly(self._xi)
        lhs[:ns, ns:], lhs[ns:, :ns] = poly, poly.T
        rhs = np.zeros((ns + m, ns))
        rhs[:ns] = np.eye(ns)
        try:
            card = scipy.linalg.solve(lhs, rhs, assume_a="sym")
        except np.linalg.LinAlgError as err:
            raise ModelError("the volume-spline system is singular for these struct_points",
                             key="struct_points") from err
        self._lam, self._coef = card[:ns], card[ns:]     # kernel weights (ns, ns), polynomial (m, ns)

    # -- kernel pieces ---------------------------------------------------------------------------
    @staticmethod
    def _sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Squared distances ``(na, nb)`` of local coordinates ``(na, d)``, ``(nb, d)``."""
        if a.shape[1] == 0:
            return np.zeros((a.shape[0], b.shape[0]))
        from scipy.spatial.distance import cdist

        return cdist(a, b, "sqeuclidean")

    def _poly(self, xi: np.ndarray) -> np.ndarray:
        """Polynomial basis ``[1, ξ / L]`` of scaled local coordinates, shape (n, 1 + d)."""
        return np.hstack([np.ones((xi.shape[0], 1)), xi])

    def _local(self, target_points):
        """Validated targets → scaled local coordinates ``ξ / L (nt, d)`` and normal offsets
        ``ζ (nt, 3 − d)`` [m]."""
        rel = _points(target_points, "target_points", min_count=0) - self.centre
        zeta = rel @ self.normals.T
        zeta[np.abs(zeta) <= 1e-12 * self._extent] = 0.0        # on the span up to round-off
        return rel @ self.basis.T / self._scale, zeta

    def _chunks(self, nt: int):
        """Row slices of the targets keeping one kernel block below ``_CHUNK_ENTRIES``."""
        step = max(1, _CHUNK_ENTRIES // (self.struct_points.shape[0] * max(self.dim, 1)))
        return (slice(i, min(i + step, nt)) for i in range(0, nt, step))

    def _rows(self, xi_t: np.ndarray, with_grad: bool):
        """Cardinal rows ``H (nt, ns)`` and, optionally, their gradients ``G (d, nt, ns)`` [1/m]."""
        r2 = self._sqdist(xi_t, self._xi)
        h = self._phi(r2, self._radius) @ self._lam + self._poly(xi_t) @ self._coef
        if not with_grad:
            return h, None
        diff = xi_t.T[:, :, None] - self._xi.T[:, None, :]                # (d, nt, ns)
        gdiff = self._grad(r2, self._radius)[None] * diff
        grad = (gdiff @ self._lam + self._coef[1:, None, :]) / self._scale
        return h, grad

    # -- public ------------------------------------------------------------------------------------
    def interpolate(self, u_struct, target_points) -> np.ndarray:
        """Displacements at ``target_points`` from structural displacements, without forming ``H``.

        Memory is bounded (targets are processed in chunks), so this is the route for large point
        clouds; for many fields on the same targets build :meth:`operator` once.

        Parameters
        ----------
        u_struct : array_like, shape (ns, 3)
            Structural displacements [m].
        target_points : array_like, shape (nt, 3)
            Points to interpolate to [m].

        Returns
        -------
        ndarray, shape (nt, 3)
            Interpolated displacements [m].
        """
        u = _field(u_struct, self.struct_points.shape[0], "u_struct")
        xi_t, zeta = self._local(target_points)
        lam, coef = self._lam @ u, self._coef @ u                  # (ns, 3), (1 + d, 3)
        off_span = bool(np.any(zeta != 0.0))
        out = np.empty((xi_t.shape[0], 3))
        for rows in self._chunks(xi_t.shape[0]):
            r2 = self._sqdist(xi_t[rows], self._xi)
            out[rows] = self._phi(r2, self._radius) @ lam + self._poly(xi_t[rows]) @ coef
            if off_span:
                lam_n = lam @ self.normals.T                        # (ns, 3 − d)
                diff = xi_t[rows].T[:, :, None] - self._xi.T[:, None, :]          # (d, nt, ns)
                gdiff = self._grad(r2, self._radius)[None] * diff
                grad_n = (np.moveaxis(gdiff @ lam_n, 0, 1)
                          + (coef[1:] @ self.normals.T)[None]) / self._scale   # ∂(n_m·s)/∂ξ_k [1]
                out[rows] -= np.einsum("tm,tkm,ka->ta", zeta[rows], grad_n, self.basis)
        return out

    __call__ = interpolate

    def operator(self, target_points) -> SplineOperator:
        """The explicit linear operator from structural displacements to ``target_points``.

        Parameters
        ----------
        target_points : array_like, shape (nt, 3)
            Fixed target points [m] (aerodynamic panel or lattice points, CFD surface nodes).

        Returns
        -------
        SplineOperator
            ``u_target = op.apply(u_struct)``; ``op.H`` is the dense ``(nt, ns)`` matrix.
        """
        xi_t, zeta = self._local(target_points)
        nt, ns = xi_t.shape[0], self.struct_points.shape[0]
        off_span = bool(np.any(zeta != 0.0))
        h = np.empty((nt, ns))
        grad = np.empty((self.dim, nt, ns) if off_span else (0, 0, 0))
        for rows in self._chunks(nt):
            h[rows], g = self._rows(xi_t[rows], off_span)
            if off_span:
                grad[:, rows] = g
        coupling = (zeta, grad, self.basis, self.normals) if off_span else None
        return SplineOperator(h, coupling)

    def force_map(self, aero_points) -> SplineForceMap:
        """Virtual-work consistent force map ``F_s = Hᵀ F_a`` at ``aero_points (na, 3)`` [m]."""
        return SplineForceMap(self, aero_points)


class SplineOperator:
    """Explicit linear map of a :class:`VolumeSpline` to fixed target points.

    ``u_t = H u_s`` component by component, plus, for targets off the span of a degenerate structural
    point set, the normal-kinematics coupling ``−Σ_m ζ_tm Σ_k e_k (G_k[t] · (u_s n_m))`` (see
    :class:`VolumeSpline`).

    Parameters
    ----------
    H : ndarray, shape (nt, ns)
        Cardinal matrix (rows sum to 1).
    coupling : tuple or None
        ``(zeta (nt, 3 − d), G (d, nt, ns), basis (d, 3), normals (3 − d, 3))`` or None.

    Attributes
    ----------
    H : ndarray, shape (nt, ns)
    separable : bool
        True when the operator is ``kron(H, I₃)`` (no coupling between components).
    """

    def __init__(self, H: np.ndarray, coupling=None):
        self.H = H
        self._coupling = coupling
        self.separable = coupling is None
        self.shape = H.shape

    def apply(self, u_struct) -> np.ndarray:
        """Target displacements ``(nt, 3)`` [m] from structural displacements ``(ns, 3)`` [m]."""
        u = _field(u_struct, self.H.shape[1], "u_struct")
        out = self.H @ u
        if self._coupling is not None:
            zeta, grad, basis, normals = self._coupling
            slope = np.moveaxis(grad @ (u @ normals.T), 0, 1)                # (nt, d, 3 − d)
            out -= np.einsum("tm,tkm,ka->ta", zeta, slope, basis)
        return out

    def apply_transpose(self, F_target) -> np.ndarray:
        """Adjoint (virtual-work) map: structural forces ``(ns, 3)`` [N] from target forces ``(nt, 3)``."""
        f = _field(F_target, self.H.shape[0], "F_aero")
        out = self.H.T @ f
        if self._coupling is not None:
            zeta, grad, basis, normals = self._coupling
            weight = (f @ basis.T).T[:, :, None] * zeta[None, :, :]          # (d, nt, 3 − d)
            out -= np.einsum("ktj,ktm->jm", grad, weight, optimize=True) @ normals
        return out

    def matrix(self) -> np.ndarray:
        """Dense node-major ``(3 nt, 3 ns)`` matrix: ``u_t.ravel() = matrix() @ u_s.ravel()``."""
        nt, ns = self.H.shape
        full = np.zeros((nt, 3, ns, 3))
        for a in range(3):
            full[:, a, :, a] = self.H
        if self._coupling is not None:
            zeta, grad, basis, normals = self._coupling
            full -= np.einsum("tm,ktj,ka,mb->tajb", zeta, grad, basis, normals, optimize=True)
        return full.reshape(3 * nt, 3 * ns)


class SplineForceMap:
    """Virtual-work consistent force transfer ``F_struct = Hᵀ F_aero`` through a :class:`VolumeSpline`.

    Because the displacement transfer ``u_a = H u_s`` and the force transfer are adjoint, the work of
    the aerodynamic forces on the interpolated displacements equals the work of the structural forces:
    ``F_aᵀ H u_s = (Hᵀ F_a)ᵀ u_s``. The spline reproduces translations and (small) rotations exactly,
    so total force and total moment are conserved to round-off (for a collinear structure the moment
    about the line is not, see :class:`VolumeSpline`). Forces may be negative and non-local (spline
    weights oscillate).

    Parameters
    ----------
    spline : VolumeSpline
        Spline over the structural points.
    aero_points : array_like, shape (na, 3)
        Points of application of the aerodynamic forces [m].
    """

    def __init__(self, spline: VolumeSpline, aero_points):
        self.spline = spline
        self.aero_points = _points(aero_points, "aero_points")
        self.struct_points = spline.struct_points
        self.operator = spline.operator(self.aero_points)

    def apply(self, F_aero) -> np.ndarray:
        """Structural forces ``(ns, 3)`` [N] from aerodynamic forces ``F_aero (na, 3)`` [N]."""
        return self.operator.apply_transpose(F_aero)

    def matrix(self) -> np.ndarray:
        """Dense node-major ``(3 ns, 3 na)`` matrix (transpose of the displacement operator)."""
        return self.operator.matrix().T

    def conservation_error(self, F_aero, ref_point=(0.0, 0.0, 0.0), *, axis=None) -> dict:
        """Total force and moment errors of :meth:`apply`; see :func:`conservation_error`."""
        return conservation_error(self.aero_points, F_aero, self.struct_points, self.apply(F_aero),
                                  ref_point, axis=axis)
