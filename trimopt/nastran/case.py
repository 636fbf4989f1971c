"""A SOL 144 subcase as a trimopt ``TrimProblem``: rigid, restrained and unrestrained elastic aircraft.

The static aeroelastic equations of SOL 144 with SUPORT (MSC Nastran Aeroelastic Analysis User's Guide
§2.5) on the analysis set ``a = l + r`` (``r`` = SUPORT dofs, displacements measured relative to them,
``u_r = 0``)::

    (K_ll − q Q_ll) u_l + (M D)_l ü_r = q (Q_lx x + F0_l)          structure (inertia relief)
    −q Dᵀ Q_al u_l + M_r ü_r           = q Dᵀ (Q_ax x + F0)           rigid-body equations

with ``D = [−K_ll⁻¹ K_lr; I]`` the SUPORT rigid-body modes, ``M_r = Dᵀ M D``, ``x`` the trim variables
(AESTAT motions and AESURF deflections), ``F0`` the W2GJ/FA2J loads and
``Q = G_kaᵀ S_k Q_jj (D_θ G_ka)`` the aerodynamic stiffness through the splines. Variants:

* ``unrestrained`` — the equations above (what SOL 144 trims; its derivative table refers the
  attitude to the mean axes, :meth:`Sol144.derivatives`);
* ``restrained`` — the structure held at the SUPORT dofs, no inertia relief (``(M D)_l ü_r`` dropped);
* ``rigid`` — ``u_l = 0``.

The accelerations ``ü_r`` are reported as Nastran's URDD1..6 (RCSID axes, at the RCSID origin;
translations divided by g through PARAM AUNITS: ``URDD = a · AUNITS``).

The whole map ``x → (URDD, C)`` is one CasADi graph (matrices as constants, one linear solve), so the
trim Jacobian is exact AD. A :class:`Sol144Model` quacks like trimopt's ``FlightModel`` for
:class:`~trimopt.trim.problem.TrimProblem` (inputs: the labels and ``V``; outputs: the URDD labels and
the aerodynamic coefficients ``CX CY CZ CMX CMY CMZ`` in RCSID axes about its origin).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from types import SimpleNamespace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import scipy.linalg as sla

from trimopt.aero.base import AeroModelBase
from trimopt.errors import ModelError, TrimoptWarning
from trimopt.flight.conditions import FlightCondition
from trimopt.nastran.aero import ACCEL_LABELS, ANTISYMMETRIC_LABELS, MOTION_LABELS, steady_aero
from trimopt.nastran.model import NastranModel
from trimopt.nastran.partitioned import PartitionedOptions, partitioned_function
from trimopt.nastran.read import trim_problem
from trimopt.nastran.splines import spline_matrix
from trimopt.structure.frame import FrameModel
from trimopt.trim.problem import TrimProblem
from trimopt.trim.result import TrimResult
from trimopt.trim.solve import solve as solve_trim

if TYPE_CHECKING:  # types only
    from trimopt.nastran.model import TrimCard

VARIANTS = ("rigid", "restrained", "unrestrained")
COEFFICIENTS = ("CX", "CY", "CZ", "CMX", "CMY", "CMZ")


class Sol144:
    """The linear static aeroelastic model of a deck at one Mach number (all matrices, per unit q).

    Parameters
    ----------
    model : NastranModel
    mach : float
    """

    def __init__(self, model: NastranModel, mach: float):
        self.model = model
        self.mach = float(mach)
        self.fem = FrameModel(model.frame)
        fem = self.fem
        if len(fem.r) == 0:
            raise ModelError("no SUPORT: SOL 144 trims a free aircraft through its SUPORT dofs", model.source,
                             "SUPORT")
        self.aero = aero = steady_aero(model, mach)
        self.G_kg = spline_matrix(model, aero)
        self.G_ka = self.G_kg @ fem.T_a.toarray()
        self.labels = tuple(lab for lab in model.aestat if lab in MOTION_LABELS) + model.control_labels
        unknown = [lab for lab in model.aestat if lab not in MOTION_LABELS and lab not in ACCEL_LABELS]
        if unknown:
            raise ModelError(f"AESTAT label {unknown[0]} is not a SOL 144 trim variable", model.source,
                             f"AESTAT {unknown[0]}")
        self.accel_labels = tuple(lab for lab in model.aestat if lab in ACCEL_LABELS)
        nj = len(aero.normal)
        self.Theta = np.stack([aero.theta_labels[lab] for lab in self.labels], axis=1) if self.labels \
            else np.zeros((nj, 0))
        Dth = np.zeros((nj, 2 * nj))
        Dth[np.arange(nj), 2 * np.arange(nj) + 1] = 1.0
        self.theta_u = Dth @ self.G_ka  # box incidence per a-set displacement (n_j, n_a)
        SQ = aero.S_k @ aero.Q
        self.Q_aa = self.G_ka.T @ SQ @ self.theta_u
        self.Q_ax = self.G_ka.T @ SQ @ self.Theta
        self.F0 = self.G_ka.T @ (SQ @ aero.theta0 + aero.S_k @ aero.f0)
        self.D = fem.support_modes()
        M = fem.M_aa.toarray()
        self.MD = M @ self.D
        self.M_r = self.D.T @ self.MD
        if np.linalg.matrix_rank(self.M_r) < len(fem.r):
            raise ModelError("the SUPORT rigid-body mass matrix is singular (massless rigid-body motion)",
                             model.source, "SUPORT")
        ref = model.aero
        Dg = fem.geometric_modes(ref.rcsid.origin)
        R = ref.rcsid.axes
        D_R = np.hstack([Dg[:, :3] @ R, Dg[:, 3:] @ R])  # rigid modes about the RCSID origin, RCSID axes
        self.S_r = D_R[fem.r]  # (n_r, 6): SUPORT accelerations per RCSID acceleration
        self.observable = np.abs(self.S_r).max(axis=0) > 1e-9
        self.accel_map = np.linalg.pinv(self.S_r)  # a_R = pinv(S) a_r
        self.g_scale = np.array([model.aunits] * 3 + [1.0] * 3)  # URDD = a * AUNITS (translations)
        R6 = aero.resultant_matrix()
        S, b, c = ref.sref, ref.bref, ref.cref
        scale = np.diag([1 / S, 1 / S, 1 / S, 1 / (S * b), 1 / (S * c), 1 / (S * b)])
        self.C_box = scale @ R6  # the model's boxes (a half model's: as Nastran's aerodynamic monitor point)
        # the derivative table's: the whole aircraft (on a symmetric half model CY, CMX, CMZ vanish, as Nastran's)
        self.C_table = scale @ aero.resultant_matrix(whole_aircraft=True)
        self.l, self.r = fem.l, fem.r
        self.j_index, self.image_index = aero.j_index, aero.image_index
        c = aero.lattice.corners_g[aero.j_index]
        self.box_chord = 0.5 * (c[:, 2, 0] + c[:, 3, 0]) - 0.5 * (c[:, 0, 0] + c[:, 1, 0])

    # ------------------------------------------------------------------ linear algebra
    def system(self, q: float, variant: str):
        """``(A, B, b0)`` of ``A [u_l; ü_r] = B x + b0`` (dense) for one variant at dynamic pressure ``q``."""
        if variant not in VARIANTS:
            raise ModelError(f"unknown variant {variant!r}; one of {VARIANTS}", key="variant")
        l, r = self.l, self.r
        nl, nr = len(l), len(r)
        A = np.zeros((nl + nr, nl + nr))
        if variant == "rigid":
            A[:nl, :nl] = np.eye(nl)
        else:
            A[:nl, :nl] = self.fem.K_ll.toarray() - q * self.Q_aa[np.ix_(l, l)]
            if variant == "unrestrained":
                A[:nl, nl:] = self.MD[l]
            A[nl:, :nl] = -q * self.D.T @ self.Q_aa[:, l]
        A[nl:, nl:] = self.M_r
        B = np.zeros((nl + nr, len(self.labels)))
        b0 = np.zeros(nl + nr)
        if variant != "rigid":
            B[:nl] = q * self.Q_ax[l]
            b0[:nl] = q * self.F0[l]
        B[nl:] = q * self.D.T @ self.Q_ax
        b0[nl:] = q * self.D.T @ self.F0
        return A, B, b0

    def outputs_of(self, z, x):
        """Box incidences, URDD (6,) and coefficients (6,) from the solution ``z = [u_l; ü_r]`` (numeric or CasADi)."""
        nl = len(self.l)
        u_l, a_r = z[:nl], z[nl:]
        theta_l = self.theta_u[:, self.l]
        th = ca.mtimes(ca.DM(self.Theta), x) + ca.DM(self.aero.theta0) + ca.mtimes(ca.DM(theta_l), u_l)
        f = ca.mtimes(ca.DM(self.aero.Q), th) + ca.DM(self.aero.f0)
        C = ca.mtimes(ca.DM(self.C_box), f)
        urdd = ca.mtimes(ca.DM(self.g_scale[:, None] * self.accel_map), a_r)
        return th, f, urdd, C

    def function(self, q: float, variant: str) -> ca.Function:
        """``sol144(x) -> (urdd[6], C[6], u_l, a_r, f_box)`` as one CasADi graph."""
        A, B, b0 = self.system(q, variant)
        x = ca.MX.sym("x", len(self.labels))
        z = ca.solve(ca.DM(A), ca.mtimes(ca.DM(B), x) + ca.DM(b0))
        _, f, urdd, C = self.outputs_of(z, x)
        nl = len(self.l)
        return ca.Function(f"sol144_{variant}", [x], [urdd, C, z[:nl], z[nl:], f], ["x"],
                           ["urdd", "C", "u_l", "a_r", "f_box"])

    def solve(self, x, q: float, variant: str) -> dict:
        """Numeric solution at trim variables ``x``: u_a (n_a,), a_r, URDD (6,), C (6,), box forces per q."""
        A, B, b0 = self.system(q, variant)
        z = np.linalg.solve(A, B @ np.asarray(x, float) + b0)
        nl = len(self.l)
        u_a = np.zeros(self.fem.n_a)
        u_a[self.l] = z[:nl]
        _, f, urdd, C = (np.asarray(v).ravel() for v in self.outputs_of(ca.DM(z), ca.DM(np.asarray(x, float))))
        return dict(u_a=u_a, a_r=z[nl:], urdd=urdd, C=C, f_box=f)

    def derivatives(self, q: float, variant: str, mean_axis: bool = True) -> dict:
        """Non-dimensional derivative table ``{"CZ_0": …, "CZ_ANGLEA": …}`` (RCSID axes, about its origin).

        ``unrestrained`` with ``mean_axis`` (default, as Nastran prints it): the attitude variables refer
        to the mean axes of the elastic aircraft, ``ANGLEA_m = ANGLEA + θ_y`` and ``SIDES_m = SIDES − θ_z``
        with the mean-axis rotation ``θ = M_r⁻¹ Dᵀ M u`` (RCSID axes) of the deformation ``u`` measured
        from the SUPORT point; the trim itself (and ``mean_axis=False``) uses the SUPORT-point attitude.
        On a symmetric half model the coefficients are the whole aircraft's (CY, CMX, CMZ zero, as Nastran's
        table; the trim outputs keep the half model's, as its monitor point).
        """
        A, B, b0 = self.system(q, variant)
        nl, nx = len(self.l), len(self.labels)
        M = self.fem.M_aa
        cols = [b0] + [B[:, i] for i in range(nx)]
        Cs, rots = [], []
        for i, rhs in enumerate(cols):
            z = np.linalg.solve(A, rhs)
            th = self.theta_u[:, self.l] @ z[:nl]
            if i == 0:
                f = self.aero.Q @ (th + self.aero.theta0) + self.aero.f0
            else:
                f = self.aero.Q @ (th + self.Theta[:, i - 1])
            Cs.append(self.C_table @ f)
            u_a = np.zeros(self.fem.n_a)
            u_a[self.l] = z[:nl]
            rots.append(self.accel_map @ np.linalg.solve(self.M_r, self.D.T @ (M @ u_a)))
        C0, Cx = Cs[0], np.stack(Cs[1:], axis=1) if nx else np.zeros((6, 0))
        if variant == "unrestrained" and mean_axis and nx:
            T, t0 = np.eye(nx), np.zeros(nx)
            for lab, comp, sign in (("ANGLEA", 4, 1.0), ("SIDES", 5, -1.0)):
                if lab in self.labels:
                    k = self.labels.index(lab)
                    T[k] += sign * np.array([r[comp] for r in rots[1:]])
                    t0[k] = sign * rots[0][comp]
            Cx = Cx @ np.linalg.inv(T)
            C0 = C0 - Cx @ t0
        out = {}
        for k, cn in enumerate(COEFFICIENTS):
            out[f"{cn}_0"] = float(C0[k])
            for i, lab in enumerate(self.labels):
                out[f"{cn}_{lab}"] = float(Cx[k, i])
        return out

    def divergence_q(self) -> float:
        """Divergence dynamic pressure of the restrained aircraft (smallest positive real q with
        ``det(K_ll − q Q_ll) = 0``); ``inf`` if none."""
        K = self.fem.K_ll.toarray()
        Qll = self.Q_aa[np.ix_(self.l, self.l)]
        mu = sla.eigvals(Qll, K)  # Q phi = mu K phi, q = 1 / mu
        mu = mu[np.isfinite(mu)]
        real = mu[(np.abs(mu.imag) <= 1e-9 * np.abs(mu).max()) & (mu.real > 0)].real
        return float(1.0 / real.max()) if real.size else float("inf")


class Sol144Aero(AeroModelBase):
    """The loads side of a :class:`Sol144Model` as trimopt's aero-model contract (condition, divergence,
    counts); the Nastran model has its own Function (labels → URDD, C), so :meth:`function` is not used."""

    def __init__(self, sol: Sol144, q: float, variant: str, fn, expensive: bool):
        self.sol, self.q, self.variant, self._fn = sol, float(q), variant, fn
        self.control_names = sol.model.control_labels
        self.expensive = bool(expensive)
        self.coupled = bool(expensive)
        self.prefer_limited_memory_hessian = bool(expensive)
        self._qd: float | None = None

    @property
    def n_loads_evaluations(self) -> int:  # type: ignore[override]
        return int(getattr(self._fn, "n_loads_evaluations", 0))

    def design_condition(self) -> dict:
        """SOL 144 matrices are built at the TRIM Mach number and dynamic pressure (ρ = 2q with V = 1)."""
        return {"mach": float(self.sol.mach), "rho": 2.0 * self.q}

    def divergence_qbar(self) -> float:
        """Divergence q of the restrained aircraft (the trim prechecks it); inf for the rigid variant."""
        if self.variant == "rigid":
            return float("inf")
        if self._qd is None:
            self._qd = float(self.sol.divergence_q())
        return float(self._qd)

    def stats(self) -> dict:
        """Counts so far: loads evaluations; on the partitioned route also ``fsi_solves`` (converged loop solves),
        ``coupling_iterations`` (aerodynamic solves of every loop, failed ones included) and the loop's
        ``acceleration``, under the aircraft routes' names."""
        out: dict = {"loads_evaluations": self.n_loads_evaluations}
        loop = getattr(self._fn, "loop", None)
        if loop is not None:
            out.update(fsi_solves=int(loop.n_loops), coupling_iterations=int(loop.n_iterations),
                       acceleration=loop.options.acceleration)
        return out


