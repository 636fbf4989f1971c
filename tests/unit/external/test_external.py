"""Out-of-process solvers (trimopt.external): file exchange, process handling, failures.

Fast: the programs are tiny Python scripts written here (json only, ~30 ms a run) or the failure
switches of trimopt.external.worker that act before any solve. The agreement of the external
route with the in-process solvers is in tests/integration/test_external_fsi.py.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from helpers import SMALL_AIRCRAFT_HEADER, make_problem

from trimopt.errors import CouplingError, ModelError
from trimopt.external import (
    ExternalLoads,
    ExternalStructure,
    StructuralPoints,
    read_points_file,
)

PY = sys.executable

WING_TOML = """
name = "one-wing test model"
""" + SMALL_AIRCRAFT_HEADER + """
[aero]
model = "vlm"
controls = ["eta"]
[aero.vlm]
provider = "callback"
[[surfaces]]
name = "wing"
mirror = true
n_chord = 2
n_span = 3
  [[surfaces.sections]]
  le = [0.6, 0.0, 0.0]
  chord = 1.8
  [[surfaces.sections]]
  le = [1.4, 5.0, 0.3]
  chord = 1.0
[[surfaces]]
name = "htail"
mirror = true
n_chord = 1
n_span = 2
  [[surfaces.sections]]
  le = [5.0, 0.0, 0.5]
  chord = 1.0
  [[surfaces.sections]]
  le = [5.5, 2.0, 0.6]
  chord = 0.6
  [surfaces.all_moving]
  input = "eta"
  hinge_x = 5.25
  hinge_z = 0.5
