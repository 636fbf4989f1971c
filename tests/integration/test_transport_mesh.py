"""Mesh convergence of the shipped transport (models/transport.toml): its default lattice against a 2x finer one.

docs/references.md holds a VLM to CL and Cm changing by < 0.5 % between the default and a 2x finer lattice; the
synthetic wing and tail of ``tests/unit/aero/test_vlm.py`` meet it. The transport's default lattice (wing 8 x 24,
tail 6 x 12, fin 6 x 10 per side: 588 panels) is chosen for speed, and its pitching moment is not converged
to that: at alpha 2 deg, Mach 0.85, doubling every count (2352 panels) changes (measured 2026-12-16)

* CL by -0.12 %, CL_alpha by -0.10 %, Cm_alpha by +0.9 %;
* Cm from +0.0344 to +0.0302 (-12 % of a small moment; 0.0043, the moment of 0.07 deg of alpha);
* the rigid cruise trim (transport_cruise.toml): alpha by +0.012 deg, eta by -0.045 deg (-2.2 %), CD by
  -0.4 counts.

These are held here as the documented sensitivity (a change of the default lattice or of the method shows),
with margins of about 1.5x on the measured values; docs/references.md gives the same numbers.
"""

from __future__ import annotations

import math

import pytest
from helpers import MODELS

from trimopt.analysis import analyze_state
from trimopt.case import load_case
from trimopt.io.model_file import load_aircraft

LATTICES = {"default": ((8, 24), (6, 12), (6, 10)), "2x": ((16, 48), (12, 24), (12, 20))}


def _variant(tmp_path, name: str):
    """models/transport.toml with the lattice counts of ``LATTICES[name]`` (wing, htail, vtail)."""
    text = (MODELS / "transport.toml").read_text()
    for (c0, s0), (c, s) in zip(LATTICES["default"], LATTICES[name]):
        old = f"n_chord = {c0}\nn_span = {s0}"
        assert text.count(old) == 1
        text = text.replace(old, f"n_chord = {c}\nn_span = {s}")
    path = tmp_path / f"transport_{name}.toml"
    path.write_text(text)
    case = (MODELS / "cases" / "transport_cruise.toml").read_text()
    case_path = tmp_path / f"cruise_{name}.toml"
    case_path.write_text(case.replace('aircraft = "../transport.toml"', f'aircraft = "{path.as_posix()}"'))
    return path, case_path


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mesh")
    out = {}
    for name in LATTICES:
        ac_path, case_path = _variant(tmp, name)
        ac = load_aircraft(ac_path)
        res = analyze_state(ac, V=250.0, alpha=math.radians(2.0), mach=0.85, rho=0.41)
        trim = load_case(case_path).run()
        assert trim.success, trim.message
        out[name] = (ac.aero.lattice.n_panels, res, trim)
    return out


def test_transport_lattice_sensitivity_is_the_documented_one(both):
    (n0, a0, t0), (n1, a1, t1) = both["default"], both["2x"]
    assert (n0, n1) == (588, 2352)
    assert abs(a1.totals["CL"] / a0.totals["CL"] - 1) < 0.002  # measured 0.12 %
    assert abs(a1.derivatives["CL"]["alpha"] / a0.derivatives["CL"]["alpha"] - 1) < 0.002  # 0.10 %
    assert abs(a1.derivatives["Cm"]["alpha"] / a0.derivatives["Cm"]["alpha"] - 1) < 0.014  # 0.9 %
    assert abs(a1.totals["Cm"] - a0.totals["Cm"]) < 0.0065  # 0.0043
    d = math.degrees
    assert abs(d(t1.inputs["alpha"] - t0.inputs["alpha"])) < 0.02  # 0.012 deg
    assert abs(d(t1.inputs["eta"] - t0.inputs["eta"])) < 0.07  # 0.045 deg
    assert abs(t1.outputs["CD"] - t0.outputs["CD"]) < 0.6e-4  # 0.4 counts
    # the finer lattice moves the trim the documented way (regression of the signs)
    assert t1.inputs["alpha"] > t0.inputs["alpha"] and t1.inputs["eta"] < t0.inputs["eta"]
