"""Issue 13 items 7 and 8 from the command line: output paths checked before the solve and named in
write errors, no temporaries left, plot formats, exit code 2 for sweeps whose failures are all bad input."""

import csv
import errno
import json
from pathlib import Path

import pytest
from calculix_check import require_module
from helpers import MODELS

from trimopt.cli import main

CASE = MODELS / "cases" / "linear_cruise.toml"


def test_output_under_a_regular_file_is_refused_before_the_solve(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    code = main(["trim", str(CASE), "-o", str(blocker / "sub" / "r.json")])
    assert code == 2
    err = capsys.readouterr()
    assert "is a file, not a folder" in err.err and str(blocker) in err.err
    assert " it " not in err.out  # no iteration table: refused before the solve


def test_output_that_is_a_folder_is_refused(tmp_path, capsys):
    assert main(["trim", str(CASE), "-q", "-o", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_full_disk_names_the_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "r.json"

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    from trimopt.cli.common import write_text_atomic

    monkeypatch.setattr(Path, "write_text", full)
    with pytest.raises(OSError) as info:
        write_text_atomic(target, "{}")
    assert info.value.filename == str(target) and "No space" in info.value.strerror
    assert list(tmp_path.iterdir()) == []


def test_full_disk_from_cli_names_the_file(tmp_path, monkeypatch, capsys):
    target = tmp_path / "r.json"
    real = Path.write_text

    def full(self, *a, **k):
        if self.name.endswith(".tmp"):
            real(self, "partial")  # a temporary half written, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", full)
    assert main(["trim", str(CASE), "-q", "-o", str(target)]) == 2
    err = capsys.readouterr().err
    assert f"cannot write {target}: No space left on device" in err
    assert list(tmp_path.iterdir()) == []


def test_plot_unknown_format_is_bad_input(tmp_path, capsys):
    results = tmp_path / "r.jsonl"
    results.write_text("")
    assert main(["plot", str(results), "--x", "mach", "--y", "alpha", "-o", str(tmp_path / "p.xyz")]) == 2
    err = capsys.readouterr().err
    assert "'xyz'" in err and "png" in err and "Traceback" not in err


def test_sweep_with_only_bad_input_points_exits_2(tmp_path, capsys):
    """A value that is invalid only at some points (Mach 5 has no ISA/thrust trouble, but a negative
    altitude is bad input) → the failures are all bad input → exit 2."""
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'case = "{CASE.as_posix()}"\n[[parameters]]\nkey = "condition.altitude"\n'
                     'values = [8000.0, -5.0]\n')
    code = main(["sweep", str(sweep), "-o", str(tmp_path / "out" / "s"), "--quiet"])
    recs = [json.loads(line) for line in (tmp_path / "out" / "s.jsonl").read_text().splitlines()]
    assert sorted(r["status"] for r in recs) == ["bad_input", "quality_tolerance"]
    assert code == 2


@pytest.mark.parametrize("flags", [["--setup", "C1"], ["--case", "2"]])
def test_avl_only_options_with_a_case_file_are_bad_input(flags, capsys):
    """AVL-only options of `trimopt trim` given with a TOML case were ignored silently."""
    assert main(["trim", str(CASE), "-q", *flags]) == 2
    assert flags[0] in capsys.readouterr().err


@pytest.mark.parametrize("flags", [["--rigid"], ["--route", "partitioned"], ["--subcase", "2"],
                                   ["--variant", "restrained"]])
def test_nastran_only_options_with_a_case_file_are_bad_input(flags, capsys):
    """Nastran-only options of `trimopt trim` given with a TOML case were ignored silently (session 14: the
    elastic ROM case with --rigid trimmed elastic, exit 0)."""
    assert main(["trim", str(CASE), "-q", *flags]) == 2
    assert flags[0] in capsys.readouterr().err


def test_nastran_output_checked_before_the_solve(tmp_path, capsys):
    require_module("pyNastran")
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    deck = MODELS / "nastran" / "ha144a.bdf"
    assert main(["trim", str(deck), "--subcase", "1", "-q", "-o", str(blocker / "r.json")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_analyze_output_checked(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert main(["analyze", str(CASE), "-q", "--csv", str(blocker / "s.csv")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["derivatives", "divergence"])
def test_avl_model_to_a_case_file_command_is_refused(command, capsys):
    """Review item 3: `trimopt derivatives|divergence MODEL.avl` reported "TOML syntax error … line 1,
    column 9"; they say which commands take an AVL model and how to convert it."""
    model = MODELS / "avl" / "uav.avl"
    assert main([command, str(model), "-q"]) == 2
    err = capsys.readouterr().err
    assert "TOML syntax" not in err and f"`trimopt {command}` does not take AVL models" in err
    assert f"`trimopt trim {model}`" in err and f"`trimopt analyze {model}`" in err
    assert f"`trimopt convert {model}`" in err


def test_condition_errors_name_the_dotted_key_from_the_command_line(capsys):
    """Review items 1 and 2, as typed."""
    assert main(["trim", str(CASE), "-q", "--set", "condition.type=descent", "--set", "condition.gamma_deg=3"]) == 2
    err = capsys.readouterr().err
    assert "key 'condition.gamma_deg'" in err and "got 3 deg" in err and "rad" not in err
    assert main(["trim", str(CASE), "-q", "--set", "condition.altitude=30000"]) == 2
    assert "key 'condition.altitude'" in capsys.readouterr().err


ELASTIC = MODELS / "cases" / "transport_cruise_elastic_rom.toml"


def test_derivatives_ratio_column_says_restrained_over_rigid(capsys):
    """Review item 4: the column of restrained / rigid was labelled "elastic/rigid"."""
    assert main(["derivatives", str(ELASTIC)]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(line for line in lines if "unrestrained" in line)
    assert header.split() == ["rigid", "restrained", "unrestrained", "restrained/rigid"]
    line = next(line for line in lines if line.split()[0] == "CL_alpha")
    row = line.split()
    assert float(row[4]) == pytest.approx(float(row[2]) / float(row[1]), abs=1e-4)
    assert len(header) == len(line)  # the label right-aligned over its column


def test_divergence_quotes_no_ratio_of_a_root_outside_the_aerodynamics(capsys):
    """Review item 5: "no divergence below q̄ = 18505 Pa … the root lies outside its aerodynamics", then
    "q̄ / q_D = 0.0023" from that root."""
    assert main(["divergence", str(ELASTIC), "--solver", "newton"]) == 0
    out = capsys.readouterr().out
    assert "no divergence below q̄ = 18505.4 Pa" in out and "outside its subsonic aerodynamics" in out
    trimmed = next(line for line in out.splitlines() if "trimmed with newton" in line)
    assert "q_D =" not in trimmed and "0.0023" not in trimmed
    assert "0.7225 x the 18505.4 Pa below which it does not diverge" in trimmed


def test_cg_sweep_comment_matches_its_drag(tmp_path):
    """Review item 6: models/sweeps/cg_linear.toml said a forward CG gives "more lift and more induced
    drag", but the linear model's drag falls as the CG moves forward (one polar in the total CL; the thrust
    carries more of the weight at the higher alpha)."""
    sweep_file = MODELS / "sweeps" / "cg_linear.toml"
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'case = "{(MODELS / "cases" / "linear_cruise.toml").as_posix()}"\n[[parameters]]\n'
                     'name = "cg_x"\nkey = "aircraft.mass.cg[0]"\nvalues = [14.0, 16.6]\n')
    assert main(["sweep", str(sweep), "-o", str(tmp_path / "out" / "s"), "--quiet"]) == 0
    with open(tmp_path / "out" / "s.csv", newline="") as f:
        rows = {float(r["cg_x"]): {k: float(r[k]) for k in ("D", "CL")} for r in csv.DictReader(f)}
    fwd, aft = rows[14.0], rows[16.6]
    assert fwd["D"] < aft["D"] and fwd["CL"] < aft["CL"]
    assert round(fwd["D"]) == 38244 and round(aft["D"]) == 38273
    comment = " ".join(line.lstrip("# ") for line in sweep_file.read_text().splitlines() if line.startswith("#"))
    assert "more induced drag" not in comment
    assert "the drag even falls slightly as the CG moves forward (38273 N at 16.6 m, 38244 N at 14 m)" in comment
