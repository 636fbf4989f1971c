"""trimopt's elastic model of OpenAeroStruct's own CRM wing and tube spar (issue 15, item 4).

The like-for-like half of ``bench_elastic.py``: the OAS analysis defines the model, trimopt analyses the
same one. Inputs are taken from the OAS problem as arrays (nothing else of OAS is used):

* the jig aerodynamic mesh ``wing.mesh`` (nx, ny, 3) after OAS's geometry group (CRM planform, twist from
  ``twist_cp``), OAS order: tip (y = -b/2) to root (y = 0);
* the tube FEM: nodes ``wing.nodes`` (ny, 3) at ``fem_origin`` of the chord, per element outer radius
  ``wing.radius`` and wall thickness ``wing.thickness`` (ny - 1,), and the surface's E, G.

trimopt side (pure trimopt objects, built in :func:`build_model`):

* a mirrored :class:`~trimopt.aero.geometry.LiftingSurface` with one :class:`~trimopt.aero.geometry.Section`
  per OAS mesh station (leading edge, chord, twist of the jig mesh), ``n_span = ny - 1`` strips and
  ``n_chord = nx - 1`` cosine-spaced panels per side; the lattice's corners are then set to the OAS mesh
  points themselves (the surface's own strip distribution is cosine in the projected leading-edge arc
  length, OAS's cosine in y: they differ by up to :func:`mesh_offset`), so both codes solve the same lattice;
* a :class:`~trimopt.structure.beam.BeamSpec` on OAS's FEM nodes, per element ``EI = E I``, ``GJ = G J``,
  ``EA = E A`` of the thin-walled tube (``I = pi (r_o^4 - r_i^4) / 4``, ``J = 2 I``, ``A = pi (r_o^2 - r_i^2)``,
  ``r_i = r_o - t``, as OAS's ``SectionPropertiesTube``), root clamped; at every node rib points at the
  leading edge, the node and the trailing edge of its mesh station (rigid links);
* loads and deformation through :class:`~trimopt.fsi.coupling.ElasticCoupling` (rib-split forces, volume
  spline), the aerodynamics either :class:`~trimopt.elastic.linear_vlm.LinearVLM` inside the monolithic
  :class:`~trimopt.elastic.rom.ReducedOrderAeroelastic` (all flexibility modes: exact) or the partitioned loop
  on :class:`~trimopt.aero.vlm_model.CallbackVLM` (the lattice really deformed, as OAS deforms its mesh).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from trimopt.aero.geometry import LiftingSurface, Section
from trimopt.aero.lattice import build_lattice
from trimopt.aero.vlm_model import CallbackVLM
from trimopt.aircraft import Reference
from trimopt.elastic.linear_vlm import LinearVLM
from trimopt.elastic.rom import ReducedOrderAeroelastic
from trimopt.fsi.coupling import ElasticCoupling
from trimopt.fsi.iteration import CouplingOptions
from trimopt.structure.beam import BeamModel, BeamSpec

_REFLECT_Y = np.array([1.0, -1.0, 1.0])


@dataclass(frozen=True)
class OASWing:
    """The arrays of an OAS tube-spar wing (SI), already mirrored to the starboard side, root first.

    Attributes
    ----------
    mesh_g : (nx, ny, 3)
        Jig aerodynamic mesh [m], geometry axes (x aft, y starboard, z up), ``mesh_g[0]`` the leading edge.
    nodes_g : (ny, 3)
        FEM nodes [m].
    radius, thickness : (ny - 1,)
        Tube outer radius and wall thickness per element [m].
    E, G : float
        Young's and shear modulus [Pa].
    """

    mesh_g: np.ndarray
    nodes_g: np.ndarray
    radius: np.ndarray
    thickness: np.ndarray
    E: float
    G: float

    @classmethod
    def from_oas(cls, prob, surface: dict, name: str = "wing") -> OASWing:
        """Read the arrays from a set-up (and run) OAS problem; OAS's y <= 0 half mirrored, root first."""
        mesh = np.asarray(prob.get_val(f"{name}.mesh"), float)[:, ::-1] * _REFLECT_Y
        nodes = np.asarray(prob.get_val(f"{name}.nodes"), float)[::-1] * _REFLECT_Y
        radius = np.asarray(prob.get_val(f"{name}.radius"), float).ravel()[::-1]
        thickness = np.asarray(prob.get_val(f"{name}.thickness"), float).ravel()[::-1]
        return cls(mesh, nodes, radius, thickness, float(surface["E"]), float(surface["G"]))

    def section_properties(self):
        """``(A, I, J)`` per element [m^2, m^4, m^4] of the thin-walled tube (OAS's formulae)."""
        r2, r1 = self.radius, self.radius - self.thickness
        A = math.pi * (r2**2 - r1**2)
        Iy = math.pi * (r2**4 - r1**4) / 4.0
        return A, Iy, 2.0 * Iy


