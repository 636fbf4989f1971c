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
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import casadi as ca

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
    """What the flight mechanics needs from an aerodynamic model.

    Attributes
    ----------
    control_names : tuple of str
        Names of the control inputs, in the order of the ``controls`` vector.
    expensive : bool
        True when one evaluation costs a loads solve (callback, FSI, external program);
        such models count their calls in ``n_loads_evaluations``.
    """

    control_names: tuple[str, ...]
    expensive: bool

    def function(self) -> ca.Function:
        """The named ``casadi.Function`` described in the module docstring (built once, cached)."""
        ...


def aero_function_symbols(n_controls: int):
    """Fresh MX symbols ``(state[5], controls[n_controls], V, mach)`` for building an aero Function."""
    return (
        ca.MX.sym("state", len(STATE_NAMES)),
        ca.MX.sym("controls", n_controls),
        ca.MX.sym("V"),
        ca.MX.sym("mach"),
    )
