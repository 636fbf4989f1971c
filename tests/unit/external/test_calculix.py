"""CalculiX as the structure program (trimopt.external.calculix).

Parsing, Protocol conformance and failure handling run without ccx (a stand-in command plays a broken
CalculiX); the static checks of the shell wing box against the stiffness-matched beam and the beam
formulas need ccx (skipped without it, failed under CI=true: see tests/calculix_check.py).
"""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
import pytest
from calculix_check import require_ccx

from trimopt.errors import CouplingError, ModelError
from trimopt.external import (
    CalculixStructure,
    ExternalLoads,
    ExternalStructure,
    StructuralPoints,
    WingBoxDesign,
    wing_box_mesh,
)
from trimopt.external.calculix import (
    calculix_structure,
    read_dat_displacements,
    read_deck_points,
)
from trimopt.external.runner import BadOutput
from trimopt.fsi.interfaces import DeflectionLike, LoadsSolver, StructureSolver
from trimopt.io.model_file import load_aircraft
from trimopt.structure.beam import BeamModel
from trimopt.structure.wing import build_wing_beam, wing_beam_spec

DECK = """** a user's deck
*NODE, NSET=NALL
1, 0.0, 0.0, 0.0
2, 1.0, 0.0, 0.0
3, 0.0, 2.0, 0.1
4, 1.0, 2.0, 0.1
5, 0.5, 4.0, 0.2
*NSET, NSET=TIP
5
*NSET, NSET=LOADS
3, 4
TIP
*NSET, NSET=ROOT, GENERATE
1, 2, 1
"""

DAT = """
 displacements (vx,vy,vz) for set TRIMOPT_POINTS and time  0.1000000E+01

         3  1.000000E-03  0.000000E+00  2.000000E-02
         4 -1.000000E-03  0.000000E+00  3.000000E-02
         5  0.000000E+00  1.000000E-04  5.000000E-02
"""


@pytest.fixture(scope="module")
def transport(root):
    ac = load_aircraft(root / "models" / "transport.toml")
    spec = ac.extra["structure"]
    surface = next(s for s in ac.aero.surfaces if s.name == spec.surface)
    return ac, build_wing_beam(spec, surface), surface


@pytest.fixture()
def user_deck(tmp_path):
    path = tmp_path / "wing.inp"
    path.write_text(DECK)
    return path


def test_read_deck_points_sets_and_ribs(user_deck):
    ids, pts = read_deck_points(user_deck, "loads")
    np.testing.assert_array_equal(ids, [3, 4, 5])  # set order, a nested set resolved
    np.testing.assert_allclose(pts.points_g, [[0, 2, 0.1], [1, 2, 0.1], [0.5, 4, 0.2]])
    np.testing.assert_array_equal(pts.point_nodes, [0, 0, 1])  # same y: one rib, root first
    ids, _ = read_deck_points(user_deck, "ROOT")
    np.testing.assert_array_equal(ids, [1, 2])
    with pytest.raises(ModelError, match="no node set 'NOPE'"):
        read_deck_points(user_deck, "NOPE")
    bad = user_deck.with_name("step.inp")
    bad.write_text(DECK + "*STEP\n*STATIC\n*END STEP\n")
    with pytest.raises(ModelError, match=r"must not contain a \*STEP"):
        read_deck_points(bad, "LOADS")


def test_read_dat_displacements(tmp_path):
    path = tmp_path / "job.dat"
    path.write_text(DAT + DAT)
    u = read_dat_displacements(path, [5, 3])
    assert u.shape == (2, 2, 3)
    np.testing.assert_allclose(u[1], [[0, 1e-4, 5e-2], [1e-3, 0, 2e-2]])
    with pytest.raises(BadOutput, match="no displacement of node 7"):
        read_dat_displacements(path, [7])
    path.write_text("\n nothing here\n")
    with pytest.raises(BadOutput, match="no displacements"):
        read_dat_displacements(path, [3])


