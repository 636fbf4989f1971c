"""ParaView output of a trimmed state: VTK unstructured grids (``.vtu``) via meshio and ``.pvd`` series.

meshio is optional (``pip install trimopt[vtk]``); without it :func:`write_vtk` raises a
:class:`~trimopt.errors.ModelError` saying so. Files written for a state called ``NAME``:

* ``NAME_lattice.vtu`` — the lattice with the trimmed controls applied (undeformed), one quad per
  panel. Cell data: ``delta_cp`` [-], ``gamma`` [m²/s], ``normal_force_per_area`` [Pa],
  ``control_deflection`` [rad], ``panel_force`` [N] (vector), ``surface`` (index), ``side``; point
  data ``displacement`` [m] (elastic: corner displacements, so *Warp By Vector* shows the deformed
  wing);
* ``NAME_lattice_deformed.vtu`` — elastic routes: the deformed lattice with the same fields;
* ``NAME_beam.vtu`` — elastic routes: the beam of each side as a polyline. Point data
  ``displacement`` [m], ``rotation`` [rad] (vectors), ``twist`` [rad], ``shear`` [N], ``bending`` [N m],
  ``torsion`` [N m] (section loads interpolated at the nodes; a node on a kink of the load axis takes the
  outboard segment's);
* ``NAME_sections.vtu`` — the section-load cut points of every surface half as polylines with
  ``shear``, ``shear_chordwise``, ``bending``, ``bending_inplane``, ``torsion`` and ``axis`` (the unit
  direction the cut's bending and torsion are taken about; a kink's two cuts are two points at one place);
* ``NAME_fsi_KKK.vtu`` and ``NAME_fsi.pvd`` — partitioned routes: the lattice each coupling iteration's
  aerodynamic solve used (``displacement``; cell data ``delta_cp`` of that solve, ``coupling_iteration``,
  ``residual`` [m]), a series
  ParaView plays as the FSI convergence.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trimopt.errors import ModelError

SECTION_FIELDS = ("shear", "shear_chordwise", "bending", "bending_inplane", "torsion")


def _meshio():
    try:
        import meshio
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ModelError("ParaView output needs meshio: pip install 'trimopt[vtk]'", key="--vtk") from err
    return meshio


def _quad_mesh(lattice, corners_g, cell_data: dict, point_data: dict | None = None):
    meshio = _meshio()
    n = corners_g.shape[0]
    points = np.asarray(corners_g, dtype=float).reshape(-1, 3)
    cells = [("quad", np.arange(4 * n).reshape(n, 4))]
    return meshio.Mesh(points, cells, point_data=point_data or {},
                       cell_data={k: [np.asarray(v)] for k, v in cell_data.items()})


def lattice_cell_data(state) -> dict:
    """The per-panel fields of a :class:`~trimopt.post.state.TrimmedState` (names as in the files)."""
    lat = state.lattice
    return {"delta_cp": state.delta_cp, "gamma": state.gamma, "normal_force_per_area": state.normal_force_per_area,
            "control_deflection": state.control_deflection, "panel_force": state.panel_force_g,
            "surface": lat.surface_index.astype(np.int32), "side": lat.side.astype(np.int32)}


def write_pvd(path, files, times=None) -> Path:
    """A ParaView collection ``path`` (``.pvd``) of ``files`` (relative to its folder) at ``times``."""
    path = Path(path)
    times = range(len(files)) if times is None else times
    from xml.sax.saxutils import quoteattr  # (imports urllib: only when a series is written)

    rows = "\n".join(f'    <DataSet timestep="{t}" group="" part="0" file={quoteattr(Path(f).name)}/>'
                     for t, f in zip(times, files))
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                    f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")
    return path


def write_vtk(directory, state, name: str = "trim") -> list[Path]:
    """Write the files of the module docstring for ``state`` into ``directory``; returns their paths."""
    meshio = _meshio()
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    cell = lattice_cell_data(state)
    dx = np.asarray(state.corner_displacements_g).reshape(-1, 3)
    path = out / f"{name}_lattice.vtu"
    meshio.write(path, _quad_mesh(state.lattice, state.lattice.corners_g, cell, {"displacement": dx}))
    written.append(path)
    if state.lattice_deformed is not None:
        path = out / f"{name}_lattice_deformed.vtu"
        meshio.write(path, _quad_mesh(state.lattice, state.lattice_deformed.corners_g, cell, {"displacement": dx}))
        written.append(path)
    if state.beam:
        written.append(_write_beam(out / f"{name}_beam.vtu", state, meshio))
    if state.sections:
        written.append(_write_sections(out / f"{name}_sections.vtu", state, meshio))
    if state.coupling:
        files = []
        for frame in state.coupling:
            path = out / f"{name}_fsi_{frame.k:03d}.vtu"
            d = frame.corner_displacements_g
            n = d.shape[0]
            fields = {"surface": cell["surface"], "side": cell["side"],
                      "coupling_iteration": np.full(n, frame.k, dtype=np.int32), "residual": np.full(n, frame.residual)}
            if frame.delta_cp is not None:
                fields["delta_cp"] = frame.delta_cp
            mesh = _quad_mesh(state.lattice, state.lattice.corners_g + d, fields, {"displacement": d.reshape(-1, 3)})
            meshio.write(path, mesh)
            files.append(path)
        written.extend(files)
        written.append(write_pvd(out / f"{name}_fsi.pvd", files, [f.k for f in state.coupling]))
    return written


def _polylines(chunks):
    """Points (N, 3) and ``line`` cells joining consecutive points of each chunk."""
    points, cells, start = [], [], 0
    for p in chunks:
        k = p.shape[0]
        points.append(p)
        cells.append(np.column_stack([np.arange(start, start + k - 1), np.arange(start + 1, start + k)]))
        start += k
    return np.concatenate(points), [("line", np.concatenate(cells))]


def _write_beam(path, state, meshio) -> Path:
    surface = None
    chunks: list = []
    data: dict[str, list] = {k: [] for k in ("displacement", "rotation", "twist", "shear", "bending", "torsion")}
    for b in state.beam:
        chunks.append(b.nodes_g)
        data["displacement"].append(b.displacements_g)
        data["rotation"].append(b.rotations_g)
        data["twist"].append(b.twist)
        sec = _section_of(state, b)
        surface = surface or (sec.surface if sec is not None else None)
        station = b.nodes_g @ sec.e_s if sec is not None else np.zeros(len(b.nodes_g))
        vals = sec.at(station) if sec is not None else {k: np.zeros(len(b.nodes_g)) for k in SECTION_FIELDS}
        for k in ("shear", "bending", "torsion"):
            data[k].append(vals[k])
    points, cells = _polylines(chunks)
    meshio.write(path, meshio.Mesh(points, cells, point_data={k: np.concatenate(v) for k, v in data.items()}))
    return path


def _section_of(state, beam):
    """The section loads of the half the beam belongs to (the surface whose root is nearest)."""
    best, dist = None, np.inf
    for s in state.sections:
        if s.side != beam.side:
            continue
        d = float(np.linalg.norm(s.point_g[0] - beam.nodes_g[0]))
        if d < dist:
            best, dist = s, d
    return best


def _write_sections(path, state, meshio) -> Path:
    secs = [s for s in state.sections if s.station.size > 1]
    points, cells = _polylines([s.point_g for s in secs])
    data = {k: np.concatenate([getattr(s, k) for s in secs]) for k in SECTION_FIELDS}
    data["axis"] = np.concatenate([s.direction_g for s in secs])  # each cut's load-axis direction t
    data["surface"] = np.concatenate([np.full(s.station.size, state.lattice.surface_names.index(s.surface), np.int32)
                                      for s in secs])
    meshio.write(path, meshio.Mesh(points, cells, point_data=data))
    return path


__all__ = ["lattice_cell_data", "write_pvd", "write_vtk"]
