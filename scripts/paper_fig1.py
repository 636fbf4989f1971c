"""Reproduce the paper's Figure 1: convergence of trim inputs (left) and outputs (right).

The 4×4 cruise trim of the linear demo aircraft (``models/cases/linear_cruise.toml``):
z̃ = [α, η, Θ, T] and ỹ = [u̇, ẇ, q̇, γ] → 0, by the bounded SVD Newton method with a
finite-difference Jacobian, as in Michler & Heinrich §4.

Usage: ``python scripts/paper_fig1.py [--case FILE] [--output out/paper_fig1.png]``
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from trimopt.case import load_case  # noqa: E402
from trimopt.plots import save_figure  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default=str(ROOT / "models/cases/linear_cruise.toml"))
    parser.add_argument("--output", default=str(ROOT / "out/paper_fig1.png"))
    args = parser.parse_args(argv)

    case = load_case(args.case)
    result = case.run("newton")
    hist = result.history
    k = [h.k for h in hist]

    fig, (ax_ang, ax_T, ax_out) = plt.subplots(1, 3, figsize=(15, 4.4))
    # angles on one axis; Θ = α + γ equals α in level flight, so it is drawn dashed with open markers
    styles = {"alpha": dict(marker="o", linestyle="-", markersize=6),
              "theta": dict(marker="o", linestyle="--", markersize=11, markerfacecolor="none", linewidth=2.2),
              "eta": dict(marker="s", linestyle="-", markersize=6)}
    symbols = {"alpha": "α", "theta": "Θ", "eta": "η"}
    for name in result.trim_inputs:
        values = [h.z[name] for h in hist]
        if name == "thrust":
            ax_T.plot(k, [v / result.inputs[name] for v in values], "o-", color="C3",
                      label=f"T / T_trim (T_trim = {result.inputs[name] / 1e3:.2f} kN)")
            continue
        label = f"{symbols.get(name, name)} [deg]"
        if name == "theta" and abs(result.inputs["theta"] - result.inputs["alpha"]) < 1e-9:
            label += " (= α: γ = 0)"
        ax_ang.plot(k, [math.degrees(v) for v in values], label=label, **styles.get(name, dict(marker="^")))
    ax_ang.set_ylabel("trim angle [deg]")
    ax_ang.set_title("trim inputs: angles")
    ax_T.set_ylabel("T / T_trim [-]")
    ax_T.set_title("trim input: thrust")
    for ax in (ax_ang, ax_T):
        ax.legend()

    units = {"udot": "m/s²", "wdot": "m/s²", "qdot": "rad/s²", "gamma": "rad"}
    for name in result.targets:
        ax_out.semilogy(k, [max(abs(h.y[name] - result.targets[name]), 1e-17) for h in hist], "o-",
                        label=f"|{name} − target| [{units.get(name, '-')}]")
    ax_out.set_ylabel("|output − target| [unit in the legend]")
    ax_out.set_title("trim outputs (floor 1e-17: exactly met)")
    ax_out.legend(loc="upper right")  # the deviations fall from the upper left to the floor
    for ax in (ax_ang, ax_T, ax_out):
        ax.set_xlabel("trim iteration")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, which="both", alpha=0.3)
    verdict = "trimmed" if result.success else f"NOT trimmed ({result.status.value})"
    fig.suptitle(f"{case.name}: {verdict}, quality Q = {result.quality:.1e} after {result.iterations} iterations")
    fig.tight_layout()
    save_figure(fig, args.output)
    return 0 if result.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
