"""`trimopt trim` end to end (issue 2 'done when'): both solvers, JSON contents, exit codes."""

import json
from pathlib import Path

import numpy as np
import pytest

from trimopt.cli import main

CASES = Path(__file__).resolve().parents[2] / "models" / "cases"


@pytest.fixture(scope="module")
def cruise_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    results = {}
    for solver in ("newton", "ipopt"):
        path = out / f"{solver}.json"
        code = main(["trim", str(CASES / "linear_cruise.toml"), "--solver", solver, "--output", str(path), "-q"])
        results[solver] = (code, json.loads(path.read_text()))
    return results


def test_cruise_both_solvers_agree(cruise_results):
    """Same inputs to 1e-6, residual below 1e-8, at most 8 Newton iterations from the shipped guess."""
    (cn, rn), (ci, ri) = cruise_results["newton"], cruise_results["ipopt"]
    assert cn == 0 and ci == 0 and rn["success"] and ri["success"]
    for name in ("alpha", "eta", "theta", "thrust"):
        scale = 1e5 if name == "thrust" else 1.0
        assert abs(rn["inputs"][name] - ri["inputs"][name]) / scale < 1e-6
    assert max(abs(v) for v in rn["residual"]) < 1e-8 and max(abs(v) for v in ri["residual"]) < 1e-8
    assert rn["iterations"] <= 8


def test_json_contents(cruise_results):
    _, r = cruise_results["newton"]
    for key in ("success", "status", "message", "inputs", "outputs", "targets", "quality", "iterations",
                "evaluations", "history"):
        assert key in r
    # every input (trimmed or fixed) and every output, not only the trimmed ones
    assert {"alpha", "eta", "theta", "thrust", "V", "q", "aileron"} <= set(r["inputs"])
    assert {"udot", "wdot", "qdot", "gamma", "nz", "CL", "CD", "Cm", "L", "D"} <= set(r["outputs"])
    assert r["targets"] == {"udot": 0.0, "wdot": 0.0, "qdot": 0.0, "gamma": 0.0}
    assert r["history"][0]["k"] == 0 and len(r["history"]) == r["iterations"] + 1
    assert r["status"] == "quality_tolerance"
    assert r["inputs"]["V"] == pytest.approx(0.6 * 308.0626, rel=1e-5)


def test_unreachable_climb_exit_1(tmp_path, capsys):
    path = tmp_path / "r.json"
    for solver in ("newton", "ipopt"):
        code = main(["trim", str(CASES / "linear_climb_beyond_thrust.toml"), "--solver", solver, "-o", str(path)])
        assert code == 1
        r = json.loads(path.read_text())
        assert not r["success"] and r["status"] in ("bound_blocked", "infeasible")
        assert "'gamma'" in r["message"] and "'thrust'" in r["message"] and "upper bound" in r["message"]
    assert "FAILED" in capsys.readouterr().out


def test_bad_input_exit_2(tmp_path, capsys):
    assert main(["trim", str(tmp_path / "missing.toml")]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text((CASES / "linear_cruise.toml").read_text().replace("[trim.initial]", "[trim.initial]\nthrust_deg = 1"))
    bad.write_text(bad.read_text().replace('aircraft = "../linear_demo.toml"',
                                           f'aircraft = "{(CASES.parent / "linear_demo.toml").as_posix()}"'))
    assert main(["trim", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad input" in err and "trim.initial.thrust_deg" in err


def test_fd_and_ad_jacobians_from_cli(tmp_path):
    for jac in ("fd", "ad"):
        path = tmp_path / f"{jac}.json"
        assert main(["trim", str(CASES / "linear_cruise_2x2.toml"), "--jacobian", jac, "-q", "-o", str(path)]) == 0
        r = json.loads(path.read_text())
        assert r["outputs"]["CL"] == pytest.approx(r["targets"]["CL"], abs=1e-10)
        assert abs(r["outputs"]["Cm"]) < 1e-10


def test_paper_fig1_script(tmp_path):
    """scripts/paper_fig1.py writes a PNG of the 4×4 trim convergence."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("paper_fig1", CASES.parents[1] / "scripts" / "paper_fig1.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "fig1.png"
    assert mod.main(["--output", str(out)]) == 0
    assert out.stat().st_size > 10_000
    assert np.frombuffer(out.read_bytes()[:8], np.uint8).tolist() == [137, 80, 78, 71, 13, 10, 26, 10]
