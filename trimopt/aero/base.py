"""The loads-provider contract shared by every aerodynamic model.

An aerodynamic model turns the flight state and control settings into six force and moment
coefficients. Every model (analytic linear, symbolic VLM, VLM or FSI behind a ``casadi.Callback``,
an external program) exposes the *same* named ``casadi.Function``:

``aero(state[5], controls[n_c], V, mach) -> C[6]``

* ``state`` = ``(alpha, beta, p, q, r)`` — angles [rad], body rates [rad/s];
* ``controls`` = the model's ``control_names`` in order, deflections [rad] (``eta`` is the tail
  incidence, positive leading edge up; control surfaces positive trailing edge down, the rudder
  trailing edge to port);
* ``V`` air speed [m/s]; ``mach`` Mach number [-];
* ``C`` = ``(CL, CD, CY, Cl, Cm, Cn)``: CL, CD, CY in wind axes, Cl, Cm, Cn body-axis moments about
  the aircraft's moment reference point, normalised by ``qbar S b``, ``qbar S cbar``, ``qbar S b``.

The flight-mechanics model consumes only this Function, so a provider can be swapped without
touching the equations of motion or the trim solvers.

Failures inside a Callback (:class:`AeroCallback`): an exception raised through CasADi is printed
by CasADi itself (the Python traceback and a dump of the Function's inputs) before it reaches the
caller. So inside :func:`call_numeric` (how the trim solvers and the derivatives evaluate) a
:class:`~trimopt.errors.TrimoptError` raised by a provider (a ``CouplingError`` of an FSI loop or an
external program) is caught inside ``eval``, kept (per thread) and the node returns NaN; while an
error is pending, further evaluations return NaN at once without calling the provider again.
:func:`call_numeric` then re-raises the kept error, so callers see the original exception and
nothing is printed.
"""

from __future__ import annotations

import math
import threading
from typing import Any, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from trimopt.errors import TrimoptError

_PENDING = threading.local()


def clear_callback_error() -> None:
    """Forget a provider error kept by a Callback in this thread (before a new evaluation)."""
    _PENDING.error = None


def take_callback_error() -> TrimoptError | None:
    """The provider error kept by a Callback in this thread since the last clear (and clear it)."""
    err = getattr(_PENDING, "error", None)
    _PENDING.error = None
    return err


def keep_callback_error(err: TrimoptError) -> bool:
    """For a Callback's ``eval``: keep ``err`` when inside :func:`call_numeric` (True: return NaN);
    False outside it (raise as usual)."""
    if not getattr(_PENDING, "depth", 0):
        return False
    if getattr(_PENDING, "error", None) is None:
        _PENDING.error = err
    return True


def callback_error_pending() -> bool:
    """For a Callback's ``eval``: a provider already failed in this :func:`call_numeric` (return NaN)."""
    return bool(getattr(_PENDING, "depth", 0)) and getattr(_PENDING, "error", None) is not None


