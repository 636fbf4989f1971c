"""trimopt.tables: option tables checked against their dataclass's annotations, one kind of field at a time;
every error names the file and the full dotted key, and nothing is half-applied (the table is left as given,
no object is built)."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pytest

from trimopt import tables
from trimopt.errors import ModelError
from trimopt.fsi.iteration import CouplingOptions
from trimopt.nastran.partitioned import PartitionedOptions
from trimopt.trim.nlp import IpoptOptions

FILE = "models/x.toml"


@dataclass(frozen=True)
class Every:
    """One field of each kind an options dataclass has."""

    tol: float = 1e-9
    count: int = 3
    flag: bool = False
    label: str = "a"
    method: Literal["aitken", "iqn-ils", "none"] = "aitken"
    limit: float | None = None
    chunks: int | None = None
    point: tuple[float, float] = (0.0, 1.0)
    stations: tuple[float, ...] = (0.0,)
    sizes: list[int] = field(default_factory=list)
    raw: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.count < 0:
            raise ModelError("must not be negative", key="every.count")


@dataclass(frozen=True)
class Needs:
    """An options dataclass with a required field."""

    size: int
    scale: float = 1.0


def refused(cls, tab, key):
    """The ModelError of ``tables.options(cls, tab, FILE, "every")``, checked to name the file and ``key`` and to
    leave ``tab`` as it was."""
    before = copy.deepcopy(tab)
    with pytest.raises(ModelError) as info:
        tables.options(cls, tab, FILE, "every")
    assert info.value.file == FILE and info.value.key == key
    assert f"{FILE}, key '{key}'" in str(info.value)
    assert tab == before  # nothing applied to the table
    return info.value


def test_every_kind_of_field_takes_its_values():
    """What each annotation takes, as the field holds it: ints become floats for float fields, integral floats
    (a sweep's range) ints for int fields, lists tuples for tuple fields."""
    tab = {"tol": 1, "count": 30.0, "flag": True, "label": "b", "method": "iqn-ils", "limit": math.inf,
           "chunks": None, "point": [1, 2.5], "stations": [0.0, 0.5], "sizes": [1, 2.0], "raw": {"a": 1}}
    out = tables.options(Every, tab, FILE, "every")
    assert out == Every(tol=1.0, count=30, flag=True, label="b", method="iqn-ils", limit=math.inf, chunks=None,
                        point=(1.0, 2.5), stations=(0.0, 0.5), sizes=[1, 2], raw={"a": 1})
    assert type(out.tol) is float and type(out.count) is int and type(out.sizes[1]) is int
    assert tables.options(Every, {}, FILE, "every") == Every()  # defaults: nothing given, nothing changed


@pytest.mark.parametrize("value, detail", [
    ("1e-6", "expected a number, got '1e-6' (a string)"),
    (True, "expected a number, got True (a boolean)"),
    (math.nan, "expected a finite number, got nan"),
    ([1.0], "expected a number, got [1.0]"),
])
def test_float_field(value, detail):
    err = refused(Every, {"count": 2, "tol": value}, "every.tol")
    assert err.detail == detail


@pytest.mark.parametrize("value, detail", [
    (2.5, "expected an integer, got 2.5 (with a fractional part)"),
    (True, "expected an integer, got True (a boolean)"),
    ("3", "expected an integer, got '3' (a string)"),
])
def test_int_field(value, detail):
    assert refused(Every, {"count": value}, "every.count").detail == detail


def test_bool_field():
    assert refused(Every, {"flag": 1}, "every.flag").detail == "expected true or false, got 1"
    assert refused(Every, {"flag": "true"}, "every.flag").detail == "expected true or false, got 'true' (a string)"


def test_str_and_literal_fields_name_the_allowed_values():
    assert refused(Every, {"label": 3}, "every.label").detail == "expected a string, got 3"
    err = refused(Every, {"method": "iqn"}, "every.method")
    assert err.detail == "expected one of ['aitken', 'iqn-ils', 'none'], got 'iqn'"
    assert "['aitken', 'iqn-ils', 'none']" in refused(Every, {"method": True}, "every.method").detail


def test_optional_fields():
    """None (from Python; TOML has none) or a value of the field's type."""
    assert tables.options(Every, {"limit": None, "chunks": 4}, FILE, "every").chunks == 4
    assert refused(Every, {"limit": "1"}, "every.limit").detail == "expected a number, got '1' (a string)"
    assert refused(Every, {"chunks": 1.5}, "every.chunks").detail.startswith("expected an integer")


def test_sequence_fields_name_the_element():
    assert refused(Every, {"point": [1.0, "2"]}, "every.point[1]").detail == "expected a number, got '2' (a string)"
    assert refused(Every, {"point": [1.0]}, "every.point").detail == "expected a list of 2 values, got [1.0]"
    assert refused(Every, {"stations": 0.5}, "every.stations").detail == "expected a list, got 0.5"
    assert refused(Every, {"stations": "0.5"}, "every.stations").detail == "expected a list, got '0.5' (a string)"
    assert refused(Every, {"sizes": [1, 2, 3.5]}, "every.sizes[2]").detail.startswith("expected an integer")


def test_table_field_unknown_and_missing_keys():
    assert refused(Every, {"raw": 5}, "every.raw").detail == "expected a table, got int"
    assert refused(Every, {"tol": 1.0, "tolerance": 1.0}, "every.tolerance").detail.startswith("unknown option")
    assert refused(Needs, {"scale": 2.0}, "every.size").detail == "missing required key 'size'"


def test_the_dataclass_own_checks_name_the_file():
    """A value of the right type that the dataclass's __post_init__ refuses: its key, with the file."""
    assert refused(Every, {"count": -1}, "every.count").detail == "must not be negative"


def test_coupling_options_check_their_fields_from_python():
    """CouplingOptions built from Python (not from a file) check the same annotations (no file to name), the
    ranges name their own field, and a numpy integer or an int for a float is held as the field's type."""
    with pytest.raises(ModelError) as info:
        CouplingOptions(tol_displacement="1e-6")  # type: ignore[arg-type]
    assert str(info.value) == "key 'coupling.tol_displacement': expected a number, got '1e-6' (a string)"
    with pytest.raises(ModelError) as info:
        CouplingOptions(tol_displacement=0.0)
    assert info.value.key == "coupling.tol_displacement"
    with pytest.raises(ModelError) as info:
        CouplingOptions(predictor="quadratic")  # type: ignore[arg-type]
    assert info.value.key == "coupling.predictor" and "['linear', 'none']" in info.value.detail
    opts = CouplingOptions(max_iterations=np.int64(12), relaxation=1)  # type: ignore[arg-type]
    assert type(opts.max_iterations) is int and type(opts.relaxation) is float


def test_nastran_partitioned_options_name_their_own_key():
    with pytest.raises(ModelError) as info:
        PartitionedOptions(acceleration="secant").coupling()  # type: ignore[arg-type]
    assert info.value.key == "partitioned.acceleration"
    with pytest.raises(ModelError) as info:
        PartitionedOptions(tol_coefficients=-1.0).coupling()
    assert info.value.key == "partitioned.tol_coefficients"


def test_ipopt_options_from_python():
    with pytest.raises(ModelError) as info:
        IpoptOptions(hessian="bfgs")  # type: ignore[arg-type]
    assert info.value.key == "ipopt.hessian" and "['exact', 'limited-memory']" in info.value.detail
    with pytest.raises(ModelError) as info:
        IpoptOptions(tol_quality=0.0)
    assert info.value.key == "ipopt.tol_quality"
