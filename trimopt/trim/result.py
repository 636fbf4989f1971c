"""The result type shared by every trim solver (like :class:`scipy.optimize.OptimizeResult`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from trimopt.trim.status import TrimStatus


@dataclass(frozen=True)
class TrimIteration:
    """One row of a trim history (iteration 0 is the initial point).

    Attributes
    ----------
    k : int
        Iteration number.
    z : dict of str to float
        Trim inputs at the start of the iteration (SI, rad).
    y : dict of str to float
        Trim outputs there.
    q : numpy.ndarray, shape (m,)
        Scaled quality vector ``(ŷ − ỹ) / scale``.
    Q : float
        Quality ``||q||_2``.
    dz : numpy.ndarray or None, shape (n,)
        Full Newton step Δz̃ in SI (None on the last row or for Ipopt).
    kappa : float or None
        Step scaling κ applied for the relative/absolute bounds.
    singular_values : numpy.ndarray or None
        Singular values of the scaled Jacobian.
    rank : int or None
        Numerical rank used by the truncated SVD.
    frozen : tuple of str
        Inputs held at an active bound during the step.
    evaluations : dict
        Cumulative evaluation counts after this iteration.
    extra : dict
        Solver-specific values (Ipopt: objective, primal/dual infeasibility …).
    """

    k: int
    z: dict
    y: dict
    q: np.ndarray
    Q: float
    dz: np.ndarray | None = None
    kappa: float | None = None
    singular_values: np.ndarray | None = None
    rank: int | None = None
    frozen: tuple = ()
    evaluations: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready representation."""
        return {
            "k": self.k,
            "z": dict(self.z),
            "y": dict(self.y),
            "q": _list(self.q),
            "Q": float(self.Q),
            "dz": _list(self.dz),
            "kappa": None if self.kappa is None else float(self.kappa),
            "singular_values": _list(self.singular_values),
            "rank": self.rank,
            "frozen": list(self.frozen),
            "evaluations": dict(self.evaluations),
            **({"extra": _jsonable(self.extra)} if self.extra else {}),
        }


@dataclass(frozen=True)
class TrimResult:
    """Outcome of a trim, whichever solver produced it.

    Attributes
    ----------
    success : bool
        True when a trimmed state was found (see :class:`TrimStatus`).
    status : TrimStatus
    message : str
        Human-readable reason, naming the target and the bound for failures.
    trim_inputs : tuple of str
        Names of z̃.
    inputs : dict of str to float
        Every model input at the returned point, trimmed or fixed (SI, rad).
    outputs : dict of str to float
        Every model output at the returned point (re-evaluated, not trusted from the solver).
    targets : dict of str to float
        Prescribed trim outputs ŷ.
    residual : numpy.ndarray, shape (m,)
        Unscaled ``ŷ − ỹ`` at the returned point.
    quality : float
        ``Q = ||q||_2`` of the scaled residual at the returned point.
    iterations : int
    evaluations : dict
        ``{"residual": …, "jacobian": …, "loads": …}``: cheap symbolic and expensive loads calls.
    jacobian : numpy.ndarray or None, shape (m, n)
        d ỹ / d z̃ (unscaled, SI) at the returned point.
    singular_values : numpy.ndarray or None
        Of the scaled Jacobian at the returned point.
    rank : int or None
    condition_number : float or None
    active_bounds : dict of str to str
        Inputs at a bound → ``"lower"``/``"upper"``.
    history : tuple of TrimIteration
    solver : str
        ``"newton"`` or ``"ipopt"``.
    solver_stats : dict
        Solver-specific statistics (Ipopt's return_status, timings …).
    extra : dict
        Provider data (coupling history, spanwise loads …) added by later stages.
    """

    success: bool
    status: TrimStatus
    message: str
    trim_inputs: tuple
    inputs: dict
    outputs: dict
    targets: dict
    residual: np.ndarray
    quality: float
    iterations: int
    evaluations: dict
    jacobian: np.ndarray | None = None
    singular_values: np.ndarray | None = None
    rank: int | None = None
    condition_number: float | None = None
    active_bounds: dict = field(default_factory=dict)
    history: tuple = ()
    solver: str = ""
    solver_stats: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    @property
    def z(self) -> np.ndarray:
        """Trim inputs z̃ as an array (n,) in the order of ``trim_inputs``."""
        return np.array([self.inputs[n] for n in self.trim_inputs])

    def to_dict(self) -> dict:
        """JSON-ready representation (SI units, radians)."""
        return {
            "success": bool(self.success),
            "status": self.status.value,
            "message": self.message,
            "solver": self.solver,
            "trim_inputs": list(self.trim_inputs),
            "inputs": {k: float(v) for k, v in self.inputs.items()},
            "outputs": {k: float(v) for k, v in self.outputs.items()},
            "targets": {k: float(v) for k, v in self.targets.items()},
            "residual": _list(self.residual),
            "quality": float(self.quality),
            "iterations": int(self.iterations),
            "evaluations": dict(self.evaluations),
            "jacobian": None if self.jacobian is None else np.asarray(self.jacobian).tolist(),
            "singular_values": _list(self.singular_values),
            "rank": self.rank,
            "condition_number": None if self.condition_number is None else float(self.condition_number),
            "active_bounds": dict(self.active_bounds),
            "history": [h.to_dict() for h in self.history],
            "solver_stats": _jsonable(self.solver_stats),
            **({"extra": _jsonable(self.extra)} if self.extra else {}),
        }


def _list(a):
    return None if a is None else np.asarray(a, dtype=float).ravel().tolist()


def _jsonable(obj: Any):
    """Convert nested NumPy/Enum content to plain JSON types."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, TrimStatus):
        return obj.value
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return str(obj)
