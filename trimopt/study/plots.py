"""Comparison plots of sweep results: one subplot per y quantity, one line per group, failures marked.

Examples: α, η, thrust and drag against Mach per altitude (or rigid vs elastic); trim drag against CG
position; climb, cruise and descent side by side. Columns are those of the results CSV and anything
:func:`~trimopt.study.store.record_value` resolves: parameters, record fields (``iterations`` …), every
trim input and output in SI, and ``name_deg`` for angles.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from trimopt.errors import ModelError
from trimopt.study.store import load_records, record_value, result_paths, results_stem
from trimopt.trim.result import QUANTITY_UNITS

#: Names whose ``_deg`` columns derive from radians when the results carry no plan.
DEFAULT_ANGULAR = {"alpha", "beta", "theta", "phi", "psi", "p", "q", "r", "eta", "elevator", "aileron", "rudder",
                   "gamma", "chi", "alphadot", "betadot", "phidot", "thetadot", "psidot", "pdot", "qdot", "rdot"}
DEFAULT_Y = ("alpha_deg", "eta_deg", "thrust", "D")
UNITS = {"thrust": "N", "D": "N", "L": "N", "V": "m/s", "qbar": "Pa", "altitude": "m", "udot": "m/s²",
         "wdot": "m/s²"}


def load_results(paths) -> tuple[list[dict], dict]:
    """Records of one or more results files (``.jsonl``, ``.csv`` or stems) and the first plan.

    Each record gets ``source`` = the file stem, for ``by="source"`` across sweeps.

    Returns
    -------
    records : list of dict
    meta : dict
        The stored plan (``parameters``, ``angular`` …) of the first file, ``{}`` if missing.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    records: list[dict] = []
    meta: dict = {}
    for p in paths:
        stem = results_stem(p, "")
        for rec in load_records(stem):
            records.append(dict(rec, source=stem.name))
        mp = result_paths(stem)["meta"]
        if not meta and mp.exists():
            meta = json.loads(mp.read_text(encoding="utf-8"))
    return records, meta


def _number(value):
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, (int, float)):
        return float(value) if math.isfinite(value) else None
    return None


def _label(name: str) -> str:
    if name.endswith("_deg"):
        return f"{name[:-4]} [deg]"
    unit = UNITS.get(name) or QUANTITY_UNITS.get(name)
    return f"{name} [{unit}]" if unit else name


def _unit_suffix(name: str) -> str:
    """`` deg`` / `` m`` … for a legend entry ``name = value unit`` ('' for dimensionless or unknown)."""
    if name.endswith("_deg"):
        return " deg"
    unit = UNITS.get(name) or QUANTITY_UNITS.get(name)
    return f" {unit}" if unit and unit != "-" else ""


def available_columns(records, angular) -> list[str]:
    """Every column a record offers: parameters, record fields, inputs, outputs and ``_deg`` angles."""
    names: dict = {}
    for r in records[:50]:
        for n in r.get("parameters", {}):
            names[n] = None
        for n, v in r.items():
            if n not in ("result", "parameters") and not isinstance(v, (dict, list)):
                names[n] = None
        res = r.get("result") or {}
        for n in list(res.get("inputs", {})) + list(res.get("outputs", {})):
            names[n] = None
            if n in angular:
                names[f"{n}_deg"] = None
    return list(names)


def _numeric(records, name, angular) -> bool:
    vals = [record_value(r, name, angular) for r in records]
    return any(v is not None for v in vals) and all(v is None or _number(v) is not None for v in vals)


def _varies(records, name, angular, rtol=1e-9) -> bool:
    vals = [_number(record_value(r, name, angular)) for r in records]
    vals = [v for v in vals if v is not None]
    if not vals:
        return False
    lo, hi = min(vals), max(vals)
    return hi - lo > rtol * max(abs(lo), abs(hi), 1e-300)


