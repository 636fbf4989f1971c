"""Reproduce the paper's Figure 2 (right): CL and Cm over the trim iterations of the rigid transport,
plus the vortex lattice of the trimmed aircraft coloured by ΔCp (planform, 3-D and side view, tail at
its trim angle).

Case: ``models/cases/transport_cruise.toml`` (Ma 0.85, 10 km, ĈL = 0.46, Ĉm = 0).
Usage: ``python scripts/paper_fig2.py [--case FILE] [--output out/paper_fig2.png]``
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from trimopt.case import load_case  # noqa: E402
from trimopt.plots import plot_lattice_3d, plot_lattice_cp, plot_trim_history, save_figure  # noqa: E402
from trimopt.post.state import trimmed_state  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default=str(ROOT / "models/cases/transport_cruise.toml"))
    parser.add_argument("--output", default=str(ROOT / "out/paper_fig2.png"))
    args = parser.parse_args(argv)

    case = load_case(args.case)
    result = case.run("newton")
    state = trimmed_state(case, result)
    lattice = state.lattice
    lim = float(np.ceil(4 * np.percentile(np.abs(state.delta_cp), 99)) / 4)  # symmetric colour range
    fig = plt.figure(figsize=(15, 9.5))
    gs = fig.add_gridspec(3, 3, width_ratios=[1.0, 1.25, 1.45], height_ratios=[1, 1, 0.8])
    ax_cl, ax_cm = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0])
    plot_trim_history([ax_cl, ax_cm], result, ["CL", "Cm"])
    ax_cl.set_title("trim outputs (dashed: goal values)")
    ax_top = fig.add_subplot(gs[0:2, 1])
    coll = plot_lattice_cp(ax_top, lattice, state.delta_cp, view="top", vmin=-lim, vmax=lim)
    ax_top.set_title(f"planform, {lattice.n_panels} panels")
    ax_3d = fig.add_subplot(gs[0:2, 2], projection="3d")
    plot_lattice_3d(ax_3d, lattice, state.delta_cp, vmin=-lim, vmax=lim)
    ax_3d.zaxis.set_major_locator(MaxNLocator(3))
    ax_3d.set_title("3-D view (equal scales)")
    ax_side = fig.add_subplot(gs[2, 1:3])
    plot_lattice_cp(ax_side, lattice, state.delta_cp, view="side", vmin=-lim, vmax=lim, linewidth=0.05)
    ax_side.set_title("side view from port, nose to the left (tail at its trim angle η, equal scales)")
    cax = fig.add_subplot(gs[2, 0])
    cax.set_visible(False)
    fig.colorbar(coll, ax=cax, orientation="horizontal", fraction=0.5, aspect=18, extend="both",
                 label="ΔCp = Cp,lower − Cp,upper (lift per area / q̄)\narrows: values beyond the range shown")
    verdict = "trimmed" if result.success else f"NOT trimmed ({result.status.value})"
    fig.suptitle(f"{case.name}: {verdict}, α = {math.degrees(result.inputs['alpha']):.3f}°, "
                 f"η = {math.degrees(result.inputs['eta']):.3f}°, CL = {result.outputs['CL']:.6f}, "
                 f"Cm = {result.outputs['Cm']:.1e}, {result.iterations} trim iterations")
    fig.tight_layout()
    save_figure(fig, args.output)
    return 0 if result.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
