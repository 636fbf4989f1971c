"""The elastic routes of a case: the ``[structure]`` wing coupled to the lattice.

:func:`elastic_model` builds the partitioned FSI loop behind a ``casadi.Callback``, the same loop on
linear aerodynamics, or the monolithic reduced-order model. :mod:`trimopt.case.providers` names it
in its route table and imports it only for an elastic case, so that a rigid trim does not load the
loop, the beam (``scipy.sparse``) or the reduced-order model.
"""

from __future__ import annotations

from trimopt.aero.base import AeroModelBase
from trimopt.aero.vlm_data import VLMAeroData
from trimopt.aero.vlm_model import CallbackVLM
from trimopt.aircraft import Aircraft
from trimopt.elastic.linear_vlm import LinearStandIn, LinearVLM
from trimopt.elastic.rom import SURROGATE_MODES, ReducedOrderAeroelastic
from trimopt.errors import ModelError
from trimopt.fsi.callback import ElasticVLM
from trimopt.fsi.coupling import ElasticCoupling
from trimopt.fsi.iteration import CouplingOptions
from trimopt.structure.wing import build_wing_beam


def elastic_model(aircraft: Aircraft, mach: float, rho: float, coupling: CouplingOptions | None, route: str,
                  n_modes: int | None = None, surrogate: bool = False) -> AeroModelBase:
    """The elastic loads provider of ``route`` for an aircraft with a ``[structure]`` table.

    Parameters
    ----------
    aircraft : Aircraft
        A vortex-lattice aircraft with ``extra["structure"]``.
    mach : float
        Mach number of the linear aerodynamics (``partitioned_linear``, ``rom``).
    rho : float
        Air density [kg/m^3] (dimensional loads of the FSI loop).
    coupling : CouplingOptions or None
        Options of the FSI loop (default options when None).
    route : {"partitioned", "partitioned_linear", "rom"}
        See :func:`trimopt.case.providers.make_aero_model`.
    n_modes : int, optional
        Flexibility modes per side of the ROM (default all).
    surrogate : bool
        The ROM as a Jacobian surrogate: that default capped at :data:`~trimopt.elastic.rom.SURROGATE_MODES`.

    Raises
    ------
    ModelError
        The aircraft has no ``[structure]`` table or no vortex-lattice model (key ``structure``).
    """
    spec = aircraft.extra.get("structure")
    if aircraft.aero_model != "vlm" or spec is None:
        raise ModelError(f"the {route!r} route needs a vortex-lattice aircraft with a [structure] table",
                         aircraft.source, "structure")
    data: VLMAeroData = aircraft.aero
    surface = next(s for s in data.surfaces if s.name == spec.surface)
    beam = build_wing_beam(spec, surface)
    loads: CallbackVLM | LinearVLM
    if route == "partitioned":
        loads = CallbackVLM(data.lattice, aircraft.reference, control_names=data.control_names,
                            rotate_geometry=True, rho=rho, name="aero_vlm_elastic")
    else:
        loads = LinearVLM(data.lattice, aircraft.reference, mach, data.control_names, rho)
    inertia = (aircraft.mass.mass, aircraft.reference.S) if spec.inertial_relief else None
    link = ElasticCoupling(loads, beam, spec.surface, inertia=inertia)
    if route == "rom":
        return ReducedOrderAeroelastic(loads, link, n_modes=n_modes, body_terms=data.body_terms,
                                       aircraft_mass=aircraft.mass.mass, inertial_relief=spec.inertial_relief,
                                       max_modes=SURROGATE_MODES if surrogate else None)
    # the simultaneous trim's linear predictor (the same beam and transfers on the fixed influence matrix)
    stand_in = LinearStandIn(link, aircraft.reference, tuple(data.control_names), rho) \
        if route == "partitioned" else None
    return ElasticVLM(loads, link, coupling, body_terms=data.body_terms, linear_stand_in=stand_in)


__all__ = ["elastic_model"]
