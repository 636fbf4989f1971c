"""PBARL / PBEAML cross-section library (trimopt/nastran/sections.py) against closed forms and against the
equivalent PBEAM NX Nastran 8.5 prints for AEROBEAM (aerobeam.f06, "COMPARISON BETWEEN INPUT PROPERTY
VALUES FROM ANALYSIS AND DESIGN MODELS", 7 digits; UIM 4379 prints the same to 5)."""

import numpy as np
import pytest

from trimopt.errors import ModelError
from trimopt.nastran.sections import section_properties

#: NX Nastran 8.5 aerobeam.f06: PBEAML BOX (DIM1..4) -> A, I1, I2, J, K1, K2 of the printed PBEAM (UIM 4379)
NX_BOX = {(6.0, 1.0, 0.1, 0.1): (1.360000, 2.525333e-01, 4.992533, 8.292971e-01, 0.1176471, 0.8529412),
          (6.0, 1.0, 0.05, 0.05): (6.900000e-01, 1.415750e-01, 2.596575, 4.630544e-01, 0.1304348, 0.8550724)}


@pytest.mark.parametrize("dims,ref", list(NX_BOX.items()))
def test_box_is_what_nx_prints(dims, ref):
    """A, I1, I2, J and the shear factors K1 = 2 t4 (h - 2 t3)/A (side walls), K2 = 2 t3 (b - 2 t4)/A."""
    p = section_properties("BOX", dims)
    for k, v in zip(("A", "I1", "I2", "J", "K1", "K2"), ref):
        assert float(p[k]) == pytest.approx(v, rel=1e-6), k  # 7 printed digits
    assert "K1" not in section_properties("BAR", [1.0, 2.0])  # not known: the reader makes it shear-rigid


def test_box_unequal_walls_by_bredt_and_by_rectangles():
    """DIM3 is the top/bottom wall (along y: it enters I1 through the height), DIM4 the side walls: the hollow
    rectangle by subtraction, J by Bredt's formula 4 A_m² / ∮ds/t on the wall centre lines."""
    b, h, t3, t4 = 4.0, 2.0, 0.2, 0.1
    p = section_properties("BOX", [b, h, t3, t4])
    assert float(p["A"]) == pytest.approx(2 * b * t3 + 2 * (h - 2 * t3) * t4, rel=1e-12)
    assert float(p["I1"]) == pytest.approx((b * h**3 - (b - 2 * t4) * (h - 2 * t3) ** 3) / 12, rel=1e-12)
    assert float(p["I2"]) == pytest.approx((h * b**3 - (h - 2 * t3) * (b - 2 * t4) ** 3) / 12, rel=1e-12)
    am = (b - t4) * (h - t3)
    assert float(p["J"]) == pytest.approx(4 * am**2 / (2 * (b - t4) / t3 + 2 * (h - t3) / t4), rel=1e-12)
    swapped = section_properties("BOX", [b, h, t4, t3])
    assert float(swapped["I1"]) != pytest.approx(float(p["I1"]), rel=1e-3)  # the walls are not interchangeable


def test_rod_tube_bar():
    r = 0.3
    rod = section_properties("ROD", [r])
    assert float(rod["A"]) == pytest.approx(np.pi * r**2) and float(rod["J"]) == pytest.approx(np.pi * r**4 / 2)
    tube = section_properties("TUBE", [r, 0.2])
    assert float(tube["I1"]) == pytest.approx(np.pi * (r**4 - 0.2**4) / 4) and float(tube["J"]) == pytest.approx(
        np.pi * (r**4 - 0.2**4) / 2)
    assert float(section_properties("TUBE", [r, 0.0])["J"]) == pytest.approx(float(rod["J"]), rel=1e-14)
    bar = section_properties("BAR", [2.0, 0.5])  # width 2 along z, height 0.5 along y
    assert float(bar["I1"]) == pytest.approx(2.0 * 0.5**3 / 12) and float(bar["I2"]) == pytest.approx(0.5 * 8 / 12)
    # J: the rectangle approximation, within 0.5 % of the exact series (b/h = 4: 0.2808 b h^3 ... beta = 0.281)
    assert float(bar["J"]) == pytest.approx(0.281 * 2.0 * 0.5**3, rel=5e-3)
    square = section_properties("BAR", [1.0, 1.0])
    assert float(square["J"]) == pytest.approx(0.1406, rel=5e-3)  # exact 0.1406 a^4
    assert float(section_properties("BAR", [0.5, 2.0])["J"]) == pytest.approx(float(bar["J"]), rel=1e-14)


def test_i_section_by_parallel_axes():
    """An unequal I (bottom flange 3 x 0.2, top 2 x 0.1, web 0.1, height 4): area, centroid and I1 by the
    parallel-axis theorem on three rectangles; symmetric I: the centroid at mid-height."""
    h, a, b, tw, ta, tb = 4.0, 3.0, 2.0, 0.1, 0.2, 0.1
    p = section_properties("I", [h, a, b, tw, ta, tb])
    hw = h - ta - tb
    areas = np.array([a * ta, tw * hw, b * tb])
    ys = np.array([ta / 2, ta + hw / 2, h - tb / 2])
    yc = areas @ ys / areas.sum()
    i1 = (a * ta**3 + tw * hw**3 + b * tb**3) / 12 + areas @ (ys - yc) ** 2
    assert float(p["A"]) == pytest.approx(areas.sum(), rel=1e-12)
    assert float(p["I1"]) == pytest.approx(i1, rel=1e-12)
    assert float(p["I2"]) == pytest.approx((ta * a**3 + hw * tw**3 + tb * b**3) / 12, rel=1e-12)
    assert float(p["J"]) == pytest.approx((a * ta**3 + b * tb**3 + (h - (ta + tb) / 2) * tw**3) / 3, rel=1e-12)
    sym = section_properties("I", [2.0, 1.0, 1.0, 0.1, 0.1, 0.1])
    assert float(sym["I1"]) == pytest.approx((1.0 * 2.0**3 - 0.9 * 1.8**3) / 12, rel=1e-12)


def test_stations_are_vectorised():
    d = np.array([[6.0, 1.0, 0.1, 0.1], [6.0, 1.0, 0.05, 0.05]])
    p = section_properties("BOX", d)
    assert p["J"].shape == (2,)
    assert p["J"][1] == pytest.approx(NX_BOX[(6.0, 1.0, 0.05, 0.05)][3], rel=1e-6)


@pytest.mark.parametrize("kind,dims,match", [
    ("HAT", [1, 1, 1, 1], "TYPE HAT is not supported"),
    ("BOX", [6.0, 1.0, 0.1], "needs 4 dimensions"),
    ("BOX", [6.0, 1.0, 0.6, 0.1], "BOX walls do not fit"),
    ("TUBE", [0.2, 0.3], "inner radius"),
    ("BAR", [1.0, -1.0], "must be positive"),
    ("I", [1.0, 1.0, 1.0, 0.1, 0.5, 0.5], "flanges do not fit"),
])
def test_bad_sections_are_refused(kind, dims, match):
    with pytest.raises(ModelError, match=match) as err:
        section_properties(kind, dims, source="deck.bdf", card="PBARL 7")
    assert err.value.key == "PBARL 7"
