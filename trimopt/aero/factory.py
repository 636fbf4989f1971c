"""Build the aerodynamic model named in an aircraft file (one place that knows every provider)."""

from __future__ import annotations

from trimopt.aero.linear import LinearAero
from trimopt.aircraft import Aircraft
from trimopt.errors import ModelError


def make_aero_model(aircraft: Aircraft, **options):
    """The :class:`~trimopt.aero.base.AeroModel` for ``aircraft.aero_model``.

    Parameters
    ----------
    aircraft : Aircraft
    **options
        Provider options (e.g. ``mach`` for the symbolic VLM's fixed influence matrix).
    """
    if aircraft.aero_model == "linear":
        return LinearAero(aircraft.aero, aircraft.reference)
    raise ModelError(f"aero model {aircraft.aero_model!r} is not available", aircraft.source, "aero.model")
