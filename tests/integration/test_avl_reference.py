"""trimopt against the real AVL (optvl 2.5: AVL's own Fortran) on AVL's own models, same lattice.

Reference: optvl's ``OVLSolver`` (AVL 3.x Fortran; Drela & Youngren) run on the same ``.avl`` file
at the same state; trimopt imports the file (:func:`trimopt.avl.convert.load_avl`) and analyses it at
that state (:func:`trimopt.analysis.analyze_state`). Models (tests/data/avl/reference/, models/avl/):
the issue-11 models (rectangular wing with 21.8° dihedral and ANGLE 3; tapered wing with Ainc +3° → −1°;
a flat fuselage plate with an abutting wing at root Ainc 4°, one COMPONENT; the same without incidence;
a wing split into two abutting surfaces), a wing with every kind of control (trailing-edge flap,
aileron with SgnDup −1, leading-edge slat, whole-chord tail), a wing with a ring nacelle (a closed loop of
sections), twin fins from ``YDUPLICATE 1.5`` with rudders, a wing, tail and fin of three COMPONENTs (AVL's
finite vortex core: it changes CY by 28 %, CL by 1.8 % there), a wing with a different AFILE on each section,
a tail with NOLOAD, one with NOALBE, one with NOWAKE, the shipped ``models/avl/uav.avl``, the import
tests' ``tests/data/avl/plane.avl`` and ``bodies.avl`` (AVL BODYs: a cambered open-based fuselage and two
nacelles, Mach 0.4; see BODY_MODELS).
States: α = 2° (issue table), β = 10°, and rates pb/2V = qc/2V = rb/2V = 0.05 (stability axes).

Tolerances (issue 11, same lattice): CL, CY and moments 0.2 % of their scale (forces: max |CL|, |CY|
of the state; moments: max |Cl'|, |Cm|, |Cn'|, at least 0.01), CDff 1 %, stability-axis derivatives
0.2 % of the largest derivative of their variable, strip loads c·cl 0.2 % of the largest. Run-case trims
(:func:`_trim_compare`): angles and controls 2e-4°, the AVL-style report's drags 2e-6 relative.

AFILE camber lines: AVL's GETCAM (arc-length spline, equal-x mean, Akima slopes) — with them the wing with
three different AFILEs agrees to 1e-5 in CL (0.23 % with the earlier monotone-cubic mean line), and with XFOIL's
own spline (zero third derivative at the ends, broken at repeated points; trimopt.avl.contour, shared with the
BODY shapes) to 5.7e-9 (scipy's not-a-knot spline: 5.7e-6).

Measured before the ruled-surface/normals/AVL-lattice work (α = 2°, CL / Cm / CDff): dihedral −4.5 % /
−0.039 (of Cref) / −8.7 %; tapered −12.2 % / +0.34 % / −19.8 %; junction −25.8 % / −1.74 % / −12.3 %;
junction without incidence and split wing within 0.06 % (spacing). Now all below 1e-6 absolute except
where noted at the cases.
"""

from __future__ import annotations

import contextlib
import io
import math
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from calculix_check import require_module
from helpers import in_dir

from trimopt.aero.vlm_model import SymbolicVLM
from trimopt.analysis import analyze_state
from trimopt.avl import AVLWarning
from trimopt.avl.case import avl_case
from trimopt.avl.convert import cdcl_strip_polars, load_avl
from trimopt.avl.geometry import read_avl
from trimopt.avl.report import avl_report
from trimopt.avl.run import read_run
from trimopt.case import make_aero_model

optvl = require_module("optvl")  # a test dependency: under CI=true a failing import fails instead of skipping

ROOT = Path(__file__).resolve().parents[2]
REF = ROOT / "tests" / "data" / "avl" / "reference"
UAV = ROOT / "models" / "avl" / "uav.avl"

STATES = {
    "alpha2": dict(alpha=2.0),
    "beta10": dict(alpha=2.0, beta=10.0),
    "rates": dict(alpha=2.0, rates=(0.05, 0.05, 0.05)),
}
MODELS = {
    "dihedral": REF / "dihedral.avl",
    "tapered": REF / "tapered.avl",
    "junction": REF / "junction.avl",
    "junction_flat": REF / "junction_flat.avl",
    "split": REF / "split.avl",
    "controls": REF / "controls.avl",
    "ring": REF / "ring.avl",
    "twinfin": REF / "twinfin.avl",
    "components": REF / "components.avl",
    "afiles": REF / "afiles.avl",
    "noload": REF / "noload.avl",
    "noalbe": REF / "noalbe.avl",
    "nowake": REF / "nowake.avl",
    "uav": UAV,
    "plane": REF.parent / "plane.avl",  # the AVL import tests' model (wing with aileron and CDCL, tail, fin)
    "bodies": REF / "bodies.avl",  # wing, tail, fin, a cambered open-based fuselage and two nacelles (BODY), Mach 0.4
}
#: Control deflections [deg, AVL's names and signs] applied in the control-model cases.
CONTROLS = {"controls": {"flap": 4.0, "aileron": 3.0, "slat": -5.0, "tail": 2.0},
            "uav": {"aileron": 2.0, "elevator": -3.0, "rudder": 4.0}, "twinfin": {"rudder": 5.0}, "noload": {"elevator": -2.0, "rudder": 3.0},
            "noalbe": {"elevator": -2.0, "rudder": 3.0}, "nowake": {"elevator": -2.0, "rudder": 3.0},
            "components": {"elevator": -2.0, "rudder": 3.0}, "plane": {"aileron": 2.0, "elevator": -3.0, "rudder": 4.0},
            "bodies": {"flap": 3.0, "aileron": 2.0, "elevator": -3.0, "rudder": 4.0}}
#: Models with CDCL profile drag (models/avl/uav.avl). trimopt's profile_drag = "local" is AVL's SFFORC
#: viscous term: cd from AVL's three-point polar with its stall extensions beyond CL1/CL3 (cdcl.f: CLINC 0.2,
#: CDINC 0.05; the uav's outer wing reaches cl 0.94 > CL3 = 0.8 with the rates), of the strip cl = the
#: bound-vortex force along v_inf x (0, ENSZ, -ENSY) per chord x width of the control station, the force
#: cd |v| v in the local flow v = v_inf - omega x r at that station's quarter chord, in every total and
#: moment. Before (parabola fit, panel area, trailing-edge span), with rates pb/2V = qc/2V = rb/2V = 0.05:
#: Cm -0.14 %, Cn' -0.22 % of the moment scale, Cn'_beta -5.8 %, Cn'_p -10.7 %; now every total and
#: state derivative within 1e-5 of the scale. Control derivatives of CDCL models are compared with AVL's
#: central differences of its own totals (+-0.01 deg): AVL 2.5's analytic control derivatives of the
#: CDCL drag carry a spurious term on the first control (the ULIFT_D term of SFFORC; measured: it equals
#: cos(alpha) CFx of each strip per degree of the aileron, zero for the elevator and rudder), so they
#: disagree with AVL's own totals by up to 0.36 % (Cm_aileron, alpha 2 deg), 0.56 % (CY_aileron, beta
#: 10 deg), 29 % (Cn'_aileron with rates) of the scale; trimopt matches AVL's differences within 1e-5.
CDCL_MODELS = {"uav", "plane"}
#: Models with AVL BODYs (slender bodies: trimopt.aero.slender, trimopt.avl.body). Their stability and control
#: derivatives are compared with AVL's central differences of its own totals (:func:`avl_differences`): optvl 2.5's
#: analytic derivatives of the body forces are not the slope of its totals. Measured (rect_with_body.avl, alpha 4,
#: beta 5 deg, rates 0.05/0.03/-0.04): dCD/dalpha 0.14783 against the slope 0.09949 (2.3e-2 of the scale), dCL/dalpha
#: 1.47186 against 1.47524: the axis terms of the bodies' stability-axis lift and drag are missing (AVL's dCD/dalpha
#: is the slope minus the body CL, dCL/dalpha the slope plus the body CD), and at Mach > 0 the 1/beta of the x
#: components of their sensitivities (BDFORC's VEFF_U; bodies.avl at Mach 0.4: dCm/dalpha 1.2e-5 off); trimopt
#: matches the slopes within 2e-8 of the scale (test_avl_analytic_body_derivative_is_its_slope).
BODY_MODELS = {"bodies", "wing_body", "wing_body_naca", "wing_body_afile", "supra", "L1_body", "rect_body"}

