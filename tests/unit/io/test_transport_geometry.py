"""models/transport.toml held to its published reference geometry (docs/references.md, "Reference geometry: NASA
Common Research Model wing"): the CRM jig planform stations (Vassberg et al., AIAA 2008-6919) and the DPW4
reference values, in inches as printed there, converted with 1 in = 0.0254 m as the model's [CRM]/[DPW4]
comments say; and the tail volume the model records for its [ASSUMED] horizontal tail.

Tolerances: half a unit of the table's last printed digit (converted to metres) plus half a unit of the model's
own last printed digit (it stores metres to 4 decimals, 0.1 mm = 0.0039 in, coarser than the table's 0.001 in:
the table's 0.0005 in alone could not be met by any 4-decimal metre value). A station moved by 1 in (25.4 mm),
or S by 1 % (3.8 m^2), is far outside every one of them.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from trimopt.io.model_file import load_aircraft

ROOT = Path(__file__).resolve().parents[3]
MODEL = ROOT / "models" / "transport.toml"
REFERENCES = ROOT / "docs" / "references.md"
IN = 0.0254  # m per inch

#: docs/references.md's table, as printed (strings: their decimals are the table's precision):
#: station -> (eta = y/s, x_LE, y, z [in], twist [deg], chord [in]).
CRM_STATIONS = {
    "root": ("0.00", "904.294", "0.0", "174.126", "6.7166", "536.181"),
    "Yehudi break": ("0.35", "1208.203", "404.864", "180.359", "0.9379", "299.317"),
    "tip": ("1.00", "1780.737", "1156.753", "263.827", "−3.75", "107.4"),
}
#: The DPW4 reference values as printed there [in, in^2]; AR as printed.
CRM_S_IN2, CRM_CREF_IN, CRM_MRP_X_IN, CRM_MRP_Z_IN, CRM_AR = "594720", "275.80", "1325.90", "177.95", "9.0"
#: Half a unit of the model's last printed digit: section le/chord and the moment reference point [m]
#: (4 decimals), b [m] (3 decimals), S [m^2] (2 decimals), cbar [m] (5 decimals).
MODEL_HALF_UNIT = {"station": 0.5e-4, "b": 0.5e-3, "S": 0.5e-2, "cbar": 0.5e-5}


def printed(text: str) -> tuple[float, float]:
    """A number as printed in the docs and half a unit of its last digit."""
    text = text.replace("−", "-")
    decimals = len(text.split(".")[1]) if "." in text else 0
    return float(text), 0.5 * 10.0**-decimals


def assert_inches(value_m, text_in, model_half_unit, factor=1.0, what=""):
    """``value_m`` [m] equals ``factor`` x the printed inches ``text_in`` (converted) to the table's precision
    plus the model's rounding."""
    v_in, half_in = printed(text_in)
    expected, tol = factor * v_in * IN, factor * half_in * IN + model_half_unit
    assert abs(value_m - expected) <= tol, (what, value_m, expected, value_m - expected, tol)


@pytest.fixture(scope="module")
def aircraft():
    return load_aircraft(MODEL)


def surface(aircraft, name):
    return next(s for s in aircraft.aero.surfaces if s.name == name)


def test_transcription_matches_docs():
    """The numbers below are docs/references.md's, character for character (catches a drift of either)."""
    text = REFERENCES.read_text()
    assert "## Reference geometry: NASA Common Research Model wing" in text
    for name, (eta, x, y, z, twist, chord) in CRM_STATIONS.items():
        assert f"| {name} | {eta} | {x} | {y} | {z} | {twist}° | {chord} |" in text, name
    assert "S_ref = 594 720 in²" in text and f"c_ref = {CRM_CREF_IN} in" in text and f"AR {CRM_AR}" in text
    assert f"moment reference x = {CRM_MRP_X_IN} in, z = {CRM_MRP_Z_IN} in" in text


def test_wing_sections_are_the_crm_jig_stations(aircraft):
    """Each wing section (root, Yehudi break, tip, in order) has the table's leading edge, chord and twist;
    its eta = y/s rounds to the table's. No station departs from the table: only the camber ("2412") is an
    [ASSUMED] stand-in, and the table gives none."""
    wing = surface(aircraft, "wing")
    assert wing.mirror and len(wing.sections) == len(CRM_STATIONS)
    semi_span = wing.sections[-1].le[1]
    h = MODEL_HALF_UNIT["station"]
    for sec, (name, (eta, x, y, z, twist, chord)) in zip(wing.sections, CRM_STATIONS.items()):
        for value, text, axis in ((sec.le[0], x, "x_LE"), (sec.le[1], y, "y"), (sec.le[2], z, "z"),
                                  (sec.chord, chord, "chord")):
            assert_inches(value, text, h, what=f"{name} {axis}")
        t, t_half = printed(twist)  # the model takes the printed degrees as they are
        assert abs(math.degrees(sec.twist) - t) <= t_half, (name, math.degrees(sec.twist), t)
        e, e_half = printed(eta)
        assert abs(sec.le[1] / semi_span - e) <= e_half, (name, sec.le[1] / semi_span, e)


