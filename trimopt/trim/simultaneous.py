"""Simultaneous trim of a coupled loop: the trim inputs iterate together with the deformation.

The paper nests the loops: every trim residual is taken at a converged FSI equilibrium, so a Newton
iteration with a finite-difference Jacobian costs ``n + 1`` FSI solves of several coupling iterations
each (the transport's 2x2 trim: 7 solves, 35 coupling iterations). For providers that open their loop
(:meth:`~trimopt.aero.base.AeroModelBase.simultaneous_loop`), this module iterates both at once. With
``z̃`` the scaled trim inputs and ``u`` the structural point displacements, one iteration is one
coupling iteration of the fixed-point map

    ``G(z̃, u) = (z̃ + Δz̃,  S(z, u))``,   ``Δz̃ = B⁺ q(z, C(z, u))``  (bounded as Newton's steps),

where ``C(z, u)`` are the coefficients of the aerodynamic solve on the lattice deformed by ``u``,
``S(z, u)`` the structure's answer to its loads, ``q`` the scaled trim residual with those coefficients
(:meth:`~trimopt.trim.problem.TrimProblem.residual_given_coefficients`) and ``B`` the scaled Jacobian
of ``q`` at frozen deformation (forward differences on the first iterate's deformation: ``n``
aerodynamic solves, no structure; the rigid Jacobian when the loop starts undeformed). The fixed point
of ``G`` is the trimmed aeroelastic equilibrium (``q = 0``, ``u = S``). ``G`` is iterated with the
interface quasi-Newton update IQN-ILS (Degroote, Bathe & Vierendeels, *Computers & Structures* 87,
2009) on the stacked vector ``(z̃, u)``: its secant pairs learn how the deformation answers the trim
inputs, which ``B`` does not know.

It stops when ``Q = ||q||_2 <= tol_quality`` and ``||S − u|| <= 10 tol_displacement`` (the loop's
criterion C), after the loop's ``max_iterations``, or when the residual diverges. It only proposes a
start: :func:`~trimopt.trim.newton.solve_newton` then evaluates the trim residual there by an ordinary
FSI solve started from the final deformation (a converged equilibrium: one to a few coupling
iterations) and that residual alone decides success; otherwise the paper's Newton goes on from the best
point of this phase.

Measured (single thread, the transport, same tolerances as the nested trim): the 2x2 cruise trim takes
13 aerodynamic solves (2 for ``B``, 10 in the phase, 1 to confirm) against 35 nested, 0.30 s against
0.82 s; a 10-input steady turn 26 against 123; the case with an external aerodynamics program 14 runs
against 50. On a wing soft enough that the nested loop does not converge in 40 coupling iterations the
simultaneous phase still converges (39).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from trimopt.errors import CouplingError, ModelError
from trimopt.trim.problem import TrimProblem
from trimopt.trim.step import step_scale, svd_step

#: Most secant pairs of the stacked IQN-ILS update.
MAX_SECANTS = 40


@dataclass
class SimultaneousOutcome:
    """What the simultaneous phase hands to the Newton method.

    Attributes
    ----------
    z : numpy.ndarray (n,)
        Where the Newton method goes on [SI]: the converged point; else the iterate of smallest Q among those
        with a converged coupling residual, else the last iterate; the start after a divergence.
    converged : bool
        Both tolerances met (the start is then confirmed by one nested FSI solve).
    iterations : int
        Coupling iterations of the phase (each one aerodynamic and one structural solve).
    jacobian_solves : int
        Aerodynamic solves of the frozen-deformation Jacobian ``B``.
    message : str
    rows : list of dict
        Per iteration: ``z`` (n,), ``q`` (m,), ``y`` (n_y,), ``Q``, ``coupling_residual`` [m], ``dz`` (n,) [SI].
    """

    z: np.ndarray
    converged: bool
    iterations: int
    jacobian_solves: int
    message: str
    rows: list = field(default_factory=list)


def _iqn_ils(x, g, f, secants):
    """``x_next = g + W c``, ``c = argmin ||V c + f||`` over the secant pairs ``(V, W) = (Δf, Δg)`` (newest
    first); ``g`` (plain fixed-point iteration) before any pair exists."""
    pairs = secants[:MAX_SECANTS]
    if not pairs:
        return g
    V = np.stack([p[0] for p in pairs], axis=1)
    W = np.stack([p[1] for p in pairs], axis=1)
    c = np.linalg.lstsq(V, -f, rcond=1e-10)[0]
    return g + W @ c


def simultaneous_start(problem: TrimProblem, z0, fd_step: float, rcond: float,
                       tol_quality: float) -> SimultaneousOutcome:
    """Iterate trim inputs and deformation together (module docstring) from ``z0`` (n,) [SI].

    Parameters
    ----------
    problem : TrimProblem
        Its aerodynamic model must offer a :meth:`~trimopt.aero.base.AeroModelBase.simultaneous_loop`.
    z0 : numpy.ndarray (n,)
        Start, inside the bounds [SI].
    fd_step : float
        Forward-difference step of ``B`` in scaled input units.
    rcond : float
        Relative singular-value cut-off of the least-squares step ``B⁺ q``.
    tol_quality : float
        The Newton method's tolerance on ``Q``.

    Raises
    ------
    ModelError
        When the aerodynamic model has no loop to open (a rigid or monolithic model).
    CouplingError
        When an aerodynamic or structural solve fails (the caller ends the trim with ``LOADS_FAILED``).
    """
    model = problem.model
    loop = model.aero.simultaneous_loop()
    if loop is None:
        raise ModelError("newton.fsi = 'simultaneous' needs a partitioned elastic route (a coupling loop to "
                         "iterate); this model has none", problem.source, "newton.fsi")
    opts = loop.options
    s_z = problem.input_scale
    lo_s, hi_s = problem.lower / s_z, problem.upper / s_z
    max_step_s = problem.max_step / s_z
    env = problem.condition.env()

    def aero_inputs(z):
        return model.aero_inputs(problem.input_vector(z), env)

    z = np.clip(np.asarray(z0, float), problem.lower, problem.upper)
    u = loop.start(*aero_inputs(z))
    # B: scaled dq/dz at frozen deformation (forward differences, stepping inwards at an upper bound)
    C, u_new = loop.step(*aero_inputs(z), u)
    q, y = problem.residual_given_coefficients(z, C)
    B = np.empty((problem.m, problem.n))
    for i in range(problem.n):
        h = fd_step * s_z[i]
        direction = -1.0 if z[i] + h > problem.upper[i] else 1.0
        zp = z.copy()
        zp[i] += direction * h
        qp, _ = problem.residual_given_coefficients(zp, loop.coefficients(*aero_inputs(zp), u))
        B[:, i] = (qp - q) / (direction * fd_step)
    if not np.all(np.isfinite(B)):
        raise CouplingError("the frozen-deformation Jacobian of the simultaneous trim is not finite")

    rows: list = []
    secants: list = []
    f_prev = g_prev = None
    r0 = None
    best = (np.inf, z.copy())
    message = f"the loop's max_iterations ({opts.max_iterations}) reached"
    converged = False
    for k in range(opts.max_iterations):
        if k > 0:
            C, u_new = loop.step(*aero_inputs(z), u)
            q, y = problem.residual_given_coefficients(z, C)
        Q = float(np.linalg.norm(q))
        r = u_new - u
        res = float(np.linalg.norm(r))
        r0 = res if r0 is None else r0
        zs = z / s_z
        step = svd_step(B, -q, rcond)[0]  # q = (ŷ − ỹ)/s: dq/dz̃ = B, so q + B Δ = 0
        step = step * step_scale(step, max_step_s)  # the box: clipped below (the secants need the full map)
        rows.append({"z": z.copy(), "q": q.copy(), "y": y.copy(), "Q": Q, "coupling_residual": res,
                     "dz": step * s_z})
        if not np.isfinite(Q) or not np.isfinite(res):
            raise CouplingError(f"simultaneous trim: NaN/Inf at coupling iteration {k + 1}")
        if r0 > 0 and res > opts.divergence_factor * r0:
            message = (f"the coupling residual grew from {r0:.3e} to {res:.3e} m at iteration {k + 1} "
                       "(above divergence?)")
            break
        if res <= 10 * opts.tol_displacement and Q < best[0]:
            best = (Q, z.copy())
        if Q <= tol_quality and res <= 10 * opts.tol_displacement:
            converged = True
            message = (f"Q = {Q:.3e} and coupling residual {res:.3e} m after {k + 1} coupling iterations "
                       f"(+ {problem.n} for the frozen-deformation Jacobian)")
            break
        x = np.concatenate([zs, u.ravel()])
        g = np.concatenate([np.clip(zs + step, lo_s, hi_s), u_new.ravel()])
        f = g - x
        if f_prev is not None:
            secants.insert(0, (f - f_prev, g - g_prev))
        f_prev, g_prev = f, g
        x_next = _iqn_ils(x, g, f, secants)
        z = np.clip(x_next[:problem.n], lo_s, hi_s) * s_z
        u = x_next[problem.n:].reshape(u.shape)
    diverged = r0 is not None and r0 > 0 and rows[-1]["coupling_residual"] > opts.divergence_factor * r0
    if diverged:  # back to the start: nothing learnt here is to be trusted
        z_out = np.clip(np.asarray(z0, float), problem.lower, problem.upper)
    else:  # converged, or the best converged-coupling iterate, or (out of iterations) the last one
        z_out = z if converged or not np.isfinite(best[0]) else best[1]
        if converged or not np.isfinite(best[0]):
            loop.seed(*aero_inputs(z_out), u_new if converged else u)
    return SimultaneousOutcome(z=z_out, converged=converged, iterations=len(rows), jacobian_solves=problem.n,
                               message=message, rows=rows)


__all__ = ["MAX_SECANTS", "SimultaneousOutcome", "simultaneous_start"]
