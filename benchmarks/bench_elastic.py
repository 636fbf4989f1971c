"""Elastic trim wall time: trimopt's reduced-order model and partitioned FSI vs OpenAeroStruct (issue 5).

Measured in one run, printed side by side (nothing here asserts on time):

* ``rom``          the whole monolithic reduced-order elastic trim of the transport
                   (``models/cases/transport_cruise_elastic_rom.toml``, 2x2 trim of alpha and eta to CL = 0.46
                   and Cm = 0, Newton with exact AD Jacobians). "build" is ``load_case`` (lattice, influence
                   matrix and LU, beam, transfer operators, flexibility modes, ROM matrices); "trim" is
                   ``case.run("newton")`` (the CasADi graph is built on its first evaluation, so it is inside
                   "trim", as is the divergence check of the precheck). Once with all flexibility modes (the
                   case file: exact) and once truncated to 20 modes per side (``model.n_modes``);
* ``partitioned``  the same trim through the partitioned FSI loop (``transport_cruise_elastic.toml``:
                   FD Newton, every FD column a full VLM <-> beam equilibrium);
* ``rom 60x8``     the ROM trim of the same aircraft with the wing at 60 spanwise x 8 chordwise panels per
                   side (the aircraft's ``[[surfaces]]`` list replaced through the ``aircraft.surfaces``
                   override, no temporary files): the OAS panel count on the same NASA CRM planform. Rows
                   with the beam as modelled (25 nodes, all flexibility modes: exact) and with the beam at
                   OAS's FEM node count (61 nodes per side) on a truncated modal basis; ``--full`` adds
                   61 nodes with all modes (about a minute: the ROM matrices grow as N_modes^2);
* ``OAS``          one OpenAeroStruct aerostructural analysis at fixed alpha of a CRM wing
                   (``generate_mesh`` wing_type "CRM", num_y = 121, num_x = 9: 60 x 8 panels per side, the
                   half wing with symmetry), tube FEM (61 nodes per side), ``AerostructGeometry`` /
                   ``AerostructPoint`` as in OAS's documented aerostructural analysis, with its default coupling
                   solver (NonlinearBlockGS with Aitken, atol 1e-7). Timed: ``prob.setup()``,
                   ``prob.final_setup()``, the first ``prob.run_model()`` (one analysis from the undeformed
                   wing), and a second ``run_model()`` at alpha + 0.5 deg warm-started from the first (what
                   each iteration of a trim wrapped around OAS would at least cost). Skipped with a message
                   when OpenAeroStruct is not importable.

Fairness. Same planform (NASA CRM), same flight condition (Ma 0.85, 10 km: V and rho of the trimopt case), same
wing panel count for the ``rom 60x8`` rows. trimopt does more work per run: a 2x2 trim (several Newton
iterations, each with a Jacobian) of the whole aircraft (wing + horizontal + vertical tail, both wing halves as
unknowns: 1164 panels) where OAS does one analysis of a half wing (480 panels with mirror images). The OAS tube
wall thickness is the documented example's scaled by 1/8 and alpha = 5 deg, so that OAS carries about the
trimmed lift (about 2.2 MN against 2.35 MN) with a tip deflection of the same order (about 1.2 m against 1.8 m):
the example's 0.1-0.3 m walls make a ~250 t wing that deflects 5 cm, which would flatter OAS with few coupling
iterations. Time ratios are "OAS time / trimopt time" (> 1: trimopt faster). Every time is one run, after one
untimed warm-up trim (imports, CasADi, BLAS threads, first-touch memory); OAS is imported before its clock starts.

Like for like (issue 15, item 4; printed after those rows, under its own header). The rows above compare a
whole-aircraft 2x2 trim with one half-wing OAS analysis; this case compares the SAME analysis in both codes:
OpenAeroStruct's own CRM wing (the jig mesh ``wing.mesh`` after OAS's geometry group, 60 x 8 panels per side)
and tube spar (61 nodes per side; per element EI = E Iy, GJ = G J, EA = E A from OAS's radius and wall thickness)
at fixed alpha = 5 deg, Ma 0.85 with OAS's Prandtl-Glauert VLM (``AerostructPoint(compressible=True)``; the
default, False, ignores the Mach number), V and rho of the transport case, no trim, no weight relief. trimopt's
model is built from those arrays alone by ``benchmarks/oas_crm.py`` (LiftingSurface with one Section per mesh
station, lattice corners = the OAS mesh points, BeamSpec on OAS's nodes, ElasticCoupling) on three routes: the
partitioned loop on CallbackVLM (the lattice deformed, as OAS deforms its mesh), the same loop on LinearVLM, and
the ReducedOrderAeroelastic (LinearVLM, 20 modes per side, and all 6 (n - 1) modes per side: exact). Reported:
lift and tip-node deflection of both, and OAS/trimopt time with set-up (OAS setup + final_setup + run_model vs
trimopt model build + analysis) and without (run_model vs analysis), medians of ``--repeats`` interleaved runs
(the exact ROM: one run) with the load average. ``--diagnose`` adds rigid (E, G x 1e6) and incompressible OAS
runs and two formulation checks on trimopt's side (trailing legs along the free stream; OAS's PG transform
applied to trimopt's incompressible VLM), which locate the lift difference.

    python benchmarks/bench_elastic.py [--full] [--no-oas] [--repeats N] [--diagnose] [--like-for-like-only]
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from trimopt.case import load_case
from trimopt.tables import read_toml

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run_all.py loads this file by path
from goals import record
from oas_crm import OASWing, analyse, build_model, wind_frame

ROOT = Path(__file__).resolve().parent.parent
ROM_CASE = ROOT / "models/cases/transport_cruise_elastic_rom.toml"
PARTITIONED_CASE = ROOT / "models/cases/transport_cruise_elastic.toml"
AIRCRAFT = ROOT / "models/transport.toml"
N_SPAN, N_CHORD = 60, 8  # per side, the OAS mesh
OAS_NODES = N_SPAN + 1  # tube FEM nodes per side (one per spanwise mesh station)
OAS_ALPHA_DEG = 5.0
OAS_THICKNESS_SCALE = 1.0 / 8.0  # of the documented example's thickness_cp = [0.1, 0.2, 0.3] m
TRUNCATED_MODES = 60  # per side, for the 61-node beam
ROM_MODES = 20  # per side: the truncated basis of the transport as modelled (all: 450 in all)


def wing_overrides(n_span: int, n_chord: int, n_nodes: int | None = None, n_modes: int | None = None) -> dict:
    """Case overrides putting the transport's wing at ``n_span x n_chord`` panels per side."""
    surfaces = copy.deepcopy(read_toml(AIRCRAFT)["surfaces"])
    wing = next(s for s in surfaces if s["name"] == "wing")
    wing["n_span"], wing["n_chord"] = n_span, n_chord
    out = {"aircraft.surfaces": surfaces}
    if n_nodes is not None:
        out["aircraft.structure.n_nodes"] = n_nodes
    if n_modes is not None:
        out["model.n_modes"] = n_modes
    return out


