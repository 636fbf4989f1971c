"""Rigid-body flight mechanics as named CasADi Functions (3-DoF longitudinal and 6-DoF).

The flight model maps an input vector ``x`` (named :attr:`FlightModel.input_names`) and the
environment ``env = (rho, a, g)`` to an output vector ``y`` (named :attr:`FlightModel.output_names`)::

    flight_6dof(x[n_x], env[3]) -> y[n_y]

6-DoF, body axes, Euler angles (Etkin; Stevens & Lewis eqs. 2.5-x)::

    v̇_b = (F_aero + F_thrust) / m + g_b(φ, θ) − ω × v_b
    ω̇   = I⁻¹ (M_cg − ω × I ω)            (full inertia tensor, products included)

Forces: aerodynamic (coefficients from the aero Function, about the moment reference point,
transferred to the CG), thrust of each engine at its position along its direction (so it makes a
moment), and gravity. The 3-DoF longitudinal model solves the same equations with
``β = p = r = φ = 0`` and ``q̇ = M / Iyy``; the two agree exactly on symmetric states when
``Ixy = Iyz = 0``.

Derived outputs: ``gamma`` (flight-path angle), ``chi`` (track), load factors ``nx, ny, nz``
(non-gravitational force over weight, ``nz`` positive up), ``Vdot, alphadot, betadot``, Euler-angle
rates, aerodynamic coefficients, ``L, D`` [N], ``qbar`` [Pa], ``mach``, the weight coefficient
``CW = m g / (qbar S)``, and the paper's simplified equilibrium ``L_minus_W = L − m g`` [N],
``M_aero = M_y`` [N m] (aerodynamic pitching moment about the CG); 6-DoF also the stability-axis roll and yaw
rates ``p_s = p cos α + r sin α``, ``r_s = r cos α − p sin α`` [rad/s] (the body rates about the stability
axes x_s, z_s: :func:`trimopt.frames.dcm_body_to_stability`) and the normal load factor in the plane of
symmetry ``nz_s = nz cos α + nx sin α`` (the non-gravitational force along −z_s over the weight: lift and the
thrust's normal part, ``(L + T sin α) / W`` for thrust along x_b at β = 0).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from trimopt import frames
from trimopt.aero.base import COEFFICIENT_NAMES, STATE_NAMES, AeroModelBase
from trimopt.aircraft import Aircraft
from trimopt.atmosphere import RHO0
from trimopt.errors import ModelError

#: Environment parameter names, in order.
ENV_NAMES: tuple[str, ...] = ("rho", "a", "g")

_STATE_INPUTS_6DOF = ("alpha", "beta", "theta", "phi", "psi", "p", "q", "r", "V", "thrust")
_STATE_INPUTS_3DOF = ("alpha", "theta", "q", "V", "thrust")

_OUTPUTS_6DOF = (
    "udot", "vdot", "wdot", "pdot", "qdot", "rdot",
    "gamma", "chi", "nx", "ny", "nz", "Vdot", "alphadot", "betadot",
    "phidot", "thetadot", "psidot",
    *COEFFICIENT_NAMES,
    "L", "D", "qbar", "mach", "CW", "L_minus_W", "M_aero", "p_s", "r_s", "nz_s",
)  # fmt: skip
_OUTPUTS_3DOF = (
    "udot", "wdot", "qdot", "gamma", "nx", "nz", "Vdot", "alphadot", "thetadot",
    *COEFFICIENT_NAMES,
    "L", "D", "qbar", "mach", "CW", "L_minus_W", "M_aero",
)  # fmt: skip


#: Trim inputs that are angles or angular rates (their file keys may end in ``_deg``).
ANGULAR_STATE_INPUTS = ("alpha", "beta", "theta", "phi", "psi", "p", "q", "r")


#: The body-axis accelerations among the outputs (the 3-DoF model has udot, wdot, qdot of them).
BODY_ACCELERATIONS = ("udot", "vdot", "wdot", "pdot", "qdot", "rdot")
#: Outputs in radians, rad/s or rad/s² (their file keys may end in ``_deg``).
ANGULAR_OUTPUTS = frozenset({"gamma", "chi", "alphadot", "betadot", "phidot", "thetadot", "psidot", "pdot", "qdot",
                             "rdot", "p_s", "r_s"})
_RATES = frozenset({"p", "q", "r", "alphadot", "betadot", "phidot", "thetadot", "psidot", "p_s", "r_s"})
_ACCELERATIONS = frozenset({"pdot", "qdot", "rdot"})


def is_angular(name: str, model: FlightModel) -> bool:
    """True for inputs in radians or rad/s: flight angles, body rates and every control."""
    return name in ANGULAR_STATE_INPUTS or name in model.control_names


def degree_unit(name: str) -> str:
    """Display unit of an angular input or output in degrees: ``deg``, ``deg/s`` (body and Euler
    rates) or ``deg/s^2`` (angular accelerations)."""
    if name in _ACCELERATIONS:
        return "deg/s^2"
    if name in _RATES:
        return "deg/s"
    return "deg"


class FlightModel:
    """Equations of motion of one aircraft with one aerodynamic model.

    Parameters
    ----------
    aircraft : Aircraft
    aero : AeroModelBase
        Any provider of the aero Function contract (:mod:`trimopt.aero.base`), derived from
        :class:`~trimopt.aero.base.AeroModelBase` (its defaults: not expensive, no divergence …).
    dof : {3, 6}
        Longitudinal 3-DoF or full 6-DoF rigid body.
    engines_out : sequence of str, optional
        Names of failed engines (no thrust); the others share the ``thrust`` input.

    Attributes
    ----------
    input_names : tuple of str
        Names of ``x``: flight state, ``V`` [m/s], total ``thrust`` [N], then the controls [rad].
    output_names : tuple of str
        Names of ``y`` (see the module docstring).
    function : casadi.Function
        ``flight_{dof}dof(x, env) -> y``, built once.
    """

    def __init__(self, aircraft: Aircraft, aero: AeroModelBase, dof: int = 6, engines_out=()):
        if dof not in (3, 6):
            raise ModelError(f"dof must be 3 or 6, got {dof!r}", key="model.dof")
        names = [e.name for e in aircraft.engines]
        for name in engines_out:
            if name not in names:
                raise ModelError(f"unknown engine {name!r}; the aircraft has {names}", aircraft.source,
                                 "model.engines_out")
        if engines_out and len(set(engines_out)) == len(names):
            raise ModelError("every engine is out", aircraft.source, "model.engines_out")
        self.engines_out = tuple(engines_out)
        self.aircraft = aircraft
        if not isinstance(aero, AeroModelBase):
            raise ModelError(f"the aerodynamic model must derive from trimopt.aero.base.AeroModelBase, got "
                             f"{type(aero).__name__}", key="aero")
        self.aero = aero
        self.dof = dof
        self.control_names = tuple(aero.control_names)
        states = _STATE_INPUTS_6DOF if dof == 6 else _STATE_INPUTS_3DOF
        clash = set(states) & set(self.control_names)
        if clash:
            raise ModelError(f"control names {sorted(clash)} clash with state names", key="aero.controls")
        self.input_names = states + self.control_names
        self.output_names = _OUTPUTS_6DOF if dof == 6 else _OUTPUTS_3DOF
        self.env_names = ENV_NAMES
        self.expensive = bool(aero.expensive)
        self._equations: ca.Function | None = None
        self.function = self._build()

    # ------------------------------------------------------------------ helpers
    def input_index(self, name: str) -> int:
        """Position of input ``name`` in ``x``."""
        return self.input_names.index(name)

    def output_index(self, name: str) -> int:
        """Position of output ``name`` in ``y``."""
        return self.output_names.index(name)

    def evaluate(self, x, env) -> dict[str, float]:
        """Numeric outputs by name for a full input vector ``x`` (n_x,) and ``env`` (3,)."""
        y = np.asarray(self.function(np.asarray(x, float), np.asarray(env, float))).ravel()
        return dict(zip(self.output_names, y.tolist()))

    def loads_evaluations(self) -> int:
        """Number of expensive loads evaluations made so far by the aero model (0 if symbolic)."""
        return int(self.aero.n_loads_evaluations)

    def engine_shares(self) -> np.ndarray:
        """Fraction of the total ``thrust`` input taken by each engine [-], shape (n_engines,).

        Engines in ``engines_out`` take none; the others share in proportion to their maximum thrust.
        """
        engines = self.aircraft.engines
        alive = np.array([e.name not in self.engines_out for e in engines], dtype=float)
        T = np.array([e.max_thrust for e in engines], dtype=float) * alive
        if T.size == 0:
            return T
        return T / T.sum() if T.sum() > 0 else alive / max(alive.sum(), 1.0)

    def max_thrust(self, rho: float) -> float:
        """Total maximum thrust [N] of the operating engines at density ``rho`` [kg/m^3]."""
        return float(sum(e.max_thrust * (rho / RHO0) ** e.lapse_exponent
                         for e in self.aircraft.engines if e.name not in self.engines_out))

    # ------------------------------------------------------------------ build
    def aero_inputs(self, x, env):
        """``(state (5), controls (n_c), V, mach)`` of the aero Function at inputs ``x`` and ``env``: MX
        symbols or numbers (3-DoF: β, p, r are zero)."""
        named = {n: x[i] for i, n in enumerate(self.input_names)}
        if self.dof == 3:
            zero = 0 * named["alpha"]
            named.update(beta=zero, p=zero, r=zero)
        V, mach = named["V"], named["V"] / env[1]
        if isinstance(x, ca.MX):
            controls = ca.vertcat(*[named[c] for c in self.control_names]) if self.control_names else ca.MX(0, 1)
            return ca.vertcat(*[named[s] for s in STATE_NAMES]), controls, V, mach
        return (np.array([float(named[s]) for s in STATE_NAMES]),
                np.array([float(named[c]) for c in self.control_names]), float(V), float(mach))

    def _build(self) -> ca.Function:
        x = ca.MX.sym("x", len(self.input_names))
        env = ca.MX.sym("env", len(ENV_NAMES))
        C = self.aero.function()(*self.aero_inputs(x, env))
        return ca.Function(f"flight_{self.dof}dof", [x, env], [self.equations(x, env, C)], ["x", "env"], ["y"])

    @property
    def equations(self) -> ca.Function:
        """``flight_{dof}dof_equations(x, env, C) -> y``: the outputs for given aerodynamic coefficients
        ``C = (CL, CD, CY, Cl, Cm, Cn)`` about the moment reference point (the aero Function left out;
        used by the simultaneous trim of a coupled loop; :attr:`function` calls it). Built once, of scalar
        (SX) expressions: the template of its layout (:func:`_equations_template`, shared by every model of
        that layout) with this aircraft's :meth:`parameters` put in. On the 6-DoF transport 0.28 ms instead of
        4.6 ms for its own graph (CasADi takes about 12 us per symbolic operation from Python here), evaluated
        as fast and equal to it bit for bit (session 12)."""
        if self._equations is None:
            x = ca.SX.sym("x", len(self.input_names))
            env = ca.SX.sym("env", len(ENV_NAMES))
            C = ca.SX.sym("C", len(COEFFICIENT_NAMES))
            template = _equations_template(self.dof, self.input_names, self.output_names)
            y = template(x, env, C, ca.DM(self.parameters()))
            self._equations = ca.Function(f"flight_{self.dof}dof_equations", [x, env, C], [y],
                                          ["x", "env", "C"], ["y"])
        return self._equations

    def parameters(self) -> np.ndarray:
        """The aircraft's numbers in the equations (:data:`EQUATION_PARAMETERS`), (31,) [SI]: mass, reference
        S, cbar, b, the moment reference point from the CG in body axes, the thrust force and its moment about
        the CG per unit total thrust in body axes (the operating engines' shares), the inertia tensor and its
        inverse (row-major)."""
        ac = self.aircraft
        r_ref_b = frames.geometry_to_body(np.asarray(ac.reference.point_g, float) - ac.mass.cg_g)
        f_b, m_b = np.zeros(3), np.zeros(3)
        for share, eng in zip(self.engine_shares(), ac.engines):
            d_b = frames.geometry_to_body(np.asarray(eng.direction_g, float))
            r_b = frames.geometry_to_body(np.asarray(eng.position_g, float) - ac.mass.cg_g)
            f_b += share * d_b
            m_b += share * np.cross(r_b, d_b)
        I_b = np.asarray(ac.mass.inertia_b, float)
        return np.concatenate([[ac.mass.mass, ac.reference.S, ac.reference.cbar, ac.reference.b], r_ref_b, f_b, m_b,
                               I_b.ravel(), np.linalg.inv(I_b).ravel()])

    def simplified_function(self) -> ca.Function:
        """The paper's simplified equilibrium (eqs. 3-4) as ``flight_simplified(x, env) -> [L − G, M]``.

        ``L − G`` [N] is lift minus weight; ``M`` [N m] the aerodynamic pitching moment about the CG.
        """
        x = ca.MX.sym("x", len(self.input_names))
        env = ca.MX.sym("env", len(ENV_NAMES))
        y = self.function(x, env)
        sel = [self.output_index("L_minus_W"), self.output_index("M_aero")]
        return ca.Function("flight_simplified", [x, env], [y[sel]], ["x", "env"], ["LG_M"])


#: The parameters of :func:`_equations_template`, in order, with their sizes (:meth:`FlightModel.parameters`).
EQUATION_PARAMETERS = (("mass", 1), ("S", 1), ("cbar", 1), ("b", 1), ("r_ref_b", 3), ("thrust_force_b", 3),
                       ("thrust_moment_b", 3), ("inertia_b", 9), ("inertia_inv_b", 9))


@lru_cache(maxsize=32)
def _equations_template(dof: int, input_names: tuple, output_names: tuple) -> ca.Function:
    """``flight_{dof}dof_equations_template(x, env, C, p) -> y`` of one layout (the degrees of freedom and the
    names and order of the inputs and outputs), with the aircraft's numbers ``p`` (:data:`EQUATION_PARAMETERS`)
    as an input: built once per layout in a process and shared by its models (a sweep's cases, the variants
    of a model)."""
    x = ca.SX.sym("x", len(input_names))
    env = ca.SX.sym("env", len(ENV_NAMES))
    C = ca.SX.sym("C", len(COEFFICIENT_NAMES))
    n_p = sum(size for _, size in EQUATION_PARAMETERS)
    p = ca.SX.sym("p", n_p)
    y = _outputs(dof, input_names, output_names, x, env, C, p)
    return ca.Function(f"flight_{dof}dof_equations_template", [x, env, C, p], [y], ["x", "env", "C", "p"], ["y"])


def _outputs(dof, input_names, output_names, x, env, C, p):
    """The outputs ``y`` (symbolic) for inputs ``x``, ``env``, aerodynamic coefficients ``C`` and the aircraft's
    numbers ``p`` (:data:`EQUATION_PARAMETERS`)."""
    par, i = {}, 0
    for name, size in EQUATION_PARAMETERS:
        par[name] = p[i] if size == 1 else p[i:i + size]
        i += size
    rho, g = env[0], env[2]
    named = {n: x[i] for i, n in enumerate(input_names)}
    if dof == 3:
        zero = 0 * named["alpha"]
        named.update(beta=zero, phi=zero, psi=zero, p=zero, r=zero)
    alpha, beta, theta, phi, psi = (named[k] for k in ("alpha", "beta", "theta", "phi", "psi"))
    p_, q, r, V, thrust = (named[k] for k in ("p", "q", "r", "V", "thrust"))

    m, S, cbar, b = par["mass"], par["S"], par["cbar"], par["b"]
    mach = V / env[1]
    qbar = 0.5 * rho * V**2

    # --- aerodynamics (about the moment reference point) --------------------------------
    CL, CD, CY, Cl, Cm, Cn = (C[i] for i in range(6))
    F_aero_b = qbar * S * frames.wind_coefficients_to_body_force(CL, CD, CY, alpha, beta)
    M_ref_b = qbar * S * ca.vertcat(b * Cl, cbar * Cm, b * Cn)
    M_aero_b = M_ref_b + ca.cross(par["r_ref_b"], F_aero_b)

    # --- thrust (the operating engines' shares of the total, at their positions) ---------
    F_T_b = thrust * par["thrust_force_b"]
    M_T_b = thrust * par["thrust_moment_b"]

    F_b = F_aero_b + F_T_b  # non-gravitational force
    M_b = M_aero_b + M_T_b
    g_b = frames.gravity_body(phi, theta, g)
    v_b = frames.velocity_body(V, alpha, beta)
    omega = ca.vertcat(p_, q, r)

    if dof == 6:
        I_b = ca.reshape(par["inertia_b"], 3, 3).T  # row-major
        I_inv_b = ca.reshape(par["inertia_inv_b"], 3, 3).T
        vdot_b = F_b / m + g_b - ca.cross(omega, v_b)
        omegadot = ca.mtimes(I_inv_b, M_b - ca.cross(omega, ca.mtimes(I_b, omega)))
    else:
        u, w = v_b[0], v_b[2]
        udot = F_b[0] / m + g_b[0] - q * w
        wdot = F_b[2] / m + g_b[2] + q * u
        vdot_b = ca.vertcat(udot, 0, wdot)
        omegadot = ca.vertcat(0, M_b[1] / par["inertia_b"][4], 0)

    u, v, w = v_b[0], v_b[1], v_b[2]
    udot, vdot, wdot = vdot_b[0], vdot_b[1], vdot_b[2]
    Vdot = (u * udot + v * vdot + w * wdot) / V
    alphadot = (u * wdot - w * udot) / (u**2 + w**2)
    betadot = (vdot * V - v * Vdot) / (V**2 * ca.cos(beta))
    phidot, thetadot, psidot = frames.euler_rates(phi, theta, p_, q, r)
    if dof == 6:
        v_e = ca.mtimes(frames.dcm_earth_to_body(phi, theta, psi).T, v_b)
        gamma = ca.asin(-v_e[2] / V)
        chi = ca.atan2(v_e[1], v_e[0])
    else:
        gamma = theta - alpha
    weight = m * g
    load = F_b / weight
    L, D = qbar * S * CL, qbar * S * CD
    out = {
        "udot": udot, "vdot": vdot, "wdot": wdot,
        "pdot": omegadot[0], "qdot": omegadot[1], "rdot": omegadot[2],
        "gamma": gamma, "nx": load[0], "ny": load[1], "nz": -load[2],
        "Vdot": Vdot, "alphadot": alphadot, "betadot": betadot,
        "phidot": phidot, "thetadot": thetadot, "psidot": psidot,
        "CL": CL, "CD": CD, "CY": CY, "Cl": Cl, "Cm": Cm, "Cn": Cn,
        "L": L, "D": D, "qbar": qbar, "mach": mach, "CW": weight / (qbar * S),
        "L_minus_W": L - weight, "M_aero": M_aero_b[1],
    }  # fmt: skip
    if dof == 6:
        out["chi"] = chi
        C_sb = frames.dcm_body_to_stability(alpha)
        rates_s, load_s = ca.mtimes(C_sb, omega), ca.mtimes(C_sb, load)  # [p_s, q, r_s], [nx_s, ny, −nz_s]
        out["p_s"], out["r_s"], out["nz_s"] = rates_s[0], rates_s[2], -load_s[2]
    return ca.vertcat(*[out[name] for name in output_names])