def _fake_ccx(tmp_path, script: str) -> list:
    """A stand-in for ccx: a Python script run in the job directory."""
    path = tmp_path / "fake_ccx.py"
    path.write_text(script)
    return [sys.executable, str(path), "{job}"]


def _structure(user_deck, command, **kw):
    ids, pts = read_deck_points(user_deck, "LOADS")
    return CalculixStructure(user_deck, ids, pts, command=command, **kw)


def test_calculix_structure_reads_what_the_program_wrote(tmp_path, user_deck):
    cmd = _fake_ccx(tmp_path, f"""
import sys
job = open(sys.argv[1] + '.inp').read()
assert '*CLOAD' in job and 'INCLUDE, INPUT=' in job and 'TRIMOPT_POINTS' in job
open(sys.argv[1] + '.dat', 'w').write({DAT!r})
""")
    s = _structure(user_deck, cmd, keep_runs=tmp_path / "runs")
    assert isinstance(s, StructureSolver)
    d = s.solve_point_forces(np.ones((3, 3)))
    assert isinstance(d, DeflectionLike)
    np.testing.assert_allclose(d.point_displacements_g[2], [0, 1e-4, 5e-2])
    assert d.tip_deflection == pytest.approx(5e-2) and s.n_solves == 1 and s.n_runs == 1
    # the mirrored wing's forces (equal to round-off in symmetric flight) reuse the run; others do not
    assert s.solve_point_forces(np.ones((3, 3)) * (1 + 1e-12)) is d and s.n_runs == 1 and s.n_reused == 1
    s.solve_point_forces(np.ones((3, 3)) * (1 + 1e-6))
    assert s.n_runs == 2 and s.n_solves == 3
    job = min((tmp_path / "runs").iterdir()).joinpath("job.inp").read_text()
    assert "3, 1, 1.0000000000e+00" in job and job.count("*STEP") == 1
    with pytest.raises(ModelError, match="point forces only"):
        s.solve_point_forces(np.ones((3, 3)), np.zeros((2, 6)))


@pytest.mark.parametrize("script, timeout, expect", [
    (("import sys\nprint(' *ERROR in calinput: at least one fatal')\n"
      "open(sys.argv[1] + '.sta', 'w').write('SUMMARY OF JOB INFORMATION\\n STEP 1 failed\\n')\nsys.exit(201)"),
     30.0, ["exit code 201", "*ERROR in calinput", "job.sta", "STEP 1 failed"]),
    ("import sys\nprint('Job finished')", 30.0, ["exit code 0", "CalculiX wrote no job.dat", "Job finished"]),
    ("import time\ntime.sleep(60)", 1.0, ["timed out after 1 s", "process group killed"]),
    (("import sys\nopen(sys.argv[1] + '.dat', 'w').write(' displacements (vx,vy,vz) for set X and time 1.\\n\\n"
      "         3  nan  0.0  0.0\\n         4 0 0 0\\n         5 0 0 0\\n')"), 30.0, ["NaN or infinite"]),
])
def test_failing_hanging_or_silent_ccx_is_a_coupling_error_with_the_tails(tmp_path, user_deck, script, timeout,
                                                                         expect):
    s = _structure(user_deck, _fake_ccx(tmp_path, script), timeout=timeout)
    with pytest.raises(CouplingError) as info:
        s.solve_point_forces(np.ones((3, 3)))
    msg = str(info.value)
    assert msg.startswith("external CalculiX structure command failed")
    for text in expect:
        assert text in msg
    assert s.last_error is info.value


def test_protocols():
    """The external providers are the loop's loads and structure solvers (trimopt.fsi.interfaces)."""
    from trimopt.aero.lattice import build_lattice  # noqa: F401  (the lattice type of the loads side)

    ac = load_aircraft(__import__("pathlib").Path(__file__).resolve().parents[3] / "models" / "transport.toml")
    loads = ExternalLoads(["true"], ac.aero.lattice, ac.reference, control_names=ac.aero.control_names)
    assert isinstance(loads, LoadsSolver)
    pts = StructuralPoints(np.zeros((2, 3)) + [[0, 0, 0], [1, 0, 0]], [0, 0])
    ext = ExternalStructure(["true"], spec=pts)
    assert isinstance(ext, StructureSolver)
    with pytest.raises(ModelError, match="no inertial loads"):
        ext.inertial_loads(1.0)