_CACHE: dict = {}


def avl_reference(path: Path, state: dict, controls: dict) -> dict:
    """optvl at ``state``: totals, stability-axis derivatives (per rad), strip loads by surface."""
    key = (str(path), tuple(sorted(state.items())), tuple(sorted(controls.items())))
    if key in _CACHE:
        return _CACHE[key]
    # no mass file: optvl would take the mass file's CG as the moment reference (AVL's MSET); AVL resolves
    # AFILE names against the working directory, so it runs in the model's directory
    with contextlib.redirect_stdout(io.StringIO()), in_dir(path.parent):
        s = optvl.OVLSolver(geo_file=str(path))
        s.set_constraint("alpha", "alpha", float(state.get("alpha", 0.0)))
        s.set_constraint("beta", "beta", float(state.get("beta", 0.0)))
        for name, v in zip(("roll rate", "pitch rate", "yaw rate"), state.get("rates", (0.0, 0.0, 0.0))):
            s.set_constraint(name, name, float(v))
        for name, v in controls.items():
            s.set_constraint(name, name, float(v))
        s.execute_run()
    t = s.get_total_forces()
    d = s.get_stab_derivs()
    cd = s.get_control_stab_derivs()
    deg = 180.0 / math.pi
    coeff = {"CL": "CL", "CY_b": "CY", "Cl_s": "Cl'", "Cm": "Cm", "Cn_s": "Cn'", "CD": "CD"}
    var = {"alpha": "alpha", "beta": "beta", "p_hat": "p'", "q_hat": "q'", "r_hat": "r'"}
    derivs = {c: {v: float(d[f"d{a}/d{av}"]) for v, av in var.items()} for c, a in coeff.items()}
    for c, a in coeff.items():
        for name in controls:
            k = f"d{a}/d{name}"
            if k in cd:
                derivs[c][name] = float(cd[k]) * deg  # AVL: per degree
    # per strip: Y, Z of its leading edge at the control station, c cl, cl, cd (AVL's FS columns: CL_LSTRP,
    # CD_LSTRP = the strip force along the free stream, induced and viscous, per q CHORD WSTRIP)
    # and cdv (CDV_LSTRP: the viscous CDCL force alone along the free stream, per q CHORD WSTRIP)
    strips = {surf: np.column_stack([sd["Y LE"], sd["Z LE"], sd["CL strip"] * sd["chord"], sd["CL strip"],
                                     sd["CD strip"], sd["CDv"]])
              for surf, sd in s.get_strip_forces().items()}
    out = dict(totals={"CL": float(t["CL"]), "CY": float(t["CY"]), "Cl_s": float(t["Cl'"]), "Cm": float(t["Cm"]),
                       "Cn_s": float(t["Cn'"]), "CDff": float(t["CDff"]), "CLff": float(t["CLff"]),
                       "CD": float(t["CD"]), "CDv": float(t["CDv"])},
               derivatives=derivs, strips_raw=strips, bodies=s.get_body_forces(),
               wrot=np.array(s.get_avl_fort_arr("CASE_R", "WROT"), float))
    _CACHE[key] = out
    return out


def trimopt_analysis(path: Path, state: dict, controls: dict):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AVLWarning)
        m = load_avl(path)
    src = m.aircraft.extra["sources"]["avl"]
    a2t = {a: t for t, a in src["controls"].items()}
    ctl = {a2t[n]: src["signs"][a2t[n]] * math.radians(v) for n, v in controls.items()}
    p, q, r = state.get("rates", (0.0, 0.0, 0.0))
    res = analyze_state(m.aircraft, V=10.0, alpha=math.radians(state.get("alpha", 0.0)),
                        beta=math.radians(state.get("beta", 0.0)), p_hat=p, q_hat=q, r_hat=r, controls=ctl,
                        mach=float(src["mach"]))
    return res, {t: (a, src["signs"][t]) for a, t in a2t.items()}


def _scales(ref):
    t = ref["totals"]
    force = max(abs(t["CL"]), abs(t["CY"]))
    moment = max(abs(t["Cl_s"]), abs(t["Cm"]), abs(t["Cn_s"]), 0.01)
    return force, moment


def assert_strips_match(ref: dict, res, skip=()) -> None:
    """Every strip of AVL's strip table (``ref["strips_raw"]``) against trimopt's (``res.strips``): c cl, cl, cd
    and cdv each within 0.2 % of the largest |value| of the surface (the suite's strip tolerance; cdv on surfaces
    without CDCL: zero in both).

    AVL's ``"X (YDUP)"`` images belong to trimopt's mirrored ``X`` or to its explicit image ``"X (YDUP)"``;
    strips are matched by position (AVL: leading edge at the control station; trimopt: quarter-chord centre).
    An explicit image marches as its original, AVL's image backwards: its strip cl changes sign, its cd (along
    the free stream) does not.
    """
    merged: dict = {}
    for name, rows in ref["strips_raw"].items():
        key = name if name in res.strips else name.replace(" (YDUP)", "")
        merged.setdefault(key, []).append(rows)
    for name, rows in ((k, np.vstack(v)) for k, v in merged.items()):
        if name in skip:
            continue
        yz = np.column_stack([res.strips[name]["y"], res.strips[name]["z"]])
        match = np.argmin(np.linalg.norm(rows[:, None, :2] - yz[None, :, :], axis=2), axis=1)
        assert len(set(match.tolist())) == len(rows) == len(yz), name
        sign = -1.0 if name.endswith(" (YDUP)") else 1.0
        for col, key, sgn in ((2, "cl_c", sign), (3, "cl", sign), (4, "cd", 1.0), (5, "cdv", 1.0)):
            ours = sgn * np.array(res.strips[name][key])[match]
            avl = rows[:, col]
            assert np.max(np.abs(ours - avl)) <= 0.002 * np.max(np.abs(avl)) + 1e-15, (name, key)


_PAIRS = [(m, s) for m in MODELS for s in STATES if not (m in ("junction_flat", "split") and s != "alpha2")]
TOTAL_CASES = [pytest.param(m, s, id=f"{m}-{s}") for m, s in _PAIRS]
DERIVATIVE_CASES = TOTAL_CASES


def avl_control_differences(path: Path, state: dict, controls: dict, name: str, step_deg: float = 0.01) -> dict:
    """Central differences of AVL's own totals over control ``name`` (per rad of AVL's variable)."""
    keys = {"CL": "CL", "CY_b": "CY", "Cl_s": "Cl_s", "Cm": "Cm", "Cn_s": "Cn_s", "CD_s": "CD"}
    up, down = dict(controls), dict(controls)
    up[name] = controls.get(name, 0.0) + step_deg
    down[name] = controls.get(name, 0.0) - step_deg
    tp, tm = avl_reference(path, state, up)["totals"], avl_reference(path, state, down)["totals"]
    return {c: (tp[a] - tm[a]) / math.radians(2.0 * step_deg) for c, a in keys.items()}


def _avl_alpha_rates(state: dict, alpha_deg: float) -> tuple:
    """AVL's stability-axis rates at ``alpha_deg`` that give the body rates of AVL's analytic alpha derivative
    (:mod:`trimopt.analysis`: the body rates of the state's stability-axis rates at ``2 alpha - alpha_deg``)."""
    a0, a1 = math.radians(state.get("alpha", 0.0)), math.radians(alpha_deg)
    ph, qh, rh = state.get("rates", (0.0, 0.0, 0.0))
    a = 2.0 * a0 - a1
    p, r = ph * math.cos(a) - rh * math.sin(a), ph * math.sin(a) + rh * math.cos(a)
    return (p * math.cos(a1) + r * math.sin(a1), qh, -p * math.sin(a1) + r * math.cos(a1))