def run_trimopt(path, overrides=None) -> dict:
    t0 = time.perf_counter()
    case = load_case(path, overrides=overrides or {})
    t1 = time.perf_counter()
    r = case.run("newton")
    t2 = time.perf_counter()
    aero = case.model.aero
    row = {"build": t1 - t0, "trim": t2 - t1, "total": t2 - t0, "success": r.success, "iterations": r.iterations,
           "alpha_deg": math.degrees(r.inputs["alpha"]), "panels": aero_panels(aero)}
    coupling = r.extra.get("coupling")
    if coupling is not None:  # partitioned: one FSI solve = one coupled analysis
        row.update(fsi=coupling["fsi_solves"], coupling=coupling["coupling_iterations"],
                   tip=coupling.get("tip_deflection", math.nan))
    elif hasattr(aero, "tip_deflection_twist"):
        state = np.array([r.inputs[k] for k in ("alpha", "beta", "p", "q", "r")])
        controls = np.array([r.inputs[k] for k in aero.control_names], float)
        row["tip"] = aero.tip_deflection_twist(state, controls, r.inputs["V"], case.condition.mach)[0]
        row["modes"] = aero.n_modes
    cond = case.condition
    row["lift"] = case.problem.targets["CL"] * 0.5 * cond.rho * cond.V ** 2 * case.model.aircraft.reference.S
    row["V"], row["rho"], row["a"], row["mach"] = (case.condition.V, case.condition.rho, case.condition.a,
                                                   case.condition.mach)
    return row