def test_case_options_are_checked(transport, tmp_path):
    ac = transport[0]
    with pytest.raises(ModelError, match="coupling.external.calculix.n_chrod"):
        calculix_structure(ac, {"n_chrod": 2}, tmp_path / "case.toml")
    with pytest.raises(ModelError, match=r"case\.toml.*coupling\.external\.calculix\.n_depth.*even"):
        calculix_structure(ac, {"element": "S4", "n_depth": 1}, tmp_path / "case.toml")
    with pytest.raises(ModelError, match="nset"):
        (tmp_path / "wing.inp").write_text(DECK)
        calculix_structure(ac, {"deck": "wing.inp"}, tmp_path / "case.toml")
    s = calculix_structure(ac, {"deck": "wing.inp", "nset": "LOADS"}, tmp_path / "case.toml",
                           base_dir=tmp_path)
    assert s.spec.n_points == 3 and s.deck == (tmp_path / "wing.inp").resolve()


# ------------------------------------------------------------------------------------- with ccx
def _tip_checks(structure, beam, F=1.0e5):
    """Tip deflection/twist of the shell box and the beam under a tip force and a tip torque (couple)."""
    P = structure.spec.points_g
    tip = np.flatnonzero(structure.spec.point_nodes == structure.spec.point_nodes.max())
    f, c, r = tip[np.argsort(P[tip, 0])]
    out = {}
    for name, loads in (("force", [(c, F)]), ("torque", [(f, F), (r, -F)])):
        Fp = np.zeros_like(P)
        for i, v in loads:
            Fp[i, 2] = v
        shell = structure.solve_point_forces(Fp)
        ref = beam.solve_point_forces(Fp)
        out[name] = ((shell.tip_deflection, shell.tip_twist),
                     structure.tip_values(ref.point_displacements_g))
    return out


def test_transport_box_matches_its_beam_under_tip_force_and_torque(transport, tmp_path):
    """Issue 16: tip deflection and twist of the shell box within 5 % of the stiffness-matched beam."""
    require_ccx()
    _, beam, surface = transport
    mesh = wing_box_mesh(beam, surface, WingBoxDesign(), axis_xc=0.38, point_xc=(0.0, 0.38, 1.0))
    deck = mesh.write(tmp_path / "box.inp")
    pts = StructuralPoints(mesh.points_g, mesh.point_nodes)
    s = CalculixStructure(deck, mesh.load_nodes + 1, pts, timeout=120.0)
    np.testing.assert_allclose(pts.points_g, beam.spec.points_g, atol=1e-9)  # the beam's rib points
    res = _tip_checks(s, beam)
    for name, ((w, t), (w_ref, t_ref)) in res.items():
        assert w == pytest.approx(w_ref, rel=0.05), name
        assert t == pytest.approx(t_ref, rel=0.05), name
    # regression (S8R, n_chord 2, n_depth 1, n_bay 1; 1e5 N): shell tip deflection [m] and twist [rad]
    np.testing.assert_allclose(res["force"][0], (2.14919, -0.086194), rtol=2e-3)
    np.testing.assert_allclose(res["torque"][0], (-0.23522, 0.090675), rtol=2e-3)


