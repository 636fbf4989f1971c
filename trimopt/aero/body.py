"""Drag and pitching moment of the bodies a lattice does not model, added to any provider."""

from __future__ import annotations

import casadi as ca

from trimopt.aero.base import AeroModel, AeroModelBase, aero_function_symbols


class WithBodyTerms(AeroModelBase):
    """Adds the unmodelled bodies' drag and pitching moment to a provider's Function.

    ``CD += CD0``, ``Cm += Cm0_body + Cm_alpha_body α``; the Function is named ``<inner>_body``.
    The contract members (:class:`~trimopt.aero.base.AeroModelBase`) are the wrapped provider's;
    anything else of it (its lattice, ``loads()`` …) is reached through :attr:`inner`.

    Parameters
    ----------
    inner : AeroModel
    CD0 : float
        [-], referred to S.
    Cm0_body : float
        [-].
    Cm_alpha_body : float
        [1/rad].
    """

    def __init__(self, inner: AeroModel, CD0: float = 0.0, Cm0_body: float = 0.0, Cm_alpha_body: float = 0.0):
        self.inner = inner
        self.CD0 = float(CD0)
        self.Cm0_body = float(Cm0_body)
        self.Cm_alpha_body = float(Cm_alpha_body)
        self.control_names = inner.control_names
        self.expensive = inner.expensive
        self.coupled = inner.coupled
        self.prefer_limited_memory_hessian = inner.prefer_limited_memory_hessian
        self._function: ca.Function | None = None

    @property
    def n_loads_evaluations(self) -> int:  # type: ignore[override]
        return self.inner.n_loads_evaluations

    @property
    def last_error(self):  # type: ignore[override]
        return self.inner.last_error

    def design_condition(self) -> dict:
        return self.inner.design_condition()

    def divergence_qbar(self) -> float:
        return self.inner.divergence_qbar()

    def mach_range(self) -> tuple[float, float]:
        return self.inner.mach_range()

    def stats(self) -> dict:
        return self.inner.stats()

    def restrict_inputs(self, names) -> None:
        self.inner.restrict_inputs(names)

    def release_memory(self) -> None:
        self.inner.release_memory()

    def function(self) -> ca.Function:
        """``<inner>_body(state, controls, V, mach) -> C`` (built once)."""
        if self._function is None:
            state, controls, V, mach = aero_function_symbols(len(self.control_names))
            C = self.inner.function()(state, controls, V, mach)
            dCm = self.Cm0_body + self.Cm_alpha_body * state[0]
            C = C + ca.vertcat(0.0, self.CD0, 0.0, 0.0, dCm, 0.0)
            self._function = ca.Function(f"{self.inner.function().name()}_body", [state, controls, V, mach], [C],
                                         ["state", "controls", "V", "mach"], ["C"])
        return self._function


__all__ = ["WithBodyTerms"]