[structure]
surface = "wing"
n_nodes = 4
EI_flap_root = 4.0e6
"""

# A "CFD program": the coefficients of tests/unit/trim/test_newton.py::FailingAero with a quadratic lift
# term (a Newton trim takes a few iterations), panel forces that carry that lift (equal on every panel, along
# the lift direction: the consistency the provider checks); with FAKE_COUNTER / FAKE_FAIL_AFTER it crashes
# from the (N+1)-th call on.
FAKE_LOADS = r'''
import json, os, sys
inp, out = sys.argv[1], sys.argv[2]
counter = os.environ.get("FAKE_COUNTER")
if counter:
    n = int(open(counter).read()) + 1 if os.path.exists(counter) else 1
    open(counter, "w").write(str(n))
    if n > int(os.environ.get("FAKE_FAIL_AFTER", "1000000")):
        sys.stderr.write("fake solver: residual exploded\n")
        sys.exit(4)
d = json.load(open(inp))
a, eta = d["state"]["alpha"], d["controls"]["eta"]
CL = 0.25 + 5.5 * a + 0.35 * eta + 8.0 * a * a
C = {"CL": CL, "CD": 0.02 + 0.045 * CL ** 2, "CY": 0.0, "Cl": 0.0, "Cm": 0.05 - 1.2 * a - 1.4 * eta, "Cn": 0.0}
from trimopt.aero.vlm import lift_direction_g
n = len(d["corners_g"])
f = (CL * d["qbar"] * d["reference"]["S"] / n) * lift_direction_g(a, d["state"]["beta"])
json.dump({"coefficients": C, "panel_force_g": [f.tolist()] * n, "note": "fake"}, open(out, "w"))
'''

# A "FE program": a rigid pitch rotation theta (nose-up) about the y axis through x = 1 plus a
# translation w along z, theta and w proportional to the total z force.
FAKE_STRUCTURE = r'''
import json, math, sys
d = json.load(open(sys.argv[1]))
Fz = sum(f[2] for f in d["forces_g"])
th, w = 1e-4 * Fz, 1e-3 * Fz
u = []
for x, y, z in d["points_g"]:
    dx, dz = x - 1.0, z
    # nose-up: the leading edge (smaller x) moves up
    u.append([dx * math.cos(th) + dz * math.sin(th) - dx, 0.0, -dx * math.sin(th) + dz * math.cos(th) - dz + w])
out = {"point_displacements_g": u}
if len(sys.argv) > 3:
    out.update(tip_deflection=123.0, tip_twist=0.5)
json.dump(out, open(sys.argv[2], "w"))
'''


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("external")
    (d / "wing.toml").write_text(WING_TOML)
    (d / "fake_loads.py").write_text(FAKE_LOADS)
    (d / "fake_structure.py").write_text(FAKE_STRUCTURE)
    return d


@pytest.fixture(scope="module")
def aircraft(model_dir):
    from trimopt.io.model_file import load_aircraft

    return load_aircraft(model_dir / "wing.toml")


def fake_loads(aircraft, model_dir, **kw):
    d = aircraft.aero
    return ExternalLoads([PY, str(model_dir / "fake_loads.py"), "{input}", "{output}"], d.lattice,
                         aircraft.reference, d.control_names, **kw)


def worker(kind, aircraft, *flags):
    return [PY, "-m", "trimopt.external.worker", kind, aircraft.source, "{input}", "{output}", *flags]


ST = np.array([0.05, 0.0, 0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------------------ set-up
@pytest.mark.parametrize("command, match", [
    ([], "empty"), ("", "empty"), ([PY, 3], "list of strings"), (None, "list of strings"),
    ([PY, "{inptu}"], "unknown placeholder"),
])
def test_bad_command_is_model_error(aircraft, command, match):
    d = aircraft.aero
    with pytest.raises(ModelError, match=match):
        ExternalLoads(command, d.lattice, aircraft.reference, d.control_names)


def test_bad_options_are_model_errors(aircraft, model_dir):
    with pytest.raises(ModelError, match="timeout"):
        fake_loads(aircraft, model_dir, timeout=0)
    ext = fake_loads(aircraft, model_dir)
    with pytest.raises(ModelError, match="state"):
        ext.loads(np.zeros(4), [0.0], 50.0, 0.2)
    with pytest.raises(ModelError, match="control"):
        ext.loads(ST, [0.0, 1.0], 50.0, 0.2)
    with pytest.raises(ModelError, match="deformation"):
        ext.set_deformation(np.zeros((2, 4, 3)))
    assert ext.n_loads_evaluations == 0


# ------------------------------------------------------------------------------------ exchange
def test_input_file_output_and_kept_runs(aircraft, model_dir, tmp_path):
    """Input: state/controls by name, the deformed corners and the deformation; output parsed; runs kept."""
    ext = fake_loads(aircraft, model_dir, keep_runs=tmp_path / "runs", rho=0.8)
    lat = aircraft.aero.lattice
    dx = np.zeros_like(lat.corners_g)
    dx[..., 2] = 0.01 * lat.corners_g[..., 1] ** 2
    ext.set_deformation(dx)
    L = ext.loads(ST, [0.02], 60.0, 0.3)
    assert L.CL == pytest.approx(0.25 + 5.5 * 0.05 + 0.35 * 0.02 + 8.0 * 0.05**2, abs=1e-15)
    assert L.coefficients.shape == (6,) and L.panel_force_g.shape == (lat.n_panels, 3)
    assert L.outputs == {"note": "fake"}
    np.testing.assert_array_equal(L.force_points_g, lat.deflect([0.02]).deformed(dx).mid_g)  # default points
    runs = sorted((tmp_path / "runs").iterdir())
    assert len(runs) == 1 and runs[0].name.startswith("aero_external-00001")
    assert {p.name for p in runs[0].iterdir()} >= {"input.json", "output.json", "stdout.log", "stderr.log"}
    inp = json.loads((runs[0] / "input.json").read_text())
    assert inp["format"] == "trimopt.external.loads" and inp["version"] == 1
    assert inp["state"] == dict(zip(("alpha", "beta", "p", "q", "r"), ST.tolist()))
    assert inp["controls"] == {"eta": 0.02}
    assert inp["V"] == 60.0 and inp["mach"] == 0.3 and inp["rho"] == 0.8 and inp["qbar"] == 0.5 * 0.8 * 3600
    assert inp["reference"]["S"] == 15.0 and inp["surfaces"] == ["wing", "htail"]
    np.testing.assert_array_equal(np.array(inp["corners_g"]), lat.corners_g + dx)  # JSON round trip is exact
    np.testing.assert_array_equal(np.array(inp["corner_displacements_g"]), dx)
    assert L.run.run_dir == str(runs[0]) and L.run.returncode == 0
    # a repeated evaluation is a cache hit; a new deformation is not
    assert ext.loads(ST, [0.02], 60.0, 0.3) is L and ext.n_loads_evaluations == 1 and ext.n_cache_hits == 1
    ext.set_deformation(None)
    ext.loads(ST, [0.02], 60.0, 0.3)
    assert ext.n_loads_evaluations == 2
    assert json.loads(sorted((tmp_path / "runs").iterdir())[1].joinpath("input.json").read_text())[
        "corner_displacements_g"] is None


def test_temporary_run_directories_are_removed(aircraft, model_dir):
    ext = fake_loads(aircraft, model_dir)
    L = ext.loads(ST, [0.0], 60.0, 0.3)
    assert L.run.run_dir is None and ext.runs_dir is None
    assert "{input}" in ext.command and "trimopt-aero_external-" in L.run.command
    assert not Path(L.run.command.split()[-2]).exists()


def test_function_is_the_aero_contract_with_fd_jacobian(aircraft, model_dir):
    """function(): aero(state[5], controls[n_c], V, mach) -> C[6]; its Jacobian by CasADi finite differences."""
    ext = fake_loads(aircraft, model_dir)
    f = ext.function()
    assert f.name_in() == ["state", "controls", "V", "mach"] and f.name_out() == ["C"]
    assert f is ext.function()
    C = np.array(f(ST, [0.1], 60.0, 0.3)).ravel()
    assert C[0] == pytest.approx(0.25 + 5.5 * 0.05 + 0.035 + 0.02) and C[4] == pytest.approx(0.05 - 0.06 - 0.14)
    s, c = ca.MX.sym("s", 5), ca.MX.sym("c", 1)
    out = f(s, c, 60.0, 0.3)
    J = ca.Function("J", [s, c], [ca.jacobian(out, s), ca.jacobian(out, c)])
    Js, Jc = (np.array(M) for M in J(ST, [0.1]))
    np.testing.assert_allclose(np.column_stack([Js[:, 0], Jc[:, 0]])[[0, 4]], [[5.5 + 16.0 * 0.05, 0.35], [-1.2, -1.4]],
                               atol=1e-6)
    assert ext.n_loads_evaluations >= 3


# ------------------------------------------------------------------------------------ failures
def assert_names_command(err: CouplingError, *parts):
    msg = str(err)
    for p in parts:
        assert p in msg, msg
    assert "trimopt.external.worker" in msg and "command:" in msg


def test_crash_names_command_exit_code_and_stderr_tail(aircraft):
    d = aircraft.aero
    ext = ExternalLoads(worker("vlm", aircraft, "--fail", "crash"), d.lattice, aircraft.reference)
    with pytest.raises(CouplingError) as info:
        ext.loads(ST, [0.0], 60.0, 0.3)
    msg = str(info.value)
    assert_names_command(info.value, "exit code 3", "simulated crash of the vlm solver",
                         "last 20 of 25 lines", "worker diagnostic line 24", "worker diagnostic line 06")
    assert "worker diagnostic line 05" not in msg  # only the tail
    assert ext.last_error is info.value and ext.n_loads_evaluations == 1 and ext.last_loads is None


@pytest.mark.parametrize("mode, match", [
    ("garbage", "is not valid JSON"),
    ("missing", "no output file output.json"),
])
def test_bad_output_files(aircraft, mode, match):
    d = aircraft.aero
    ext = ExternalLoads(worker("vlm", aircraft, "--fail", mode), d.lattice, aircraft.reference)
    with pytest.raises(CouplingError, match=match) as info:
        ext.loads(ST, [0.0], 60.0, 0.3)
    assert_names_command(info.value, "stderr")
    assert ext.last_error is info.value


@pytest.mark.parametrize("mode, match", [
    ("nan", "'CL' is not finite"),
    ("shape", r"'panel_force_g' has shape \(15, 3\), expected \(16, 3\)"),
    ("keys", "missing key 'Cm'"),
])
def test_malformed_outputs_of_a_solve(aircraft, mode, match):
    """NaN, wrong shapes and missing keys in an otherwise valid output (the worker solves first, ~0.5 s)."""
    d = aircraft.aero
    ext = ExternalLoads(worker("vlm", aircraft, "--fail", mode), d.lattice, aircraft.reference, d.control_names)
    with pytest.raises(CouplingError, match="malformed output: " + match) as info:
        ext.loads(ST, [0.0], 60.0, 0.3)
    assert ext.last_error is info.value


def _dead(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as fh:
            return any(line.split()[:2] == ["State:", "Z"] for line in fh)
    except FileNotFoundError:
        return True


def test_timeout_kills_the_process_group(aircraft, tmp_path):
    d = aircraft.aero
    ext = ExternalLoads(worker("vlm", aircraft, "--fail", "sleep", "--sleep", "60"), d.lattice,
                        aircraft.reference, timeout=1.0, keep_runs=tmp_path)
    t0 = time.perf_counter()
    with pytest.raises(CouplingError, match=r"timed out after 1 s \(process group killed\)") as info:
        ext.loads(ST, [0.0], 60.0, 0.3)
    assert time.perf_counter() - t0 < 5.0
    assert_names_command(info.value, "sleeping 60.0 s", "run directory:")
    run = next(tmp_path.iterdir())
    pid = int((run / "grandchild.pid").read_text())
    for _ in range(50):  # the grandchild (same process group) is killed with the worker
        if _dead(pid):
            break
        time.sleep(0.05)
    assert _dead(pid)
    assert ext.last_error is info.value


def test_cannot_start_and_killed_by_signal(aircraft):
    d = aircraft.aero
    ext = ExternalLoads(["/nonexistent/solver", "{input}"], d.lattice, aircraft.reference)
    with pytest.raises(CouplingError, match="cannot start it") as info:
        ext.loads(ST, [0.0], 60.0, 0.3)
    assert "/nonexistent/solver" in str(info.value) and ext.last_error is info.value
    ext = ExternalLoads(["sh", "-c", "echo dying >&2; kill -9 $$"], d.lattice, aircraft.reference)
    with pytest.raises(CouplingError, match=r"killed by signal SIGKILL \(exit code -9\)") as info:
        ext.loads(ST, [0.0], 60.0, 0.3)
    assert "dying" in str(info.value) and "sh -c" in str(info.value)


# ------------------------------------------------------------------------------------ structure
def test_structural_points_and_points_files(tmp_path):
    pts = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 2.0, 0.1], [1.0, 2.0, 0.1]])
    (tmp_path / "p.json").write_text(json.dumps({"points_g": pts.tolist(), "point_nodes": [1, 1, 2, 2]}))
    np.savetxt(tmp_path / "p.txt", np.column_stack([pts, [1, 1, 2, 2]]), header="x y z rib")
    for name in ("p.json", "p.txt"):
        sp = read_points_file(tmp_path / name)
        np.testing.assert_array_equal(sp.points_g, pts)
        assert sp.point_nodes.tolist() == [1, 1, 2, 2] and sp.source.endswith(name)
    with pytest.raises(ModelError, match="point_nodes"):
        StructuralPoints(pts, [1, 2])
    (tmp_path / "bad.txt").write_text("1 2 3\n")
    with pytest.raises(ModelError, match="four columns"):
        read_points_file(tmp_path / "bad.txt")
    with pytest.raises(ModelError, match="exactly one"):
        ExternalStructure(["x"])


def test_structure_tip_values_from_points_or_program(model_dir):
    """Without tip values in the output they come from the tip rib: z of the tip point, LE/TE pitch."""
    x = np.array([0.0, 0.4, 1.6])  # LE, axis, TE of each rib
    pts = np.array([[xi + 0.1 * k, 2.0 * k, 0.05 * k] for k in range(1, 4) for xi in x])
    spec = StructuralPoints(pts, np.repeat([1, 2, 3], 3))
    cmd = [PY, str(model_dir / "fake_structure.py"), "{input}", "{output}"]
    es = ExternalStructure(cmd, spec=spec)
    assert (es.le_point, es.tip_point, es.te_point) == (6, 7, 8)
    F = np.zeros((9, 3))
    F[:, 2] = 100.0
    d = es.solve_point_forces(F)
    th, w = 1e-4 * 900, 1e-3 * 900
    assert d.tip_twist == pytest.approx(th, rel=1e-12) and not d.from_program
    x7, z7 = pts[7, 0] - 1.0, pts[7, 2]
    assert d.tip_deflection == pytest.approx(-x7 * np.sin(th) + z7 * np.cos(th) - z7 + w, rel=1e-12)
    assert d.max_displacement == pytest.approx(np.linalg.norm(d.point_displacements_g, axis=1).max())
    assert es.n_solves == 1 and es.last_result is d
    es2 = ExternalStructure(cmd + ["tip"], spec=spec, tip_point=4)
    d2 = es2.solve_point_forces(F)
    assert (d2.tip_deflection, d2.tip_twist, d2.from_program) == (123.0, 0.5, True)
    with pytest.raises(ModelError, match="F_points_g"):
        es.solve_point_forces(np.zeros((8, 3)))
    with pytest.raises(ModelError, match="tip_point"):
        ExternalStructure(cmd, spec=spec, tip_point=9)


@pytest.mark.parametrize("mode, match", [("crash", "exit code 3"), ("garbage", "not valid JSON")])
def test_structure_failures(aircraft, mode, match):
    from trimopt.structure.wing import build_wing_beam

    beam = build_wing_beam(aircraft.extra["structure"], aircraft.aero.surfaces[0])
    es = ExternalStructure(worker("beam", aircraft, "--fail", mode), spec=beam.spec)
    with pytest.raises(CouplingError, match=match) as info:
        es.solve_point_forces(np.zeros((beam.spec.n_points, 3)))
    assert "external structure command failed" in str(info.value) and es.last_error is info.value
    assert "trimopt.external.worker beam" in str(info.value)


# ------------------------------------------------------------------------------------ trim
@pytest.mark.parametrize("solver", ["newton", "ipopt"])
def test_failing_program_stops_the_trim_cleanly(aircraft, model_dir, tmp_path, solver):
    """A program that crashes mid-trim: LOADS_FAILED, success False, the history so far kept."""
    from trimopt.flight.conditions import FlightCondition
    from trimopt.flight.eom import FlightModel
    from trimopt.trim.newton import NewtonOptions, solve_newton
    from trimopt.trim.nlp import solve_ipopt
    from trimopt.trim.status import TrimStatus

    env = {"FAKE_COUNTER": str(tmp_path / "count"), "FAKE_FAIL_AFTER": "6"}
    ext = fake_loads(aircraft, model_dir, env=env)
    model = FlightModel(aircraft, ext, dof=3)
    problem = make_problem(model, FlightCondition.from_mach(0.2, 1000.0), "simplified", CL=0.6)
    if solver == "newton":
        r = solve_newton(problem, NewtonOptions(jacobian="fd"))
    else:
        r = solve_ipopt(problem)
    assert r.status is TrimStatus.LOADS_FAILED and not r.success
    assert "exit code 4" in r.message and "fake solver: residual exploded" in r.message
    assert "fake_loads.py" in r.message
    assert len(r.history) >= (2 if solver == "newton" else 1) and r.evaluations["loads"] >= 6
    assert isinstance(ext.last_error, CouplingError)
    assert int((tmp_path / "count").read_text()) >= 7
    # the same program without the failure trims
    os.remove(tmp_path / "count")
    ok = fake_loads(aircraft, model_dir)
    problem = make_problem(FlightModel(aircraft, ok, dof=3), FlightCondition.from_mach(0.2, 1000.0), "simplified",
                           CL=0.6)
    r = solve_newton(problem, NewtonOptions(jacobian="fd"))
    assert r.success and r.outputs["CL"] == pytest.approx(0.6, abs=1e-8)


# ------------------------------------------------------------------------------------ case-file table
def test_external_table(tmp_path):
    from trimopt.external import external_table

    case = tmp_path / "case.toml"
    kw = external_table({"loads": ["{python}", "-m", "trimopt.external.worker", "vlm", "{model}", "{input}",
                                   "{output}"], "structure": "bin/fe_wrapper {input} {output}", "timeout": 30,
                         "keep_runs": "runs", "env": {"OMP_NUM_THREADS": 1}, "points": "pts.txt"}, case)
    assert kw["loads_command"][3] == "vlm" and kw["structure_command"] == [str(tmp_path / "bin/fe_wrapper"), "{input}",
                                                                     "{output}"]
    assert kw["timeout"] == 30.0 and kw["keep_runs"] == tmp_path / "runs"
    assert kw["structure_points"] == tmp_path / "pts.txt" and kw["env"] == {"OMP_NUM_THREADS": "1"}
    assert external_table({"keep_runs": False}, case) == {"keep_runs": None}
    for table, key in (({"load": ["x"]}, "coupling.external.load"),
                       ({"loads": ["x", "{inpt}"]}, "coupling.external.loads"),
                       ({"timeout": -1}, "coupling.external.timeout"),
                       ({"points": "p.txt"}, "coupling.external.points"),
                       ({"env": {"A": True}}, "coupling.external.env")):
        with pytest.raises(ModelError) as info:
            external_table(table, case)
        assert info.value.key == key and info.value.file == str(case)
