"""AVL run cases as trimopt trim problems (:class:`AVLCase`, a :class:`trimopt.case.RunnableCase`).

Run cases (AVL ``.run``)
------------------------
AVL trims the aerodynamics only: each variable (``alpha``, ``beta``, ``pb/2V``, ``qc/2V``, ``rb/2V``,
controls) is driven by one constraint. A constraint on the variable itself fixes it (``trim.fixed``);
a coefficient constraint makes the variable a trim input with a target: ``CL``, ``CY`` (body axes,
``CY_b``), ``Cl roll mom`` (stability axes, ``Cl_s``), ``Cm pitchmom`` (``Cm``), ``Cn yaw mom``
(stability axes, ``Cn_s``). AVL's rates ``pb/2V``, ``rb/2V`` are stability-axis rates: with α trimmed
they become targets on the stability-axis rate outputs ``p_s``, ``r_s`` with the body rates ``p``, ``r``
as trim inputs. The moment reference point is the run case's CG (as AVL); ``CDo`` is the parasite drag.
``setup="C1"``/``"C2"`` redo AVL's level/banked-flight and looping set-ups from bank angle, load
factor, mass, density, gravity and CL or velocity (AVL's ``TRMSET``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from trimopt import frames
from trimopt.aircraft import MassProperties, Reference
from trimopt.atmosphere import G0
from trimopt.avl.mass import AVLUnits
from trimopt.avl.run import read_run
from trimopt.case import make_aero_model
from trimopt.errors import ModelError
from trimopt.flight.conditions import FlightCondition
from trimopt.flight.eom import FlightModel
from trimopt.trim.newton import NewtonOptions
from trimopt.trim.nlp import IpoptOptions
from trimopt.trim.problem import TrimProblem
from trimopt.trim.solve import SOLVERS, solve

#: AVL's constraint names → trimopt outputs (extended flight model :class:`AVLFlightModel`).
COEFFICIENT_TARGETS = {"CL": "CL", "CY": "CY_b", "Cl roll mom": "Cl_s", "Cm pitchmom": "Cm", "Cn yaw  mom": "Cn_s"}
_RATE_INPUT = {"pb/2V": "p", "qc/2V": "q", "rb/2V": "r"}


# ----------------------------------------------------------------------------------------------
# flight model with AVL's stability-axis outputs
# ----------------------------------------------------------------------------------------------
AVL_EXTRA_OUTPUTS = ("CY_b", "Cl_s", "Cn_s")


class AVLFlightModel(FlightModel):
    """6-DoF :class:`~trimopt.flight.eom.FlightModel` with AVL's constraint quantities as extra outputs.

    ``CY_b`` body-axis side-force coefficient; ``Cl_s = Cl cos α + Cn sin α`` and
    ``Cn_s = Cn cos α − Cl sin α`` stability-axis roll and yaw moments (the stability-axis roll and yaw
    rates ``p_s``, ``r_s`` [rad/s] are outputs of every 6-DoF :class:`~trimopt.flight.eom.FlightModel`).
    """

    def _build(self) -> ca.Function:
        base = super()._build()
        names = tuple(self.output_names)
        x = ca.MX.sym("x", len(self.input_names))
        env = ca.MX.sym("env", len(self.env_names))
        y = base(x, env)
        xi = {n: x[i] for i, n in enumerate(self.input_names)}
        yo = {n: y[i] for i, n in enumerate(names)}
        a, b = xi["alpha"], xi["beta"]
        ca_, sa = ca.cos(a), ca.sin(a)
        C_b = frames.wind_coefficients_to_body_force(yo["CL"], yo["CD"], yo["CY"], a, b)
        extra = [C_b[1], yo["Cl"] * ca_ + yo["Cn"] * sa, yo["Cn"] * ca_ - yo["Cl"] * sa]
        self.output_names = names + AVL_EXTRA_OUTPUTS
        return ca.Function(base.name() + "_avl", [x, env], [ca.vertcat(y, *extra)], ["x", "env"], ["y"])


# ----------------------------------------------------------------------------------------------
# run cases → trim problems
# ----------------------------------------------------------------------------------------------
SETUPS = ("run", "C1", "C2")
_ANGLE_PARAMS = ("alpha", "beta", "bank", "elevation", "heading")


def _avl_source(aircraft, file=None) -> dict:
    src = (aircraft.extra.get("sources") or {}).get("avl")
    if not isinstance(src, dict):
        raise ModelError("this model was not converted from AVL (no [sources.avl] table): AVL run cases need the "
                         "AVL control names and units", file or aircraft.source)
    return src


def _units_of(src: dict) -> AVLUnits:
    u = src.get("units", {})
    return AVLUnits(length=u.get("length", 1.0), mass=u.get("mass", 1.0), time=u.get("time", 1.0),
                    named_length=u.get("named_length", 1.0), named_mass=u.get("named_mass", 1.0),
                    named_time=u.get("named_time", 1.0), names=tuple(u.get("names", ("Lunit", "Munit", "Tunit"))),
                    given=True)


@dataclass
class AVLCase:
    """An AVL run case as a trimopt trim problem (a :class:`trimopt.case.RunnableCase`, as :class:`~trimopt.case.Case`).

    Attributes
    ----------
    path : Path
        The run file.
    name : str
    index : int
        AVL run-case number.
    model : AVLFlightModel
    condition : FlightCondition
        ``altitude`` is NaN (AVL gives density and speed directly).
    problem : TrimProblem
    solver : str
    newton, ipopt : options
    mach : float
        The run case's Mach number (the VLM is built at it).
    setup : str
    cdo : float
    notes : list of str
        How the run case was interpreted.
    """

    path: Path
    name: str
    index: int
    model: AVLFlightModel
    condition: FlightCondition
    problem: TrimProblem | None
    solver: str
    newton: NewtonOptions
    ipopt: IpoptOptions
    mach: float
    setup: str
    cdo: float
    avl_controls: dict
    avl_signs: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    data: dict = field(default_factory=dict)

    def run(self, solver: str | None = None, callback=None, z0=None):
        """Trim with ``solver`` (``"newton"`` or ``"ipopt"``, default the case's) through
        :func:`trimopt.trim.solve`; returns a TrimResult."""
        name = solver or self.solver
        if name not in SOLVERS:
            raise ModelError(f"unknown solver {name!r}; expected one of {SOLVERS}", self.path, "solver")
        if self.problem is None:
            raise ModelError("every variable of this run case is fixed: nothing to trim (use trimopt analyze)",
                             self.path, f"run case {self.index}")
        options = self.newton if name == "newton" else self.ipopt
        return solve(self.problem, name, options, callback=callback if name == "newton" else None, z0=z0)


def _param(case, name, units, expected, default=None, angle=False, file=None):
    """A run-case parameter in SI (radians for angles); ``expected`` is AVL's default unit string."""
    if name not in case.parameters:
        return default
    value, unit, line = case.parameters[name]
    if angle:
        if unit in ("", "deg", "degree", "degrees"):
            return math.radians(value)
        if unit in ("rad", "radian", "radians"):
            return value
        raise ModelError(f"{name}: angles are in deg, got unit {unit!r}", file, f"line {line}")
    return units.convert(value, unit or expected, file, line)


def _checked(case, name, value, f, allow_zero: bool = False):
    """``value`` of run-case parameter ``name``, refused (naming the line) when negative — or zero, where
    zero is no physical value (density, gravity); ``None`` passes (not given)."""
    if value is None:
        return None
    if value < 0.0 or (value == 0.0 and not allow_zero):
        v, unit, line = case.parameters[name]
        raise ModelError(f"{name} = {v:g} {unit}".rstrip() + f" is not a physical value (it must be "
                         f"{'non-negative' if allow_zero else 'positive'})", f, f"line {line}")
    return value


@dataclass
class _Params:
    """The run case's parameters in SI (radians): mass, CG, inertia, air, speed, set-up values."""

    mass: float
    cg: np.ndarray
    inertia_b: np.ndarray
    rho: float
    g: float
    mach: float
    V: float
    cdo: float
    phi: float
    CL: float
    R: float
    n_fac: float


def _select_case(run_file: Path, names, index):
    cases = read_run(run_file, names)
    if index is None:
        return cases[0]
    case = next((c for c in cases if c.index == index), None)
    if case is None:
        raise ModelError(f"run case {index} not found; the file has {[c.index for c in cases]}", run_file, "case")
    return case


def _parameters(case, aircraft, src, units, f, notes) -> _Params:
    """Mass, CG, inertia, density, gravity, Mach, speed and the set-up parameters of ``case`` in SI."""
    mass = _checked(case, "mass", _param(case, "mass", units, units.names[1], file=f), f, allow_zero=True)
    if not mass:  # AVL writes 0 when the run case leaves the mass to the .mass file
        if mass is not None:
            notes.append("run-case mass 0: the model's mass is used")
        mass = aircraft.mass.mass
    cg = aircraft.mass.cg_g.copy()
    for k, nm in enumerate(("X_cg", "Y_cg", "Z_cg")):
        v = _param(case, nm, units, "Lunit", file=f)
        if v is not None:
            cg[k] = v
    I_b = aircraft.mass.inertia_b
    if all(k in case.parameters for k in ("Ixx", "Iyy", "Izz")):
        iu = f"{units.names[1]}-{units.names[0]}^2"
        vals = {k: _param(case, k, units, iu, default=0.0, file=f) for k in ("Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Izx")}
        # AVL's run-file products are tensor elements (-∫xy dm), geometry axes
        I_g = np.array([[vals["Ixx"], vals["Ixy"], vals["Izx"]], [vals["Ixy"], vals["Iyy"], vals["Iyz"]],
                        [vals["Izx"], vals["Iyz"], vals["Izz"]]])
        if min(vals["Ixx"], vals["Iyy"], vals["Izz"]) > 0 and np.linalg.eigvalsh(I_g).min() > 0:
            I_b = frames.inertia_geometry_to_body(I_g)
        else:
            notes.append("run-case inertia not positive definite: the model's inertia is used")
    rho = _checked(case, "density", _param(case, "density", units, f"{units.names[1]}/{units.names[0]}^3",
                                           file=f), f)
    gee = _checked(case, "grav.acc.", _param(case, "grav.acc.", units, f"{units.names[0]}/{units.names[2]}^2",
                                             file=f), f)
    # velocity 0 is AVL's "not given" (the set-ups then derive it); a negative speed is bad input
    V = _checked(case, "velocity", _param(case, "velocity", units, f"{units.names[0]}/{units.names[2]}",
                                          file=f), f, allow_zero=True)
    mach = case.parameters["Mach"][0] if "Mach" in case.parameters else float(src.get("mach", 0.0))
    if not 0.0 <= mach < 1.0:
        raise ModelError(f"Mach must lie in [0, 1) for the vortex lattice, got {mach}", f,
                         f"line {case.parameters['Mach'][2]}" if "Mach" in case.parameters else None)
    return _Params(
        mass=float(mass), cg=cg, inertia_b=I_b, rho=rho if rho is not None else src.get("rho", 1.225),
        g=gee if gee is not None else src.get("g", G0), mach=mach, V=V or 0.0,
        cdo=case.parameters["CDo"][0] if "CDo" in case.parameters else float(src.get("cdp", 0.0)),
        phi=_param(case, "bank", units, "deg", default=0.0, angle=True, file=f),
        CL=case.parameters["CL"][0] if "CL" in case.parameters else 0.0,
        R=_param(case, "turn_rad.", units, units.names[0], default=0.0, file=f) or 0.0,
        n_fac=case.parameters["load_fac."][0] if "load_fac." in case.parameters else 0.0)


def _note_saved_setup(P: _Params, notes: list) -> None:
    """A run case saved from AVL's C1 (banked turn) or C2 (looping) set-up carries a bank angle or a load
    factor with CL = 0; trimmed by its constraints alone it is level flight: say so and how to apply it."""
    if P.CL != 0.0:
        return
    if abs(P.phi) > 1e-12:
        notes.append(f"bank angle {math.degrees(P.phi):g} deg with CL = 0: the case was saved from AVL's C1 "
                     "(banked turn) set-up; it is trimmed by its constraints only — pass --setup C1 to fly the turn")
    elif P.n_fac not in (0.0, 1.0):
        notes.append(f"load factor {P.n_fac:g} with CL = 0: the case was saved from AVL's C2 (looping) set-up; it "
                     "is trimmed by its constraints only — pass --setup C2 to fly the pull-up")


def _constraint_values(case, avl_controls) -> dict:
    """AVL variable → (constraint, value, line); unconstrained variables are fixed at 0 (as AVL)."""
    cons = {c.variable: c for c in case.constraints}
    values = {}
    for var in ("alpha", "beta", "pb/2V", "qc/2V", "rb/2V", *avl_controls):
        c = cons.get(var)
        values[var] = (c.constraint, c.value, c.line) if c else (var, 0.0, None)
    return values


def _cl_constraint(values) -> float:
    return next((val for con, val, _ in values.values() if con == "CL"), 0.0)


def _setup_c1(P: _Params, values, S, cbar, b, case, f, notes):
    """AVL's C1 level/banked flight: CL or V from the weight, turn radius, rates (AVL's TRMSET)."""
    CL = P.CL if P.CL > 0.0 else _cl_constraint(values)
    W = P.mass * P.g
    cphi, sphi = math.cos(P.phi), math.sin(P.phi)
    V = P.V
    if V <= 0.0 and CL > 0.0:
        V = math.sqrt(2.0 * W / (P.rho * S * CL * cphi))
    if CL <= 0.0 and V > 0.0:
        CL = 2.0 * W / (P.rho * S * V * V * cphi)
    if V <= 0.0 or CL <= 0.0:
        raise ModelError("C1 needs a velocity or a CL (parameter or alpha -> CL constraint)", f, f"line {case.line}")
    R = V * V * cphi / (P.g * sphi) if sphi != 0.0 else 0.0
    rates = (0.0, sphi * cbar / (2 * R), cphi * b / (2 * R)) if R > 0 else (0.0, 0.0, 0.0)
    notes.append(f"C1 level/banked flight: bank {math.degrees(P.phi):.4g} deg, CL = {CL:.6g}, V = {V:.6g} m/s, "
                 f"turn radius {R:.6g} m, load factor {1.0 / cphi:.6g}")
    return CL, V, rates, {"phi": P.phi, "theta": 0.0}


def _setup_c2(P: _Params, values, S, cbar, case, f, notes):
    """AVL's C2 looping flight: radius from CL, load factor from V (or V from it), pitch rate."""
    CL = P.CL if P.CL > 0.0 else _cl_constraint(values)
    W = P.mass * P.g
    R, n_fac, V = P.R, P.n_fac, P.V
    if R == 0.0 and CL > 0.0:
        R = P.mass / (0.5 * P.rho * S * CL)
    if R > 0.0 and CL == 0.0:
        CL = P.mass / (0.5 * P.rho * S * R)
    if n_fac == 0.0 and CL > 0.0 and V > 0.0:
        n_fac = 0.5 * P.rho * V * V * S * CL / W
    if n_fac > 0.0 and CL > 0.0 and V == 0.0:
        V = math.sqrt(n_fac * W / (0.5 * P.rho * S * CL))
    if V > 0.0 and CL == 0.0 and n_fac > 0.0:
        CL = n_fac * W / (0.5 * P.rho * V * V * S)
        R = P.mass / (0.5 * P.rho * S * CL)
    if V <= 0.0 or CL <= 0.0:
        raise ModelError("C2 needs CL (or turn radius) and a velocity or load factor", f, f"line {case.line}")
    notes.append(f"C2 looping flight: CL = {CL:.6g}, V = {V:.6g} m/s, radius {R:.6g} m, load factor {n_fac:.6g}")
    return CL, V, (0.0, cbar / (2 * R), 0.0), {"phi": 0.0, "theta": 0.0}


def _speed(P: _Params, values, V, S, notes) -> float:
    """The run case's speed, else AVL's C1 relation from the weight and CL, else 1 m/s."""
    if V > 0.0:
        return V
    CL = _cl_constraint(values) if P.CL <= 0.0 else P.CL
    if CL > 0.0 and P.mass > 0.0:
        V = math.sqrt(2.0 * P.mass * P.g / (P.rho * S * CL * math.cos(P.phi)))
        notes.append(f"velocity not given: V = {V:.6g} m/s from weight and CL (AVL's C1 relation)")
        return V
    notes.append("velocity not given: V = 1 m/s (coefficients do not depend on it)")
    return 1.0


def _trim_setup(values, a2t, csign, V, b, cbar, rates_axes, f):
    """Trim inputs, targets, fixed values [SI] and the stability-axis rates given directly."""
    def tname(var):
        if var in ("alpha", "beta"):
            return var
        return _RATE_INPUT.get(var) or a2t[var]

    def direct_si(var, value):
        if var in ("alpha", "beta"):
            return math.radians(value)
        if var in a2t:
            return csign.get(a2t[var], 1.0) * math.radians(value)
        return value * 2.0 * V / (b if var in ("pb/2V", "rb/2V") else cbar)

    inputs, targets, fixed, stab_direct = [], {}, {}, {}
    for var, (con, val, line) in values.items():
        if con in COEFFICIENT_TARGETS:
            inputs.append(tname(var))
            out = COEFFICIENT_TARGETS[con]
            if out in targets:
                raise ModelError(f"constraint {con!r} imposed twice", f, f"line {line}")
            targets[out] = float(val)
            continue
        if con != var:
            raise ModelError(f"'{var} -> {con.strip()}': a variable constrained by another variable's value is not "
                             "supported (constrain each variable to its own value or to a coefficient)", f,
                             f"line {line}")
        if var in ("pb/2V", "rb/2V") and rates_axes == "stability":
            stab_direct[var] = direct_si(var, val)
            continue
        fixed[tname(var)] = direct_si(var, val)
    return inputs, targets, fixed, stab_direct


def _stability_rates(inputs, targets, fixed, stab_direct, notes):
    """AVL's pb/2V, rb/2V are stability-axis rates: fixed body rates, or targets on p_s, r_s."""
    if not stab_direct:
        return
    ps, rs = stab_direct.get("pb/2V"), stab_direct.get("rb/2V")
    a0 = fixed.get("alpha", 0.0)
    if "alpha" not in inputs and "p" not in inputs and "r" not in inputs:
        ps, rs = ps or 0.0, rs or 0.0
        fixed["p"] = ps * math.cos(a0) - rs * math.sin(a0)
        fixed["r"] = ps * math.sin(a0) + rs * math.cos(a0)
    elif all(v == 0.0 for v in stab_direct.values()) and "p" not in inputs and "r" not in inputs:
        fixed["p"] = fixed["r"] = 0.0
    else:
        for var, out, inp in (("pb/2V", "p_s", "p"), ("rb/2V", "r_s", "r")):
            if var in stab_direct:
                inputs.append(inp)
                targets[out] = stab_direct[var]
        notes.append("pb/2V, rb/2V are stability-axis rates: body rates p, r trimmed to them")


def _initial_guess(case, units, inputs, stab_direct, f) -> dict:
    a0 = _param(case, "alpha", units, "deg", default=0.0, angle=True, file=f)
    b0 = _param(case, "beta", units, "deg", default=0.0, angle=True, file=f)
    initial = {inp: {"alpha": a0, "beta": b0}.get(inp, 0.0) for inp in inputs}
    ps, rs = stab_direct.get("pb/2V", 0.0), stab_direct.get("rb/2V", 0.0)
    if "p" in inputs:
        initial["p"] = ps * math.cos(a0) - rs * math.sin(a0)
    if "r" in inputs:
        initial["r"] = ps * math.sin(a0) + rs * math.cos(a0)
    return initial


def _case_aircraft(aircraft, P: _Params):
    """The aircraft of the run case: its mass, CG = moment reference point (as AVL), CDo."""
    ref = aircraft.reference
    return dataclasses.replace(
        aircraft,
        mass=MassProperties(mass=float(P.mass), cg_g=np.asarray(P.cg, float), inertia_b=np.asarray(P.inertia_b, float)),
        reference=Reference(S=ref.S, cbar=ref.cbar, b=ref.b, point_g=np.asarray(P.cg, float)),
        aero=dataclasses.replace(aircraft.aero, CD0=float(P.cdo)),
    )


def avl_case(aircraft, run_file, index: int | None = None, setup: str = "run", solver: str = "newton",
             jacobian: str | None = None, rates_axes: str = "stability") -> AVLCase:
    """Build the trim problem of AVL run case ``index`` (default: the first) of ``run_file``.

    Parameters
    ----------
    aircraft : Aircraft
        Imported from AVL (:func:`trimopt.avl.convert.load_avl`) or loaded from a converted TOML model
        file: its ``sources.avl`` table supplies the AVL control names, units and Mach number.
    run_file : path-like
    index : int, optional
        AVL run-case number.
    setup : {"run", "C1", "C2"}
        ``"run"``: the constraints as stored (AVL's ``X``). ``"C1"``: level or banked horizontal flight
        (AVL's ``C1``): ``CL = W / (q̄ S cos φ)`` (or V from CL), turn radius ``R = V² cos φ / (g sin φ)``,
        ``qc/2V = sin φ c / (2R)``, ``rb/2V = cos φ b / (2R)``. ``"C2"``: looping flight (AVL's ``C2``):
        ``R = m / (½ ρ S CL)``, ``n = ½ ρ V² S CL / (m g)`` (or V from n), ``qc/2V = c / (2R)``.
    solver : {"newton", "ipopt"}
    jacobian : {"ad", "fd"}, optional
        Newton Jacobian.
    rates_axes : {"stability", "body"}
        Axes of the run file's ``pb/2V``, ``rb/2V`` (AVL's default: stability axes).
    """
    run_file = Path(run_file)
    if setup not in SETUPS:
        raise ModelError(f"unknown AVL trim setup {setup!r}; expected one of {SETUPS}", run_file, "setup")
    if rates_axes not in ("stability", "body"):
        raise ModelError(f"rates_axes must be 'stability' or 'body', got {rates_axes!r}", run_file, "rates_axes")
    f = run_file
    src = _avl_source(aircraft, run_file)
    units = _units_of(src)
    t2a = dict(src.get("controls", {}))  # trimopt -> AVL
    csign = {t: float(v) for t, v in dict(src.get("signs", {})).items()}  # delta_trimopt = sign * delta_AVL
    a2t = {a: t for t, a in t2a.items()}
    case = _select_case(run_file, list(a2t), index)
    notes: list = []
    ref = aircraft.reference
    S, cbar, b = ref.S, ref.cbar, ref.b
    P = _parameters(case, aircraft, src, units, f, notes)
    values = _constraint_values(case, list(a2t))
    V, fixed_extra = P.V, {}
    if setup == "run":
        _note_saved_setup(P, notes)
    if setup in ("C1", "C2"):
        if setup == "C1":
            CL, V, rates, fixed_extra = _setup_c1(P, values, S, cbar, b, case, f, notes)
        else:
            CL, V, rates, fixed_extra = _setup_c2(P, values, S, cbar, case, f, notes)
        values["alpha"] = ("CL", CL, values["alpha"][2])
        for var, val in zip(("pb/2V", "qc/2V", "rb/2V"), rates):
            values[var] = (var, val, None)
    V = _speed(P, values, V, S, notes)
    inputs, targets, fixed, stab_direct = _trim_setup(values, a2t, csign, V, b, cbar, rates_axes, f)
    _stability_rates(inputs, targets, fixed, stab_direct, notes)
    fixed.update({k: v for k, v in fixed_extra.items() if k not in inputs})
    fixed["V"] = V
    if not inputs:
        notes.append("every variable is fixed: the case is an analysis at the given state")
    initial = _initial_guess(case, units, inputs, stab_direct, f)

    ac = _case_aircraft(aircraft, P)
    aero = make_aero_model(ac, mach=P.mach, rho=P.rho)  # with the model's CDCL polars (see make_aero_model)
    model = AVLFlightModel(ac, aero, dof=6)
    a_sound = V / P.mach if P.mach > 0.0 else 340.294
    condition = FlightCondition(altitude=float("nan"), V=float(V), rho=float(P.rho), a=float(a_sound), g=float(P.g))
    problem = (TrimProblem(model, condition, inputs, targets, fixed=fixed, initial=initial, source=str(f))
               if inputs else None)
    newton_kw: dict[str, Any] = {} if jacobian is None else {"jacobian": jacobian}
    return AVLCase(path=f, name=case.name, index=case.index, model=model, condition=condition, problem=problem,
                   solver=solver, newton=NewtonOptions(**newton_kw), ipopt=IpoptOptions(), mach=P.mach, setup=setup,
                   cdo=P.cdo, avl_controls=t2a, avl_signs=csign, notes=notes,
                   data={"fixed": fixed, "targets": targets})