def wind_frame(wing: OASWing, alpha: float, pg_beta: float = 1.0) -> OASWing:
    """The wing pitched nose-up by ``alpha`` [rad] (to fly it at zero incidence: trailing legs along the free
    stream, as OAS's), with y and z then scaled by ``pg_beta``: OAS's Prandtl-Glauert domain for
    ``pg_beta = sqrt(1 - M^2)`` (its lift is the incompressible one times ``pg_beta**-3``). Diagnosis only."""
    ca, sa = math.cos(alpha), math.sin(alpha)

    def tf(p):
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        return np.stack([x * ca + z * sa, pg_beta * y, pg_beta * (z * ca - x * sa)], axis=-1)

    return replace(wing, mesh_g=tf(wing.mesh_g), nodes_g=tf(wing.nodes_g))


def crm_surface(wing: OASWing, name: str = "wing") -> LiftingSurface:
    """Mirrored lifting surface with one section per mesh station (leading edge, chord, twist of the mesh)."""
    le, te = wing.mesh_g[0], wing.mesh_g[-1]
    d = te - le
    chord = np.linalg.norm(d[:, [0, 2]], axis=1)
    twist = np.arctan2(-d[:, 2], d[:, 0])  # nose-up positive: the leading edge above the trailing edge
    sections = [Section(le=le[k], chord=float(chord[k]), twist=float(twist[k])) for k in range(le.shape[0])]
    nx, ny = wing.mesh_g.shape[:2]
    return LiftingSurface(name, sections, mirror=True, n_chord=nx - 1, n_span=ny - 1, chord_spacing="cosine",
                          span_spacing="cosine")


def _mesh_corners(mesh_g):
    """Starboard panel corners (ns, nc, 4, 3) ``[LE_a, LE_b, TE_b, TE_a]`` of a root-first mesh (nx, ny, 3)."""
    M = np.transpose(mesh_g, (1, 0, 2))  # (ny, nx, 3): span station, chord station
    return np.stack([M[:-1, :-1], M[1:, :-1], M[1:, 1:], M[:-1, 1:]], axis=2)


def crm_lattice(wing: OASWing, surface: LiftingSurface):
    """The surface's lattice with its corners set to the OAS mesh points (same strips and panels).

    Returns
    -------
    lattice : Lattice
    offset : float
        Largest distance [m] between a corner of the surface's own lattice and the OAS mesh point.
    """
    lat = build_lattice([surface])
    half = _mesh_corners(wing.mesh_g)
    port = (half[:, :, [1, 0, 3, 2], :] * _REFLECT_Y)[::-1]  # as build_lattice mirrors a half
    corners = np.concatenate([port.reshape(-1, 4, 3), half.reshape(-1, 4, 3)])
    offset = float(np.max(np.linalg.norm(corners - lat.corners_g, axis=-1)))
    return replace(lat, corners_g=corners), offset


def crm_beam(wing: OASWing) -> BeamModel:
    """Clamped beam on OAS's FEM nodes with the tube's EI, GJ, EA; rib points LE, node, TE per node."""
    A, Iy, J = wing.section_properties()
    n = wing.nodes_g.shape[0]
    le, te = wing.mesh_g[0], wing.mesh_g[-1]
    offsets = np.stack([le - wing.nodes_g, np.zeros_like(le), te - wing.nodes_g], axis=1)  # (n, 3, 3)
    spec = BeamSpec(nodes_g=wing.nodes_g, EI_flap=wing.E * Iy, EI_lag=wing.E * Iy, GJ=wing.G * J, EA=wing.E * A,
                    point_nodes=np.repeat(np.arange(n), 3), point_offsets_g=offsets.reshape(-1, 3),
                    source="OpenAeroStruct tube")
    return BeamModel(spec)


