"""Monitor results of a SOL 144 trim: the rigid trim's structure, displacements in the CD systems, MONPNT1 +
AECOMP and the whole-vehicle monitor points, against NX Nastran's AEROBEAM f06 (pyNastran models/aero/aerobeam.f06,
NX 8.5: page 43 STRUCTURAL and page 44 AERODYNAMIC MONITOR POINT INTEGRATED LOADS, page 56 DISPLACEMENT VECTOR) and
independent checks on HA144A (a free body of the wing cut at its root against the CBAR forces; a rigid-loads solve).

Tolerances: the f06 prints 7 digits: 2e-6 relative (the trim itself is within 5e-7); internal consistency 1e-9.
"""

from pathlib import Path

import numpy as np
import pytest
from calculix_check import require_module
from helpers import edited_copy

require_module("pyNastran")

from trimopt.errors import ModelError  # noqa: E402
from trimopt.nastran.case import build_case  # noqa: E402
from trimopt.nastran.cli import monitor  # noqa: E402
from trimopt.nastran.read import read_bdf  # noqa: E402
from trimopt.trim.newton import solve_newton  # noqa: E402

DATA = Path(__file__).parents[2] / "data" / "nastran"
HA144A = Path(__file__).parents[3] / "models" / "nastran" / "ha144a.bdf"
AEROBEAM = DATA / "aerobeam_sc1.bdf"
F06_REL = 2e-6
#: aerobeam.f06 page 43 (structural, FSWHALF, CID 100) and page 44 (aerodynamic: RIGID AIR, ELASTIC REST. only)
F06_FSWHALF = {
    "rigid_air": {"CZ": -3.668201e4, "CMX": -3.142968e5, "CMY": -5.934504e4},
    "elastic_rest": {"CZ": -5.387800e4, "CMX": -4.716927e5, "CMY": -1.702473e5},
    "inertial": {"CZ": -5.387800e4, "CMX": -1.608000e5, "CMY": -1.702473e5},
}
#: aerobeam.f06 page 56, subcase 1: T1, T3, R1, R2 (T2, R3 print as 0 or ~1e-18)
F06_DISPLACEMENT = {
    97: (0.0, -3.828907e-02, 0.0, -3.884181e-03), 98: (0.0, -5.447265e-03, 0.0, -2.084180e-03),
    99: (0.0, -6.394527e-03, 0.0, 2.652537e-03), 100: (0.0, -7.182883e-02, 0.0, 1.138850e-02),
    110: (0.0, -2.192259e-02, 3.533378e-03, 1.510081e-02), 111: (0.0, 1.582943e-02, 3.533378e-03, 1.510081e-02),
    112: (0.0, -5.967461e-02, 3.533378e-03, 1.510081e-02), 120: (0.0, 1.289124e-01, 6.037011e-03, 1.807932e-02),
    121: (0.0, 1.741107e-01, 6.037011e-03, 1.807932e-02), 122: (0.0, 8.371413e-02, 6.037011e-03, 1.807932e-02),
    310: (5.700020e-02, -1.047400e-01, 0.0, 1.139933e-02), 311: (5.700020e-02, -7.624170e-02, 0.0, 1.139933e-02),
    312: (5.700020e-02, -1.332384e-01, 0.0, 1.139933e-02),
}


def _edit(tmp_path, name, *pairs, src=HA144A):
    return edited_copy(src, tmp_path / name, *pairs)


def _monitor(path, sub, **kw):
    with pytest.warns(UserWarning) if path == AEROBEAM else _nothing():
        case = build_case(read_bdf(path), sub, **kw)
    r = solve_newton(case.problem)
    assert r.success
    x = [r.inputs[lab] if lab in r.inputs else case.trim.fixed.get(lab, 0.0) for lab in case.sol.labels]
    return case, monitor(case, x)


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


