"""Reproduce the paper's Figure 4 and its rigid-vs-elastic findings on the CRM-class transport.

Left: convergence of trim inputs (α, η) and outputs (CL, Cm) for the rigid and the elastic wing.
Right, along the span of the trimmed wing, rigid vs elastic (0 % root, 100 % tip): vertical force per
unit span, bending moment about the elastic axis, bending deflection and elastic twist of the beam.
Also prints (and writes as Markdown and JSON) the summary table: α, η, CL, Cm, CD, the drag difference
in counts, tip deflection and twist, FSI solves.

Cases: ``models/cases/transport_cruise.toml`` and ``…_elastic.toml`` (Ma 0.85, 10 km, ĈL = 0.46, Ĉm = 0).
Usage: ``python scripts/paper_fig4.py [--output out/paper_fig4.png]``
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from trimopt.case import load_case  # noqa: E402
from trimopt.plots import plot_beam_deflection, plot_section_loads, plot_trim_history, save_figure  # noqa: E402
from trimopt.post.state import trimmed_state  # noqa: E402
from trimopt.study.compare import compare_rigid_elastic, format_summary  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rigid", default=str(ROOT / "models/cases/transport_cruise.toml"))
    parser.add_argument("--elastic", default=str(ROOT / "models/cases/transport_cruise_elastic.toml"))
    parser.add_argument("--output", default=str(ROOT / "out/paper_fig4.png"))
    args = parser.parse_args(argv)

    t0 = time.perf_counter()
    rigid_case, elastic_case = load_case(args.rigid), load_case(args.elastic)
    print(f"paper_fig4: cases loaded ({time.perf_counter() - t0:.1f} s); trimming rigid, then elastic "
          "(partitioned FSI in every trim iteration) …", flush=True)
    summary = compare_rigid_elastic(rigid_case, elastic_case)
    results = summary.pop("results")
    print(f"paper_fig4: both trimmed ({time.perf_counter() - t0:.1f} s); section loads and beam deflection …",
          flush=True)
    states = {"rigid": trimmed_state(rigid_case, results["rigid"]),
              "elastic": trimmed_state(elastic_case, results["elastic"])}
    fig = plt.figure(figsize=(16, 8))
    axes = [fig.add_subplot(2, 4, i) for i in (1, 2, 5, 6)]
    for label, marker in (("rigid", "o"), ("elastic", "s")):
        plot_trim_history(axes, results[label], ["alpha", "eta", "CL", "Cm"], label=label, marker=marker)
    axes[0].legend()
    axes[0].set_title("trim inputs")
    axes[2].set_title("trim outputs (dashed: goal)")
    styles = {"rigid": dict(color="C0"), "elastic": dict(color="C1")}
    ax = fig.add_subplot(2, 4, 3)
    for label in ("rigid", "elastic"):
        sp = summary["spanwise"][label]
        ax.plot([100 * e for e in sp["eta"]], [f / 1e3 for f in sp["force_vertical"]], label=label, **styles[label])
    ax.set_xlabel("span position y/s [% semi-span]")
    ax.set_ylabel("vertical force per unit span [kN/m]")
    ax.set_title("spanwise lift")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax_m = fig.add_subplot(2, 4, 4)
    plot_section_loads([ax_m], states, surface="wing", quantities=("bending",), styles=styles)
    ax_m.set_title("bending moment about the elastic axis")
    ax_w, ax_t = fig.add_subplot(2, 4, 7), fig.add_subplot(2, 4, 8)
    rigid_line = {"rigid": dict(color="C0")}
    for a in (ax_w, ax_t):
        a.axhline(0.0, label="rigid (no deformation)", **rigid_line["rigid"])
    plot_beam_deflection(ax_w, ax_t, {"elastic": states["elastic"]}, styles=styles)
    ax_w.set_title("bending deflection of the elastic axis")
    ax_t.set_title("elastic twist (washout < 0)")
    ax_w.legend()
    ax_t.legend(fontsize=8)
    R, E = summary["rigid"], summary["elastic"]
    fig.suptitle(f"rigid vs elastic: α {R['alpha_deg']:.3f}° → {E['alpha_deg']:.3f}°, η {R['eta_deg']:.3f}° → "
                 f"{E['eta_deg']:.3f}°, ΔCD = {summary['delta_CD_counts']:.1f} counts (the paper's RANS wing: about "
                 f"7), tip deflection "
                 f"{E['tip_deflection']:.2f} m ({100 * summary['tip_deflection_fraction']:.1f} % semi-span)")
    fig.tight_layout()
    out = save_figure(fig, args.output)
    table = format_summary(summary)
    print(table)
    out.with_name("rigid_vs_elastic.md").write_text(table + "\n")
    payload = {**summary, "elastic_inputs": results["elastic"].inputs, "rigid_inputs": results["rigid"].inputs}
    out.with_name("rigid_vs_elastic.json").write_text(json.dumps(payload, indent=2, default=float))
    print(f"wrote {out.with_name('rigid_vs_elastic.md')}")
    return 0 if all(r.success for r in results.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
