"""Beam vs CalculiX shell wing box: the elastic cruise trim of the transport with both structures.

Runs ``transport_cruise_elastic.toml`` (the ``[structure]`` beam in process) and
``transport_cruise_elastic_calculix.toml`` (the stiffness-matched shell box in ccx, once per coupling
iteration), and with ``--rom`` both on the reduced-order route (the CalculiX flexibility comes from
one 225-step ccx run, cached). Plots, at the trimmed states, the deflection of the elastic axis, the
streamwise twist of the ribs and the spanwise load ``c·cl``, plus the trimmed α and η; writes the
numbers (and the count of ccx runs) to a JSON file next to the figure.

Usage: ``python scripts/beam_vs_shell.py [--rom] [--output out/beam_vs_shell.png]`` (needs ``ccx``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from trimopt.case import load_case
from trimopt.plots import save_figure

ROOT = Path(__file__).resolve().parent.parent
CASES = ROOT / "models" / "cases"


def rib_shape(points_g, u_g, point_nodes):
    """Span y (n,), axis deflection w (n,) [m] and streamwise twist (n,) [rad] per rib (LE, axis, TE points)."""
    ribs = np.unique(point_nodes)
    y, w, tw = [], [], []
    for r in ribs:
        idx = np.flatnonzero(point_nodes == r)
        P, u = points_g[idx], u_g[idx]
        le, te = idx[np.argmin(P[:, 0])] - idx[0], idx[np.argmax(P[:, 0])] - idx[0]
        mid = np.argsort(P[:, 0])[len(idx) // 2]
        c0 = (P[te] - P[le])[[0, 2]]
        c1 = c0 + (u[te] - u[le])[[0, 2]]
        y.append(P[mid, 1])
        w.append(u[mid, 2])
        tw.append(-np.arctan2(c0[0] * c1[1] - c0[1] * c1[0], c0 @ c1))
    return np.array(y), np.array(w), np.array(tw)


def run_case(path, label, overrides=None):
    t0 = time.perf_counter()
    case = load_case(path, overrides=overrides or {})
    result = case.run()
    aero = case.model.aero
    out = {"label": label, "status": result.status.value, "alpha_deg": float(np.degrees(result.inputs["alpha"])),
           "eta_deg": float(np.degrees(result.inputs["eta"])), "iterations": result.iterations,
           "evaluations": dict(result.evaluations), "time_s": time.perf_counter() - t0}
    structure = aero.coupling.beam
    pts = structure.spec.points_g
    if hasattr(aero, "results"):  # partitioned: the equilibrium of the returned point
        res = aero.last_result
        u = res.point_displacements_g[0]
        strip = res.loads.strip(aero.coupling.surface)
        sel = strip.side > 0
        out.update(spanwise_y=strip.y[sel].tolist(), spanwise_cl_c=strip.cl_c[sel].tolist(),
                   fsi_solves=aero.n_loads_evaluations, coupling_iterations=aero.n_coupling_iterations,
                   cold_solve_iterations=aero.results[0].iterations)
    else:  # rom
        from trimopt.aero.base import STATE_NAMES

        st = np.array([result.inputs.get(n, 0.0) for n in STATE_NAMES])
        ctl = np.array([result.inputs.get(n, 0.0) for n in aero.control_names])
        u = aero.deformation(st, ctl, result.inputs["V"], case.condition.mach)[aero.coupling.sides.index(1)]
    y, w, tw = rib_shape(pts, u, structure.spec.point_nodes)
    out.update(y=y.tolist(), w=w.tolist(), twist_deg=np.degrees(tw).tolist())
    if hasattr(structure, "n_runs"):
        out["ccx_runs"] = structure.n_runs  # rom: 1 (the multi-step flexibility run), 0 when it was cached
    if "fsi_solves" in out:
        n = result.iterations
        n_in = len(case.problem.trim_inputs)
        # no cache, no warm start, no Broyden, both wing halves solved: a cold FSI solve for the residual
        # and each forward-difference column of every Newton iteration, and one for the final
        # re-evaluation, two structure runs per coupling iteration
        out["naive_runs"] = ((1 + n_in) * n + 1) * out["cold_solve_iterations"] * len(aero.coupling.sides)
        out["structure_solves"] = getattr(structure, "n_solves", None)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rom", action="store_true", help="also trim on the reduced-order route (ccx flexibility)")
    parser.add_argument("--output", default=str(ROOT / "out" / "beam_vs_shell.png"))
    args = parser.parse_args(argv)

    # the beam's first FSI solve from the undeformed mesh, as the shell's (whose structure program has no
    # linear stand-in): like for like, and the cold solve of the naive count
    runs = [run_case(CASES / "transport_cruise_elastic.toml", "beam, partitioned", {"coupling.predictor": "none"}),
            run_case(CASES / "transport_cruise_elastic_calculix.toml", "CalculiX shell box, partitioned")]
    if args.rom:
        runs += [run_case(CASES / "transport_cruise_elastic_rom.toml", "beam, ROM"),
                 run_case(CASES / "transport_cruise_elastic_calculix.toml", "CalculiX shell box, ROM",
                          {"model.route": "rom", "newton.jacobian": "ad", "newton.jacobian_update": "none",
                           "newton.tol_quality": 1e-10})]

    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    (ax_w, ax_t), (ax_l, ax_a) = axes
    styles = {"beam, partitioned": ("C0", "-", "o"), "CalculiX shell box, partitioned": ("C3", "--", "s"),
              "beam, ROM": ("C0", ":", "^"), "CalculiX shell box, ROM": ("C3", "-.", "v")}
    for r in runs:
        col, ls, mk = styles[r["label"]]
        ax_w.plot(r["y"], r["w"], color=col, ls=ls, marker=mk, ms=3, label=r["label"])
        ax_t.plot(r["y"], r["twist_deg"], color=col, ls=ls, marker=mk, ms=3, label=r["label"])
        if "spanwise_y" in r:
            ax_l.plot(r["spanwise_y"], r["spanwise_cl_c"], color=col, ls=ls, label=r["label"])
    ax_w.set(xlabel="span y [m]", ylabel="deflection of the elastic axis w [m]",
             title="Wing deflection at the elastic trim (Ma 0.85, 10 km, CL 0.46)")
    ax_t.set(xlabel="span y [m]", ylabel="streamwise twist of the rib [deg] (nose up +)",
             title="Elastic twist (LE-TE chord pitch, bending wash-out included)")
    ax_l.set(xlabel="span y [m]", ylabel="spanwise load c·cl [m]", title="Spanwise load (partitioned routes)")
    for ax in (ax_w, ax_t, ax_l):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    x = np.arange(len(runs))
    a = np.array([r["alpha_deg"] for r in runs])
    e = np.array([r["eta_deg"] for r in runs])
    ax_a.bar(x - 0.2, a, 0.4, label="α [deg]", color="C2")
    ax_a.bar(x + 0.2, e, 0.4, label="η [deg]", color="C1")
    for i in range(len(runs)):
        ax_a.text(x[i] - 0.2, a[i], f"{a[i]:.3f}", ha="center", va="bottom", fontsize=8)
        ax_a.text(x[i] + 0.2, e[i], f"{e[i]:.3f}", ha="center", va="bottom", fontsize=8)
    ax_a.set_xticks(x, [r["label"].replace(", ", "\n").replace("ROM", "ROM (linear aero)") for r in runs],
                    fontsize=8)
    ax_a.set(ylabel="trimmed angle [deg]", title="Trimmed α and tail incidence η", ylim=(0, 1.2 * max(a.max(), e.max())))
    ax_a.legend(fontsize=8, loc="lower right")
    shell = runs[1]
    fig.text(0.5, 0.005, f"shell − beam: Δα = {runs[1]['alpha_deg'] - runs[0]['alpha_deg']:+.4f}°, "
             f"Δη = {runs[1]['eta_deg'] - runs[0]['eta_deg']:+.4f}°;  ccx runs per trim: {shell.get('ccx_runs')} "
             f"(naive: {shell.get('naive_runs')})", ha="center", fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    out = save_figure(fig, args.output)
    summary = out.with_suffix(".json")
    summary.write_text(json.dumps(runs, indent=1))
    print(f"wrote {summary}")
    for r in runs:  # (the ROM's ccx runs: 1 multi-step run, or 0 with the flexibility from the cache)
        print(f"{r['label']:34s} alpha {r['alpha_deg']:.4f} deg  eta {r['eta_deg']:.4f} deg  "
              f"tip w {r['w'][-1]:.4f} m  tip twist {r['twist_deg'][-1]:.3f} deg  ccx runs {r.get('ccx_runs', '-')}"
              f"  naive {r.get('naive_runs', '-')}  {r['time_s']:.1f} s")


if __name__ == "__main__":
    main()
