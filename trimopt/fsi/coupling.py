"""The partitioned fluid–structure loop of the paper (§3): the static aeroelastic equilibrium.

One coupling iteration, as in the paper:

1. **CFD** — vortex-lattice solve on the (deformed) lattice;
2. **CFD → CSM** — panel forces to the structural points (nearest-neighbour, rib-split variant, which
   conserves force and the torsion moment);
3. **CSM** — beam solve for the point displacements;
4. **CSM → CFD** — volume spline (thin-plate, linear polynomial) of the point displacements to every
   lattice corner of the elastic surface;
5. **stopping criteria** — (A) maximum iterations, (B) the coefficients no longer change, (C) the
   change of the maximum structural displacement is negligible, or the structure returns the deformation
   of the aerodynamic solve to ``tol_displacement`` (the coupling residual, at any iteration: a warm start
   at the equilibrium costs one aerodynamic solve); otherwise **deform** the lattice (under-relaxed,
   Aitken- or IQN-ILS-accelerated) and go back to 1.

The converged coefficients are those of the last aerodynamic solve. The starboard beam carries both
halves: port loads are mirrored (x, −y, z), solved as a second load case and mirrored back.
Divergence (a growing residual) and non-convergence are reported in :class:`CouplingResult` and,
through :class:`~trimopt.errors.CouplingError`, stop a trim cleanly.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from trimopt.errors import ModelError
from trimopt.fsi.deform import inverted_panels  # noqa: F401  (quality check for structured lattices)
from trimopt.fsi.interfaces import AeroLoadsLike, DeflectionLike, LoadsSolver, StructureSolver
from trimopt.fsi.iteration import CouplingOptions, LoopMemory, fixed_point
from trimopt.fsi.transfer import NearestNeighbourForceMap, VolumeSpline
from trimopt.structure.beam import STANDARD_GRAVITY

MIRROR = np.array([1.0, -1.0, 1.0])
#: Mirrored port point forces within this fraction of the starboard ones (their largest entry) are the same
#: load case: the port beam answer is the starboard one (the two sides' panels sum in different orders).
MIRROR_LOADS_RTOL = 1e-12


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


def relief_load_factor(CL, qbar, S, mass):
    """Load factor of inertial relief, ``n = CL q̄ S / (m g)`` [-]: the wing's inertia at the lift of a solve
    (the one definition the loop, the ROM and the shown loads use; numbers or CasADi expressions).

    Parameters
    ----------
    CL : float
        Lift coefficient of the solve.
    qbar : float
        Dynamic pressure [Pa].
    S : float
        Reference area [m^2].
    mass : float
        Aircraft mass [kg].
    """
    return CL * qbar * S / (mass * STANDARD_GRAVITY)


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
        self.memory = LoopMemory()  # what the loop carries from solve to solve
        if inertia is not None and beam.spec.mass_per_length is None:
            raise ModelError("inertial relief needs the wing's mass per length", key="structure.mass_per_length_root")

    def with_loads_solver(self, vlm: LoadsSolver) -> ElasticCoupling:
        """The same transfers and structure with another aerodynamic solver on the same lattice (its own
        IQN-ILS memory and Aitken relaxation)."""
        if vlm.lattice is not self.vlm.lattice:
            raise ModelError("a coupling's loads solvers must share one lattice", key="structure.surface")
        other = copy.copy(self)
        other.vlm = vlm
        other.memory = LoopMemory()
        return other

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
            n_load = relief_load_factor(loads.coefficients[0], 0.5 * self.vlm.rho * V**2, S, mass)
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

        def exchange(u):
            loads, u_new, defl, cons = self.iterate(state, controls, V, mach, u, extra_nodal_loads)
            return loads.coefficients, u_new, (loads, defl, cons)

        loop = fixed_point(exchange, u, opts, self.memory,
                           measure=lambda u_s: float(np.linalg.norm(u_s, axis=-1).max()),
                           on_failure=lambda: self.vlm.set_deformation(None))
        u, history, (loads, defl, cons) = loop.u, loop.history, loop.last
        star = defl[0] if self.sides[0] == +1 else None
        port = defl[self.sides.index(-1)] if -1 in self.sides else None
        return CouplingResult(
            converged=loop.converged, reason=loop.reason, coefficients=np.asarray(history[-1].coefficients),
            iterations=len(history), history=tuple(history), point_displacements_g=u,
            tip_deflection=float(star.tip_deflection) if star is not None else 0.0,
            tip_twist=float(star.tip_twist) if star is not None else 0.0,
            loads=loads, deflection=star, deflection_port=port, force_conservation=cons)
