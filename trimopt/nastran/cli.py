"""``trimopt trim|derivatives|divergence MODEL.bdf --subcase N``: SOL 144 decks on the command line.

Named in the command table of :mod:`trimopt.cli.commands` (the Nastran options are
:func:`trimopt.cli.arguments.add_nastran_arguments`) and imported when a command runs on a deck: :func:`trim`,
:func:`derivatives`, :func:`divergence` (``args -> exit code``: 0 trimmed, 1 trim failed, 2 bad input
— a ModelError, reported by the caller's dispatcher).

Every JSON file these write carries :func:`deck_context`: the ``units`` (the deck's own, with WTMASS and
AUNITS), the ``frame`` (RCSID axes about its origin; which values are the half model's and which the whole
aircraft's), the ``reference`` (REFC, REFB, REFS, Mach, q) and the ``provenance`` (trimopt version, date, the
deck with its SHA-256) of the case files' JSON. ``trimopt trim DECK -o R.csv`` writes the trim as the case
files' ``group,name,value,unit`` table (:func:`trim_rows`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys
import warnings
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np

from trimopt.cli.arguments import FORMAT_SUFFIXES, file_format
from trimopt.cli.common import check_output, check_writable, write_text_atomic
from trimopt.errors import ModelError
from trimopt.nastran.case import COEFFICIENTS, VARIANTS, Sol144, build_case, subcase_model
from trimopt.nastran.read import read_bdf
from trimopt.post.output import provenance

NASTRAN_SUFFIXES = FORMAT_SUFFIXES["nastran"]
EXIT_OK, EXIT_FAILED = 0, 1
#: Suffixes ``trimopt trim DECK --output`` writes (``derivatives`` and ``divergence``: JSON only).
TRIM_OUTPUT_SUFFIXES = (".json", ".csv")
#: What a deck offers instead of the case files' ``--section-loads`` and ``--vtk``.
INSTEAD = {
    "--section-loads": "a deck has no section-load cuts; its loads are in the JSON of -o R.json: monitor.bar_end_a "
                       "(every CBAR/CBEAM end-A force), monitor.wing_root (shear, bending, torsion) and "
                       "monitor.box_force",
    "--vtk": "there are no ParaView files of a deck; -o R.json has its box forces (monitor.box_force) and grid "
             "displacements (monitor.displacements_T3, monitor.tip_displacement)",
}
#: Angle-valued trim variables (rad); the AESURF labels are deflections in rad too.
ANGLE_LABELS = ("ANGLEA", "SIDES")
#: Non-dimensional rates: ROLL = p REFB/(2V), PITCH = q REFC/(2V), YAW = r REFB/(2V).
RATE_LABELS = {"ROLL": "p REFB/(2V)", "PITCH": "q REFC/(2V)", "YAW": "r REFB/(2V)"}


def is_nastran(path) -> bool:
    """True for a Nastran bulk-data file name."""
    return file_format(path) == "nastran"


def _check_options(args) -> None:
    """Refuse options that do not apply to a deck or contradict each other (before the deck is read)."""
    if getattr(args, "set", None):  # would otherwise be ignored silently
        raise ModelError("--set applies to case files (TOML), not to Nastran decks: edit the deck (its TRIM card) "
                         "or choose the model with --variant / --route / --rigid", args.case, "--set")
    if getattr(args, "jacobian", None):  # would otherwise be ignored silently
        raise ModelError("--jacobian applies to case files (TOML), not to Nastran decks: a deck's trim takes the exact "
                         "derivatives of its SOL 144 equations (linear in the trim variables) and, on the partitioned "
                         "route, finite differences of the coupled loads", args.case, "--jacobian")
    if getattr(args, "rigid", False):
        if getattr(args, "variant", None):
            raise ModelError(f"--rigid and --variant {args.variant} contradict each other: --rigid trims the rigid "
                             "aircraft, --variant chooses between the elastic ones; give one of them", args.case,
                             "--variant")
        if getattr(args, "route", None) == "partitioned":
            raise ModelError("--rigid and --route partitioned contradict each other: the rigid aircraft has no "
                             "structure to couple (drop --route, or --rigid for the elastic partitioned trim)",
                             args.case, "--route")


def _check_rigid_trim(args, case) -> None:
    """Refuse ``--variant`` / ``--route partitioned`` for a subcase its TRIM makes rigid (AEQR = 0)."""
    if case.variant != "rigid" or getattr(args, "rigid", False):
        return
    given = [flag for flag, on in ((f"--variant {getattr(args, 'variant', None)}", getattr(args, "variant", None)),
                                   ("--route partitioned", getattr(args, "route", None) == "partitioned")) if on]
    if given:
        verb, it = ("apply", "them") if len(given) > 1 else ("applies", "it")
        raise ModelError(f"TRIM {case.trim.tid} has AEQR = 0 (a rigid trim): {' and '.join(given)} {verb} to the "
                         f"elastic aircraft only; drop {it}, or set AEQR = 1 in the TRIM for an elastic trim",
                         args.case, given[0].split()[0])


def _check_outputs(args, suffixes) -> None:
    """``--output`` of one of ``suffixes`` and writable; no ``--section-loads`` / ``--vtk`` (what to use
    instead: :data:`INSTEAD`). Before the deck is read."""
    for flag, attr in (("--section-loads", "section_loads"), ("--vtk", "vtk")):
        if getattr(args, attr, None):
            raise ModelError(f"{flag} is available for case files (TOML), not for Nastran decks: {INSTEAD[flag]}",
                             args.case, flag)
    out = getattr(args, "output", None)
    if out:
        check_output(out, suffixes=suffixes)
        check_writable(out)  # before the solve (issue 13)


def trim_card_faults(path) -> list[tuple[str, str]]:
    """``[(key, message)]`` for every TRIM card of ``path`` whose MACH or Q pyNastran refuses (an assertion
    when it validates the deck: MACH < 0, MACH = 1, Q <= 0). The deck is parsed again without that validation;
    empty if it cannot be."""
    try:
        from pyNastran.bdf.bdf import BDF
    except ImportError:  # pragma: no cover - read_bdf has already needed it
        return []
    bdf = BDF(debug=None, log=None)
    try:
        with redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bdf.read_bdf(str(path), validate=False, xref=False, punch=False)
    except Exception:  # noqa: BLE001 - any pyNastran failure: no better message than its own
        return []
    faults = []
    for tid, t in sorted(bdf.trims.items()):
        mach, q = float(t.mach), float(t.q)
        if not mach >= 0.0 or mach == 1.0:
            faults.append((f"TRIM {tid}", f"TRIM {tid} MACH = {mach:g}: trimopt trims 0 <= MACH < 1 (the subsonic "
                                          "lattice; Mach 1 is singular)"))
        if not q > 0.0:
            faults.append((f"TRIM {tid}", f"TRIM {tid} Q = {q:g}: the dynamic pressure must be > 0"))
    return faults


def read_deck(path):
    """:func:`~trimopt.nastran.read.read_bdf`, with the TRIM card and value named when pyNastran refuses a
    TRIM's MACH or Q (it asserts, for every TRIM of the deck, selected or not: :func:`trim_card_faults`)."""
    try:
        return read_bdf(path)
    except ModelError as err:
        faults = trim_card_faults(path) if isinstance(err.__cause__, AssertionError) else []
        if not faults:
            raise
        raise ModelError("; ".join(m for _, m in faults) + " (pyNastran refuses the whole deck for it, whether a "
                         "subcase selects that TRIM or not)", str(path), faults[0][0]) from err


