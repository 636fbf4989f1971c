"""The issue-15 goals as this run measured them: each benchmark records its figures here as it prints them, and
``run_all`` prints them together at the end. A record, not a test: nothing here asserts on time.

A goal is a ratio measured side by side in one run (or a time, or an exponent), its limit, and where a
benchmark measures one, the bound that the machine or the method sets on it (``bound``: the floor of a
coupling iteration with exact forces, the Biot–Savart work of a cold set-up, the ceiling of two independent
processes on this machine), so that a goal missed by its bound reads as such.
"""

from __future__ import annotations

#: Goals recorded in this process, in order.
RECORDS: list[dict] = []


def record(goal: str, measured: float, limit: float, at_most: bool = True, bound: float | None = None,
           bound_kind: str = "", unit: str = "x") -> None:
    """Record one measured goal.

    Parameters
    ----------
    goal : str
        What is measured, as printed.
    measured, limit : float
        The figure of this run and the goal's limit (same unit).
    at_most : bool
        True: met when ``measured <= limit`` (a cost ratio, a time); False: when ``measured >= limit``
        (a speed-up).
    bound : float, optional
        What the method or the machine allows at best, measured in this run.
    bound_kind : str
        What ``bound`` is.
    unit : str
        Printed after the figures.
    """
    RECORDS.append(dict(goal=goal, measured=float(measured), limit=float(limit), at_most=bool(at_most),
                        bound=None if bound is None else float(bound), bound_kind=bound_kind, unit=unit))


def table(records=None) -> str:
    """The recorded goals as a table (empty string when there are none)."""
    rows = RECORDS if records is None else records
    if not rows:
        return ""
    width = max(len(r["goal"]) for r in rows)
    lines = [f"{'goal':<{width}}  {'measured':>9}  {'limit':>8}  {'met':>3}  bound of this run",
             "-" * (width + 50)]
    for r in rows:
        met = r["measured"] <= r["limit"] if r["at_most"] else r["measured"] >= r["limit"]
        sign = "<=" if r["at_most"] else ">="
        bound = "" if r["bound"] is None else f"{r['bound']:.3f}{r['unit']} ({r['bound_kind']})"
        lines.append(f"{r['goal']:<{width}}  {r['measured']:8.3f}{r['unit']:<1}  {sign}{r['limit']:5.2f}{r['unit']:<1}  "
                     f"{'yes' if met else 'no':>3}  {bound}")
    return "\n".join(lines)


__all__ = ["RECORDS", "record", "table"]
