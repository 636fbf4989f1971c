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
``pullup``        symmetric pull-up at load factor n: q = g (n − cos γ̂) / V fixed, steady accelerations
``turn``          steady level turn at bank φ (6-DoF): n = 1/cos φ, ψ̇ = g tan φ / V, body rates trimmed
``sideslip``      steady sideslip at β (6-DoF): bank, aileron and rudder trimmed
``engine_out``    one (or more) engines out (6-DoF): sideslip, aileron and rudder trimmed at a bank φ
``roll``          steady roll about the flight path (6-DoF) at a stability-axis roll rate p̂_s (or p̂_s b / 2V),
                  wings level, load factor n: aileron, rudder, pitch control, α, β, Θ, T, p, q, r trimmed
``abrupt_roll``   the first instant of an abrupt aileron deflection (6-DoF) from symmetric flight at load factor
                  n: the symmetric trim with the aileron moved (β = p = r = 0, rudder 0); ṗ, ṙ, v̇ are the result
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trimopt import atmosphere
from trimopt.errors import ModelError


def _isa(altitude):
    """The ISA state at ``altitude``; an altitude outside the model's range names ``condition.altitude``."""
    try:
        return atmosphere.isa(altitude)
    except ModelError as err:
        raise ModelError(err.detail, err.file, "condition.altitude") from err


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
    def from_mach(cls, mach: float, altitude: float, g: float = atmosphere.G0) -> FlightCondition:
        """Condition at Mach ``mach`` [-] and ISA altitude ``altitude`` [m]."""
        if not (math.isfinite(mach) and mach > 0):
            raise ModelError(f"Mach number must be positive, got {mach!r}", key="condition.mach")
        state = _isa(altitude)
        return cls(altitude, mach * state.speed_of_sound, state.density, state.speed_of_sound, g)

    @classmethod
    def from_speed(cls, V: float, altitude: float, g: float = atmosphere.G0) -> FlightCondition:
        """Condition at true air speed ``V`` [m/s] and ISA altitude ``altitude`` [m]."""
        if not (math.isfinite(V) and V > 0):
            raise ModelError(f"air speed must be positive, got {V!r}", key="condition.V")
        state = _isa(altitude)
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


PRESETS = ("cruise", "climb", "descent", "acceleration", "simplified", "pullup", "turn", "sideslip",
           "engine_out", "roll", "abrupt_roll")


_PATH = {"gamma", "rate_of_climb"}
#: The condition arguments each preset uses (others are an error, not silently ignored).
PRESET_ARGUMENTS = {
    "cruise": _PATH, "climb": _PATH, "descent": _PATH,
    "acceleration": _PATH | {"acceleration"},
    "simplified": _PATH | {"CL"},
    "pullup": _PATH | {"load_factor"},
    "turn": _PATH | {"phi"},
    "sideslip": _PATH | {"beta"},
    "engine_out": _PATH | {"phi"},
    "roll": _PATH | {"load_factor", "roll_rate", "pb_2V"},
    "abrupt_roll": _PATH | {"load_factor", "aileron"},
}


def pitch_control(control_names) -> str:
    """The longitudinal trim control: ``eta`` (all-moving tail) if present, else ``elevator``."""
    for name in ("eta", "elevator"):
        if name in control_names:
            return name
    raise ModelError(
        f"no pitch control ('eta' or 'elevator') among the aircraft's controls {list(control_names)}",
        key="aero.controls",
    )


def _lateral_controls(model, kind):
    missing = [c for c in ("aileron", "rudder") if c not in model.control_names]
    if model.dof != 6 or missing:
        raise ModelError(f"condition '{kind}' needs the 6-DoF model with aileron and rudder controls "
                         f"(dof = {model.dof}, missing {missing})", key="condition.type")
    return ["aileron", "rudder"]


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


#: What a ``climb`` / ``descent`` needs of its flight path.
PATH_SIGN_NEEDS = {"climb": "gamma > 0 or a positive rate of climb",
                   "descent": "gamma < 0 or a negative rate of climb"}


