"""Flight conditions and named trim-condition presets.

A :class:`FlightCondition` fixes the environment (altitude → ISA density and speed of sound, gravity)
and the air speed. A *preset* (:func:`preset`) fills the trim inputs, targets and initial guess of a
standard trimmed state; every entry can still be overridden by the case file or the caller.

Presets
-------
``cruise``        z̃ = [α, η, Θ, T], ỹ = [u̇, ẇ, q̇, γ] = [0, 0, 0, γ̂] (γ̂ = 0, the paper's 4×4 case)
``climb``         as cruise with the prescribed flight-path angle γ̂ > 0 (or a rate of climb)
``descent``       as cruise with γ̂ < 0 (or a negative rate of climb)
``acceleration``  z̃ = [α, η, Θ, T], ỹ = [V̇, α̇, q̇, γ] = [a, 0, 0, γ̂] (constant acceleration along the path)
``simplified``    z̃ = [α, η], ỹ = [CL, Cm] = [ĈL, 0] (the paper's eqs. 3–4, L = G and M = 0;
                  ĈL = m g cos γ̂ / (q̄ S) unless given)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trimopt import atmosphere
from trimopt.errors import ModelError


@dataclass(frozen=True)
class FlightCondition:
    """Atmosphere and air speed of a trim.

    Attributes
    ----------
    altitude : float
        Geopotential altitude [m] (ISA, 0 to 20 km).
    V : float
        True air speed [m/s].
    rho : float
        Air density [kg/m^3].
    a : float
        Speed of sound [m/s].
    g : float
        Gravitational acceleration [m/s^2].
    """

    altitude: float
    V: float
    rho: float
    a: float
    g: float = atmosphere.G0

    @classmethod
    def from_mach(cls, mach: float, altitude: float, g: float = atmosphere.G0) -> "FlightCondition":
        """Condition at Mach ``mach`` [-] and ISA altitude ``altitude`` [m]."""
        if not (math.isfinite(mach) and mach > 0):
            raise ModelError(f"Mach number must be positive, got {mach!r}", key="condition.mach")
        state = atmosphere.isa(altitude)
        return cls(altitude, mach * state.speed_of_sound, state.density, state.speed_of_sound, g)

    @classmethod
    def from_speed(cls, V: float, altitude: float, g: float = atmosphere.G0) -> "FlightCondition":
        """Condition at true air speed ``V`` [m/s] and ISA altitude ``altitude`` [m]."""
        if not (math.isfinite(V) and V > 0):
            raise ModelError(f"air speed must be positive, got {V!r}", key="condition.V")
        state = atmosphere.isa(altitude)
        return cls(altitude, V, state.density, state.speed_of_sound, g)

    @property
    def mach(self) -> float:
        """Mach number [-]."""
        return self.V / self.a

    @property
    def qbar(self) -> float:
        """Dynamic pressure [Pa]."""
        return 0.5 * self.rho * self.V**2

    def env(self) -> np.ndarray:
        """The environment vector ``(rho, a, g)`` of the flight Functions."""
        return np.array([self.rho, self.a, self.g], dtype=float)


@dataclass(frozen=True)
class TrimSpec:
    """What a preset fills in: trim inputs, targets and initial values (SI, radians)."""

    inputs: tuple[str, ...]
    targets: dict
    initial: dict
    fixed: dict


PRESETS = ("cruise", "climb", "descent", "acceleration", "simplified")


def pitch_control(control_names) -> str:
    """The longitudinal trim control: ``eta`` (all-moving tail) if present, else ``elevator``."""
    for name in ("eta", "elevator"):
        if name in control_names:
            return name
    raise ModelError(
        f"no pitch control ('eta' or 'elevator') among the aircraft's controls {list(control_names)}",
        key="aero.controls",
    )


def flight_path_angle(condition: FlightCondition, gamma=None, rate_of_climb=None) -> float:
    """γ̂ [rad] from an angle [rad] or a rate of climb [m/s] (``sin γ = RC / V``)."""
    if gamma is not None and rate_of_climb is not None:
        raise ModelError("give either gamma or rate_of_climb, not both", key="condition")
    if rate_of_climb is not None:
        ratio = rate_of_climb / condition.V
        if abs(ratio) >= 1:
            raise ModelError(
                f"rate of climb {rate_of_climb} m/s is not below the air speed {condition.V:.1f} m/s",
                key="condition.rate_of_climb",
            )
        return math.asin(ratio)
    return 0.0 if gamma is None else float(gamma)


def preset(
    name: str,
    model,
    condition: FlightCondition,
    gamma=None,
    rate_of_climb=None,
    acceleration: float = 0.0,
    CL=None,
) -> TrimSpec:
    """Fill a :class:`TrimSpec` for a named trimmed state.

    Parameters
    ----------
    name : str
        One of :data:`PRESETS`.
    model : FlightModel
        Supplies the aircraft (mass, reference area, thrust limit) and the control names.
    condition : FlightCondition
    gamma : float, optional
        Flight-path angle [rad]; ``climb``/``descent`` require it or ``rate_of_climb`` [m/s].
    acceleration : float
        Acceleration along the flight path [m/s^2] for ``acceleration``.
    CL : float, optional
        Lift-coefficient target for ``simplified`` (default: weight balance).
    """
    if name not in PRESETS:
        raise ModelError(f"unknown condition type {name!r}; expected one of {PRESETS}", key="condition.type")
    ac = model.aircraft
    eta = pitch_control(model.control_names)
    gam = flight_path_angle(condition, gamma, rate_of_climb)
    if name == "climb" and gam <= 0:
        raise ModelError(f"a climb needs gamma > 0 or a positive rate of climb (got {gam!r} rad)", key="condition")
    if name == "descent" and gam >= 0:
        raise ModelError(f"a descent needs gamma < 0 or a negative rate of climb (got {gam!r} rad)", key="condition")
    weight = ac.mass.mass * condition.g
    CW = weight / (condition.qbar * ac.reference.S)
    alpha0 = 0.03
    thrust0 = min(weight * (0.06 + max(gam, 0.0)), 0.9 * ac.max_thrust(condition.rho)) if ac.engines else 0.0
    fixed = {"V": condition.V}
    if name == "simplified":
        target_CL = CW * math.cos(gam) if CL is None else float(CL)
        return TrimSpec(("alpha", eta), {"CL": target_CL, "Cm": 0.0}, {"alpha": alpha0, eta: 0.0}, fixed)
    inputs = ("alpha", eta, "theta", "thrust")
    initial = {"alpha": alpha0, eta: 0.0, "theta": alpha0 + gam, "thrust": thrust0}
    if name == "acceleration":
        targets = {"Vdot": float(acceleration), "alphadot": 0.0, "qdot": 0.0, "gamma": gam}
    else:
        targets = {"udot": 0.0, "wdot": 0.0, "qdot": 0.0, "gamma": gam}
    return TrimSpec(inputs, targets, initial, fixed)