def _load(args, suffixes=(".json",)):
    _check_options(args)
    _check_outputs(args, suffixes)
    model = read_deck(args.case)
    sub = getattr(args, "subcase", None)
    if sub is None:
        if not model.subcases:
            raise ModelError("no SUBCASE in the case control", model.source, "SUBCASE")
        sub = min(model.subcases)
    return model, sub


def label_unit(label: str, model) -> str:
    """Unit of a trim variable, URDD or coefficient of ``model`` (see :func:`deck_units`)."""
    if label in ANGLE_LABELS or label in model.control_labels:
        return "rad"
    if label in RATE_LABELS:
        return "-"
    if label.startswith("URDD"):
        g = model.aunits != 1.0
        if label in ("URDD1", "URDD2", "URDD3"):
            return "g" if g else "length/s^2"
        return "rad/s^2 x AUNITS" if g else "rad/s^2"
    return "-"


def deck_units(model) -> dict:
    """The ``units`` block of a deck's JSON: the deck's own units (Nastran has none of its own)."""
    wtmass, aunits = float(model.frame.wtmass), float(model.aunits)
    if aunits != 1.0:
        accel = (f"URDD1-3 in g (PARAM AUNITS = {aunits:g}: 1 g = {1 / aunits:g} length/s^2), URDD4-6 in rad/s^2 "
                 f"x AUNITS (as Nastran prints them)")
    else:
        accel = "URDD1-3 in length/s^2, URDD4-6 in rad/s^2 (PARAM AUNITS 1 or absent)"
    return {
        "system": "the deck's own: length, force and time as its cards give them (Nastran has no units)",
        "length": "deck length", "force": "deck force",
        "mass": f"the deck's mass entries x PARAM WTMASS ({wtmass:g})",
        "dynamic_pressure": "force/length^2",
        "angles": "rad (ANGLEA, SIDES, AESURF deflections)",
        "rates": "non-dimensional, as Nastran's: " + ", ".join(f"{k} = {v}" for k, v in RATE_LABELS.items()),
        "accelerations": accel,
        "coefficients": "non-dimensional: CX, CY, CZ = F/(q REFS); CMX, CMZ = M/(q REFS REFB); CMY = M/(q REFS REFC)",
        "hinge_moment": "H force x length; CH = H/(q CREFS CREFC)",
        "bar_forces": "force and force x length (Nastran's CBAR output signs)",
        "displacements": "length",
    }