def path_sign_error(name: str, gamma=None, rate_of_climb=None) -> ModelError:
    """The error of a ``climb`` / ``descent`` whose γ̂ has the wrong sign, naming the argument given
    (``condition.gamma`` [rad] or ``condition.rate_of_climb`` [m/s]) or, given neither, ``condition.type``.
    (The case-file reader quotes the value as the file writes it, degrees for ``gamma_deg``.)"""
    need = PATH_SIGN_NEEDS[name]
    if rate_of_climb is not None:
        return ModelError(f"a {name} needs {need} (got {rate_of_climb!r} m/s)", key="condition.rate_of_climb")
    if gamma is not None:
        return ModelError(f"a {name} needs {need} (got {gamma!r} rad = {math.degrees(gamma):.6g} deg)",
                          key="condition.gamma")
    return ModelError(f"a {name} needs {need}; neither is given", key="condition.type")


def pullup_pitch_rate(load_factor: float, gamma: float, V: float, g: float) -> float:
    """Pitch rate [rad/s] of a symmetric pull-up at load factor n: ``q = g (n − cos γ) / V``."""
    return g * (load_factor - math.cos(gamma)) / V


def turn_rate(phi: float, V: float, g: float) -> float:
    """Turn rate [rad/s] of a steady level coordinated turn at bank φ: ``ψ̇ = g tan φ / V``."""
    return g * math.tan(phi) / V


def stability_roll_rate(condition: FlightCondition, span: float, roll_rate=None, pb_2V=None) -> float:
    """The stability-axis roll rate p̂_s [rad/s] of a ``roll``: given (``roll_rate`` [rad/s]) or from the
    non-dimensional rate ``pb_2V`` = p̂_s b / (2 V) [-] with the reference span ``span`` = b [m]: exactly one.

    Raises
    ------
    ModelError
        Neither or both given (naming ``condition.roll_rate`` / ``condition.pb_2V``), or not finite.
    """
    if roll_rate is not None and pb_2V is not None:
        raise ModelError("give the roll rate once: either roll_rate (roll_rate_deg in deg/s in a file) or pb_2V, "
                         "not both", key="condition.pb_2V")
    if roll_rate is None and pb_2V is None:
        raise ModelError("a steady roll needs its stability-axis roll rate: roll_rate (roll_rate_deg in deg/s in a "
                         "file) or pb_2V = p b / (2 V)", key="condition.roll_rate")
    key, value = ("condition.roll_rate", roll_rate) if roll_rate is not None else ("condition.pb_2V", pb_2V)
    if not math.isfinite(value):
        raise ModelError(f"the roll rate must be a finite number, got {value!r}", key=key)
    return float(roll_rate) if roll_rate is not None else float(pb_2V) * 2.0 * condition.V / span


def abrupt_aileron(model, aileron=None) -> float:
    """The aileron deflection [rad] of an ``abrupt_roll``: ``aileron`` if given (within the aircraft's stops,
    if it has them), else the upper stop of the aircraft's ``[limits] aileron_deg`` (positive: starboard
    trailing edge down, a roll to port, docs/conventions.md).

    Raises
    ------
    ModelError
        Not given and the aircraft has no aileron limits, not finite, or beyond the stops (``condition.aileron``).
    """
    stops = model.aircraft.control_limits.get("aileron")
    if aileron is None:
        if stops is None:
            raise ModelError("an abrupt roll needs the aileron deflection: aileron (aileron_deg in a file), or "
                             "[limits] aileron_deg in the aircraft file for its stop", key="condition.aileron")
        return float(stops[1])
    if not math.isfinite(aileron):
        raise ModelError(f"the aileron deflection must be a finite number, got {aileron!r}", key="condition.aileron")
    if stops is not None and not stops[0] <= aileron <= stops[1]:
        raise ModelError(f"aileron {math.degrees(aileron):.6g} deg lies beyond the aircraft's stops "
                         f"[{math.degrees(stops[0]):.6g}, {math.degrees(stops[1]):.6g}] deg", key="condition.aileron")
    return float(aileron)