class Sol144Model:
    """A duck-typed ``FlightModel`` for :class:`~trimopt.trim.problem.TrimProblem` on one Sol144 variant.

    Inputs: the trim labels (AESTAT motions, AESURF) and ``V`` (unused: SOL 144 fixes q and Mach);
    outputs: every URDD label of the deck's AESTAT (Nastran units: g for translations) and the
    coefficients ``CX … CMZ`` (RCSID axes). Environment ``(rho, a, g)`` (unused).
    """

    env_names = ("rho", "a", "g")

    def __init__(self, sol: Sol144, q: float, variant: str, fn: ca.Function | None = None, expensive=False):
        self.sol, self.q, self.variant = sol, float(q), variant
        model = sol.model
        self.control_names = model.control_labels
        self.input_names = sol.labels + ("V",)
        self.output_names = sol.accel_labels + COEFFICIENTS
        self.expensive = bool(expensive)
        total_mass = float(sol.fem.rigid_mass(model.aero.rcsid.origin)[2, 2])
        self.aircraft = SimpleNamespace(
            control_limits={c.label: c.limits for c in model.controls}, mass=SimpleNamespace(mass=total_mass),
            engines=(), name=model.title or model.source)
        self._fn = fn if fn is not None else sol.function(q, variant)
        self._accel_rows = [ACCEL_LABELS.index(lab) for lab in sol.accel_labels]
        self.aero = Sol144Aero(sol, q, variant, self._fn, expensive)

    def input_index(self, name):
        return self.input_names.index(name)

    def output_index(self, name):
        return self.output_names.index(name)

    def function(self, x, env):
        nx = len(self.sol.labels)
        urdd, C = self._fn(x[:nx])[:2]
        return ca.vertcat(*[urdd[i] for i in self._accel_rows], C)

    def loads_evaluations(self) -> int:
        return self.aero.n_loads_evaluations

    def max_thrust(self, rho):  # no engines
        return 0.0


