"""The steady roll preset against the real AVL (optvl 2.5: AVL's own Fortran) on models/avl/uav.avl.

AVL trims the aerodynamics of a steady roll: pb/2V fixed (stability axes), the aileron trimmed to Cl' = 0, the
elevator to Cm = 0, the rudder to Cn' = 0, α to CL. trimopt's ``roll`` preset trims the 6-DoF equations of motion,
whose moment balance is ``M = ω × I ω`` and the side force ``Y = 0``. They are the same problem where the flight
mechanics reduce to the aerodynamics: here the uav is given an isotropic inertia (I = 10 kg m² · 1: ω × I ω = 0),
its CG at AVL's moment reference point (Xref, so the two take moments and rotate about one point) and a thrust
line through the CG along x_b (no moment), so the trimmed roll has Cl = Cm = Cn = 0 about the CG.

Like for like: AVL is given trimopt's trimmed CL, β and qc/2V (the pitch rate of the load factor, n = 1 and 2) and
pb/2V, rb/2V = 0; it trims α, aileron, elevator and rudder, which must agree with trimopt's within 2e-5 deg
(measured at most 9e-8 deg; the suite's run-case tolerance is 2e-4 deg), and the body rates AVL rotates at
(WROT) must be trimopt's p, q, r (p = p_s cos α, r = p_s sin α as AVL's stability axes) within p_s times the
α tolerance.
β is given, not trimmed by AVL to CY = 0: AVL's CY is its near-field side force, trimopt's side-force balance uses
its wind-axis drag (the Trefftz plane's plus the profile drag, :func:`trimopt.analysis.stability_axis_drag`), and the
two differ by the near- and far-field drag difference times sin β (measured: AVL's CY 1.9e-6 to 3.5e-6 at trimopt's state,
which moves AVL's β by 1.6e-3 deg on the uav's small fin). AVL's CY at trimopt's state is its near-field body side
force plus its CDp along the free stream, −CDp sin β: checked against trimopt's panel forces to 1e-10 (measured 4e-12).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from calculix_check import require_module
from helpers import in_dir

from trimopt import frames
from trimopt.aircraft import Engine, MassProperties
from trimopt.avl import AVLWarning
from trimopt.avl.convert import load_avl
from trimopt.case import make_aero_model
from trimopt.flight.conditions import FlightCondition, preset
from trimopt.flight.eom import FlightModel
from trimopt.trim.newton import solve_newton
from trimopt.trim.problem import TrimProblem

optvl = require_module("optvl")

ROOT = Path(__file__).resolve().parents[2]
UAV = ROOT / "models" / "avl" / "uav.avl"
#: AVL's length unit of uav.avl (uav.mass: Lunit = 0.0254 m).
LUNIT = 0.0254


@pytest.fixture(scope="module")
def uav_model():
    """The uav (geometry and units of uav.avl/uav.mass) with an isotropic inertia, its CG at the moment reference
    point and one engine there along x_b: the flight mechanics of a steady roll reduce to AVL's moment trim."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AVLWarning)
        m = load_avl(UAV, UAV.with_suffix(".mass"))
    ac = m.aircraft
    cg = np.asarray(ac.reference.point_g, float)
    ac = dataclasses.replace(
        ac, mass=MassProperties(ac.mass.mass, cg, 10.0 * np.eye(3)),
        engines=(Engine("centre", position_g=cg, direction_g=np.array([-1.0, 0.0, 0.0]), max_thrust=100.0),))
    src = ac.extra["sources"]["avl"]
    model = FlightModel(ac, make_aero_model(ac, mach=float(src["mach"]), rho=1.225), dof=6)
    return model, src


def avl_roll(state: dict) -> optvl.OVLSolver:
    """optvl's steady-roll trim of uav.avl (no mass file: moments and rotation about Xref)."""
    with contextlib.redirect_stdout(io.StringIO()), in_dir(UAV.parent):
        s = optvl.OVLSolver(geo_file=UAV.name)
        s.set_constraint("alpha", "CL", state["CL"])
        s.set_constraint("beta", "beta", state["beta_deg"])
        s.set_constraint("roll rate", "roll rate", state["pb_2V"])
        s.set_constraint("pitch rate", "pitch rate", state["qc_2V"])
        s.set_constraint("yaw rate", "yaw rate", 0.0)
        s.set_constraint("aileron", "Cl", 0.0)
        s.set_constraint("elevator", "Cm", 0.0)
        s.set_constraint("rudder", "Cn", 0.0)
        s.execute_run()
    return s


@pytest.mark.parametrize("n, pb_2V", [(1.0, 0.01), (2.0, 0.01), (1.0, -0.02)])
def test_steady_roll_trims_like_avl(uav_model, n, pb_2V):
    model, src = uav_model
    ref = model.aircraft.reference
    cond = FlightCondition(altitude=float("nan"), V=12.0, rho=1.225, a=340.294, g=9.81)
    spec = preset("roll", model, cond, pb_2V=pb_2V, load_factor=n)
    r = solve_newton(TrimProblem(model, cond, spec.inputs, spec.targets, fixed=spec.fixed, initial=spec.initial))
    assert r.success, r.message
    z, y = r.inputs, r.outputs
    assert max(abs(y[k]) for k in ("Cl", "Cm", "Cn")) < 1e-10  # no gyroscopic moment: the aerodynamics alone
    s = avl_roll({"CL": y["CL"], "beta_deg": math.degrees(z["beta"]), "pb_2V": pb_2V,
                  "qc_2V": z["q"] * ref.cbar / (2 * cond.V)})
    assert math.degrees(z["alpha"]) == pytest.approx(float(s.get_variable("alpha")), abs=2e-5)
    defl = s.get_control_deflections()
    for ours, avl in src["controls"].items():
        assert src["signs"][ours] * math.degrees(z[ours]) == pytest.approx(float(defl[avl]), abs=2e-5), avl
    # AVL's body rates (WROT: omega / V in geometry axes, per Lunit) are trimopt's p, q, r
    wrot = np.array(s.get_avl_fort_arr("CASE_R", "WROT"), float)
    omega_b = frames.geometry_to_body(wrot) * cond.V / LUNIT
    # (at AVL's α, 3e-8 deg from trimopt's: within p_s · 2e-5 deg, the α tolerance; measured 4.7e-10 of p)
    assert omega_b == pytest.approx([z["p"], z["q"], z["r"]], rel=0, abs=math.radians(2e-5) * abs(z["p"]))
    # the side force: AVL's CY is the near-field one (trimopt's panel forces) with its CDp along the free stream
    st = np.array([z[k] for k in ("alpha", "beta", "p", "q", "r")])
    u = np.array([z[c] for c in model.aero.control_names])
    loads = model.aero.inner.loads(st, u, cond.V, rho=cond.rho)
    CY_near = float(loads.force_g[1] / (loads.qbar * ref.S))
    CY_avl = float(s.get_total_forces()["CY"])
    CDp = model.aircraft.aero.CD0  # uav.avl's CDp
    assert CDp == 0.02
    assert CY_avl == pytest.approx(CY_near - CDp * math.sin(z["beta"]), abs=1e-10)
    assert abs(CY_avl) < 1e-5
