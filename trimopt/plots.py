"""Plots shared by the scripts and the CLI (matplotlib, no state kept between calls)."""

from __future__ import annotations

import math

import numpy as np


def plot_lattice(ax_top, ax_side, lattice, color="C0", alpha=0.9, linewidth=0.3, label=None):
    """Draw a lattice's panels in planform (x-y) and side (x-z) views (geometry axes, x aft).

    Parameters
    ----------
    ax_top, ax_side : matplotlib Axes or None
    lattice : Lattice
        Panels from ``lattice.corners_g`` (n, 4, 3) [m].
    """
    from matplotlib.collections import PolyCollection

    c = lattice.corners_g
    if ax_top is not None:
        ax_top.add_collection(PolyCollection(c[:, :, [0, 1]], facecolors="none", edgecolors=color,
                                             linewidths=linewidth, alpha=alpha, label=label))
        ax_top.autoscale_view()
        ax_top.set_aspect("equal")
        ax_top.set_xlabel("x_g [m] (aft)")
        ax_top.set_ylabel("y_g [m]")
    if ax_side is not None:
        ax_side.add_collection(PolyCollection(c[:, :, [0, 2]], facecolors="none", edgecolors=color,
                                              linewidths=linewidth, alpha=alpha))
        ax_side.autoscale_view()
        ax_side.set_aspect("equal")
        ax_side.set_xlabel("x_g [m] (aft)")
        ax_side.set_ylabel("z_g [m]")


def plot_trim_history(axes, result, names, targets=True, label=None, marker="o", degrees=True):
    """Plot trim outputs (or inputs) over trim iterations, one Axes per name.

    Parameters
    ----------
    axes : sequence of Axes, one per name
    result : TrimResult
    names : sequence of str
        Output names in ``result.targets`` or trim input names.
    """
    k = [h.k for h in result.history]
    for ax, name in zip(axes, names):
        if name in result.trim_inputs:
            values = [h.z[name] for h in result.history]
            if degrees and name != "thrust":
                values = [math.degrees(v) for v in values]
                ylabel = f"{name} [deg]"
            else:
                ylabel = name
        else:
            values = [h.y[name] for h in result.history]
            ylabel = name
        ax.plot(k, values, marker=marker, label=label)
        if targets and name in result.targets:
            ax.axhline(result.targets[name], color="k", linestyle="--", linewidth=0.8)
        ax.set_xlabel("trim iteration")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.xaxis.get_major_locator().set_params(integer=True)


def spanwise(strips, quantity="force_vertical"):
    """Starboard half of a surface's strip data: ``(eta, values)`` sorted root to tip."""
    eta = np.asarray(strips.eta)
    vals = np.asarray(getattr(strips, quantity))
    mask = np.asarray(strips.y) >= 0
    order = np.argsort(eta[mask])
    return eta[mask][order], vals[mask][order]


def save_figure(fig, path, dpi: int = 120):
    """Save ``fig`` as ``path`` (parent folders created) and print where; returns the Path."""
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    print(f"wrote {path}")
    return path


SECTION_LABELS = {"shear": ("shear force", "kN", 1e-3), "bending": ("bending moment", "kN m", 1e-3),
                  "torsion": ("torsion (nose-up +)", "kN m", 1e-3),
                  "shear_chordwise": ("chordwise shear (aft +)", "kN", 1e-3),
                  "bending_inplane": ("in-plane bending", "kN m", 1e-3)}


def plot_section_loads(axes, states, surface="wing", quantities=("shear", "bending", "torsion"), side=1,
                       styles=None):
    """Section loads along the span of one surface half, one Axes per quantity.

    Parameters
    ----------
    axes : sequence of Axes
    states : dict of str to TrimmedState (or objects with ``section(surface, side)``)
        One curve per entry (e.g. ``{"rigid": …, "elastic": …}``).
    surface : str
    quantities : sequence of str
        Keys of :data:`SECTION_LABELS`.
    """
    styles = styles or {}
    breaks = _planform_breaks(states, surface, side)
    for i, (ax, q) in enumerate(zip(axes, quantities)):
        title, unit, scale = SECTION_LABELS[q]
        for label, st in states.items():
            sec = st.section(surface, side)
            root, tip = _jig_span(st, surface, side)  # a deformed wing's cuts over the jig semi-span
            ax.plot(100 * (sec.station - root) / (tip - root), scale * getattr(sec, q), label=label,
                    **styles.get(label, {}))
        for j, eta in enumerate(breaks):  # a planform break (the crank): the load axis turns there, so torsion and
            ax.axvline(100 * eta, color="0.55", linestyle=":", linewidth=1.0,  # bending jump (two cuts, in and out)
                       label="planform break" if i == 0 and j == 0 else None)
            if i == 0:
                ax.annotate(" planform break", xy=(100 * eta, 1.0), xycoords=("data", "axes fraction"), ha="left",
                            va="top", fontsize=8, color="0.4")
        sec = next(iter(states.values())).section(surface, side)
        if q == "torsion" and abs(sec.e_n[1]) > 0.5:  # a fin: positive leading edge towards +e_n (± y_g)
            title = f"torsion (leading edge to {'starboard' if sec.e_n[1] > 0 else 'port'} +)"
        ax.set_xlabel("span position y/s [% semi-span]" if abs(sec.e_n[2]) > 0.5 else "span position z/h [% height]")
        ax.set_ylabel(f"{title} [{unit}]")
        ax.axhline(0.0, color="k", linewidth=0.5)
        ax.grid(True, alpha=0.3)


