"""The command line on Nastran decks: output files and their context (units, frame, provenance), the derivative
tables' URDD rows against the AEROBEAM f06, options that do not apply or contradict each other, the console of
a failed trim, the errors for a TRIM pyNastran refuses, and a closed standard output."""

import csv
import io
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from calculix_check import require_module
from helpers import HA144A_DECK, ROOT

require_module("pyNastran")

from trimopt.cli import main  # noqa: E402
from trimopt.post.output import file_hash  # noqa: E402

AEROBEAM = Path(__file__).parents[2] / "data" / "nastran" / "aerobeam.bdf"
#: aerobeam.f06 (NX Nastran 8.5 MP1), the restrained stability derivatives per unit URDD3 / URDD5
F06_URDD = {"CZ_URDD3": 2.379928e-03, "CMY_URDD3": 1.690692e-03, "CZ_URDD5": 4.282390e-02, "CMY_URDD5": 2.813801e-02}


def _deck(tmp_path, old, new, name="deck.bdf"):
    text = HA144A_DECK.read_text()
    assert old in text
    p = tmp_path / name
    p.write_text(text.replace(old, new))
    return p


def _run(*argv):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return main([str(a) for a in argv])


# ------------------------------------------------------------------ item 1: global case control only
def test_deck_without_subcase_is_subcase_1(tmp_path, capsys):
    """Nastran runs a deck with only global case control as one subcase, its id 1."""
    text = HA144A_DECK.read_text()
    start, end = text.index("SUBCASE 1"), text.index("BEGIN BULK")
    p = tmp_path / "nosub.bdf"
    p.write_text(text[:start] + "TRIM = 2\n" + text[end:])
    out = tmp_path / "r.json"
    assert _run("trim", p, "-q", "-o", out) == 0
    d = json.loads(out.read_text())
    assert d["subcase"] == 1 and d["trim"] == 2
    assert _run("trim", p, "--subcase", "1", "-q") == 0


# ------------------------------------------------------------------ item 2: output options of trim
def test_trim_csv_is_the_case_files_table(tmp_path):
    out = tmp_path / "r.csv"
    assert _run("trim", HA144A_DECK, "--subcase", "2", "-q", "-o", out) == 0
    text = out.read_text()
    comments = [ln for ln in text.splitlines() if ln.startswith("#")]
    assert any(f"sha256={file_hash(HA144A_DECK)}" in ln for ln in comments)
    assert any("RCSID 100" in ln for ln in comments) and any("WTMASS" in ln for ln in comments)
    rows = list(csv.DictReader(ln for ln in text.splitlines() if not ln.startswith("#")))
    assert list(rows[0]) == ["group", "name", "value", "unit"]
    got = {(r["group"], r["name"]): (float(r["value"]), r["unit"]) for r in rows}
    assert got[("input", "ANGLEA")][0] == pytest.approx(0.0013730146, rel=1e-6)
    assert got[("input", "ANGLEA")][1] == "rad" and got[("input", "ANGLEA_deg")][1] == "deg"
    assert got[("fixed", "PITCH")] == (0.0, "-")
    assert got[("output", "URDD3")][1] == "g" and got[("target", "URDD3")] == (-1.0, "g")
    assert got[("output", "CZ")][0] == pytest.approx(-8000.0 / (1200.0 * 200.0), rel=1e-9)
    assert got[("wing_root", "bending")][0] == pytest.approx(6.164220e4, rel=1e-6)
    assert ("input", "V") not in got