@dataclass
class Sol144Case:
    """One subcase set up for trimming (a :class:`trimopt.case.RunnableCase`): the Sol144 model, the TRIM
    card and the TrimProblem."""

    model: NastranModel
    subcase: int
    trim: TrimCard
    sol: Sol144
    variant: str
    problem: TrimProblem
    flight: Sol144Model
    route: str = "rom"
    solver: str = "newton"

    @property
    def name(self) -> str:
        return f"{self.model.source} subcase {self.subcase}"

    def run(self, solver: str | None = None, callback=None, z0=None) -> TrimResult:
        """Trim with ``solver`` (default the case's: bounded SVD Newton); on the partitioned route the loop's
        counts of this trim are ``extra["coupling"]`` (``fsi_solves``, ``coupling_iterations``, ``acceleration``),
        as on the aircraft routes."""
        aero = self.flight.aero
        before = aero.stats()
        result = solve_trim(self.problem, solver or self.solver, callback=callback, z0=z0)
        if aero.coupled:
            after = aero.stats()
            coupling = {k: after[k] - before.get(k, 0) for k in ("fsi_solves", "coupling_iterations")}
            result = replace(result, extra={**result.extra,
                                                        "coupling": {**coupling, "acceleration": after["acceleration"]}})
        return result


def condition_for(trim, aunits: float) -> FlightCondition:
    """A FlightCondition with q̄ = TRIM Q and Mach = TRIM MACH (SOL 144 fixes only these: V = 1, ρ = 2q)."""
    a = 1.0 / trim.mach if trim.mach > 0 else 1e30
    g = 1.0 / aunits if aunits > 0 else 1.0
    return FlightCondition(altitude=0.0, V=1.0, rho=2.0 * trim.q, a=a, g=g)


