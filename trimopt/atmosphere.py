"""International Standard Atmosphere (ISA, U.S. Standard Atmosphere 1976), 0 to 20 km.

Two layers: the troposphere (lapse rate -6.5 K/km up to 11 km) and the isothermal lower
stratosphere (216.65 K, 11 to 20 km). Geopotential altitude is used throughout (the difference to
geometric altitude is below 0.2 % at 10 km). Every function accepts floats, NumPy arrays or CasADi
symbols; numeric input outside [0, 20 000] m raises :class:`~trimopt.errors.ModelError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from trimopt.errors import ModelError
from trimopt.frames import is_symbolic

#: Sea-level temperature [K], pressure [Pa], density [kg/m^3].
T0, P0, RHO0 = 288.15, 101_325.0, 1.225
#: Specific gas constant of air [J/(kg K)], ratio of specific heats [-].
R_AIR, GAMMA_AIR = 287.05287, 1.4
#: Standard gravity [m/s^2].
G0 = 9.80665
#: Troposphere lapse rate [K/m] and tropopause altitude [m].
LAPSE, H_TROPOPAUSE = -0.0065, 11_000.0
#: Top of the validity range [m].
H_MAX = 20_000.0

_T11 = T0 + LAPSE * H_TROPOPAUSE  # 216.65 K
_P11 = P0 * (_T11 / T0) ** (-G0 / (LAPSE * R_AIR))  # 22 632 Pa


def _check_range(h):
    if is_symbolic(h):
        return
    h_arr = np.asarray(h, dtype=float)
    if not np.all(np.isfinite(h_arr)) or np.any(h_arr < 0.0) or np.any(h_arr > H_MAX):
        raise ModelError(
            f"altitude {h!r} m outside the ISA range 0 to {H_MAX:.0f} m (troposphere and "
            "lower stratosphere)",
            key="altitude",
        )


def temperature(h):
    """Static temperature [K] at geopotential altitude ``h`` [m]."""
    _check_range(h)
    if is_symbolic(h):
        return ca.if_else(h <= H_TROPOPAUSE, T0 + LAPSE * h, _T11)
    return np.where(np.asarray(h) <= H_TROPOPAUSE, T0 + LAPSE * np.asarray(h, float), _T11)[()]


def pressure(h):
    """Static pressure [Pa] at geopotential altitude ``h`` [m]."""
    _check_range(h)
    expo = -G0 / (LAPSE * R_AIR)
    if is_symbolic(h):
        tropo = P0 * ((T0 + LAPSE * h) / T0) ** expo
        strato = _P11 * ca.exp(-G0 * (h - H_TROPOPAUSE) / (R_AIR * _T11))
        return ca.if_else(h <= H_TROPOPAUSE, tropo, strato)
    h = np.asarray(h, dtype=float)
    tropo = P0 * ((T0 + LAPSE * np.minimum(h, H_TROPOPAUSE)) / T0) ** expo
    strato = _P11 * np.exp(-G0 * (h - H_TROPOPAUSE) / (R_AIR * _T11))
    return np.where(h <= H_TROPOPAUSE, tropo, strato)[()]


def density(h):
    """Air density [kg/m^3] at geopotential altitude ``h`` [m] (ideal gas)."""
    return pressure(h) / (R_AIR * temperature(h))


def speed_of_sound(h):
    """Speed of sound [m/s] at geopotential altitude ``h`` [m]."""
    T = temperature(h)
    return ca.sqrt(GAMMA_AIR * R_AIR * T) if is_symbolic(T) else np.sqrt(GAMMA_AIR * R_AIR * T)


@dataclass(frozen=True)
class AtmosphereState:
    """Numeric ISA state at one altitude.

    Attributes
    ----------
    altitude : float  [m]
    temperature : float  [K]
    pressure : float  [Pa]
    density : float  [kg/m^3]
    speed_of_sound : float  [m/s]
    """

    altitude: float
    temperature: float
    pressure: float
    density: float
    speed_of_sound: float


def isa(h: float) -> AtmosphereState:
    """All ISA quantities at one numeric altitude ``h`` [m] (temperature and pressure evaluated, and the
    altitude checked, once; density and speed of sound from them as :func:`density` and
    :func:`speed_of_sound` compute them)."""
    T, p = temperature(h), pressure(h)
    return AtmosphereState(
        altitude=float(h),
        temperature=float(T),
        pressure=float(p),
        density=float(p / (R_AIR * T)),
        speed_of_sound=float(np.sqrt(GAMMA_AIR * R_AIR * T)),
    )