def reference(lattice, wing: OASWing) -> Reference:
    """Projected area of both halves, span, mean chord; moment reference at the root leading edge."""
    S = float(lattice.area.sum())
    b = 2.0 * float(wing.mesh_g[0, -1, 1])
    return Reference(S=S, cbar=S / b, b=b, point_g=wing.mesh_g[0, 0].copy())


def exact_modes(beam: BeamModel) -> int:
    """Flexibility modes per side that make the ROM exact: ``6 (n - 1)``, a bound on the rank of ``C = B K^-1 A``.

    ``C`` is 3 m x 3 m with ``m = 3 n`` rib points but factors through the 6 (n - 1) free beam DoF, so its
    other eigenvalues are round-off (for collinear rib points the rank is 5 (n - 1): the rotation about the
    chord line moves none of them; the OAS CRM wing: 300 of 549 eigenvalues above 1e-14 of the largest).
    """
    return 6 * (beam.n_nodes - 1)


@dataclass
class TrimoptCRM:
    """A built trimopt model of the OAS wing (one route) and its set-up time."""

    route: str
    lattice: object
    beam: BeamModel
    coupling: ElasticCoupling
    rom: ReducedOrderAeroelastic | None
    mesh_offset: float
    setup_time: float


def build_model(wing: OASWing, mach: float, rho: float, route: str = "rom", n_modes: int | None = None
                ) -> TrimoptCRM:
    """Build the trimopt model of ``wing`` on ``route`` (``"rom"`` or ``"partitioned"``); timed.

    ``"rom"``: LinearVLM at ``mach`` + ReducedOrderAeroelastic with ``n_modes`` flexibility modes per side
    (default :func:`exact_modes`: the rank of the point flexibility, exact), its CasADi Function built;
    ``"partitioned"``: CallbackVLM (lattice deformed every coupling iteration) in the ElasticCoupling loop;
    ``"partitioned_linear"``: the same loop on the LinearVLM (the ROM's aerodynamics, solved iteratively).
    """
    t0 = time.perf_counter()
    surface = crm_surface(wing)
    lattice, offset = crm_lattice(wing, surface)
    ref = reference(lattice, wing)
    beam = crm_beam(wing)
    rom = None
    if route == "rom":
        loads = LinearVLM(lattice, ref, mach, (), rho)
        coupling = ElasticCoupling(loads, beam, surface.name)
        rom = ReducedOrderAeroelastic(loads, coupling, n_modes=exact_modes(beam) if n_modes is None else n_modes)
        rom.function()
    elif route in ("partitioned", "partitioned_linear"):
        loads = CallbackVLM(lattice, ref, control_names=(), rotate_geometry=True, rho=rho) \
            if route == "partitioned" else LinearVLM(lattice, ref, mach, (), rho)
        coupling = ElasticCoupling(loads, beam, surface.name)
    else:
        raise ValueError(f"unknown route {route!r}")
    return TrimoptCRM(route, lattice, beam, coupling, rom, offset, time.perf_counter() - t0)


def analyse(model: TrimoptCRM, alpha: float, V: float, mach: float,
            options: CouplingOptions | None = None) -> dict:
    """One elastic analysis at fixed ``alpha`` [rad]: lift [N], tip deflection [m] and twist [rad], time.

    The tip deflection is the z displacement of the tip beam node (OAS: ``disp[0, 2]``).
    """
    state = np.array([alpha, 0.0, 0.0, 0.0, 0.0])
    ref = model.coupling.vlm.reference
    q = 0.5 * model.coupling.vlm.rho * V**2
    t0 = time.perf_counter()
    if model.rom is not None:
        C = np.asarray(model.rom.function()(state, np.zeros(0), V, mach)).ravel()
        u = model.rom.deformation(state, np.zeros(0), V, mach)[model.coupling.sides.index(1)]
        elapsed = time.perf_counter() - t0  # both evaluations: the coefficients and the deformation
        tip_node = u[3 * (model.beam.n_nodes - 1) + 1]  # the rib point on the node
        tip, iterations = float(tip_node[2]), 1
        twist = math.nan
    else:
        res = model.coupling.solve(state, np.zeros(0), V, mach, options=options)
        elapsed = time.perf_counter() - t0
        C, tip, twist, iterations = res.coefficients, res.tip_deflection, res.tip_twist, res.iterations
    return {"lift": float(C[0]) * q * ref.S, "CL": float(C[0]), "tip": tip, "tip_twist": twist,
            "iterations": iterations, "run": elapsed}