def plot_results(records, x: str | None = None, y=None, by: str | None = None, output=None, title: str | None = None,
                 meta: dict | None = None):
    """Plot sweep results.

    Parameters
    ----------
    records : list of dict or path-like or list of path-like
        Records (:func:`load_results`) or results files.
    x : str, optional
        Abscissa column (default: the first numeric parameter).
    y : str or sequence of str, optional
        One subplot each (comma-separated string allowed; default those of α, η, thrust, drag, CD, Θ
        that vary over the results, constant columns skipped).
    by : str, optional
        One line per distinct value (default: the second parameter if any; ``"source"`` for the file).
    output : path-like, optional
        Save the figure there (PNG, PDF, SVG …).
    title : str, optional
    meta : dict, optional
        The stored plan (read with the files when ``records`` are paths).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ModelError
        For a column that no record has.
    """
    import matplotlib.pyplot as plt

    if not records or isinstance(records, (str, Path)) or isinstance(records[0], (str, Path)):
        records, meta = load_results(records)
    meta = meta or {}
    if not records:
        raise ModelError("no results to plot", key="RESULTS")
    params = [p["name"] for p in meta.get("parameters", [])] or list(records[0].get("parameters", {}))
    angular = set(meta.get("angular", ())) or DEFAULT_ANGULAR
    if x is None:  # a numeric parameter on x, a categorical one (route …) as the line groups
        numeric = [p for p in params if _numeric(records, p, angular)]
        x = numeric[0] if numeric else (params[0] if params else "point")
    if y is None:  # the usual trim quantities, those that vary over the sweep
        y = [n for n in (*DEFAULT_Y, "CD", "theta_deg", "thrust") if _varies(records, n, angular)]
        y = list(dict.fromkeys(y))[:4] or list(DEFAULT_Y[:1])
    elif isinstance(y, str):
        y = [s.strip() for s in y.split(",") if s.strip()]
    if not y:  # "--y ," names no column
        raise ModelError(f"no column to plot; available columns: {', '.join(available_columns(records, angular))}",
                         key="--y")
    if by is None and len(params) > 1:
        by = next(p for p in params if p != x)
    for name, what in [(x, "--x"), *((n, "--y") for n in y), *(((by, "--by"),) if by else ())]:
        if all(record_value(r, name, angular) is None for r in records):
            cols = available_columns(records, angular)
            raise ModelError(f"no column {name!r} in the results; parameters: {params}; available columns: "
                             f"{', '.join(cols)}", key=what)

    groups: dict = {}
    for r in records:
        key = record_value(r, by, angular) if by else None
        groups.setdefault(json.dumps(key) if isinstance(key, (list, dict)) else key, []).append(r)

    n = len(y)
    ncols = 1 if n == 1 else 2
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6.0 * ncols, 3.6 * nrows), squeeze=False)
    categorical_x = any(_number(record_value(r, x, angular)) is None and record_value(r, x, angular) is not None
                        for r in records)
    xticks = list(dict.fromkeys(str(record_value(r, x, angular)) for r in records)) if categorical_x else None
    n_failed = 0
    for k, name in enumerate(y):
        ax = axes[k // ncols][k % ncols]
        failed_label: str | None = "failed"
        for gi, (gkey, recs) in enumerate(groups.items()):
            color = f"C{gi % 10}"
            ok: list[tuple] = []
            bad: list[tuple] = []
            for r in recs:
                xv = record_value(r, x, angular)
                xv = xticks.index(str(xv)) if xticks is not None else _number(xv)
                yv = _number(record_value(r, name, angular))
                if xv is None:
                    continue
                (ok if r.get("success") else bad).append((xv, yv))
            ok.sort()
            label = None if by is None else f"{by} = {gkey}{_unit_suffix(by)}"
            if ok:
                ax.plot([p[0] for p in ok], [p[1] for p in ok], "o-", color=color, ms=3.5, label=label)
            shown = [p for p in bad if p[1] is not None]
            if shown:
                ax.plot([p[0] for p in shown], [p[1] for p in shown], "x", color="red", ms=8, mew=2,
                        label=failed_label)
                failed_label = None
            for xv, yv in bad:  # failures without a value: a mark on the axis
                if yv is None:
                    ax.axvline(xv, color="red", lw=0.8, ls=":")
            n_failed += len(bad) if k == 0 else 0
        ax.set_xlabel(_label(x))
        ax.set_ylabel(_label(name))
        ax.grid(True, alpha=0.3)
        if xticks is not None:
            ax.set_xticks(range(len(xticks)), xticks)
        if k == 0 and (by is not None or n_failed):
            ax.legend(fontsize="small")
    for k in range(n, nrows * ncols):
        axes[k // ncols][k % ncols].set_visible(False)
    described = meta.get("name", "sweep") + (f": {meta['description']}" if meta.get("description") else "")
    fig.suptitle(title or (described + (f" ({n_failed} failed points)" if n_failed else "")))
    fig.tight_layout()
    if output is not None:
        Path(output).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(output, dpi=120)
    return fig


__all__ = ["load_results", "plot_results"]
