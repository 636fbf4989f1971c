"""Build the aerodynamic model named in an aircraft file (the one place that knows every provider)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from trimopt.aero.base import aero_function_symbols
from trimopt.aero.linear import LinearAero
from trimopt.aircraft import Aircraft
from trimopt.errors import ModelError

PROVIDERS = ("symbolic", "callback")


@dataclass(frozen=True)
class VLMAeroData:
    """Vortex-lattice model data of an aircraft file.

    Attributes
    ----------
    surfaces : tuple of LiftingSurface
    lattice : Lattice
        The undeflected lattice, built once when the file is loaded.
    control_names : tuple of str
    provider : {"symbolic", "callback"}
        Default route into the trim graph (see :mod:`trimopt.aero.vlm_model`).
    CD0 : float
        Parasite drag of the parts the lattice does not model (fuselage, nacelles, pylons) [-],
        referred to S; added to CD.
    Cm0_body, Cm_alpha_body : float
        Free pitching moment of the bodies the lattice does not model (fuselage Munk moment):
        ``Cm += Cm0_body + Cm_alpha_body · α`` [-], [1/rad].
    rotate_geometry : bool
        Callback provider: rotate deflected panels really (True) or only their normals.
    """

    surfaces: tuple
    lattice: object
    control_names: tuple
    provider: str = "symbolic"
    CD0: float = 0.0
    Cm0_body: float = 0.0
    Cm_alpha_body: float = 0.0
    rotate_geometry: bool = True

    @property
    def has_body_terms(self) -> bool:
        return bool(self.CD0 or self.Cm0_body or self.Cm_alpha_body)


class WithBodyTerms:
    """Adds the unmodelled bodies' drag and pitching moment to a provider's Function.

    ``CD += CD0``, ``Cm += Cm0_body + Cm_alpha_body α``; the Function is named ``<inner>_body``.
    Every other attribute (``loads``, ``lattice``, ``set_deformation`` …) is the wrapped provider's.
    """

    def __init__(self, inner, CD0: float = 0.0, Cm0_body: float = 0.0, Cm_alpha_body: float = 0.0):
        self.inner = inner
        self.CD0 = float(CD0)
        self.Cm0_body = float(Cm0_body)
        self.Cm_alpha_body = float(Cm_alpha_body)
        self.control_names = inner.control_names
        self.expensive = inner.expensive
        self._function = None

    @property
    def n_loads_evaluations(self):
        return getattr(self.inner, "n_loads_evaluations", 0)

    @property
    def last_error(self):
        return getattr(self.inner, "last_error", None)

    def __getattr__(self, name):  # loads(), lattice, set_deformation … of the wrapped provider
        return getattr(self.inner, name)

    def function(self) -> ca.Function:
        if self._function is None:
            state, controls, V, mach = aero_function_symbols(len(self.control_names))
            C = self.inner.function()(state, controls, V, mach)
            dCm = self.Cm0_body + self.Cm_alpha_body * state[0]
            C = C + ca.vertcat(0.0, self.CD0, 0.0, 0.0, dCm, 0.0)
            self._function = ca.Function(f"{self.inner.function().name()}_body", [state, controls, V, mach], [C],
                                         ["state", "controls", "V", "mach"], ["C"])
        return self._function


ROUTES = ("rigid", "partitioned", "partitioned_linear", "rom")


def make_aero_model(aircraft: Aircraft, mach: float = 0.0, rho: float = 1.225, provider: str | None = None,
                    route: str = "rigid", coupling=None, n_modes=None):
    """The :class:`~trimopt.aero.base.AeroModel` for ``aircraft.aero_model``.

    Parameters
    ----------
    aircraft : Aircraft
    mach : float
        Mach number of the case: the symbolic VLM builds its influence matrix there.
    rho : float
        Air density [kg/m^3] (dimensional loads of the callback VLM, for FSI).
    provider : {"symbolic", "callback"}, optional
        VLM route into the trim graph; default the aircraft file's ``aero.vlm.provider``.
    route : {"rigid", "partitioned", "partitioned_linear", "rom"}
        ``"partitioned"``: the elastic surface of ``[structure]`` coupled to the VLM by the FSI loop
        behind a ``casadi.Callback`` (:class:`trimopt.fsi.callback.ElasticVLM`), the lattice really
        deformed; ``"partitioned_linear"``: the same loop on the linear aerodynamics of
        :mod:`trimopt.elastic.linear_vlm`; ``"rom"``: the monolithic reduced-order model on that linear
        aerodynamics (:class:`trimopt.elastic.rom.ReducedOrderAeroelastic`, exact AD Jacobians).
    n_modes : int, optional
        Flexibility modes per side of the ROM (default all).
    coupling : CouplingOptions, optional
        Options of the FSI loop.
    """
    if route not in ROUTES:
        raise ModelError(f"unknown route {route!r}; expected one of {ROUTES}", aircraft.source, "model.route")
    if route != "rigid":
        return _elastic(aircraft, mach, rho, coupling, route, n_modes)
    if aircraft.aero_model == "linear":
        if provider is not None:
            raise ModelError(f"aero_provider {provider!r} applies to vortex-lattice aircraft only", None,
                             "model.aero_provider")
        return LinearAero(aircraft.aero, aircraft.reference)
    if aircraft.aero_model == "vlm":
        from trimopt.aero.vlm_model import CallbackVLM, SymbolicVLM

        data: VLMAeroData = aircraft.aero
        kind = provider or data.provider
        if kind not in PROVIDERS:
            raise ModelError(f"unknown VLM provider {kind!r}; expected one of {PROVIDERS}", aircraft.source,
                             "aero.vlm.provider")
        if kind == "symbolic":
            model = SymbolicVLM(data.lattice, aircraft.reference, mach=mach, control_names=data.control_names,
                                name="aero_vlm")
        else:
            model = CallbackVLM(data.lattice, aircraft.reference, control_names=data.control_names,
                                rotate_geometry=data.rotate_geometry, rho=rho, name="aero_vlm_callback")
        if data.has_body_terms:
            return WithBodyTerms(model, data.CD0, data.Cm0_body, data.Cm_alpha_body)
        return model
    raise ModelError(f"aero model {aircraft.aero_model!r} is not available", aircraft.source, "aero.model")


def _elastic(aircraft: Aircraft, mach: float, rho: float, coupling, route: str, n_modes=None):
    """The elastic loads provider of ``route`` for an aircraft with a ``[structure]`` table."""
    from trimopt.aero.vlm_model import CallbackVLM
    from trimopt.fsi.callback import ElasticVLM
    from trimopt.fsi.coupling import ElasticCoupling
    from trimopt.structure.wing import build_wing_beam

    spec = aircraft.extra.get("structure")
    if aircraft.aero_model != "vlm" or spec is None:
        raise ModelError(f"the {route!r} route needs a vortex-lattice aircraft with a [structure] table",
                         aircraft.source, "structure")
    data: VLMAeroData = aircraft.aero
    surface = next(s for s in data.surfaces if s.name == spec.surface)
    beam = build_wing_beam(spec, surface)
    body = (data.CD0, data.Cm0_body, data.Cm_alpha_body)
    if route == "partitioned":
        loads = CallbackVLM(data.lattice, aircraft.reference, control_names=data.control_names,
                            rotate_geometry=True, rho=rho, name="aero_vlm_elastic")
    else:
        from trimopt.elastic.linear_vlm import LinearVLM

        loads = LinearVLM(data.lattice, aircraft.reference, mach, data.control_names, rho)
    inertia = (aircraft.mass.mass, aircraft.reference.S) if spec.inertial_relief else None
    link = ElasticCoupling(loads, beam, spec.surface, inertia=inertia)
    if route == "rom":
        from trimopt.elastic.rom import ReducedOrderAeroelastic

        return ReducedOrderAeroelastic(loads, link, n_modes=n_modes, body_terms=body,
                                       aircraft_mass=aircraft.mass.mass, inertial_relief=spec.inertial_relief)
    return ElasticVLM(loads, link, coupling, body_terms=body)