def test_straight_box_against_the_beam_formulas(tmp_path):
    """A prismatic unswept box: tip deflection P L^3 / (3 EI) and twist T L / GJ within 0.5 % (measured
    1.001842 and 1.001161 of them, docs/external.md: 1.0018 and 1.0012; S8R, n_chord 4, n_depth 2, n_bay 2)."""
    require_ccx()
    L, c, EI, GJ = 20.0, 2.0, 2.0e7, 1.2e7
    sections = (SimpleNamespace(le=(0.0, 0.0, 0.0), chord=c, twist=0.0),
                SimpleNamespace(le=(0.0, L, 0.0), chord=c, twist=0.0))
    spec = wing_beam_spec([s.le for s in sections], [c, c], 0.38, EI, 10 * EI, GJ, 50 * EI, 11,
                          point_xc=(0.16, 0.38, 0.60))
    beam = BeamModel(spec)
    mesh = wing_box_mesh(beam, SimpleNamespace(sections=sections), WingBoxDesign(n_chord=4, n_depth=2, n_bay=2),
                         axis_xc=0.38, point_xc=(0.16, 0.38, 0.60))
    assert np.ptp(mesh.t_skin) < 1e-12 and np.ptp(mesh.t_spar) < 1e-12  # prismatic
    pts = StructuralPoints(mesh.points_g, mesh.point_nodes)
    s = CalculixStructure(mesh.write(tmp_path / "box.inp"), mesh.load_nodes + 1, pts, timeout=120.0)
    P = 1.0e3
    res = _tip_checks(s, beam, F=P)
    arm = pts.points_g[-1, 0] - pts.points_g[-3, 0]  # the couple's arm (rear − front spar) [m]
    assert arm == pytest.approx(0.44 * c)
    assert res["force"][0][0] == pytest.approx(P * L**3 / (3 * EI), rel=5e-3)
    assert abs(res["force"][0][1]) < 1e-3 * abs(res["torque"][0][1])  # force through the shear centre
    assert res["torque"][0][1] == pytest.approx(P * arm * L / GJ, rel=5e-3)  # LE up, TE down: nose up
    assert res["force"][1][0] == pytest.approx(P * L**3 / (3 * EI), rel=1e-9)  # the beam itself


def test_json_wrapper_and_flexibility_agree_with_the_direct_runs(tmp_path):
    """``python -m trimopt.external.calculix DECK NSET`` through the JSON protocol gives the displacements
    of the in-process CalculixStructure; the multi-step flexibility reproduces a solve (4-rib box)."""
    require_ccx()
    sections = (SimpleNamespace(le=(0.0, 0.0, 0.0), chord=2.0, twist=0.0),
                SimpleNamespace(le=(0.5, 8.0, 0.4), chord=1.0, twist=-0.05))
    spec = wing_beam_spec([s.le for s in sections], [2.0, 1.0], 0.38, 2e7, 2e8, 1.2e7, 1e9, 4,
                          twist=[0.0, -0.05], point_xc=(0.0, 0.38, 1.0))
    beam = BeamModel(spec)
    mesh = wing_box_mesh(beam, SimpleNamespace(sections=sections), WingBoxDesign(), axis_xc=0.38)
    deck = mesh.write(tmp_path / "box.inp")
    direct = calculix_structure(None, {"deck": "box.inp", "nset": "NLOAD", "cache_dir": "cache"}, tmp_path / "case.toml")
    np.testing.assert_allclose(direct.spec.points_g, beam.spec.points_g, atol=1e-8)
    F = np.zeros((direct.spec.n_points, 3))
    F[-3:, 2] = [300.0, 500.0, 200.0]
    F[-6:-3, 0] = 50.0
    d = direct.solve_point_forces(F)
    wrapped = ExternalStructure([sys.executable, "-m", "trimopt.external.calculix", str(deck), "NLOAD", "{input}",
                                 "{output}"], spec=direct.spec, timeout=120.0)
    np.testing.assert_allclose(wrapped.solve_point_forces(F).point_displacements_g, d.point_displacements_g,
                               rtol=0, atol=1e-12)
    C = direct.flexibility_matrix_points()
    assert direct.n_runs == 2 and direct.flexibility_asymmetry < 1e-4
    scale = np.abs(d.point_displacements_g).max()
    np.testing.assert_allclose((C @ F.ravel()).reshape(-1, 3), d.point_displacements_g, rtol=0, atol=1e-5 * scale)
    # the shell box against its beam, all point DOFs of the vertical load (same points, same stiffness)
    ref = beam.solve_point_forces(F).point_displacements_g
    assert np.abs(d.point_displacements_g[:, 2] - ref[:, 2]).max() < 0.05 * np.abs(ref[:, 2]).max()
    # a second structure on the same deck takes the matrix from the cache: no run
    again = calculix_structure(None, {"deck": "box.inp", "nset": "NLOAD", "cache_dir": "cache"}, tmp_path / "case.toml")
    np.testing.assert_array_equal(again.flexibility_matrix_points(), C)
    assert again.n_runs == 0