#: Case-control AESYMXZ values and the AEROS SYMXZ they stand for (ANTISYMMETRIC: -1, refused).
_AESYMXZ = {"SYMMETRIC": 1, "ASYMMETRIC": 0, "ANTISYMMETRIC": -1}


def _symxz(model: NastranModel, subcase: int) -> int:
    """The XZ symmetry of ``subcase``: its case-control AESYMXZ if given (it overrides AEROS SYMXZ, as in
    Nastran), else AEROS SYMXZ; 1 (symmetric half model) or 0 (none). Checks AESYMXY / SYMXY too."""
    src, sc, ref = model.source, model.subcases[subcase], model.aero
    key = f"SUBCASE {subcase} AESYMXY"
    if sc.aesymxy is not None:
        if sc.aesymxy not in _AESYMXZ:
            raise ModelError(f"AESYMXY = {sc.aesymxy}: expected SYMMETRIC, ASYMMETRIC or ANTISYMMETRIC", src, key)
        if sc.aesymxy != "ASYMMETRIC":
            raise ModelError(f"AESYMXY = {sc.aesymxy} (ground effect / XY symmetry) is not supported: only "
                             "ASYMMETRIC", src, key)
    elif ref.symxy != 0:
        raise ModelError(f"SYMXY = {ref.symxy} (ground effect / XY symmetry) is not supported", src, "AEROS SYMXY")
    key = f"SUBCASE {subcase} AESYMXZ"
    if sc.aesymxz is not None:
        if sc.aesymxz not in _AESYMXZ:
            raise ModelError(f"AESYMXZ = {sc.aesymxz}: expected SYMMETRIC, ASYMMETRIC or ANTISYMMETRIC", src, key)
        if sc.aesymxz == "ANTISYMMETRIC":
            raise ModelError("AESYMXZ = ANTISYMMETRIC is not supported: trimopt trims symmetric half models "
                             "(SYMMETRIC) and whole aircraft (ASYMMETRIC) only", src, key)
        sym = _AESYMXZ[sc.aesymxz]
        if sym != ref.symxz:
            warnings.warn(TrimoptWarning(f"AESYMXZ = {sc.aesymxz} overrides AEROS SYMXZ = {ref.symxz} (the case "
                                         "control wins, as in Nastran)", src, key), stacklevel=3)
        return sym
    if ref.symxz not in (0, 1):
        raise ModelError(f"SYMXZ = {ref.symxz}: only symmetric (1) and no symmetry (0) are supported", src,
                         "AEROS SYMXZ")
    return ref.symxz


