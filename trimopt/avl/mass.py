"""Reader of AVL mass files (``.mass``), as read by AVL's ``amass.f``.

``Lunit = 0.0254 m``, ``Munit = 0.001 kg``, ``Tunit = 1.0 s``: the size of the file's units in the named
units (length, mass and time of *both* the ``.avl`` and the ``.mass`` file numbers); ``g = 9.81`` and
``rho = 1.225`` in the named units. Multiplier ``* f1 f2 …`` and adder ``+ a1 a2 …`` lines apply
column-wise to the following item lines ``mass x y z [Ixx Iyy Izz [Ixy Ixz Iyz]]`` (inertias about the
item's own CG, products ``Ixy = ∫ x y dm`` in AVL's geometry axes). Items are combined about the total
CG by the parallel-axis theorem and converted to SI.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trimopt.avl.text import AVLWarning, floats, significant_lines, tokens, warn_line
from trimopt.errors import ModelError
from trimopt.frames import inertia_geometry_to_body

#: SI size of the unit names AVL users write in mass and run files.
LENGTH_UNITS = {"m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "cm": 0.01, "mm": 0.001, "km": 1000.0,
                "in": 0.0254, "inch": 0.0254, "inches": 0.0254, "ft": 0.3048, "feet": 0.3048, "foot": 0.3048}
MASS_UNITS = {"kg": 1.0, "g": 0.001, "gm": 0.001, "gram": 0.001, "grams": 0.001, "lb": 0.45359237,
              "lbm": 0.45359237, "lbs": 0.45359237, "slug": 14.5939029372, "slugs": 14.5939029372, "oz": 0.028349523125}
TIME_UNITS = {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "min": 60.0, "hr": 3600.0, "h": 3600.0}


@dataclass
class AVLUnits:
    """Unit system of an AVL model: the file units and the named units, both as SI sizes.

    ``length`` [m] is the size of one file length unit (``Lunit``), ``mass`` [kg] of one file mass
    unit, ``time`` [s] of one file time unit; ``named_*`` are the SI sizes of the named units
    (``m``, ``kg``, ``s`` …) in which AVL expresses run-case velocity, density, gravity, mass.
    """

    length: float = 1.0
    mass: float = 1.0
    time: float = 1.0
    named_length: float = 1.0
    named_mass: float = 1.0
    named_time: float = 1.0
    names: tuple = ("Lunit", "Munit", "Tunit")
    given: bool = False

    def convert(self, value: float, unit: str, file=None, line=None) -> float:
        """SI value of ``value`` in ``unit`` (``m/s``, ``kg/m^3``, ``Lunit``, ``kg-m^2`` …)."""
        return value * self.factor(unit, file, line)

    def factor(self, unit: str, file=None, line=None) -> float:
        """SI size of a (compound) unit string such as ``m/s^2``, ``slug/ft^3``, ``Munit-Lunit^2``."""
        unit = unit.strip()
        if not unit:
            return 1.0
        base = {"Lunit": self.length, "Munit": self.mass, "Tunit": self.time,
                self.names[0]: self.named_length, self.names[1]: self.named_mass, self.names[2]: self.named_time}
        total = 1.0
        parts = re.split(r"(/)", unit.replace("*", "-"))
        sign = 1
        for part in parts:
            if part == "/":
                sign = -1
                continue
            for factor in [f for f in part.split("-") if f]:
                m = re.fullmatch(r"([A-Za-z_.]+)(?:\^?(-?\d+))?", factor)
                if m is None:
                    raise ModelError(f"unrecognised unit {unit!r}", file, None if line is None else f"line {line}")
                name, power = m.group(1), int(m.group(2) or 1)
                if name == "T" and sign < 0:  # AVL writes 'Lunit/T' for Lunit/Tunit in some outputs
                    name = "Tunit"
                size = base.get(name, LENGTH_UNITS.get(name, MASS_UNITS.get(name, TIME_UNITS.get(name))))
                if size is None:
                    raise ModelError(f"unrecognised unit {factor!r} in {unit!r}; known: "
                                     f"{sorted(set(LENGTH_UNITS) | set(MASS_UNITS) | set(TIME_UNITS))} and "
                                     "Lunit/Munit/Tunit", file, None if line is None else f"line {line}")
                total *= size ** (sign * power)
        return total


@dataclass
class AVLMass:
    """A parsed ``.mass`` file, in SI.

    Attributes
    ----------
    mass : float [kg]
    cg_g : (3,) [m], geometry axes (x aft, y right, z up)
    inertia_g : (3, 3) [kg m^2]
        Tensor about the CG in geometry axes (``I[0, 1] = -∫xy dm``).
    inertia_b : (3, 3) [kg m^2]
        The same tensor in trimopt's body axes (:func:`trimopt.frames.inertia_geometry_to_body`).
    g : float or None [m/s^2]
    rho : float or None [kg/m^3]
    units : AVLUnits
    n_items : int
    file : Path
    """

    mass: float
    cg_g: np.ndarray
    inertia_g: np.ndarray
    inertia_b: np.ndarray
    g: float | None
    rho: float | None
    units: AVLUnits
    n_items: int
    file: Path


def _unit_line(rest: str, table: dict, what: str, file, line):
    toks = tokens(rest)
    if not toks:
        raise ModelError(f"{what}: expected 'value unit', got {rest!r}", file, f"line {line}")
    try:
        value = float(toks[0])
    except ValueError as err:
        raise ModelError(f"{what}: expected a number, got {toks[0]!r}", file, f"line {line}") from err
    if not (math.isfinite(value) and value > 0.0):
        raise ModelError(f"{what}: must be a positive number, got {toks[0]!r}", file, f"line {line}")
    name = toks[1] if len(toks) > 1 else None
    if name is None:
        raise ModelError(f"{what}: the unit name is missing (e.g. '{what} = 0.0254 m')", file, f"line {line}")
    if name not in table:
        raise ModelError(f"{what}: unrecognised unit {name!r}; expected one of {sorted(table)}", file, f"line {line}")
    return value, name


def read_mass(path) -> AVLMass:
    """Parse an AVL mass file (see the module docstring); bad lines and units raise ModelError."""
    path = Path(path)
    if not path.exists():
        raise ModelError("file not found", path)
    lines = significant_lines(path, inline_comments=("!", "#"))
    fac = np.ones(10)
    add = np.zeros(10)
    units = AVLUnits(given=True)
    lunit = ("Lunit", 1.0, 1.0)
    munit = ("Munit", 1.0, 1.0)
    tunit = ("Tunit", 1.0, 1.0)
    g_raw = rho_raw = None
    items = []
    for n, t in lines:
        if t[0] == "*":
            v = floats(t[1:], path, n, "multiplier line", 1, 10)
            fac[: len(v)] = v
            continue
        if t[0] == "+":
            v = floats(t[1:], path, n, "adder line", 1, 10)
            add[: len(v)] = v
            continue
        if "=" in t:
            key, rest = (s.strip() for s in t.split("=", 1))
            if key == "Lunit":
                val, name = _unit_line(rest, LENGTH_UNITS, "Lunit", path, n)
                lunit = (name, val, LENGTH_UNITS[name])
            elif key == "Munit":
                val, name = _unit_line(rest, MASS_UNITS, "Munit", path, n)
                munit = (name, val, MASS_UNITS[name])
            elif key == "Tunit":
                val, name = _unit_line(rest, TIME_UNITS, "Tunit", path, n)
                tunit = (name, val, TIME_UNITS[name])
            elif key == "g":
                g_raw = (floats(rest, path, n, "g", 1, 1)[0], n)
            elif key == "rho":
                rho_raw = (floats(rest, path, n, "rho", 1, 1)[0], n)
            else:
                raise ModelError(f"unknown parameter {key!r}; expected Lunit, Munit, Tunit, g or rho", path,
                                 f"line {n}")
            continue
        item = np.zeros(10)
        vals = floats(t, path, n, "mass item 'mass x y z [Ixx Iyy Izz [Ixy Ixz Iyz]]'", 4, 10)
        item[: len(vals)] = vals
        items.append((fac * item + add, n))
    if lunit[0] == "Lunit" or munit[0] == "Munit" or tunit[0] == "Tunit":
        missing = [k for k, u in (("Lunit", lunit), ("Munit", munit), ("Tunit", tunit)) if u[0] == k[0] + "unit"]
        warn_line(f"{', '.join(missing)} not given: taken as 1 m / 1 kg / 1 s", path, None, AVLWarning)
    units = AVLUnits(length=lunit[1] * lunit[2], mass=munit[1] * munit[2], time=tunit[1] * tunit[2],
                     named_length=lunit[2], named_mass=munit[2], named_time=tunit[2],
                     names=(lunit[0], munit[0], tunit[0]), given=True)
    if not items:
        raise ModelError("no mass items", path)
    data = np.array([it[0] for it in items])
    m = data[:, 0]
    if np.any(m < 0.0):
        bad = items[int(np.nonzero(m < 0.0)[0][0])][1]
        raise ModelError("negative item mass", path, f"line {bad}")
    total = float(m.sum())
    if total <= 0.0:
        raise ModelError("total mass must be positive", path, f"line {items[0][1]}")
    xyz = data[:, 1:4]
    cg = (m[:, None] * xyz).sum(axis=0) / total
    d = xyz - cg
    own = data[:, 4:10]
    Ixx = own[:, 0].sum() + (m * (d[:, 1] ** 2 + d[:, 2] ** 2)).sum()
    Iyy = own[:, 1].sum() + (m * (d[:, 2] ** 2 + d[:, 0] ** 2)).sum()
    Izz = own[:, 2].sum() + (m * (d[:, 0] ** 2 + d[:, 1] ** 2)).sum()
    Ixy = own[:, 3].sum() + (m * d[:, 0] * d[:, 1]).sum()
    Ixz = own[:, 4].sum() + (m * d[:, 0] * d[:, 2]).sum()
    Iyz = own[:, 5].sum() + (m * d[:, 1] * d[:, 2]).sum()
    fi = units.mass * units.length**2
    I_g = fi * np.array([[Ixx, -Ixy, -Ixz], [-Ixy, Iyy, -Iyz], [-Ixz, -Iyz, Izz]])
    if np.linalg.eigvalsh(I_g).min() <= 0.0:
        raise ModelError("the combined inertia tensor is not positive definite (give item inertias)", path)
    gee = None if g_raw is None else g_raw[0] * units.named_length / units.named_time**2
    rho = None if rho_raw is None else rho_raw[0] * units.named_mass / units.named_length**3
    for val, raw in ((gee, g_raw), (rho, rho_raw)):
        if val is not None and raw is not None and val <= 0.0:
            raise ModelError("g and rho must be positive", path, f"line {raw[1]}")
    return AVLMass(mass=total * units.mass, cg_g=cg * units.length, inertia_g=I_g,
                   inertia_b=inertia_geometry_to_body(I_g), g=gee, rho=rho, units=units, n_items=len(items),
                   file=path)
