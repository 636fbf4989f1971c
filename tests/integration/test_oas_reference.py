"""trimopt's elastic analysis of OpenAeroStruct's own CRM wing and tube spar, against OpenAeroStruct.

Reference: ``tests/data/oas/crm_tube_alpha5.json``, written by ``benchmarks/oas_reference.py`` from one
OpenAeroStruct 2.12 aerostructural analysis (its ``source`` field): the jig mesh of ``generate_mesh`` CRM
(60 x 8 panels per side, cosine), the tube spar at 0.35 c (61 FEM nodes per side, OAS's radius and wall
thickness, E and G), alpha 5 deg, Mach 0.85 with OAS's compressible (Prandtl-Glauert) VLM, V 254.5 m/s,
rho 0.4127 kg/m^3, no weight relief; OAS: lift 2.8896 MN, tip z displacement 1.7359 m (NonlinearBlockGS +
Aitken, 20 iterations). trimopt builds its own model from those arrays alone (``benchmarks/oas_crm.py``:
one Section per OAS station, the lattice's corners the OAS mesh points, a beam on OAS's nodes with the
tube's EI, GJ, EA, rib-split forces and the volume spline) and analyses it at the same state: the
partitioned loop on the deformed lattice, and the exact reduced-order model (LinearVLM, all modes).

Tolerances (issue 15, item 4: "same lift and tip deflection to a few percent"): lift 2.5 %, tip 1 %.
Measured (2026-12-16): partitioned lift -1.32 %, tip +0.03 %; ROM lift -1.81 %, tip -0.58 %. The lift
difference is the codes' different force models (OAS: Kutta-Joukowski on the bound segments with its own
horseshoe layout), the tip difference the ROM's linear aerodynamics. Plus trimopt's own values as regression
values (rel 1e-6).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))  # the model builder the benchmark uses (trimopt objects only)

from oas_crm import OASWing, analyse, build_model  # noqa: E402

REFERENCE = ROOT / "tests" / "data" / "oas" / "crm_tube_alpha5.json"
#: trimopt's own answers (regression values, measured 2026-12-16): lift [N], tip [m]
REGRESSION = {"partitioned": (2851282.36, 1.7363927), "rom": (2837221.19, 1.7258745)}


@pytest.fixture(scope="module")
def reference():
    data = json.loads(REFERENCE.read_text())
    w = data["wing"]
    wing = OASWing(np.array(w["mesh_g"]), np.array(w["nodes_g"]), np.array(w["radius"]), np.array(w["thickness"]),
                   float(w["E"]), float(w["G"]))
    return data, wing


@pytest.mark.parametrize("route,lift_tol,tip_tol", [("partitioned", 0.025, 0.01), ("rom", 0.025, 0.01)])
def test_crm_wing_lift_and_tip_match_openaerostruct(reference, route, lift_tol, tip_tol):
    data, wing = reference
    f = data["flight"]
    model = build_model(wing, f["mach"], f["rho"], route, None)
    out = analyse(model, math.radians(f["alpha_deg"]), f["V"], f["mach"])
    oas = data["oas"]
    assert out["lift"] == pytest.approx(oas["lift_N"], rel=lift_tol)
    assert out["tip"] == pytest.approx(oas["tip_z_m"], rel=tip_tol)
    lift, tip = REGRESSION[route]
    assert (out["lift"], out["tip"]) == (pytest.approx(lift, rel=1e-6), pytest.approx(tip, rel=1e-6))