def call_numeric(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` for a casadi Function that may contain provider Callbacks; a provider's
    :class:`~trimopt.errors.TrimoptError` is re-raised as itself (CasADi prints nothing).

    Only inside this call do Callbacks keep errors and return NaN; a Function called directly
    raises through CasADi as before (a ``RuntimeError``), so no error is ever left pending."""
    clear_callback_error()
    _PENDING.depth = getattr(_PENDING, "depth", 0) + 1
    try:
        out = fn(*args, **kwargs)
    finally:
        _PENDING.depth -= 1
        err = take_callback_error()
    if err is not None:
        raise err
    return out

#: Order of the ``state`` input of every aerodynamic Function.
STATE_NAMES: tuple[str, ...] = ("alpha", "beta", "p", "q", "r")
#: Order of the ``C`` output of every aerodynamic Function.
COEFFICIENT_NAMES: tuple[str, ...] = ("CL", "CD", "CY", "Cl", "Cm", "Cn")
#: Input names of the aerodynamic Function, in order.
AERO_FUNCTION_INPUTS: tuple[str, ...] = ("state", "controls", "V", "mach")
#: Output names of the aerodynamic Function.
AERO_FUNCTION_OUTPUTS: tuple[str, ...] = ("C",)


@runtime_checkable
class AeroModel(Protocol):
    """What the flight mechanics and the trim solvers need from an aerodynamic model.

    :class:`AeroModelBase` implements every member with its documented default; providers derive
    from it and override what applies to them.
    """

    control_names: tuple[str, ...]
    expensive: bool
    coupled: bool
    prefer_limited_memory_hessian: bool
    last_error: Exception | None
    n_loads_evaluations: int

    def function(self) -> ca.Function:
        """The named ``casadi.Function`` described in the module docstring (built once, cached)."""
        ...

    def design_condition(self) -> dict:
        """The flight condition the model was built for."""
        ...

    def divergence_qbar(self) -> float:
        """Divergence dynamic pressure [Pa]."""
        ...

    def mach_range(self) -> tuple[float, float]:
        """Mach numbers the model is stated for."""
        ...

    def stats(self) -> dict:
        """Evaluation counts (and, for coupled models, the last equilibrium)."""
        ...

    def restrict_inputs(self, names) -> None:
        """Differentiate only with respect to ``names``."""
        ...

    def release_memory(self) -> None:
        """Free what the model rebuilds on demand (a model kept idle: a sweep worker's loaded cases)."""
        ...

    def coefficient_accuracy(self) -> Any:
        """Coupled models: the error (6,) of the last evaluation's coefficients its inner loop allows; None if exact."""
        ...

    def tighten_tolerances(self, factor: float) -> str | None:
        """Tighten an inner loop's tolerances by ``factor``; what changed, or None."""
        ...

    def reset_tolerances(self) -> None:
        """Undo :meth:`tighten_tolerances`."""
        ...


class AeroModelBase:
    """Base class of every aerodynamic model: the :class:`AeroModel` contract with its defaults.

    Attributes
    ----------
    control_names : tuple of str
        Names of the control inputs, in the order of the ``controls`` vector.
    expensive : bool
        True when one evaluation costs a loads solve (callback VLM, FSI loop, external program);
        such models count their calls in ``n_loads_evaluations``. Default False.
    coupled : bool
        True for elastic models whose :meth:`stats` carry FSI counts and the last equilibrium
        (``fsi_solves``, ``coupling_iterations``, ``cache_hits``, …). Default False.
    prefer_limited_memory_hessian : bool
        Ipopt should use a quasi-Newton Hessian (second derivatives are costly). Default False.
    last_error : Exception or None
        The error of the last failed loads evaluation (a ``casadi.Callback`` cannot raise it
        through CasADi, so the solvers read it here). Default None.
    n_loads_evaluations : int
        Expensive evaluations made so far. Default 0.
    last_result : object or None
        Coupled models: the equilibrium of the last evaluation (a ``CouplingResult``). Default None.
    """

    control_names: tuple[str, ...] = ()
    expensive: bool = False
    coupled: bool = False
    prefer_limited_memory_hessian: bool = False
    last_error: Exception | None = None
    n_loads_evaluations: int = 0
    last_result: Any = None

    def function(self) -> ca.Function:
        """The named aero Function ``(state, controls, V, mach) -> C`` (module docstring)."""
        raise NotImplementedError(f"{type(self).__name__} does not define function()")

    def design_condition(self) -> dict:
        """``{"mach": …, "rho": …}``: the entries of the flight condition the model was built for.

        A symbolic VLM fixes the Mach number of its influence matrix; elastic models also fix the
        density of their dimensional loads. Default ``{}`` (valid at any condition).
        """
        return {}

    def divergence_qbar(self) -> float:
        """Static aeroelastic divergence dynamic pressure [Pa]; ``inf`` (the default) for rigid models."""
        return math.inf

    def mach_range(self) -> tuple[float, float]:
        """Mach numbers the model is stated to hold for; a case outside is warned about. Default
        ``(0, inf)`` (no stated limit; the VLM refuses M >= 1 itself)."""
        return 0.0, math.inf

    def stats(self) -> dict:
        """Evaluation counts for result files; coupled models add the last equilibrium."""
        return {"loads_evaluations": int(self.n_loads_evaluations)}

    def restrict_inputs(self, names) -> None:
        """Differentiate only with respect to these inputs (FSI models: fewer FSI solves). Default: no-op."""

    def release_memory(self) -> None:
        """Free what the model can rebuild on demand, its Function and results unchanged; called on the cases
        a sweep worker keeps (:class:`trimopt.study.reuse.CaseCache`). Default: no-op."""

    def tighten_tolerances(self, factor: float) -> str | None:
        """Coupled models whose every evaluation converges an inner loop to tolerances: multiply them by
        ``factor`` (< 1) for the evaluations from now on (an equilibrium solved to the looser ones is then
        refined when asked for again) and return what changed, in words; None where nothing can be tightened
        (the default: a model whose evaluations are exact, or whose accuracy is not its to choose). The Newton
        trim asks for this to check that a trimmed residual is not the loop's noise
        (:func:`trimopt.trim.newton.solve_newton`)."""
        return None

    def reset_tolerances(self) -> None:
        """Undo :meth:`tighten_tolerances` (the tolerances the model was made with). Default: no-op."""

    def coefficient_accuracy(self):
        """Coupled models: a bound on the error of each of the last evaluation's six coefficients (6,) that
        the inner loop's tolerances allow; None (the default) where an evaluation is exact to round-off."""
        return None

    def simultaneous_loop(self):
        """Coupled models whose loop can be iterated together with the trim inputs: an object with
        ``shape``, ``options``, ``start``, ``coefficients``, ``step`` and ``seed``
        (:class:`trimopt.fsi.callback.SimultaneousLoop`; used by :mod:`trimopt.trim.simultaneous`).
        Default None: no such loop (the simultaneous trim is refused)."""
        return None


class AeroCallback(ca.Callback):
    """A ``casadi.Callback`` with the aero Function signature whose evaluation is numeric Python code.

    ``evaluate(state (5,), controls (n_c,), V, mach) -> C (6,)`` is called for every evaluation;
    derivatives come from CasADi's finite differences (``opts``, e.g. ``{"enable_fd": True}``) or,
    when ``jacobian(state, controls, V, mach)`` is given, from it: it returns the four blocks
    ``dC/dstate (6, 5), dC/dcontrols (6, n_c), dC/dV (6, 1), dC/dmach (6, 1)``. The providers that
    are not symbolic (callback VLM, FSI loop, external programs) all use this one node.
    """

    def __init__(self, name: str, n_controls: int, evaluate, jacobian=None, opts: dict | None = None):
        ca.Callback.__init__(self)
        self._evaluate, self._jacobian_blocks = evaluate, jacobian
        self._sizes = (len(STATE_NAMES), int(n_controls), 1, 1)
        self._jac: _AeroJacobianCallback | None = None
        self.construct(name, dict(opts or {}))

    def get_n_in(self):
        return 4

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return AERO_FUNCTION_INPUTS[i]

    def get_name_out(self, i):
        return AERO_FUNCTION_OUTPUTS[i]

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._sizes[i], 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(len(COEFFICIENT_NAMES), 1)

    def eval(self, arg):
        if callback_error_pending():  # a provider already failed in this evaluation: do not run it again
            return [ca.DM.nan(len(COEFFICIENT_NAMES), 1)]
        x = [np.asarray(a, dtype=float).ravel() for a in arg]
        try:
            return [ca.DM(self._evaluate(x[0], x[1], float(x[2][0]), float(x[3][0])))]
        except TrimoptError as err:  # kept for call_numeric: raising through CasADi prints a traceback
            if not keep_callback_error(err):
                raise
            return [ca.DM.nan(len(COEFFICIENT_NAMES), 1)]

    def has_jacobian(self):
        return self._jacobian_blocks is not None

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _AeroJacobianCallback(name, self._sizes, self._jacobian_blocks, inames, onames)
        return self._jac


class _AeroJacobianCallback(ca.Callback):
    """Jacobian node of :class:`AeroCallback` (inputs: the four inputs and the nominal output)."""

    def __init__(self, name, sizes, blocks, inames, onames):
        ca.Callback.__init__(self)
        self._sizes, self._blocks = sizes, blocks
        self._inames, self._onames = list(inames), list(onames)
        self.construct(name, {})

    def get_n_in(self):
        return 5

    def get_n_out(self):
        return 4

    def get_name_in(self, i):
        return self._inames[i]

    def get_name_out(self, i):
        return self._onames[i]

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense((*self._sizes, len(COEFFICIENT_NAMES))[i], 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(len(COEFFICIENT_NAMES), self._sizes[i])

    def eval(self, arg):
        shapes = [(len(COEFFICIENT_NAMES), n) for n in self._sizes]
        if callback_error_pending():
            return [ca.DM.nan(*sh) for sh in shapes]
        x = [np.asarray(a, dtype=float).ravel() for a in arg[:4]]
        try:
            return [ca.DM(b) for b in self._blocks(x[0], x[1], float(x[2][0]), float(x[3][0]))]
        except TrimoptError as err:
            if not keep_callback_error(err):
                raise
            return [ca.DM.nan(*sh) for sh in shapes]


def aero_function_symbols(n_controls: int):
    """Fresh MX symbols ``(state[5], controls[n_controls], V, mach)`` for building an aero Function."""
    return (
        ca.MX.sym("state", len(STATE_NAMES)),
        ca.MX.sym("controls", n_controls),
        ca.MX.sym("V"),
        ca.MX.sym("mach"),
    )