# ---------------------------------------------------------------------- 1. rigid trim: the structure is loaded
@pytest.mark.parametrize("how", ["--rigid", "AEQR = 0"])
def test_rigid_trim_structure_carries_the_rigid_loads(tmp_path, how):
    """A rigid trim ignores the deformation's effect on the loads, not the deformation (MSC QRG, TRIM AEQR): the
    structure carries the rigid aerodynamic loads and the inertia relief. HA144A subcase 1: CBAR 110 end A and
    GRID 121 against an independent solve of K_ll u_l + (M D)_l ü = q (Q_lx x + F0) at the rigid trim (reviewer's
    script: shear 3894.601458993362, bending 57842.67078492127, torque 16426.164886322273, T3 0.033610271252005275).
    Before: all zero (u_l = 0)."""
    if how == "--rigid":
        case, mon = _monitor(HA144A, 1, rigid=True)
    else:
        p = _edit(tmp_path, "aeqr0.bdf", ("TRIM,1,0.9,40.0,PITCH,0.0,URDD3,-1.0,", "TRIM,1,0.9,40.0,PITCH,0.0,URDD3,-1.0,0.0"))
        case, mon = _monitor(p, 1)
    assert case.variant == "rigid"
    b = mon["bar_end_a"][110]
    assert b["shear_1"] == pytest.approx(3894.601458993362, rel=1e-9)
    assert b["bending_1"] == pytest.approx(57842.67078492127, rel=1e-9)
    assert b["torque"] == pytest.approx(16426.164886322273, rel=1e-9)
    assert mon["displacements"][121]["T3"] == pytest.approx(0.033610271252005275, rel=1e-9)
    # the rigid air loads balance the inertial loads in the SUPORT's directions (z, pitch; the half model's
    # rolling moment goes to the symmetry SPC)
    whole = mon["monitor_points"]["structural"]["AEROSG2D"]
    for c in ("CZ", "CMY"):
        assert whole["elastic_rest"][c] == pytest.approx(whole["inertial"][c], rel=1e-9)
        assert whole["elastic_rest"][c] == pytest.approx(whole["rigid_air"][c], rel=1e-12)


# ---------------------------------------------------------------------- 2. displacements in the CD systems
def test_displacements_are_in_each_grids_cd_system(tmp_path):
    """Nastran prints T1..R3 in each grid's CD system. HA144A subcase 2, GRID 120 (basic T3 2.737436e-2,
    Listing 7-3): with CD 100 (RCSID, z down) T3 = -2.737436e-2; with a CORD2R whose z is (0, -1, 1)/sqrt 2,
    T3 = (T3_basic - T2_basic)/sqrt 2 = 1.935659e-2. Before: basic z under Nastran's name (+2.737436e-2 both)."""
    _, ref = _monitor(HA144A, 2)
    basic = ref["displacements"][120]
    assert basic["T3"] == pytest.approx(2.737436e-2, rel=1e-6)
    p = _edit(tmp_path, "cd100.bdf", ("GRID,120,,21.33975,15.0,0.0", "GRID,120,,21.33975,15.0,0.0,100"))
    _, mon = _monitor(p, 2)
    assert mon["displacements"][120]["T3"] == pytest.approx(-0.0273744, abs=1e-7)
    assert mon["displacements"][120]["T1"] == pytest.approx(-basic["T1"], abs=1e-12)
    assert mon["displacements_T3"][120] == mon["tip_displacement"][120] == mon["displacements"][120]["T3"]
    for k, v in basic.items():
        assert mon["displacements_basic"][120][k] == pytest.approx(v, rel=1e-9, abs=1e-14)
    p = _edit(tmp_path, "cd7.bdf", ("GRID,120,,21.33975,15.0,0.0", "GRID,120,,21.33975,15.0,0.0,7"),
              ("ENDDATA", "CORD2R,7,0,0.,0.,0.,0.,-1.,1.,\n,1.,0.,0.\nENDDATA"))
    _, mon = _monitor(p, 2)
    d = mon["displacements"][120]
    assert d["T3"] == pytest.approx(0.0193566, abs=1e-7)
    assert d["T3"] == pytest.approx((basic["T3"] - basic["T2"]) / np.sqrt(2.0), rel=1e-9)
    assert d["R3"] == pytest.approx((basic["R3"] - basic["R2"]) / np.sqrt(2.0), rel=1e-9)


def test_aerobeam_displacement_vector_matches_the_f06():
    """AEROBEAM subcase 1 DISPLACEMENT VECTOR (f06 page 56): T1 of the fin grids 310-312 (5.700020e-2, the fin
    swinging aft as GRID 100 pitches), T3, R1, R2 of every grid, to the printed digits (2e-6)."""
    _, mon = _monitor(AEROBEAM, 1)
    for g, values in F06_DISPLACEMENT.items():
        d = mon["displacements"][g]
        for k, v in zip(("T1", "T3", "R1", "R2"), values):
            assert d[k] == pytest.approx(v, rel=F06_REL, abs=1e-12), (g, k)
        assert abs(d["T2"]) < 1e-12 and abs(d["R3"]) < 1e-12