def test_reference_values_are_dpw4(aircraft):
    """S, cbar, b and the moment reference point: DPW4's in inches (b = 2 x the tip station's y, as the model's
    comment says: the docs give no span), converted; the aspect ratio b^2/S = 8.9997 rounds to the docs' 9.0.
    The CG is [ASSUMED] at the moment reference point (the model's comment): that, not a CRM value, is held."""
    ref = aircraft.reference
    s_in2, s_half = printed(CRM_S_IN2)
    assert abs(ref.S - s_in2 * IN**2) <= s_half * IN**2 + MODEL_HALF_UNIT["S"], (ref.S, s_in2 * IN**2)
    assert_inches(ref.cbar, CRM_CREF_IN, MODEL_HALF_UNIT["cbar"], what="cbar")
    assert_inches(ref.b, CRM_STATIONS["tip"][2], MODEL_HALF_UNIT["b"], factor=2.0, what="b")
    assert_inches(ref.point_g[0], CRM_MRP_X_IN, MODEL_HALF_UNIT["station"], what="moment reference x")
    assert ref.point_g[1] == 0.0  # in the plane of symmetry
    assert_inches(ref.point_g[2], CRM_MRP_Z_IN, MODEL_HALF_UNIT["station"], what="moment reference z")
    ar, ar_half = printed(CRM_AR)
    assert abs(ref.b**2 / ref.S - ar) <= ar_half, ref.b**2 / ref.S  # 8.99969
    assert np.array_equal(aircraft.mass.cg_g, ref.point_g)  # [ASSUMED] CG at the DPW4 moment reference point


def planform(surf):
    """Plan-view (x-y) area [m^2], mean aerodynamic chord [m] and its leading-edge x [m] of a mirrored surface
    with chord and leading edge linear in y between its sections (exact integrals over each interval)."""
    le = np.array([s.le for s in surf.sections])
    c = np.array([s.chord for s in surf.sections])
    x, dy = le[:, 0], np.diff(le[:, 1])
    c0, c1, x0, x1 = c[:-1], c[1:], x[:-1], x[1:]
    S = 2.0 * np.sum(dy * (c0 + c1) / 2.0)
    mac = 2.0 * np.sum(dy * (c0**2 + c0 * c1 + c1**2) / 3.0) / S
    x_le_mac = 2.0 * np.sum(dy * (2 * c0 * x0 + c0 * x1 + c1 * x0 + 2 * c1 * x1) / 6.0) / S
    return float(S), float(mac), float(x_le_mac)


def test_horizontal_tail_volume(aircraft):
    """[ASSUMED] tail (not in the CRM data; the model's own numbers are held): V_H = S_h l_h / (S cbar) = 0.90
    +- 0.01, with S_h the plan-view area of both halves (83.37 m^2, "83.4") and l_h from the moment reference
    point (25 % MAC of the wing) to the quarter chord of the tail's mean aerodynamic chord (29.01 m, "29 m"):
    V_H = 0.8999. Also the tail's documented span 21.0 m, taper 0.35, 37 deg leading-edge sweep and 5 deg
    dihedral, and the lattice meshing the same plan area."""
    ht = surface(aircraft, "htail")
    assert ht.mirror
    S_h, mac, x_le_mac = planform(ht)
    l_h = x_le_mac + 0.25 * mac - aircraft.reference.point_g[0]
    V_H = S_h * l_h / (aircraft.reference.S * aircraft.reference.cbar)
    assert abs(V_H - 0.90) <= 0.01, (V_H, S_h, l_h)
    assert abs(S_h - 83.4) <= 0.05 and abs(l_h - 29.0) <= 0.5, (S_h, l_h)
    root, tip = ht.sections[0], ht.sections[-1]
    d = tip.le - root.le
    assert abs(2 * d[1] - 21.0) <= 0.05 and abs(tip.chord / root.chord - 0.35) <= 0.005
    assert abs(math.degrees(math.atan2(d[0], d[1])) - 37.0) <= 0.5
    assert abs(math.degrees(math.atan2(d[2], d[1])) - 5.0) <= 0.5
    lat = aircraft.aero.lattice
    m = lat.strip_surface == lat.surface_names.index("htail")
    plan = float(np.sum(lat.strip_area[m] * np.abs(lat.strip_normal_g[m, 2])))  # 83.32: the rigging's cos 2 deg
    assert plan == pytest.approx(S_h, rel=2e-3)