def aero_panels(aero) -> int:
    for obj in (getattr(aero, "linear", None), getattr(getattr(aero, "coupling", None), "vlm", None), aero):
        lat = getattr(obj, "lattice", None)
        if lat is not None:
            return int(lat.n_panels)
    return -1


# ------------------------------------------------------------------------------------------ OpenAeroStruct
def oas_problem(om, n_span, n_chord, alpha_deg, V, rho, a, mach, compressible=False):
    """The documented OAS aerostructural analysis (tube spar, one AerostructPoint) of a CRM wing.

    ``compressible=True``: OAS's Prandtl-Glauert VLM at ``mach`` (OAS's default, False, ignores the Mach
    number in the lift).
    """
    from openaerostruct.integration.aerostruct_groups import AerostructGeometry, AerostructPoint
    from openaerostruct.meshing.mesh_generator import generate_mesh
    from openaerostruct.utils.constants import grav_constant

    mesh, twist_cp = generate_mesh({"num_y": 2 * n_span + 1, "num_x": n_chord + 1, "wing_type": "CRM",
                                    "symmetry": True, "num_twist_cp": 5,
                                    "span_cos_spacing": 1.0, "chord_cos_spacing": 1.0})  # trimopt: cosine
    surface = {
        "name": "wing", "symmetry": True, "S_ref_type": "wetted", "fem_model_type": "tube",
        "thickness_cp": OAS_THICKNESS_SCALE * np.array([0.1, 0.2, 0.3]), "twist_cp": twist_cp, "mesh": mesh,
        "CL0": 0.0, "CD0": 0.015, "k_lam": 0.05, "t_over_c_cp": np.array([0.15]), "c_max_t": 0.303,
        "with_viscous": True, "with_wave": False,
        "E": 70.0e9, "G": 30.0e9, "yield": 500.0e6 / 2.5, "mrho": 3.0e3, "fem_origin": 0.35,
        "wing_weight_ratio": 2.0, "struct_weight_relief": False, "distributed_fuel_weight": False,
        "exact_failure_constraint": False,
    }
    prob = om.Problem(reports=False)
    ivc = om.IndepVarComp()
    ivc.add_output("v", val=V, units="m/s")
    ivc.add_output("alpha", val=alpha_deg, units="deg")
    ivc.add_output("beta", val=0.0, units="deg")
    ivc.add_output("Mach_number", val=mach)
    ivc.add_output("re", val=1.0e6, units="1/m")
    ivc.add_output("rho", val=rho, units="kg/m**3")
    ivc.add_output("CT", val=grav_constant * 17.0e-6, units="1/s")
    ivc.add_output("R", val=11.165e6, units="m")
    ivc.add_output("W0", val=0.4 * 3e5, units="kg")
    ivc.add_output("speed_of_sound", val=a, units="m/s")
    ivc.add_output("load_factor", val=1.0)
    ivc.add_output("empty_cg", val=np.zeros(3), units="m")
    prob.model.add_subsystem("prob_vars", ivc, promotes=["*"])
    prob.model.add_subsystem("wing", AerostructGeometry(surface=surface))
    pt = "AS_point_0"
    prob.model.add_subsystem(pt, AerostructPoint(surfaces=[surface], compressible=compressible))
    for var in ("v", "alpha", "beta", "Mach_number", "re", "rho", "CT", "R", "W0", "speed_of_sound", "empty_cg",
                "load_factor"):
        prob.model.connect(var, f"{pt}.{var}")
    perf = f"{pt}.wing_perf"
    prob.model.connect("wing.local_stiff_transformed", f"{pt}.coupled.wing.local_stiff_transformed")
    prob.model.connect("wing.nodes", f"{pt}.coupled.wing.nodes")
    prob.model.connect("wing.mesh", f"{pt}.coupled.wing.mesh")
    prob.model.connect("wing.radius", f"{perf}.radius")
    prob.model.connect("wing.thickness", f"{perf}.thickness")
    prob.model.connect("wing.nodes", f"{perf}.nodes")
    prob.model.connect("wing.cg_location", f"{pt}.total_perf.wing_cg_location")
    prob.model.connect("wing.structural_mass", f"{pt}.total_perf.wing_structural_mass")
    prob.model.connect("wing.t_over_c", f"{perf}.t_over_c")
    prob.oas_surface = surface
    return prob


