"""`trimopt sweep` and `trimopt plot` through their argparse registration: exit codes 0/1/2, output
files, --help examples, quiet/verbose. The parser is built here as the lead's cli.py will build it."""

import argparse
import csv
from pathlib import Path

import pytest

from trimopt.cli.study import add_plot_parser, add_sweep_parser, main
from trimopt.errors import ModelError

ROOT = Path(__file__).resolve().parents[2]
SWEEPS = ROOT / "models" / "sweeps"
CASES = ROOT / "models" / "cases"


def run(argv):
    """What trimopt.cli.main does: parse, call func, ModelError -> 2."""
    parser = argparse.ArgumentParser(prog="trimopt")
    sub = parser.add_subparsers(dest="command", required=True)
    add_sweep_parser(sub)
    add_plot_parser(sub)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ModelError:
        return 2


LABELLED_SWEEP = """
name = "mach_labelled"
case = "{case}"
mode = "grid"
[[parameters]]
name = "route"
values = ["rigid"]
[[parameters]]
name = "mach"
key = "condition.mach"
values = [0.4, 0.5, 0.6, 0.7, 0.75, 0.8]
"""


def test_sweep_all_points_ok_exit_0_and_plot(tmp_path, capsys):
    """A label column (a parameter without key) and a Mach grid on the fast linear case (the shipped
    mach_rigid_elastic sweep runs FSI points and is exercised by scripts/study_rigid_elastic.py)."""
    stem = tmp_path / "rigid_elastic"
    sweep = tmp_path / "labelled.toml"
    sweep.write_text(LABELLED_SWEEP.format(case=(CASES / "linear_cruise.toml").as_posix()))
    assert run(["sweep", str(sweep), "--output", str(stem), "--verbose"]) == 0
    out, err = capsys.readouterr()
    assert "6/6 points trimmed" in out and "point    5" in err
    with open(f"{stem}.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["route"] for r in rows] == ["rigid"] * 6
    assert {"point", "mach", "success", "status", "iterations", "warm_start", "alpha", "alpha_deg", "eta_deg",
            "thrust", "D", "gamma_deg"} <= set(rows[0])
    png = tmp_path / "fig.png"
    assert run(["plot", str(stem), "--x", "mach", "--y", "alpha_deg,eta_deg,thrust,D", "--by", "route",
                "--output", str(png)]) == 0
    assert png.stat().st_size > 10_000


def test_sweep_output_directory_and_quiet(tmp_path, capsys):
    assert run(["sweep", str(SWEEPS / "climb_cruise_descent.toml"), "-o", str(tmp_path), "-q"]) == 0
    assert capsys.readouterr() == ("", "")
    assert (tmp_path / "climb_cruise_descent.csv").exists()
    assert (tmp_path / "climb_cruise_descent.summary.json").exists()
    # existing results: bad input unless --resume / --overwrite
    assert run(["sweep", str(SWEEPS / "climb_cruise_descent.toml"), "-o", str(tmp_path), "-q"]) == 2
    assert run(["sweep", str(SWEEPS / "climb_cruise_descent.toml"), "-o", str(tmp_path), "-q", "--resume"]) == 0


def test_some_points_failed_exit_1(tmp_path, capsys):
    sweep = tmp_path / "gamma.toml"
    sweep.write_text(f'case = "{(CASES / "linear_climb_beyond_thrust.toml").as_posix()}"\n'
                     '[[parameters]]\nkey = "condition.gamma_deg"\nvalues = [3.0, 12.0]\n')
    assert run(["sweep", str(sweep), "-o", str(tmp_path / "g"), "-q"]) == 1
    assert "1 of 2 points failed" in capsys.readouterr().err
    png = tmp_path / "g.png"
    assert run(["plot", str(tmp_path / "g.jsonl"), "--x", "gamma_deg", "--y", "thrust", "-q"]) == 0
    assert png.exists()


def test_bad_input_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'case = "{(CASES / "linear_cruise.toml").as_posix()}"\n[[parameters]]\nkey = "condition.mach"\n')
    assert main(["sweep", str(bad), "-o", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "bad input" in err and str(bad) in err and "parameters[0]" in err
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert main(["plot", str(tmp_path / "nothing")]) == 2
    assert main(["sweep", str(SWEEPS / "mach_rigid_elastic.toml"), "--scheduler", "tcp://x:1"]) == 2


def test_plot_unknown_column_exit_2(tmp_path, capsys):
    stem = tmp_path / "r"
    assert run(["sweep", str(SWEEPS / "climb_cruise_descent.toml"), "-o", str(stem), "-q"]) == 0
    assert main(["plot", str(stem), "--y", "nothing_deg"]) == 2
    assert "nothing_deg" in capsys.readouterr().err
    assert main(["plot", str(stem), "--y", ","]) == 2  # no column at all: it crashed in matplotlib (session 14)
    assert "no column to plot" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["sweep", "plot"])
def test_help_has_examples_and_exit_codes(command, capsys):
    with pytest.raises(SystemExit) as info:
        run([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "examples:" in out and f"trimopt {command} " in out and "exit codes" in out
    assert "--point-delay" not in out


def test_sweep_set_fixes_a_key_for_every_point_and_guards_resume(tmp_path):
    """``--set KEY=VALUE`` as on trim: every point gets it (the linear cruise at 3000 m needs less α than at
    its file's 8000 m, at every Mach number), a swept key cannot be set (exit 2), and a resume with other
    --set values is refused as results of a different sweep (exit 2), the same ones continue (exit 0)."""
    sweep = tmp_path / "labelled.toml"
    sweep.write_text(LABELLED_SWEEP.format(case=(CASES / "linear_cruise.toml").as_posix()))

    def alphas(stem):
        with open(f"{stem}.csv", newline="") as fh:
            return [float(r["alpha_deg"]) for r in csv.DictReader(fh)]

    assert run(["sweep", str(sweep), "-q", "-o", str(tmp_path / "base")]) == 0
    assert run(["sweep", str(sweep), "-q", "-o", str(tmp_path / "low"), "--set", "condition.altitude=3000"]) == 0
    base, low = alphas(tmp_path / "base"), alphas(tmp_path / "low")
    assert len(low) == 6 and all(a < b - 1e-3 for a, b in zip(low, base))
    assert run(["sweep", str(sweep), "-q", "-o", str(tmp_path / "x"), "--set", "condition.mach=0.5"]) == 2
    assert run(["sweep", str(sweep), "-q", "-o", str(tmp_path / "low"), "--resume",
                "--set", "condition.altitude=4000"]) == 2
    assert run(["sweep", str(sweep), "-q", "-o", str(tmp_path / "low"), "--resume",
                "--set", "condition.altitude=3000"]) == 0
