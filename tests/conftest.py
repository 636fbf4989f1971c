"""Shared fixtures: the shipped linear demo aircraft, its flight models and cruise problems."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from calculix_check import require_module
from helpers import HA144A_DECK, MODELS, ROOT

# Tests start cold and write nothing to the user's cache (trimopt.cache); tests/unit/test_cache.py turns
# it on in a temporary folder. Subprocesses (the CLI tests) inherit this.
os.environ["TRIMOPT_CACHE_DIR"] = "off"


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def linear_aircraft():
    from trimopt.io.model_file import load_aircraft

    return load_aircraft(MODELS / "linear_demo.toml")


@pytest.fixture(scope="session")
def flight3(linear_aircraft):
    from trimopt.case import make_aero_model
    from trimopt.flight.eom import FlightModel

    return FlightModel(linear_aircraft, make_aero_model(linear_aircraft), dof=3)


@pytest.fixture(scope="session")
def flight6(linear_aircraft):
    from trimopt.case import make_aero_model
    from trimopt.flight.eom import FlightModel

    return FlightModel(linear_aircraft, make_aero_model(linear_aircraft), dof=6)


@pytest.fixture(scope="session")
def cruise_condition():
    from trimopt.flight.conditions import FlightCondition

    return FlightCondition.from_mach(0.6, 8000.0)


@pytest.fixture(scope="session")
def transport_rom_case():
    """The transport's elastic ROM cruise case with the full flexibility basis (built once per session)."""
    from trimopt.case import load_case

    return load_case(MODELS / "cases" / "transport_cruise_elastic_rom.toml", overrides={"model.n_modes": None})


@pytest.fixture(scope="session")
def ha144a_model():
    """MSC's HA144A deck read once per session (pyNastran, from the test extra; required under CI=true)."""
    require_module("pyNastran")
    from trimopt.nastran.read import read_bdf

    return read_bdf(HA144A_DECK)


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
