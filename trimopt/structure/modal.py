"""Modal reduction of a :class:`~trimopt.structure.beam.BeamModel`.

Two bases, one result type (:class:`ModalBasis`):

* :func:`normal_modes` — the first ``N`` free-vibration modes of the clamped beam, ``K phi = omega^2 M
  phi``, mass-normalised (``Phi^T M Phi = I``, ``Phi^T K Phi = diag(omega^2)``). Needs a mass per length
  (and a torsional inertia, or the torsion DoFs are massless and carry no finite-frequency mode).
* :func:`ritz_basis` — static (load-dependent Ritz) modes ``K^-1 F`` for a set of load patterns,
  stiffness-orthonormalised. By default the patterns are unit forces at every structural point, so the
  reduced model reproduces the point flexibility exactly. Needs no mass; when the spec has one, the
  basis is rotated to diagonalise the reduced mass as well.

In both, the generalised coordinates ``q`` give the nodal DoF ``u = Phi q`` and the point displacements
``Phi_points q``, and the static reduced problem is ``(Phi^T K Phi) q = Phi^T f``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from trimopt.errors import ModelError
from trimopt.structure.beam import BeamModel

__all__ = ["ModalBasis", "normal_modes", "ritz_basis"]

#: Free-DoF count up to which :func:`normal_modes` uses dense ``scipy.linalg.eigh`` by default.
DENSE_LIMIT = 600


@dataclass(frozen=True, eq=False)
class ModalBasis:
    """A reduced basis of a beam model.

    Attributes
    ----------
    phi : numpy.ndarray, shape (6n, N)
        Mode shapes over all nodal DoF (node-major, geometry axes; root rows zero).
    phi_points : numpy.ndarray, shape (3m, N)
        The same modes at the structural points (``point_displacement_matrix() @ phi``).
    stiffness : numpy.ndarray, shape (N, N)
        Reduced stiffness ``Phi^T K Phi`` (``diag(omega^2)`` for mass-normalised modes).
    mass : numpy.ndarray, shape (N, N) or None
        Reduced mass ``Phi^T M Phi`` (identity for mass-normalised modes); ``None`` without mass.
    omega : numpy.ndarray, shape (N,) or None
        Circular frequencies [rad/s], ascending; ``None`` without mass.
    kind : str
        ``"normal"`` or ``"ritz"``.
    """

    phi: np.ndarray
    phi_points: np.ndarray
    stiffness: np.ndarray
    mass: np.ndarray | None
    omega: np.ndarray | None
    kind: str

    @property
    def n_modes(self) -> int:
        """Number of modes ``N``."""
        return self.phi.shape[1]

    @property
    def frequencies_hz(self) -> np.ndarray | None:
        """Natural frequencies [Hz], shape (N,), or ``None`` without mass."""
        return None if self.omega is None else self.omega / (2.0 * np.pi)

    def modal_loads(self, nodal_loads_g: np.ndarray) -> np.ndarray:
        """Generalised forces ``Phi^T f``, shape (N,), from nodal loads (n, 6) [N, N m]."""
        f = np.asarray(nodal_loads_g, dtype=float).ravel()
        if f.size != self.phi.shape[0]:
            raise ModelError(f"expected {self.phi.shape[0] // 6} x 6 nodal loads, got {f.size} values",
                             key="nodal_loads_g")
        return self.phi.T @ f

    def modal_point_loads(self, F_points_g: np.ndarray) -> np.ndarray:
        """Generalised forces ``Phi_points^T F``, shape (N,), from point forces (m, 3) [N]."""
        F = np.asarray(F_points_g, dtype=float).ravel()
        if F.size != self.phi_points.shape[0]:
            raise ModelError(f"expected {self.phi_points.shape[0] // 3} x 3 point forces, "
                             f"got {F.size} values", key="F_points_g")
        return self.phi_points.T @ F

    def static_coordinates(self, nodal_loads_g: np.ndarray) -> np.ndarray:
        """Generalised coordinates ``q`` of the reduced static problem, shape (N,)."""
        return np.linalg.solve(self.stiffness, self.modal_loads(nodal_loads_g))

    def nodal_dofs(self, q: np.ndarray) -> np.ndarray:
        """Nodal DoF ``Phi q`` as (n, 6): translations [m] and rotations [rad]."""
        return (self.phi @ np.asarray(q, dtype=float)).reshape(-1, 6)

    def point_displacements(self, q: np.ndarray) -> np.ndarray:
        """Point displacements ``Phi_points q`` [m], shape (m, 3)."""
        return (self.phi_points @ np.asarray(q, dtype=float)).reshape(-1, 3)


def _normalise_signs(vecs: np.ndarray) -> np.ndarray:
    """Make the largest-magnitude entry of each column positive (deterministic mode signs)."""
    idx = np.argmax(np.abs(vecs), axis=0)
    signs = np.sign(vecs[idx, np.arange(vecs.shape[1])])
    signs[signs == 0] = 1.0
    return vecs * signs[None, :]


def _basis(model: BeamModel, phi_free: np.ndarray, kind: str, with_mass: bool) -> ModalBasis:
    phi = np.zeros((model.n_dof, phi_free.shape[1]))
    phi[6:] = phi_free
    K = model.stiffness
    k_r = phi_free.T @ (K @ phi_free)
    k_r = 0.5 * (k_r + k_r.T)
    m_r, omega = None, None
    if with_mass:
        M = model.mass
        m_r = phi_free.T @ (M @ phi_free)
        m_r = 0.5 * (m_r + m_r.T)
        omega = np.sqrt(np.clip(np.diag(k_r) / np.diag(m_r), 0.0, None))
    return ModalBasis(
        phi=phi,
        phi_points=np.asarray(model.point_displacement_matrix() @ phi),
        stiffness=k_r,
        mass=m_r,
        omega=omega,
        kind=kind,
    )


def normal_modes(model: BeamModel, n_modes: int, *, dense: bool | None = None) -> ModalBasis:
    """The first ``n_modes`` mass-normalised normal modes of the clamped beam.

    Parameters
    ----------
    model : BeamModel
        Its spec must have ``mass_per_length`` (and ``torsional_inertia`` for torsion modes).
    n_modes : int
        Number of modes ``N``, ``1 <= N <= 6n - 6``.
    dense : bool, optional
        Force dense ``scipy.linalg.eigh`` (``True``) or sparse shift-invert ``eigsh`` about 0
        (``False``). Default: dense up to :data:`DENSE_LIMIT` free DoF or when ``N`` is close to
        the DoF count.

    Returns
    -------
    ModalBasis
        ``kind="normal"``; ``mass`` is the identity, ``stiffness = diag(omega^2)``.

    Raises
    ------
    ModelError
        No mass per length (key ``mass_per_length``), ``n_modes`` out of range, or fewer finite-frequency
        modes than requested (massless DoF; key ``torsional_inertia``).
    """
    K = model.stiffness
    M = model.mass  # raises ModelError without mass per length
    nf = K.shape[0]
    if not isinstance(n_modes, (int, np.integer)) or not 1 <= n_modes <= nf:
        raise ModelError(f"need an integer in [1, {nf}], got {n_modes!r}", key="n_modes")
    if dense is None:
        dense = nf <= DENSE_LIMIT or n_modes >= nf - 1
    if not dense and n_modes >= nf - 1:
        raise ModelError(f"sparse eigsh needs n_modes < {nf - 1}; use dense=True", key="n_modes")

    if dense:
        Kd, Md = K.toarray(), M.toarray()
        try:
            lam, vecs = sla.eigh(Kd, Md, subset_by_index=[0, n_modes - 1])
        except np.linalg.LinAlgError:
            # M only semi-definite (massless DoF): solve M v = mu K v (K is positive definite) and
            # keep the largest mu = 1 / omega^2; mu = 0 are the infinite-frequency (massless) modes.
            mu, v = sla.eigh(Md, Kd)
            finite = mu > 1e-12 * mu.max()
            if finite.sum() < n_modes:
                raise ModelError(
                    f"only {int(finite.sum())} finite-frequency modes exist (massless DoF); "
                    f"give a torsional inertia or ask for fewer modes",
                    file=model.spec.source,
                    key="torsional_inertia",
                ) from None
            order = np.argsort(-mu)[:n_modes]
            lam, vecs = 1.0 / mu[order], v[:, order]
    else:
        lam, vecs = spla.eigsh(K, k=n_modes, M=M, sigma=0.0, which="LM")
        order = np.argsort(lam)
        lam, vecs = lam[order], vecs[:, order]
        if not np.all(np.isfinite(lam)) or np.any(lam <= 0):
            raise ModelError("eigsh returned non-positive or infinite eigenvalues (massless DoF?)",
                             file=model.spec.source, key="torsional_inertia")

    # mass-normalise (eigh/eigsh do already; repeat to be independent of the branch taken)
    mnorm = np.sqrt(np.einsum("ij,ij->j", vecs, M @ vecs))
    vecs = _normalise_signs(vecs / mnorm[None, :])
    basis = _basis(model, vecs, "normal", with_mass=True)
    return basis


def ritz_basis(model: BeamModel, load_patterns: np.ndarray | None = None, *, tol: float = 1e-10,
               use_mass: bool = True) -> ModalBasis:
    """Static-mode (load-dependent Ritz) basis ``K^-1 F``, stiffness-orthonormalised.

    Parameters
    ----------
    model : BeamModel
    load_patterns : array_like, shape (6n, r), optional
        Nodal load patterns (node-major DoF columns). Default: the columns of
        ``model.point_load_matrix()`` (a unit force in x, y, z at each structural point), or the
        identity on the free DoF (a complete basis) when the model has no points.
    tol : float
        Relative threshold on the eigenvalues of ``X^T K X`` below which dependent directions are
        dropped.
    use_mass : bool
        If the spec has a mass per length, rotate the basis so the reduced mass is the identity and the
        reduced stiffness diagonal (Rayleigh–Ritz frequencies in ``omega``, upper bounds of the true
        ones). Otherwise ``stiffness`` is the identity and ``mass``/``omega`` are ``None``.

    Returns
    -------
    ModalBasis
        ``kind="ritz"``.

    Raises
    ------
    ModelError
        For load patterns of the wrong shape, non-finite, or all zero.
    """
    if load_patterns is None:
        if model.n_points:
            F = model.point_load_matrix().toarray()
        else:
            F = np.zeros((model.n_dof, model.n_dof - 6))
            F[6:] = np.eye(model.n_dof - 6)
    else:
        F = np.asarray(load_patterns, dtype=float)
        if F.ndim == 1:
            F = F[:, None]
        if F.ndim != 2 or F.shape[0] != model.n_dof:
            raise ModelError(f"expected shape ({model.n_dof}, r), got {F.shape}", key="load_patterns")
        if not np.all(np.isfinite(F)):
            raise ModelError("contains NaN or infinite values", key="load_patterns")
    X = model.solve_dofs(F)[6:]
    G = X.T @ F[6:]  # = X^T K X
    G = 0.5 * (G + G.T)
    s, U = np.linalg.eigh(G)
    if s.size == 0 or s.max() <= 0:
        raise ModelError("the load patterns produce no deflection", key="load_patterns")
    keep = s > tol * s.max()
    phi = X @ (U[:, keep] / np.sqrt(s[keep])[None, :])  # phi^T K phi = I
    with_mass = use_mass and model.spec.mass_per_length is not None
    if with_mass:
        m_r = phi.T @ (model.mass @ phi)
        mu, Y = np.linalg.eigh(0.5 * (m_r + m_r.T))  # K_r = I, so M_r y = mu y, omega^2 = 1/mu
        if mu.min() > 1e-14 * mu.max():
            order = np.argsort(-mu)
            phi = phi @ (Y[:, order] / np.sqrt(mu[order])[None, :])
        else:
            with_mass = False  # reduced mass singular (massless directions): keep the K-orthonormal basis
    return _basis(model, _normalise_signs(phi), "ritz", with_mass=with_mass)