def avl_differences(path: Path, state: dict, controls: dict, step_deg: float = 0.01, step_rate: float = 1e-4) -> dict:
    """``{variable: {coefficient: value}}``: central differences of AVL's own totals over alpha, beta, the
    stability-axis rates and each control (per rad, per unit rate), alpha as AVL's analytic alpha derivative
    (:func:`_avl_alpha_rates`)."""
    keys = {"CL": "CL", "CY_b": "CY", "Cl_s": "Cl_s", "Cm": "Cm", "Cn_s": "Cn_s", "CD_s": "CD"}
    out = {}
    base = dict(state)
    rates = state.get("rates", (0.0, 0.0, 0.0))
    for var in ("alpha", "beta"):
        pair = []
        for sgn in (1.0, -1.0):
            st = dict(base)
            st[var] = state.get(var, 0.0) + sgn * step_deg
            if var == "alpha":
                st["rates"] = _avl_alpha_rates(state, st["alpha"])
            pair.append(avl_reference(path, st, controls)["totals"])
        out[var] = {c: (pair[0][a] - pair[1][a]) / math.radians(2.0 * step_deg) for c, a in keys.items()}
    for i, var in enumerate(("p_hat", "q_hat", "r_hat")):
        pair = []
        for sgn in (1.0, -1.0):
            r = list(rates)
            r[i] += sgn * step_rate
            pair.append(avl_reference(path, dict(base, rates=tuple(r)), controls)["totals"])
        out[var] = {c: (pair[0][a] - pair[1][a]) / (2.0 * step_rate) for c, a in keys.items()}
    for name in controls:
        out[name] = avl_control_differences(path, state, controls, name, step_deg)
    return out


def _assert_derivatives(model: str, path: Path, st: dict, ctl: dict, ref: dict, res, t2a: dict) -> None:
    """trimopt's stability-axis derivatives (CL, CY_b, Cl', Cm, Cn', CD_s) against AVL's: 0.2 % of the largest of
    each variable. AVL's analytic ones, or the slopes of its own totals where those are not (BODY_MODELS; the
    controls of CDCL_MODELS)."""
    coeffs = ("CL", "CY_b", "Cl_s", "Cm", "Cn_s")
    slopes = avl_differences(path, st, ctl) if model in BODY_MODELS else {}
    if slopes:
        # AVL's CYtot holds its CDp along the free stream (-CDp sin beta); its analytic dCY/dbeta leaves that out,
        # as trimopt's (supra.avl: CDp 0.015): the slope is compared without it
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AVLWarning)
            cdp = read_avl(path).cdp
        slopes["beta"]["CY_b"] += cdp * math.cos(math.radians(st.get("beta", 0.0)))
    for var in ref["derivatives"]["CL"]:
        if var in ("alpha", "beta", "p_hat", "q_hat", "r_hat"):
            ours = {c: res.derivatives[c][var] for c in (*coeffs, "CD_s")}
        else:  # an AVL control (per rad of AVL's variable)
            tname = next(t for t, (a, _) in t2a.items() if a == var)
            ours = {c: t2a[tname][1] * res.derivatives[c][tname] for c in (*coeffs, "CD_s")}
        avl = {c: ref["derivatives"][c][var] for c in coeffs} | {"CD_s": ref["derivatives"]["CD"][var]}
        if var in slopes:
            avl = slopes[var]
        elif model in CDCL_MODELS and var in ctl:  # AVL's own totals (see CDCL_MODELS)
            avl = avl_control_differences(path, st, ctl, var)
        scale = max(abs(avl[c]) for c in coeffs)
        for c in (*coeffs, "CD_s"):
            assert ours[c] == pytest.approx(avl[c], abs=0.002 * scale + 1e-9), (c, var)


@pytest.mark.parametrize("model,state", TOTAL_CASES)
def test_totals_match_avl(model, state):
    """CL, CY (0.2 % of the force scale), Cl', Cm, Cn' (0.2 % of the moment scale), CDff (1 %), and AVL's
    near-field drags: CDtot (stability axes, with CDp) and CDvis within 1e-5 of the force scale (measured: at
    most 1.4e-7, the AFILE wing; 1e-9 elsewhere). trimopt's own CD (wind axes, Trefftz plane) is not AVL's
    CDtot: at beta 10 deg they differ by up to 5 % of the force scale (twinfin), with the rates on uav.avl
    0.0937 against 0.0081 (docs/avl.md)."""
    path, st, ctl = MODELS[model], STATES[state], CONTROLS.get(model, {})
    ref = avl_reference(path, st, ctl)
    res, _ = trimopt_analysis(path, st, ctl)
    F, M = _scales(ref)
    tot = res.totals
    tol = 0.002
    assert tot["CL"] == pytest.approx(ref["totals"]["CL"], abs=tol * F)
    assert tot["CY_b"] == pytest.approx(ref["totals"]["CY"], abs=tol * F)  # AVL's CYtot: body axes
    for c in ("Cl_s", "Cm", "Cn_s"):
        assert tot[c] == pytest.approx(ref["totals"][c], abs=tol * M), c
    assert tot["CDff"] == pytest.approx(ref["totals"]["CDff"], rel=0.01)
    assert tot["CD_s"] == pytest.approx(ref["totals"]["CD"], abs=1e-5 * F)
    assert tot["CD0"] == pytest.approx(ref["totals"]["CDv"], abs=1e-5 * F)


@pytest.mark.parametrize("state", list(STATES))
def test_afile_camber_lines_are_avls(state):
    """The wing with a different AFILE on each section: its totals are AVL's to 1e-7 of their scale (measured
    5.7e-9 in CL, 5.6e-9 in Cm, CDff 1.1e-8 relative) once the contour is splined as XFOIL does (AVL's GETCAM;
    with scipy's not-a-knot cubic spline: 5.7e-6 / 7.5e-6 / 9.1e-6)."""
    path, st, ctl = MODELS["afiles"], STATES[state], CONTROLS.get("afiles", {})
    ref = avl_reference(path, st, ctl)
    res, _ = trimopt_analysis(path, st, ctl)
    F, M = _scales(ref)
    assert res.totals["CL"] == pytest.approx(ref["totals"]["CL"], abs=1e-7 * F)
    for c in ("Cl_s", "Cm", "Cn_s"):
        assert res.totals[c] == pytest.approx(ref["totals"][c], abs=1e-7 * M), c
    assert res.totals["CDff"] == pytest.approx(ref["totals"]["CDff"], rel=1e-7)


@pytest.mark.parametrize("model,state", DERIVATIVE_CASES)
def test_stability_derivatives_match_avl(model, state):
    """d(CL, CY, Cl', Cm, Cn')/d(alpha, beta, p', q', r', controls) in stability axes: 0.2 % of the
    largest derivative of each variable; and AVL's CD derivatives (of its CDtot) as those of trimopt's CD_s, to
    the same tolerance (measured: within 2.3e-7 of that scale)."""
    path, st, ctl = MODELS[model], STATES[state], CONTROLS.get(model, {})
    ref = avl_reference(path, st, ctl)
    res, t2a = trimopt_analysis(path, st, ctl)
    _assert_derivatives(model, path, st, ctl, ref, res, t2a)


@pytest.mark.xfail(strict=True, reason="optvl 2.5's analytic control derivatives of CDCL drag carry a spurious "
                   "term on the first control (see CDCL_MODELS); passes once AVL's derivative is its totals' slope")
def test_avl_analytic_cdcl_control_derivative_is_its_slope():
    """AVL's reported Cn'_aileron of uav.avl with rates equals the central difference of its own totals within
    0.2 % of the scale (measured: 29 % off in optvl 2.5; trimopt matches the difference, see above)."""
    st, ctl = STATES["rates"], CONTROLS["uav"]
    ref = avl_reference(UAV, st, ctl)
    fd = avl_control_differences(UAV, st, ctl, "aileron")
    scale = max(abs(v) for v in fd.values())
    assert ref["derivatives"]["Cn_s"]["aileron"] == pytest.approx(fd["Cn_s"], abs=0.002 * scale)


@pytest.mark.parametrize("state", list(STATES))
@pytest.mark.parametrize("model", list(MODELS))
def test_strip_loads_match_avl(model, state):
    """Lift per unit span over q (c·cl, in the strip's own plane as AVL's strip cl), cl and cd of every strip at
    every state: 0.2 % of the largest (measured: c·cl at most 5.6e-6, cl and cd 7.5e-6, the AFILE wing; 6e-7 on
    uav.avl's wing). AVL's strip force there includes the CDCL viscous force, which has a component along the
    strip lift direction in the rotating flow: without it uav.avl and plane.avl with the rates were off by
    0.22 % (now 9e-8). AVL's strip cd (CD_LSTRP) is that strip force along the free stream per q c w, c the
    chord at the control station: induced and profile drag together; trimopt's cd was the profile cd0 + cd2 cl^2
    of the circulation cl (off by 41 % to 51 % of the largest on uav.avl's wing, 100 % on every surface
    without profile drag), its cl per the panels' mean chord (0.25 % on uav.avl's tapered tail). AVL's cdv
    (CDV_LSTRP, the viscous part of cd alone; the table had no such column): measured 4.5e-7 of the largest on
    uav.avl and plane.avl, 0 as AVL's on surfaces without CDCL."""
    path, st, ctl = MODELS[model], STATES[state], CONTROLS.get(model, {})
    ref = avl_reference(path, st, ctl)
    res, _ = trimopt_analysis(path, st, ctl)
    assert_strips_match(ref, res)