def test_trim_derivatives_flag_prints_and_writes_the_tables(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert _run("trim", HA144A_DECK, "--subcase", "1", "-d", "-o", out) == 0
    text = capsys.readouterr().out
    assert "NON-DIMENSIONAL STABILITY AND CONTROL DERIVATIVE COEFFICIENTS" in text
    d = json.loads(out.read_text())["derivatives"]
    assert d["rigid"]["CZ_ANGLEA"] == pytest.approx(-5.071, rel=3e-4)
    assert "CMY_URDD3" in d["restrained"]


@pytest.mark.parametrize("flag,value,hint", [("--section-loads", "loads.csv", "monitor.wing_root"),
                                             ("--vtk", "vtk", "monitor.box_force")])
def test_case_file_only_outputs_name_what_a_deck_offers(tmp_path, capsys, flag, value, hint):
    assert _run("trim", HA144A_DECK, "--subcase", "1", "-q", flag, tmp_path / value) == 2
    err = capsys.readouterr().err
    assert "bad input" in err and flag in err and hint in err and "-o R.json" in err


# ------------------------------------------------------------------ item 3: suffixes before the solve
@pytest.mark.parametrize("command,name", [("derivatives", "der.csv"), ("derivatives", "der.png"),
                                          ("divergence", "div.txt"), ("trim", "r.png")])
def test_output_suffix_is_checked_before_the_solve(tmp_path, capsys, command, name):
    target = tmp_path / name
    assert _run(command, HA144A_DECK, "--subcase", "1", "-q", "-o", target) == 2
    err = capsys.readouterr().err
    assert "the suffix must be one of .json" in err and "--output" in err
    assert not target.exists()


# ------------------------------------------------------------------ item 4: units, frame, provenance
def test_trim_json_says_units_frame_reference_and_provenance(tmp_path):
    out = tmp_path / "r.json"
    assert _run("trim", HA144A_DECK, "--subcase", "2", "-q", "-o", out) == 0
    d = json.loads(out.read_text())
    u = d["units"]
    assert "WTMASS (0.031081)" in u["mass"] and u["angles"].startswith("rad")
    assert "URDD1-3 in g" in u["accelerations"] and "PITCH = q REFC/(2V)" in u["rates"]
    f = d["frame"]
    assert f["rcsid"] == 100 and f["origin_basic"] == [15.0, 0.0, 0.0] and f["half_model"] is True
    assert f["axes_basic"]["x"] == pytest.approx([-1.0, 0.0, 0.0]) and "half_model_values" in f
    assert d["reference"] == {"REFC": 10.0, "REFB": 40.0, "REFS": 200.0, "ACSID": 1, "RCSID": 100, "mach": 0.9,
                              "q": 1200.0, "trim": 2, "subcase": 2}
    prov = d["provenance"]
    assert prov["input_files"] == [{"path": str(HA144A_DECK.resolve()), "sha256": file_hash(HA144A_DECK)}]
    assert prov["trimopt_version"] and prov["date"]
    assert set(d["inputs"]) == {"ANGLEA", "PITCH", "ELEV"}  # no placeholder V = 1
    assert {"CZ", "CMY"} <= set(d["outputs"]) and {"CZ", "CMY"} <= set(d["monitor"]["aero"])


def test_derivatives_and_divergence_json_carry_the_context(tmp_path):
    der, div = tmp_path / "d.json", tmp_path / "q.json"
    assert _run("derivatives", HA144A_DECK, "--subcase", "1", "-q", "-o", der) == 0
    assert _run("divergence", HA144A_DECK, "--subcase", "1", "-q", "-o", div) == 0
    d, q = json.loads(der.read_text()), json.loads(div.read_text())
    for payload in (d, q):
        assert {"units", "frame", "reference", "provenance"} <= set(payload)
        assert payload["provenance"]["input_files"][0]["sha256"] == file_hash(HA144A_DECK)
    assert "whole_aircraft_values" in d["frame"] and d["reference"]["q"] == 40.0
    assert set(d["rigid"]) >= {"CZ_0", "CMY_0", "CZ_ANGLEA", "CMY_ELEV"}  # the f06's names, as the trim's
    assert not any(k.startswith(("Cz_", "Cm_")) for k in d["rigid"])


def test_units_without_aunits_are_length_per_second_squared(tmp_path):
    p = _deck(tmp_path, "PARAM,AUNITS,.031081", "$ no AUNITS")
    out = tmp_path / "r.json"
    assert _run("trim", p, "--subcase", "1", "-q", "-o", out) in (0, 1)
    assert "length/s^2" in json.loads(out.read_text())["units"]["accelerations"]


# ------------------------------------------------------------------ item 5: URDD rows of the stability table
def test_derivatives_urdd_rows_match_the_f06(tmp_path, capsys):
    out = tmp_path / "d.json"
    assert _run("derivatives", AEROBEAM, "--subcase", "1", "-o", out) == 0
    text = capsys.readouterr().out
    d = json.loads(out.read_text())
    for key, ref in F06_URDD.items():
        assert d["restrained"][key] == pytest.approx(ref, rel=1e-6), key
        assert d["rigid"][key] == 0.0 and abs(d["unrestrained"][key]) < 1e-12
    rows = {tuple(ln.split()[:2]): ln.split()[2:] for ln in text.splitlines() if ln.startswith("  URDD")}
    assert float(rows[("URDD3", "CZ")][1]) == pytest.approx(F06_URDD["CZ_URDD3"], rel=1e-6)
    assert float(rows[("URDD5", "CMY")][1]) == pytest.approx(F06_URDD["CMY_URDD5"], rel=1e-6)


# ------------------------------------------------------------------ item 6: a failed trim's reason
def test_failed_trim_prints_its_message(tmp_path, capsys):
    """ELEV limited to 0.1 rad (PULIM) where subcase 1 needs 0.49: the trim fails on the bound and says so."""
    p = _deck(tmp_path, "AESURF,505,ELEV,1,1000", "AESURF,505,ELEV,1,1000,,,,,\n,,,-0.1,0.1")
    assert _run("trim", p, "--subcase", "1") == 1
    out = capsys.readouterr().out
    assert "(FAILED)" in out and "message: " in out and "ELEV" in out.split("message: ")[1]


# ------------------------------------------------------------------ item 7: errors and contradictions
@pytest.mark.parametrize("old,new,words", [
    ("TRIM,2,0.9,1200.0,", "TRIM,2,1.0,1200.0,", "TRIM 2 MACH = 1: trimopt trims 0 <= MACH < 1"),
    ("TRIM,2,0.9,1200.0,", "TRIM,2,0.9,-100.0,", "TRIM 2 Q = -100: the dynamic pressure must be > 0"),
    ("TRIM,2,0.9,1200.0,", "TRIM,2,0.9,0.0,", "TRIM 2 Q = 0: the dynamic pressure must be > 0"),
])
def test_trim_card_pynastran_refuses_is_named(tmp_path, capsys, old, new, words):
    p = _deck(tmp_path, old, new)
    assert _run("trim", p, "--subcase", "1", "-q") == 2  # subcase 1 too: pyNastran refuses the whole deck
    err = capsys.readouterr().err
    assert words in err and "key 'TRIM 2'" in err and "AssertionError" not in err


def test_analyze_refuses_a_deck_and_names_the_commands(capsys):
    assert _run("analyze", HA144A_DECK) == 2
    err = capsys.readouterr().err
    assert "`trimopt analyze` does not take Nastran decks" in err and "TOML syntax error" not in err
    assert f"`trimopt derivatives {HA144A_DECK}`" in err


@pytest.mark.parametrize("flags,key", [(["--rigid", "--variant", "restrained"], "--variant"),
                                       (["--rigid", "--route", "partitioned"], "--route")])
def test_contradictory_options_are_refused(capsys, flags, key):
    assert _run("trim", HA144A_DECK, "--subcase", "1", "-q", *flags) == 2
    err = capsys.readouterr().err
    assert "contradict" in err and f"key '{key}'" in err


@pytest.mark.parametrize("flags", [["--variant", "restrained"], ["--route", "partitioned"]])
def test_elastic_options_with_a_rigid_trim_card_are_refused(tmp_path, capsys, flags):
    p = _deck(tmp_path, "TRIM,1,0.9,40.0,PITCH,0.0,URDD3,-1.0,", "TRIM,1,0.9,40.0,PITCH,0.0,URDD3,-1.0,0.0")
    assert _run("trim", p, "--subcase", "1", "-q", *flags) == 2
    assert "AEQR = 0" in capsys.readouterr().err
    assert _run("trim", p, "--subcase", "1", "-q") == 0  # rigid by its TRIM, as before


class _ClosedPipe(io.TextIOBase):
    """A standard output whose reader has gone (``| head``)."""

    def writable(self):
        return True

    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        raise BrokenPipeError(32, "Broken pipe")


def test_closed_stdout_is_not_bad_input(tmp_path, monkeypatch, capsys):
    out = tmp_path / "r.json"
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert _run("trim", HA144A_DECK, "--subcase", "2", "-o", out) == 0
    assert "bad input" not in capsys.readouterr().err
    assert json.loads(out.read_text())["success"] is True  # the command ran on and wrote its file


def test_closed_stdout_pipe_in_a_process(tmp_path):
    """``trimopt trim DECK | head``: the reader is gone before anything is written (exit 0, nothing on stderr)."""
    out = tmp_path / "r.json"
    code = "import sys; from trimopt.cli import main; sys.exit(main(sys.argv[1:]))"
    env_path = str(ROOT)
    p = subprocess.Popen([sys.executable, "-c", code, "trim", str(HA144A_DECK), "--subcase", "2", "-o", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": env_path})
    p.stdout.close()  # the reader closes the pipe at once
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 0, err
    assert "Broken pipe" not in err and "bad input" not in err and "Exception ignored" not in err
    assert out.is_file()
