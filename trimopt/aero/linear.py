"""Analytic linear aerodynamic model (the paper's first test case).

Coefficients are linear in the angles, the non-dimensional rates and the control deflections, and
the drag follows a parabolic polar::

    CL = CL0 + CL_alpha α + CL_q q̂ + Σ CL_δ δ
    Cm = Cm0 + Cm_alpha α + Cm_q q̂ + Σ Cm_δ δ
    CD = CD0 + k CL² + Σ CD_δ δ²
    CY = CY_beta β + CY_p p̂ + CY_r r̂ + Σ CY_δ δ      (and Cl, Cn alike)

with ``p̂ = p b / (2V)``, ``q̂ = q c̄ / (2V)``, ``r̂ = r b / (2V)``. Derivatives are per radian.
There is no Mach dependence (the ``mach`` input is accepted and unused): the coefficients hold in
the Mach range the model states (``[aero] mach_range`` of the aircraft file, default ``[0, 0.9]``,
subsonic and below the drag rise); a case outside it is warned about (:meth:`LinearAero.mach_range`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from trimopt.aero.base import COEFFICIENT_NAMES, AeroModelBase, aero_function_symbols
from trimopt.aircraft import Reference

#: Derivative suffixes per coefficient that are not controls.
_STATE_TERMS = {
    "CL": ("0", "alpha", "q"),
    "Cm": ("0", "alpha", "q"),
    "CD": ("0",),
    "CY": ("beta", "p", "r"),
    "Cl": ("beta", "p", "r"),
    "Cn": ("beta", "p", "r"),
}


def allowed_keys(control_names) -> set[str]:
    """Every coefficient key a linear model may define for the given controls."""
    keys = {"k"}
    for coeff, terms in _STATE_TERMS.items():
        for t in terms:
            keys.add(coeff + t if t == "0" else f"{coeff}_{t}")
        for c in control_names:
            keys.add(f"{coeff}_{c}")
    return keys


@dataclass(frozen=True)
class LinearAeroData:
    """Coefficients of the linear model.

    Attributes
    ----------
    control_names : tuple of str
        Control inputs in the order of the ``controls`` vector (e.g. ``("eta",)``).
    coefficients : dict of str to float
        ``CL0``, ``CL_alpha``, ``Cm_eta``, ``k`` … (per radian); missing keys are zero.
    mach_range : (float, float)
        Mach numbers the coefficients are stated for (default subsonic, 0–0.9).
    """

    control_names: tuple[str, ...]
    coefficients: dict = field(default_factory=dict)
    mach_range: tuple = (0.0, 0.9)

    def get(self, key: str) -> float:
        return float(self.coefficients.get(key, 0.0))


class LinearAero(AeroModelBase):
    """Linear aerodynamics as the named CasADi Function ``aero_linear`` (see :mod:`trimopt.aero.base`).

    Parameters
    ----------
    data : LinearAeroData
    reference : Reference
        Reference chord and span for the rate non-dimensionalisation.
    """

    expensive = False

    def __init__(self, data: LinearAeroData, reference: Reference):
        self.data = data
        self.reference = reference
        self.control_names = tuple(data.control_names)
        self._function: ca.Function | None = None

    def mach_range(self) -> tuple[float, float]:
        """Mach numbers the coefficients are stated for (``[aero] mach_range``)."""
        lo, hi = self.data.mach_range
        return float(lo), float(hi)

    def function(self) -> ca.Function:
        """The named Function ``aero_linear(state, controls, V, mach) -> C`` (built once)."""
        if self._function is None:
            self._function = self._build()
        return self._function

    def _build(self) -> ca.Function:
        d, ref = self.data, self.reference
        state, controls, V, mach = aero_function_symbols(len(self.control_names))
        alpha, beta, p, q, r = (state[i] for i in range(5))
        rates = {"p": p * ref.b / (2 * V), "q": q * ref.cbar / (2 * V), "r": r * ref.b / (2 * V)}
        variables = {"alpha": alpha, "beta": beta, **rates}
        delta = {name: controls[i] for i, name in enumerate(self.control_names)}

        def linear(coeff):
            expr: Any = 0  # a number or a CasADi expression
            for t in _STATE_TERMS[coeff]:
                expr += d.get(coeff + "0") if t == "0" else d.get(f"{coeff}_{t}") * variables[t]
            for name, value in delta.items():
                expr += d.get(f"{coeff}_{name}") * value
            return expr

        CL = linear("CL")
        CD = d.get("CD0") + d.get("k") * CL**2
        for name, value in delta.items():
            CD += d.get(f"CD_{name}") * value**2
        coeffs = {"CL": CL, "CD": CD, **{c: linear(c) for c in ("CY", "Cl", "Cm", "Cn")}}
        C = ca.vertcat(*[coeffs[name] for name in COEFFICIENT_NAMES])
        return ca.Function(
            "aero_linear",
            [state, controls, V, mach],
            [C],
            ["state", "controls", "V", "mach"],
            ["C"],
        )
