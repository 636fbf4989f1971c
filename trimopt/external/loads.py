"""External loads: a CFD program run through the JSON file protocol (``docs/external.md``).

:class:`ExternalLoads` has the interface of :class:`~trimopt.aero.vlm_model.CallbackVLM`
(``lattice``, ``set_deformation``, ``loads``, ``function()`` → ``casadi.Callback`` with a
finite-difference Jacobian) and implements :class:`~trimopt.fsi.interfaces.LoadsSolver`, so it serves
a rigid trim and the FSI loop of :class:`~trimopt.fsi.coupling.ElasticCoupling` alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from trimopt.aero.base import COEFFICIENT_NAMES, STATE_NAMES
from trimopt.aero.vlm import StripLoads, lift_direction_g
from trimopt.aero.vlm_model import LatticeProvider
from trimopt.errors import CouplingError, ModelError
from trimopt.external.protocol import (
    FORMAT_VERSION,
    LOADS_FORMAT,
    output_array,
    output_scalar,
)
from trimopt.external.runner import (
    BadOutput,
    RunInfo,
    Runner,
    RunsProgram,
    finite_array,
)

#: The lift of a loads program's panel forces must match its CL within this fraction of |CL| ...
LIFT_CONSISTENCY = 0.05
#: ... plus this (a program whose coefficients model more than its panels, a fuselage say, stays inside it).
LIFT_CONSISTENCY_ABS = 0.01

if TYPE_CHECKING:  # types only
    from trimopt.aero.lattice import Lattice

__all__ = ["ExternalAeroLoads", "ExternalLoads"]


@dataclass(frozen=True, eq=False)
class ExternalAeroLoads:
    """Result of one external loads run (the part of :class:`~trimopt.aero.vlm.AeroLoads` FSI needs).

    Attributes
    ----------
    coefficients : (6,) ``(CL, CD, CY, Cl, Cm, Cn)``
    panel_force_g : (n, 3) [N]
    force_points_g : (n, 3) [m]
    V, mach, rho, qbar, alpha, beta, p, q, r : float
        The flight condition.
    controls : dict of str to float [rad]
    lattice : Lattice
        The deflected, deformed lattice the forces refer to (for the strip distributions).
    run : RunInfo
    outputs : dict
        Further keys of the output file, as written.
    """

    coefficients: np.ndarray
    panel_force_g: np.ndarray
    force_points_g: np.ndarray
    V: float
    mach: float
    rho: float
    qbar: float
    alpha: float
    beta: float
    p: float
    q: float
    r: float
    controls: dict
    lattice: Lattice | None = field(default=None, repr=False)
    run: RunInfo | None = None
    outputs: dict = field(default_factory=dict, repr=False)

    CL = property(lambda self: float(self.coefficients[0]))
    CD = property(lambda self: float(self.coefficients[1]))
    CY = property(lambda self: float(self.coefficients[2]))
    Cl = property(lambda self: float(self.coefficients[3]))
    Cm = property(lambda self: float(self.coefficients[4]))
    Cn = property(lambda self: float(self.coefficients[5]))

    @property
    def force_g(self) -> np.ndarray:
        """Total force [N] (3,), geometry axes."""
        return self.panel_force_g.sum(axis=0)

    @property
    def strips(self) -> tuple:
        """Spanwise distributions (:class:`~trimopt.aero.vlm.StripLoads`) from the panel forces.

        As :func:`~trimopt.aero.vlm.solve_vlm` but from the *total* panel forces (an external program
        gives no separate near-field force), so ``force_vertical`` includes the profile drag's z part;
        ``cl_c`` is the same (the profile force is normal to the lift direction); ``gamma`` is NaN.
        """
        lat = self.lattice
        if lat is None:
            raise ValueError("these loads carry no lattice (strips need one)")
        n_s = lat.n_strips
        f_s = np.stack([np.bincount(lat.strip_index, self.panel_force_g[:, i], n_s) for i in range(3)], -1)
        f_span = f_s / lat.strip_width[:, None]
        cl_c = f_span @ lift_direction_g(self.alpha, self.beta) / self.qbar
        out = []
        for k, surf in enumerate(lat.surfaces):
            sel = lat.strip_surface == k
            out.append(StripLoads(
                surface=surf.name, y=lat.strip_center_g[sel, 1], eta=lat.strip_eta[sel],
                chord=lat.strip_chord[sel], width=lat.strip_width[sel], center_g=lat.strip_center_g[sel],
                side=lat.strip_side[sel], gamma=np.full(int(sel.sum()), np.nan),
                cl=cl_c[sel] / lat.strip_chord[sel], cl_c=cl_c[sel],
                force_normal=np.einsum("ik,ik->i", f_span[sel], lat.strip_normal_g[sel]),
                force_vertical=f_span[sel, 2]))
        return tuple(out)

    def strip(self, surface: str):
        """Strip loads of the surface called ``surface`` (see :attr:`strips`)."""
        for s in self.strips:
            if s.surface == surface:
                return s
        raise KeyError(surface)


class ExternalLoads(RunsProgram, LatticeProvider):
    """Loads from an external program (CFD) — the interface of :class:`~trimopt.aero.vlm_model.CallbackVLM`.

    Parameters
    ----------
    command : list of str or str
        The program and its arguments, with placeholders (see the module docstring).
    lattice : Lattice
        The undeflected surface mesh whose panel corners the program receives (deformed by
        :meth:`set_deformation`) and whose panel order its forces follow.
    reference : Reference-like
        ``S``, ``cbar``, ``b``, ``point_g`` — written to the input file.
    control_names : sequence of str, optional
        Order of the ``controls`` input (default ``lattice.input_names``).
    rho : float
        Density [kg/m^3] written to the input file (dimensional forces).
    timeout : float or None
        Seconds per run; None: no limit.
    keep_runs : path-like or True, optional
        Keep every run's directory under this directory (True: a new temporary one).
    env : dict, optional
        Environment variables set for the program (on top of the current environment).
    placeholders : dict, optional
        Further ``{name}`` placeholders (e.g. ``{"model": path}``).
    rotate_geometry : bool
        How :class:`ExternalAeroLoads` places default force points and strips for deflected controls
        (as :class:`CallbackVLM`); the program applies the controls itself.
    fd_method, fd_step : str, float
        CasADi finite differences of the Callback's Jacobian (as :class:`CallbackVLM`).
    cache_size : int
        Results kept per (inputs, deformation): a repeated evaluation runs nothing.
    name : str
        Name of the Function and prefix of run directories.

    Attributes
    ----------
    expensive : bool
        True.
    n_loads_evaluations : int
        Runs of the program (cache hits excluded).
    n_cache_hits : int
    last_error : CouplingError or None
        The failure of the last run of the program (None after a successful run; cache hits keep it).
    last_loads : ExternalAeroLoads or None
    last_run : RunInfo or None
    """

    expensive = True

    def __init__(self, command, lattice, reference, control_names=None, rho: float = 1.225,
                 timeout: float | None = 3600.0, keep_runs=None, env=None, placeholders=None,
                 rotate_geometry: bool = True, fd_method: str = "central", fd_step: float = 1e-6,
                 cache_size: int = 16, name: str = "aero_external"):
        self._init_lattice(lattice, reference, control_names, rotate_geometry, finite_array(rho, "rho"), fd_method,
                           fd_step, cache_size, name)
        self._runner = Runner(command, "loads", name, timeout, keep_runs, env, placeholders, "loads_command")
        self.n_cache_hits = 0
        self.last_error: Exception | None = None

    def set_deformation(self, dx_corners_g=None):
        """As :meth:`LatticeProvider.set_deformation`, rejecting non-finite displacements first."""
        if dx_corners_g is not None:
            dx_corners_g = finite_array(dx_corners_g, "deformation", self.lattice.corners_g.shape)
        super().set_deformation(dx_corners_g)

    def _payload(self, st, ctl, V, mach) -> dict:
        lat, ref = self.lattice, self.reference
        corners = lat.corners_g if self._dx is None else lat.corners_g + self._dx
        return {
            "format": LOADS_FORMAT, "version": FORMAT_VERSION,
            "state": dict(zip(STATE_NAMES, st.tolist())),
            "controls": dict(zip(self.control_names, ctl.tolist())),
            "V": V, "mach": mach, "rho": self.rho, "qbar": 0.5 * self.rho * V * V,
            "reference": {"S": float(ref.S), "cbar": float(ref.cbar), "b": float(ref.b),
                          "point_g": np.asarray(ref.point_g, dtype=float).tolist()},
            "surfaces": [s.name for s in lat.surfaces],
            "surface_index": np.asarray(lat.surface_index).tolist(),
            "side": np.asarray(lat.side).tolist(),
            "corners_g": corners.tolist(),
            "corner_displacements_g": None if self._dx is None else self._dx.tolist(),
        }

    def loads(self, state, controls, V, mach) -> ExternalAeroLoads:
        """Run the program: ``state = (alpha, beta, p, q, r)``, ``controls`` (n_c,) [rad], V [m/s], Mach.

        Raises
        ------
        ModelError
            Wrong shapes or non-finite inputs.
        CouplingError
            The program failed (see the module docstring); :attr:`last_error` is set first.
        """
        st = finite_array(state, "state").reshape(-1)
        if st.shape != (5,):
            raise ModelError(f"state must have 5 entries {STATE_NAMES}, got {st.size}", key="state")
        ctl = finite_array(controls, "controls").reshape(-1)
        if ctl.shape != (len(self.control_names),):
            raise ModelError(f"expected {len(self.control_names)} control values, got {ctl.size}", key="controls")
        V, mach = float(finite_array(V, "V")), float(finite_array(mach, "mach"))
        if not V > 0:
            raise ModelError(f"V must be positive, got {V}", key="V")
        key = (tuple(st.tolist()), tuple(ctl.tolist()), V, mach, self._version)
        if key in self._cache:
            self.n_cache_hits += 1
            self._cache.move_to_end(key)
            self.last_loads = self._cache[key]
            return self.last_loads
        n = self.lattice.n_panels

        def parse(data):
            coeffs = data.get("coefficients")
            if not isinstance(coeffs, dict):
                raise BadOutput(f"'coefficients' must be a table {{CL: …, Cn: …}}, got {coeffs!r}"
                                 if "coefficients" in data else f"missing key 'coefficients' (have {sorted(data)})")
            C = np.array([output_scalar(coeffs, k) for k in COEFFICIENT_NAMES])
            F = output_array(data, "panel_force_g", (n, 3))
            P = output_array(data, "force_points_g", (n, 3), required=False)
            # the panel forces carry the lift the coefficients give (a sign or unit slip in one of them would
            # otherwise trim "successfully" to a wrong state)
            CL_F = float(F.sum(axis=0) @ lift_direction_g(st[0], st[1])) / (0.5 * self.rho * V * V * self.reference.S)
            if abs(CL_F - C[0]) > LIFT_CONSISTENCY * abs(C[0]) + LIFT_CONSISTENCY_ABS:
                raise BadOutput(f"the panel forces give CL = {CL_F:.6g}, the coefficients CL = {C[0]:.6g}: a sign or "
                                "unit mistake in 'panel_force_g' (N, geometry axes: x aft, y starboard, z up) or in "
                                "'coefficients'?")
            return C, F, P, {k: v for k, v in data.items()
                             if k not in ("coefficients", "panel_force_g", "force_points_g")}

        self.n_loads_evaluations += 1
        self.last_error = None
        try:
            (C, F, P, rest), run = self._runner.run(self._payload(st, ctl, V, mach), parse)
        except CouplingError as err:
            self.last_error = err
            raise
        lat = self.current_lattice(ctl)
        out = ExternalAeroLoads(
            coefficients=C, panel_force_g=F, force_points_g=P if P is not None else lat.mid_g.copy(),
            V=V, mach=mach, rho=self.rho, qbar=0.5 * self.rho * V * V, alpha=st[0], beta=st[1], p=st[2],
            q=st[3], r=st[4], controls=dict(zip(self.control_names, ctl.tolist())), lattice=lat, run=run,
            outputs=rest)
        self._remember(key, out)
        self.last_loads = out
        return out