def run_oas(flight: dict) -> dict | str:
    """Timed OAS analysis, or the reason it was skipped."""
    try:
        import openaerostruct  # noqa: F401
        import openmdao.api as om
    except Exception as err:  # noqa: BLE001 - ImportError, or a broken install
        return f"OpenAeroStruct not importable ({type(err).__name__}: {err}); pip install openaerostruct"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob = oas_problem(om, N_SPAN, N_CHORD, OAS_ALPHA_DEG, flight["V"], flight["rho"], flight["a"],
                           flight["mach"])
        t0 = time.perf_counter()
        prob.setup()
        t1 = time.perf_counter()
        prob.set_solver_print(level=-1)
        prob.final_setup()
        t2 = time.perf_counter()
        solver = prob.model.AS_point_0.coupled.nonlinear_solver
        try:
            prob.run_model()
        except om.AnalysisError as err:
            return f"OAS coupling did not converge: {err}"
        t3 = time.perf_counter()
        out = {"setup": t1 - t0, "final_setup": t2 - t1, "run": t3 - t2, "iterations": solver._iter_count,
               "lift": float(prob.get_val("AS_point_0.wing_perf.L")[0]),
               "tip": float(prob.get_val("AS_point_0.coupled.wing.disp")[0, 2]),
               "mass": float(prob.get_val("wing.structural_mass")[0]),
               "panels": (2 * N_SPAN + 1 - 1) // 2 * N_CHORD}
        prob.set_val("alpha", OAS_ALPHA_DEG + 0.5, units="deg")
        t4 = time.perf_counter()
        try:
            prob.run_model()
            out["rerun"], out["rerun_iterations"] = time.perf_counter() - t4, solver._iter_count
        except om.AnalysisError:
            out["rerun"], out["rerun_iterations"] = math.nan, -1
    return out


# ------------------------------------------------------------------ like for like (issue 15, item 4)
LFL_MODES = 20  # ROM flexibility modes per side of the truncated like-for-like row
LFL_RIGID_SCALE = 1.0e6  # E and G times this: the "rigid" OAS tube of --diagnose
LFL_CONFIGS = (  # label, detail, route of oas_crm.build_model, ROM modes per side (None: exact), timed runs
    ("partitioned", "CallbackVLM, lattice deformed", "partitioned", None, None),
    ("partitioned lin", "LinearVLM in the FSI loop", "partitioned_linear", None, None),
    ("rom", f"LinearVLM ROM, {LFL_MODES} modes/side", "rom", LFL_MODES, None),
    ("rom exact", "LinearVLM ROM, all modes (1 run)", "rom", None, 1),
)


def oas_analysis(om, flight: dict, alpha_deg: float, compressible: bool = True, stiffness_scale: float = 1.0):
    """One timed OAS aerostructural analysis of the CRM wing; ``(result, OASWing)`` or ``(reason, None)``."""
    prob = oas_problem(om, N_SPAN, N_CHORD, alpha_deg, flight["V"], flight["rho"], flight["a"], flight["mach"],
                       compressible=compressible)
    prob.oas_surface["E"] *= stiffness_scale  # read by the components at setup
    prob.oas_surface["G"] *= stiffness_scale
    t0 = time.perf_counter()
    prob.setup()
    prob.set_solver_print(level=-1)
    prob.final_setup()
    t1 = time.perf_counter()
    try:
        prob.run_model()
    except om.AnalysisError as err:
        return f"OAS coupling did not converge: {err}", None
    t2 = time.perf_counter()
    out = {"setup": t1 - t0, "run": t2 - t1, "total": t2 - t0,
           "iterations": prob.model.AS_point_0.coupled.nonlinear_solver._iter_count,
           "lift": float(prob.get_val("AS_point_0.wing_perf.L")[0]),
           "tip": float(prob.get_val("AS_point_0.coupled.wing.disp")[0, 2])}
    return out, OASWing.from_oas(prob, prob.oas_surface)


def trimopt_analysis(wing: OASWing, flight: dict, alpha_deg: float, route: str, n_modes=None,
                     mach: float | None = None) -> dict:
    """trimopt's elastic analysis of the OAS wing (build timed as "setup", the analysis as "run")."""
    mach = flight["mach"] if mach is None else mach
    model = build_model(wing, mach, flight["rho"], route, n_modes)
    out = analyse(model, math.radians(alpha_deg), flight["V"], mach)
    out.update(setup=model.setup_time, total=model.setup_time + out["run"], mesh_offset=model.mesh_offset,
               modes=None if model.rom is None else model.rom.n_modes // 2)
    return out


def _median_row(runs: list) -> dict:
    row = dict(runs[-1])
    for key in ("setup", "run", "total"):
        row[key] = statistics.median(r[key] for r in runs)
    row["n_runs"] = len(runs)
    return row


def like_for_like(flight: dict, repeats: int = 3, diagnose: bool = False) -> int:
    """Print the like-for-like table: OAS's CRM wing and tube by OAS and by trimopt, fixed alpha, no trim."""
    import openmdao.api as om

    alpha = OAS_ALPHA_DEG
    oas_runs, runs = [], {c[0]: [] for c in LFL_CONFIGS}
    wing = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k in range(repeats):  # interleaved: OAS, then every trimopt row, per repeat
            res, w = oas_analysis(om, flight, alpha)
            if w is None:
                print(f"\nlike for like: {res}")
                return 0
            oas_runs.append(res)
            wing = wing or w
            for label, _, route, modes, n_timed in LFL_CONFIGS:
                if n_timed is None or k < n_timed:
                    runs[label].append(trimopt_analysis(wing, flight, alpha, route, modes))
    oas = _median_row(oas_runs)
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    threads = " ".join(f"{v}={os.environ.get(v, 'unset')}" for v in
                       ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "TRIMOPT_NUM_THREADS"))
    first = runs[LFL_CONFIGS[0][0]][0]
    A, Iy, J = wing.section_properties()
    print("\n=== LIKE FOR LIKE (issue 15, item 4): OpenAeroStruct's own CRM wing and tube spar, analysed by OAS and "
          "by trimopt ===")
    print(f"ONE elastic analysis at fixed alpha = {alpha:g} deg (no trim), Ma {flight['mach']:.2f} (OAS "
          f"compressible=True: its Prandtl-Glauert VLM), V {flight['V']:.1f} m/s, rho {flight['rho']:.4f} kg/m^3")
    print(f"same jig mesh: OAS generate_mesh 'CRM', {N_SPAN} x {N_CHORD} panels per side, cosine both ways "
          f"(trimopt: one Section per OAS station, lattice corners = the OAS mesh points; its own strips lie "
          f"within {first['mesh_offset']:.3f} m)")
    print(f"same tube: {wing.nodes_g.shape[0]} FEM nodes per side at OAS's fem_origin (0.35 c), per "
          f"element EI = E Iy ({wing.E * Iy.min():.3g}..{wing.E * Iy.max():.3g} N m^2), GJ = G J, EA = E A from "
          f"OAS's radius and wall thickness, root clamped; no weight relief")
    print(f"medians of {repeats} interleaved runs ('rom exact': 1 run); load average {load}; {threads}")
    print(f"{'code':>8} {'configuration':<50} {'setup s':>8} {'run s':>7} {'total s':>8} {'iter':>4} "
          f"{'lift MN':>8} {'dL %':>6} {'tip m':>7} {'dtip %':>6} {'OAS/trimopt: with setup':>24} {'w/o':>7}")
    print(f"{'OAS':>8} {'NLBGS + Aitken, tube FEM':<50} {oas['setup']:8.2f} {oas['run']:7.2f} {oas['total']:8.2f} "
          f"{oas['iterations']:4d} {oas['lift'] / 1e6:8.4f} {'':>6} {oas['tip']:7.4f}")
    ratios = {}
    for label, detail, *_ in LFL_CONFIGS:
        r = _median_row(runs[label])
        ratios[label] = (oas["total"] / r["total"], oas["run"] / r["run"])
        print(f"{'trimopt':>8} {label + ': ' + detail:<50} {r['setup']:8.3f} {r['run']:7.3f} {r['total']:8.3f} "
              f"{r['iterations']:4d} {r['lift'] / 1e6:8.4f} {100 * (r['lift'] / oas['lift'] - 1):+6.2f} "
              f"{r['tip']:7.4f} {100 * (r['tip'] / oas['tip'] - 1):+6.2f} {ratios[label][0]:24.1f} "
              f"{ratios[label][1]:7.1f}")
    print(f"{'':>8} iter: NLBGS / FSI coupling iterations (rom: one linear solve); setup: OAS setup + final_setup, "
          f"trimopt model build (lattice, beam, transfer, ROM matrices and CasADi Function; the partitioned "
          f"loops build their influence matrices inside the run, CallbackVLM one per coupling iteration); run: "
          f"run_model / analysis; tip: z displacement of the tip node")
    for label, (with_setup, _) in ratios.items():
        print(f"{'':>8} goal 'OAS / trimopt >= 20x with set-up', {label}: {'met' if with_setup >= 20 else 'NOT met'} "
              f"({with_setup:.1f}x)")
        record(f"OpenAeroStruct / trimopt with set-up, {label}", with_setup, 20.0, at_most=False)
    if diagnose:
        lfl_diagnose(om, flight, wing, oas, first)
    return 0


def lfl_diagnose(om, flight: dict, wing: OASWing, oas: dict, trim: dict) -> None:
    """Where the lift difference comes from: rigid (E, G x 1e6) and incompressible OAS vs trimopt, one run each."""
    alpha = OAS_ALPHA_DEG
    print(f"\ndiagnosis (one run each; lift in MN, trimopt vs OAS in %; rigid: E and G x {LFL_RIGID_SCALE:g})")
    print(f"{'case':<26} {'OAS':>8} {'CallbackVLM':>12} {'%':>6} {'LinearVLM':>10} {'%':>6} {'OAS tip m':>10} "
          f"{'trimopt tip m':>14}")
    cases = [("elastic, Ma 0.85", True, 1.0), ("rigid, Ma 0.85", True, LFL_RIGID_SCALE),
             ("elastic, incompressible", False, 1.0), ("rigid, incompressible", False, LFL_RIGID_SCALE)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, compressible, scale in cases:
            if scale == 1.0 and compressible:
                o, w = oas, wing
            else:
                o, w = oas_analysis(om, flight, alpha, compressible=compressible, stiffness_scale=scale)
                if w is None:
                    print(f"{name:<26} {o}")
                    continue
            mach = flight["mach"] if compressible else 0.0
            t = trimopt_analysis(w, flight, alpha, "partitioned", mach=mach)
            tl = trimopt_analysis(w, flight, alpha, "partitioned_linear", mach=mach)
            print(f"{name:<26} {o['lift'] / 1e6:8.4f} {t['lift'] / 1e6:12.4f} {100 * (t['lift'] / o['lift'] - 1):+6.2f} "
                  f"{tl['lift'] / 1e6:10.4f} {100 * (tl['lift'] / o['lift'] - 1):+6.2f} {o['tip']:10.3g} "
                  f"{t['tip']:14.3g}")
            if scale != 1.0:  # the rigid wing, two formulation checks on trimopt's side
                beta = math.sqrt(1.0 - flight["mach"] ** 2) if compressible else 1.0
                checks = [("  wake along free stream", wind_frame(w, math.radians(alpha)), mach, 1.0)]
                if compressible:
                    checks.append(("  OAS's PG transform", wind_frame(w, math.radians(alpha), beta), 0.0, beta**-3))
                for label, wt, m, factor in checks:
                    t = trimopt_analysis(wt, flight, 0.0, "partitioned", mach=m)
                    tl = trimopt_analysis(wt, flight, 0.0, "partitioned_linear", mach=m)
                    lt, ll = factor * t["lift"], factor * tl["lift"]
                    print(f"{label:<26} {'':>8} {lt / 1e6:12.4f} {100 * (lt / o['lift'] - 1):+6.2f} {ll / 1e6:10.4f} "
                          f"{100 * (ll / o['lift'] - 1):+6.2f}")
    print("  wake along free stream: trimopt on the wing pitched by alpha and flown at 0 (trailing legs along the free "
          "stream as OAS's, not along x_g);")
    print("  OAS's PG transform: trimopt's incompressible VLM on OAS's Prandtl-Glauert domain (wind axes, y and z "
          "times beta), lift / beta^3")


# ------------------------------------------------------------------------------------------------- table
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true", help="also the 61-node beam with all modes (~1 min)")
    parser.add_argument("--no-oas", action="store_true", help="skip OpenAeroStruct")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved runs of the like-for-like case")
    parser.add_argument("--diagnose", action="store_true",
                        help="like for like: also rigid and incompressible OAS runs (where lift differences come from)")
    parser.add_argument("--like-for-like-only", action="store_true", help="only the like-for-like case")
    args = parser.parse_args([] if argv is None and __name__ != "__main__" else argv)

    full = {"model.n_modes": None}  # the case file ships 60 modes per side; None: the full basis
    runs = [("rom", "24x8, beam 25 nodes, all modes", ROM_CASE, full),
            ("rom", "24x8, beam 25 nodes, as shipped", ROM_CASE, None),
            ("rom", f"24x8, beam 25 nodes, {ROM_MODES} modes/side", ROM_CASE, {"model.n_modes": ROM_MODES}),
            ("partitioned", "24x8, beam 25 nodes, FD Newton", PARTITIONED_CASE, None),
            ("rom 60x8", "beam 25 nodes, all modes", ROM_CASE, {**wing_overrides(N_SPAN, N_CHORD), **full}),
            ("rom 60x8", f"beam {OAS_NODES} nodes, {TRUNCATED_MODES} modes/side", ROM_CASE,
             wing_overrides(N_SPAN, N_CHORD, OAS_NODES, TRUNCATED_MODES))]
    if args.full:
        runs.append(("rom 60x8", f"beam {OAS_NODES} nodes, all modes", ROM_CASE,
                     {**wing_overrides(N_SPAN, N_CHORD, OAS_NODES), **full}))
    # untimed warm-up (imports, CasADi, BLAS threads, first-touch memory), then one timed run of each
    warm = load_case(ROM_CASE, overrides={"model.n_modes": ROM_MODES})
    warm.run("newton")
    if args.like_for_like_only:
        if args.no_oas:
            print("like for like: skipped (--no-oas)")
            return 0
        cond = warm.condition
        return like_for_like({"V": cond.V, "rho": cond.rho, "a": cond.a, "mach": cond.mach}, args.repeats,
                             args.diagnose)
    rows = []
    for label, detail, path, overrides in runs:
        rows.append((label, detail, run_trimopt(path, overrides)))
    oas = "skipped (--no-oas)" if args.no_oas else run_oas(rows[0][2])

    print("trimopt elastic trims (Ma 0.85, 10 km, CL 0.46, Cm 0; trim z = [alpha, eta]); OAS one analysis at "
          f"alpha = {OAS_ALPHA_DEG:g} deg")
    print(f"{'run':>12} {'configuration':<32} {'panels':>6} {'modes':>5} {'iter':>4} {'FSI':>4} {'build s':>8} "
          f"{'trim s':>7} {'total s':>8} {'alpha deg':>9} {'tip m':>6}")
    for label, detail, row in rows:
        modes, fsi = str(row.get("modes", "-")), str(row.get("fsi", "-"))
        flag = "" if row["success"] else "  (not converged)"
        print(f"{label:>12} {detail:<32} {row['panels']:6d} {modes:>5} {row['iterations']:4d} {fsi:>4} "
              f"{row['build']:8.2f} {row['trim']:7.2f} {row['total']:8.2f} {row['alpha_deg']:9.4f} "
              f"{row.get('tip', math.nan):6.2f}{flag}")
    part = next(r for label, _, r in rows if label == "partitioned")
    print(f"{'':>12} iter = Newton iterations; FSI = partitioned FSI solves (coupled analyses), "
          f"{part.get('coupling', -1)} coupling iterations (VLM solves) in all")
    if isinstance(oas, str):
        print(f"\nOpenAeroStruct: {oas}")
        return 0
    print(f"\nOpenAeroStruct {N_SPAN}x{N_CHORD} CRM half wing (symmetry: {oas['panels']} panels), tube FEM "
          f"{OAS_NODES} nodes, NonlinearBlockGS + Aitken, alpha {OAS_ALPHA_DEG:g} deg:")
    print(f"{'':>12} setup {oas['setup']:.2f} s + final_setup {oas['final_setup']:.2f} s, run_model "
          f"{oas['run']:.2f} s ({oas['iterations']} NLBGS iterations); re-run at alpha + 0.5 deg "
          f"{oas['rerun']:.2f} s ({oas['rerun_iterations']} iterations)")
    print(f"{'':>12} lift {oas['lift'] / 1e6:.2f} MN (trimopt trim: {rows[0][2]['lift'] / 1e6:.2f} MN incl. "
          f"tail), tip deflection {oas['tip']:.2f} m, wing structural mass {oas['mass'] / 1e3:.1f} t")
    oas_total = oas["setup"] + oas["final_setup"] + oas["run"]
    print(f"\n{'OAS time / trimopt time (> 1: trimopt faster)':<46} {'with setup':>10} {'w/o setup':>10} "
          f"{'vs re-run':>10}")
    print(f"{'':>12} with setup: OAS setup + final_setup + run_model vs build + trim; w/o: run_model vs trim;")
    print(f"{'':>12} vs re-run: the warm OAS re-run vs trim")
    for label, detail, row in rows:
        print(f"{label + ' (' + detail + ')':<46} {oas_total / row['total']:10.2f} {oas['run'] / row['trim']:10.2f} "
              f"{oas['rerun'] / row['trim']:10.2f}")
    print("target 'ROM elastic trim >= 10x faster than one OAS analysis at fixed alpha':")
    for label, detail, row in rows:
        if label.startswith("rom"):
            with_setup, without = oas_total / row["total"], oas["run"] / row["trim"]
            print(f"{label + ' (' + detail + ')':<46} with setup {'met' if with_setup >= 10 else 'NOT met':>7} "
                  f"({with_setup:.1f}x), without {'met' if without >= 10 else 'NOT met':>7} ({without:.1f}x)")
    return like_for_like(rows[0][2], args.repeats, args.diagnose)


if __name__ == "__main__":
    raise SystemExit(main())