def preset(
    name: str,
    model,
    condition: FlightCondition,
    gamma=None,
    rate_of_climb=None,
    acceleration: float = 0.0,
    CL=None,
    load_factor=None,
    phi=None,
    beta=None,
    roll_rate=None,
    pb_2V=None,
    aileron=None,
) -> TrimSpec:
    """Fill a :class:`TrimSpec` for a named trimmed state.

    Parameters
    ----------
    name : str
        One of :data:`PRESETS`:

        * ``cruise`` / ``climb`` / ``descent``: z̃ = [α, η, Θ, T], ỹ = [u̇, ẇ, q̇, γ] = [0, 0, 0, γ̂];
        * ``acceleration``: ỹ = [V̇, α̇, q̇, γ] = [a, 0, 0, γ̂];
        * ``simplified``: z̃ = [α, η], ỹ = [CL, Cm] = [ĈL, 0] (paper eqs. 3–4);
        * ``pullup``: as cruise with the pitch rate fixed at ``q = g (n − cos γ̂) / V``;
        * ``turn`` (6-DoF): bank φ fixed; z̃ = [α, β, Θ, T, η, ξ, ζ, p, q, r],
          ỹ = [u̇, v̇, ẇ, ṗ, q̇, ṙ, γ, φ̇, Θ̇, ψ̇] = [0 …, γ̂, 0, 0, g tan φ / V];
        * ``sideslip`` (6-DoF): β fixed; z̃ = [α, Θ, T, η, φ, ξ, ζ], ỹ = six accelerations and γ;
        * ``engine_out`` (6-DoF, a model with ``engines_out``): bank φ fixed (default 0);
          z̃ = [α, β, Θ, T, η, ξ, ζ], ỹ = six accelerations and γ.
        * ``roll`` (6-DoF): a steady roll about the flight path at the stability-axis roll rate p̂_s, at the
          instant the wings pass level, normal load factor n (default 1). Fixed φ = 0;
          z̃ = [α, β, Θ, T, η, ξ, ζ, p, q, r],
          ỹ = [u̇, v̇, ẇ, ṗ, q̇, ṙ, γ, nz_s, p_s, r_s] = [0, 0, 0, 0, 0, 0, γ̂, n, p̂_s, 0] (10 × 10), so that
          ``p = p̂_s cos α``, ``r = p̂_s sin α`` (``p_s = p cos α + r sin α``, ``r_s = r cos α − p sin α``).
          With ω̇ = 0 the moment equations ``I ω̇ = M − ω × I ω`` (Ixy = Iyz = 0) read::

              0 = L + (Iy − Iz) q r + Ixz p q            (aileron ξ)
              0 = M + (Iz − Ix) p r + Ixz (r² − p²)      (pitch control η)
              0 = N + (Ix − Iy) p q − Ixz q r            (rudder ζ)

          (the 6-DoF equations keep the full tensor), and the force equations ``v̇_b = F/m + g_b − ω × v_b``::

              0 = X/m − g sin Θ − q w + r v              (thrust T)
              0 = Y/m − r u + p w = Y/m                  (β; at φ = 0, r u = p w on the stability axis)
              0 = Z/m + g cos Θ − p v + q u              (α; with γ: Θ)

          The load factor enters as in ``pullup``, as the normal force: ``nz_s = n`` (lift and the thrust's normal
          part over the weight). Along z_s the centripetal acceleration is ``V (q cos β − p_s sin β)``, so
          ``q = [g (n − cos(Θ − α)) / V + p_s sin β] / cos β``: the pull-up's ``g (n − cos γ̂) / V`` at β = 0, and
          ``p_s tan β`` in level flight at n = 1, where ω is parallel to the velocity (a roll about the flight
          path). A pitch rate fixed at the pull-up's value would leave the roll about the stability axis, whose
          ``ω × v = p_s V sin β z_s`` curves the path (the transport at pb/2V = 0.05 trimmed so with q = 0: β =
          −1.03°, a normal load factor of 1.18 for n = 1).
        * ``abrupt_roll`` (6-DoF): the first instant of an abrupt aileron deflection ξ̂ (``aileron``, or the
          upper stop of the aircraft's aileron limits) from symmetric flight at normal load factor n (default 1):
          the state is that of the symmetric trim, the aileron has moved and nothing else has yet. Fixed φ = 0,
          β = 0, p = r = 0, ζ = 0, ξ = ξ̂; z̃ = [α, Θ, T, η, q], ỹ = [u̇, ẇ, q̇, γ, nz_s] = [0, 0, 0, γ̂, n]
          (5 × 5); the lateral accelerations are the result (outputs ``pdot``, ``rdot``, ``vdot``): with
          ω = (0, q, 0) the gyroscopic term ``ω × I ω`` vanishes (Ixy = Iyz = 0), so
          ``[Ix, −Ixz; −Ixz, Iz] [ṗ, ṙ] = [L, N]``: the aileron's rolling moment and its adverse yaw, coupled by
          the product of inertia, and v̇ = Y/m from its side force.
    model : FlightModel
        Supplies the aircraft (mass, reference area, thrust limit) and the control names.
    condition : FlightCondition
    gamma : float, optional
        Flight-path angle [rad]; ``climb``/``descent`` require it or ``rate_of_climb`` [m/s].
    acceleration : float
        Acceleration along the flight path [m/s^2] for ``acceleration``.
    CL : float, optional
        Lift-coefficient target for ``simplified`` (default: weight balance).
    load_factor : float, optional
        Load factor n [-] for ``pullup`` (required), ``roll`` and ``abrupt_roll`` (default 1).
    phi : float, optional
        Bank angle [rad] for ``turn`` (required) and ``engine_out``.
    beta : float, optional
        Sideslip angle [rad] for ``sideslip`` (required).
    roll_rate, pb_2V : float, optional
        The stability-axis roll rate of a ``roll``: p̂_s [rad/s] (positive starboard wing down) or
        p̂_s b / (2 V) [-]; exactly one (:func:`stability_roll_rate`).
    aileron : float, optional
        Aileron deflection [rad] of an ``abrupt_roll`` (default: the upper stop, :func:`abrupt_aileron`).
    """
    if name not in PRESETS:
        raise ModelError(f"unknown condition type {name!r}; expected one of {PRESETS}", key="condition.type")
    given = {"gamma": gamma, "rate_of_climb": rate_of_climb, "CL": CL, "load_factor": load_factor, "phi": phi,
             "beta": beta, "acceleration": acceleration if acceleration else None, "roll_rate": roll_rate,
             "pb_2V": pb_2V, "aileron": aileron}
    for arg, value in given.items():
        if value is not None and arg not in PRESET_ARGUMENTS[name]:
            raise ModelError(f"'{arg}' does not apply to a '{name}' condition (it takes "
                             f"{sorted(PRESET_ARGUMENTS[name])})", key=f"condition.{arg}")
    ac = model.aircraft
    eta = pitch_control(model.control_names)
    gam = flight_path_angle(condition, gamma, rate_of_climb)
    if (name == "climb" and gam <= 0) or (name == "descent" and gam >= 0):
        raise path_sign_error(name, gamma, rate_of_climb)
    g, V = condition.g, condition.V
    weight = ac.mass.mass * g
    CW = weight / (condition.qbar * ac.reference.S)
    alpha0 = 0.03
    T_max = model.max_thrust(condition.rho)
    thrust0 = min(weight * (0.06 + max(gam, 0.0)), 0.9 * T_max) if ac.engines else 0.0
    fixed = {"V": V}
    steady = {"udot": 0.0, "wdot": 0.0, "qdot": 0.0, "gamma": gam}
    initial = {"alpha": alpha0, eta: 0.0, "theta": alpha0 + gam, "thrust": thrust0}
    longitudinal = ("alpha", eta, "theta", "thrust")
    if name == "simplified":
        target_CL = CW * math.cos(gam) if CL is None else float(CL)
        return TrimSpec(("alpha", eta), {"CL": target_CL, "Cm": 0.0}, {"alpha": alpha0, eta: 0.0}, fixed)
    if name == "acceleration":
        targets = {"Vdot": float(acceleration), "alphadot": 0.0, "qdot": 0.0, "gamma": gam}
        return TrimSpec(longitudinal, targets, initial, fixed)
    if name in ("cruise", "climb", "descent"):
        return TrimSpec(longitudinal, steady, initial, fixed)
    if name == "pullup":
        if load_factor is None or not math.isfinite(load_factor):
            raise ModelError("a pull-up needs load_factor", key="condition.load_factor")
        q = pullup_pitch_rate(float(load_factor), gam, V, g)
        initial["alpha"] = alpha0 * load_factor
        return TrimSpec(longitudinal, steady, initial, {**fixed, "q": q})
    lateral = _lateral_controls(model, name)
    six = {"udot": 0.0, "vdot": 0.0, "wdot": 0.0, "pdot": 0.0, "qdot": 0.0, "rdot": 0.0, "gamma": gam}
    lat_init = {c: 0.0 for c in lateral}
    if name == "turn":
        if phi is None or not abs(phi) < math.pi / 2:
            raise ModelError("a steady turn needs a bank angle |phi| < 90 deg", key="condition.phi")
        psidot = turn_rate(phi, V, g)
        p0, q0, r0 = (-psidot * math.sin(alpha0), psidot * math.sin(phi), psidot * math.cos(phi))
        inputs = ("alpha", "beta", "theta", "thrust", eta, *lateral, "p", "q", "r")
        targets = {**six, "phidot": 0.0, "thetadot": 0.0, "psidot": psidot}
        init = {**initial, "alpha": alpha0 / math.cos(phi), "beta": 0.0, **lat_init, "p": p0, "q": q0, "r": r0}
        return TrimSpec(inputs, targets, init, {**fixed, "phi": float(phi)})
    if name in ("roll", "abrupt_roll"):
        n = 1.0 if load_factor is None else float(load_factor)
        if not math.isfinite(n):
            raise ModelError(f"the load factor must be a finite number, got {load_factor!r}",
                             key="condition.load_factor")
        level = {**fixed, "phi": 0.0}
        init = {**initial, "alpha": alpha0 * n, "theta": alpha0 * n + gam, "beta": 0.0, **lat_init,
                "q": pullup_pitch_rate(n, gam, V, g)}
        if name == "roll":
            p_s = stability_roll_rate(condition, ac.reference.b, roll_rate=roll_rate, pb_2V=pb_2V)
            inputs = ("alpha", "beta", "theta", "thrust", eta, *lateral, "p", "q", "r")
            targets = {**six, "nz_s": n, "p_s": p_s, "r_s": 0.0}
            init.update(p=p_s * math.cos(init["alpha"]), r=p_s * math.sin(init["alpha"]))
            return TrimSpec(inputs, targets, init, level)
        delta = abrupt_aileron(model, aileron)
        inputs = ("alpha", "theta", "thrust", eta, "q")
        targets = {"udot": 0.0, "wdot": 0.0, "qdot": 0.0, "gamma": gam, "nz_s": n}
        symmetric = {k: v for k, v in init.items() if k in inputs}
        still = {c: 0.0 for c in lateral if c != "aileron"}  # the other lateral controls as in symmetric flight
        return TrimSpec(inputs, targets, symmetric,
                        {**level, "beta": 0.0, "p": 0.0, "r": 0.0, **still, "aileron": delta})
    if name == "sideslip":
        if beta is None or not abs(beta) < math.pi / 2:
            raise ModelError("a steady sideslip needs a sideslip angle beta", key="condition.beta")
        inputs = ("alpha", "theta", "thrust", eta, "phi", *lateral)
        return TrimSpec(inputs, six, {**initial, "phi": 0.0, **lat_init}, {**fixed, "beta": float(beta)})
    # engine_out
    if not model.engines_out:
        raise ModelError("condition 'engine_out' needs [model] engines_out = [...]", key="model.engines_out")
    inputs = ("alpha", "beta", "theta", "thrust", eta, *lateral)
    return TrimSpec(inputs, six, {**initial, "beta": 0.0, **lat_init}, {**fixed, "phi": float(phi or 0.0)})