# ---------------------------------------------------------------------- 3. monitor points
def test_aerobeam_whole_vehicle_monitor_points_match_the_f06():
    """AEROBEAM subcase 1 (AECONFIG = FSWHALF): the STRUCTURAL (page 43: RIGID AIR, ELASTIC REST., INERTIAL) and
    AERODYNAMIC (page 44: RIGID AIR, ELASTIC REST.) monitor points of the whole (half) vehicle, CID 100 about its
    origin, dimensional, to the printed digits."""
    _, mon = _monitor(AEROBEAM, 1)
    mps = mon["monitor_points"]
    for kind in ("structural", "aerodynamic"):
        mp = mps[kind]["FSWHALF"]
        assert mp["cid"] == 100 and mp["label"] == "Full Vehicle Integrated Loads"
        for column, ref in F06_FSWHALF.items():
            if column == "inertial" and kind == "aerodynamic":
                assert "inertial" not in mp
                continue
            for c, v in ref.items():
                assert mp[column][c] == pytest.approx(v, rel=F06_REL), (kind, column, c)
            for c in ("CX", "CY", "CMZ"):
                assert abs(mp[column][c]) < 1e-6
    assert mps["structural"]["FSWHALF"]["rigid_applied"]["CZ"] == 0.0


def _cut_deck(tmp_path):
    """HA144A with a structural MONPNT1 at GRID 100 over the outboard wing grids, its CD along CBAR 110 (x from
    GRID 100 to 110, y = the CBAR's v = basic z), an aerodynamic one over CAERO 1100 and one over its AELIST."""
    xyz = {100: np.array([30.0, 0.0, 0.0]), 110: np.array([27.11325, 5.0, 0.0])}
    ex = (xyz[110] - xyz[100]) / np.linalg.norm(xyz[110] - xyz[100])
    ez = np.cross(ex, [0.0, 0.0, 1.0])
    o = xyz[100]
    fmt = ",".join
    cards = (
        "SET1,9000,110,111,112,120,121,122\nAECOMP,OUTWING,SET1,9000\n"
        f"CORD2R,9,0,{fmt(f'{v:.10f}' for v in o)},{fmt(f'{v:.10f}' for v in o + ez)},\n"
        f",{fmt(f'{v:.10f}' for v in o + ex)}\n"
        "MONPNT1,CUT,Wing root cut\n,123456,OUTWING,0,30.0,0.0,0.0,9\n"
        "AECOMP,WINGAERO,CAERO,1100\nMONPNT1,WAERO,Wing boxes\n,345,WINGAERO,0,27.0,5.0,0.0\n"
        "AELIST,9100,1100,THRU,1131\nAECOMP,WINGLIST,AELIST,9100\nMONPNT1,WLIST,Wing boxes\n,345,WINGLIST,0,27.0,5.0,0.0\n"
        "AECOMP,ALLBOX,CAERO,1000,1100\nMONPNT1,ALL,All boxes\n,123456,ALLBOX,100,0.0,0.0,0.0,100\n"
        "AECOMPL,BOTH,WINGAERO\nMONPNT1,BOTHL,Via AECOMPL\n,3,BOTH,0,27.0,5.0,0.0\n")
    return _edit(tmp_path, "cut.bdf", ("ENDDATA", cards + "ENDDATA"))