def deck_frame(model, subcase: int, what: str) -> dict:
    """The ``frame`` block: RCSID axes and origin, and which values are the half model's.

    ``what``: ``"trim"`` (outputs and monitor: the model's boxes and structure), ``"derivatives"`` (the tables:
    the whole aircraft's) or ``"divergence"``.
    """
    rc = model.aero.rcsid
    out = {"axes": f"RCSID {rc.cid} (AEROS): forces and moments in its axes, moments about its origin",
           "rcsid": int(rc.cid), "origin_basic": [float(v) for v in rc.origin],
           "axes_basic": {a: [float(v) for v in rc.axes[:, i]] for i, a in enumerate("xyz")},
           "half_model": bool(model.aero.symxz == 1)}
    if model.aero.symxz == 1:
        sc = model.subcases.get(subcase)
        out["symmetry"] = "AESYMXZ = SYMMETRIC" if sc is not None and sc.aesymxz else "AEROS SYMXZ = 1"
        if what == "trim":
            out["half_model_values"] = ("outputs CX ... CMZ, monitor.aero, box_force, hinge_moment, bar_end_a, "
                                        "wing_root, displacements: the deck's half model (as Nastran's monitor points "
                                        "and element output)")
            out["whole_aircraft_values"] = ("the trim variables and URDDs (the symmetric aircraft's state); "
                                            "derivatives (--derivatives): the whole aircraft's tables, each box with "
                                            "its mirror image (CY, CMX, CMZ = 0)")
        elif what == "derivatives":
            out["whole_aircraft_values"] = ("the tables: each box with its mirror image, per REFS (CY, CMX, CMZ = 0, "
                                            "as Nastran's table); hinge moments: the half model's surface")
    return out


