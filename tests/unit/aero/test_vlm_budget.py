"""Issue 13 item 4: the influence-matrix memory and time are estimated before anything is allocated.

Before: 100 × 2000 panels ended in a MemoryError traceback (597 GiB, exit 1); 30 × 300 ran past
5 minutes at 4 GB with no output.
"""

import dataclasses

import pytest
from helpers import MODELS

import trimopt.aero.vlm.budget as budget
from trimopt.aero.lattice import build_lattice
from trimopt.aero.vlm.system import build_system
from trimopt.errors import ModelError
from trimopt.io.model_file import load_aircraft


@pytest.fixture(scope="module")
def transport_surfaces():
    return load_aircraft(MODELS / "transport.toml").aero.surfaces


def test_estimate_of_the_issue_lattice():
    """100 × 2000 mirrored: n = 400 000 panels, 200 000 rows; the rows alone are 8 n_r n = 596 GiB
    (the issue's 597 GiB allocation), the whole system 3.25 × that (the rows of so large a mirrored lattice
    are folded into the half systems as computed and not kept; GMRES's coarse level keeps at most a quarter
    more; 4 × for a small one, whose rows are kept and whose systems are factored)."""
    b = budget.estimate(400_000, 200_000)
    assert 8.0 * 200_000 * 400_000 / 2**30 == pytest.approx(596.0, abs=1.0)
    assert b.bytes == pytest.approx((3 + budget.COARSE_FRACTION) * 8.0 * 200_000 * 400_000)
    assert budget.estimate(1000, 500).bytes == pytest.approx(4 * 8.0 * 500 * 1000)
    assert b.seconds > 3600


def test_estimate_scales_as_the_work(transport_surfaces):
    """Reference: the operation counts — influence entries ∝ rows × panels, the dense LU ∝ rows³, GMRES
    products ∝ rows²; memory ∝ rows × panels. (No wall-clock assertion: the measured build against the
    estimate is printed by ``make bench``, not tested, since a loaded machine distorts it.)"""
    lat = build_lattice(transport_surfaces)
    system = build_system(lat, 0.8)
    b = budget.estimate(lat.n_panels, len(system.rows))
    assert b.n_panels == lat.n_panels and b.seconds > 0 and b.bytes > 8.0 * len(system.rows) * lat.n_panels
    small, large = budget.estimate(1000, 500, solver="lu"), budget.estimate(2000, 1000, solver="lu")
    assert 4.0 <= large.seconds / small.seconds <= 8.0 and large.bytes / small.bytes == pytest.approx(4.0)
    g1, g2 = budget.estimate(20000, 10000, solver="gmres"), budget.estimate(40000, 20000, solver="gmres")
    assert g2.seconds / g1.seconds == pytest.approx(4.0)


def test_lattice_beyond_memory_is_a_model_error(transport_surfaces, monkeypatch):
    """Above the available memory: ModelError naming the surface and the panel counts, before any
    allocation (the check is patched to a small machine so the test allocates nothing big)."""
    wing = dataclasses.replace(transport_surfaces[0], n_span=100, n_chord=200)
    lat = build_lattice((wing, *transport_surfaces[1:]))
    monkeypatch.setattr(budget, "available_memory", lambda: 2.0 * 2**30)
    with pytest.raises(ModelError) as info:
        build_system(lat, 0.8)
    text = str(info.value)
    assert "'wing'" in text and "100 × 200" in text and str(lat.n_panels) in text and "GiB" in text
    assert info.value.key == "surfaces[0]"


def test_long_build_prints_the_estimate(transport_surfaces, monkeypatch, capsys):
    monkeypatch.setattr(budget, "LONG_BUILD_SECONDS", 0.0)
    monkeypatch.setattr(budget, "_ANNOUNCED", set())
    lat = build_lattice(transport_surfaces)
    build_system(lat, 0.8)
    err = capsys.readouterr().err
    assert "building the vortex-lattice system of" in err and "GiB" in err
    build_system(lat, 0.8)  # a rebuild of the same size (callback VLM) is not announced again
    assert capsys.readouterr().err == ""


def test_issue_lattice_from_the_command_line(tmp_path, capsys):
    """The issue's reproduction: wing n_span × n_chord = 100 × 2000 in transport.toml → exit 2 with
    the surface and the panel count, no MemoryError traceback."""
    from trimopt.cli import main

    text = (MODELS / "transport.toml").read_text()
    assert "n_chord = 8\nn_span = 24\n" in text
    (tmp_path / "transport.toml").write_text(text.replace("n_chord = 8\nn_span = 24\n", "n_chord = 2000\nn_span = 100\n"))
    (tmp_path / "case.toml").write_text((MODELS / "cases" / "transport_cruise.toml").read_text()
                                        .replace('"../transport.toml"', '"transport.toml"'))
    assert main(["trim", str(tmp_path / "case.toml"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "'wing'" in err and "100 × 2000" in err and "GiB" in err and "Traceback" not in err
