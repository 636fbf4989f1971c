"""Rigid versus elastic trim: the paper's comparison (§4, Fig. 4 and the drag remark).

:func:`compare_rigid_elastic` trims the same condition with the rigid and the elastic (partitioned)
model and returns the summary the paper discusses: α, η, CL, Cm, CD and the drag difference in
counts, tip deflection and twist, FSI solve counts, and the spanwise vertical force of both wings.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid as _trapezoid

from trimopt.aero.base import STATE_NAMES
from trimopt.aero.vlm import solve_vlm


def rigid_loads(case, result):
    """Distributed VLM loads of a rigid trimmed state (tail and controls really rotated)."""
    lattice = case.model.aircraft.aero.trimmed_lattice(result.inputs)
    alpha, beta, p, q, r = (result.inputs.get(n, 0.0) for n in STATE_NAMES)
    return solve_vlm(lattice, case.model.aircraft.reference, result.inputs["V"], alpha, beta, p, q, r,
                     mach=case.condition.mach, rho=case.condition.rho)


def elastic_loads(case, result):
    """Distributed loads of an elastic trimmed state (the FSI equilibrium there; a cache hit)."""
    aero = case.model.aero
    st = np.array([result.inputs.get(n, 0.0) for n in STATE_NAMES])
    u = np.array([result.inputs[n] for n in aero.control_names])
    return aero.solve(st, u, result.inputs["V"], case.condition.mach).loads


def spanwise_vertical_force(loads, surface: str):
    """Starboard ``(eta, f_z)``: vertical force per unit span [N/m] from root (0) to tip (1)."""
    strip = loads.strip(surface)
    mask = np.asarray(strip.side) > 0
    eta, f = np.asarray(strip.eta)[mask], np.asarray(strip.force_vertical)[mask]
    order = np.argsort(eta)
    return eta[order], f[order]


def load_centroid(eta, f) -> float:
    """Spanwise centroid of a load distribution, as a fraction of the semi-span."""
    return float(_trapezoid(eta * f, eta) / _trapezoid(f, eta))


def compare_rigid_elastic(rigid_case, elastic_case, solver: str = "newton") -> dict:
    """Trim both cases and summarise them (see the module docstring).

    Returns
    -------
    dict
        ``rigid``/``elastic`` rows (alpha_deg, eta_deg, CL, Cm, CD, iterations …), ``delta_CD_counts``,
        ``trends`` (the paper's four elastic trends, each True/False), ``spanwise`` data and the results.
    """
    surface = elastic_case.model.aero.coupling.surface
    rows, spans, results = {}, {}, {}
    for label, case in (("rigid", rigid_case), ("elastic", elastic_case)):
        r = case.run(solver)
        results[label] = r
        loads = elastic_loads(case, r) if label == "elastic" else rigid_loads(case, r)
        eta, f = spanwise_vertical_force(loads, surface)
        spans[label] = {"eta": eta.tolist(), "force_vertical": f.tolist()}
        row = {"success": r.success, "alpha_deg": math.degrees(r.inputs["alpha"]),
               "eta_deg": math.degrees(r.inputs["eta"]), "CL": r.outputs["CL"], "Cm": r.outputs["Cm"],
               "CD": r.outputs["CD"], "iterations": r.iterations, "load_centroid": load_centroid(eta, f),
               "fsi_solves": 0, "coupling_iterations": 0, "tip_deflection": 0.0, "tip_twist_deg": 0.0}
        if "coupling" in r.extra:
            c = r.extra["coupling"]
            row.update(fsi_solves=c["fsi_solves"], coupling_iterations=c["coupling_iterations"],
                       tip_deflection=c.get("tip_deflection", 0.0),
                       tip_twist_deg=math.degrees(c.get("tip_twist", 0.0)))
        rows[label] = row
    R, E = rows["rigid"], rows["elastic"]
    trends = {
        "alpha_higher": E["alpha_deg"] > R["alpha_deg"],
        "tail_angle_magnitude_higher": abs(E["eta_deg"]) > abs(R["eta_deg"]),
        "load_towards_root": E["load_centroid"] < R["load_centroid"],
        "drag_higher": E["CD"] > R["CD"],
    }
    semi_span = float(np.max(np.abs(elastic_case.model.aero.coupling.struct_points_g[:, 1])))
    return {"rigid": R, "elastic": E, "delta_CD_counts": 1e4 * (E["CD"] - R["CD"]), "trends": trends,
            "tip_deflection_fraction": E["tip_deflection"] / semi_span, "spanwise": spans, "results": results}


def format_summary(summary: dict) -> str:
    """The comparison as a Markdown table."""
    R, E = summary["rigid"], summary["elastic"]
    lines = ["| quantity | rigid | elastic |", "|---|---|---|"]
    for key, fmt in (("alpha_deg", "{:.4f}"), ("eta_deg", "{:.4f}"), ("CL", "{:.6f}"), ("Cm", "{:.2e}"),
                     ("CD", "{:.6f}"), ("load_centroid", "{:.4f}"), ("tip_deflection", "{:.3f} m"),
                     ("tip_twist_deg", "{:.3f}"), ("iterations", "{}"), ("fsi_solves", "{}"),
                     ("coupling_iterations", "{}")):
        name = "tip_twist_deg (about the elastic axis)" if key == "tip_twist_deg" else key
        lines.append(f"| {name} | {fmt.format(R[key])} | {fmt.format(E[key])} |")
    lines.append(f"| ΔCD elastic − rigid | | {summary['delta_CD_counts']:.1f} counts |")
    lines.append(f"| tip deflection / semi-span | | {100 * summary['tip_deflection_fraction']:.2f} % |")
    lines.append("")
    lines.append("paper trends (elastic vs rigid): " + ", ".join(
        f"{k} {'✓' if v else '✗'}" for k, v in summary["trends"].items()))
    return "\n".join(lines)
