"""The shell wing-box generator (trimopt.external.wingbox): thickness matching and the gmsh mesh (no ccx)."""

from __future__ import annotations

import numpy as np
import pytest

from trimopt.errors import ModelError
from trimopt.external.wingbox import (
    WingBoxDesign,
    box_stiffness,
    box_thicknesses,
    wing_box_mesh,
)
from trimopt.io.model_file import load_aircraft
from trimopt.structure.wing import build_wing_beam


@pytest.fixture(scope="module")
def transport(root):
    ac = load_aircraft(root / "models" / "transport.toml")
    spec = ac.extra["structure"]
    surface = next(s for s in ac.aero.surfaces if s.name == spec.surface)
    return build_wing_beam(spec, surface), surface


def test_box_stiffness_square_tube_is_the_textbook_value():
    """Thin square tube, side a, wall t: I = 2/3 a^3 t, J = 4 A^2 t / perimeter = a^3 t (Roark, table 10.1)."""
    a, t, E, G = 0.3, 0.004, 70e9, 26e9
    EI, GJ = box_stiffness(t, t, a, a, E, G)
    assert EI == pytest.approx(E * 2.0 / 3.0 * a**3 * t, rel=1e-12)
    assert GJ == pytest.approx(G * a**3 * t, rel=1e-12)


def test_box_thicknesses_reproduce_the_targets():
    E, G = 71.7e9, 71.7e9 / 2.66
    EI = np.array([3.2e9, 1.0e9, 2.0e7])
    GJ = 0.6 * EI
    w, h = np.array([5.2, 3.5, 1.1]), np.array([1.3, 0.9, 0.27])
    t_s, t_w = box_thicknesses(EI, GJ, w, h, E, G)
    EI2, GJ2 = box_stiffness(t_s, t_w, w, h, E, G)
    np.testing.assert_allclose(EI2, EI, rtol=1e-10)
    np.testing.assert_allclose(GJ2, GJ, rtol=1e-9)
    assert np.all(t_w < t_s)  # the thin-web branch: the skins carry the bending


def test_box_thicknesses_reject_an_unreachable_torsion_stiffness():
    E, G = 70e9, 26e9
    with pytest.raises(ModelError, match="cannot have"):
        box_thicknesses(1e9, 1e10, 5.0, 1.0, E, G)  # GJ/EI = 10 > 4G/E


def test_transport_box_mesh(transport):
    beam, surface = transport
    mesh = wing_box_mesh(beam, surface, WingBoxDesign(), axis_xc=0.38)
    n_rib = beam.spec.n_nodes
    assert mesh.elements.shape[1] == 8
    assert mesh.nodes_g.shape[0] == np.unique(mesh.elements).size + beam.spec.n_points
    # 2 skins x 2 + 2 spars x 1 elements per bay, 2 x 1 per rib
    assert mesh.elements.shape[0] == (n_rib - 1) * 6 + n_rib * 2
    # structural points: the beam's rib points (leading edge, axis, trailing edge), tied to the spars
    np.testing.assert_allclose(mesh.points_g, beam.spec.points_g, atol=1e-9)
    np.testing.assert_array_equal(mesh.point_nodes, beam.spec.point_nodes)
    assert not np.isin(mesh.load_nodes, mesh.elements).any()  # MPC nodes, no element
    f, r = mesh.nodes_g[mesh.ties[:, 1]], mesh.nodes_g[mesh.ties[:, 2]]
    np.testing.assert_allclose(f + mesh.tie_weights[:, None] * (r - f), mesh.points_g, atol=1e-9)
    np.testing.assert_allclose(mesh.tie_weights[:3], [-0.16 / 0.44, 0.5, 0.84 / 0.44])
    assert np.all(np.abs(mesh.nodes_g[mesh.root_nodes, 1]) < 1e-9) and mesh.root_nodes.size >= 8
    assert not np.isin(mesh.load_nodes, mesh.root_nodes).any()
    # EI ~ c^3 with box dimensions ~ c: the matched thicknesses barely change along the span
    # (they differ between the inboard and outboard panels through the sweep of the axis)
    assert mesh.t_skin.max() / mesh.t_skin.min() < 1.1 and mesh.t_spar.max() / mesh.t_spar.min() < 1.2
    regression = (mesh.t_skin[0], mesh.t_spar[0])  # root bay, S8R design defaults [m]
    np.testing.assert_allclose(regression, (9.0242e-3, 1.5602e-3), rtol=1e-3)
    deck = mesh.deck()
    assert deck.count("*SHELL SECTION") == 1 + 2 * (n_rib - 1) and "*STEP" not in deck
    assert "*BOUNDARY\nNROOT, 1, 6" in deck and "*NSET, NSET=NLOAD" in deck
    assert deck.count("\n3\n") == 3 * mesh.load_nodes.size  # one 3-term *EQUATION per point and DOF


def test_design_checks():
    with pytest.raises(ModelError, match="even"):
        WingBoxDesign(element="S4", n_depth=3)  # no mid-depth node on the spars
    WingBoxDesign(n_chord=3, n_depth=3)  # S8R: the mid-side node is at mid-depth
    with pytest.raises(ModelError, match="calculix.element"):
        WingBoxDesign(element="S4R")
    with pytest.raises(ModelError, match="front_spar_xc"):
        WingBoxDesign(front_spar_xc=0.7, rear_spar_xc=0.6)


def test_meshing_leaves_the_signals_of_this_process_as_python_set_them(root):
    """gmsh's initialiser resets SIGPIPE and SIGINT behind Python's back: after a mesh, a write to a closed
    pipe must still raise BrokenPipeError (not kill the process: a lost sweep worker's pipe) and Ctrl-C
    must still raise KeyboardInterrupt. Checked in a child process, which either behaviour would kill."""
    import subprocess
    import sys

    script = f"""
import os, signal
# a process started in the background by a shell without job control inherits SIGINT ignored, and Python then
# leaves it ignored: set Python's own handler, which the mesh must not undo
signal.signal(signal.SIGINT, signal.default_int_handler)
from trimopt.external.wingbox import WingBoxDesign, wing_box_mesh
from trimopt.io.model_file import load_aircraft
from trimopt.structure.wing import build_wing_beam
ac = load_aircraft({str(root / "models" / "transport.toml")!r})
spec = ac.extra["structure"]
surface = next(s for s in ac.aero.surfaces if s.name == spec.surface)
wing_box_mesh(build_wing_beam(spec, surface), surface, WingBoxDesign(), axis_xc=0.38)
r, w = os.pipe()
os.close(r)
try:
    os.write(w, b"x")
except BrokenPipeError:
    print("pipe ok")
try:
    os.kill(os.getpid(), signal.SIGINT)
    import time; time.sleep(0.5)
except KeyboardInterrupt:
    print("interrupt ok")
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, (out.returncode, out.stderr[-2000:])
    assert out.stdout.split() == ["pipe", "ok", "interrupt", "ok"]