def _jig_span(st, surface: str, side: int) -> tuple[float, float]:
    """Root and tip span coordinates [m] of a surface half on the undeformed lattice of ``st`` (a
    :class:`~trimopt.post.state.TrimmedState`: its ``lattice``), along the half's span direction; without a
    lattice those of its section loads' cuts (on a deformed wing the tip cut lies inboard of the jig tip)."""
    sec = st.section(surface, side)
    lattice = getattr(st, "lattice", None)
    names = tuple(getattr(lattice, "surface_names", ()))
    if lattice is not None and surface in names:
        k = names.index(surface)
        sel = (lattice.surface_index == k) & (lattice.side == side)
        if np.any(sel):
            s = lattice.corners_g[sel].reshape(-1, 3) @ sec.e_s
            return float(s.min()), float(s.max())
    return float(sec.station[0]), float(sec.station[-1])


def _planform_breaks(states, surface: str, side: int) -> list:
    """Span positions η (0 root, 1 tip) of the interior sections of ``surface`` (its planform breaks), from
    the lattice of the first state that has one (a :class:`~trimopt.post.state.TrimmedState`); [] otherwise."""
    for st in states.values():
        lattice = getattr(st, "lattice", None)  # states are duck-typed: anything with section(surface, side)
        surf = next((sf for sf in getattr(lattice, "surfaces", ()) if sf.name == surface), None)
        if surf is None or len(surf.sections) < 3:
            continue
        sec = st.section(surface, side)
        root, tip = _jig_span(st, surface, side)
        return [float((abs(np.asarray(s.le, float) @ sec.e_s) - root) / (tip - root))
                for s in surf.sections[1:-1]] if tip > root else []
    return []


def plot_beam_deflection(ax_w, ax_twist, states, styles=None):
    """Bending deflection (z) and twist of the starboard beam along the span [m], [deg].

    The twist is drawn twice: the streamwise twist (the rotation about y_g, which changes the local
    angle of attack; solid) and the twist about the elastic axis (dashed).
    """
    styles = styles or {}
    for label, st in states.items():
        for b in st.beam:
            if b.side != 1:
                continue
            y = b.nodes_g[:, 1]
            eta = 100 * (y - y[0]) / (y[-1] - y[0])
            style = styles.get(label, {})
            if ax_w is not None:
                ax_w.plot(eta, b.displacements_g[:, 2], label=label, **style)
            if ax_twist is not None:
                ax_twist.plot(eta, np.degrees(b.rotations_g[:, 1]), label=f"{label}: streamwise (about y_g)",
                              **style)
                ax_twist.plot(eta, np.degrees(b.twist), linestyle="--", label=f"{label}: about the elastic axis",
                              **style)
    for ax, lab in ((ax_w, "bending deflection w [m]"), (ax_twist, "elastic twist [deg] (nose-up +)")):
        if ax is not None:
            ax.set_xlabel("span position y/s [% semi-span]")
            ax.set_ylabel(lab)
            ax.grid(True, alpha=0.3)


def plot_lattice_cp(ax, lattice, values, view="top", cmap="coolwarm", vmin=None, vmax=None, linewidth=0.15):
    """Panels of ``lattice`` coloured by ``values`` (n,) (e.g. ΔCp) in the ``"top"`` (x–y), ``"side"``
    (x–z) or ``"front"`` (y–z) view; returns the PolyCollection (for a colour bar)."""
    from matplotlib.collections import PolyCollection

    dims = {"top": [0, 1], "side": [0, 2], "front": [1, 2]}[view]
    c = lattice.corners_g
    values = np.asarray(values, dtype=float)
    order = np.argsort(c[:, :, 2].mean(axis=1)) if view == "top" else np.arange(c.shape[0])
    coll = PolyCollection(c[order][:, :, dims], array=values[order], cmap=cmap, edgecolors="k",
                          linewidths=linewidth)
    if vmin is not None or vmax is not None:
        coll.set_clim(vmin, vmax)
    ax.add_collection(coll)
    ax.autoscale_view()
    ax.set_aspect("equal")
    names = {0: "x_g [m] (aft)", 1: "y_g [m]", 2: "z_g [m]"}
    ax.set_xlabel(names[dims[0]])
    ax.set_ylabel(names[dims[1]])
    return coll


def plot_lattice_3d(ax, lattice, values, cmap="coolwarm", vmin=None, vmax=None, linewidth=0.1,
                    elev=25.0, azim=-125.0):
    """Panels of ``lattice`` in a 3-D Axes (``projection="3d"``) coloured by ``values`` (n,), equal
    scales on x, y, z (geometry axes, x aft, z up); returns a ScalarMappable for a colour bar."""
    import matplotlib as mpl
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    values = np.asarray(values, dtype=float)
    norm = mpl.colors.Normalize(vmin=values.min() if vmin is None else vmin,
                                vmax=values.max() if vmax is None else vmax)
    mappable = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
    c = lattice.corners_g
    ax.add_collection3d(Poly3DCollection(c, facecolors=mappable.to_rgba(values), edgecolors="k",
                                         linewidths=linewidth))
    lo, hi = c.reshape(-1, 3).min(axis=0), c.reshape(-1, 3).max(axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("x_g [m]")
    ax.set_ylabel("y_g [m]")
    ax.set_zlabel("z_g [m]")
    return mappable
