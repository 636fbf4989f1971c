"""Issue 13 items 7 and 8 from the command line: output paths checked before the solve and named in
write errors, no temporaries left, plot formats, exit code 2 for sweeps whose failures are all bad input."""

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
