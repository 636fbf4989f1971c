"""The step of a trim iteration, shared by the Newton method and the simultaneous trim: the truncated-SVD
solution of the linearised residual and its scaling by the relative (``max_step``) and absolute bounds."""

from __future__ import annotations

import numpy as np


def svd_step(J_s: np.ndarray, q: np.ndarray, rcond: float, columns=None):
    """Truncated-SVD solution of ``J_s Δ = q`` restricted to ``columns``.

    Returns
    -------
    step : numpy.ndarray (n,)
        Minimum-norm least-squares step in scaled inputs (zero in excluded columns).
    s : numpy.ndarray
        Singular values of the restricted Jacobian.
    rank : int
    """
    n = J_s.shape[1]
    cols = np.arange(n) if columns is None else np.asarray(columns, int)
    step = np.zeros(n)
    if cols.size == 0:
        return step, np.zeros(0), 0
    U, s, Vt = np.linalg.svd(J_s[:, cols], full_matrices=False)
    if s.size == 0 or s[0] == 0:
        return step, s, 0
    keep = s > rcond * s[0]
    rank = int(keep.sum())
    step[cols] = Vt[keep].T @ ((U[:, keep].T @ q) / s[keep])
    return step, s, rank


def step_scale(step: np.ndarray, max_step_s: np.ndarray, zs=None, lo_s=None, hi_s=None) -> float:
    """``κ ∈ [0, 1]`` so that no input of ``κ step`` (n,) moves by more than ``max_step_s`` (n,) and, with the
    point ``zs`` and its bounds ``lo_s, hi_s`` given, none leaves them (all in scaled units)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = min(1.0, float(np.where(np.abs(step) > 0, max_step_s / np.abs(step), np.inf).min(initial=np.inf)))
        if zs is not None:
            room = np.where(step > 0, (hi_s - zs) / step, np.where(step < 0, (lo_s - zs) / step, np.inf))
            kappa = min(kappa, float(room.min(initial=np.inf)))
    return max(kappa, 0.0)


__all__ = ["step_scale", "svd_step"]
