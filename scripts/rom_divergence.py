"""Elastic/rigid lift ratio and tip twist against dynamic pressure, up to divergence or Mach 1 (issue 5).

Left: the straight elastic wing of ``models/straight_wing.toml`` — the reduced-order model on the VLM
and the strip-theory closed form ``tan(λs)/(λs)``, each up to its divergence pressure.
Right: the CRM-class transport's elastic wing (route "rom") at its cruise angle of attack: lift ratio
and streamwise tip twist against q̄ up to 1.5 times the q̄ of Mach 1 at 10 km (the subsonic model ends
there; its divergence root lies far beyond, at Mach 17.8, and is named in the title, not drawn), with the
cruise q̄ and Mach 1 marked.

The curves use the ``--modes`` most flexible modes per side (40 on the straight wing, 60 on the
transport: the lift ratio within 2e-6 and q_D within 1e-4 resp. 2e-3 of the full basis, 100x faster);
the divergence pressures in the titles are those of the full basis.

Usage: ``python scripts/rom_divergence.py [--output out/rom_divergence.png] [--modes 40 60]``
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import casadi as ca  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from trimopt.case import make_aero_model  # noqa: E402
from trimopt.flight.conditions import FlightCondition  # noqa: E402
from trimopt.io.model_file import load_aircraft  # noqa: E402
from trimopt.plots import save_figure  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def ratio_curve(rom, alpha, controls, rho, q_max, n=40):
    """(q, lift ratio, tip twist [rad]) at fixed α over 0 < q < q_max."""
    rig, ela = rom.variant("rigid").function(), rom.variant("restrained").function()
    st = [alpha, 0.0, 0.0, 0.0, 0.0]
    qs, ratios, twists = [], [], []
    for q in np.linspace(0.01, 0.98, n) * q_max:
        V = math.sqrt(2 * q / rho)
        ratios.append(float(ela(st, controls, V, 0)[0]) / float(rig(st, controls, V, 0)[0]))
        twists.append(rom.tip_deflection_twist(np.array(st), np.asarray(controls, float), V)[1])
        qs.append(q)
    return np.array(qs), np.array(ratios), np.array(twists)


def progress(t0, text):
    print(f"rom_divergence [{time.perf_counter() - t0:5.1f} s] {text}", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default=str(ROOT / "out/rom_divergence.png"))
    parser.add_argument("--modes", type=int, nargs=2, default=(40, 60), metavar=("STRAIGHT", "TRANSPORT"),
                        help="flexibility modes per side of the curves (0: the full basis)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(14, 5.4))

    wing = load_aircraft(ROOT / "models/straight_wing.toml")
    progress(t0, "straight wing: reduced-order model (full basis for q_D) …")
    qD = make_aero_model(wing, mach=0.0, rho=1.225, route="rom").divergence_qbar()
    rom = make_aero_model(wing, mach=0.0, rho=1.225, route="rom", n_modes=args.modes[0] or None)
    q, ratio, _ = ratio_curve(rom, 0.02, ca.DM(0, 1), 1.225, qD)
    progress(t0, f"straight wing: q_D = {qD / 1e3:.2f} kPa, lift-ratio curve done")
    GJ, c, s, a, e = 2.0e6, 2.0, 10.0, 2 * math.pi, 0.15
    q_strip = math.pi**2 * GJ / (4 * a * e * c**2 * s**2)
    qq = np.linspace(0.01, 0.98, 200) * q_strip
    ls = np.sqrt(qq * a * e * c**2 / GJ) * s
    ax1.plot(q / 1e3, ratio, label="VLM reduced-order model")
    ax1.plot(qq / 1e3, np.tan(ls) / ls, "--", label="strip theory tan(λs)/(λs)")
    ax1.axvline(qD / 1e3, color="C0", linestyle=":", label=f"q_D VLM ROM = {qD / 1e3:.1f} kPa")
    ax1.axvline(q_strip / 1e3, color="C1", linestyle=":", label=f"q_D strip theory = {q_strip / 1e3:.1f} kPa")
    ax1.set_ylim(0.9, 6)
    ax1.set_xlim(0, 1.05 * max(qD, q_strip) / 1e3)
    ax1.set_xlabel("dynamic pressure q̄ [kPa]")
    ax1.set_ylabel("elastic / rigid lift at fixed α [-]")
    ax1.set_title("straight wing, A = 10, e = 0.15 c, GJ = 2 MN m²")
    ax1.grid(True, alpha=0.3)
    ax1.legend(loc="upper left")

    ac = load_aircraft(ROOT / "models/transport.toml")
    cond = FlightCondition.from_mach(0.85, 10000.0)
    progress(t0, "transport: reduced-order model …")
    qD_t = make_aero_model(ac, mach=cond.mach, rho=cond.rho, route="rom").divergence_qbar()
    rom_t = make_aero_model(ac, mach=cond.mach, rho=cond.rho, route="rom", n_modes=args.modes[1] or None)
    controls = ca.DM([math.radians(2.0), 0, 0, 0])
    q_mach1 = 0.5 * cond.rho * cond.a**2
    q_max = min(qD_t, 1.5 * q_mach1)  # beyond Mach 1 the subsonic aerodynamics mean nothing
    q, ratio, twist = ratio_curve(rom_t, math.radians(1.5), controls, cond.rho, q_max, n=30)
    progress(t0, f"transport: q_D = {qD_t / 1e3:.0f} kPa, lift ratio and tip twist over {len(q)} pressures done")
    ax2.plot(q / 1e3, ratio, label="elastic / rigid CL")
    ax2.axvline(cond.qbar / 1e3, color="k", linestyle=":", label=f"cruise q̄ = {cond.qbar / 1e3:.1f} kPa (Mach 0.85)")
    ax2.axvline(q_mach1 / 1e3, color="0.5", linestyle="--",
                label=f"Mach 1 at 10 km: q̄ = {q_mach1 / 1e3:.1f} kPa (end of the subsonic model)")
    ax2.set_xlabel("dynamic pressure q̄ [kPa]")
    ax2.set_ylabel("elastic / rigid CL at α = 1.5° [-]")
    ax3 = ax2.twinx()
    ax3.plot(q / 1e3, np.degrees(twist), color="C1", label="streamwise tip twist (right axis)")
    ax3.set_ylabel("streamwise tip twist [deg]", color="C1")
    V_D = math.sqrt(2 * qD_t / cond.rho)
    off = qD_t > q.max()
    if off:  # the root lies outside the subsonic model: named, not drawn
        ax2.set_title(f"CRM-class transport wing (swept), 10 km: no divergence below Mach 1\n(the subsonic "
                      f"model's root, q̄ = {qD_t / 1e3:.0f} kPa at Mach {V_D / cond.a:.1f}, lies outside it)",
                      fontsize=10)
    else:
        ax2.set_title(f"CRM-class transport wing (swept), 10 km: q_D = {qD_t / 1e3:.1f} kPa "
                      f"({qD_t / cond.qbar:.1f}× cruise, Mach {V_D / cond.a:.2f})", fontsize=10)
        ax2.axvline(qD_t / 1e3, color="C3", linestyle=":", label=f"q_D = {qD_t / 1e3:.1f} kPa")
    ax2.grid(True, alpha=0.3)
    ax2.set_xlim(0, q_max / 1e3)
    ax2.legend(handles=ax2.lines + ax3.lines, loc="upper right", fontsize=8)  # the curves fall to the lower right
    fig.tight_layout()
    save_figure(fig, args.output)
    progress(t0, "done")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