def subcase_model(model: NastranModel, subcase: int) -> tuple[NastranModel, TrimCard]:
    """The model as ``subcase`` analyses it, and its TRIM card, both checked.

    Only this subcase's TRIM is checked (labels, AEQR, Mach: :func:`~trimopt.nastran.read.trim_problem`),
    and its aerodynamic symmetry resolved: case-control AESYMXZ / AESYMXY (global or in the subcase)
    override AEROS SYMXZ / SYMXY, as in Nastran; SYMMETRIC is a half model with mirror images (AEROS
    SYMXZ = 1), ASYMMETRIC none, ANTISYMMETRIC is refused.

    Parameters
    ----------
    model : NastranModel
    subcase : int

    Returns
    -------
    model : NastranModel
        ``model`` with ``aero.symxz`` / ``aero.symxy`` those of the subcase and its frame constrained as the
        subcase selects (its SPC set; the r-set of the SUPORT cards and its SUPORT1 set).
    trim : TrimCard

    Raises
    ------
    ModelError
        A missing subcase or TRIM, an invalid TRIM, an unsupported symmetry (naming the key), a half model
        with a panel at y < 0.
    """
    src = model.source
    if subcase not in model.subcases:
        raise ModelError(f"subcase {subcase} is not in the case control (subcases: {sorted(model.subcases)})",
                         src, f"SUBCASE {subcase}")
    tid = model.subcases[subcase].trim
    if tid is None:
        raise ModelError(f"subcase {subcase} selects no TRIM", src, f"SUBCASE {subcase}")
    if tid not in model.trims:
        raise ModelError(f"TRIM {tid} selected by subcase {subcase} is not in the bulk data", src, f"TRIM {tid}")
    trim = model.trims[tid]
    problem = trim_problem(trim, model.aestat, model.control_labels)
    if problem:
        raise ModelError(problem, src, f"TRIM {tid}")
    sym = _symxz(model, subcase)
    if sym == 1:
        for pan in model.panels:
            c = pan.corners
            if np.any(c[..., 1] < -1e-9 * max(1.0, float(np.abs(c).max()))):
                raise ModelError(f"a symmetric half model (subcase {subcase}) needs every panel at y >= 0", src,
                                 f"CAERO1 {pan.eid}")
    if (sym, 0) != (model.aero.symxz, model.aero.symxy):
        model = replace(model, aero=replace(model.aero, symxz=sym, symxy=0))
    return _with_constraints(model, subcase), trim