def deck_context(model, trim, subcase: int, what: str) -> dict:
    """``units``, ``frame``, ``reference`` and ``provenance`` of a deck's JSON (see the module docstring); ``trim``
    None (a DIVERG subcase): the reference's ``mach``, ``q`` and ``trim`` are null."""
    ref = model.aero
    return {"units": deck_units(model), "frame": deck_frame(model, subcase, what),
            "reference": {"REFC": float(ref.cref), "REFB": float(ref.bref), "REFS": float(ref.sref),
                          "ACSID": int(ref.acsid.cid), "RCSID": int(ref.rcsid.cid),
                          "mach": None if trim is None else float(trim.mach),
                          "q": None if trim is None else float(trim.q), "trim": None if trim is None else int(trim.tid),
                          "subcase": int(subcase)},
            "provenance": provenance(None, [model.source])}


def nastran_values(case, result) -> dict:
    """``{LABEL: value}``: every AESTAT, AESURF and AEPARM label of the TRIM in Nastran's units (rad, g); an AELINK
    dependent's deflection from its linked labels."""
    out = {}
    m, sol = case.model, case.sol
    for lab in m.aestat + m.control_labels + m.aeparm:
        if lab in result.inputs:
            out[lab] = float(result.inputs[lab])
        elif lab in result.outputs:
            out[lab] = float(result.outputs[lab])
    if sol.dependents:
        pos = sol.control_positions([out.get(lab, 0.0) for lab in sol.labels])
        out.update({lab: pos[lab] for lab in sol.dependents})
    return out


def monitor(case, x) -> dict:
    """Aerodynamic and structural monitor results at trim variables ``x`` (deck units).

    Parameters
    ----------
    case : Sol144Case
    x : (n_x,) array
        Trim variables in the order of ``case.sol.labels``.

    Returns
    -------
    dict
        ``aero`` (the half model's coefficients), ``box_force`` [force], ``hinge_moment``, ``bar_end_a``
        (CBAR/CBEAM end-A forces, Nastran's signs) [force, force·length], ``wing_root``, ``displacements``
        (``{grid: {T1, T2, T3, R1, R2, R3}}`` in each grid's CD system, as Nastran's DISPLACEMENT VECTOR)
        and ``displacements_basic`` (the same in basic axes) [length, rad], ``displacements_T3`` (T3 in CD),
        ``tip_displacement`` (T3 in CD of the grids at the largest span), ``monitor_points`` (``{"structural",
        "aerodynamic"}``: :meth:`~trimopt.nastran.case.Sol144Case.monitor_point_results`). Displacements are
        relative to the SUPORT point (``u_r = 0``). A rigid trim's structure carries the rigid loads
        (:meth:`~trimopt.nastran.case.Sol144.rigid_structure`).
    """
    sol, q = case.sol, case.trim.q
    s = sol.solve(x, q, case.variant)
    fem = sol.fem
    out = {"aero": {c: float(v) for c, v in zip(("CX", "CY", "CZ", "CMX", "CMY", "CMZ"), s["C"])},
           "box_force": {int(b): float(q * f) for b, f in zip(case.model.box_ids, s["f_box"])},
           "hinge_moment": case.hinge_moment_results(x, s)}
    if s["u_a"] is None:  # shells read for their mass only: no displacements, no element forces
        out["structure"] = (f"not computed: {case.model.mass_only[1]} are read for their mass only (their stiffness "
                            "is not modelled)")
        out["monitor_points"] = case.monitor_point_results(x, s)
        return out
    u_g = fem.expand(s["u_a"])
    spec = fem.spec
    F = fem.element_end_forces(u_g)
    bars = {}
    for e, eid in enumerate(spec.elem_ids):
        f = F[e]
        # signs of Nastran's CBAR force output (checked on HA144A subcase 2, Listing 7-3)
        bars[int(eid)] = {"axial": float(-f[0]), "shear_1": float(-f[1]), "shear_2": float(-f[2]),
                          "torque": float(-f[3]), "bending_1": float(-f[5]), "bending_2": float(f[4])}
    out["bar_end_a"] = bars
    y = spec.xyz[:, 1]
    tol = 1e-6 * max(1.0, np.abs(spec.xyz).max())
    ends = spec.elem_nodes
    root = [e for e in range(len(spec.elem_ids))
            if min(abs(y[ends[e, 0]]), abs(y[ends[e, 1]])) <= tol < max(abs(y[ends[e, 0]]), abs(y[ends[e, 1]]))]
    if root:
        e = max(root, key=lambda k: abs(y[ends[k]]).max())
        eid = int(spec.elem_ids[e])
        b = bars[eid]
        out["wing_root"] = {"element": eid, "shear": b["shear_1"], "bending": b["bending_1"], "torsion": b["torque"]}
    u_cd = u_g.reshape(-1, 6)  # each grid's CD system (the frame's dofs)
    u_basic = np.concatenate([np.einsum("nij,nj->ni", spec.cd, u_cd[:, :3]),
                              np.einsum("nij,nj->ni", spec.cd, u_cd[:, 3:])], axis=1)
    names = ("T1", "T2", "T3", "R1", "R2", "R3")
    ids = [int(n) for n in spec.node_ids]
    out["displacements"] = {n: dict(zip(names, map(float, u))) for n, u in zip(ids, u_cd)}
    out["displacements_basic"] = {n: dict(zip(names, map(float, u))) for n, u in zip(ids, u_basic)}
    out["displacements_T3"] = {n: float(u[2]) for n, u in zip(ids, u_cd)}
    tip = np.nonzero(np.abs(np.abs(y) - np.abs(y).max()) <= tol)[0]
    out["tip_displacement"] = {ids[i]: float(u_cd[i, 2]) for i in tip}
    out["monitor_points"] = case.monitor_point_results(x, s)
    return out