@pytest.mark.parametrize("sub,rigid", [(1, False), (2, False), (2, True)])
def test_monpnt1_free_body_of_the_wing_matches_the_root_bar(tmp_path, sub, rigid):
    """A structural MONPNT1 (AECOMP SET1) over the wing outboard of GRID 100, at GRID 100 in CBAR 110's axes: its
    air loads minus its inertial loads are what the root bar carries (a free body of the cut wing): CY = shear 1,
    CMX = torque, CMZ = bending 1 of CBAR 110 end A (1e-9). Aerodynamic MONPNT1 over CAERO 1100 = over its
    AELIST = over an AECOMPL of it; over every CAERO in CID 100 = the whole vehicle's AEROSG2D (RCSID)."""
    case, mon = _monitor(_cut_deck(tmp_path), sub, rigid=rigid)
    mps = mon["monitor_points"]
    cut, bar = mps["structural"]["CUT"], mon["bar_end_a"][110]
    assert cut["cid"] == 9 and cut["label"].upper().replace(" ", "") == "WINGROOTCUT"  # free field: pyNastran's 8-char split
    net = {c: cut["elastic_rest"][c] - cut["inertial"][c] for c in cut["inertial"]}
    scale = abs(bar["bending_1"])
    assert net["CY"] == pytest.approx(bar["shear_1"], rel=1e-9)
    assert net["CMX"] == pytest.approx(bar["torque"], rel=1e-9)
    assert net["CMZ"] == pytest.approx(bar["bending_1"], rel=1e-9)
    for c in ("CX", "CZ", "CMY"):
        assert abs(net[c]) < 1e-9 * scale
    wing = mps["aerodynamic"]["WAERO"]
    assert set(wing["elastic_rest"]) == {"CZ", "CMX", "CMY"}  # AXES 345
    boxes = case.model.box_ids
    assert wing["elastic_rest"]["CZ"] == pytest.approx(sum(v for b, v in mon["box_force"].items() if 1100 <= b <= 1131),
                                                      rel=1e-12)
    assert boxes.size == len(mon["box_force"])
    for c in ("CZ", "CMX", "CMY"):
        assert mps["aerodynamic"]["WLIST"]["elastic_rest"][c] == pytest.approx(wing["elastic_rest"][c], rel=1e-12)
    assert mps["aerodynamic"]["BOTHL"]["rigid_air"]["CZ"] == pytest.approx(wing["rigid_air"]["CZ"], rel=1e-12)
    whole = mps["aerodynamic"]["AEROSG2D"]
    for col in ("rigid_air", "elastic_rest"):
        for c, v in whole[col].items():
            assert mps["aerodynamic"]["ALL"][col][c] == pytest.approx(v, rel=1e-12, abs=1e-9)
    # the whole vehicle's CZ is the trim's CZ times q S (RCSID)
    assert whole["elastic_rest"]["CZ"] == pytest.approx(mon["aero"]["CZ"] * case.trim.q * 200.0, rel=1e-12)


def test_reviewers_monpnt1_decks_are_read(tmp_path):
    """MONPNT1 + AECOMP (CAERO or SET1): were refused ("card(s) ['AECOMP'] are not supported"); now read, the
    comma free-field MONPNT1 name split from its label."""
    cards = "MONPNT1,ROOT,Wing root\n,123456,WING,0,27.0,5.0,0.0\nAECOMP,WING,{}\n"
    for kind, lst, n in (("aerodynamic", "CAERO,1100", 32), ("structural", "SET1,1100", 6)):
        p = _edit(tmp_path, f"{kind}.bdf", ("ENDDATA", cards.format(lst) + "ENDDATA"))
        (mp,) = read_bdf(p).monitor_points
        assert (mp.name, mp.kind, mp.component) == ("ROOT", kind, "WING")
        assert len(mp.box_ids if kind == "aerodynamic" else mp.grid_ids) == n
        np.testing.assert_allclose(mp.point, [27.0, 5.0, 0.0])


@pytest.mark.parametrize("cards,key,match", [
    ("MONPNT1,M1,x\n,123456,NOPE,0,0.,0.,0.\n", "MONPNT1 M1", "component NOPE is not in the bulk data"),
    ("MONPNT1,M1,x\n,123456,C1,0,0.,0.,0.\nAECOMP,C1,CAERO,4711\n", "bulk data", "eid=4711 not found.*AECOMP name='C1'"),
    ("MONPNT1,M1,x\n,123456,C1,0,0.,0.,0.\nAECOMP,C1,SET1,4711\n", "bulk data", "SET1 ID=4711.*AECOMP name='C1'"),
    ("MONPNT1,M1,x\n,123456,C1,0,0.,0.,0.\nAECOMP,C1,AELIST,4711\n", "bulk data", "id=4711 not found.*AECOMP"),
    ("MONPNT1,M1,x\n,123456,C1,55,0.,0.,0.\nAECOMP,C1,CAERO,1100\n", "bulk data", "cid=55 not found.*MONPNT1"),
    ("MONPNT1,M1,x\n,123456,L1,0,0.,0.,0.\nAECOMP,C1,CAERO,1100\nAECOMP,C2,SET1,1100\nAECOMPL,L1,C1,C2\n",
     "AECOMPL L1", "mixes structural"),
])
def test_bad_monitor_points_name_the_card(tmp_path, cards, key, match):
    """A monitor point whose component, list or system is missing: a ModelError naming the card (pyNastran's
    cross-reference names the AECOMP / MONPNT1 of a missing list or system)."""
    p = _edit(tmp_path, "bad.bdf", ("ENDDATA", cards + "ENDDATA"))
    with pytest.raises(ModelError, match=match) as err:
        read_bdf(p)
    assert err.value.key == key
