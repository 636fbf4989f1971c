"""The partitioned fluid–structure loop of the paper (§3): the static aeroelastic equilibrium.

One coupling iteration, as in the paper:

1. **CFD** — vortex-lattice solve on the (deformed) lattice;
2. **CFD → CSM** — panel forces to the structural points (nearest-neighbour, rib-split variant, which
   conserves force and the torsion moment);
3. **CSM** — beam solve for the point displacements;
4. **CSM → CFD** — volume spline (thin-plate, linear polynomial) of the point displacements to every
   lattice corner of the elastic surface;
5. **stopping criteria** — (A) maximum iterations, (B) the coefficients no longer change, (C) the
   change of the maximum structural displacement is negligible (or, at the first iteration from a
   given start, the structure returns that start to ``tol_displacement``: a warm start at the
   equilibrium costs one aerodynamic solve); otherwise **deform** the lattice (under-relaxed,
   Aitken- or IQN-ILS-accelerated) and go back to 1.

The converged coefficients are those of the last aerodynamic solve. The starboard beam carries both
halves: port loads are mirrored (x, −y, z), solved as a second load case and mirrored back.
Divergence (a growing residual) and non-convergence are reported in :class:`CouplingResult` and,
through :class:`~trimopt.errors.CouplingError`, stop a trim cleanly.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np

from trimopt.errors import CouplingError, ModelError
from trimopt.fsi.deform import inverted_panels  # noqa: F401  (quality check for structured lattices)
from trimopt.fsi.interfaces import AeroLoadsLike, DeflectionLike, LoadsSolver, StructureSolver
from trimopt.fsi.transfer import NearestNeighbourForceMap, VolumeSpline

MIRROR = np.array([1.0, -1.0, 1.0])
#: Mirrored port point forces within this fraction of the starboard ones (their largest entry) are the same
#: load case: the port beam answer is the starboard one (the two sides' panels sum in different orders).
MIRROR_LOADS_RTOL = 1e-12


@dataclass(frozen=True)
class CouplingOptions:
    """Options of the partitioned loop.

    Attributes
    ----------
    max_iterations : int
        Criterion (A).
    tol_coefficients : float
        Criterion (B): largest change of (CL, CD, CY, Cl, Cm, Cn) between iterations.
    tol_displacement : float
        Criterion (C): change of the maximum structural displacement between iterations [m].
    relaxation : float
        Initial (or fixed) under-relaxation factor ω ∈ (0, 1].
    aitken : bool
        Aitken's dynamic relaxation of ω (``acceleration = "aitken"``).
    acceleration : {"aitken", "iqn-ils", "none"}
        Update of the structural displacements between coupling iterations: Aitken's relaxation, or the
        interface quasi-Newton method with least-squares inverse Jacobian (IQN-ILS, Degroote, Bathe &
        Vierendeels, *Computers & Structures* 87, 2009), which keeps the secant pairs of the last
        ``reuse`` solves (the FD columns of a trim are tiny perturbations of each other, so their
        curvature information carries over). ``None``: Aitken if ``aitken`` else fixed relaxation.
    reuse : int
        IQN-ILS: earlier FSI solves whose secant pairs are kept.
    divergence_factor : float
        The loop is declared divergent when the residual exceeds this multiple of its first value.
    accept_unconverged : bool
        Return the last iterate instead of raising when (A) ends the loop.
    predictor : {"linear", "none"}
        Simultaneous trim (``newton.fsi = "simultaneous"``): ``"linear"`` first converges the trim and the
        deformation on the loop's linear stand-in (the fixed undeformed influence matrix, deformation as
        normal rotations: :class:`~trimopt.elastic.linear_vlm.LinearVLM`, with the same structure) and
        starts the real loop there; used where the structure is solved in process (the beam).
    """

    max_iterations: int = 30
    tol_coefficients: float = 1e-9
    tol_displacement: float = 1e-7
    relaxation: float = 1.0
    aitken: bool = True
    acceleration: str | None = None
    reuse: int = 4
    divergence_factor: float = 1e3
    accept_unconverged: bool = False
    predictor: str = "linear"

    def __post_init__(self):
        if not 0 < self.relaxation <= 1:
            raise ModelError("relaxation must lie in (0, 1]", key="coupling.relaxation")
        if self.max_iterations < 1 or self.tol_coefficients <= 0 or self.tol_displacement <= 0:
            raise ModelError("max_iterations >= 1 and positive tolerances required", key="coupling")
        if self.acceleration not in (None, "aitken", "iqn-ils", "none"):
            raise ModelError(f"expected one of ['aitken', 'iqn-ils', 'none'], got {self.acceleration!r}",
                             key="coupling.acceleration")
        if self.predictor not in ("linear", "none"):
            raise ModelError(f"expected one of ['linear', 'none'], got {self.predictor!r}", key="coupling.predictor")
        if isinstance(self.reuse, bool) or not isinstance(self.reuse, int) or self.reuse < 0:
            raise ModelError(f"expected an integer >= 0, got {self.reuse!r}", key="coupling.reuse")

    @property
    def method(self) -> str:
        """The update in use: ``acceleration``, or from ``aitken`` when it is not given."""
        if self.acceleration is not None:
            return self.acceleration
        return "aitken" if self.aitken else "none"


@dataclass(frozen=True)
class CouplingIteration:
    """One coupling iteration.

    Attributes
    ----------
    k : int
    coefficients : numpy.ndarray (6,)
        Of this iteration's aerodynamic solve.
    max_displacement : float
        Largest structural point displacement of the structural answer [m].
    residual : float
        ``||u_structure − u_used||`` [m].
    relaxation : float
        ω applied after this iteration.
    time : float
        Wall time since the loop started [s].
    point_displacements_g : numpy.ndarray (2, m, 3)
        The deformation this iteration's aerodynamic solve used (zeros: undeformed mesh).
    """

    k: int
    coefficients: np.ndarray
    max_displacement: float
    residual: float
    relaxation: float
    time: float
    point_displacements_g: np.ndarray | None = None


@dataclass(frozen=True)
class CouplingResult:
    """Outcome of one partitioned FSI solve.

    Attributes
    ----------
    converged : bool
    reason : str
        ``"coefficients"`` (B), ``"displacement"`` (C), ``"max_iterations"`` (A) or ``"diverged"``;
        ``"simultaneous"``: the last coupling iteration of a simultaneous trim, whose start the structure
        returned to ``tol_displacement`` (:meth:`trimopt.fsi.callback.SimultaneousLoop.accept`).
    coefficients : numpy.ndarray (6,)
        (CL, CD, CY, Cl, Cm, Cn) of the last aerodynamic solve.
    iterations : int
    history : tuple of CouplingIteration
    point_displacements_g : numpy.ndarray (2, m, 3)
        Starboard and port structural point displacements [m] (the coupling state).
    tip_deflection, tip_twist : float
        Starboard tip deflection along z [m] and twist [rad] (nose-up positive).
    loads : AeroLoads
        Distributed loads of the last aero solve.
    deflection : BeamDeflection
        Starboard beam deflection.
    """

    converged: bool
    reason: str
    coefficients: np.ndarray
    iterations: int
    history: tuple
    point_displacements_g: np.ndarray
    tip_deflection: float
    tip_twist: float
    loads: AeroLoadsLike | None = None
    deflection: DeflectionLike | None = None
    deflection_port: DeflectionLike | None = None
    force_conservation: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {"converged": self.converged, "reason": self.reason, "iterations": self.iterations,
                "coefficients": self.coefficients.tolist(), "tip_deflection": self.tip_deflection,
                "tip_twist": self.tip_twist,
                "history": [{"k": h.k, "CL": float(h.coefficients[0]), "Cm": float(h.coefficients[4]),
                             "max_displacement": h.max_displacement, "residual": h.residual,
                             "relaxation": h.relaxation, "time": h.time} for h in self.history]}


class ElasticCoupling:
    """The transfer operators between one elastic lifting surface of a lattice and its beam.

    Parameters
    ----------
    vlm : LoadsSolver
        The aerodynamic solver (:class:`~trimopt.fsi.interfaces.LoadsSolver`: the callback VLM, the
        linear elastic aerodynamics, an external program); its lattice is deformed through
        ``set_deformation``.
    beam : StructureSolver
        Starboard structure (:class:`~trimopt.fsi.interfaces.StructureSolver`: the wing beam of
        ``trimopt.structure.wing.build_wing_beam``, an external FE program); root restrained.
    surface : str
        Name of the elastic surface in the lattice.
    inertia : (float, float), optional
        ``(aircraft mass [kg], reference area S [m^2])``: inertial relief — each coupling iteration
        also loads the beam with the wing's own inertia at the load factor ``n = CL q̄ S / (m g)`` of
        its aerodynamic solve (needs ``mass_per_length`` in the beam).
    """

    def __init__(self, vlm: LoadsSolver, beam: StructureSolver, surface: str, inertia=None):
        lat = vlm.lattice
        names = [s.name for s in lat.surfaces]
        if surface not in names:
            raise ModelError(f"no surface {surface!r} in the lattice ({names})", key="structure.surface")
        self.vlm, self.beam = vlm, beam
        self.surface = surface
        wing = lat.surface_index == names.index(surface)
        self.panels = {+1: np.flatnonzero(wing & (lat.side == 1)), -1: np.flatnonzero(wing & (lat.side == -1))}
        self.sides = tuple(s for s in (+1, -1) if self.panels[s].size)
        pts = beam.spec.points_g
        self.struct_points_g = pts
        self.spline = VolumeSpline(pts)
        self.force_maps, self.displacement_ops = {}, {}
        for s in self.sides:
            idx = self.panels[s]
            mirror = MIRROR if s == -1 else np.ones(3)
            self.force_maps[s] = NearestNeighbourForceMap(lat.mid_g[idx] * mirror, pts, method="rib_split",
                                                          rib_ids=beam.spec.point_nodes)
            self.displacement_ops[s] = self.spline.operator((lat.corners_g[idx] * mirror).reshape(-1, 3))
        self.n_points = pts.shape[0]
        self.inertia = inertia
        self._secants: list = []  # IQN-ILS secant pairs of earlier solves (newest first)
        self._omega: float | None = None  # Aitken relaxation of the last converged solve
        if inertia is not None and beam.spec.mass_per_length is None:
            raise ModelError("inertial relief needs the wing's mass per length", key="structure.mass_per_length_root")

    def with_loads_solver(self, vlm: LoadsSolver) -> ElasticCoupling:
        """The same transfers and structure with another aerodynamic solver on the same lattice (its own
        IQN-ILS memory and Aitken relaxation)."""
        if vlm.lattice is not self.vlm.lattice:
            raise ModelError("a coupling's loads solvers must share one lattice", key="structure.surface")
        other = copy.copy(self)
        other.vlm = vlm
        other._secants, other._omega = [], None
        return other

    #: Most secant pairs an IQN-ILS update uses (newest first).
    MAX_SECANTS = 40

    def _iqn_update(self, u, u_new, r, secants, omega):
        """IQN-ILS: ``u_next = u_structure + W c`` with ``c = argmin ||V c + r||`` over this solve's and the
        kept solves' secant pairs ``(V, W) = (Δr, Δu_structure)``; plain relaxation before any pair exists."""
        pairs = list(secants)
        for kept in self._secants:
            pairs.extend(kept)
        pairs = pairs[: self.MAX_SECANTS]
        if not pairs:
            return u + omega * r
        V = np.stack([p[0] for p in pairs], axis=1)
        W = np.stack([p[1] for p in pairs], axis=1)
        c = np.linalg.lstsq(V, -r.ravel(), rcond=1e-8)[0]
        return (u_new.ravel() + W @ c).reshape(u.shape)

    def corner_displacements(self, u_points) -> np.ndarray:
        """Lattice-corner displacements (n_panels, 4, 3) [m] from point displacements (2, m, 3)."""
        dx = np.zeros_like(self.vlm.lattice.corners_g)
        for i, s in enumerate(self.sides):
            mirror = MIRROR if s == -1 else np.ones(3)
            d = self.displacement_ops[s].apply(u_points[i] * mirror) * mirror
            dx[self.panels[s]] = d.reshape(-1, 4, 3)
        return dx

    def structural_response(self, loads, extra_nodal_loads=None):
        """Point forces from the panel forces of ``loads`` and the beam's answer, per side (the port side's
        answer is the starboard one where its mirrored point forces agree to :data:`MIRROR_LOADS_RTOL`:
        symmetric flight)."""
        out, defl, cons = [], [], {}
        last = None
        for s in self.sides:
            mirror = MIRROR if s == -1 else np.ones(3)
            F = loads.panel_force_g[self.panels[s]] * mirror
            F_pts = self.force_maps[s].apply(F)
            if last is not None and np.max(np.abs(F_pts - last[0])) <= MIRROR_LOADS_RTOL * np.max(np.abs(last[0])):
                d = last[1]
            else:
                d = self.beam.solve_point_forces(F_pts, extra_nodal_loads)
                last = (F_pts, d)
            out.append(d.point_displacements_g * mirror)  # back to actual (unmirrored) coordinates
            defl.append(d)
            if s == +1:
                cons = {"force_sum_aero": F.sum(axis=0).tolist(), "force_sum_struct": F_pts.sum(axis=0).tolist()}
        return np.array(out), defl, cons

    def aero_loads(self, state, controls, V, mach, u):
        """The aerodynamic solve on the lattice deformed by the point displacements ``u`` (2, m, 3) [m]."""
        self.vlm.set_deformation(self.corner_displacements(u) if np.any(u) else None)
        return self.vlm.loads(state, controls, V, mach)

    def iterate(self, state, controls, V, mach, u, extra_nodal_loads=None):
        """One coupling iteration without the update: the aerodynamic solve on the lattice deformed by the
        point displacements ``u`` (2, m, 3) and the structure's answer to its loads (with the inertial
        relief of its load factor when ``inertia`` is given).

        Returns
        -------
        loads : AeroLoads
        u_new : numpy.ndarray (2, m, 3)
            The structure's point displacements [m].
        deflections : list
            The beam deflection of each side.
        conservation : dict
            Force sums on both sides of the force map (starboard).
        """
        loads = self.aero_loads(state, controls, V, mach, u)
        nodal = extra_nodal_loads
        if self.inertia is not None:
            mass, S = self.inertia
            n_load = loads.coefficients[0] * 0.5 * self.vlm.rho * V**2 * S / (mass * 9.80665)
            relief = self.beam.inertial_loads(n_load)
            nodal = relief if nodal is None else nodal + relief
        u_new, defl, cons = self.structural_response(loads, nodal)
        return loads, u_new, defl, cons

    def solve(self, state, controls, V, mach, u0=None, options: CouplingOptions | None = None,
              extra_nodal_loads=None) -> CouplingResult:
        """Run the loop for one flight state (see the module docstring).

        Parameters
        ----------
        state : (5,) alpha, beta [rad], p, q, r [rad/s]
        controls : (n_c,) [rad]
        V : float [m/s]; mach : float
        u0 : (2, m, 3), optional
            Initial point displacements (the last converged deformation); default undeformed.
        extra_nodal_loads : (n, 6), optional
            Further beam loads (inertial relief) [N, N m].

        Raises
        ------
        CouplingError
            When the loop diverges or, unless ``accept_unconverged``, does not converge.
        """
        opts = options or CouplingOptions()
        shape = (len(self.sides), self.n_points, 3)
        u = np.zeros(shape) if u0 is None else np.array(u0, dtype=float).reshape(shape)
        history = []
        C_prev, dmax_prev, r_prev = None, None, None
        method = opts.method
        # Aitken: the relaxation the last solve converged with (the dominant aeroelastic mode, on which
        # plain iteration hardly contracts, is the same from solve to solve), else the given one
        omega = self._omega if method == "aitken" and self._omega is not None else opts.relaxation
        secants: list = []  # IQN-ILS pairs (delta r, delta u_structure) of this solve, newest first
        u_new_prev = None
        r0 = None
        t0 = time.perf_counter()
        reason = "max_iterations"
        for k in range(1, opts.max_iterations + 1):
            loads, u_new, defl, cons = self.iterate(state, controls, V, mach, u, extra_nodal_loads)
            C = loads.coefficients
            r = u_new - u
            res = float(np.linalg.norm(r))
            r0 = res if r0 is None else r0
            dmax = float(max(np.linalg.norm(u_new, axis=-1).max(), 0.0))
            history.append(CouplingIteration(k, C, dmax, res, omega, time.perf_counter() - t0, u.copy()))
            if not np.all(np.isfinite(C)) or not np.isfinite(res) or (r0 > 0 and res > opts.divergence_factor * r0):
                self.vlm.set_deformation(None)
                raise CouplingError(f"FSI loop diverged at coupling iteration {k} (residual {res:.3e}, first "
                                    f"{r0:.3e}); the dynamic pressure may be above divergence", history)
            done_B = C_prev is not None and np.max(np.abs(C - C_prev)) <= opts.tol_coefficients
            done_C = dmax_prev is not None and abs(dmax - dmax_prev) <= opts.tol_displacement \
                and res <= 10 * opts.tol_displacement
            # a given start that the structure already returns (to tol_displacement) is the equilibrium
            done_C = done_C or (k == 1 and u0 is not None and res <= opts.tol_displacement)
            if done_B or done_C:
                reason = "coefficients" if done_B else "displacement"
                u = u_new
                break
            if method == "iqn-ils":
                if r_prev is not None:
                    secants.insert(0, ((r - r_prev).ravel(), (u_new - u_new_prev).ravel()))
                u = self._iqn_update(u, u_new, r, secants, omega)
            else:
                if method == "aitken" and r_prev is not None:
                    dr = (r - r_prev).ravel()
                    denom = float(dr @ dr)
                    if denom > 0:
                        omega = float(np.clip(-omega * (r_prev.ravel() @ dr) / denom, 0.05, 1.5))
                u = u + omega * r
            C_prev, dmax_prev, r_prev, u_new_prev = C, dmax, r, u_new
        if method == "iqn-ils" and secants:
            self._secants.insert(0, secants)
            del self._secants[opts.reuse:]
        if method == "aitken" and reason != "max_iterations":
            self._omega = omega
        converged = reason != "max_iterations"
        if not converged and not opts.accept_unconverged:
            raise CouplingError(f"FSI loop did not converge in {opts.max_iterations} coupling iterations "
                                f"(last residual {history[-1].residual:.3e} m, coefficient change "
                                f"{np.max(np.abs(history[-1].coefficients - history[-2].coefficients)) if len(history) > 1 else np.nan:.3e})",
                                history)
        star = defl[0] if self.sides[0] == +1 else None
        port = defl[self.sides.index(-1)] if -1 in self.sides else None
        return CouplingResult(
            converged=converged, reason=reason, coefficients=np.asarray(history[-1].coefficients),
            iterations=len(history), history=tuple(history), point_displacements_g=u,
            tip_deflection=float(star.tip_deflection) if star is not None else 0.0,
            tip_twist=float(star.tip_twist) if star is not None else 0.0,
            loads=loads, deflection=star, deflection_port=port, force_conservation=cons)