def test_real_ccx_error_is_reported_with_its_output(tmp_path, user_deck):
    """A deck ccx rejects (a load node it does not have): exit code, ccx's *ERROR line and job.sta."""
    require_ccx()
    ids, pts = read_deck_points(user_deck, "LOADS")
    s = CalculixStructure(user_deck, ids + 100, pts, timeout=60.0)  # nodes 103-105 do not exist
    with pytest.raises(CouplingError) as info:
        s.solve_point_forces(np.ones((3, 3)))
    msg = str(info.value)
    assert "exit code" in msg and "*ERROR" in msg and "stdout.log" in msg, msg


def test_case_table_checks(transport, tmp_path):
    """[coupling.external] with CalculiX: what each route takes (errors name the case file and the key)."""
    from trimopt.external import external_provider, external_table

    ac = transport[0]
    case = tmp_path / "case.toml"
    with pytest.raises(ModelError, match=r"coupling\.external\.calculix.*needs structure = \"calculix\""):
        external_table({"calculix": {"n_chord": 2}}, case)
    with pytest.raises(ModelError, match=r"coupling\.external\.points"):
        external_table({"structure": "calculix", "points": "p.txt"}, case)
    kw = external_table({"structure": "calculix", "timeout": 5.0, "calculix": {"n_bay": 1}}, case)
    assert kw["structure_command"] == "calculix" and kw["calculix"]["options"] == {"n_bay": 1}
    cond = SimpleNamespace(mach=0.85, rho=0.41)
    with pytest.raises(ModelError, match="rom route uses trimopt's linear aerodynamics"):
        external_provider({"loads": ["x", "{input}"], "structure": "calculix"}, case, ac, cond, "rom")
    with pytest.raises(ModelError, match="gives its flexibility"):
        external_provider({"structure": ["x", "{input}", "{output}"]}, case, ac, cond, "rom")
    with pytest.raises(ModelError, match="rigid route takes only"):
        external_provider({"structure": "calculix"}, case, ac, cond, "rigid")
    with pytest.raises(ModelError, match="not 'nonsense'"):
        external_provider({"structure": "calculix"}, case, ac, cond, "nonsense")


def test_json_wrapper_timeout_kills_ccx_too(tmp_path, user_deck):
    """The wrapper runs ccx in its own process group: the caller's timeout kill takes ccx along."""
    import os
    import time

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "ccx"
    fake.write_text(f"#!{sys.executable}\nimport os, time\nopen({str(tmp_path / 'ccx.pid')!r}, 'w')"
                    ".write(str(os.getpid()))\ntime.sleep(60)\n")
    fake.chmod(0o755)
    _, pts = read_deck_points(user_deck, "LOADS")
    wrapped = ExternalStructure([sys.executable, "-m", "trimopt.external.calculix", str(user_deck), "LOADS",
                                 "{input}", "{output}"], spec=pts, timeout=3.0,
                                env={"PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}"})
    with pytest.raises(CouplingError, match="timed out after 3 s"):
        wrapped.solve_point_forces(np.ones((3, 3)))
    pid = int((tmp_path / "ccx.pid").read_text())
    for _ in range(50):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        os.kill(pid, 9)
        pytest.fail("the wrapper's ccx survived the timeout")