def _with_constraints(model: NastranModel, subcase: int) -> NastranModel:
    """``model`` with the frame constrained as ``subcase`` selects: GRID PS and its SPC set, and the r-set of
    every SUPORT and its SUPORT1 set (:attr:`~trimopt.nastran.model.Subcase.spc_dofs`, ``suport_dofs``)."""
    sc, fr = model.subcases[subcase], model.frame
    spc = fr.spc_dofs if sc.spc_dofs is None else sc.spc_dofs
    sup = fr.suport_dofs if sc.suport_dofs is None else sc.suport_dofs
    if np.array_equal(spc, fr.spc_dofs) and np.array_equal(sup, fr.suport_dofs):
        return model
    return replace(model, frame=replace(fr, spc_dofs=np.asarray(spc, int), suport_dofs=np.asarray(sup, int)))


def build_case(model: NastranModel, subcase: int, *, rigid: bool = False, variant: str | None = None,
               route: str = "rom", partitioned_options: PartitionedOptions | None = None,
               solver: str = "newton") -> Sol144Case:
    """Set up ``subcase`` of ``model`` as a :class:`Sol144Case` (TrimProblem with Nastran's labels).

    ``rigid`` (or TRIM AEQR = 0) trims the rigid aircraft; else ``variant`` (default ``unrestrained``,
    SOL 144 with SUPORT) or ``restrained``. ``route``: ``rom`` (one CasADi graph, exact AD) or
    ``partitioned`` (the stick FE and the lattice in a coupling loop behind a callback node). The subcase's
    TRIM and symmetry are checked and applied by :func:`subcase_model`.

    A prescribed acceleration that no SUPORT dof carries is accepted when it is zero (Nastran's too: it is
    no equation of the trim) and refused otherwise. On a symmetric half model the antisymmetric variables
    (SIDES, ROLL, YAW) have no effect: they must be fixed at zero by the TRIM.
    """
    model, trim = subcase_model(model, subcase)
    src, tid = model.source, trim.tid
    if rigid or trim.aeqr == 0.0:
        variant = "rigid"
    variant = variant or "unrestrained"
    sol = Sol144(model, trim.mach)
    given_acc = {}
    for lab, v in trim.fixed.items():
        if lab not in ACCEL_LABELS:
            continue
        if lab not in sol.accel_labels:
            raise ModelError(f"{lab} is prescribed but has no AESTAT", src, f"TRIM {tid}")
        if not sol.observable[ACCEL_LABELS.index(lab)]:
            if v != 0.0:
                raise ModelError(f"{lab} = {v:g} is prescribed but no SUPORT dof carries it (only a zero value of "
                                 "an unsupported acceleration is accepted)", src, f"TRIM {tid}")
            continue  # zero and not a SUPORT dof: no trim equation (as in Nastran)
        given_acc[lab] = v
    if model.aero.symxz == 1:
        for lab in sol.labels:
            if lab not in ANTISYMMETRIC_LABELS:
                continue
            where = "AESYMXZ = SYMMETRIC" if model.subcases[subcase].aesymxz else "AEROS SYMXZ = 1"
            if lab not in trim.fixed:
                raise ModelError(f"{lab} is antisymmetric and has no effect on a symmetric half model ({where}): "
                                 f"fix it at 0 in the TRIM", src, f"TRIM {tid}")
            if trim.fixed[lab] != 0.0:
                raise ModelError(f"{lab} = {trim.fixed[lab]:g}: an antisymmetric motion cannot be trimmed on a "
                                 f"symmetric half model ({where}); only 0 is accepted", src, f"TRIM {tid}")
    free = [lab for lab in sol.labels if lab not in trim.fixed]
    if len(free) > len(given_acc):
        raise ModelError(f"TRIM {tid} leaves {len(free)} variables free ({free}) for {len(given_acc)} prescribed "
                         f"accelerations ({sorted(given_acc)}): more free variables than accelerations", src,
                         f"TRIM {tid}")
    if len(free) < len(given_acc):
        raise ModelError(f"TRIM {tid} prescribes {len(given_acc)} accelerations ({sorted(given_acc)}) but leaves only "
                         f"{len(free)} variables free ({free})", src, f"TRIM {tid}")
    if not free:
        raise ModelError(f"TRIM {tid} leaves no variable free", src, f"TRIM {tid}")
    if route == "partitioned" and variant != "rigid":
        fn = partitioned_function(sol, trim.q, variant, options=partitioned_options)
        flight = Sol144Model(sol, trim.q, variant, fn=fn, expensive=True)
    elif route in ("rom", "partitioned"):
        flight = Sol144Model(sol, trim.q, variant)
    else:
        raise ModelError(f"unknown route {route!r} (rom, partitioned)", src, "route")
    fixed = {lab: v for lab, v in trim.fixed.items() if lab in sol.labels}
    bounds = {c.label: c.limits for c in model.controls if c.label in free}
    problem = TrimProblem(flight, condition_for(trim, model.aunits), inputs=free,  # type: ignore[arg-type]
                          targets=given_acc, fixed=fixed, bounds=bounds, source=src)  # (duck-typed FlightModel)
    return Sol144Case(model, subcase, trim, sol, variant, problem, flight, route, solver)