def _write(payload, path):
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)

    def clean(o):
        if isinstance(o, float) and not math.isfinite(o):
            return None
        if isinstance(o, dict):
            return {str(k): clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o

    write_text_atomic(p, json.dumps(clean(payload), indent=2) + "\n")  # names the file, no temporary left


def trim_rows(case, result, values, mon=None) -> list[tuple[str, str, float, str]]:
    """``(group, name, value, unit)`` rows of a deck's trim, as the case files' CSV
    (:func:`trimopt.post.output.result_rows`): ``status``; ``input`` (the free trim variables), ``fixed`` (the
    TRIM's prescribed ones), ``output`` (URDDs and coefficients), ``target``; angles again as ``NAME_deg``;
    with ``mon`` (:func:`monitor`) ``hinge_moment`` (``LABEL_H``, ``LABEL_CH``) and ``wing_root``."""
    model = case.model
    rows = [("status", "success", float(bool(result.success)), "-"), ("status", "quality", float(result.quality), "-"),
            ("status", "iterations", float(result.iterations), "-")]

    def add(group, name, value):
        unit = label_unit(name, model)
        rows.append((group, name, float(value), unit))
        if unit == "rad":
            rows.append((group, f"{name}_deg", math.degrees(float(value)), "deg"))

    free = set(result.trim_inputs)
    for lab in case.sol.labels:
        if lab in values:
            add("input" if lab in free else "fixed", lab, values[lab])
    for name, v in result.outputs.items():
        add("output", name, v)
    for name, v in result.targets.items():
        add("target", name, v)
    if mon is not None:
        for lab, h in mon["hinge_moment"].items():
            rows += [("hinge_moment", f"{lab}_H", float(h["H"]), "force x length"),
                     ("hinge_moment", f"{lab}_CH", float(h["CH"]), "-")]
        root = mon.get("wing_root")
        if root:
            rows.append(("wing_root", "element", float(root["element"]), "-"))
            rows += [("wing_root", k, float(root[k]), u) for k, u in (("shear", "force"), ("bending", "force x length"),
                                                                      ("torsion", "force x length"))]
    return rows


def trim_csv_text(case, result, values, mon=None, meta=None) -> str:
    """The CSV text of :func:`trim_rows` (``# key: value`` lines from ``meta`` first)."""
    buf = io.StringIO()
    for key, value in (meta or {}).items():
        buf.write(f"# {key}: {value}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["group", "name", "value", "unit"])
    for g, n, v, u in trim_rows(case, result, values, mon):
        w.writerow([g, n, repr(v) if math.isfinite(v) else "", u])
    return buf.getvalue()


def _csv_meta(context: dict) -> dict:
    ref, prov, units = context["reference"], context["provenance"], context["units"]
    meta = {"deck": prov["input_files"][0]["path"] if prov["input_files"] else "",
            "subcase": ref["subcase"], "trim": ref["trim"], "mach": ref["mach"], "q": ref["q"],
            "reference": f"REFC {ref['REFC']:g}, REFB {ref['REFB']:g}, REFS {ref['REFS']:g}",
            "frame": context["frame"]["axes"] + ("; half model" if context["frame"]["half_model"] else ""),
            "units": f"{units['system']}; {units['mass']}; {units['accelerations']}",
            "trimopt": prov["trimopt_version"], "date": prov["date"]}
    meta.update({f"input {i}": f"{f['path']} sha256={f['sha256']}" for i, f in enumerate(prov["input_files"])})
    return meta


def trim(args) -> int:
    """Trim a subcase; print the Nastran trim table (``--derivatives``: and the derivative tables); write
    ``--output`` as JSON (with ``"nastran"``, ``"monitor"``, :func:`deck_context`) or CSV (:func:`trim_rows`).

    The files are written before the console output, so a closed stdout (``| head``) does not lose them.
    """
    model, sub = _load(args, TRIM_OUTPUT_SUFFIXES)
    case = build_case(model, sub, rigid=getattr(args, "rigid", False), variant=getattr(args, "variant", None),
                      route=getattr(args, "route", None) or "rom")
    _check_rigid_trim(args, case)
    solver = getattr(args, "solver", None) or case.solver
    result = case.run(solver)
    values = nastran_values(case, result)
    coupling = result.extra.get("coupling")  # the partitioned route's loop counts (Sol144Case.run)
    tables = _tables(case.sol, case.trim.q) if getattr(args, "derivatives", False) else None
    z = [values.get(lab, 0.0) for lab in case.sol.labels]
    output = getattr(args, "output", None)
    if output:
        mon = monitor(case, z) if result.success else None
        context = deck_context(case.model, case.trim, sub, "trim")
        if str(output).lower().endswith(".csv"):
            write_text_atomic(Path(output), trim_csv_text(case, result, values, mon, _csv_meta(context)))
        else:
            payload = result.to_dict()
            payload["inputs"] = {k: v for k, v in payload["inputs"].items() if k in case.sol.labels}  # not V = 1
            payload.update(model=model.source, subcase=sub, trim=case.trim.tid, variant=case.variant,
                           route=case.route, mach=case.trim.mach, dynamic_pressure=case.trim.q,
                           nastran=values, monitor=mon, **context)
            if tables is not None:
                payload["derivatives"] = tables
            _write(payload, output)
    quiet = getattr(args, "quiet", False)
    if not quiet:
        out = sys.stdout
        print(f"{model.source}: subcase {sub} ({model.subcases[sub].label}), TRIM {case.trim.tid}: Mach "
              f"{case.trim.mach:g}, q {case.trim.q:g}; {case.variant}, route {case.route}, solver {solver}", file=out)
        print(f"status : {result.status.value} ({'trimmed' if result.success else 'FAILED'})", file=out)
        if not result.success:
            print(f"message: {result.message}", file=out)
        if coupling is not None:
            print(f"coupling: {coupling['fsi_solves']} loop solves, {coupling['coupling_iterations']} coupling "
                  f"iterations ({coupling['acceleration']})", file=out)
        print("        AEROELASTIC TRIM VARIABLES", file=out)
        print(f"  {'LABEL':<10} {'KIND':<6} {'VALUE':>14}", file=out)
        for lab, v in values.items():
            # as the f06's TRIM STATUS: a free URDD is the trim's output, an AELINK dependent follows its labels
            kind = ("LINKED" if lab in case.sol.dependents else
                    "FIXED" if lab in case.trim.fixed and lab not in case.problem.trim_inputs else "FREE")
            print(f"  {lab:<10} {kind:<6} {v:14.6E}", file=out)
        if result.success and case.model.controls:
            print("        CONTROL SURFACE POSITION AND HINGE MOMENT RESULTS (force x length, deck units)", file=out)
            print(f"  {'SURFACE':<10} {'POSITION':>14} {'HINGE MOMENT':>14} {'RIGID AIR':>14} {'CH':>14}", file=out)
            for lab, h in case.hinge_moment_results(z).items():
                print(f"  {lab:<10} {h['position']:14.6E} {h['H']:14.6E} {h['H_rigid']:14.6E} {h['CH']:14.6E}",
                      file=out)
        if tables is not None:
            print_derivative_tables(tables, case.sol, out)
    elif not result.success:
        print(f"trim failed: {result.status.value}: {result.message}", file=sys.stderr)
    return EXIT_OK if result.success else EXIT_FAILED


def _tables(sol, q) -> dict:
    """The derivative tables of :func:`derivative_tables` of a built :class:`~trimopt.nastran.case.Sol144`."""
    variants = [v for v in VARIANTS if sol.stiffness_problem(v) is None]  # rigid only without the stiffness
    out: dict = {v: sol.derivatives(q, v, accelerations=True) for v in variants}
    if sol.model.controls:
        out["hinge_moment"] = {v: sol.hinge_moment_derivatives(q, v) for v in variants}
    return out


def derivative_tables(model, sub) -> tuple:
    """``({"rigid": {...}, "restrained": {...}, "unrestrained": {...}, "hinge_moment": {...}}, sol, trim)``.

    The stability tables have the f06's coefficient names, ``CZ_0``, ``CMY_ANGLEA`` … (``CX CY CZ CMX CMY CMZ``
    per the intercept ``0``, every trim variable and every URDD of the AESTATs: ``CZ_URDD3`` …, nonzero
    restrained only, :meth:`~trimopt.nastran.case.Sol144.derivatives` with ``accelerations``);
    ``hinge_moment`` (decks with an AESURF) is ``{variant: {AESURF label: {"CH_0", "CH_ANGLEA", …,
    "CH_URDD3", …}}}`` (:meth:`~trimopt.nastran.case.Sol144.hinge_moment_derivatives`).

    The subcase's TRIM and aerodynamic symmetry (AESYMXZ over AEROS SYMXZ) as the trim's
    (:func:`~trimopt.nastran.case.subcase_model`).
    """
    model, trim = subcase_model(model, sub)
    assert trim is not None  # internal invariant: subcase_model refuses a subcase without TRIM
    sol = Sol144(model, trim.mach)
    return _tables(sol, trim.q), sol, trim


def print_derivative_tables(tables, sol, out) -> None:
    """Print the tables of :func:`derivative_tables` as the f06's ("NON-DIMENSIONAL STABILITY AND CONTROL
    DERIVATIVE COEFFICIENTS", one row per intercept, trim variable and URDD; the hinge-moment tables)."""
    model = sol.model
    variants = [v for v in VARIANTS if v in tables]
    head = "".join(f"{v.upper():>14}" for v in variants)
    print("        NON-DIMENSIONAL STABILITY AND CONTROL DERIVATIVE COEFFICIENTS", file=out)
    print(f"  {'TRIM VARIABLE':<14}{'COEFF':<6}{head}", file=out)
    for lab in ("0",) + sol.table_labels + sol.accel_labels:
        for c in COEFFICIENTS:
            name = "INTERCEPT" if lab == "0" else lab
            print(f"  {name:<14}{c:<6}" + "".join(f"{tables[v][f'{c}_{lab}']:14.6E}" for v in variants), file=out)
    hinge = tables.get("hinge_moment", {})
    for c in model.controls:
        print("        NON-DIMENSIONAL HINGE MOMENT DERIVATIVE COEFFICIENTS", file=out)
        print(f"  CONTROL SURFACE = {c.label}  REFERENCE CHORD LENGTH = {c.crefc:.6E}  REFERENCE AREA = {c.crefs:.6E}",
              file=out)
        print(f"  {'TRIM VARIABLE':<14}{head}", file=out)
        for lab in ("0",) + sol.table_labels + sol.accel_labels:
            name = "AT REFERENCE" if lab == "0" else lab
            print(f"  {name:<14}" + "".join(f"{hinge[v][c.label][f'CH_{lab}']:14.6E}" for v in variants), file=out)


def derivatives(args) -> int:
    """Print and write Nastran's non-dimensional stability and control derivative tables (``--output``: JSON,
    with :func:`deck_context`)."""
    model, sub = _load(args)
    tables, sol, trim = derivative_tables(model, sub)
    if getattr(args, "output", None):
        _write(dict(model=model.source, subcase=sub, mach=trim.mach, dynamic_pressure=trim.q, **tables,
                    **deck_context(sol.model, trim, sub, "derivatives")), args.output)
    if not getattr(args, "quiet", False):
        print(f"{model.source}: subcase {sub}, Mach {trim.mach:g}, q {trim.q:g}; RCSID {model.aero.rcsid.cid} axes "
              "about its origin (Nastran signs: CZ < 0 for lift when RCSID z points down)")
        print_derivative_tables(tables, sol, sys.stdout)
    return EXIT_OK


def divergence(args) -> int:
    """Divergence dynamic pressures of the restrained aircraft (``--output``: JSON, with :func:`deck_context`).

    A subcase that selects a DIVERG (case control ``DIVERG = n``): its NROOT roots at each of its Mach numbers, as
    Nastran's DIVERGENCE SUMMARY; else the subcase's TRIM Mach number, the smallest root ``q_D`` and the subcase's
    ``q / q_D``.
    """
    model, sub = _load(args)
    sc = model.subcases.get(sub)
    dv = model.divergs.get(sc.diverg) if sc is not None and sc.diverg is not None else None
    if sc is not None and sc.diverg is not None and dv is None:
        raise ModelError(f"DIVERG {sc.diverg} selected by subcase {sub} is not in the bulk data", model.source,
                         f"DIVERG {sc.diverg}")
    model, trim = subcase_model(model, sub, need_trim=dv is None)
    quiet = getattr(args, "quiet", False)
    if dv is not None:
        n_roots, machs = dv
        roots = {float(m): [float(v) for v in Sol144(model, m).divergence_pressures(n_roots)] for m in machs}
        if getattr(args, "output", None):
            _write(dict(model=model.source, subcase=sub, diverg=sc.diverg, nroot=n_roots,
                        divergence_dynamic_pressures={f"{m:g}": r for m, r in roots.items()},
                        **deck_context(model, trim, sub, "divergence")), args.output)
        if not quiet:
            for m, r in roots.items():
                print(f"{model.source}: subcase {sub}, DIVERG {sc.diverg}, Mach {m:g}: divergence dynamic pressures of "
                      f"the restrained aircraft (deck units): {', '.join(f'{v:.7g}' for v in r) or 'none'}")
        return EXIT_OK
    assert trim is not None  # internal invariant: need_trim
    sol = Sol144(model, trim.mach)
    qd = sol.divergence_q()
    if getattr(args, "output", None):
        _write(dict(model=model.source, subcase=sub, mach=trim.mach, divergence_dynamic_pressure=qd,
                    divergence_dynamic_pressures=[float(v) for v in sol.divergence_pressures(5)],
                    **deck_context(model, trim, sub, "divergence")), args.output)
    if not quiet:
        print(f"{model.source}: Mach {trim.mach:g}: divergence dynamic pressure of the restrained aircraft "
              f"q_D = {qd:.6g} (deck units); subcase q = {trim.q:g} ({trim.q / qd:.3f} q_D)")
    return EXIT_OK