def _avl_trim(path: Path, index: int):
    """optvl trim of run case ``index`` of the .run file beside ``path`` (constraints as stored)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AVLWarning)
        geom_controls = load_avl(path).geometry.control_names()
    case = next(c for c in read_run(path.with_suffix(".run"), geom_controls) if c.index == index)
    names = {"alpha": "alpha", "beta": "beta", "pb/2V": "roll rate", "qc/2V": "pitch rate", "rb/2V": "yaw rate"}
    cons = {"CL": "CL", "CY": "CY", "Cl roll mom": "Cl", "Cm pitchmom": "Cm", "Cn yaw  mom": "Cn"}
    mass = path.with_suffix(".mass")
    with contextlib.redirect_stdout(io.StringIO()), in_dir(path.parent):
        s = optvl.OVLSolver(geo_file=str(path), mass_file=str(mass) if mass.exists() else None)
        for k in ("X_cg", "Y_cg", "Z_cg"):  # the run file's CG (AVL's moment reference), as AVL reading the file
            if k in case.parameters:  # (optvl reads no run file: the mass file's CG otherwise, uav's 3.115)
                s.set_parameter(k.replace("_", " "), float(case.parameters[k][0]))
        for c in case.constraints:
            var = names.get(c.variable, c.variable)
            con = cons.get(c.constraint, names.get(c.constraint, c.constraint))
            s.set_constraint(var, con, float(c.value))
        s.execute_run()
    return s, case


def _trim_compare(path: Path, index: int):
    s, case = _avl_trim(path, index)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AVLWarning)
        mass = path.with_suffix(".mass")
        m = load_avl(path, mass if mass.exists() else None)
    c = avl_case(m.aircraft, path.with_suffix(".run"), index)
    r = c.run()
    assert r.success, r.message
    # one control model (AVL's linear one, in the trim model too): alpha, beta and the controls within 2e-4 deg
    # of AVL's trim (measured: at most 4.8e-5 deg, b737's alpha, and supra's 3.8e-5, whose lattices give AVL's CL
    # within 6e-6 and 4e-6 at the same state; 4.6e-6 deg in the other trims, 3e-8 deg in most). Before (the trim model with the induced
    # velocity along the normals' change): 0.0040 deg in alpha (controls.run), 0.114 deg (uav_roll.run) and in
    # the controls 0.0070 deg (b737), 0.026 deg (uav.run case 4), 1.29 deg (uav_roll.run's rudder)
    assert math.degrees(r.inputs["alpha"]) == pytest.approx(float(s.get_variable("alpha")), abs=2e-4)
    assert math.degrees(r.inputs["beta"]) == pytest.approx(float(s.get_variable("beta")), abs=2e-4)
    defl = s.get_control_deflections()
    for t, a in c.avl_controls.items():
        ours = c.avl_signs.get(t, 1.0) * math.degrees(r.inputs[t])
        assert ours == pytest.approx(float(defl[a]), abs=2e-4), a
    # the AVL-style report's drags in AVL's terms at the trimmed state: 2e-6 relative (measured at most 4.8e-7,
    # b737; before 9.4e-4 in controls.run, 5.6e-2 in uav_roll.run)
    f, t = avl_report(c, r.inputs, derivatives=False)["forces"], s.get_total_forces()
    for ours, avl in (("CDtot", "CD"), ("CDvis", "CDv"), ("CDind", "CDi"), ("CDff", "CDff")):
        assert f[ours] == pytest.approx(float(t[avl]), rel=2e-6, abs=1e-9), ours
    return r, s


@pytest.mark.parametrize("index", [1, 2])
def test_run_cases_trim_like_avl(index):
    """controls.run (the every-control wing): case 1 trims CL = 0.5, Cm = 0, Cl' = 0 with alpha, the
    whole-chord tail and the aileron at beta 4 deg, flap 5 deg, slat -3 deg; case 2 a rolling trim
    (pb/2V 0.03, qc/2V 0.01, Cl' = 0.005). AVL's trim (optvl, constraints as stored) and trimopt's
    (avl_case, Newton): alpha, beta and the controls within 2e-4 deg (measured 3e-8 deg; before 0.0040 deg in
    alpha, 0.0066 deg in the tail)."""
    _trim_compare(REF / "controls.avl", index)


@pytest.mark.parametrize("index", [1, 4])
def test_uav_run_cases_trim_like_avl(index):
    """models/avl/uav.run with uav.mass: case 1 (CL 0.4 and the three moments trimmed by alpha and the three
    controls, X_cg from the run file; three COMPONENTs, CDCL) and case 4 (alpha, beta 3 deg, rudder, elevator
    and pb/2V 0.01 fixed, the aileron trimmed to Cl' = 0): alpha and the controls within 2e-4 deg of AVL's trim
    (measured 4.5e-7 and 1.5e-8 deg; before 3.5e-4 deg in the elevator, 0.026 deg in the aileron), AVL given the
    run file's X_cg as the trimopt run case takes it."""
    _trim_compare(UAV, index)


@pytest.mark.parametrize("index", [1, 2])
def test_uav_roll_run_cases_trim_like_avl(tmp_path, index):
    """uav.avl in a steady roll with the aileron at 34 deg (tests/data/avl/reference/uav_roll.run: CL 0.4, pb/2V
    trims Cl' = 0, the elevator Cm, case 1 the yaw rate and case 2 the rudder Cn): alpha and the controls within
    2e-4 deg of AVL's trim (measured 4.1e-7 deg in alpha, 4.6e-6 deg in the rudder, pb/2V 4e-8). Before, with the
    induced velocity along the normals' change in the trim model: alpha 0.054 and 0.114 deg, the elevator 0.025
    deg, the rudder 1.29 deg off."""
    for f in ("uav.avl", "uav.mass", "naca4412.dat"):
        (tmp_path / f).write_text((UAV.parent / f).read_text())
    (tmp_path / "uav.run").write_text((REF / "uav_roll.run").read_text())
    _trim_compare(tmp_path / "uav.avl", index)


def test_section_polars_run_case_trims_like_avl():
    """The section-polar wing's rolling case (section_polars.run: CL 0.6 at pb/2V 0.005, the aileron holding
    Cl' = 0; CDCL polars per section): alpha and the aileron within 2e-4 deg of AVL's trim (measured 4e-8 deg;
    before 6.4e-6 and 2.0e-4 deg)."""
    _trim_compare(REF / "section_polars.avl", 1)


@pytest.mark.parametrize("controls", [{}, {"aileron": 34.0, "elevator": -20.0, "rudder": 25.0}])
def test_symbolic_vlm_cdcl_matches_analysis(controls):
    """The trim model's symbolic VLM (AVL's CDCL polars set as in :func:`trimopt.avl.case.avl_case`) gives the
    fixed-state analysis's coefficients (AVL's linear control model, :func:`trimopt.analysis.analyze_state`) on
    uav.avl with rates, where the outer wing is beyond CL3 (AVL's stall extension), without controls and with 34,
    -20 and 25 deg on the aileron, elevator and rudder: within 1e-12 of their largest (measured 7.5e-16: one
    control model; before, with the trim model's induced velocity along the normals' change, CL 2.6e-3, CD
    1.4e-2, Cn 5.0e-3 off at these deflections)."""
    res, _ = trimopt_analysis(UAV, STATES["rates"], controls)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AVLWarning)
        ac = load_avl(UAV).aircraft
    lat = ac.aero.lattice
    polar = cdcl_strip_polars(ac, lat)
    strips = np.all(np.isfinite(polar), axis=1)
    assert strips.sum() == 24 and np.all(lat.strip_local_drag[strips])
    model = SymbolicVLM(lat, ac.reference, mach=0.0, strip_polar=polar)
    s = res.state
    u = [s["controls"].get(n, 0.0) for n in model.control_names]
    assert sum(v != 0.0 for v in u) == len(controls)
    C = np.array(model.function()(ca.DM([s["alpha"], s["beta"], s["p"], s["q"], s["r"]]), ca.DM(u), s["V"], 0.0)).ravel()
    lo = res.loads
    assert np.abs(C - lo.coefficients).max() <= 1e-12 * np.abs(lo.coefficients).max()
    # without the polars (the surfaces' parabola cd0 + cd2 cl^2) the stalled strips lose drag: Cn' moves
    plain = np.array(SymbolicVLM(lat, ac.reference).function()(
        ca.DM([s["alpha"], s["beta"], s["p"], s["q"], s["r"]]), ca.DM(u), s["V"], 0.0)).ravel()
    assert abs(plain[5] - C[5]) > 5e-4
    # the case assembly sets the polars too (``trimopt trim`` of an imported or converted model)
    routed = np.array(make_aero_model(ac, mach=0.0).function()(
        ca.DM([s["alpha"], s["beta"], s["p"], s["q"], s["r"]]), ca.DM(u), s["V"], 0.0)).ravel()
    assert routed[[0, 2, 3, 4, 5]] == pytest.approx(C[[0, 2, 3, 4, 5]], abs=1e-9)


#: A wing with a different CDCL polar on each of three sections and none on its tip section (AVL: six zeros
#: there, so its drag falls to zero over the last interval), an aileron on the outer interval (its run file:
#: tests/integration/test_trimmed_state.py).
SECTION_POLARS_AVL = (REF / "section_polars.avl").read_text()


def _assert_totals_and_derivatives_match(path, st, ctl):
    """Totals within 0.2 % of their scale, stability derivatives within 0.2 % of the largest of their variable
    and the control derivatives against AVL's central differences of its own totals; returns ``(ref, res)``."""
    ref = avl_reference(path, st, ctl)
    res, t2a = trimopt_analysis(path, st, ctl)
    F, M = _scales(ref)
    for ours, avl, scale in (("CL", "CL", F), ("CY_b", "CY", F), ("Cl_s", "Cl_s", M), ("Cm", "Cm", M),
                             ("Cn_s", "Cn_s", M)):
        assert res.totals[ours] == pytest.approx(ref["totals"][avl], abs=0.002 * scale), ours
    coeffs = ("CL", "CY_b", "Cl_s", "Cm", "Cn_s")
    for var in ref["derivatives"]["CL"]:
        if var in ctl:
            tname = next(t for t, (a, _) in t2a.items() if a == var)
            ours_d = {c: t2a[tname][1] * res.derivatives[c][tname] for c in coeffs}
            avl_d = avl_control_differences(path, st, ctl, var)
        else:
            ours_d = {c: res.derivatives[c][var] for c in coeffs}
            avl_d = {c: ref["derivatives"][c][var] for c in coeffs}
        scale = max(abs(v) for v in avl_d.values())
        for c in coeffs:
            assert ours_d[c] == pytest.approx(avl_d[c], abs=0.002 * scale + 1e-9), (c, var)
    return ref, res


@pytest.mark.parametrize("state", list(STATES))
def test_section_cdcl_polars_match_avl(tmp_path, state):
    """Per-section CDCL polars, interpolated per strip at its control station as AVL's CLCD (also towards the
    zeros of a section without CDCL): totals 0.2 % of their scale (measured < 1e-7), stability and control
    derivatives 0.2 % (measured < 1e-6; 0.02 % for d/dalpha and d/dq' with the rates, a strip near a polar
    kink), the aileron against AVL's differences of its totals (see CDCL_MODELS)."""
    path = tmp_path / "section_polars.avl"
    path.write_text(SECTION_POLARS_AVL)
    st, ctl = STATES[state], {"aileron": 3.0}
    _assert_totals_and_derivatives_match(path, st, ctl)


# ----------------------------------------------------------------------------------------------
# public AVL models trimopt was not written against (tests/data/avl/public/, sources in each header)
# ----------------------------------------------------------------------------------------------
PUBLIC = REF.parent / "public"
#: model -> (stored file, stand-in files {name in the run directory: stored file}, AVL control deflections)
#: OptVL's fuseSimple.dat (public/README.md): the body file of its own models, and the stand-in for the BFILE
#: fuseSupra.dat (not public) of supra.avl and the wing_body models
FUSE = PUBLIC / "fuseSimple.dat"
PUBLIC_MODELS = {
    "b737": ("b737.avl", {"a1.dat": REF / "naca2412.dat"},
             {"flap": 3.0, "slat": -2.0, "aileron": 2.0, "elevator": -3.0, "rudder": 4.0}),
    "supra": ("supra.avl", {"fuseSupra.dat": FUSE} | {f"airfoils/ag4{k}d.dat": REF / "naca2412.dat" for k in range(4)},
              {"flap": 3.0, "aileron": 2.0, "elevator": -3.0, "rudder": 4.0}),
    # the flap is declared on one section only: a control variable with zero effect (AVL and trimopt)
    "wing_body": ("wing_body.avl", {"fuseSupra.dat": FUSE}, {"flap": 3.0}),
    "wing_body_naca": ("wing_body_naca.avl", {"fuseSupra.dat": FUSE}, {"flap": 3.0}),
    "wing_body_afile": ("wing_body_afile.avl", {"fuseSupra.dat": FUSE, "airfoils/ag40d.dat": REF.parent / "naca4412.dat"},
                        {"flap": 3.0}),
    # OptVL's own body models: BFIL ../geom_files/fuseSimple.dat (laid out beside the run directory)
    "L1_body": ("aircraft_L1_with_body.avl", {"../geom_files/fuseSimple.dat": FUSE}, {"Elevator": -3.0}),
    "rect_body": ("rect_with_body.avl", {"../geom_files/fuseSimple.dat": FUSE}, {"Elevator": 3.0}),
}
#: Strip loads no longer left out: the strip cl of b737's fuselage plates and fins and supra's fin
#: differed (at beta 10 deg, of the largest strip load: "Fuselage H" 12 %, "Fuselage V Bottom" 19x, "Fin"
#: 1.6 %, supra "Fin" 0.28 %) while every strip force agreed: trimopt's strip lift direction took the
#: trailing-edge segment with its x component (the plates' swept trailing edges) in place of AVL's span
#: (0, ENSZ, -ENSY) in the y-z plane. Now within 1e-5 of the scale (docs/avl.md).
PUBLIC_STRIP_EXCEPTIONS: dict = {}
PUBLIC_STATES = dict(STATES, alpha5=dict(alpha=5.0), mixed=dict(alpha=4.0, beta=5.0, rates=(0.05, 0.03, -0.04)))


@pytest.fixture(scope="module")
def public_models(tmp_path_factory):
    """name -> (the file as stored with its stand-ins beside it, the same file for AVL, controls). AVL and
    trimopt read the same file, BODYs included (before the slender-body model AVL ran on a copy without them)."""
    out = {}
    for name, (fname, standins, ctl) in PUBLIC_MODELS.items():
        d = tmp_path_factory.mktemp(name) / "run"
        d.mkdir()
        for dst, src in standins.items():
            (d / dst).parent.mkdir(parents=True, exist_ok=True)
            (d / dst).write_text(src.read_text())
        (d / fname).write_text((PUBLIC / fname).read_text())
        out[name] = (d / fname, d / fname, ctl)
    return out


@pytest.mark.parametrize("state", list(PUBLIC_STATES))
@pytest.mark.parametrize("model", list(PUBLIC_MODELS))
def test_public_models_match_avl(public_models, model, state):
    """AVL's samples (b737: SCALE z 0.07 on a seven-section wing with Sspace -1.1, controls whose hinge
    changes between sections, fuselage plates, NOWAKE, a ring nacelle, Mach 0.78; supra: two wing panels
    with dihedral by SCALE, a fin scaled 1.15/1.15/1.1; OptVL's wing-body tests: a wing given on y <= 0,
    NACA, AFILE with X1 X2) at the suite's tolerances: totals 0.2 % of their scale, CDff 1 %, CDtot and
    CDvis 1e-5, stability and control derivatives 0.2 % of the largest of their variable (measured: at most
    4e-5, 1.6e-6, 6e-6 of the scale). Before: b737 CL -0.57 %, Cm -2.2 % of the moment scale, slat
    derivatives 6.4 %; supra rudder 1.6 % with the rates."""
    path, avl_path, ctl = public_models[model]
    st = PUBLIC_STATES[state]
    ref = avl_reference(avl_path, st, ctl)
    res, t2a = trimopt_analysis(path, st, ctl)
    F, M = _scales(ref)
    tot = res.totals
    assert tot["CL"] == pytest.approx(ref["totals"]["CL"], abs=0.002 * F)
    assert tot["CY_b"] == pytest.approx(ref["totals"]["CY"], abs=0.002 * F)
    for c in ("Cl_s", "Cm", "Cn_s"):
        assert tot[c] == pytest.approx(ref["totals"][c], abs=0.002 * M), c
    assert tot["CDff"] == pytest.approx(ref["totals"]["CDff"], rel=0.01)
    assert tot["CD_s"] == pytest.approx(ref["totals"]["CD"], abs=1e-5 * F)
    assert tot["CD0"] == pytest.approx(ref["totals"]["CDv"], abs=1e-5 * F)
    _assert_derivatives(model, avl_path, st, ctl, ref, res, t2a)


@pytest.mark.parametrize("state", list(PUBLIC_STATES))
@pytest.mark.parametrize("model", list(PUBLIC_MODELS))
def test_public_model_strip_loads_match_avl(public_models, model, state):
    """c cl, cl and cd of every strip at every state within 0.2 % of the largest (measured: at most 9e-6 of it,
    b737's wing; b737's fuselage plates and fin and supra's fin included, see PUBLIC_STRIP_EXCEPTIONS). The wing of wing_body, given
    on y <= 0 with YDUPLICATE 0, is its image with the sections reversed: AVL's strip cl sign (before: the
    opposite sign, warned)."""
    path, avl_path, ctl = public_models[model]
    ref = avl_reference(avl_path, PUBLIC_STATES[state], ctl)
    res, _ = trimopt_analysis(path, PUBLIC_STATES[state], ctl)
    assert_strips_match(ref, res, skip=PUBLIC_STRIP_EXCEPTIONS.get(model, ()))


TRIM_RUN = """
 ---------------------------------------------
 Run case  1:  CL 0.5 with the elevator

 alpha        ->  CL          =   0.50000
 beta         ->  beta        =   0.00000
 pb/2V        ->  pb/2V       =   0.00000
 qc/2V        ->  qc/2V       =   0.00000
 rb/2V        ->  rb/2V       =   0.00000
{controls}
 velocity  =   {V}     m/s
 density   =   1.22500     kg/m^3
"""


@pytest.mark.parametrize("model", ["b737", "supra"])
def test_public_models_trim_like_avl(public_models, model):
    """CL = 0.5, Cm = 0 with alpha and the elevator, the other controls at zero (no run file ships with
    these models): trimopt's alpha and elevator within 2e-4 deg of AVL's trim (optvl; measured: b737 4.8e-5 and
    3.1e-5 deg, supra 3.8e-5 and 2.7e-6 deg, where the fixed-state totals differ by up to 6e-6 in CL; before
    the elevator 0.0070 and 1.3e-4 deg off)."""
    _, avl_path, ctl = public_models[model]
    lines = [f" {n:<12} ->  {'Cm pitchmom' if n == 'elevator' else n:<11} =   0.00000" for n in ctl]
    avl_path.with_suffix(".run").write_text(TRIM_RUN.format(controls="\n".join(lines), V="100.000"))
    _trim_compare(avl_path, 1)


def test_public_model_warnings_name_file_and_line(public_models):
    """wing_body.avl: DESIGN (line 42) and the flap declared on one section (line 41) are each warned about with
    the file and line; the wing given on y <= 0 (YDUPLICATE, line 27) no longer is (its strip cl has AVL's sign),
    nor the BODY (line 51) with its body file beside it (before the slender-body model: "not supported"). As
    stored, without its body file, the BODY is left out with a warning naming its line and the file."""
    path = public_models["wing_body"][0]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        m = load_avl(path)
    text = [str(w.message) for w in rec if issubclass(w.category, AVLWarning)]
    for line, words in ((42, "DESIGN"), (41, "CONTROL 'flap'")):
        assert any(f"line {line}:" in m and words in m for m in text), (line, words, text)
    assert not any("line 27:" in m or "opposite sign" in m or "BODY" in m for m in text), text
    assert [b.name for b in m.aircraft.aero.lattice.bodies] == ["Fuselage"]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        m = load_avl(PUBLIC / "wing_body.avl")
    text = [str(w.message) for w in rec if issubclass(w.category, AVLWarning)]
    assert any("line 51:" in t and "BODY 'Fuselage' is left out" in t and "fuseSupra.dat" in t for t in text), text
    assert m.aircraft.aero.lattice.bodies == ()


BODY_CASES = [pytest.param("bodies", MODELS["bodies"], st, id=f"bodies-{st}") for st in STATES] + [
    pytest.param(m, None, st, id=f"{m}-{st}") for m in ("wing_body", "supra", "L1_body", "rect_body") for st in PUBLIC_STATES]


@pytest.mark.parametrize("model,path,state", BODY_CASES)
def test_body_forces_match_avl(public_models, model, path, state):
    """AVL's body force output (optvl's ``get_body_forces``: CL and CD in stability axes, CY, and the moments Cl,
    Cm, Cn in body axes about the reference point) of every BODY and its YDUPLICATE image against trimopt's
    (``Analysis.bodies``): within 1e-5 of the force and moment scale of the state (measured: 2e-9). The bodies'
    forces come from the free stream and rotation alone (AVL's BDFORC: ``sigma (U - (U.e) e)`` per segment, the
    surfaces' velocities do not act on them), so they are the same with and without the surfaces' solution."""
    if path is None:
        path, _, ctl = public_models[model]
        st = PUBLIC_STATES[state]
    else:
        st, ctl = STATES[state], CONTROLS[model]
    ref = avl_reference(path, st, ctl)
    res, _ = trimopt_analysis(path, st, ctl)
    F, M = _scales(ref)
    assert set(res.bodies) == set(ref["bodies"]) and res.bodies
    for name, avl in ref["bodies"].items():
        for c in ("CL", "CD", "CY", "Cl", "Cm", "Cn"):
            scale = F if c in ("CL", "CD", "CY") else M
            assert res.bodies[name][c] == pytest.approx(float(avl[c]), abs=1e-5 * scale), (name, c)


def test_body_model_trims_like_avl(tmp_path):
    """bodies.avl (fuselage and nacelles: BODY) trimmed to CL = 0.5, Cm = 0 with alpha and the elevator, the other
    controls at zero, by the AVL run case's trim model (the symbolic VLM, the bodies in its free stream and its
    quadratic force forms) and by AVL: alpha and the elevator within 2e-4 deg (as the suite's trims; measured 3e-8
    and 2e-8 deg, before 3.2e-4 deg in the elevator)."""
    for f in ("bodies.avl", "fuse.dat", "nacelle.dat"):
        (tmp_path / f).write_text((REF / f).read_text())
    lines = [f" {n:<12} ->  {'Cm pitchmom' if n == 'elevator' else n:<11} =   0.00000" for n in CONTROLS["bodies"]]
    (tmp_path / "bodies.run").write_text(TRIM_RUN.format(controls="\n".join(lines), V="60.000"))
    r, s = _trim_compare(tmp_path / "bodies.avl", 1)
    assert r.inputs["alpha"] > 0.0 and float(s.get_total_forces()["CL"]) == pytest.approx(0.5, abs=1e-4)


def test_body_on_plane_of_symmetry_with_iysym(tmp_path):
    """IYsym = 1 (AVL's symmetric half model): AVL gives a body on the plane of symmetry half its area and adds its
    image (optvl 2.5's SRDSET), trimopt one whole body; a body off the plane gets its image. bodies.avl as a half
    model (IYsym 1, the surfaces' YDUPLICATE and the fin removed; one nacelle at y = 2): CL, Cm and AVL's CDtot
    within 1e-5 of their scale (measured 2e-8); the fuselage's forces are twice AVL's (its half body), the nacelle's
    AVL's."""
    for f in ("fuse.dat", "nacelle.dat"):
        (tmp_path / f).write_text((REF / f).read_text())
    text = (REF / "bodies.avl").read_text().replace("0.4\n0 0 0.0\n", "0.4\n1 0 0.0\n", 1).replace("YDUPLICATE\n0.0\n", "")
    text = text[: text.index("SURFACE\nFin")] + text[text.index("BODY\nFuselage"):]
    path = tmp_path / "half.avl"
    path.write_text(text)
    st = dict(alpha=4.0)
    ref = avl_reference(path, st, {})
    res, _ = trimopt_analysis(path, st, {})
    F, M = _scales(ref)
    assert res.totals["CL"] == pytest.approx(ref["totals"]["CL"], abs=1e-5 * F)
    assert res.totals["Cm"] == pytest.approx(ref["totals"]["Cm"], abs=1e-5 * M)
    assert res.totals["CD_s"] == pytest.approx(ref["totals"]["CD"], abs=1e-5 * F)
    assert set(res.bodies) == {"Fuselage", "Nacelle", "Nacelle (image)"}
    for c, scale in (("CL", F), ("CD", F), ("Cm", M)):
        assert res.bodies["Fuselage"][c] == pytest.approx(2.0 * float(ref["bodies"]["Fuselage"][c]), abs=1e-5 * scale)
        assert res.bodies["Nacelle"][c] == pytest.approx(float(ref["bodies"]["Nacelle"][c]), abs=1e-5 * scale)


@pytest.mark.xfail(strict=True, reason="optvl 2.5's analytic derivatives of body forces miss the axis terms of their "
                   "stability-axis lift and drag (see BODY_MODELS); passes once they are the slopes of its totals")
def test_avl_analytic_body_derivative_is_its_slope(public_models):
    """AVL's reported dCD/dalpha (of its CDtot) of rect_with_body.avl at alpha 4, beta 5 deg with rates equals the
    slope of its own totals within 0.2 % of the scale (measured: 0.14783 against 0.09949, the body's CL of -0.0483
    apart: 2.3e-2 of the scale; dCL/dalpha is the body's CD of -0.0034 off; trimopt matches the slopes within 2e-8)."""
    path = public_models["rect_body"][1]
    st, ctl = PUBLIC_STATES["mixed"], {}
    ref = avl_reference(path, st, ctl)
    slope = avl_differences(path, st, ctl)["alpha"]
    scale = max(abs(slope[c]) for c in ("CL", "CY_b", "Cl_s", "Cm", "Cn_s"))
    assert ref["derivatives"]["CD"]["alpha"] == pytest.approx(slope["CD_s"], abs=0.002 * scale)


#: A fuselage-like vertical plate alone (sections from bottom to top, the chord growing 83 -> 124 over 6 units of
#: height: its trailing edge runs at 82 deg sweep) and a horizontal plate tapering 124 -> 82 (b737's "Fuselage V
#: Bottom" and "Fuselage H" without NOWAKE or other surfaces), uniform spacing.
SWEPT_TE_AVL = """Swept trailing edges
0.0
0 0 0.0
1000.0 100.0 12.0
60.0 0.0 0.0
SURFACE
Plate V
16 1.0 6 0.0
SECTION
12.0 0.0 -6.0 83.0 0.0
SECTION
5.0 0.0 -4.25 99.0 0.0
SECTION
0.0 0.0 0.0 124.0 0.0
SURFACE
Plate H
16 1.0 6 0.0
YDUPLICATE
0.0
SECTION
0.0 0.0 0.0 124.0 0.0
SECTION
3.2 2.2 0.0 112.0 0.0
SECTION
20.0 6.0 0.0 82.0 0.0
"""


@pytest.mark.parametrize("surfaces", ["V", "H", "VH"])
def test_swept_trailing_edge_strip_loads_match_avl(tmp_path, surfaces):
    """c cl of plates whose trailing edge is strongly swept, at beta 10 deg: 0.2 % of the largest (measured
    6e-9). AVL's strip lift direction is v_inf x (0, ENSZ, -ENSY), the strip's span in the y-z plane; with the
    swept trailing-edge segment itself (trimopt before) the vertical plate was off by 63 % of its
    largest strip load and the horizontal one by 8.1 % (alone or together), at identical strip forces."""
    text = SWEPT_TE_AVL
    if surfaces == "V":
        text = text[: text.index("SURFACE\nPlate H")]
    elif surfaces == "H":
        text = text[: text.index("SURFACE\nPlate V")] + text[text.index("SURFACE\nPlate H"):]
    path = tmp_path / "swept_te.avl"
    path.write_text(text)
    ref = avl_reference(path, STATES["beta10"], {})
    res, _ = trimopt_analysis(path, STATES["beta10"], {})
    assert {n.replace(" (YDUP)", "") for n in ref["strips_raw"]} == {f"Plate {k}" for k in surfaces}
    assert_strips_match(ref, res)


#: A wing given on y <= 0 with YDUPLICATE 0, its sections from the tip to the root (marching +y, as OptVL's
#: wing_body): dihedral, twist, NACA camber, CLAF, CDCL on each section, per-section spacing with sine
#: spacing (not symmetric under reversal), a flap whose hinge changes between sections (SgnDup +1), an aileron
#: (SgnDup -1) and a slat about an explicit hinge vector; a tail on y >= 0. ``_left_wing(root_first=True)`` lists
#: the same section lines from the root to the tip (marching -y; AVL's incidence and camber then act about -y,
#: another wing: CL 0.24 against 0.59 at alpha 2 deg).
LEFT_WING_AVL = """Left wing
0.0
0 0 0.0
12.0 1.2 10.0
0.3 0.0 0.0
SURFACE
Wing
8 1.0
YDUPLICATE
0.0
{sections}
SURFACE
Tail
5 1.0 6 1.0
YDUPLICATE
0.0
TRANSLATE
4.0 0.0 0.3
SECTION
0.0 0.0 0.0 0.8 0.0
CONTROL
elevator 1.0 0.6 0 0 0 1
SECTION
0.3 1.8 0.0 0.5 0.0
CONTROL
elevator 1.0 0.6 0 0 0 1
"""
_LEFT_SECTIONS = [  # root to tip: (section line, keyword lines)
    ("0.0 0.0 0.0 1.5 3.0 {n} {s}", ["NACA\n2412", "CLAF\n1.05", "CDCL\n-0.6 0.030 0.2 0.008 1.0 0.025",
                                      "CONTROL\nflap 1.0 0.75 0 0 0 1"]),
    ("0.3 -2.0 0.25 1.2 1.0 {n} {s}", ["NACA\n4412", "CDCL\n-0.4 0.020 0.1 0.012 0.6 0.030",
                                        "CONTROL\nflap 1.0 0.65 0 0 0 1", "CONTROL\naileron 1.0 0.7 0 0 0 -1",
                                        "CONTROL\nslat 1.0 -0.15 0.1 -1.0 0.05 1"]),
    ("0.8 -5.0 0.6 0.7 -1.5 {n} {s}", ["NACA\n2412", "CLAF\n0.95", "CDCL\n-0.5 0.025 0.0 0.010 0.5 0.020",
                                        "CONTROL\naileron 1.0 0.7 0 0 0 -1", "CONTROL\nslat 1.0 -0.15 0.1 -1.0 0.05 1"]),
]


def _left_wing(root_first: bool) -> str:
    """LEFT_WING_AVL with the wing's sections root first (marching -y) or tip first (+y); the per-section
    ``Nspanwise Sspace`` belong to the interval that follows the section (sine spacing -2 towards the root
    section and 2 towards the tip)."""
    secs = _LEFT_SECTIONS if root_first else _LEFT_SECTIONS[::-1]
    spacing = [(5, -2.0), (7, 2.0)] if root_first else [(7, -2.0), (5, 2.0)]
    spacing.append((1, 0.0))
    blocks = ["SECTION\n" + line.format(n=n, s=s) + "\n" + "\n".join(kw) for (line, kw), (n, s) in zip(secs, spacing)]
    return LEFT_WING_AVL.format(sections="\n".join(blocks))


LEFT_CONTROLS = {"flap": 3.0, "aileron": 2.0, "slat": -4.0, "elevator": -2.0}


@pytest.mark.parametrize("root_first", [False, True], ids=["tip_first", "root_first"])
@pytest.mark.parametrize("state", list(STATES))
def test_wing_given_on_negative_y_matches_avl(tmp_path, state, root_first):
    """A wing given on y <= 0 with YDUPLICATE 0 (see LEFT_WING_AVL), imported as AVL's image with the sections
    reversed: its strip c cl at every state within 0.2 % of the largest with AVL's sign (measured 1.4e-8), totals
    0.2 % of their scale and CDtot 1e-5 (measured 6e-9 and 5e-9), stability derivatives 0.2 % of the largest of their
    variable and the control derivatives against AVL's central differences of its own totals (CDCL drag, see
    CDCL_MODELS). Before (the reflection kept the section order, so it marched the other way): strip cl of the
    opposite sign, and the CDCL drag looked up at -cl: tip first, CDtot +0.060 at alpha 2 deg, Cm +5.2 %, Cn'
    -1.5 % of the moment scale, CY -1.6 % of the force scale at beta 10 deg; root first, Cm +0.64 %."""
    path = tmp_path / "left_wing.avl"
    path.write_text(_left_wing(root_first))
    st, ctl = STATES[state], LEFT_CONTROLS
    ref, res = _assert_totals_and_derivatives_match(path, st, ctl)
    assert res.totals["CD_s"] == pytest.approx(ref["totals"]["CD"], abs=1e-5 * _scales(ref)[0])
    assert {n.replace(" (YDUP)", "") for n in ref["strips_raw"]} == {"Wing", "Tail"}
    assert_strips_match(ref, res)


#: A wing (YDUPLICATE 0) with one interior section (nearly) halfway between two strip edges of its surface-wide
#: ``Nspan Sspace``: (tip y, interior y, Nspan, Sspace, AVL's strips inboard of the interior section). AVL takes
#: the edge its own arithmetic finds nearer (amake.f, first of equal distances; the edges of SPACER with its pi
#: 3.1415926535, in the section arc lengths as written): inboard at 2.5 of 6 with 6 strips, 0.35 of 0.7 with 7,
#: outboard at 0.3 of 0.6 with 5 cosine strips. trimopt before: the nearest edge in its normalised coordinate,
#: the other edge in each of these (CL of the first 0.8 % off: 0.27466 against AVL's 0.27256).
SPACING_TIES = {
    "equal-even": (6.0, 2.5, 6, 0.0, 2), "equal-odd": (0.7, 0.35, 7, 0.0, 3),
    "equal3-even": (0.6, 0.35, 6, 3.0, 3), "equal3-odd": (0.7, 0.49, 5, 3.0, 4),
    "cosine-odd": (0.6, 0.3, 5, 1.0, 3), "cosine-even": (0.6, 0.095096189432, 6, 1.0, 2),
    "sine-odd": (0.6, 0.269040674, 5, -2.0, 2), "sine-even": (0.6, 0.471939655491, 6, -2.0, 4),
}
SPACING_TIE_AVL = """Spacing tie
0.0
0 0 0.0
{S} 1.0 {B}
0.25 0.0 0.0
SURFACE
Wing
4 1.0 {n} {s}
YDUPLICATE
0.0
SECTION
0.0 0.0 0.0 1.0 0.0
SECTION
0.0 {a!r} 0.0 1.0 0.0
SECTION
0.0 {L!r} 0.0 1.0 0.0
"""


@pytest.mark.parametrize("case", list(SPACING_TIES))
def test_spacing_tie_matches_avl(tmp_path, case):
    """The strip edge a section halfway between two edges takes: AVL's strips on each side of it (measured: the
    same as AVL's in 450 of 450 tie cases, Nspan 5 to 8, Sspace 0, 1, 2, -2, 3; 160 differed before), CL within
    1e-6 of AVL's and every strip's c cl, cl, cd within the suite's 0.2 %."""
    L, a, n, s, inboard = SPACING_TIES[case]
    path = tmp_path / "tie.avl"
    path.write_text(SPACING_TIE_AVL.format(S=2 * L, B=2 * L, n=n, s=s, a=a, L=L))
    st = dict(alpha=3.0)
    ref = avl_reference(path, st, {})
    res, _ = trimopt_analysis(path, st, {})
    y_avl = np.concatenate([r[:, 0] for r in ref["strips_raw"].values()])
    y_ours = np.array(res.strips["Wing"]["y"])
    assert int(np.sum((y_avl > 0) & (y_avl < a))) == inboard
    assert int(np.sum((y_ours > 0) & (y_ours < a))) == inboard
    assert res.totals["CL"] == pytest.approx(ref["totals"]["CL"], rel=1e-6)
    assert_strips_match(ref, res)


#: A wing with a flap on its first and third sections only (not adjacent: no interval between two sections
#: that both declare it, so AVL gives it no strip), an aileron on sections 2-4 (two intervals), an elevator
#: declared on the wing's tip section alone (no strip there) that acts on the tail.
STRIPLESS_AVL = """Controls without strips
0.0
0 0 0.0
9.0 1.0 10.0
0.25 0.0 0.0
SURFACE
Wing
6 1.0 16 -1.5
YDUPLICATE
0.0
SECTION
0.0 0.0 0.0 1.2 2.0
CONTROL
flap 1.0 0.75 0 0 0 1
SECTION
0.1 2.0 0.1 1.0 1.0
CONTROL
aileron 1.0 0.7 0 0 0 -1
SECTION
0.2 3.5 0.2 0.9 0.0
CONTROL
flap 1.0 0.75 0 0 0 1
CONTROL
aileron 1.0 0.7 0 0 0 -1
SECTION
0.3 5.0 0.3 0.7 -1.0
CONTROL
aileron 1.0 0.7 0 0 0 -1
CONTROL
elevator 1.0 0.7 0 0 0 1
SURFACE
Tail
5 1.0 6 1.0
YDUPLICATE
0.0
TRANSLATE
4.0 0.0 0.3
SECTION
0.0 0.0 0.0 0.8 0.0
CONTROL
elevator 1.0 0.6 0 0 0 1
SECTION
0.3 1.8 0.0 0.5 0.0
CONTROL
elevator 1.0 0.6 0 0 0 1
"""


def _avl_control_names(path: Path) -> list:
    with contextlib.redirect_stdout(io.StringIO()), in_dir(path.parent):
        return list(optvl.OVLSolver(geo_file=str(path)).get_control_names())


@pytest.mark.parametrize("state", list(STATES))
def test_controls_without_strips_match_avl(tmp_path, state):
    """A control whose declarations bound no interval (STRIPLESS_AVL: on two sections that are not adjacent) is
    one of AVL's control variables with zero effect: trimopt's control list (AVL names, in order) is AVL's, the
    flap's derivatives are zero in both (exactly), and with it deflected every total (0.2 % of the scale;
    measured 5.7e-9), derivative (0.2 % of the largest of its variable; measured 5.8e-9) and strip (0.2 %) matches.
    Before: the flap was dropped from the trim inputs (a run file naming it was refused, the derivative table had
    no flap row)."""
    path = tmp_path / "stripless.avl"
    path.write_text(STRIPLESS_AVL)
    st, ctl = STATES[state], {"flap": 3.0, "aileron": 2.0, "elevator": -2.0}
    ref, res = _assert_totals_and_derivatives_match(path, st, ctl)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AVLWarning)
        m = load_avl(path)
    src = m.aircraft.extra["sources"]["avl"]
    assert [src["controls"][t] for t in m.aircraft.aero.control_names] == _avl_control_names(path)
    for c in ("CL", "CY_b", "Cl_s", "Cm", "Cn_s", "CD_s"):
        assert res.derivatives[c]["flap"] == 0.0
        assert ref["derivatives"][c if c != "CD_s" else "CD"]["flap"] == 0.0
    assert_strips_match(ref, res)


