"""File-unit conventions: SI everywhere, degrees only in keys ending ``_deg``.

A file key ``alpha_deg = 2.0`` becomes ``alpha = 0.0349…`` [rad]; pairs (bounds) convert element-wise.
Only angles and angular rates may carry ``_deg``; anything else is a :class:`ModelError`.
"""

from __future__ import annotations

import math
import warnings

from trimopt.errors import ModelError, TrimoptWarning
from trimopt.tables import number

DEG = math.pi / 180.0
#: Angular *rates* (rad/s, rad/s²) are exempt from the "radians above 90°" check of :func:`si_table`.
_RATE_NAMES = frozenset({"p", "q", "r"})


def warn_if_degrees(name: str, value, file=None, key: str | None = None) -> None:
    """Warn (:class:`TrimoptWarning`) when an angle given in radians exceeds π/2 in magnitude.

    ``value`` is a number or a pair (bounds, limits; ``None``/±inf entries ignored). Such a value
    is almost always degrees written into a radian key: the message suggests ``name_deg``.
    """
    values = value if isinstance(value, (list, tuple)) else [value]
    big = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)
           and math.isfinite(v) and abs(v) > math.pi / 2]
    if big:
        shown = ", ".join(f"{v:g} rad = {math.degrees(v):.4g} deg" for v in big)
        warnings.warn(TrimoptWarning(f"angle {name!r} in radians exceeds 90 deg ({shown}): did you mean "
                                     f"'{name}_deg'?", file, key), stacklevel=3)


def _convert(value, factor, file, key, allow_inf=False, pairs=False):
    """``value`` [file units] times ``factor``: a number, or with ``pairs`` a ``[lower, upper]`` pair (None
    entries kept); errors name ``key`` and quote the value as written."""
    if not pairs:
        return number(value, file, key) * factor
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ModelError(f"expected [lower, upper], got {value!r}", file, key)
    return [None if v is None else number(v, file, key, allow_inf=allow_inf) * factor for v in value]


def si_table(table: dict, is_angular, file=None, prefix: str = "", allow_inf: bool = False,
             pairs: bool = False) -> dict:
    """Convert a table of ``name`` / ``name_deg`` entries to SI names and values.

    Parameters
    ----------
    table : dict
        File entries; values are numbers, or ``[lo, hi]`` pairs with ``pairs``.
    is_angular : callable
        ``is_angular(name) -> bool``: whether ``name_deg`` is allowed.
    file : str, optional
        For error messages.
    prefix : str
        Dotted key of the table (``"trim.bounds"``) for error messages.
    allow_inf : bool
        Accept ``inf``/``-inf`` inside pairs (one-sided bounds, ``[-inf, 0.3]``).
    pairs : bool
        Values are ``[lo, hi]`` pairs (bounds, limits), not numbers.

    Returns
    -------
    dict
        ``name -> value`` in SI/radians.
    """
    out: dict = {}
    for key, value in table.items():
        full = f"{prefix}.{key}" if prefix else key
        if key.endswith("_deg"):
            name = key[:-4]
            if not is_angular(name):
                raise ModelError(f"'{name}' is not an angle or angular rate of this model; '_deg' is only for those",
                                 file, full)
            factor = DEG
        else:
            name, factor = key, 1.0
            if is_angular(name) and name not in _RATE_NAMES and not name.endswith("dot"):
                warn_if_degrees(name, value, file, full)
        if name in out:
            raise ModelError(f"'{name}' given twice (with and without '_deg')", file, full)
        out[name] = _convert(value, factor, file, full, allow_inf, pairs)
    return out
