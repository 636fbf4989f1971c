"""Linear 3-D Euler–Bernoulli beam along a wing's elastic axis, with rigidly tied off-axis points.

The paper (Michler & Heinrich, §3) models the wing as skin/spar/rib shells, clamped at the root.
trimopt replaces that with a beam along the elastic axis; structural points off the axis (leading- and
trailing-edge points of rib stations) are tied rigidly to the beam nodes, so aerodynamic forces can be
applied at, and displacements read from, the wing surface.

Conventions
-----------
* SI units, geometry axes ``_g`` (x aft, y starboard, z up), angles in radians.
* Degrees of freedom are node-major, six per node, all in geometry axes:
  ``[u_x, u_y, u_z, theta_x, theta_y, theta_z]`` (translations [m], small rotations [rad]).
  Nodal loads use the same layout: ``[F_x, F_y, F_z, M_x, M_y, M_z]`` [N, N m], moments about the node.
* Node 0 is the root and is clamped in all six DoF. Element ``e`` joins nodes ``e`` and ``e + 1``.
* Element frame ``(e1, e2, e3)``: ``e1`` along the element (root to tip), ``e3`` the reference "up"
  vector ``up_g`` made perpendicular to ``e1`` (so it follows sweep and dihedral), ``e2 = e3 x e1``.
  For a starboard wing with ``up_g = z_g``, ``e2`` points forward (towards the leading edge).
  ``EI_flap`` is the bending stiffness for deflection along ``e3`` (out of the wing plane), ``EI_lag``
  for deflection along ``e2`` (in-plane, chordwise), ``GJ`` for rotation about ``e1``, ``EA`` for
  stretching along ``e1``.
* A point ``P`` tied to node ``i`` with offset ``r = P - node_i`` moves by ``u_i + theta_i x r``; a force
  ``F`` at ``P`` loads node ``i`` with ``F`` and the moment ``r x F``.

Twist sign and the port wing
----------------------------
The *twist* reported by :class:`BeamDeflection` is the rotation about the elastic axis, positive
**leading edge up** (nose-up), with the leading edge taken as the ``-x_g`` (forward) side. It is the
rotation component along the axis tangent ``t`` multiplied by ``s = sign(t_span . (f x up))``, where
``f = -x_g`` and ``t_span`` is the root-to-tip chord of the beam. For a starboard wing (axis towards
``+y``) ``s = +1``; for a port wing built root-to-tip towards ``-y`` ``s = -1``, so a nose-up twist is a
positive number on both sides.

To obtain the port wing by mirror symmetry (``y -> -y``) from a starboard model:

* positions, translations, forces: ``(x, y, z) -> (x, -y, z)``;
* rotations and moments (pseudo-vectors): ``(a_x, a_y, a_z) -> (-a_x, a_y, -a_z)``;
* the nose-up twist, the tip deflection along ``up_g`` and the streamwise slope are unchanged.

A symmetric load case therefore needs only the starboard model; an antisymmetric one flips the sign of
the mirrored loads.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from trimopt.errors import ModelError

if TYPE_CHECKING:  # scipy.sparse is imported where a beam is assembled: a rigid model with a
    import scipy.sparse as sp  # [structure] table reads its BeamSpec without it
    import scipy.sparse.linalg as spla

__all__ = [
    "BeamSpec",
    "BeamModel",
    "BeamDeflection",
    "STANDARD_GRAVITY",
]

#: Standard gravity [m/s^2].
STANDARD_GRAVITY = 9.80665

#: Forward direction in geometry axes (the leading-edge side of a chord).
_FORWARD_G = np.array([-1.0, 0.0, 0.0])

# Positions of the local DoF within a 12-DoF element vector.
_AXIAL = np.array([0, 6])
_TORSION = np.array([3, 9])
_LAG = np.array([1, 5, 7, 11])  # v (along e2) and theta_z (about e3): bending in the e1-e2 plane
_FLAP = np.array([2, 4, 8, 10])  # w (along e3) and theta_y (about e2): bending in the e1-e3 plane
# w' = -theta_y, so the flap-plane matrices are the lag-plane ones conjugated by diag(1, -1, 1, -1).
_FLIP = np.array([1.0, -1.0, 1.0, -1.0])


# --------------------------------------------------------------------------------------------------
# Input validation helpers
# --------------------------------------------------------------------------------------------------
def _finite_array(value, key: str, source, dtype=float) -> np.ndarray:
    try:
        arr = np.array(value, dtype=dtype)
    except (TypeError, ValueError) as err:
        raise ModelError(f"expected numbers, got {value!r}", file=source, key=key) from err
    if not np.all(np.isfinite(arr)):
        raise ModelError("contains NaN or infinite values", file=source, key=key)
    return arr


def _per_element(value, key: str, n_nodes: int, source, *, positive: bool) -> np.ndarray:
    """Broadcast a scalar, per-node (n,) or per-element (n-1,) property to per-element values.

    Per-node values are averaged over the two nodes of each element.
    """
    n_el = n_nodes - 1
    arr = _finite_array(value, key, source)
    if arr.ndim == 0:
        arr = np.full(n_el, float(arr))
    elif arr.shape == (n_el,):
        arr = arr.copy()
    elif arr.shape == (n_nodes,):
        arr = 0.5 * (arr[:-1] + arr[1:])
    else:
        raise ModelError(
            f"expected a scalar, shape ({n_el},) per element or ({n_nodes},) per node, "
            f"got shape {arr.shape}",
            file=source,
            key=key,
        )
    if positive and np.any(arr <= 0.0):
        raise ModelError("must be strictly positive", file=source, key=key)
    if not positive and np.any(arr < 0.0):
        raise ModelError("must not be negative", file=source, key=key)
    return arr


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------------------------------
# Specification
# --------------------------------------------------------------------------------------------------
#: Defaults of :class:`BeamSpec` that ``__post_init__`` turns into arrays: the up direction, and no off-axis
#: structural points (None: empty arrays).
_UP_G: Any = (0.0, 0.0, 1.0)
_NO_POINTS: Any = None


@dataclass(frozen=True, eq=False)
class BeamSpec:
    """Validated description of a clamped beam along an elastic axis.

    Arrays are converted to read-only ``float`` arrays; stiffness and mass properties are stored per
    element (per-node input is averaged over each element's two nodes).

    Parameters
    ----------
    nodes_g : array_like, shape (n, 3)
        Elastic-axis node positions [m] in geometry axes, root (clamped) first. ``n >= 2``; consecutive
        nodes must be distinct. The axis may be swept, have dihedral and kinks.
    EI_flap : float or array_like, shape (n-1,) or (n,)
        Out-of-plane bending stiffness [N m^2] (deflection along the local ``e3`` ~ ``up_g``).
    EI_lag : float or array_like, shape (n-1,) or (n,)
        In-plane (chordwise) bending stiffness [N m^2] (deflection along the local ``e2``).
    GJ : float or array_like, shape (n-1,) or (n,)
        Torsional stiffness [N m^2] about the elastic axis.
    EA : float or array_like, shape (n-1,) or (n,)
        Axial stiffness [N].
    mass_per_length : float or array_like, optional
        Mass per unit length [kg/m] (``>= 0``), lumped on the elastic axis. Needed for
        :meth:`BeamModel.inertial_loads` and the mass matrix.
    torsional_inertia : float or array_like, optional
        Mass polar moment of inertia per unit length about the elastic axis [kg m] (``>= 0``). Used only
        by the mass matrix; without it the torsion DoFs are massless.
    up_g : array_like, shape (3,)
        Reference "up" vector defining the element frames (e.g. the wing-plane normal). Default
        ``z_g``. Must not be parallel to any element.
    point_nodes : array_like of int, shape (m,), optional
        Node to which each off-axis structural point is rigidly tied.
    point_offsets_g : array_like, shape (m, 3), optional
        Offset [m] of each point from its node, geometry axes (e.g. to the LE and TE of a rib station).
    source : str, optional
        File the spec came from; used in error messages.

    Raises
    ------
    ModelError
        For fewer than two nodes, NaN/inf, zero-length elements, non-positive stiffness, negative mass,
        wrong shapes, an ``up_g`` parallel to an element, or point nodes out of range. ``key`` names the
        field.
    """

    nodes_g: np.ndarray
    EI_flap: np.ndarray
    EI_lag: np.ndarray
    GJ: np.ndarray
    EA: np.ndarray
    mass_per_length: np.ndarray | None = None
    torsional_inertia: np.ndarray | None = None
    up_g: np.ndarray = _UP_G
    point_nodes: np.ndarray = _NO_POINTS
    point_offsets_g: np.ndarray = _NO_POINTS
    source: str | None = None

    def __post_init__(self):
        src = self.source
        nodes = _finite_array(self.nodes_g, "nodes_g", src)
        if nodes.ndim != 2 or nodes.shape[1] != 3:
            raise ModelError(f"expected shape (n, 3), got {nodes.shape}", file=src, key="nodes_g")
        n = nodes.shape[0]
        if n < 2:
            raise ModelError(f"need at least 2 nodes, got {n}", file=src, key="nodes_g")
        lengths = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
        scale = max(float(np.max(np.abs(nodes))), 1.0)
        bad = np.flatnonzero(lengths <= 1e-12 * scale)
        if bad.size:
            raise ModelError(
                f"zero-length element(s) between nodes {bad.tolist()} and {(bad + 1).tolist()}",
                file=src,
                key="nodes_g",
            )
        values: dict[str, np.ndarray | None] = {"nodes_g": _readonly(nodes)}
        for key in ("EI_flap", "EI_lag", "GJ", "EA"):
            values[key] = _readonly(_per_element(getattr(self, key), key, n, src, positive=True))
        for key in ("mass_per_length", "torsional_inertia"):
            v = getattr(self, key)
            values[key] = None if v is None else _readonly(_per_element(v, key, n, src, positive=False))

        up = _finite_array(self.up_g, "up_g", src)
        if up.shape != (3,) or np.linalg.norm(up) == 0.0:
            raise ModelError("expected a non-zero 3-vector", file=src, key="up_g")
        up = up / np.linalg.norm(up)
        tangents = np.diff(nodes, axis=0) / lengths[:, None]
        if np.any(np.linalg.norm(np.cross(tangents, up), axis=1) < 1e-6):
            raise ModelError("is parallel to an element of the beam", file=src, key="up_g")
        values["up_g"] = _readonly(up)

        if (self.point_nodes is None) != (self.point_offsets_g is None):
            key = "point_offsets_g" if self.point_offsets_g is None else "point_nodes"
            raise ModelError("point_nodes and point_offsets_g must be given together", file=src, key=key)
        if self.point_nodes is None:
            pn, po = np.zeros(0, dtype=int), np.zeros((0, 3))
        else:
            pn_raw = _finite_array(self.point_nodes, "point_nodes", src)
            if pn_raw.ndim != 1 or np.any(pn_raw != np.round(pn_raw)):
                raise ModelError("expected a 1-D array of node indices", file=src, key="point_nodes")
            pn = pn_raw.astype(int)
            if np.any((pn < 0) | (pn >= n)):
                raise ModelError(f"node indices must lie in [0, {n - 1}]", file=src, key="point_nodes")
            po = _finite_array(self.point_offsets_g, "point_offsets_g", src)
            if po.shape != (pn.size, 3):
                raise ModelError(
                    f"expected shape ({pn.size}, 3), got {po.shape}", file=src, key="point_offsets_g"
                )
        values["point_nodes"] = _readonly(pn)
        values["point_offsets_g"] = _readonly(po)
        for key, v in values.items():
            object.__setattr__(self, key, v)

    @property
    def n_nodes(self) -> int:
        """Number of beam nodes ``n``."""
        return self.nodes_g.shape[0]

    @property
    def n_elements(self) -> int:
        """Number of elements ``n - 1``."""
        return self.nodes_g.shape[0] - 1

    @property
    def n_points(self) -> int:
        """Number of off-axis structural points ``m``."""
        return self.point_nodes.size

    @property
    def points_g(self) -> np.ndarray:
        """Positions of the structural points [m], shape (m, 3), geometry axes."""
        return self.nodes_g[self.point_nodes] + self.point_offsets_g


# --------------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class BeamDeflection:
    """Static deflection of a :class:`BeamModel` (linear, small rotations), geometry axes.

    Attributes
    ----------
    displacements_g : numpy.ndarray, shape (n, 3)
        Nodal translations [m].
    rotations_g : numpy.ndarray, shape (n, 3)
        Nodal rotation vectors [rad].
    point_displacements_g : numpy.ndarray, shape (m, 3)
        Displacements [m] of the rigidly tied structural points.
    twist : numpy.ndarray, shape (n,)
        Rotation about the elastic axis [rad], positive leading edge up (see module docstring).
    tip_deflection : float
        Tip-node translation along ``up_g`` [m].
    tip_twist : float
        ``twist[-1]`` [rad], positive nose-up.
    max_displacement : float
        Largest translation magnitude [m] over nodes and points.
    root_reaction_g : numpy.ndarray, shape (6,)
        Force and moment [N, N m] the clamp exerts on the root node (about the root node).
    dofs : numpy.ndarray, shape (6n,)
        All nodal DoF, node-major (root DoF zero).
    """

    displacements_g: np.ndarray
    rotations_g: np.ndarray
    point_displacements_g: np.ndarray
    twist: np.ndarray
    tip_deflection: float
    tip_twist: float
    max_displacement: float
    root_reaction_g: np.ndarray
    dofs: np.ndarray


# --------------------------------------------------------------------------------------------------
# Model
# --------------------------------------------------------------------------------------------------
class BeamModel:
    """Assembled, clamped, factorised beam finite-element model.

    The stiffness is assembled once (vectorised over elements) and the free-DoF stiffness is LU-factored
    once with :func:`scipy.sparse.linalg.splu`; every solve reuses that factorisation.

    Parameters
    ----------
    spec : BeamSpec
        The beam description.

    Attributes
    ----------
    spec : BeamSpec
    n_nodes, n_elements, n_points, n_dof : int
        ``n``, ``n - 1``, ``m`` and ``6 n``.
    element_lengths : numpy.ndarray, shape (n-1,)
        [m].
    element_frames : numpy.ndarray, shape (n-1, 3, 3)
        Rows ``e1, e2, e3`` of each element frame in geometry axes (``v_local = R @ v_g``).
    node_tangents_g : numpy.ndarray, shape (n, 3)
        Unit axis tangent at each node (mean of the adjacent elements).
    twist_sign : float
        ``+1`` or ``-1``: converts the rotation about ``node_tangents_g`` to nose-up twist.
    stiffness_full : scipy.sparse.csr_matrix, shape (6n, 6n)
        Unconstrained stiffness.
    stiffness : scipy.sparse.csc_matrix, shape (6n-6, 6n-6)
        Stiffness on the free DoF (root removed).
    """

    def __init__(self, spec: BeamSpec):
        if not isinstance(spec, BeamSpec):
            raise ModelError(f"expected a BeamSpec, got {type(spec).__name__}", key="spec")
        self.spec = spec
        self.n_nodes = spec.n_nodes
        self.n_elements = spec.n_elements
        self.n_points = spec.n_points
        self.n_dof = 6 * self.n_nodes

        d = np.diff(spec.nodes_g, axis=0)
        self.element_lengths = _readonly(np.linalg.norm(d, axis=1))
        e1 = d / self.element_lengths[:, None]
        e3 = spec.up_g[None, :] - (e1 @ spec.up_g)[:, None] * e1
        e3 /= np.linalg.norm(e3, axis=1)[:, None]
        e2 = np.cross(e3, e1)
        self.element_frames = _readonly(np.stack([e1, e2, e3], axis=1))

        t = np.zeros((self.n_nodes, 3))
        t[:-1] += e1
        t[1:] += e1
        self.node_tangents_g = _readonly(t / np.linalg.norm(t, axis=1)[:, None])
        span_dir = spec.nodes_g[-1] - spec.nodes_g[0]
        s = float(np.sign(span_dir @ np.cross(_FORWARD_G, spec.up_g)))
        self.twist_sign = s if s != 0.0 else 1.0

        el_dofs = 6 * np.arange(self.n_elements)[:, None] + np.arange(12)[None, :]
        self._el_dofs = el_dofs
        self.stiffness_full = self._assemble(self._local_stiffness())
        self.stiffness = self.stiffness_full[6:, 6:].tocsc()
        from scipy.sparse.linalg import splu  # scipy.sparse(.linalg) takes ~20 ms to import: only for a beam

        self._lu = splu(self.stiffness)
        self._mass_full = None
        self._mass = None
        self._load_matrix = None
        self._disp_matrix = None

    # ------------------------------------------------------------------ assembly
    def _local_bending(self, EI: np.ndarray) -> np.ndarray:
        """Lag-plane bending stiffness (n_el, 4, 4) on (v1, theta_z1, v2, theta_z2)."""
        L = self.element_lengths
        k = np.empty((self.n_elements, 4, 4))
        a, b, c = 12.0 * np.ones_like(L), 6.0 * L, L * L
        k[:, 0] = np.stack([a, b, -a, b], axis=1)
        k[:, 1] = np.stack([b, 4 * c, -b, 2 * c], axis=1)
        k[:, 2] = np.stack([-a, -b, a, -b], axis=1)
        k[:, 3] = np.stack([b, 2 * c, -b, 4 * c], axis=1)
        return k * (EI / L**3)[:, None, None]

    def _local_stiffness(self) -> np.ndarray:
        spec, L = self.spec, self.element_lengths
        kl = np.zeros((self.n_elements, 12, 12))
        bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
        kl[:, _AXIAL[:, None], _AXIAL[None, :]] = (spec.EA / L)[:, None, None] * bar
        kl[:, _TORSION[:, None], _TORSION[None, :]] = (spec.GJ / L)[:, None, None] * bar
        kl[:, _LAG[:, None], _LAG[None, :]] = self._local_bending(spec.EI_lag)
        kl[:, _FLAP[:, None], _FLAP[None, :]] = (
            _FLIP[:, None] * self._local_bending(spec.EI_flap) * _FLIP[None, :]
        )
        return kl

    def _local_mass(self) -> np.ndarray:
        spec, L = self.spec, self.element_lengths
        if spec.mass_per_length is None:
            raise ModelError("the mass matrix needs a mass per length", file=spec.source,
                             key="mass_per_length")
        mu = spec.mass_per_length
        ip = np.zeros_like(L) if spec.torsional_inertia is None else spec.torsional_inertia
        ml = np.zeros((self.n_elements, 12, 12))
        bar = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
        ml[:, _AXIAL[:, None], _AXIAL[None, :]] = (mu * L)[:, None, None] * bar
        ml[:, _TORSION[:, None], _TORSION[None, :]] = (ip * L)[:, None, None] * bar
        mb = np.empty((self.n_elements, 4, 4))
        one, a, c = np.ones_like(L), L, L * L
        mb[:, 0] = np.stack([156 * one, 22 * a, 54 * one, -13 * a], axis=1)
        mb[:, 1] = np.stack([22 * a, 4 * c, 13 * a, -3 * c], axis=1)
        mb[:, 2] = np.stack([54 * one, 13 * a, 156 * one, -22 * a], axis=1)
        mb[:, 3] = np.stack([-13 * a, -3 * c, -22 * a, 4 * c], axis=1)
        mb *= (mu * L / 420.0)[:, None, None]
        ml[:, _LAG[:, None], _LAG[None, :]] = mb
        ml[:, _FLAP[:, None], _FLAP[None, :]] = _FLIP[:, None] * mb * _FLIP[None, :]
        return ml

    def _assemble(self, local: np.ndarray) -> sp.csr_matrix:
        """Rotate (n_el, 12, 12) local matrices to geometry axes and scatter them (COO)."""
        import scipy.sparse as sp

        R = self.element_frames
        T = np.zeros((self.n_elements, 12, 12))
        for k in range(4):  # the four 3x3 diagonal blocks, not a loop over elements
            T[:, 3 * k:3 * k + 3, 3 * k:3 * k + 3] = R
        kg = np.transpose(T, (0, 2, 1)) @ local @ T
        rows = np.broadcast_to(self._el_dofs[:, :, None], kg.shape).ravel()
        cols = np.broadcast_to(self._el_dofs[:, None, :], kg.shape).ravel()
        mat = sp.coo_matrix((kg.ravel(), (rows, cols)), shape=(self.n_dof, self.n_dof)).tocsr()
        mat.eliminate_zeros()
        return mat

    # ------------------------------------------------------------------ mass
    @property
    def mass_full(self) -> sp.csr_matrix:
        """Consistent mass matrix [kg, kg m, kg m^2], shape (6n, 6n), geometry axes.

        Translational and bending-rotation terms from ``mass_per_length`` (cubic Hermite shape
        functions, no cross-section rotary inertia), torsion terms from ``torsional_inertia``.

        Raises
        ------
        ModelError
            If the spec has no ``mass_per_length``.
        """
        if self._mass_full is None:
            self._mass_full = self._assemble(self._local_mass())
        return self._mass_full

    @property
    def mass(self) -> sp.csc_matrix:
        """Consistent mass matrix on the free DoF, shape (6n-6, 6n-6)."""
        if self._mass is None:
            self._mass = self.mass_full[6:, 6:].tocsc()
        return self._mass

    # ------------------------------------------------------------------ rigid links
    def point_load_matrix(self) -> sp.csr_matrix:
        """Map point forces to nodal loads, shape (6n, 3m).

        ``f = A @ F_points_g.ravel()`` gives node-major nodal loads: the force ``F`` at a point and the
        moment ``r x F`` about its node. Equal to ``point_displacement_matrix().T`` (virtual work).
        """
        if self._load_matrix is None:
            import scipy.sparse as sp

            r = self.spec.point_offsets_g
            m = self.n_points
            eye = np.broadcast_to(np.eye(3), (m, 3, 3))
            # column j of the moment block is r x e_j
            moment = np.transpose(np.cross(r[:, None, :], np.eye(3)[None, :, :]), (0, 2, 1))
            blocks = np.concatenate([eye, moment], axis=1)  # (m, 6, 3)
            rows = 6 * self.spec.point_nodes[:, None, None] + np.arange(6)[None, :, None]
            cols = 3 * np.arange(m)[:, None, None] + np.arange(3)[None, None, :]
            rows, cols = np.broadcast_arrays(rows, cols)
            self._load_matrix = sp.coo_matrix(
                (blocks.ravel(), (rows.ravel(), cols.ravel())), shape=(self.n_dof, 3 * m)
            ).tocsr()
        return self._load_matrix

    def point_displacement_matrix(self) -> sp.csr_matrix:
        """Map nodal DoF to point displacements, shape (3m, 6n).

        ``u_points = B @ dofs`` with ``u_P = u_node + theta_node x r``.
        """
        if self._disp_matrix is None:
            import scipy.sparse as sp

            r = self.spec.point_offsets_g
            m = self.n_points
            eye = np.broadcast_to(np.eye(3), (m, 3, 3))
            # column j of the rotation block is e_j x r
            rot = np.transpose(np.cross(np.eye(3)[None, :, :], r[:, None, :]), (0, 2, 1))
            blocks = np.concatenate([eye, rot], axis=2)  # (m, 3, 6)
            rows = 3 * np.arange(m)[:, None, None] + np.arange(3)[None, :, None]
            cols = 6 * self.spec.point_nodes[:, None, None] + np.arange(6)[None, None, :]
            rows, cols = np.broadcast_arrays(rows, cols)
            self._disp_matrix = sp.coo_matrix(
                (blocks.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * m, self.n_dof)
            ).tocsr()
        return self._disp_matrix

    # ------------------------------------------------------------------ solves
    def solve_dofs(self, loads_dofs: np.ndarray) -> np.ndarray:
        """Solve ``K u = f`` with the stored factorisation, for one or many load cases.

        Parameters
        ----------
        loads_dofs : array_like, shape (6n,) or (6n, k)
            Node-major nodal loads [N, N m]; the root rows are reactions and are ignored.

        Returns
        -------
        numpy.ndarray, shape (6n,) or (6n, k)
            Nodal DoF (root rows zero).
        """
        f = _finite_array(loads_dofs, "loads_dofs", None)
        if f.ndim not in (1, 2) or f.shape[0] != self.n_dof:
            raise ModelError(f"expected shape ({self.n_dof},) or ({self.n_dof}, k), got {f.shape}",
                             key="loads_dofs")
        u = np.zeros_like(f)
        u[6:] = self._lu.solve(np.ascontiguousarray(f[6:]))
        return u

    def deflection_from_dofs(self, dofs: np.ndarray, loads_dofs: np.ndarray | None = None
                             ) -> BeamDeflection:
        """Package nodal DoF (6n,) as a :class:`BeamDeflection`.

        ``loads_dofs`` (6n,), the applied nodal loads, is needed for the root reaction (zero without).
        """
        u = np.asarray(dofs, dtype=float).reshape(self.n_dof)
        nodal = u.reshape(self.n_nodes, 6)
        disp, rot = nodal[:, :3].copy(), nodal[:, 3:].copy()
        pts = (self.point_displacement_matrix() @ u).reshape(self.n_points, 3)
        twist = self.twist_sign * np.einsum("ij,ij->i", rot, self.node_tangents_g)
        f = np.zeros(self.n_dof) if loads_dofs is None else np.asarray(loads_dofs, float)
        reaction = self.stiffness_full[:6] @ u - f[:6]
        all_disp = np.concatenate([disp, pts], axis=0)
        return BeamDeflection(
            displacements_g=disp,
            rotations_g=rot,
            point_displacements_g=pts,
            twist=twist,
            tip_deflection=float(disp[-1] @ self.spec.up_g),
            tip_twist=float(twist[-1]),
            max_displacement=float(np.max(np.linalg.norm(all_disp, axis=1))),
            root_reaction_g=np.asarray(reaction, dtype=float),
            dofs=u,
        )

    def solve(self, nodal_loads_g: np.ndarray) -> BeamDeflection:
        """Static deflection under nodal loads.

        Parameters
        ----------
        nodal_loads_g : array_like, shape (n, 6)
            ``[F_x, F_y, F_z, M_x, M_y, M_z]`` per node [N, N m], geometry axes, moments about the node.
            Loads on the clamped root node go straight into the support.

        Returns
        -------
        BeamDeflection
        """
        f = _finite_array(nodal_loads_g, "nodal_loads_g", None)
        if f.shape != (self.n_nodes, 6):
            raise ModelError(f"expected shape ({self.n_nodes}, 6), got {f.shape}", key="nodal_loads_g")
        f = f.ravel()
        return self.deflection_from_dofs(self.solve_dofs(f), f)

    def solve_point_forces(self, F_points_g: np.ndarray, nodal_loads_g: np.ndarray | None = None
                           ) -> BeamDeflection:
        """Static deflection under forces at the structural points (plus optional nodal loads).

        Parameters
        ----------
        F_points_g : array_like, shape (m, 3)
            Forces [N] at the points, geometry axes.
        nodal_loads_g : array_like, shape (n, 6), optional
            Additional nodal loads (e.g. :meth:`inertial_loads`).
        """
        F = _finite_array(F_points_g, "F_points_g", None)
        if F.shape != (self.n_points, 3):
            raise ModelError(f"expected shape ({self.n_points}, 3), got {F.shape}", key="F_points_g")
        f = (self.point_load_matrix() @ F.ravel()).reshape(self.n_nodes, 6)
        if nodal_loads_g is not None:
            f = f + np.asarray(nodal_loads_g, dtype=float)
        return self.solve(f)

    # ------------------------------------------------------------------ flexibility
    def flexibility_matrix_points(self) -> np.ndarray:
        """Point flexibility ``C = B K^-1 A`` [m/N], dense, shape (3m, 3m), symmetrised.

        ``C @ F_points_g.ravel()`` is the point displacement field under point forces ``F_points_g``.
        """
        A = self.point_load_matrix()[6:].toarray()
        B = self.point_displacement_matrix()[:, 6:]
        C = B @ self._lu.solve(A)
        return 0.5 * (C + C.T)

    def flexibility_operator_points(self) -> spla.LinearOperator:
        """Matrix-free point flexibility, a symmetric ``LinearOperator`` of shape (3m, 3m)."""
        from scipy.sparse.linalg import LinearOperator

        A = self.point_load_matrix()[6:]
        B = self.point_displacement_matrix()[:, 6:]

        def matvec(x):
            return B @ self._lu.solve(np.asarray(A @ np.ravel(x), dtype=float))

        m3 = 3 * self.n_points
        return LinearOperator((m3, m3), matvec=matvec, rmatvec=matvec, dtype=float)

    # ------------------------------------------------------------------ loads
    def line_loads(self, w_g: np.ndarray, consistent: bool = True) -> np.ndarray:
        """Nodal loads equivalent to a force per length, uniform over each element.

        Parameters
        ----------
        w_g : array_like, shape (3,) or (n-1, 3)
            Force per unit length [N/m] in geometry axes, on the elastic axis.
        consistent : bool
            ``True``: work-equivalent loads (``w L / 2`` per node and end moments
            ``+-(L^2/12) e1 x w``), exact at the nodes for cubic elements. ``False``: lumped
            (``w L / 2`` per node, no moments).

        Returns
        -------
        numpy.ndarray, shape (n, 6)
        """
        w = _finite_array(w_g, "w_g", None)
        if w.shape == (3,):
            w = np.broadcast_to(w, (self.n_elements, 3))
        if w.shape != (self.n_elements, 3):
            raise ModelError(f"expected shape (3,) or ({self.n_elements}, 3), got {w.shape}", key="w_g")
        L = self.element_lengths[:, None]
        out = np.zeros((self.n_nodes, 6))
        half = 0.5 * w * L
        out[:-1, :3] += half
        out[1:, :3] += half
        if consistent:
            m = (L**2 / 12.0) * np.cross(self.element_frames[:, 0], w)
            out[:-1, 3:] += m
            out[1:, 3:] -= m
        return out

    def inertial_loads(self, load_factor: float = 1.0, g: float = STANDARD_GRAVITY,
                       direction_g=(0.0, 0.0, -1.0), consistent: bool = False) -> np.ndarray:
        """Nodal gravity/inertial loads from the mass per length.

        The load per length is ``load_factor * g * mass_per_length * d`` with ``d`` the unit
        ``direction_g``; for inertial relief in a pull-up at load factor ``n`` use the default downward
        direction (the weight and the inertial force act together opposite to the lift).

        Parameters
        ----------
        load_factor : float
            Load factor ``n`` [-].
        g : float
            Gravitational acceleration [m/s^2].
        direction_g : array_like, shape (3,)
            Direction of the load, geometry axes (normalised here). Default ``-z_g``.
        consistent : bool
            Lumped (default: half of each element's mass to each node) or work-equivalent loads.

        Returns
        -------
        numpy.ndarray, shape (n, 6)

        Raises
        ------
        ModelError
            If the spec has no ``mass_per_length`` or the direction is zero.
        """
        if self.spec.mass_per_length is None:
            raise ModelError("inertial loads need a mass per length", file=self.spec.source,
                             key="mass_per_length")
        d = _finite_array(direction_g, "direction_g", None)
        if d.shape != (3,) or np.linalg.norm(d) == 0.0:
            raise ModelError("expected a non-zero 3-vector", key="direction_g")
        d = d / np.linalg.norm(d)
        w = (float(load_factor) * float(g) * self.spec.mass_per_length)[:, None] * d[None, :]
        return self.line_loads(w, consistent=consistent)