def test_public_model_control_lists_match_avl(public_models):
    """Every public model's control list (AVL names, in AVL's order of declaration) is AVL's: wing_body's flap,
    declared on one section only, included (before: dropped)."""
    for name, (path, avl_path, _) in public_models.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AVLWarning)
            m = load_avl(path)
        src = m.aircraft.extra["sources"]["avl"]
        assert [src["controls"][t] for t in m.aircraft.aero.control_names] == _avl_control_names(avl_path), name


def test_run_case_naming_a_stripless_control_trims_like_avl(public_models):
    """A run file that names wing_body's one-section flap (fixed at 5 deg; CL 0.4 by alpha): trimopt trims it as
    AVL (alpha within 2e-4 deg, measured 2.5e-8; the flap at its value). Before: the run file was refused ("unknown variable
    'flap'")."""
    _, avl_path, _ = public_models["wing_body"]
    run = TRIM_RUN.replace("0.50000", "0.40000").replace(" Run case  1:  CL 0.5 with the elevator",
                                                          " Run case  1:  CL 0.4, flap 5")
    avl_path.with_suffix(".run").write_text(run.format(controls=" flap         ->  flap        =   5.00000", V="20.000"))
    r, s = _trim_compare(avl_path, 1)
    assert math.degrees(r.inputs["flap"]) == pytest.approx(5.0, abs=1e-12)
    assert float(s.get_control_deflections()["flap"]) == pytest.approx(5.0)
