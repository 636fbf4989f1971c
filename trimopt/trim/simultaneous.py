"""Simultaneous trim of a coupled loop: the trim inputs iterate together with the deformation.

The paper nests the loops: every trim residual is taken at a converged FSI equilibrium, so a Newton
iteration with a finite-difference Jacobian costs ``n + 1`` FSI solves of several coupling iterations
each (the transport's 2x2 trim: 7 solves, 26 coupling iterations). For providers that open their loop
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

It stops when ``Q = ||q||_2 <= tol_quality`` and ``||S − u|| <= tol_displacement``, after the loop's
``max_iterations``, or when the residual diverges. At that stop the last coupling iteration *is* the FSI
equilibrium at ``z``: by the loop's own rule a solve started at ``u`` would converge after this one
aerodynamic solve, with the same coefficients. The loop keeps it as that solve
(:meth:`~trimopt.fsi.callback.SimultaneousLoop.accept`), and :func:`~trimopt.trim.newton.solve_newton`
evaluates the trim residual there, which alone decides success. It also stops, with ``Q <= tol_quality``,
at ``||S − u|| <= 10 tol_displacement`` (the loop's criterion C) once the residual no longer falls tenfold
per iteration (the noise floor of a structure program that prints 7 digits): an ordinary FSI solve
started from the structure's last answer then confirms the point. Otherwise the paper's Newton goes on
from the best point of this phase.

**Linear predictor.** Where the loop offers one (``coupling.predictor = "linear"``, the default with the
beam in process), the same iteration first runs on the loop's linear stand-in: the same structure and
transfers, with the fixed influence matrix of the undeformed lattice and the deformation as normal
rotations (:class:`~trimopt.elastic.linear_vlm.LinearVLM`), where a coupling iteration costs a
back-substitution. Its trim, deformation and frozen-deformation Jacobian (to
:data:`PREDICTOR_TOL_QUALITY`) start the real loop, which then needs no solves for ``B``. The linear model
keeps the undeformed geometry in its influence matrix: the wake and the wing–tail geometry do not move
with the wing (on the transport its pitching moment is off by 0.015 at the elastic equilibrium, of which
the moved force points explain 0.0004), so the real loop still converges the rest.

Measured (single thread, the transport, same tolerances as the nested trim, load + run, best of 3,
session 11): the 2x2 cruise trim takes 9 aerodynamic solves after 7 linear-predictor iterations (12 without
the predictor: 2 for ``B``, 10 in the phase) against 26 nested, 0.20 against 0.46 s; a 10-input steady turn
14 against 108 (0.60 against 3.9 s), a sideslip 12 against 66 (0.52 against 2.3 s), a pull-up 9 against 26;
the case with an external aerodynamics program 14 runs against 54 (12 against 54 runs of its structure
program). On a wing soft enough to need 92 coupling iterations nested, the simultaneous trim takes 25. Both
reach the same trim: α to 2e-10 rad or better.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from trimopt.deferred import resolve
from trimopt.errors import CouplingError, ModelError
from trimopt.trim.problem import TrimProblem
from trimopt.trim.step import step_scale, svd_step

#: Most secant pairs of the stacked IQN-ILS update (as the loop's own ``trimopt.fsi.iteration.MAX_SECANTS``).
MAX_SECANTS = 40
#: The update rule (the partitioned loop's), resolved when the phase runs: a rigid trim does not load ``fsi``.
IQN_ILS = "trimopt.fsi.iteration:iqn_ils"

#: The linear predictor stops at ``Q <=`` this (or the trim's tolerance, if looser) and a coupling
#: residual of at most :data:`PREDICTOR_TOL_RESIDUAL` times its deformation: its answer is only as good
#: as its model (on the transport it starts the real loop at Q = 1.5e-2, 0.19 m; converging it to
#: 1e-9 instead saves no real iteration).
PREDICTOR_TOL_QUALITY = 1e-4
PREDICTOR_TOL_RESIDUAL = 1e-4


@dataclass
class SimultaneousOutcome:
    """What the simultaneous phase hands to the Newton method.

    Attributes
    ----------
    z : numpy.ndarray (n,)
        Where the Newton method goes on [SI]: the converged point; else the iterate of smallest Q among those
        with a converged coupling residual, else the last iterate; the start after a divergence.
    converged : bool
        Both tolerances met: the last coupling iteration is the FSI equilibrium at ``z`` (kept by the loop's
        ``accept``; else the start is confirmed by one nested FSI solve).
    iterations : int
        Coupling iterations of the phase on the real loop (each one aerodynamic and one structural solve).
    jacobian_solves : int
        Aerodynamic solves of the frozen-deformation Jacobian ``B`` on the real loop (0 when the linear
        predictor gave it).
    message : str
    rows : list of dict
        Per iteration: ``z`` (n,), ``q`` (m,), ``y`` (n_y,), ``Q``, ``coupling_residual`` [m], ``dz`` (n,) [SI].
    predictor_iterations : int
        Coupling iterations on the loop's linear stand-in (``coupling.predictor = "linear"``).
    """

    z: np.ndarray
    converged: bool
    iterations: int
    jacobian_solves: int
    message: str
    rows: list = field(default_factory=list)
    predictor_iterations: int = 0


@dataclass
class _Phase:
    """One run of the stacked iteration on one loop (:func:`_iterate`)."""

    z: np.ndarray  # last iterate [SI]
    u: np.ndarray  # the deformation of its last coupling iteration (the next one's when unconverged) [m]
    u_structure: np.ndarray  # the structure's answer of the last coupling iteration [m]
    converged: bool
    exact: bool  # converged to tol_displacement: the last coupling iteration is an FSI equilibrium
    diverged: bool
    best: tuple  # (Q, z) of the best iterate with a converged coupling residual
    message: str
    rows: list


def _frozen_jacobian(problem: TrimProblem, loop, aero_inputs, z, u, q, fd_step):
    """Scaled ``dq/dz`` at frozen deformation ``u`` (forward differences, stepping inwards at an upper bound)."""
    s_z = problem.input_scale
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
    return B


def _iterate(problem: TrimProblem, loop, aero_inputs, z, u, B, fd_step, rcond, tol_quality,
             relative_residual=None) -> _Phase:
    """The stacked IQN-ILS iteration of ``G`` (module docstring) on ``loop`` from ``(z, u)``; ``B`` is
    taken by forward differences at the start when None. It converges when ``Q <= tol_quality`` and the
    coupling residual is at most the loop's ``tol_displacement`` [m], or ``relative_residual`` times the
    structure's answer when given."""
    iqn_ils = resolve(IQN_ILS)
    opts = loop.options
    s_z = problem.input_scale
    lo_s, hi_s = problem.lower / s_z, problem.upper / s_z
    max_step_s = problem.max_step / s_z
    C, u_new = loop.step(*aero_inputs(z), u)
    q, y = problem.residual_given_coefficients(z, C)
    if B is None:
        B = _frozen_jacobian(problem, loop, aero_inputs, z, u, q, fd_step)
    rows: list = []
    secants: list = []
    f_prev = g_prev = None
    r0 = None
    best = (np.inf, z.copy())
    message = f"the loop's max_iterations ({opts.max_iterations}) reached"
    converged = diverged = exact = False
    res_prev = None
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
            diverged = True
            break
        if res <= 10 * opts.tol_displacement and Q < best[0]:
            best = (Q, z.copy())
        tol_res = opts.tol_displacement if relative_residual is None else \
            relative_residual * float(np.linalg.norm(u_new))
        # converged to tol_displacement (the last iteration is an FSI equilibrium), or to the loop's criterion
        # C level (10 tol_displacement) with the residual no longer falling tenfold per iteration (a noisy
        # structure's floor: an FSI solve from here confirms it sooner than more simultaneous iterations)
        stalled = relative_residual is None and res <= 10 * tol_res and res_prev is not None and res > 0.1 * res_prev
        if Q <= tol_quality and (res <= tol_res or stalled):
            converged, exact = True, res <= tol_res
            message = f"Q = {Q:.3e} and coupling residual {res:.3e} m after {k + 1} coupling iterations"
            break
        res_prev = res
        x = np.concatenate([zs, u.ravel()])
        g = np.concatenate([np.clip(zs + step, lo_s, hi_s), u_new.ravel()])
        f = g - x
        if f_prev is not None:
            secants.insert(0, (f - f_prev, g - g_prev))
        f_prev, g_prev = f, g
        x_next = iqn_ils(g, f, secants[:MAX_SECANTS], rcond=1e-10)
        z = np.clip(x_next[:problem.n], lo_s, hi_s) * s_z
        u = x_next[problem.n:].reshape(u.shape)
    return _Phase(z=z, u=u, u_structure=u_new, converged=converged, exact=exact, diverged=diverged, best=best,
                  message=message, rows=rows)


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
    env = problem.condition.env()

    def aero_inputs(z):
        return model.aero_inputs(problem.input_vector(z), env)

    z0 = np.clip(np.asarray(z0, float), problem.lower, problem.upper)
    z, u, B = z0, loop.start(*aero_inputs(z0)), None
    pre_iterations, pre_message = 0, ""
    predictor = loop.predictor(*aero_inputs(z0))
    if predictor is not None:
        # the same iteration on the loop's linear stand-in (a fixed influence matrix: a coupling iteration
        # costs a back-substitution); its trim, deformation and frozen-deformation Jacobian start the real loop
        try:
            pre = _iterate(problem, predictor, aero_inputs, z, u, None, fd_step, rcond,
                           max(tol_quality, PREDICTOR_TOL_QUALITY), PREDICTOR_TOL_RESIDUAL)
        except CouplingError as err:
            pre_message = f"linear predictor failed ({err}), not used; "
        else:
            pre_iterations = len(pre.rows)
            if pre.converged:
                z, u = pre.z, pre.u_structure
                q_p, _ = problem.residual_given_coefficients(z, predictor.coefficients(*aero_inputs(z), u))
                B = _frozen_jacobian(problem, predictor, aero_inputs, z, u, q_p, fd_step)
                pre_message = f"linear predictor: {pre_iterations} coupling iterations; "
            else:
                pre_message = f"linear predictor unconverged ({pre.message}), not used; "
    ph = _iterate(problem, loop, aero_inputs, z, u, B, fd_step, rcond, tol_quality)
    jacobian_solves = problem.n if B is None else 0
    message = pre_message + ph.message
    if ph.converged:
        message += f" (+ {jacobian_solves} for the frozen-deformation Jacobian)"
    if ph.diverged:  # back to the start: nothing learnt here is to be trusted
        z_out = z0
    elif ph.converged:  # the last coupling iteration is the FSI equilibrium at z (the loop's own rule), or
        z_out = ph.z    # an FSI solve from the structure's last answer confirms it
        accepted = ph.exact and loop.accept(*aero_inputs(z_out), ph.u)
        if not accepted:
            loop.seed(*aero_inputs(z_out), ph.u_structure)
    else:  # the best converged-coupling iterate, or (out of iterations) the last one
        z_out = ph.z if not np.isfinite(ph.best[0]) else ph.best[1]
        if not np.isfinite(ph.best[0]):
            loop.seed(*aero_inputs(z_out), ph.u)
    return SimultaneousOutcome(z=z_out, converged=ph.converged, iterations=len(ph.rows),
                               jacobian_solves=jacobian_solves, message=message, rows=ph.rows,
                               predictor_iterations=pre_iterations)


__all__ = ["MAX_SECANTS", "SimultaneousOutcome", "simultaneous_start"]
